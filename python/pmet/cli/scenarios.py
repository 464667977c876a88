"""``pmet scenarios``: the shipped scenarios, one line each with its description."""

from __future__ import annotations

import argparse

HELP = "list the shipped scenarios"


def run(args: argparse.Namespace) -> int:
    import pmet

    for name in pmet.scenarios():
        print(f"{name:22} {pmet.load_scenario(name)['description']}")
    return 0
