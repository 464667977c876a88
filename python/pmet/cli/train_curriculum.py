"""``pmet train-curriculum ALGO``: one learner trained through stages of success tolerance, each
stage continuing the last and saved to ``OUT/stage-K``, with the training curves of all stages
(:mod:`pmet.learn`; the ``rl`` extra)."""

from __future__ import annotations

import argparse

from pmet.cli._args import (
    UsageError,
    add_observation_arguments,
    agent,
    count,
    observation_kwargs,
    positive,
    positive_float,
    scenario,
    stages,
)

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
    g = p.add_argument_group("demonstrations (tqc-her; pmet.learn.demos)")
    g.add_argument(
        "--demos",
        type=positive,
        default=None,
        metavar="TRIALS",
        help="learn from the teacher's pushes on TRIALS training trials too (their pushes count in the budget)",
    )
    g.add_argument("--teacher", type=agent, default=None, help="the agent that demonstrates (default DAgger's)")
    g.add_argument("--bc-weight", type=positive_float, default=None, help="the cloning term's weight (default 1)")
    g.add_argument(
        "--q-filter", action="store_true", help="clone only the pushes the critic rates above the actor's own"
    )
    g.add_argument("--workers", type=positive, default=1, help="processes collecting the demonstrations")


def prepare(args: argparse.Namespace) -> None:
    """Refuse the demonstration options without ``--demos``, or for a learner or observation they
    do not fit; keep the :class:`~pmet.learn.demos.DemoSettings` as ``args.demo_settings``."""
    from pmet.learn.demos import DemoSettings

    args.demo_settings = None
    if args.demos is None:
        extra = [
            flag
            for flag, on in (
                ("--teacher", args.teacher is not None),
                ("--bc-weight", args.bc_weight is not None),
                ("--q-filter", args.q_filter),
                ("--workers", args.workers != 1),
            )
            if on
        ]
        if extra:
            raise UsageError(f"{', '.join(extra)} needs --demos")
        return
    if args.algo != "tqc-her":
        raise UsageError(f"--demos is for tqc-her, not {args.algo}")
    if args.history or args.push_angles:
        raise UsageError(
            f"--demos has no history and two action components, not --history {args.history}"
            + (" with --push-angles" if args.push_angles else "")
        )
    if args.num_tables:
        raise UsageError(f"--demos draws its trials from the whole split, not --num-tables {args.num_tables}")
    from pmet.agents.registry import AgentSpecError, resolve_agent

    kw: dict = {} if args.teacher is None else {"teacher": args.teacher.text}
    if args.bc_weight is not None:
        kw["bc_weight"] = args.bc_weight
    args.demo_settings = DemoSettings(args.demos, q_filter=args.q_filter, **kw)
    teacher = args.demo_settings.teacher
    try:  # the default's file is relative to the working directory: found before any work
        resolved = resolve_agent(teacher)
    except AgentSpecError as e:
        raise UsageError(f"--teacher {teacher}: {e}") from None
    if resolved.privileged:
        raise UsageError(f"--teacher {teacher}: a privileged agent reads the truth, which a demonstration may not")


def run(args: argparse.Namespace) -> int:
    import os

    from pmet.learn.training import train_stages
    from pmet.plots import training_curves

    name = args.scenario.replace(":", "-")
    out = args.out or f"results/{args.algo.replace('-', '_')}-curriculum-{name}-seed{args.seed}"
    demos = None
    if args.demo_settings is not None:
        from pmet.learn.demos import collect_demonstrations

        print(f"collecting {args.demos} trials of {args.demo_settings.teacher} on {args.scenario}", flush=True)
        demos = collect_demonstrations(args.demo_settings, args.scenario, args.seed, args.shape_points, args.workers)
        print(f"demonstrations: {demos.record['pushes']} pushes, the teacher at {demos.record['teacher_score']}")
    metas = train_stages(
        args.algo,
        args.stages,
        args.scenario,
        args.seed,
        out,
        args.threads,
        args.num_envs,
        env_kwargs=observation_kwargs(args),
        demos=demos,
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
