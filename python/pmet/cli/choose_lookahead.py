"""``pmet choose-lookahead``: choose the map's lookahead setting on validation tables and save
it, with the prior it starts from, as a map configuration file (``map_config:PATH``)."""

from __future__ import annotations

import argparse

from pmet.cli._args import positive, scenario_list, seed

HELP = "choose the lookahead setting on validation tables; save it for --agent map_config:PATH"
DESCRIPTION = (
    "Evaluate every lookahead variant (depth, beam, score) on the validation tables, optionally started from a "
    "prior, and write the one with the fewest pushes to goal, with every variant's score, as a map configuration "
    "file. Evaluate it on held-out tables with --agent map_config:OUTPUT."
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--scenarios",
        default=["suite:validation"],
        type=scenario_list,
        help="the validation tables (default suite:validation)",
    )
    p.add_argument(
        "--trials", type=positive, default=20, help="trials per scenario; on a suite split, its first N tables"
    )
    p.add_argument("--iterations", type=positive, default=5, help="iterations (goals) per trial")
    p.add_argument("--seed", type=seed, default=1001, help="harness seed of the validation trials")
    p.add_argument("--prior", default=None, help="start the map from this prior (pmet train-prior)")
    p.add_argument("--output", required=True, help="the map configuration JSON to write")


def run(args: argparse.Namespace) -> int:
    import time

    from pmet.agents.prior import load_prior, write_map_config
    from pmet.bench.agents import choose_lookahead

    if args.prior is not None:
        load_prior(args.prior)  # a clear error before the first evaluation
    t0 = time.perf_counter()
    config, scores = choose_lookahead(args.scenarios, args.seed, args.trials, args.iterations, args.prior or "")
    write_map_config(
        args.output,
        config,
        args.prior,
        chosen_on={
            "scenarios": list(args.scenarios),
            "trials": args.trials,
            "iterations": args.iterations,
            "seed": args.seed,
            "variants": scores,
        },
    )
    print(f"chose {config} in {time.perf_counter() - t0:.0f} s; wrote {args.output}")
    return 0
