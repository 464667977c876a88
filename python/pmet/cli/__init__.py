"""The ``pmet`` command line: one module per command, found through :data:`COMMANDS`.

- ``pmet eval``: the seeded evaluation of an agent in the paper's protocol (the README's main
  job: the manipulation-map baseline on ``peanut``, 10 trials × 10 iterations).
- ``pmet compare A B``: two agents on the same seeds, the paired difference with a CI.
- ``pmet compare-results A.json ... --minus B.json ...``: existing results files pooled over
  seeds and paired, by iteration and within a trial, with CIs (nothing is run).
- ``pmet keygen PATH``: an evaluator key, for private seeds and tables (``--secret``), or with
  ``--signing`` a key pair that signs results files (``--sign``).
- ``pmet verify FILE``: check a results file and re-run its evaluation for the same bytes.
- ``pmet sweep``: agents × scenarios × seeds, one results file per run and a summary table;
  with ``--ray`` (also on ``pmet eval``) the trials run as Ray tasks (:mod:`pmet.scale.ray`).
- ``pmet train ppo|sac-her|tqc-her``: train a Stable-Baselines3 learner (the ``rl`` extra;
  :mod:`pmet.learn`), on one env or on the native vector env (``--num-envs``).
- ``pmet train-dagger``: a student network that learns from a teacher agent by DAgger
  (:mod:`pmet.learn.dagger`; the ``rl`` extra).
- ``pmet ship-model RUN --out models/NAME``: a trained model out of ``results/`` with its model
  card (:mod:`pmet.learn.card`).
- ``pmet bench-train``: PPO's training pushes per second, one env against the vector env.
- ``pmet benchmark-learners``: train the learners at their budgets and compare them, random and
  the baseline, on the tolerance ladder.
- ``pmet bench-sweep``: a sweep on 1 Ray worker against 2, and Ray's cost per task.
- ``pmet collect``: an agent's evaluation trials as a Minari dataset; ``pmet train-bc``:
  behaviour cloning from one (:mod:`pmet.scale.minari`).
- ``pmet demo``: a demonstration series of pushes on a scenario.
- ``pmet bench``: physics cost and the small-push overshoot, printed as figures.
- ``pmet perception``: shape and localization accuracy, noise degradation, cost.
- ``pmet serve``: the HTTP/JSON environment server (gym-http-api v1 compatible).
- ``pmet bench-server``: its load benchmark against in-process stepping.
- ``pmet scenarios`` / ``pmet scenario NAME``: list the shipped scenarios / print one in full.

A command module has a docstring, ``HELP`` (its one line in ``pmet --help``), optionally
``DESCRIPTION`` (the top of ``pmet CMD --help``), ``add_arguments(parser)``, optionally
``prepare(args)`` (the checks after parsing: load the agents once, refuse a missing extra; it
raises :class:`~pmet.cli._args.UsageError` or :class:`~pmet.agents.AgentSpecError`) and
``run(args) -> int``. Its top level imports argparse and the argument types only, so that
``pmet --help`` imports no learner; ``run`` imports what the command needs.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
from types import ModuleType
from typing import Dict, Optional, Sequence, Tuple

from pmet.cli._args import FORMATTER, ArgumentParser, UsageError, installed

__all__ = ["COMMANDS", "build_parser", "main"]

COMMANDS: Dict[str, str] = {
    "eval": "pmet.cli.eval",
    "compare": "pmet.cli.compare",
    "compare-results": "pmet.cli.compare_results",
    "leaderboard": "pmet.cli.leaderboard",
    "keygen": "pmet.cli.keygen",
    "verify": "pmet.cli.verify",
    "sweep": "pmet.cli.sweep",
    "bench-sweep": "pmet.cli.bench_sweep",
    "collect": "pmet.cli.collect",
    "train-bc": "pmet.cli.train_bc",
    "demo": "pmet.cli.demo",
    "bench": "pmet.cli.bench",
    "perception": "pmet.cli.perception",
    "serve": "pmet.cli.serve",
    "bench-server": "pmet.cli.bench_server",
    "bench-sealed": "pmet.cli.bench_sealed",
    "train-prior": "pmet.cli.train_prior",
    "benchmark-agents": "pmet.cli.benchmark_agents",
    "train": "pmet.cli.train",
    "train-curriculum": "pmet.cli.train_curriculum",
    "train-dagger": "pmet.cli.train_dagger",
    "ship-model": "pmet.cli.ship_model",
    "bench-train": "pmet.cli.bench_train",
    "benchmark-learners": "pmet.cli.benchmark_learners",
    "benchmark-suite": "pmet.cli.benchmark_suite",
    "benchmark-suite-learners": "pmet.cli.benchmark_suite_learners",
    "choose-lookahead": "pmet.cli.choose_lookahead",
    "scenarios": "pmet.cli.scenarios",
    "scenario": "pmet.cli.scenario",
}
"""Command name → the module that defines it, in the order of ``pmet --help``."""

_installed = installed  # the old name, which the tests use


def build_parser() -> Tuple[argparse.ArgumentParser, Dict[str, ModuleType]]:
    """The ``pmet`` parser, a subparser per :data:`COMMANDS` entry, and the command modules."""
    ap = ArgumentParser(prog="pmet", description="PMET pushing-table simulator", formatter_class=FORMATTER)
    sub = ap.add_subparsers(dest="cmd", required=True)
    modules = {}
    for name, path in COMMANDS.items():
        mod = importlib.import_module(path)
        p = sub.add_parser(
            name, help=mod.HELP, description=getattr(mod, "DESCRIPTION", None), formatter_class=FORMATTER
        )
        add_arguments = getattr(mod, "add_arguments", None)
        if add_arguments is not None:
            add_arguments(p)
        modules[name] = mod
    return ap, modules


def _harden_path() -> None:
    """Take the working directory off the harness's import path (``python -m pmet`` puts it
    first), and import ahead what the harness imports lazily (the progress bar): an agent
    running beside the harness must not be able to plant a module there that the harness then
    imports. An agent named ``module:factory`` is still imported from the working directory,
    by the agent's own process (sealed) or by :mod:`pmet.agents.registry` (in process)."""
    cwd = os.getcwd()
    sys.path[:] = [p for p in sys.path if p not in ("", ".", cwd)]
    try:
        import tqdm.auto  # noqa: F401
    except ImportError:  # pragma: no cover
        pass


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Run ``pmet`` with ``argv`` (default: the process's arguments); returns the exit status. A
    usage error, an agent that does not load or a refused argument is one line on stderr and
    status 2, before any work or file."""
    from pmet.agents.registry import AgentSpecError
    from pmet.errors import PmetError
    from pmet.evaluation.provenance import set_cli_argv

    _harden_path()
    argv = list(sys.argv[1:] if argv is None else argv)
    set_cli_argv(argv)
    ap, modules = build_parser()
    args = ap.parse_args(argv)
    mod = modules[args.cmd]
    prepare = getattr(mod, "prepare", None)
    try:
        if prepare is not None:
            prepare(args)
    except (UsageError, AgentSpecError) as e:
        ap.exit(2, f"{ap.prog} {args.cmd}: error: {e}\n")
    try:
        return mod.run(args)
    except AgentSpecError as e:  # an agent that only loads in the workers (--ray), as at prepare
        ap.exit(2, f"{ap.prog} {args.cmd}: error: {e}\n")
    except PmetError as e:
        print(f"pmet: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
