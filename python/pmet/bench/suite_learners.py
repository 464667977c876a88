"""``pmet benchmark-suite-learners``: a learner with the shape observation trained on the
suite's ``train`` split at a fixed budget and several training seeds, its learning curve on
``validation`` tables, and its end scored on held-out ``test`` and ``test-novel`` tables, in
results files the leaderboard reads (docs/learners.md).

**Protocol.** Every seed trains the same run (:func:`pmet.learn.training.train` on
``suite:train``, the whole split, a new table every trial, ``shape_points`` in the observation,
failures priced by the env) with checkpoints on the way. The learning curve is each checkpoint
evaluated on the first ``tables`` validation tables (harness seed ``validation_seed``; the
checkpoints' files go to ``out/curve``, the end's to ``board``); nothing is chosen on it, since
the budget is fixed in advance. The end of every seed is evaluated on ``test`` and
``test-novel`` (harness seed ``eval_seed``), one results file per seed and split in ``board``,
named as ``pmet eval`` names them.
"""

from __future__ import annotations

import json
import os
import sys
import time
from typing import Any, Dict, Optional, Sequence

import numpy as np

from pmet.evaluation.protocol import results_name
from pmet.evaluation.results import write_document
from pmet.evaluation.runner import evaluate
from pmet.learn.training import train

SPLITS = ("test", "test-novel")
"""The held-out splits every seed's end is scored on."""


def run_dir(out: str, name: str, seed: int) -> str:
    """The training directory of ``name`` and ``seed`` under ``out``."""
    return os.path.join(out, f"{name}-seed{seed}")


def _train_or_reuse(settings: Dict[str, Any], seed: int, d: str, trained_only: bool) -> Optional[Dict[str, Any]]:
    """The metadata of ``d``'s run if it was trained with ``settings`` and ``seed``; else a new
    training (None with ``trained_only``)."""
    m = os.path.join(d, "meta.json")
    if os.path.exists(m):
        old = json.load(open(m))
        want = {
            "algo": settings["algo"],
            "scenario": "suite:train",
            "pushes_budget": settings["pushes"],
            "seed": seed,
            "num_envs": settings["num_envs"],
            "checkpoints": sorted(settings["checkpoints"]),
            "success_tolerance": settings["success_tolerance"],
            "env_kwargs": {"shape_points": settings["shape_points"]},
        }
        if all(old.get(k) == v for k, v in want.items()):
            print(f"reusing {d} (trained in {old['wall_time_s']} s)", file=sys.stderr)
            return old
    if trained_only:
        print(f"leaving out seed {seed}: no model trained with these settings in {d}", file=sys.stderr)
        return None
    return train(
        settings["algo"],
        "suite:train",
        settings["pushes"],
        seed,
        d,
        settings["threads"],
        settings["num_envs"],
        success_tolerance=settings["success_tolerance"],
        checkpoints=settings["checkpoints"],
        env_kwargs={"shape_points": settings["shape_points"]},
    )


def _eval(agent: str, split: str, tables: int, iterations: int, seed: int, board: str, progress: bool):
    """``agent`` on ``suite:split``'s first ``tables``, written to ``board`` as ``pmet eval``
    writes it; returns the document."""
    doc = evaluate(agent, f"suite:{split}", tables, iterations, seed, progress=progress)
    os.makedirs(board, exist_ok=True)
    write_document(doc, os.path.join(board, results_name(agent, f"suite:{split}", tables, iterations, seed)))
    return doc


def _row(doc: Dict[str, Any]) -> Dict[str, Any]:
    s = doc["summary"]
    rungs = {r["tolerance_mm"]: r["success_rate"] for r in s["ladder"]["rungs"]}
    ends = s["ladder"]["outcomes"]
    return {
        "pushes_to_goal": round(float(s["pushes_to_goal"]), 4),
        "ci95": [round(float(x), 4) for x in s["pushes_to_goal_ci95"]],
        "rate_1mm": rungs[1],
        "rate_10mm": rungs[10],
        "ended_by_failure": round(ends["failure"] / max(1, sum(ends.values())), 4),
    }


