"""``pmet scenario NAME``: one scenario as JSON, with every default written out."""

from __future__ import annotations

import argparse

from pmet.cli._args import scenario

HELP = "print a scenario with every default written out"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("name", type=scenario, help="a shipped scenario or a JSON file")


def run(args: argparse.Namespace) -> int:
    import json

    from pmet.sim import load_scenario

    print(json.dumps(load_scenario(args.name), indent=2))
    return 0
