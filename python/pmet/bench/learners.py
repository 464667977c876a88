"""``pmet benchmark-learners``: the learners trained at their budgets and training seeds,
evaluated with the baseline on the same trial seeds, on the whole ladder.
"""

from __future__ import annotations

import json
import os
import sys
import time
from dataclasses import dataclass
from typing import Any, Dict, List, Optional, Sequence, Tuple

import numpy as np

from pmet.envs.args import REWARD_VERSION
from pmet.evaluation.report import markdown_table, seeds_table
from pmet.learn.training import train


@dataclass(frozen=True)
class LearnerRun:
    """One training run of :func:`benchmark_learners` and the budgets evaluated from it (its
    checkpoints and its end)."""

    name: str
    algo: str
    budgets: Tuple[int, ...]
    privileged: bool = False
    success_tolerance: Optional[float] = None

    @property
    def pushes(self) -> int:
        return max(self.budgets)


def default_runs(
    ppo_budgets: Sequence[int] = (50_000, 200_000, 1_000_000),
    her_algo: str = "tqc-her",
    her_budgets: Sequence[int] = (50_000, 100_000),
    her_tolerance: Optional[float] = 0.005,
    privileged_budgets: Sequence[int] = (200_000, 1_000_000),
) -> List[LearnerRun]:
    """The learner runs of the benchmark, each one run to its largest budget with checkpoints at
    the smaller ones: PPO, the HER learner with a looser training tolerance, and PPO with the
    privileged observation (an empty list: no such run)."""
    runs = []
    if ppo_budgets:
        runs.append(LearnerRun("ppo", "ppo", tuple(sorted(ppo_budgets))))
    if her_budgets:
        runs.append(
            LearnerRun(
                her_algo.replace("-", "_"), her_algo, tuple(sorted(her_budgets)), success_tolerance=her_tolerance
            )
        )
    if privileged_budgets:
        runs.append(LearnerRun("ppo_privileged", "ppo", tuple(sorted(privileged_budgets)), privileged=True))
    return runs


def _budget_label(n: int) -> str:
    return f"{n // 1_000_000}M" if n % 1_000_000 == 0 else f"{n // 1000}k" if n % 1000 == 0 else str(n)


def _train_or_reuse(runs, seeds, scenario, out, reuse_models, threads, num_envs, trained_only=False):
    """Train every run with every seed under ``out`` (or, with ``reuse_models``, reuse a model
    trained there with the same settings; with ``trained_only``, leave out a run and seed that
    has none). Returns the runs' metadata, the reused keys, the agents to evaluate (name → agent
    string; random and the map first), the training curves, the per-seed members of each run
    and budget, and the keys left out."""
    metas, reused, agents, curves = {}, [], {"random": "random", "manipulation_map": "manipulation_map"}, {}
    groups: Dict[str, List[str]] = {}
    left_out: List[str] = []
    for run, seed in ((r, s) for r in runs for s in seeds):
        key = run.name if len(seeds) == 1 else f"{run.name}/seed{seed}"
        d = os.path.join(out, f"{run.name}-seed{seed}")
        m = os.path.join(d, "meta.json")
        old = json.load(open(m)) if (reuse_models or trained_only) and os.path.exists(m) else None
        want = {
            "pushes_budget": run.pushes,
            "seed": seed,
            "scenario": scenario,
            "algo": run.algo,
            "privileged": run.privileged,
            "success_tolerance": run.success_tolerance,
            "num_envs": num_envs,
            "checkpoints": sorted(b for b in run.budgets if b < run.pushes),
            "reward_version": REWARD_VERSION,  # a model trained under another reward is not reused
        }
        if old and all(old.get(k) == v for k, v in want.items()):
            metas[key] = old
            reused.append(key)
            print(f"reusing the {key} model in {d} (trained in {old['wall_time_s']} s)", file=sys.stderr)
        elif trained_only:
            left_out.append(key)
            print(f"leaving out {key}: no model trained with these settings in {d}", file=sys.stderr)
            continue
        else:
            metas[key] = train(
                run.algo,
                scenario,
                run.pushes,
                seed,
                d,
                threads,
                num_envs,
                run.privileged,
                run.success_tolerance,
                checkpoints=want["checkpoints"],
            )
        curves[key] = os.path.join(d, "curve.csv")
        for b in run.budgets:
            model = "model.zip" if b == run.pushes else f"model-{b}.zip"
            name = f"{run.name}@{_budget_label(b)}"
            agents[name if len(seeds) == 1 else f"{name}/seed{seed}"] = f"sb3:{os.path.join(d, model)}"
            groups.setdefault(name, []).append(name if len(seeds) == 1 else f"{name}/seed{seed}")
    return metas, reused, agents, curves, groups, left_out


