"""``pmet ship-model RUN --out models/NAME [--results FILE ...]``: copy a training run's final
model out of ``results/`` (what ``sb3:`` loads: ``model.zip``, ``meta.json``, the observation
statistics) and write its model card, with the figures of the given evaluations of it."""

from __future__ import annotations

import argparse

HELP = "copy a trained model to a shipped directory with its model card"
DESCRIPTION = (
    "copy the final model of training run RUN (pmet train --out RUN) to --out, without its replay "
    "buffer, and write README.md: the training command, budget, seeds, wall time, reward version, "
    "versions and the figures of the --results files (evaluations of this model)"
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("run", help="the training directory")
    p.add_argument("--out", required=True, help="the shipped model's directory, e.g. models/ppo-peanut-seed0")
    p.add_argument("--results", nargs="*", default=[], help="results files of evaluations of this model")
    p.add_argument("--name", default=None, help="the model's name in its card (default: --out's last part)")
    p.add_argument(
        "--checkpoint",
        default=None,
        help="ship the run's checkpoint RUN/model-C.zip instead of its final model (e.g. r1, a DAgger "
        "round chosen on validation); the card says so",
    )


def run(args: argparse.Namespace) -> int:
    from pmet.learn.card import ship_model

    card = ship_model(args.run, args.out, args.results, args.name, args.checkpoint)
    print(f"wrote {args.out} and its card {card}")
    return 0
