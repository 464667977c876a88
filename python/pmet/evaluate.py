"""Seeded evaluation of any policy on ``PMETPush-v0`` in the paper's protocol: trials of
iterations, each iteration one random goal, counting pushes to the goal.

The results document is a pure function of (agent, scenario, trials, iterations, seed,
max_pushes, action_mode): the same arguments give a byte-identical JSON file. Wall-clock time
is reported separately (``wall_time`` in the returned dict, never in the file).
"""

from __future__ import annotations

import importlib
import json
import time
from typing import Any, Callable, Dict, List, Optional, Union

import gymnasium as gym
import numpy as np

import pmet  # noqa: F401  (registers the env)
from pmet.agents import ManipulationMapAgent, Policy, RandomAgent
from pmet.errors import InvalidArgumentError

__all__ = ["evaluate", "make_agent", "bootstrap_ci", "summarize", "paired_difference", "print_table"]


def make_agent(spec: Union[str, Callable, Policy], env, seed: int):
    """An agent from a name (``manipulation_map``, ``random``), ``sb3:PATH`` (a model trained by
    :mod:`pmet.rl`: its directory or ``model.zip``; needs the ``rl`` extra), a ``module:callable``
    (imported and called as ``callable(env, seed)`` once per trial; it returns a :class:`Policy`),
    a factory, or a ready :class:`Policy`."""
    if isinstance(spec, str):
        if spec in ("manipulation_map", "mm"):
            return ManipulationMapAgent.for_env(env, seed=seed)
        if spec == "random":
            return RandomAgent.for_env(env, seed=seed)
        if spec.startswith("sb3:"):
            from pmet.rl import sb3_agent

            return sb3_agent(spec[4:], env, seed)
        if ":" in spec:
            mod, _, name = spec.partition(":")
            return getattr(importlib.import_module(mod), name)(env, seed)
        raise InvalidArgumentError(f"invalid argument `agent` = {spec!r}: use manipulation_map, random, sb3:PATH or "
                                   "module:callable")
    if isinstance(spec, Policy):
        return spec
    return spec(env, seed)


def bootstrap_ci(values: np.ndarray, seed: int, n: int = 2000, level: float = 0.95) -> List[float]:
    """Percentile bootstrap CI of the mean (seeded)."""
    values = np.asarray(values, dtype=float)
    if len(values) < 2:
        return [float(values.mean()), float(values.mean())] if len(values) else [float("nan")] * 2
    rng = np.random.default_rng(seed)
    means = rng.choice(values, size=(n, len(values)), replace=True).mean(axis=1)
    lo, hi = np.percentile(means, [100 * (1 - level) / 2, 100 * (1 + level) / 2])
    return [float(lo), float(hi)]


def summarize(runs: List[Dict[str, Any]], iterations: int, seed: int) -> Dict[str, Any]:
    pushes = np.array([[it["pushes"] for it in r["iterations"]] for r in runs], dtype=float)
    success = np.array([[it["success"] for it in r["iterations"]] for r in runs], dtype=float)
    per_iter = []
    for i in range(iterations):
        per_iter.append({"iteration": i + 1, "mean_pushes": float(pushes[:, i].mean()),
                         "ci95": bootstrap_ci(pushes[:, i], seed + i), "success_rate": float(success[:, i].mean())})
    return {"mean_pushes": float(pushes.mean()), "mean_pushes_ci95": bootstrap_ci(pushes.ravel(), seed),
            "success_rate": float(success.mean()), "per_iteration": per_iter}


