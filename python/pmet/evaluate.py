"""Seeded evaluation of any policy on ``PMETPush-v0`` in the paper's protocol: trials of
iterations, each iteration one random goal, counting pushes to the goal.

The results document is a pure function of (agent, scenario, trials, iterations, seed,
max_pushes, action_mode): the same arguments give a byte-identical JSON file. Wall-clock time
is reported separately (``wall_time`` in the returned dict, never in the file).

**The tolerance ladder.** Besides the paper's criterion (every control point within 1 mm of its
goal: the headline ``success``), every iteration records, from the ground truth of
``info["true_max_error"]`` after every push, when it first came within 1, 2, 5 and 10 mm
(``reached_mm``: the push count, 0 for already at the start, null for never), its smallest and
its final largest control-point error, and how it ended (``outcome``: ``success``, ``failure``
or ``truncation``). An iteration *succeeds at* a tolerance if it reached it: had that been the
env's ``success_tolerance``, the iteration would have ended there with success. The summary
gives each rung's success rate with a bootstrap CI over trials (iterations within a trial share
a table and a learning map, so trials are the independent units) and the fraction of
iterations within each tolerance after n pushes.

Schema: ``schema_version`` 2 (version 1 had no ladder fields and no schema_version).
"""

from __future__ import annotations

import importlib
import importlib.util
import json
import os
import sys
import time
import types
from typing import Any, Callable, Dict, List, Optional, Sequence, Union

import gymnasium as gym
import numpy as np

import pmet  # noqa: F401  (registers the env)
from pmet.agents import ManipulationMapAgent, Policy, RandomAgent
from pmet.errors import InvalidArgumentError

__all__ = [
    "evaluate",
    "make_agent",
    "resolve_agent",
    "AgentSpecError",
    "bootstrap_ci",
    "summarize",
    "paired_difference",
    "ladder_difference",
    "print_table",
    "print_ladder",
    "results_name",
    "run_trial",
    "trial_seed",
    "document",
    "write_document",
    "check_protocol",
    "BACKENDS",
    "LADDER_MM",
    "SCHEMA_VERSION",
]

SCHEMA_VERSION = 2
"""Version of the results document's layout."""
LADDER_MM = (1, 2, 5, 10)
"""The tolerance ladder, mm: 1 mm is the paper's criterion and the headline."""


class AgentSpecError(InvalidArgumentError):
    """An ``--agent`` specification that names no importable factory."""


def _load_factory(spec: str) -> Callable:
    """The factory named by ``module:attr`` (imported with the current directory on the path, as
    ``python -m`` does) or ``path/to/file.py:attr``."""
    where, _, name = spec.rpartition(":")
    if not where or not name:
        raise AgentSpecError(
            f"invalid argument `agent` = {spec!r}: use manipulation_map, random, sb3:PATH, "
            "module:factory or path/to/file.py:factory"
        )
    if where.endswith(".py") or os.sep in where or "/" in where:
        path = os.path.abspath(where)
        if not os.path.isfile(path):
            raise AgentSpecError(f"invalid argument `agent` = {spec!r}: no file {path}")
        mod_name = f"pmet_user_agent_{os.path.splitext(os.path.basename(path))[0]}"
        if mod_name in sys.modules and getattr(sys.modules[mod_name], "__file__", None) == path:
            module = sys.modules[mod_name]
        else:
            loader_spec = importlib.util.spec_from_file_location(mod_name, path)
            if loader_spec is None or loader_spec.loader is None:
                raise AgentSpecError(f"invalid argument `agent` = {spec!r}: {path} is not a Python module")
            module = importlib.util.module_from_spec(loader_spec)
            sys.modules[mod_name] = module
            try:
                loader_spec.loader.exec_module(module)
            except ImportError as e:
                del sys.modules[mod_name]
                raise AgentSpecError(f"invalid argument `agent` = {spec!r}: importing {path} failed: {e}") from e
            except BaseException:
                del sys.modules[mod_name]
                raise
    else:
        cwd = os.getcwd()
        if cwd not in sys.path and "" not in sys.path:
            sys.path.insert(0, cwd)
        try:
            module = importlib.import_module(where)
        except ModuleNotFoundError as e:
            if e.name and (where == e.name or where.startswith(e.name + ".")):
                raise AgentSpecError(
                    f"invalid argument `agent` = {spec!r}: no module named {e.name!r} in the current "
                    f"directory ({cwd}) or on the Python path"
                ) from e
            raise AgentSpecError(f"invalid argument `agent` = {spec!r}: importing {where!r} failed: {e}") from e
        except ImportError as e:
            raise AgentSpecError(f"invalid argument `agent` = {spec!r}: importing {where!r} failed: {e}") from e
    factory = getattr(module, name, None)
    if factory is None:
        public = sorted(k for k, v in vars(module).items() if callable(v) and not k.startswith("_"))
        raise AgentSpecError(
            f"invalid argument `agent` = {spec!r}: {where} has no attribute {name!r}"
            + (f" (its callables: {', '.join(public)})" if public else "")
        )
    if not callable(factory):
        raise AgentSpecError(f"invalid argument `agent` = {spec!r}: {where}.{name} is not callable")
    return factory


