"""The physics half of ``pmet bench``: the cost of a push and of a control tick, the planner's
decision time, the overshoot of short pushes, and the tick check (the control tick, solver
iterations, speculative contact distance and finger contact against a fine reference)."""

from __future__ import annotations

import copy
import time

import numpy as np

from pmet._core import __version__ as pmet_version
from pmet.sim import Sim, load_scenario

__all__ = ["main", "tick_check"]


def tick_check() -> None:
    """The control tick, rapier's solver iterations and the speculative contact distance against
    a 0.5 ms tick with 4 iterations and the default distance: the largest change of a 10 mm
    push's outcome over 28 pushes (4 scenarios; 5 push points along the normal, 2 tilted by
    0.3 rad)."""
    cases = [
        (name, u, tilt)
        for name in ("peanut", "kidney", "ellipse", "peanut-sticky-small")
        for u, tilt in ((0.1, 0.0), (0.3, 0.0), (0.45, 0.0), (0.6, 0.0), (0.8, 0.0), (0.2, 0.3), (0.7, -0.3))
    ]
    default = load_scenario("peanut")["physics"]
    pred = default["contact_prediction"]
    one, per = default["finger_contact"], "per_segment"
    configs = [
        (0.0005, 4, pred, one),
        (0.001, 4, pred, one),
        (0.002, 4, pred, one),
        (0.002, 1, pred, one),
        (0.0025, 1, pred, one),
        (0.0028, 1, pred, one),
        (0.0029, 1, pred, one),
        (0.004, 1, pred, one),
        (0.0025, 1, 0.0001, one),
        (0.0025, 1, 0.00005, one),
        (0.0025, 1, 0.00003, one),
        (0.0025, 1, pred, per),
        (0.0005, 4, pred, per),
    ]
    print(
        f"control tick, solver iterations, speculative contact distance, finger contact: {len(cases)} pushes "
        f"of 10 mm ({', '.join(dict.fromkeys(c[0] for c in cases))}) against a 0.5 ms tick with 4 iterations "
        f"(default: {default['control_dt'] * 1e3:g} ms, {default['solver_iterations']} iteration(s), "
        f"{pred * 1e3:g} mm, {one} contact):"
    )
    base = {name: load_scenario(name) for name, _, _ in cases}
    ref = None  # the outcomes of the first configuration
    for dt, iters, p_, contact in configs:
        rows, bad, ticks = [], 0, 0
        for name, u, tilt in cases:
            sc = copy.deepcopy(base[name])
            sc["physics"].update(control_dt=dt, solver_iterations=iters, contact_prediction=p_, finger_contact=contact)
            tsim = Sim(sc, seed=4)
            tsim.set_object_pose((0.0, 0.0, 0.0))
            p, n = tsim.surface_point(u)
            c, s_ = np.cos(tilt), np.sin(tilt)
            r = tsim.push(p, (c * n[0] - s_ * n[1], s_ * n[0] + c * n[1]), 0.01)
            rows.append(r.delta_table)
            bad += r.status != "ok"
            ticks += r.ticks
        rows = np.array(rows)
        ref = rows if ref is None else ref
        d = rows - ref
        print(
            f"  {dt * 1e3:g} ms, {iters} iteration(s), {p_ * 1e3:g} mm, {contact}: max |dpos| "
            f"{np.hypot(d[:, 0], d[:, 1]).max() * 1e3:.3f} mm, max |dtheta| {np.degrees(np.abs(d[:, 2]).max()):.3f} deg; "
            f"{bad} of {len(cases)} pushes not ok; {ticks} control ticks"
        )


def main(
    scenario: str = "peanut", repeats: int = 20, steps: int = 500, memory_steps: int = 0, ratio_seeds: int = 3
) -> int:
    """``pmet bench``: physics cost per tick and per 20 mm push, the overshoot of short pushes,
    the tick check, then the env and vector-env throughput (:mod:`pmet.bench.env`)."""
    print(f"pmet {pmet_version} physics benchmark, scenario '{scenario}' ({repeats} repeats)")
    sim = Sim(scenario, seed=0)
    start = sim.object_pose
    walls, ticks, steps = [], 0, 0
    for k in range(repeats):
        sim.set_object_pose(start)
        p, n = sim.surface_point((0.1 + 0.37 * k) % 1.0)
        t0 = time.perf_counter()
        r = sim.push(p, n, 0.02)
        walls.append(time.perf_counter() - t0)
        ticks += r.ticks
        steps += r.physics_steps
    w = np.array(walls)
    print(
        f"20 mm push at 20 mm/s: wall median {np.median(w) * 1e3:.2f} ms (min {w.min() * 1e3:.2f}, "
        f"max {w.max() * 1e3:.2f}); {ticks / len(w):.0f} control ticks, {steps / len(w):.0f} rapier steps per push"
    )
    print(f"per control tick (servo + friction + rapier step + sensing): {w.sum() / ticks * 1e6:.2f} us")
    from pmet.agents import ManipulationMap

    a = np.linspace(0, 2 * np.pi, 100, endpoint=False)
    pts = np.stack([0.05 * np.cos(a), 0.05 * np.sin(a)], axis=1)
    m = ManipulationMap(pts, -pts / 0.05, seed=0, min_max_length=0.03)  # every point at 30 mm (60 lengths)
    cp = pts[::3]
    reps = 200
    t0 = time.perf_counter()
    for _ in range(reps):
        m.best_push((0.0, 0.0, 0.0), (0.01, -0.015, 0.4), cp)
    print(
        f"planner decision, 100 push points x 60 lengths ({len(cp)} control points), via Python: "
        f"{(time.perf_counter() - t0) / reps * 1e6:.1f} us"
    )
    print()
    print("small-push overshoot on 'disc' through the centre (object travel vs commanded length):")
    print(f"{'length mm':>9} {'object mm':>9} {'overshoot %':>11} {'finger max mm':>13}")
    disc = Sim("disc", seed=0)
    for length in [0.0005, 0.001, 0.002, 0.003, 0.005, 0.01, 0.02]:
        over = []
        fmax = []
        for k in range(4):
            disc.set_object_pose((0.0, 0.0, 0.0))
            p, n = disc.surface_point(0.125 * k)
            r = disc.push(p, n, length)
            over.append(r.object_travel / length - 1.0)
            fmax.append(r.max_travel)
        print(
            f"{length * 1e3:9.1f} {np.mean(over) * length * 1e3 + length * 1e3:9.3f} "
            f"{np.mean(over) * 100:11.1f} {np.mean(fmax) * 1e3:13.3f}"
        )
    print()
    tick_check()
    print()
    from pmet.bench.env import main as bench_env_main

    return bench_env_main(scenario, steps, memory_steps, ratio_seeds=ratio_seeds)
