"""``pmet perception``: shape and localization accuracy, their degradation with noise, and
their cost (:mod:`pmet.bench.perception`)."""

from __future__ import annotations

import argparse

from pmet.cli._args import positive

HELP = "shape and localization accuracy and cost"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--seeds", type=positive, default=20, help="acquisitions per scenario")
    p.add_argument("--poses", type=positive, default=200, help="localizations per scenario")


def run(args: argparse.Namespace) -> int:
    from pmet.bench.perception import main as perception_main

    return perception_main(args.seeds, args.poses)
