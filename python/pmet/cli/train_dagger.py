"""``pmet train-dagger``: a student network that learns to push by DAgger from a teacher agent on
a training split, saved as a directory that ``pmet eval --agent sb3:DIR`` evaluates
(:mod:`pmet.learn.dagger`; the ``rl`` extra)."""

from __future__ import annotations

import argparse

from pmet.cli._args import UsageError, agent, count, positive, positive_float, scenario

HELP = "train a student by DAgger from a teacher agent (needs the rl extra)"


def add_arguments(p: argparse.ArgumentParser) -> None:
    from pmet.learn.dagger import DEFAULT_ROUNDS, DEFAULT_TEACHER

    p.add_argument("--teacher", type=agent, default=DEFAULT_TEACHER, help="the agent that labels every push")
    p.add_argument("--scenario", type=scenario, default="suite:train", help="the training split or scenario")
    p.add_argument(
        "--rounds",
        default=DEFAULT_ROUNDS,
        help="comma-separated TRIALS:BETA, the teacher pushing with probability BETA (the first BETA is 1)",
    )
    p.add_argument("--shape-points", type=count, default=16, help="outline points the student sees")
    p.add_argument("--history", type=count, default=8, help="the trial's last pushes the student sees (0: none)")
    p.add_argument(
        "--evidence",
        type=count,
        default=0,
        help="outline places at which the student sees the whole trial's pushes as the response (0: none)",
    )
    p.add_argument(
        "--evidence-dropout",
        type=float,
        default=0.0,
        help="probability that a fitted input's evidence is the trial's start instead, in [0, 1) (0: none)",
    )
    p.add_argument("--seed", type=count, default=0, help="network, minibatch and collection seed")
    p.add_argument("--epochs", type=positive, default=40, help="passes over the dataset after each round")
    p.add_argument("--batch-size", type=positive, default=256, help="inputs per gradient step")
    p.add_argument("--learning-rate", type=positive_float, default=1e-3, help="Adam's step size")
    p.add_argument("--workers", type=positive, default=1, help="processes collecting trials (same result for any)")
    p.add_argument("--out", default=None, help="output directory (default results/dagger-SCENARIO-seedN)")


def prepare(args: argparse.Namespace) -> None:
    from pmet.learn.dagger import check_dropout, parse_rounds

    try:
        parse_rounds(args.rounds)
        check_dropout(args.evidence_dropout, args.shape_points, args.history, args.evidence)
    except Exception as e:  # noqa: BLE001 - InvalidArgumentError, as a usage error
        raise UsageError(str(e)) from None


def run(args: argparse.Namespace) -> int:
    from pmet.learn.dagger import train_dagger

    out = args.out or f"results/dagger-{args.scenario.replace(':', '-')}-seed{args.seed}"
    meta = train_dagger(
        out,
        args.scenario,
        args.teacher.text,
        args.rounds,
        args.shape_points,
        args.history,
        args.seed,
        args.epochs,
        args.batch_size,
        args.learning_rate,
        workers=args.workers,
        evidence=args.evidence,
        evidence_dropout=args.evidence_dropout,
    )
    print(f"{meta['pushes_total']} pushes in {len(meta['rounds'])} rounds, {meta['wall_time_s']} s: {out}")
    print(f"evaluate it with: pmet eval --agent sb3:{out} --scenario suite:validation --tables 20")
    return 0