def resolve_agent(spec: Union[str, Callable, Policy]) -> Union[str, Callable, Policy]:
    """Check an agent specification before anything runs, loading a ``module:factory`` or
    ``file.py:factory`` once: returns what :func:`make_agent` takes (a built-in name or an
    ``sb3:`` path as it was, a user factory as the callable). Raises :class:`AgentSpecError`
    with one line naming what is missing."""
    if not isinstance(spec, str) or spec in ("manipulation_map", "mm", "random", "manipulation_map_lookahead"):
        return spec
    for name in ("map_prior:", "map_prior_lookahead:"):
        if spec.startswith(name):
            from pmet.prior import load_prior

            try:
                load_prior(spec[len(name) :])
            except InvalidArgumentError as e:
                raise AgentSpecError(str(e)) from None
            return spec
    if spec.startswith("sb3:"):
        from pmet.rl import _sb3, check_model_path

        _sb3()  # says how to install the rl extra where it is missing
        check_model_path(spec[4:])
        return spec
    if ":" not in spec:
        raise AgentSpecError(
            f"invalid argument `agent` = {spec!r}: use manipulation_map, manipulation_map_lookahead, random, "
            "map_prior:PATH, map_prior_lookahead:PATH, sb3:PATH, module:factory or path/to/file.py:factory"
        )
    return _load_factory(spec)


def make_agent(spec: Union[str, Callable, Policy], env, seed: int):
    """An agent from a name (``manipulation_map``, ``manipulation_map_lookahead``, ``random``),
    ``map_prior:PATH`` or ``map_prior_lookahead:PATH`` (the map agent started from a prior saved
    by ``pmet train-prior``, greedy or with the lookahead), ``sb3:PATH`` (a model trained by
    :mod:`pmet.rl`: its directory or ``model.zip``; needs the ``rl`` extra), a
    ``module:factory`` or ``path/to/file.py:factory`` (imported once, the module from the
    current directory, and called as ``factory(env, seed)`` once per trial; it returns a
    :class:`Policy`), a factory, or a ready :class:`Policy`."""
    if isinstance(spec, str):
        if spec in ("manipulation_map", "mm"):
            return ManipulationMapAgent.for_env(env, seed=seed)
        if spec == "manipulation_map_lookahead":
            return ManipulationMapAgent.for_env(env, seed=seed, lookahead={})
        for name, lookahead in (("map_prior:", None), ("map_prior_lookahead:", {})):
            if spec.startswith(name):
                from pmet.prior import prior_agent

                return prior_agent(spec[len(name) :], lookahead)(env, seed)
        if spec == "random":
            return RandomAgent.for_env(env, seed=seed)
        if spec.startswith("sb3:"):
            from pmet.rl import sb3_agent

            return sb3_agent(spec[4:], env, seed)
        spec = resolve_agent(spec)
    if isinstance(spec, Policy):
        return spec
    pol = spec(env, seed)
    missing = [m for m in ("reset_trial", "act", "observe") if not callable(getattr(pol, m, None))]
    if missing:
        raise AgentSpecError(
            f"the agent factory {getattr(spec, '__name__', spec)!r} returned {type(pol).__name__}, "
            f"which lacks {', '.join(missing)} of the Policy protocol (reset_trial, act, observe)"
        )
    return pol