def evaluate(agent: Union[str, Callable, Policy] = "manipulation_map", scenario: str = "peanut", trials: int = 10,
             iterations: int = 10, seed: int = 0, max_pushes: int = 50, action_mode: str = "continuous",
             output: Optional[str] = None, progress: bool = True) -> Dict[str, Any]:
    """Run ``trials`` × ``iterations`` of the paper's protocol and return the results document
    (and write it as JSON to ``output``)."""
    t0 = time.perf_counter()
    runs = []
    bar = None
    if progress:
        try:
            from tqdm.auto import tqdm

            bar = tqdm(total=trials * iterations, desc=f"{agent if isinstance(agent, str) else 'agent'} on {scenario}",
                       unit="iter", leave=False)
        except ImportError:  # pragma: no cover
            bar = None
    for t in range(trials):
        env = gym.make("PMETPush-v0", scenario=scenario, action_mode=action_mode, max_episode_steps=max_pushes)
        trial_seed = seed * 10_007 + t
        pol = make_agent(agent, env, trial_seed)
        obs, info = env.reset(seed=trial_seed)
        pol.reset_trial(info)
        its = []
        for i in range(iterations):
            if i > 0:
                obs, info = env.reset()
                if "model" in info:  # the object had left the workspace: a new trial began
                    pol.reset_trial(info)
            t_start = info["robot_time"]
            n, terminated, truncated = 0, False, False
            while not (terminated or truncated):
                action = pol.act(obs, info)
                obs, reward, terminated, truncated, info = env.step(action)
                pol.observe(obs, reward, terminated, info)
                n += 1
            its.append({"iteration": i + 1, "pushes": n, "success": bool(info["is_success"]),
                        "final_error_mm": round(float(info["true_max_error"]) * 1e3, 6),
                        "robot_time_s": round(float(info["robot_time"] - t_start), 6),
                        "failure": info.get("failure")})
            if bar is not None:
                bar.update(1)
        runs.append({"trial": t + 1, "seed": trial_seed, "iterations": its})
        final_map = getattr(pol, "map", None)
        final_cp = getattr(pol, "control_points", None)
        env.close()
    if bar is not None:
        bar.close()
    doc = {"agent": agent if isinstance(agent, str) else getattr(agent, "__name__", type(agent).__name__),
           "scenario": scenario, "trials": trials, "iterations": iterations, "seed": seed, "max_pushes": max_pushes,
           "action_mode": action_mode, "pmet_version": pmet.__version__, "runs": runs,
           "summary": summarize(runs, iterations, seed)}
    if output:
        with open(output, "w") as f:
            json.dump(doc, f, indent=1, sort_keys=True)
            f.write("\n")
    return {**doc, "wall_time": time.perf_counter() - t0, "final_map": final_map, "final_control_points": final_cp}


def paired_difference(a: Dict[str, Any], b: Dict[str, Any], seed: int = 0) -> Dict[str, Any]:
    """Paired difference of mean pushes per trial (a − b) over the same trial seeds, with a
    bootstrap 95% CI over trials."""
    if [r["seed"] for r in a["runs"]] != [r["seed"] for r in b["runs"]]:
        raise ValueError("the two evaluations did not use the same trial seeds")
    pa = np.array([np.mean([i["pushes"] for i in r["iterations"]]) for r in a["runs"]])
    pb = np.array([np.mean([i["pushes"] for i in r["iterations"]]) for r in b["runs"]])
    d = pa - pb
    return {"mean_difference": float(d.mean()), "ci95": bootstrap_ci(d, seed), "per_trial": d.tolist()}


def print_table(doc: Dict[str, Any]) -> None:
    s = doc["summary"]
    print(f"{doc['agent']} on {doc['scenario']}: {doc['trials']} trials × {doc['iterations']} iterations, seed {doc['seed']}")
    print(f"{'iteration':>9} {'mean pushes':>11} {'95% CI':>15} {'success':>8}")
    for p in s["per_iteration"]:
        print(f"{p['iteration']:>9} {p['mean_pushes']:>11.2f} {p['ci95'][0]:>7.2f}–{p['ci95'][1]:<7.2f} {p['success_rate']:>8.0%}")
    lo, hi = s["mean_pushes_ci95"]
    print(f"{'all':>9} {s['mean_pushes']:>11.2f} {lo:>7.2f}–{hi:<7.2f} {s['success_rate']:>8.0%}")

