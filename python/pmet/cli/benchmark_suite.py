"""``pmet benchmark-suite``: the suite's splits (families, redraw rates, shape measures) and
the agents' first table on held-out splits, one trial per table (:mod:`pmet.bench.suite`)."""

from __future__ import annotations

import argparse

from pmet.cli._args import comma_list, count, positive, seed

HELP = "describe the suite's splits and evaluate agents on held-out tables"


def _split(text: str) -> str:
    from pmet.suite import SPLITS

    if text not in SPLITS:
        raise argparse.ArgumentTypeError(f"must be one of {', '.join(SPLITS)}, got {text!r}")
    return text


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--agents",
        type=comma_list(str, "agent"),
        default="manipulation_map,manipulation_map_lookahead",
        help="comma-separated agents",
    )
    p.add_argument(
        "--splits", type=comma_list(_split, "split"), default="test,test-novel", help="splits to evaluate on"
    )
    p.add_argument(
        "--tables", type=count, default=100, help="tables 0..N-1 of each split, one trial each (0: no evaluation)"
    )
    p.add_argument("--iterations", type=positive, default=10, help="iterations (goals) per table")
    p.add_argument("--seed", type=seed, default=0, help="evaluation seed; trial (table) t uses seed*10007 + t")
    p.add_argument(
        "--stats-tables", type=count, default=200, help="tables of every split described (0: no description)"
    )
    p.add_argument("--out", default="results/suite", help="where suite.md, suite.json and the results files go")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def run(args: argparse.Namespace) -> int:
    from pmet.bench.suite import main

    return main(
        agents=args.agents,
        splits=args.splits,
        tables=args.tables,
        iterations=args.iterations,
        seed=args.seed,
        stats_tables=args.stats_tables,
        out=args.out,
        progress=not args.quiet,
    )
