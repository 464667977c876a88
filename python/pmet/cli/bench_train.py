"""``pmet bench-train``: PPO's training pushes per second, one Gymnasium env against the native
vector env, in alternating chunks (:mod:`pmet.bench.train`; the ``rl`` extra)."""

from __future__ import annotations

import argparse

from pmet.cli._args import count, positive, scenario

HELP = "PPO training pushes/s: one env against the native vector env"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--scenario", default="peanut", type=scenario, help="a shipped scenario or a JSON file")
    p.add_argument("--num-envs", type=positive, default=8, help="envs of the vector side")
    p.add_argument("--pushes", type=positive, default=16_384, help="training pushes per side")
    p.add_argument("--chunk", type=positive, default=4096, help="pushes per alternating chunk")
    p.add_argument("--seed", type=count, default=0, help="training seed")
    p.add_argument("--threads", type=positive, default=1, help="torch threads")


def run(args: argparse.Namespace) -> int:
    from pmet.bench.train import main as bench_train

    bench_train(args.scenario, args.num_envs, args.pushes, args.chunk, args.seed, args.threads)
    return 0
