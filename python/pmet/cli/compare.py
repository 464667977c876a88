"""``pmet compare A B``: two agents evaluated on the same trial seeds, and their paired
difference in pushes to goal and on each tolerance of the ladder, with 95% CIs."""

from __future__ import annotations

import argparse

from pmet.cli._args import (
    add_protocol_options,
    add_sealing_options,
    agent,
    agent_help,
    backend,
    check_model_action,
    evaluator_key,
    protocol,
    resolve_agents,
)

HELP = "compare two agents"
DESCRIPTION = HELP


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("a", type=agent, help=f"the first agent: {agent_help()}")
    p.add_argument("b", type=agent, help="the second agent, the same forms (the difference is a − b)")
    p.add_argument(
        "--push-angles",
        default="none",
        choices=["none", "a", "b", "both"],
        help="which agents run in the angled action's env (PMETPushAngles-v0): the same tables and seeds, "
        "another action space; default none",
    )
    add_protocol_options(p)
    add_sealing_options(p)


def prepare(args: argparse.Namespace) -> None:
    protocol(args)  # refuse a split without --tables (or --tables without one) before any work
    evaluator_key(args)
    check_model_action(args.a, args.push_angles in ("a", "both"))
    check_model_action(args.b, args.push_angles in ("b", "both"))
    resolve_agents(args, "a")
    resolve_agents(args, "b")


def run(args: argparse.Namespace) -> int:
    from pmet.agents import agent_label
    from pmet.evaluation.compare import ladder_difference, paired_difference
    from pmet.evaluation.report import print_table
    from pmet.evaluation.runner import evaluate

    docs = []
    for which, a in (("a", args.a), ("b", args.b)):
        angled = args.push_angles in (which, "both")
        r = evaluate(a, *protocol(args), progress=not args.quiet, push_angles=angled, **backend(args))
        print_table(r)
        docs.append(r)
    a, b = agent_label(args.a), agent_label(args.b)
    if args.push_angles in ("a", "b"):
        angled, normal = (a, b) if args.push_angles == "a" else (b, a)
        print(
            f"note: the action spaces differ: {angled} pushed at angles to the normal (PMETPushAngles-v0), "
            f"{normal} along it (PMETPush-v0); the tables, start poses and goals are the same"
        )
    d = paired_difference(docs[0], docs[1], args.seed)
    lo, hi = d["ci95"]
    lanes = [f"{doc['agent']} is privileged (given the ground truth)" for doc in docs if doc.get("privileged")]
    if lanes:
        print("note: " + "; ".join(lanes) + ": it is ranked apart, not against the agents that see estimates only")
    print(
        f"paired difference of mean pushes to goal ({a} − {b}; a miss counts as the budget of "
        f"{args.max_pushes}) over {len(d['per_trial'])} trials: {d['mean_difference']:.2f} (95% CI {lo:.2f} to {hi:.2f})"
    )
    print(
        f"paired differences ({a} − {b}) on each tolerance, 95% CI over trials: the share of iterations "
        "reaching it, and the pushes to reach it:"
    )
    for rung in ladder_difference(docs[0], docs[1], args.seed):
        lo, hi = rung["ci95"]
        plo, phi = rung["pushes_ci95"]
        print(
            f"  {rung['tolerance_mm']:>3} mm: {rung['mean_difference']:+.0%} ({lo:+.0%} to {hi:+.0%}); "
            f"{rung['pushes_difference']:+.2f} pushes ({plo:+.2f} to {phi:+.2f})"
        )
    return 0
