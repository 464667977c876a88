"""``pmet keygen PATH``: a new random evaluator key, for private trial seeds, agent seeds and
suite tables (``pmet eval --secret PATH``). The file is readable by its owner only and never
overwritten; it prints the key's commitment, the SHA-256 that results files record."""

from __future__ import annotations

import argparse

HELP = "write a new evaluator key (for pmet eval --secret)"
DESCRIPTION = (
    "write a new random evaluator key to PATH (256 bits, readable by its owner only, never "
    "overwritten) and print its commitment; keep it secret until the evaluations made with it "
    "are to be checked (pmet verify FILE --secret PATH), since publishing it spends it"
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("path", help="the key file to write")


def run(args: argparse.Namespace) -> int:
    from pmet.evaluation.keys import write_key

    key = write_key(args.path)
    print(f"wrote the evaluator key {args.path} (commitment {key.commitment})")
    return 0