def _agent_label(agent: Union[str, Callable, Policy]) -> str:
    return agent if isinstance(agent, str) else getattr(agent, "__name__", type(agent).__name__)


def results_name(
    agent: str,
    scenario: str,
    trials: int,
    iterations: int,
    seed: int,
    max_pushes: int = 50,
    action_mode: str = "continuous",
) -> str:
    """The default results file name: agent, scenario, protocol and seed (the action mode and
    push limit only where they differ from the defaults), so that runs of different protocols
    never overwrite each other."""
    safe = lambda t: "".join(c if c.isalnum() or c in "-_." else "_" for c in str(t)).strip("_.")  # noqa: E731
    extra = ("" if action_mode == "continuous" else f"-{action_mode}") + (
        "" if max_pushes == 50 else f"-max{max_pushes}"
    )
    return (
        f"eval-{safe(agent)}-{safe(os.path.splitext(os.path.basename(str(scenario)))[0])}-{trials}x{iterations}"
        f"{extra}-seed{seed}.json"
    )


def ladder_record(errors_m: Sequence[float]) -> Dict[str, Any]:
    """The ladder fields of one iteration from its true largest control-point errors (m): at
    the start and after each push."""
    e = np.asarray(errors_m, dtype=float)
    reached = {}
    for tol in LADDER_MM:
        hit = np.flatnonzero(e <= tol * 1e-3)
        reached[str(tol)] = int(hit[0]) if hit.size else None
    return {"reached_mm": reached, "min_error_mm": round(float(e.min()) * 1e3, 6)}


def _ladder_summary(runs: List[Dict[str, Any]], max_pushes: int, seed: int) -> Dict[str, Any]:
    its = [i for r in runs for i in r["iterations"]]
    rungs = []
    for k, tol in enumerate(LADDER_MM):
        key = str(tol)
        per_trial = np.array([np.mean([i["reached_mm"][key] is not None for i in r["iterations"]]) for r in runs])
        hits = [i["reached_mm"][key] for i in its if i["reached_mm"][key] is not None]
        within = [
            float(np.mean([h is not None and h <= n for h in (i["reached_mm"][key] for i in its)]))
            for n in range(max_pushes + 1)
        ]
        rungs.append(
            {
                "tolerance_mm": tol,
                "success_rate": float(per_trial.mean()),
                "ci95": bootstrap_ci(per_trial, seed + 7919 * (k + 1)),
                "mean_pushes_to_reach": float(np.mean(hits)) if hits else None,
                "within_after_pushes": [round(w, 6) for w in within],
            }
        )
    e_min = np.array([i["min_error_mm"] for i in its])
    e_fin = np.array([i["final_error_mm"] for i in its])

    def q(a):
        return {
            "median": round(float(np.median(a)), 3),
            "q25": round(float(np.percentile(a, 25)), 3),
            "q75": round(float(np.percentile(a, 75)), 3),
        }

    return {
        "rungs": rungs,
        "min_error_mm": q(e_min),
        "final_error_mm": q(e_fin),
        "outcomes": {o: sum(i["outcome"] == o for i in its) for o in ("success", "failure", "truncation")},
    }


def bootstrap_ci(values: np.ndarray, seed: int, n: int = 2000, level: float = 0.95) -> List[float]:
    """Percentile bootstrap CI of the mean (seeded)."""
    values = np.asarray(values, dtype=float)
    if len(values) < 2:
        return [float(values.mean()), float(values.mean())] if len(values) else [float("nan")] * 2
    rng = np.random.default_rng(seed)
    means = rng.choice(values, size=(n, len(values)), replace=True).mean(axis=1)
    lo, hi = np.percentile(means, [100 * (1 - level) / 2, 100 * (1 + level) / 2])
    return [float(lo), float(hi)]


