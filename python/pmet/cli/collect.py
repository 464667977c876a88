"""``pmet collect``: an agent's evaluation trials recorded as a Minari dataset, one episode per
iteration, with the reference scores of random and the map (:mod:`pmet.scale.minari`; the
``minari`` extra)."""

from __future__ import annotations

import argparse

from pmet._core import DEFAULT_MAX_PUSHES
from pmet.cli._args import (
    add_action_mode,
    agent,
    agent_help,
    count,
    positive,
    protocol,
    require_minari,
    resolve_agents,
    scenario,
    seed,
)

HELP = 'record an agent\'s evaluation trials as a Minari dataset (needs pip install "pmet[minari]")'
DESCRIPTION = (
    "record trials x iterations of an agent in the evaluation protocol (the same trial seeds) as "
    "a Minari dataset, one episode per iteration, with reference scores of random and the map"
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--dataset", required=True, help="the new dataset's Minari ID, (namespace/)name-vN")
    p.add_argument("--agent", type=agent, default="manipulation_map", help=f"the agent: {agent_help()}")
    p.add_argument("--scenario", default="peanut", type=scenario, help="a shipped scenario or a JSON file")
    p.add_argument("--trials", type=positive, default=10, help="trials recorded")
    p.add_argument("--iterations", type=positive, default=10, help="iterations (episodes) per trial")
    p.add_argument("--seed", type=seed, default=0, help="trial t uses seed*10007 + t")
    p.add_argument(
        "--max-pushes", type=positive, default=DEFAULT_MAX_PUSHES, help="pushes before an iteration is truncated"
    )
    add_action_mode(p)
    p.add_argument(
        "--reference-trials",
        type=count,
        default=10,
        help="trials of random and of the map, at seed SEED+1, for the reference scores (0: none)",
    )
    p.add_argument("--author", default=None, help="the dataset's author, in its metadata")
    p.add_argument(
        "--data-format",
        choices=["hdf5", "arrow"],
        default="hdf5",
        help="Minari's storage: HDF5 (Minari's default) or Apache Arrow (a few times smaller)",
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def prepare(args: argparse.Namespace) -> None:
    resolve_agents(args, "agent")
    require_minari()


def run(args: argparse.Namespace) -> int:
    import time

    from pmet.scale.minari import collect

    t0 = time.perf_counter()
    ds = collect(
        args.dataset,
        args.agent,
        *protocol(args),
        reference_trials=args.reference_trials,
        author=args.author,
        progress=not args.quiet,
        data_format=args.data_format,
    )
    meta = ds.storage.metadata
    print(
        f"wrote Minari dataset {args.dataset}: {ds.total_episodes} episodes, {ds.total_steps} steps "
        f"({ds.storage.data_path}; wall time {time.perf_counter() - t0:.1f} s)"
    )
    if "ref_min_score" in meta:
        print(
            f"reference scores (mean return per iteration, seed {args.seed + 1}): random {meta['ref_min_score']:.2f}, "
            f"manipulation_map {meta['ref_max_score']:.2f}"
        )
    return 0
