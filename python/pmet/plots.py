"""Plots of evaluations (matplotlib, Agg): the learning curve of paper Fig. 7 and the
manipulation map as T glyphs (Figs. 6, 8, 9)."""

from __future__ import annotations

from typing import Any, Dict, Optional

import numpy as np


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def fit_learning_curve(x: np.ndarray, y: np.ndarray):
    """Least-squares a + b·exp(−(x−1)/c): linear in (a, b) for each c on a grid."""
    best = (float(np.mean(y)), 0.0, 1.0, np.inf)
    for c in np.geomspace(0.3, 30.0, 200):
        A = np.stack([np.ones_like(x), np.exp(-(x - 1) / c)], axis=1)
        (a, b), *_ = np.linalg.lstsq(A, y, rcond=None)
        r = float(np.sum((A @ [a, b] - y) ** 2))
        if r < best[3]:
            best = (float(a), float(b), float(c), r)
    return best[:3]


def learning_curve(doc: Dict[str, Any], path: str, title: Optional[str] = None) -> None:
    """Pushes per iteration, each run as points, with a fitted curve a + b·exp(−i/c) (the
    paper's Fig. 7)."""
    plt = _plt()
    runs = doc["runs"]
    it = np.array([[i["iteration"] for i in r["iterations"]] for r in runs], float)
    pushes = np.array([[i["pushes"] for i in r["iterations"]] for r in runs], float)
    fig, ax = plt.subplots(figsize=(6, 4))
    jitter = np.random.default_rng(0).uniform(-0.15, 0.15, it.shape)
    ax.scatter((it + jitter).ravel(), pushes.ravel(), s=14, alpha=0.6, label="one iteration of one trial")
    x, mean = it[0], pushes.mean(axis=0)
    a, b, c = fit_learning_curve(x, mean)
    xs = np.linspace(1, x[-1], 200)
    ax.plot(xs, a + b * np.exp(-(xs - 1) / c), "k-", label=f"fit {a:.1f} + {b:.1f}·exp(−(i−1)/{c:.1f})")
    ax.set_xlabel("iteration")
    ax.set_ylabel("pushes to goal")
    ax.set_title(title or f"{doc['agent']} on {doc['scenario']} ({doc['trials']} trials)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def manipulation_map(mmap, control_points, path: str, title: str = "", shift_by: float = 3.0,
                     rotate_by: float = 40.0) -> None:
    """The map as T glyphs: at every other push point a T, moved by the predicted translation of
    the object centre per millimetre pushed (× `shift_by`, in mm) and turned by its rotation
    (× `rotate_by`), its size growing with the weight (paper Figs. 6, 8, 9)."""
    plt = _plt()
    pts, nrm, q, w = mmap.push_points, mmap.normals, mmap.q, mmap.w
    fig, ax = plt.subplots(figsize=(5, 5))
    cp = np.vstack([control_points, control_points[:1]])
    ax.plot(cp[:, 0] * 1e3, cp[:, 1] * 1e3, color="0.6", lw=1)
    for k in range(0, len(pts), 2):
        size = 3.0 * np.sqrt(w[k] / w.max())
        u = nrm[k]
        v = np.array([-u[1], u[0]])
        ang = q[k, 2] * 1e-3 * rotate_by  # rad per mm pushed, exaggerated
        R = np.array([[np.cos(ang), -np.sin(ang)], [np.sin(ang), np.cos(ang)]])
        foot = pts[k] * 1e3 + q[k, :2] * shift_by  # centre motion per mm pushed, exaggerated
        top = foot + R @ (u * size)
        col = "tab:red" if q[k, 2] > 0 else "tab:blue"
        ax.plot([foot[0], top[0]], [foot[1], top[1]], color=col, lw=1.2)
        bar = np.array([top - R @ (v * size / 2), top + R @ (v * size / 2)])
        ax.plot(bar[:, 0], bar[:, 1], color=col, lw=1.2)
    ax.set_aspect("equal")
    ax.set_xlabel("x (mm, model frame)")
    ax.set_ylabel("y (mm)")
    ax.set_title(title + "\n(red: counter-clockwise, blue: clockwise; size ∝ weight)", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def learners(doc: Dict[str, Any], curves: Dict[str, str], path: str) -> None:
    """The learners-vs-baseline figure from a :func:`pmet.rl.benchmark_learners` document:
    mean pushes to goal per iteration (95% CI band), success rate per iteration, and the
    training curves (``curves``: name → ``curve.csv``; rolling mean over 50 episodes)."""
    import csv

    plt = _plt()
    labels = {"random": "random", "manipulation_map": "manipulation map", "ppo": "PPO", "sac_her": "SAC+HER"}
    colors = {"random": "0.5", "manipulation_map": "tab:green", "ppo": "tab:blue", "sac_her": "tab:orange"}
    fig, axes = plt.subplots(1, 3, figsize=(14, 4))
    for name, r in doc["results"].items():
        per = r["summary"]["per_iteration"]
        x = [p["iteration"] for p in per]
        y = [p["mean_pushes"] for p in per]
        lo, hi = [p["ci95"][0] for p in per], [p["ci95"][1] for p in per]
        c = colors.get(name)
        axes[0].plot(x, y, "o-", color=c, label=labels.get(name, name), ms=3)
        axes[0].fill_between(x, lo, hi, color=c, alpha=0.2)
        axes[1].plot(x, [p["success_rate"] for p in per], "o-", color=c, label=labels.get(name, name), ms=3)
    axes[0].set_ylabel("pushes per iteration (mean, 95% CI)\n50 = timed out; failures (object lost) end early")
    axes[1].set_ylabel("success rate")
    axes[1].set_ylim(-0.03, 1.03)
    for ax in axes[:2]:
        ax.set_xlabel("iteration within a trial")
        ax.legend(fontsize=8)
    axes[0].set_title(f"{doc['scenario']}: {doc['trials']} trials × {doc['iterations']} iterations, eval seed "
                      f"{doc['eval_seed']}", fontsize=9)
    ax = axes[2]
    ax2 = ax.twinx()
    for name, p in curves.items():
        with open(p) as f:
            rows = list(csv.DictReader(f))
        if not rows:
            continue
        t = np.array([float(r["pushes_total"]) for r in rows])
        n = np.array([float(r["pushes"]) for r in rows])
        s = np.array([float(r["success"]) for r in rows])
        k = min(50, len(rows))
        kern = np.ones(k) / k
        ax.plot(t[k - 1:], np.convolve(n, kern, "valid"), color=colors.get(name), label=f"{labels.get(name, name)} pushes")
        ax2.plot(t[k - 1:], np.convolve(s, kern, "valid"), color=colors.get(name), ls="--",
                 label=f"{labels.get(name, name)} success")
    ax.set_xlabel("training pushes")
    ax.set_ylabel("pushes per training episode (solid)")
    ax2.set_ylabel("training success rate (dashed)")
    ax2.set_ylim(-0.03, 1.03)
    ax.set_title("training curves (rolling mean of 50 episodes)", fontsize=9)
    h1, l1 = ax.get_legend_handles_labels()
    h2, l2 = ax2.get_legend_handles_labels()
    ax.legend(h1 + h2, l1 + l2, fontsize=7, loc="center right")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
