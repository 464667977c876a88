"""``pmet train-curriculum ALGO``: one learner trained through stages of success tolerance, each
stage continuing the last and saved to ``OUT/stage-K``, with the training curves of all stages
(:mod:`pmet.learn`; the ``rl`` extra)."""

from __future__ import annotations

import argparse

from pmet.cli._args import add_observation_arguments, count, observation_kwargs, positive, scenario, stages

HELP = "train one learner through stages of success tolerance (needs the rl extra)"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("algo", choices=["ppo", "sac-her", "tqc-her"], help="the learner")
    p.add_argument(
        "--stages",
        type=stages,
        default="5:40000,2:30000,1:30000",
        help="comma-separated TOLERANCE_MM:PUSHES, trained in order, each stage saved to OUT/stage-K",
    )
    p.add_argument("--scenario", default="peanut", type=scenario, help="a shipped scenario or a JSON file")
    p.add_argument("--seed", type=count, default=0, help="training seed")
    p.add_argument("--num-envs", type=positive, default=8, help="training envs stepped in parallel in Rust")
    p.add_argument("--threads", type=positive, default=1, help="torch threads")
    p.add_argument("--out", default=None, help="output directory (default results/ALGO-curriculum-SCENARIO-seedN)")
    add_observation_arguments(p)


def run(args: argparse.Namespace) -> int:
    import os

    from pmet.learn.training import train_stages
    from pmet.plots import training_curves

    name = args.scenario.replace(":", "-")
    out = args.out or f"results/{args.algo.replace('-', '_')}-curriculum-{name}-seed{args.seed}"
    metas = train_stages(
        args.algo,
        args.stages,
        args.scenario,
        args.seed,
        out,
        args.threads,
        args.num_envs,
        env_kwargs=observation_kwargs(args),
    )
    for k, m in enumerate(metas):
        print(
            f"stage {k + 1}: tolerance {m['success_tolerance']} m, {m['pushes_this_run']} pushes "
            f"({m['pushes_done']} in all), {m['wall_time_s']} s: {out}/stage-{k + 1}"
        )
    curves = {
        f"stage {k + 1}, {m['success_tolerance'] * 1e3:g} mm": os.path.join(out, f"stage-{k + 1}", "curve.csv")
        for k, m in enumerate(metas)
    }
    training_curves(curves, os.path.join(out, "curves.png"), window=200, tolerances=(1, 2, 5), log=False)
    print(f"wrote {out}/curves.png (episodes reaching 1, 2 and 5 mm against training pushes)")
    angles = " --push-angles" if args.push_angles else ""
    print(f"evaluate a stage with: pmet eval --agent sb3:{out}/stage-{len(metas)} --scenario {args.scenario}{angles}")
    return 0