def benchmark_suite_learners(
    seeds: Sequence[int],
    algo: str = "tqc-her",
    pushes: int = 200_000,
    checkpoints: Sequence[int] = (25_000, 50_000, 100_000, 150_000),
    shape_points: int = 16,
    success_tolerance: float = 0.005,
    num_envs: int = 8,
    threads: int = 1,
    tables: int = 20,
    iterations: int = 5,
    validation_seed: int = 1002,
    eval_seed: int = 0,
    out: str = "results/suite-learners",
    board: str = "results/board",
    docs: Optional[str] = None,
    trained_only: bool = False,
    progress: bool = False,
) -> Dict[str, Any]:
    """Train (or reuse) the run for every seed, evaluate its checkpoints on validation and its
    end on the held-out splits; returns (and with ``docs`` writes ``suite_learners.json``,
    ``suite_learners.png``: the validation curve, and ``suite_learners_training.png``: the
    training episodes on the ladder, there) every figure."""
    t0 = time.perf_counter()
    name = f"{algo.replace('-', '_')}-shape{shape_points}"
    settings = dict(
        algo=algo,
        pushes=pushes,
        checkpoints=[c for c in checkpoints if c < pushes],
        shape_points=shape_points,
        success_tolerance=success_tolerance,
        num_envs=num_envs,
        threads=threads,
    )
    budgets = sorted(settings["checkpoints"]) + [pushes]
    per_seed: Dict[str, Any] = {}
    curves: Dict[str, str] = {}
    for seed in seeds:
        d = run_dir(out, name, seed)
        meta = _train_or_reuse(settings, seed, d, trained_only)
        if meta is None:
            continue
        curves[f"seed {seed}"] = os.path.join(d, "curve.csv")
        curve = []
        for b in budgets:
            # the end is the agent the held-out rows name; checkpoints go beside the runs, not to the board
            agent = f"sb3:{d}" if b == pushes else f"sb3:{os.path.join(d, f'model-{b}.zip')}"
            where = board if b == pushes else os.path.join(out, "curve")
            doc = _eval(agent, "validation", tables, iterations, validation_seed, where, progress)
            curve.append({"pushes": b, **_row(doc)})
            print(f"seed {seed} @ {b}: validation {curve[-1]['pushes_to_goal']:.2f} pushes to goal", file=sys.stderr)
        held = {sp: _row(_eval(f"sb3:{d}", sp, tables, iterations, eval_seed, board, progress)) for sp in SPLITS}
        per_seed[str(seed)] = {"wall_time_s": meta["wall_time_s"], "validation_curve": curve, **held}
    doc = {
        "run": name,
        "settings": {k: v for k, v in settings.items() if k != "threads"},
        "validation": {"tables": tables, "iterations": iterations, "seed": validation_seed},
        "held_out": {"splits": list(SPLITS), "tables": tables, "iterations": iterations, "seed": eval_seed},
        "seeds": per_seed,
        "mean": {
            sp: float(np.mean([s[sp]["pushes_to_goal"] for s in per_seed.values()])) if per_seed else None
            for sp in SPLITS
        },
        "wall_time_s": round(time.perf_counter() - t0, 1),
    }
    if docs:
        os.makedirs(docs, exist_ok=True)
        with open(os.path.join(docs, "suite_learners.json"), "w") as f:
            json.dump(doc, f, indent=1)
            f.write("\n")
        from pmet.plots import training_curves

        _plot(doc, os.path.join(docs, "suite_learners.png"))
        training_curves(curves, os.path.join(docs, "suite_learners_training.png"), log=False)
    print(markdown(doc))
    return doc


def markdown(doc: Dict[str, Any]) -> str:
    """The validation learning curve and the held-out scores of every seed, as Markdown."""
    budgets = [c["pushes"] for c in next(iter(doc["seeds"].values()))["validation_curve"]] if doc["seeds"] else []
    head = "| seed | " + " | ".join(f"{b:,}" for b in budgets) + " | test | test-novel | training, s |"
    lines = [head, "|---" * (len(budgets) + 4) + "|"]
    for seed, s in doc["seeds"].items():
        cells = [f"{c['pushes_to_goal']:.2f} ({c['rate_1mm']:.0%})" for c in s["validation_curve"]]
        held = [f"{s[sp]['pushes_to_goal']:.2f} ({s[sp]['rate_1mm']:.0%})" for sp in SPLITS]
        lines.append(f"| {seed} | " + " | ".join(cells + held) + f" | {s['wall_time_s']:.0f} |")
    return "\n".join(lines)


def _plot(doc: Dict[str, Any], path: str) -> None:
    """Each seed's pushes to goal on the validation tables against training pushes."""
    from pmet.plots import _plt

    plt = _plt()
    fig, ax = plt.subplots(figsize=(5.5, 3.6))
    for seed, s in doc["seeds"].items():
        x = [c["pushes"] for c in s["validation_curve"]]
        ax.plot(x, [c["pushes_to_goal"] for c in s["validation_curve"]], marker="o", label=f"seed {seed}")
    v = doc["validation"]
    ax.set_title(f"{doc['run']}: validation tables 0-{v['tables'] - 1}, seed {v['seed']}", fontsize=9)
    ax.set_xlabel("training pushes")
    ax.set_ylabel("pushes to goal")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