def _evaluate_all(agents, out, scenario, trials, iterations, eval_seed, progress):
    """Evaluate every agent on the same trial seeds, writing each results file under ``out``."""
    from pmet.evaluation.report import print_table
    from pmet.evaluation.runner import evaluate

    evals, eval_wall = {}, {}
    for name, spec in agents.items():
        safe = name.replace("@", "-").replace("/", "-")
        path = os.path.join(out, f"eval-{safe}-{scenario}-{trials}x{iterations}-seed{eval_seed}.json")
        r = evaluate(spec, scenario, trials, iterations, eval_seed, output=path, progress=progress)
        print_table(r)
        evals[name], eval_wall[name] = r, round(r["wall_time"], 1)
    return evals, eval_wall


_TRAINING_KEYS = (
    "algo",
    "pushes_budget",
    "pushes_done",
    "checkpoints",
    "episodes",
    "num_envs",
    "train_env_seed",
    "obs_mode",
    "reward_mode",
    "privileged",
    "success_tolerance",
    "hyperparameters",
    "last100_mean_pushes",
    "last100_success_rate",
    "wall_time_s",
    "pushes_per_s",
)
"""The training metadata the summary keeps of each run."""


def _summary(
    scenario, seeds, eval_seed, trials, iterations, metas, reused, agents, evals, eval_wall, groups, threads, total
):
    """The benchmark's summary document: training, results, paired differences from the map,
    the aggregates over seeds, wall times, versions."""
    from pmet.evaluation.compare import ladder_difference, paired_difference

    ref = evals["manipulation_map"]
    diffs = {
        name: {
            "pushes": paired_difference(evals[name], ref, eval_seed),
            "ladder": ladder_difference(evals[name], ref, eval_seed),
        }
        for name in agents
        if name != "manipulation_map"
    }
    return {
        "scenario": scenario,
        "train_seed": seeds[0],
        "train_seeds": seeds,
        "eval_seed": eval_seed,
        "trials": trials,
        "iterations": iterations,
        "eval_trial_seeds": [r["seed"] for r in ref["runs"]],
        "training": {k: {x: m.get(x) for x in _TRAINING_KEYS} for k, m in metas.items()},
        "results": {
            k: {"agent": agents[k], "privileged": bool(r.get("privileged")), "summary": r["summary"]}
            for k, r in evals.items()
        },
        "paired_difference_vs_manipulation_map": diffs,
        "aggregates": {g: seed_aggregate({m: evals[m] for m in members}) for g, members in groups.items()}
        if len(seeds) > 1
        else {},
        "wall_time_s": {
            **{f"train_{k}": m["wall_time_s"] for k, m in metas.items()},
            **{f"eval_{k}": v for k, v in eval_wall.items()},
            "total": round(total, 1),
            "total_with_training": round(total + sum(metas[k]["wall_time_s"] for k in reused), 1),
        },
        "reused_models": reused,
        "versions": next(iter(metas.values()))["versions"] if metas else None,
        "machine": next(iter(metas.values()))["machine"] if metas else None,
        "torch_threads": threads,
    }


def _write_docs(doc, docs: str, curves, total: float) -> None:
    """Write the summary JSON, the ladder curves and the training curves into ``docs``."""
    scenario, trials, iterations, eval_seed = doc["scenario"], doc["trials"], doc["iterations"], doc["eval_seed"]
    os.makedirs(docs, exist_ok=True)
    with open(os.path.join(docs, f"learners_{scenario}.json"), "w") as f:
        json.dump(doc, f, indent=1)
        f.write("\n")
    from pmet.plots import ladder_curves, training_curves

    ladder_curves(
        {k: v["summary"] for k, v in doc["results"].items()},
        os.path.join(docs, f"learners_{scenario}.png"),
        title=f"{scenario}: {trials} trials × {iterations} iterations, eval seed {eval_seed}",
    )
    training_curves(curves, os.path.join(docs, f"learners_training_{scenario}.png"))
    print(
        f"wrote {docs}/learners_{scenario}.json, learners_{scenario}.png and learners_training_{scenario}.png "
        f"(total wall time {total:.0f} s)"
    )


