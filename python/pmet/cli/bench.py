"""``pmet bench``: physics cost, the small-push overshoot, the tick check, and env and
vector-env throughput, printed as figures (:mod:`pmet.bench.physics`)."""

from __future__ import annotations

import argparse

from pmet.cli._args import count, positive, scenario

HELP = "physics cost, small-push overshoot, the tick check, env and vector-env throughput"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--scenario", default="peanut", type=scenario, help="a shipped scenario or a JSON file")
    p.add_argument("--repeats", type=positive, default=20, help="20 mm pushes timed")
    p.add_argument("--steps", type=positive, default=500, help="env steps of the single-env throughput run")
    p.add_argument(
        "--memory-steps", type=int, default=0, help="also step a 32-env vector env this many steps, printing RSS"
    )
    p.add_argument(
        "--ratio-seeds", type=count, default=3, help="more action seeds of the gym-pusht comparison (0: none)"
    )


def run(args: argparse.Namespace) -> int:
    from pmet.bench.physics import main as bench_main

    return bench_main(args.scenario, args.repeats, args.steps, args.memory_steps, args.ratio_seeds)
