"""``pmet benchmark-suite-learners``: a shape-observation learner trained on ``suite:train``
at a fixed budget and several seeds, its learning curve on validation tables and its end on
the held-out splits (:mod:`pmet.bench.suite_learners`; the ``rl`` extra)."""

from __future__ import annotations

import argparse

from pmet.cli._args import budgets, comma_list, count, millimetres, positive, seed

HELP = "train a shape-observation learner on suite:train, its validation curve and held-out scores"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--seeds", type=comma_list(count, "training seed"), default=[0, 1, 2], help="training seeds")
    p.add_argument("--algo", choices=["tqc-her", "sac-her"], default="tqc-her", help="the HER learner")
    p.add_argument("--pushes", type=positive, default=200_000, help="the fixed training budget, env steps")
    p.add_argument(
        "--checkpoints", type=budgets, default=(25_000, 50_000, 100_000, 150_000), help="the learning curve's budgets"
    )
    p.add_argument("--shape-points", type=positive, default=16, help="outline points in the observation")
    p.add_argument("--tolerance", type=millimetres, default=5.0, help="training success tolerance, mm")
    p.add_argument("--num-envs", type=positive, default=8, help="training envs stepped in parallel in Rust")
    p.add_argument("--threads", type=positive, default=1, help="torch threads")
    p.add_argument("--tables", type=positive, default=20, help="tables 0..N-1 of each split evaluated")
    p.add_argument("--iterations", type=positive, default=5, help="iterations (goals) per table")
    p.add_argument("--validation-seed", type=seed, default=1002, help="harness seed of the learning curve")
    p.add_argument("--eval-seed", type=seed, default=0, help="harness seed on test and test-novel")
    p.add_argument("--out", default="results/suite-learners", help="where the training directories go")
    p.add_argument("--board", default="results/board", help="where the results files go (pmet leaderboard)")
    p.add_argument("--docs", default=None, help="also write suite_learners.json and its plots here, e.g. docs")
    p.add_argument("--trained-only", action="store_true", help="evaluate the seeds already trained; train none")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def run(args: argparse.Namespace) -> int:
    from pmet.bench.suite_learners import benchmark_suite_learners

    benchmark_suite_learners(
        args.seeds,
        args.algo,
        args.pushes,
        args.checkpoints,
        args.shape_points,
        args.tolerance * 1e-3,
        args.num_envs,
        args.threads,
        args.tables,
        args.iterations,
        args.validation_seed,
        args.eval_seed,
        args.out,
        args.board,
        args.docs,
        args.trained_only,
        progress=not args.quiet,
    )
    return 0