def summarize(runs: List[Dict[str, Any]], iterations: int, seed: int, max_pushes: int = 50) -> Dict[str, Any]:
    pushes = np.array([[it["pushes"] for it in r["iterations"]] for r in runs], dtype=float)
    success = np.array([[it["success"] for it in r["iterations"]] for r in runs], dtype=float)
    per_iter = []
    for i in range(iterations):
        per_iter.append(
            {
                "iteration": i + 1,
                "mean_pushes": float(pushes[:, i].mean()),
                "ci95": bootstrap_ci(pushes[:, i], seed + i),
                "success_rate": float(success[:, i].mean()),
            }
        )
    out = {
        "mean_pushes": float(pushes.mean()),
        "mean_pushes_ci95": bootstrap_ci(pushes.ravel(), seed),
        "success_rate": float(success.mean()),
        "per_iteration": per_iter,
    }
    if all("reached_mm" in i for r in runs for i in r["iterations"]):
        out["ladder"] = _ladder_summary(runs, max_pushes, seed)
    return out


def trial_seed(seed: int, t: int) -> int:
    """The seed of trial ``t`` (0-based) of an evaluation with ``seed``: ``seed * 10007 + t``."""
    return int(seed) * 10_007 + int(t)


def check_protocol(trials: int, iterations: int, seed: int, max_pushes: int) -> None:
    """Raise :class:`InvalidArgumentError` naming the first protocol argument that is not an
    int at or above its least value (trials, iterations and max_pushes 1, seed 0)."""
    for name, value, low in (
        ("trials", trials, 1),
        ("iterations", iterations, 1),
        ("seed", seed, 0),
        ("max_pushes", max_pushes, 1),
    ):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
            raise InvalidArgumentError(f"invalid argument `{name}` = {value!r}: must be an int >= {low}")


def run_trial(
    agent_spec: Union[str, Callable, Policy],
    scenario: str,
    iterations: int,
    max_pushes: int,
    action_mode: str,
    t: int,
    seed: int,
    on_iteration: Optional[Callable[[], None]] = None,
    env: Optional[gym.Env] = None,
    reset_options: Optional[Dict[str, Any]] = None,
):
    """Trial ``t`` (0-based) of an evaluation with ``seed``: a fresh env and agent, the seeded
    reset, ``iterations`` goals. Returns the trial's record (``{"trial", "seed",
    "iterations"}``, a pure function of the arguments) and the agent, whose learnt state the
    caller may read. ``agent_spec`` is what :func:`resolve_agent` returns; ``on_iteration`` is
    called after each iteration (the progress bar). ``env``: the env to use instead of a new
    ``PMETPush-v0`` of these arguments (e.g. one in a ``minari.DataCollector``; the caller
    closes it), ``reset_options`` the options of the unseeded resets that start the later
    iterations."""
    own_env = env is None
    if own_env:
        env = gym.make("PMETPush-v0", scenario=scenario, action_mode=action_mode, max_episode_steps=max_pushes)
    s = trial_seed(seed, t)
    try:
        pol = make_agent(agent_spec, env, s)
        obs, info = env.reset(seed=s)
        pol.reset_trial(info)
        its = []
        for i in range(iterations):
            if i > 0:
                obs, info = env.reset(options=reset_options)
                if "model" in info:  # the object had left the workspace: a new trial began
                    pol.reset_trial(info)
            t_start = info["robot_time"]
            n, terminated, truncated = 0, False, False
            errors = [float(info["true_max_error"])]  # ground truth, for the ladder only
            while not (terminated or truncated):
                action = pol.act(obs, info)
                obs, reward, terminated, truncated, info = env.step(action)
                pol.observe(obs, reward, terminated, info)
                errors.append(float(info["true_max_error"]))
                n += 1
            outcome = "success" if info["is_success"] else "failure" if info.get("failure") else "truncation"
            its.append(
                {
                    "iteration": i + 1,
                    "pushes": n,
                    "success": bool(info["is_success"]),
                    "final_error_mm": round(float(info["true_max_error"]) * 1e3, 6),
                    "robot_time_s": round(float(info["robot_time"] - t_start), 6),
                    "failure": info.get("failure"),
                    "outcome": outcome,
                    **ladder_record(errors),
                }
            )
            if on_iteration is not None:
                on_iteration()
    finally:
        if own_env:
            env.close()
    return {"trial": t + 1, "seed": s, "iterations": its}, pol


