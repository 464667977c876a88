"""Perception accuracy and cost: ``pmet perception`` prints the figures the perception issue
asks for (shape error over seeds, localization error over random goal-region poses, the noise
degradation curve and the time per localization)."""

from __future__ import annotations

import time
from typing import Dict

import numpy as np

from pmet._core import __version__ as pmet_version
from pmet.sim import Sim, load_scenario, scenarios


def point_to_polyline(points: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """Distance of each point to the closed polyline ``poly``."""
    a = poly
    b = np.roll(poly, -1, axis=0)
    ab = b - a
    l2 = np.einsum("ij,ij->i", ab, ab)
    ap = points[:, None, :] - a[None, :, :]
    t = np.clip(np.einsum("kij,ij->ki", ap, ab) / l2, 0.0, 1.0)
    q = a[None] + t[..., None] * ab[None]
    return np.linalg.norm(points[:, None, :] - q, axis=2).min(axis=1)


def _resample(poly: np.ndarray, spacing: float) -> np.ndarray:
    seg = np.linalg.norm(np.roll(poly, -1, axis=0) - poly, axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    n = max(int(np.ceil(s[-1] / spacing)), 3)
    u = np.linspace(0.0, s[-1], n, endpoint=False)
    closed = np.vstack([poly, poly[:1]])
    return np.stack([np.interp(u, s, closed[:, 0]), np.interp(u, s, closed[:, 1])], axis=1)


def shape_errors(scenario, seed: int) -> Dict[str, float]:
    """Acquire once; distances from the true outline (1 mm) to the fitted spline, and of a
    1 cm polyline with its vertices on the true outline (the chord error alone)."""
    sim = Sim(scenario, seed=seed)
    acq = sim.acquire()
    truth = sim.outline()
    fit = acq.model.control_points + acq.model.acquisition_pose[:2]
    d = point_to_polyline(truth, fit)
    c = point_to_polyline(truth, _resample(truth, 0.01))
    return {
        "mean": d.mean(),
        "max": d.max(),
        "chord_mean": c.mean(),
        "chord_max": c.max(),
        "points": len(acq.trace.cloud),
        "dropouts": acq.trace.dropouts,
    }


def localization_errors(scenario, seed: int, poses: int, rng: np.random.Generator) -> Dict[str, np.ndarray]:
    """Localize at random poses in the goal region, warm-started from an estimate off by up to
    5 mm and 5° (a push's worth). Errors of the M pose, and the largest control-point
    displacement the estimate error causes (what the 1 mm success test sees)."""
    sim = Sim(scenario, seed=seed)
    acq = sim.acquire()
    sc = sim.scenario
    task = sc["task"]
    half = task["goal_size"] / 2
    cp = acq.model.control_points
    pos, ang, cpe, times, body_to_m = [], [], [], [], None
    for _ in range(poses):
        # a random M goal pose → the body pose that puts M there
        gx, gy = np.array(task["goal_center"]) + rng.uniform(-half, half, 2)
        gt = task["goal_angle"] + rng.uniform(-0.5, 0.5) * task["goal_angle_range"]
        m_now = sim.true_model_pose
        b_now = sim.object_pose
        if body_to_m is None:
            c, s = np.cos(b_now[2]), np.sin(b_now[2])
            d = m_now[:2] - b_now[:2]
            body_to_m = np.array([c * d[0] + s * d[1], -s * d[0] + c * d[1], m_now[2] - b_now[2]])
        bt = gt - body_to_m[2]
        c, s = np.cos(bt), np.sin(bt)
        bx, by = np.array([gx, gy]) - np.array(
            [c * body_to_m[0] - s * body_to_m[1], s * body_to_m[0] + c * body_to_m[1]]
        )
        sim.set_object_pose((bx, by, bt))
        truth = sim.true_model_pose
        init = truth + np.array([*rng.uniform(-0.005, 0.005, 2), np.radians(rng.uniform(-5, 5))])
        t0 = time.perf_counter()
        est = sim.localize(acq.model, init).estimate.pose
        times.append(time.perf_counter() - t0)
        e = est - truth
        pos.append(np.hypot(e[0], e[1]))
        ang.append(e[2])

        def place(p):
            c, s = np.cos(p[2]), np.sin(p[2])
            return cp @ np.array([[c, s], [-s, c]]) + p[:2]

        cpe.append(np.linalg.norm(place(est) - place(truth), axis=1).max())
    return {"pos": np.array(pos), "ang": np.array(ang), "cp": np.array(cpe), "time": np.array(times)}


def _noise_scenario(name: str, bound: float) -> dict:
    sc = load_scenario(name)
    sc["sensors"]["proximity_noise_bound"] = bound
    sc["sensors"]["proximity_noise"] = bound * 0.8 / 3.0  # the default's ratio (0.8 mm sd, 3 mm bound)
    return sc


def main(seeds: int = 20, poses: int = 200) -> int:
    rng = np.random.default_rng(0)
    print(f"pmet {pmet_version} perception benchmark ({seeds} seeds, {poses} poses)")
    print("\nshape error of the fitted spline vs the true outline (default noise: sd 0.8 mm, bound 3 mm)")
    print(
        f"{'scenario':22} {'mean mm':>8} {'max mm':>8} {'worst mean':>10} {'chord mean':>10} {'chord max':>9} {'points':>6}"
    )
    for name in scenarios():
        rows = [shape_errors(name, s) for s in range(seeds)]
        m = np.array([r["mean"] for r in rows]) * 1e3
        x = np.array([r["max"] for r in rows]) * 1e3
        print(
            f"{name:22} {m.mean():8.3f} {x.max():8.3f} {m.max():10.3f} {rows[0]['chord_mean'] * 1e3:10.3f} "
            f"{rows[0]['chord_max'] * 1e3:9.3f} {np.mean([r['points'] for r in rows]):6.0f}"
        )
    print(f"\nlocalization over {poses} random poses in the goal region (warm start off by ≤5 mm, ≤5°)")
    print(f"{'scenario':22} {'RMS mm':>7} {'p99 mm':>7} {'RMS deg':>8} {'p99 deg':>8} {'cp p99 mm':>9} {'ms/loc':>7}")
    for name in ["peanut", "peanut-sticky-small", "kidney", "ellipse", "disc"]:
        e = localization_errors(name, 0, poses, rng)
        deg = np.degrees(np.abs(e["ang"]))
        note = "  (orientation unobservable: circle)" if name == "disc" else ""
        print(
            f"{name:22} {np.sqrt(np.mean(e['pos'] ** 2)) * 1e3:7.3f} {np.percentile(e['pos'], 99) * 1e3:7.3f} "
            f"{np.sqrt(np.mean(deg**2)):8.3f} {np.percentile(deg, 99):8.3f} {np.percentile(e['cp'], 99) * 1e3:9.3f} "
            f"{np.median(e['time']) * 1e3:7.2f}{note}"
        )
    print("\ndegradation with sensor noise (bound; sd = bound × 0.8/3), peanut:")
    print(f"{'bound mm':>8} {'shape mean':>10} {'shape max':>9} {'loc RMS mm':>10} {'loc RMS deg':>11}")
    for bound in [0.0, 0.003, 0.005]:
        sc = _noise_scenario("peanut", bound)
        rows = [shape_errors(sc, s) for s in range(max(seeds // 4, 2))]
        e = localization_errors(sc, 0, max(poses // 4, 10), rng)
        print(
            f"{bound * 1e3:8.0f} {np.mean([r['mean'] for r in rows]) * 1e3:10.3f} {np.max([r['max'] for r in rows]) * 1e3:9.3f} "
            f"{np.sqrt(np.mean(e['pos'] ** 2)) * 1e3:10.3f} {np.sqrt(np.mean(np.degrees(e['ang']) ** 2)):11.3f}"
        )
    return 0
