"""``pmet benchmark-learners``: train the learners at their budgets, evaluate them, random and
the baseline on the tolerance ladder, with paired differences against the map
(:mod:`pmet.bench.learners`; the ``rl`` extra). Models and evaluation files go to ``--out``;
the summary JSON and plots only to a ``--docs`` directory, when one is given."""

from __future__ import annotations

import argparse

from pmet.cli._args import budgets, comma_list, count, millimetres, positive, scenario, seed

HELP = "train the learners at their budgets, evaluate them, random and the baseline on the ladder"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--scenario", default="peanut", type=scenario, help="a shipped scenario or a JSON file")
    p.add_argument(
        "--ppo-budgets",
        type=budgets,
        default=(50_000, 200_000, 1_000_000),
        help="PPO budgets, comma-separated: one run of the largest, checkpoints at the others ('' none)",
    )
    p.add_argument("--her-algo", choices=["tqc-her", "sac-her"], default="tqc-her", help="the HER learner")
    p.add_argument(
        "--her-budgets", type=budgets, default=(50_000, 100_000), help="HER learner budgets, comma-separated ('' none)"
    )
    p.add_argument(
        "--her-tolerance",
        type=millimetres,
        default=5.0,
        help="the HER learner's training success tolerance (and goal reward), mm",
    )
    p.add_argument(
        "--privileged-budgets",
        type=budgets,
        default=(200_000, 1_000_000),
        help="budgets of PPO with the privileged observation (true pose), comma-separated ('' none)",
    )
    p.add_argument("--num-envs", type=positive, default=8, help="training envs stepped in parallel in Rust")
    p.add_argument("--seed", type=count, default=0, help="training seed")
    p.add_argument(
        "--seeds",
        type=comma_list(count, "training seed"),
        default=None,
        help="several training seeds, comma-separated: every run trained with each, the table the mean over them "
        "with their range and the per-seed figures (default: --seed alone)",
    )
    p.add_argument("--eval-seed", type=seed, default=0, help="evaluation seed (trial t: seed*10007 + t)")
    p.add_argument("--trials", type=positive, default=10, help="evaluation trials")
    p.add_argument("--iterations", type=positive, default=10, help="evaluation iterations per trial")
    p.add_argument("--out", default="results/learners", help="where models and evaluation files go")
    p.add_argument(
        "--docs",
        default=None,
        help="also write the summary JSON and plots (learners_SCENARIO.json, learners_SCENARIO.png, "
        "learners_training_SCENARIO.png) to this directory, e.g. docs; none unless given",
    )
    p.add_argument("--threads", type=positive, default=1, help="torch threads")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument(
        "--reuse-models",
        action="store_true",
        help="evaluate the models already trained in --out (same settings and seed) instead of retraining",
    )
    p.add_argument(
        "--trained-only",
        action="store_true",
        help="evaluate only the models already trained in --out: a run and seed without one is left out, not "
        "trained (a table rebuilt from models trained in several sessions)",
    )


def run(args: argparse.Namespace) -> int:
    from pmet.bench.learners import benchmark_learners, default_runs

    runs = default_runs(
        args.ppo_budgets,
        args.her_algo,
        args.her_budgets,
        None if args.her_tolerance is None else args.her_tolerance * 1e-3,
        args.privileged_budgets,
    )
    benchmark_learners(
        args.scenario,
        runs,
        args.seed,
        args.eval_seed,
        args.trials,
        args.iterations,
        args.out,
        args.docs or None,
        args.threads,
        args.num_envs,
        progress=not args.quiet,
        reuse_models=args.reuse_models,
        seeds=args.seeds,
        trained_only=args.trained_only,
    )
    return 0
