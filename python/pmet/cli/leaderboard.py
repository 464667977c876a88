"""``pmet leaderboard RESULTS...``: results files as one Markdown table and one self-contained
HTML page (:mod:`pmet.evaluation.leaderboard`)."""

from __future__ import annotations

import argparse

HELP = "results files as a Markdown leaderboard and an HTML page with plots"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("results", nargs="+", help="results JSON files (pmet eval), one per agent and split")
    p.add_argument(
        "--out", default="results/leaderboard", help="where leaderboard.md and leaderboard.html go"
    )  # DEFAULT_OUT
    p.add_argument("--docs", default=None, help="also write the Markdown here, e.g. docs/leaderboard.md")
    p.add_argument(
        "--trust",
        action="append",
        default=[],
        metavar="PUBKEY",
        help="accept only files signed by this Ed25519 public key (hex, or the .pub file of pmet keygen --signing); "
        "repeatable",
    )


def run(args: argparse.Namespace) -> int:
    from pmet.evaluation.leaderboard import write

    md, page = write(args.results, args.out, args.docs, args.trust)
    print(open(md).read(), end="")
    print(f"wrote {md} and {page}" + (f" and {args.docs}" if args.docs else ""))
    return 0
