"""``pmet benchmark-agents``: train the priors (or reuse them) and compare every map agent with
the paper's greedy map on four tables, the lookahead's settings chosen on a validation seed
(:mod:`pmet.bench.agents`). Writes ``agents.json`` and ``agents_curves.png`` to ``--out``
(``results/agents`` unless given: ``--out docs`` refreshes the documentation's figures)."""

from __future__ import annotations

import argparse

from pmet.cli._args import comma_list, positive, scenario_list, seed

HELP = "train the priors and compare every map agent with the greedy map on four tables"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--scenarios",
        default="peanut,kidney,peanut-sticky-small,peanut-sticky-large",
        type=scenario_list,
        help="comma-separated scenarios",
    )
    p.add_argument("--seeds", type=comma_list(seed, "seed"), default="0,1", help="comma-separated evaluation seeds")
    p.add_argument(
        "--validation-seed",
        type=seed,
        default=1001,
        help="the harness seed on which the lookahead's score and depth are chosen (never an evaluation seed)",
    )
    p.add_argument("--trials", type=positive, default=30, help="evaluation (and validation) trials per seed")
    p.add_argument("--iterations", type=positive, default=10, help="iterations per trial")
    p.add_argument(
        "--out",
        default="results/agents",
        help="where the JSON summary (agents.json) and the plot (agents_curves.png) go; the documentation's "
        "figures are refreshed with --out docs",
    )
    p.add_argument("--models", default="models", help="where the priors are saved (reused when present)")


def run(args: argparse.Namespace) -> int:
    from pmet.bench.agents import main as agents_main

    return agents_main(
        scenarios=args.scenarios,
        seeds=args.seeds,
        validation_seed=args.validation_seed,
        trials=args.trials,
        iterations=args.iterations,
        out=args.out,
        models=args.models,
    )
