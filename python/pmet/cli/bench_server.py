"""``pmet bench-server``: the server's load benchmark, concurrent clients against in-process
stepping (:mod:`pmet.bench.server`)."""

from __future__ import annotations

import argparse

from pmet.cli._args import positive, seed

HELP = "load benchmark of the server against in-process stepping"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--clients", type=positive, default=32, help="concurrent client threads")
    p.add_argument("--steps", type=positive, default=200, help="steps per client")
    p.add_argument("--seed", type=seed, default=0, help="first env seed")
    p.add_argument("--url", default=None, help="an already running server (default: start one)")


def run(args: argparse.Namespace) -> int:
    import os

    from pmet.bench.server import main as bench_server_main

    return bench_server_main(args.clients, args.steps, args.seed, args.url, os.environ.get("PMET_TOKEN"))
