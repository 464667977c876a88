"""``pmet keygen PATH``: a new random evaluator key, for private trial seeds, agent seeds and
suite tables (``pmet eval --secret PATH``); it prints the key's commitment, the SHA-256 that
results files record. ``pmet keygen --signing PATH``: an Ed25519 key pair for signing results
files (``pmet eval --sign PATH``; ``pmet leaderboard --trust PATH.pub``). Key files are readable
by their owner only and never overwritten."""

from __future__ import annotations

import argparse

HELP = "write a new evaluator key (pmet eval --secret) or signing key pair (--signing)"
DESCRIPTION = (
    "write a new random evaluator key to PATH (256 bits, readable by its owner only, never "
    "overwritten) and print its commitment; keep it secret until the evaluations made with it "
    "are to be checked (pmet verify FILE --secret PATH), since publishing it spends it"
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("path", help="the key file to write")
    p.add_argument(
        "--signing",
        action="store_true",
        help="write an Ed25519 signing key pair instead: PATH (private) and PATH.pub (public, hex)",
    )


def run(args: argparse.Namespace) -> int:
    if args.signing:
        from pmet.evaluation.signing import write_signing_key

        pub = write_signing_key(args.path)
        print(f"wrote the signing key {args.path} and its public key {args.path}.pub ({pub})")
        return 0
    from pmet.evaluation.keys import write_key

    key = write_key(args.path)
    print(f"wrote the evaluator key {args.path} (commitment {key.commitment})")
    return 0
