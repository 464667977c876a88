"""``pmet sweep``: every agent on every scenario with every seed, one results file per run (the
file ``pmet eval`` writes for the same arguments) and a summary table; with ``--ray`` every
trial in one Ray submission."""

from __future__ import annotations

import argparse

from pmet._core import DEFAULT_MAX_PUSHES
from pmet.cli._args import (
    add_action_mode,
    add_backend_options,
    add_sealing_options,
    agent_help,
    agent_list,
    check_backend,
    check_model_action,
    comma_list,
    evaluator_key,
    positive,
    resolve_agents,
    scenario_list,
    seed,
)

HELP = "evaluate agents × scenarios × seeds (with --ray: every trial in one Ray submission)"
DESCRIPTION = (
    "evaluate every agent on every scenario with every seed; one results file per run (the "
    "file pmet eval writes for the same arguments) and a summary table, OUT/summary.md"
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--agents",
        type=agent_list,
        default="manipulation_map,random",
        help=f"comma-separated agents, each {agent_help()}",
    )
    p.add_argument(
        "--scenarios",
        type=scenario_list,
        default="peanut",
        help="comma-separated shipped scenarios or scenario JSON files",
    )
    p.add_argument(
        "--seeds",
        type=comma_list(seed, "seed"),
        default="0",
        help="comma-separated evaluation seeds; trial t uses seed*10007 + t",
    )
    p.add_argument("--trials", type=positive, default=10, help="trials per run")
    p.add_argument("--iterations", type=positive, default=10, help="iterations (goals) per trial")
    p.add_argument(
        "--max-pushes", type=positive, default=DEFAULT_MAX_PUSHES, help="pushes before an iteration is truncated"
    )
    add_action_mode(p)
    p.add_argument(
        "--push-angles",
        action="store_true",
        help="every run in PMETPushAngles-v0 (a third action component, the push angle to the normal)",
    )
    p.add_argument("--out", default="results/sweep", help="directory of the results files and summary.md")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    add_backend_options(p)
    add_sealing_options(p)


def prepare(args: argparse.Namespace) -> None:
    check_backend(args)
    evaluator_key(args)
    for ref in args.agents:
        check_model_action(ref, args.push_angles)
    resolve_agents(args, "agents", portable=args.ray is not None)


def run(args: argparse.Namespace) -> int:
    import os
    import time

    from pmet.cli._args import backend
    from pmet.evaluation.sweep import sweep

    t0 = time.perf_counter()
    paths = sweep(
        args.agents,
        args.scenarios,
        args.seeds,
        args.trials,
        args.iterations,
        args.max_pushes,
        args.action_mode,
        out=args.out,
        progress=not args.quiet,
        push_angles=args.push_angles,
        **{"backend": "local", **backend(args)},
    )
    with open(os.path.join(args.out, "summary.md")) as f:
        print(f.read(), end="")
    print(
        f"wrote {len(paths)} results files and {os.path.join(args.out, 'summary.md')} "
        f"(wall time {time.perf_counter() - t0:.1f} s, not in the files)"
    )
    return 0
