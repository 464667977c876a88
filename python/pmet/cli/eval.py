"""``pmet eval``: the seeded evaluation of one agent in the paper's protocol, written as a
results JSON file, with a table of the tolerance ladder and, if asked, its plots."""

from __future__ import annotations

import argparse
import os

from pmet.cli._args import (
    UsageError,
    add_backend_options,
    add_protocol_options,
    add_sealing_options,
    agent,
    agent_help,
    check_backend,
    check_model_action,
    evaluator_key,
    protocol,
    resolve_agents,
)

HELP = "evaluate an agent in the paper's protocol"
DESCRIPTION = HELP


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--agent", type=agent, default="manipulation_map", help=f"the agent: {agent_help()}")
    p.add_argument(
        "--output",
        default=None,
        help="results JSON (default: results/eval-AGENT-SCENARIO-TRIALSxITERATIONS-seedSEED.json)",
    )
    p.add_argument("--plot", default=None, help="also write the learning curve and ladder to this PNG")
    p.add_argument(
        "--map-plot",
        default=None,
        help="also write the final manipulation map as T glyphs to this PNG (map agents)",
    )
    add_protocol_options(p)
    p.add_argument(
        "--push-angles",
        action="store_true",
        help="evaluate in PMETPushAngles-v0, the angled action (a push angle to the normal as a third component), "
        "the leaderboard's own track",
    )
    add_backend_options(p)
    add_sealing_options(p)
    p.add_argument(
        "--remote",
        default=None,
        metavar="URL",
        help="play the trials of an evaluation server (pmet serve --evaluate) at URL with this agent, in this "
        "process; the server fixes the protocol and writes the results file",
    )
    p.add_argument("--token", default=None, help="the client token the evaluation server gave (--remote)")


def prepare(args: argparse.Namespace) -> None:
    if args.remote is not None:
        if not args.token:
            raise UsageError("argument --remote: needs --token T, the client token of the evaluation server")
        if args.push_angles:
            raise UsageError(
                "argument --push-angles: not with --remote, where the evaluation server fixes the action space "
                "(pmet serve --evaluate ... --push-angles)"
            )
        resolve_agents(args, "agent", sealing=_in_process())
        return
    check_backend(args)
    protocol(args)  # refuse a split without --tables (or --tables without one) before any work
    evaluator_key(args)
    check_model_action(args.agent, args.push_angles)
    resolve_agents(args, "agent", portable=args.ray is not None)


def _in_process():
    from pmet.evaluation.runner import Sealing

    return Sealing("in-process")


def run(args: argparse.Namespace) -> int:
    if args.remote is not None:
        from pmet.evaluation.served import run_remote

        n = run_remote(args.agent, args.remote, args.token, progress=not args.quiet)
        print(f"played {n} trial(s) of the evaluation at {args.remote}; its server writes the results file")
        return 0
    from pmet.agents import agent_label
    from pmet.cli._args import backend
    from pmet.evaluation.protocol import results_name
    from pmet.evaluation.report import print_table
    from pmet.evaluation.runner import evaluate

    out = args.output or os.path.join(
        "results",
        results_name(agent_label(args.agent), *protocol(args), push_angles=args.push_angles),
    )
    r = evaluate(
        args.agent,
        *protocol(args),
        output=out,
        progress=not args.quiet,
        push_angles=args.push_angles,
        **backend(args),
    )
    print_table(r)
    print(f"wrote {out} (wall time {r['wall_time']:.1f} s, not in the file)")
    if args.plot:
        from pmet.plots import learning_curve

        learning_curve(r, args.plot)
        print(f"wrote {args.plot}")
    if args.map_plot and r.get("final_map") is not None:
        _map_plot(r, args)
    return 0


def _map_plot(r: dict, args: argparse.Namespace) -> None:
    """The final map as T glyphs, and its mean rotation per millimetre pushed by region."""
    import numpy as np

    from pmet.plots import manipulation_map

    manipulation_map(
        r["final_map"],
        r["final_control_points"],
        args.map_plot,
        title=f"final map, {args.scenario}, trial {args.trials}",
    )
    print(f"wrote {args.map_plot}")
    m = r["final_map"]
    x = m.push_points[:, 0]
    rot = np.degrees(np.abs(m.q[:, 2]) * 1e-3)  # degrees per millimetre pushed
    parts = [("x < -20 mm", x < -0.02), ("|x| < 20 mm", np.abs(x) < 0.02), ("x > 20 mm", x > 0.02)]
    print(
        "final map, mean |rotation| per mm pushed (model frame): "
        + ", ".join(f"{name}: {rot[sel].mean():.3f} deg/mm" for name, sel in parts if sel.any())
    )
