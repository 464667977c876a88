"""Plots of evaluations (matplotlib, Agg): the learning curve of paper Fig. 7 and the
manipulation map as T glyphs (Figs. 6, 8, 9)."""

from __future__ import annotations

from typing import Any, Dict, Optional, Sequence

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
    """Pushes to goal per iteration (a miss counts as the budget), each run as points, with a
    fitted curve a + b·exp(−i/c) (the paper's Fig. 7); beside it, with a ladder in the document, the fraction of iterations within
    1, 2, 5 and 10 mm after n pushes."""
    plt = _plt()
    runs = doc["runs"]
    it = np.array([[i["iteration"] for i in r["iterations"]] for r in runs], float)
    b = doc["max_pushes"]
    pushes = np.array(
        [[b if i["reached_mm"]["1"] is None else i["reached_mm"]["1"] for i in r["iterations"]] for r in runs], float
    )
    ladder = doc["summary"].get("ladder")
    fig, axes = plt.subplots(1, 2 if ladder else 1, figsize=(11 if ladder else 6, 4))
    ax = np.atleast_1d(axes)[0]
    if ladder:
        lad = np.atleast_1d(axes)[1]
        for r in ladder["rungs"]:
            w = r["within_after_pushes"]
            lad.plot(range(len(w)), w, label=f"within {r['tolerance_mm']} mm")
        lad.set_xlabel("pushes into the iteration")
        lad.set_ylabel("fraction of iterations")
        lad.set_ylim(-0.02, 1.02)
        lad.grid(alpha=0.3)
        lad.legend(fontsize=8, loc="lower right")
        lad.set_title("tolerance ladder (ground truth)", fontsize=10)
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


def manipulation_map(
    mmap, control_points, path: str, title: str = "", shift_by: float = 3.0, rotate_by: float = 40.0
) -> None:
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


def ladder_curves(
    summaries: Dict[str, Dict[str, Any]], path: str, title: str = "", tolerances: Sequence[int] = (1, 2, 5, 10)
) -> None:
    """The tolerance ladder of several evaluations (``summaries``: name → the ``summary`` of a
    results document): for each tolerance, the fraction of iterations whose every control
    point has come within it of the goal after n pushes, one line per agent."""
    plt = _plt()
    fig, axes = plt.subplots(1, len(tolerances), figsize=(4 * len(tolerances), 3.6), sharey=True)
    cmap = plt.get_cmap("tab10")
    for j, (name, s) in enumerate(summaries.items()):
        rungs = {r["tolerance_mm"]: r for r in s["ladder"]["rungs"]}
        for ax, tol in zip(np.atleast_1d(axes), tolerances):
            w = rungs[tol]["within_after_pushes"]
            ax.plot(range(len(w)), w, color=cmap(j % 10), lw=1.5, label=name)
    for ax, tol in zip(np.atleast_1d(axes), tolerances):
        ax.set_title(f"within {tol} mm" + (" (the paper's criterion)" if tol == 1 else ""), fontsize=9)
        ax.set_xlabel("pushes into the iteration")
        ax.set_ylim(-0.02, 1.02)
        ax.grid(alpha=0.3)
    np.atleast_1d(axes)[0].set_ylabel("fraction of iterations")
    np.atleast_1d(axes)[-1].legend(fontsize=7, loc="lower right")
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def training_curves(
    curves: Dict[str, str], path: str, window: int = 500, tolerances: Sequence[float] = (5, 10), log: bool = True
) -> None:
    """Learning curves on the ladder: for each training run (``curves``: name → its
    ``curve.csv``), the fraction of the last ``window`` training episodes whose smallest
    ground-truth error came within each of ``tolerances`` (mm; one panel each), against
    training pushes (on a log axis with ``log``)."""
    import csv

    plt = _plt()
    fig, axes = plt.subplots(1, len(tolerances), figsize=(5 * len(tolerances), 3.6), sharey=True, squeeze=False)
    axes = axes[0]
    cmap = plt.get_cmap("tab10")
    for j, (name, p) in enumerate(curves.items()):
        with open(p) as f:
            rows = list(csv.DictReader(f))
        if not rows:
            continue
        t = np.array([float(r["pushes_total"]) for r in rows])
        e = np.array([float(r["min_error_mm"]) for r in rows])
        k = min(window, len(rows))
        kern = np.ones(k) / k
        for ax, tol in zip(axes, tolerances):
            ax.plot(
                t[k - 1 :], np.convolve((e <= tol).astype(float), kern, "valid"), color=cmap((j + 2) % 10), label=name
            )
    for ax, tol in zip(axes, tolerances):
        ax.set_title(f"training episodes reaching {tol:g} mm (rolling {window})", fontsize=9)
        ax.set_xlabel("training pushes")
        if log:
            ax.set_xscale("log")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("fraction of episodes")
    axes[-1].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def agent_curves(docs: Dict[str, Dict[str, Dict[str, Any]]], path: str) -> None:
    """Learning curves of several agents on several tables (``docs``: scenario → agent label →
    results document): mean pushes to goal per iteration over the trials (a miss counts as
    the budget), with its 95 % interval
    (normal approximation), one panel per table."""
    plt = _plt()
    fig, axes = plt.subplots(1, len(docs), figsize=(4.2 * len(docs), 3.6), squeeze=False, sharey=True)
    for ax, (sc, agents) in zip(axes[0], docs.items()):
        for label, doc in agents.items():
            b = doc["max_pushes"]
            y = np.array(
                [
                    [b if i["reached_mm"]["1"] is None else i["reached_mm"]["1"] for i in r["iterations"]]
                    for r in doc["runs"]
                ],
                float,
            )
            x = np.arange(1, y.shape[1] + 1)
            m = y.mean(axis=0)
            half = 1.96 * y.std(axis=0, ddof=1) / np.sqrt(len(y)) if len(y) > 1 else np.zeros_like(m)
            ax.plot(x, m, marker="o", ms=3, label=label)
            ax.fill_between(x, m - half, m + half, alpha=0.15)
        ax.set_title(sc)
        ax.set_xlabel("iteration")
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel("pushes to the 1 mm goal")
    axes[0][-1].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