def document(
    agent: str,
    scenario: str,
    trials: int,
    iterations: int,
    seed: int,
    max_pushes: int,
    action_mode: str,
    runs: List[Dict[str, Any]],
) -> Dict[str, Any]:
    """The results document from the trials' records (in trial order)."""
    return {
        "schema_version": SCHEMA_VERSION,
        "agent": agent,
        "scenario": scenario,
        "trials": trials,
        "iterations": iterations,
        "seed": seed,
        "max_pushes": max_pushes,
        "action_mode": action_mode,
        "pmet_version": pmet.__version__,
        "runs": runs,
        "summary": summarize(runs, iterations, seed, max_pushes),
    }


def write_document(doc: Dict[str, Any], path: str) -> None:
    """Write a results document as the JSON file that is a pure function of its arguments
    (one-space indent, sorted keys, a final newline; nothing that is not in ``doc``)."""
    with open(path, "w") as f:
        json.dump(doc, f, indent=1, sort_keys=True)
        f.write("\n")


BACKENDS = ("local", "ray")
"""Where :func:`evaluate` runs its trials: in this process, or as Ray tasks (:mod:`pmet.distributed`)."""


def evaluate(
    agent: Union[str, Callable, Policy] = "manipulation_map",
    scenario: str = "peanut",
    trials: int = 10,
    iterations: int = 10,
    seed: int = 0,
    max_pushes: int = 50,
    action_mode: str = "continuous",
    output: Optional[str] = None,
    progress: bool = True,
    backend: str = "local",
    address: Optional[str] = None,
    workers: Optional[int] = None,
) -> Dict[str, Any]:
    """Run ``trials`` × ``iterations`` of the paper's protocol and return the results document
    (and write it as JSON to ``output``).

    ``backend="local"`` (default) runs the trials one after the other in this process;
    ``backend="ray"`` runs each trial as a Ray task (the ``ray`` extra, :mod:`pmet.distributed`)
    on the cluster at ``address`` (None: the running Ray runtime, else a local one started with
    ``workers`` CPUs, default all). Either gives the same file, byte for byte."""
    check_protocol(trials, iterations, seed, max_pushes)
    if backend not in BACKENDS:
        raise InvalidArgumentError(f"invalid argument `backend` = {backend!r}: must be one of {BACKENDS}")
    if backend == "ray":
        from pmet.distributed import RunSpec, run_specs

        t0 = time.perf_counter()
        spec = RunSpec(agent, scenario, trials, iterations, seed, max_pushes, action_mode)
        (doc,), final = run_specs([spec], address=address, workers=workers, progress=progress, final_map=True)
        if output:
            write_document(doc, output)
        return {
            **doc,
            "wall_time": time.perf_counter() - t0,
            "final_map": final.get("map"),
            "final_control_points": final.get("control_points"),
        }
    if address is not None or workers is not None:
        raise InvalidArgumentError("invalid arguments `address` / `workers`: they apply to backend='ray' only")
    agent_spec = resolve_agent(agent)
    t0 = time.perf_counter()
    runs = []
    bar = None
    if progress:
        try:
            from tqdm.auto import tqdm

            bar = tqdm(total=trials * iterations, desc=f"{_agent_label(agent)} on {scenario}", unit="iter", leave=False)
        except ImportError:  # pragma: no cover
            bar = None
    pol = None
    for t in range(trials):
        run, pol = run_trial(
            agent_spec, scenario, iterations, max_pushes, action_mode, t, seed, bar.update if bar is not None else None
        )
        runs.append(run)
    if bar is not None:
        bar.close()
    doc = document(_agent_label(agent), scenario, trials, iterations, seed, max_pushes, action_mode, runs)
    if output:
        write_document(doc, output)
    return {
        **doc,
        "wall_time": time.perf_counter() - t0,
        "final_map": getattr(pol, "map", None),
        "final_control_points": getattr(pol, "control_points", None),
    }


