"""``pmet bench-sweep``: a sweep on 1 Ray worker against 2, side by side, checked to write the
local run's files, and Ray's cost per task (:mod:`pmet.bench.scaleout`; the ``ray`` extra)."""

from __future__ import annotations

import argparse

from pmet.cli._args import agent_list, comma_list, positive, require_ray, resolve_agents, scenario_list, seed

HELP = "a sweep on 1 Ray worker against 2, side by side, and Ray's cost per task (needs pmet[ray])"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--agents", type=agent_list, default="manipulation_map,random", help="the sweep's agents")
    p.add_argument("--scenarios", type=scenario_list, default="peanut,kidney", help="its scenarios")
    p.add_argument("--seeds", type=comma_list(seed, "seed"), default="0,1", help="its evaluation seeds")
    p.add_argument("--trials", type=positive, default=10, help="trials per run")
    p.add_argument("--iterations", type=positive, default=10, help="iterations per trial")
    p.add_argument("--rounds", type=positive, default=2, help="rounds of both sides, the order reversing")
    p.add_argument("--tasks", type=positive, default=2000, help="no-op tasks of the per-task cost")


def prepare(args: argparse.Namespace) -> None:
    resolve_agents(args, "agents", portable=True)  # the Ray workers load them again
    require_ray()


def run(args: argparse.Namespace) -> int:
    from pmet.bench.scaleout import main as bench_sweep

    bench_sweep(args.agents, args.scenarios, args.seeds, args.trials, args.iterations, args.rounds, args.tasks)
    return 0
