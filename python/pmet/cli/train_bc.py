"""``pmet train-bc``: behaviour cloning from a Minari dataset written by ``pmet collect``
(:mod:`pmet.learn.bc`; the ``minari`` and ``rl`` extras), saved as a directory that ``pmet eval
--agent sb3:DIR`` evaluates."""

from __future__ import annotations

import argparse

from pmet.cli._args import count, positive, positive_float, require_minari

HELP = "behaviour cloning from a Minari dataset of pmet collect (needs the minari and rl extras)"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--dataset", required=True, help="a Minari dataset ID written by pmet collect")
    p.add_argument("--out", default=None, help="output directory (default results/bc-DATASET)")
    p.add_argument("--epochs", type=positive, default=200, help="passes over the training transitions")
    p.add_argument("--seed", type=count, default=0, help="torch, numpy and the held-out trials")
    p.add_argument("--batch-size", type=positive, default=256, help="transitions per gradient step")
    p.add_argument("--learning-rate", type=positive_float, default=1e-3, help="Adam's step size")
    p.add_argument("--threads", type=positive, default=1, help="torch threads")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def prepare(args: argparse.Namespace) -> None:
    require_minari()


def run(args: argparse.Namespace) -> int:
    from pmet.learn.bc import train_bc

    out = args.out or "results/bc-" + "".join(c if c.isalnum() or c in "-_." else "_" for c in args.dataset)
    train_bc(
        args.dataset,
        out,
        args.epochs,
        args.seed,
        args.batch_size,
        args.learning_rate,
        threads=args.threads,
        progress=not args.quiet,
    )
    print(f"evaluate it with: pmet eval --agent sb3:{out} --seed SEED (a seed whose trials the dataset does not hold)")
    return 0
