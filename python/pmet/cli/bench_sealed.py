"""``pmet bench-sealed``: what running the agent in a process of its own costs: one push's round
trip, a trial's fresh child, and an evaluation sealed against in process (:mod:`pmet.bench.sealed`)."""

from __future__ import annotations

import argparse

from pmet.cli._args import agent, positive, scenario

HELP = "benchmark the sealed evaluation against the in-process path"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--calls", type=positive, default=2000, help="pushes timed for the round trip")
    p.add_argument("--agent", type=agent, default="manipulation_map", help="the agent of the evaluation timed")
    p.add_argument("--scenario", type=scenario, default="peanut", help="its scenario")
    p.add_argument("--trials", type=positive, default=10, help="its trials")
    p.add_argument("--iterations", type=positive, default=10, help="its iterations")
    p.add_argument("--repeats", type=positive, default=3, help="evaluations of each path, alternating")


def run(args: argparse.Namespace) -> int:
    from pmet.bench.sealed import main

    return main(args.calls, args.agent.text, args.scenario, args.trials, args.iterations, args.repeats)
