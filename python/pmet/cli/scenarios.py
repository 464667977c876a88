"""``pmet scenarios``: the shipped scenarios, one line each with its description."""

from __future__ import annotations

import argparse

HELP = "list the shipped scenarios"


def run(args: argparse.Namespace) -> int:
    from pmet.sim import load_scenario, scenarios

    for name in scenarios():
        print(f"{name:22} {load_scenario(name)['description']}")
    return 0
