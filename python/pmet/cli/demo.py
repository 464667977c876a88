"""``pmet demo``: a demonstration series of random pushes on a scenario, one line per push
(status, travel, pose change, force, robot and wall time), optionally saved as JSON."""

from __future__ import annotations

import argparse

from pmet.cli._args import positive, scenario, seed

HELP = "a demonstration series of pushes"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--scenario", default="peanut", type=scenario, help="a shipped scenario or a JSON file")
    p.add_argument("--seed", type=seed, default=0, help="table seed")
    p.add_argument("--pushes", type=positive, default=10, help="number of pushes")
    p.add_argument("--output", default=None, help="write the pushes as JSON to this file")


def run(args: argparse.Namespace) -> int:
    import json

    import numpy as np

    from pmet._core import __version__
    from pmet.sim import Sim

    sim = Sim(args.scenario, seed=args.seed)
    rng = np.random.default_rng(args.seed)
    print(
        f"pmet {__version__}: {args.pushes} pushes on '{args.scenario}' (seed {args.seed}), "
        f"{sim.mass * 1e3:.0f} g, {len(sim.support_cells()['x'])} support cells"
    )
    print(
        f"{'#':>3} {'u':>5} {'len mm':>7} {'status':>10} {'travel mm':>9} {'dx mm':>7} {'dy mm':>7} "
        f"{'dth deg':>8} {'F mean N':>8} {'robot s':>7} {'wall ms':>7}"
    )
    rows = []
    for k in range(args.pushes):
        u = float(rng.uniform(0, 1))
        length = float(rng.choice([0.002, 0.005, 0.01, 0.02]))
        r = _push(sim, k, u, length)
        rows.append(
            {
                "u": u,
                "length": length,
                "status": r.status,
                "delta_table": r.delta_table.tolist(),
                "robot_time": r.robot_time,
            }
        )
        if not r.object_in_workspace:
            print("object left the workspace; stopping")
            break
    x, y, th = sim.object_pose
    print(
        f"final pose: x={x * 1e3:.2f} mm  y={y * 1e3:.2f} mm  theta={np.degrees(th):.2f} deg; "
        f"robot time {sim.robot_time:.2f} s"
    )
    if args.output:
        with open(args.output, "w") as f:
            json.dump({"scenario": args.scenario, "seed": args.seed, "pushes": rows}, f, indent=2)
        print(f"wrote {args.output}")
    return 0


def _push(sim, k: int, u: float, length: float):
    """Push ``length`` at outline parameter ``u``, print its line and return the result."""
    import time

    import numpy as np

    p, n = sim.surface_point(u)
    t0 = time.perf_counter()
    r = sim.push(p, n, length)
    wall = (time.perf_counter() - t0) * 1e3
    print(
        f"{k:>3} {u:5.2f} {length * 1e3:7.1f} {r.status:>10} {r.object_travel * 1e3:9.3f} "
        f"{r.delta_table[0] * 1e3:7.3f} {r.delta_table[1] * 1e3:7.3f} {np.degrees(r.delta_table[2]):8.3f} "
        f"{r.force_est.mean:8.3f} {r.robot_time:7.3f} {wall:7.2f}"
    )
    return r
