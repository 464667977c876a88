"""``pmet train ALGO``: train PPO, SAC+HER or TQC+HER (Stable-Baselines3; the ``rl`` extra) on
one env or on the native vector env, saved as a directory that ``pmet eval --agent sb3:DIR``
evaluates (:mod:`pmet.learn`)."""

from __future__ import annotations

import argparse
import json

from pmet.cli._args import (
    add_observation_arguments,
    budgets,
    count,
    millimetres,
    observation_kwargs,
    positive,
    scenario,
)

HELP = 'train PPO, SAC+HER or TQC+HER (needs pip install "pmet[rl]")'


def hyperparam(text: str):
    """argparse type: ``KEY=VALUE``, the value JSON (``gamma=0.98``, ``policy_kwargs={"net_arch":
    [64, 64]}``) or else a string."""
    key, sep, value = text.partition("=")
    if not sep or not key.isidentifier():
        raise argparse.ArgumentTypeError(f"must be KEY=VALUE, got {text!r}")
    try:
        return key, json.loads(value)
    except ValueError:
        return key, value


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("algo", choices=["ppo", "sac-her", "tqc-her"], help="the learner")
    p.add_argument("--scenario", default="peanut", type=scenario, help="a shipped scenario or a JSON file")
    p.add_argument("--pushes", type=positive, default=None, help="budget in env steps (default: 50000 ppo, 25000 HER)")
    p.add_argument("--seed", type=count, default=0, help="training seed (torch, numpy, the first trial)")
    p.add_argument("--out", default=None, help="output directory (default results/ALGO-SCENARIO-seedN)")
    p.add_argument("--threads", type=positive, default=1, help="torch threads")
    p.add_argument(
        "--num-envs", type=positive, default=1, help="envs stepped in parallel in Rust (1: SB3's DummyVecEnv)"
    )
    p.add_argument("--privileged", action="store_true", help="add the true pose to the observation")
    p.add_argument(
        "--success-tolerance",
        type=millimetres,
        default=None,
        help="training success tolerance, mm (default: the scenario's 1 mm)",
    )
    p.add_argument(
        "--checkpoints",
        type=budgets,
        default=(),
        help="also save the model at these budgets, comma-separated (model-N.zip)",
    )
    p.add_argument(
        "--shaping-gamma",
        type=float,
        default=None,
        help="the dense reward's shaping discount (the env's shaping_gamma; default: the env's, 1)",
    )
    p.add_argument(
        "--hyperparams",
        type=hyperparam,
        nargs="+",
        default=(),
        metavar="KEY=VALUE",
        help="override the learner's default hyperparameters (pmet.learn.algos; values in JSON), as rl-zoo's "
        "--hyperparams: e.g. gamma=0.98 n_steps=512",
    )
    p.add_argument(
        "--init-from",
        default=None,
        metavar="MODEL",
        help="continue the model of this training directory (same algo) for --pushes more, at this run's settings: "
        "a curriculum stage; a HER learner's buffer rewards are recomputed at the new tolerance",
    )
    add_observation_arguments(p)


def run(args: argparse.Namespace) -> int:
    from pmet.learn.training import train

    out = args.out or f"results/{args.algo.replace('-', '_')}-{args.scenario.replace(':', '-')}-seed{args.seed}"
    pushes = args.pushes or (50_000 if args.algo == "ppo" else 25_000)
    train(
        args.algo,
        args.scenario,
        pushes,
        args.seed,
        out,
        args.threads,
        args.num_envs,
        args.privileged,
        None if args.success_tolerance is None else args.success_tolerance * 1e-3,
        checkpoints=[c for c in args.checkpoints if c < pushes],
        init_from=args.init_from,
        params=dict(args.hyperparams) or None,
        env_kwargs=observation_kwargs(args, shaping_gamma=args.shaping_gamma),
    )
    angles = " --push-angles" if args.push_angles else ""
    print(f"evaluate it with: pmet eval --agent sb3:{out} --scenario {args.scenario}{angles}")
    return 0