def benchmark_learners(
    scenario: str = "peanut",
    runs: Optional[Sequence[LearnerRun]] = None,
    seed: int = 0,
    eval_seed: int = 0,
    trials: int = 10,
    iterations: int = 10,
    out: str = "results/learners",
    docs: Optional[str] = None,
    threads: int = 1,
    num_envs: int = 8,
    progress: bool = True,
    reuse_models: bool = False,
    seeds: Optional[Sequence[int]] = None,
    trained_only: bool = False,
) -> Dict[str, Any]:
    """Train each of ``runs`` (:func:`default_runs` by default) with each training seed of
    ``seeds`` (default: ``seed`` alone) on ``num_envs`` envs, evaluate random, the manipulation
    map and every budget of every run and seed on the same trial seeds (``eval_seed``) on the
    whole tolerance ladder, and compute the paired differences against the manipulation map;
    with several seeds, ``aggregates`` gives each run and budget's mean over the seeds, their
    spread (min, max, standard deviation) and the per-seed figures. Writes the models and evaluation files under ``out`` and,
    with ``docs``, ``learners_<scenario>.json``, ``learners_<scenario>.png`` (the ladder
    curves) and ``learners_training_<scenario>.png`` (success at 5 and 10 mm against training
    pushes) there. With ``reuse_models``, runs already trained under ``out`` with the same
    settings are evaluated again instead of retrained; with ``trained_only``, a run and seed not
    trained there is left out (``left_out`` lists them) instead of trained, so that a table of
    models trained across sessions is rebuilt without training. Returns the summary document."""
    runs = list(default_runs() if runs is None else runs)
    seeds = [int(seed)] if seeds is None else [int(x) for x in seeds]
    t_all = time.perf_counter()
    os.makedirs(out, exist_ok=True)
    metas, reused, agents, curves, groups, left_out = _train_or_reuse(
        runs, seeds, scenario, out, reuse_models, threads, num_envs, trained_only
    )
    evals, eval_wall = _evaluate_all(agents, out, scenario, trials, iterations, eval_seed, progress)
    total = time.perf_counter() - t_all
    doc = _summary(
        scenario, seeds, eval_seed, trials, iterations, metas, reused, agents, evals, eval_wall, groups, threads, total
    )
    doc["left_out"] = left_out
    print(markdown_table(doc))
    if doc["aggregates"]:
        print(seeds_table(doc))
    if docs:
        _write_docs(doc, docs, curves, total)
    return doc


def seed_aggregate(evals: Dict[str, Dict[str, Any]]) -> Dict[str, Any]:
    """The figures of one run and budget over its training seeds (``evals``: label → results
    document, one per seed): pushes to goal, pushes to 5 mm and each rung's success rate, each
    as the mean over the seeds, their min, max and standard deviation (ddof 1), and the
    per-seed values."""
    from pmet.evaluation.protocol import LADDER_MM

    def stat(values: List[float]) -> Dict[str, Any]:
        a = np.asarray(values, float)
        return {
            "mean": round(float(a.mean()), 4),
            "min": round(float(a.min()), 4),
            "max": round(float(a.max()), 4),
            "sd": round(float(a.std(ddof=1)), 4) if len(a) > 1 else 0.0,
            "per_seed": [round(float(v), 4) for v in a],
        }

    rungs = lambda doc: {x["tolerance_mm"]: x for x in doc["summary"]["ladder"]["rungs"]}  # noqa: E731
    docs = list(evals.values())
    return {
        "members": list(evals),
        "privileged": any(bool(d.get("privileged")) for d in docs),
        "pushes_to_goal": stat([d["summary"]["pushes_to_goal"] for d in docs]),
        "pushes_to_5mm": stat([rungs(d)[5]["pushes_to_reach"] for d in docs]),
        "success_rate": {str(t): stat([rungs(d)[t]["success_rate"] for d in docs]) for t in LADDER_MM},
        "ended_by_failure": stat(
            [
                d["summary"]["ladder"]["outcomes"]["failure"] / max(1, sum(d["summary"]["ladder"]["outcomes"].values()))
                for d in docs
            ]
        ),
    }