def paired_difference(a: Dict[str, Any], b: Dict[str, Any], seed: int = 0) -> Dict[str, Any]:
    """Paired difference of mean pushes per trial (a − b) over the same trial seeds, with a
    bootstrap 95% CI over trials."""
    if [r["seed"] for r in a["runs"]] != [r["seed"] for r in b["runs"]]:
        raise ValueError("the two evaluations did not use the same trial seeds")
    pa = np.array([np.mean([i["pushes"] for i in r["iterations"]]) for r in a["runs"]])
    pb = np.array([np.mean([i["pushes"] for i in r["iterations"]]) for r in b["runs"]])
    d = pa - pb
    return {"mean_difference": float(d.mean()), "ci95": bootstrap_ci(d, seed), "per_trial": d.tolist()}


def ladder_difference(a: Dict[str, Any], b: Dict[str, Any], seed: int = 0) -> List[Dict[str, Any]]:
    """For each rung of the ladder, the paired difference (a − b) of the per-trial success
    rate over the same trial seeds, with a bootstrap 95% CI over trials."""
    if [r["seed"] for r in a["runs"]] != [r["seed"] for r in b["runs"]]:
        raise ValueError("the two evaluations did not use the same trial seeds")
    out = []
    for k, tol in enumerate(LADDER_MM):
        key = str(tol)

        def rate(doc):
            return np.array([np.mean([i["reached_mm"][key] is not None for i in r["iterations"]]) for r in doc["runs"]])

        d = rate(a) - rate(b)
        out.append(
            {"tolerance_mm": tol, "mean_difference": float(d.mean()), "ci95": bootstrap_ci(d, seed + 7919 * (k + 1))}
        )
    return out


def print_table(doc: Dict[str, Any]) -> None:
    s = doc["summary"]
    print(
        f"{doc['agent']} on {doc['scenario']}: {doc['trials']} trials × {doc['iterations']} iterations, seed {doc['seed']}"
    )
    print(f"{'iteration':>9} {'mean pushes':>11} {'95% CI':>15} {'success':>8}")
    for p in s["per_iteration"]:
        print(
            f"{p['iteration']:>9} {p['mean_pushes']:>11.2f} {p['ci95'][0]:>7.2f}–{p['ci95'][1]:<7.2f} {p['success_rate']:>8.0%}"
        )
    lo, hi = s["mean_pushes_ci95"]
    print(f"{'all':>9} {s['mean_pushes']:>11.2f} {lo:>7.2f}–{hi:<7.2f} {s['success_rate']:>8.0%}")
    if "ladder" in s:
        print_ladder(doc)


def print_ladder(doc: Dict[str, Any]) -> None:
    """The tolerance ladder of a results document."""
    lad = doc["summary"]["ladder"]
    print("tolerance ladder (ground truth: every control point within the tolerance of its goal):")
    print(f"{'tolerance':>9} {'reached':>8} {'95% CI':>13} {'mean pushes to reach':>21}")
    for r in lad["rungs"]:
        m = r["mean_pushes_to_reach"]
        print(
            f"{r['tolerance_mm']:>6} mm {r['success_rate']:>8.0%} {r['ci95'][0]:>6.0%}–{r['ci95'][1]:<6.0%}"
            f" {('%.1f' % m) if m is not None else '–':>21}"
        )
    o, e, f = lad["outcomes"], lad["min_error_mm"], lad["final_error_mm"]
    print(
        f"smallest error, mm: median {e['median']:.1f} ({e['q25']:.1f}–{e['q75']:.1f}); final error: median "
        f"{f['median']:.1f} ({f['q25']:.1f}–{f['q75']:.1f}); ended by success {o['success']}, failure "
        f"{o['failure']}, truncation {o['truncation']}"
    )


class _CallableModule(types.ModuleType):
    """This module's type: calling it calls :func:`evaluate`. Importing ``pmet.evaluate`` binds
    the module to the package attribute that ``pmet/__init__.py`` defines as the function, so
    without this ``pmet.evaluate(...)`` would stop working after the first import of the
    module."""

    def __call__(self, *args: Any, **kwargs: Any) -> Dict[str, Any]:
        return evaluate(*args, **kwargs)


sys.modules[__name__].__class__ = _CallableModule
