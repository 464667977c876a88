"""Evaluation trials as Ray tasks: ``pmet.evaluate(..., backend="ray")``, ``pmet eval --ray
[ADDRESS]`` and ``pmet sweep`` (agents × scenarios × seeds in one submission).

Needs the ``ray`` extra (``pip install "pmet[ray]"``); ``import pmet`` never imports Ray.

**The unit of work is one trial** (:func:`pmet.evaluate.run_trial`): the iterations of a trial
share a table and the agent's learnt map, so they run in order; trials are independent, each
seeded ``seed * 10007 + t``. A task returns its trial's record, the driver puts the records in
trial order and builds the document exactly as the local run does, so the results file is the
same bytes whatever the worker count and whatever order the tasks finish in.

**Failures.** A task whose worker process dies (killed, out of memory, a lost node) is run again
by Ray, up to :data:`MAX_RETRIES` times (the task option ``max_retries``); since a trial is a
pure function of its arguments, the retry gives the same record. An exception raised by the
trial itself (a bad agent, a :class:`~pmet.errors.PmetError`) is not retried
(``retry_exceptions=False``): it would fail again; it is raised in the driver.

**Agents on workers.** An agent named by a string (``manipulation_map``, ``random``,
``sb3:PATH``, ``module:factory``, ``file.py:factory``) is sent as the string, with paths made
absolute and the driver's working directory put on the worker's ``sys.path``, and each worker
loads it itself; on a cluster of several machines those files and modules must be on every node
(Ray's ``runtime_env``, e.g. ``working_dir``). A factory callable is sent by pickling (it must
be importable on the workers). A ready :class:`~pmet.agents.Policy` object is refused: a local
run shares it between trials, which separate tasks cannot.
"""

from __future__ import annotations

import os
import sys
from dataclasses import dataclass
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple, Union

import numpy as np

from pmet.errors import InvalidArgumentError

__all__ = [
    "RunSpec",
    "MapSnapshot",
    "init",
    "run_specs",
    "sweep",
    "summary_table",
    "write_sweep",
    "MAX_RETRIES",
]

MAX_RETRIES = 3
"""How many times Ray runs a trial again whose worker died (Ray's ``max_retries``; its default
is also 3). Each retry repeats the whole trial, which is deterministic."""


PATH_KINDS = ("sb3", "map_prior", "map_prior_lookahead")
"""Agent specifications ``KIND:PATH`` whose path is made absolute before it travels to a worker."""


def _ray():
    try:
        import ray
    except ImportError as e:
        raise ImportError(f'distributed evaluation needs Ray ({e}); install it with pip install "pmet[ray]"') from e
    return ray


@dataclass(frozen=True)
class RunSpec:
    """One evaluation of a sweep: the arguments of :func:`pmet.evaluate.evaluate` that define
    its results document."""

    agent: Any
    scenario: str = "peanut"
    trials: int = 10
    iterations: int = 10
    seed: int = 0
    max_pushes: int = 50
    action_mode: str = "continuous"


@dataclass(frozen=True)
class MapSnapshot:
    """The arrays of a :class:`~pmet.agents.ManipulationMap` that :func:`pmet.plots.manipulation_map`
    draws, copied out of a worker (the map itself lives in Rust and does not pickle)."""

    push_points: np.ndarray
    normals: np.ndarray
    q: np.ndarray
    w: np.ndarray


def init(address: Optional[str] = None, workers: Optional[int] = None) -> bool:
    """Connect to Ray: to the cluster at ``address`` (``"auto"``: the one this machine belongs
    to; ``ray://host:10001``: a Ray client), or, with ``address`` None, to the runtime already
    initialized in this process, else a new local one with ``workers`` CPUs (default: all of
    this machine's), no dashboard. Returns whether it started or connected (the caller then
    shuts it down), False if a runtime was already up."""
    ray = _ray()
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        raise InvalidArgumentError(f"invalid argument `workers` = {workers!r}: must be a positive int or None")
    if ray.is_initialized():
        if address is not None or workers is not None:
            raise InvalidArgumentError(
                "invalid arguments `address` / `workers`: Ray is already initialized in this process; "
                "pass neither, or call ray.shutdown() first"
            )
        return False
    if address is None:
        ray.init(num_cpus=workers, include_dashboard=False, logging_level="ERROR", log_to_driver=False)
    else:
        if workers is not None:
            raise InvalidArgumentError(
                "invalid argument `workers`: a cluster at an address has its own workers; use it for a local cluster only"
            )
        ray.init(address=address, logging_level="ERROR", log_to_driver=False)
    return True


def _portable(agent: Any) -> Any:
    """The agent as it travels to a worker: string specifications with absolute paths."""
    if isinstance(agent, str):
        where, _, name = agent.rpartition(":")
        if where and (where.endswith(".py") or "/" in where or os.sep in where):
            return f"{os.path.abspath(where)}:{name}"  # path/to/file.py:factory
        kind, _, path = agent.partition(":")
        if kind in PATH_KINDS and path:
            return f"{kind}:{os.path.abspath(path)}"
        return agent
    from pmet.agents import Policy

    if isinstance(agent, Policy) and not isinstance(agent, type):
        raise InvalidArgumentError(
            f"invalid argument `agent` = {type(agent).__name__} object: backend='ray' needs an agent name, "
            "a specification string or a factory; a ready Policy is shared between the trials of a local run, "
            "which separate tasks cannot share"
        )
    return agent


def _trial_task(
    agent: Any,
    scenario: str,
    iterations: int,
    max_pushes: int,
    action_mode: str,
    t: int,
    seed: int,
    cwd: str,
    want_map: bool,
) -> Tuple[Dict[str, Any], Optional[Dict[str, Any]]]:
    """The body of a Ray task: one trial (:func:`pmet.evaluate.run_trial`) and, if asked, the
    agent's final map."""
    if cwd not in sys.path:
        sys.path.insert(0, cwd)  # module:factory agents resolve as they do in the driver
    from pmet.evaluate import resolve_agent, run_trial

    run, pol = run_trial(resolve_agent(agent), scenario, iterations, max_pushes, action_mode, t, seed)
    final = None
    if want_map and getattr(pol, "map", None) is not None:
        m = pol.map
        final = {
            "map": MapSnapshot(m.push_points.copy(), m.normals.copy(), m.q.copy(), m.w.copy()),
            "control_points": np.array(pol.control_points),
        }
    return run, final


_REMOTE: Dict[str, Any] = {}


def _remote():
    if "trial" not in _REMOTE:
        ray = _ray()
        _REMOTE["trial"] = ray.remote(num_cpus=1, max_retries=MAX_RETRIES, retry_exceptions=False)(_trial_task)
    return _REMOTE["trial"]


def run_specs(
    specs: Sequence[RunSpec],
    address: Optional[str] = None,
    workers: Optional[int] = None,
    progress: bool = True,
    final_map: bool = False,
) -> Tuple[List[Dict[str, Any]], Dict[str, Any]]:
    """Every trial of every run in ``specs`` as one submission of Ray tasks; returns the results
    documents (in the order of ``specs``, each what :func:`pmet.evaluate.evaluate` gives for
    the same arguments) and, with ``final_map``, the last trial's map of the first run
    (``{"map": MapSnapshot, "control_points": array}``, empty for an agent without one).
    ``address`` / ``workers``: as :func:`init`; a runtime this call started is shut down."""
    from pmet.evaluate import check_protocol, check_trained_seeds, document, resolve_agent

    if not specs:
        raise InvalidArgumentError("invalid argument `specs`: no run to evaluate")
    portable, resolved = [], []
    for s in specs:
        check_protocol(s.trials, s.iterations, s.seed, s.max_pushes)
        agent = resolve_agent(s.agent)  # a bad specification fails here, before Ray starts
        check_trained_seeds(agent, s.trials, s.seed)
        resolved.append(agent)
        portable.append(_portable(s.agent))
    ray = _ray()
    started = init(address, workers)
    try:
        task, cwd = _remote(), os.getcwd()
        refs, where = [], {}
        for r, (s, agent) in enumerate(zip(specs, portable)):
            for t in range(s.trials):
                want = final_map and r == 0 and t == s.trials - 1
                ref = task.remote(agent, s.scenario, s.iterations, s.max_pushes, s.action_mode, t, s.seed, cwd, want)
                refs.append(ref)
                where[ref] = (r, t)
        records: Dict[Tuple[int, int], Dict[str, Any]] = {}
        final: Dict[str, Any] = {}
        bar = None
        if progress:
            from tqdm.auto import tqdm

            what = resolved[0].label + f" on {specs[0].scenario}" if len(specs) == 1 else f"{len(specs)} runs"
            bar = tqdm(total=len(refs), desc=what, unit="trial", leave=False)
        pending = list(refs)
        try:
            while pending:
                # up to 64 results at a time, or whatever is done within a second: a call per
                # result would make the driver's work grow with the square of the trial count
                done, pending = ray.wait(pending, num_returns=min(len(pending), 64), timeout=1.0)
                for ref, (run, fin) in zip(done, ray.get(done)):
                    records[where[ref]] = run
                    if fin is not None:
                        final = fin
                if bar is not None and done:
                    bar.update(len(done))
        except BaseException:
            for ref in pending:
                ray.cancel(ref, force=True)
            raise
        finally:
            if bar is not None:
                bar.close()
    finally:
        if started:
            ray.shutdown()
    docs = [
        document(
            resolved[r].label,
            s.scenario,
            s.trials,
            s.iterations,
            s.seed,
            s.max_pushes,
            s.action_mode,
            [records[(r, t)] for t in range(s.trials)],
            resolved[r].privileged,
        )
        for r, s in enumerate(specs)
    ]
    return docs, final


def summary_table(docs: Sequence[Dict[str, Any]]) -> str:
    """A Markdown table of results documents, one row a run: agent, scenario, seed, protocol,
    mean pushes to goal (a miss counts as the budget) with its 95 % CI, each rung's success
    rate, the median smallest error, and the share of iterations ended by failure; privileged
    runs (given the ground truth) apart, below the others. A pure function of the documents."""
    from pmet.evaluate import LADDER_MM

    head = (
        "| agent | scenario | seed | trials × iterations | pushes to goal (95% CI) | "
        + " | ".join(f"≤ {t} mm" for t in LADDER_MM)
        + " | smallest error, mm (median) | ended by failure |"
    )
    lines = [head, "|---" * (7 + len(LADDER_MM)) + "|"]
    for d in sorted(docs, key=lambda d: bool(d.get("privileged"))):
        s = d["summary"]
        lad = s["ladder"]
        rungs = {x["tolerance_mm"]: x for x in lad["rungs"]}
        fails = lad["outcomes"]["failure"] / max(1, sum(lad["outcomes"].values()))
        lo, hi = s["pushes_to_goal_ci95"]
        name = d["agent"] + (" (privileged)" if d.get("privileged") else "")
        lines.append(
            f"| {name} | {d['scenario']} | {d['seed']} | {d['trials']} × {d['iterations']} "
            f"| {s['pushes_to_goal']:.1f} ({lo:.1f}–{hi:.1f}) | "
            + " | ".join(f"{rungs[t]['success_rate']:.0%}" for t in LADDER_MM)
            + f" | {lad['min_error_mm']['median']:.1f} | {fails:.0%} |"
        )
    return "\n".join(lines) + "\n"


def sweep(
    agents: Sequence[Union[str, Callable]],
    scenarios: Sequence[str] = ("peanut",),
    seeds: Sequence[int] = (0,),
    trials: int = 10,
    iterations: int = 10,
    max_pushes: int = 50,
    action_mode: str = "continuous",
    out: str = "results/sweep",
    backend: str = "ray",
    address: Optional[str] = None,
    workers: Optional[int] = None,
    progress: bool = True,
) -> List[Tuple[str, Dict[str, Any]]]:
    """Evaluate every agent on every scenario with every seed — with ``backend="ray"`` all their
    trials in one submission — and write one results file per run to ``out``
    (:func:`pmet.evaluate.results_name`: the file ``pmet eval`` writes for the same arguments,
    byte for byte) and the summary table ``out/summary.md`` (:func:`summary_table`). Returns
    (path, document) per run, agents outermost, then scenarios, then seeds."""
    from pmet.evaluate import BACKENDS, _agent_label, evaluate, results_name

    if backend not in BACKENDS:
        raise InvalidArgumentError(f"invalid argument `backend` = {backend!r}: must be one of {BACKENDS}")
    for name, values in (("agents", agents), ("scenarios", scenarios), ("seeds", seeds)):
        if isinstance(values, (str, bytes)) or len(values) == 0:
            raise InvalidArgumentError(f"invalid argument `{name}` = {values!r}: must be a non-empty list")
    specs = [
        RunSpec(a, sc, trials, iterations, sd, max_pushes, action_mode)
        for a in agents
        for sc in scenarios
        for sd in seeds
    ]
    names = [
        results_name(_agent_label(s.agent), s.scenario, trials, iterations, s.seed, max_pushes, action_mode)
        for s in specs
    ]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise InvalidArgumentError(f"invalid arguments: runs would write the same results file ({', '.join(dup)})")
    if backend == "ray":
        docs, _ = run_specs(specs, address, workers, progress)
    else:
        if address is not None or workers is not None:
            raise InvalidArgumentError("invalid arguments `address` / `workers`: they apply to backend='ray' only")
        docs = []
        for s in specs:
            r = evaluate(
                s.agent, s.scenario, s.trials, s.iterations, s.seed, s.max_pushes, s.action_mode, progress=progress
            )
            docs.append({k: v for k, v in r.items() if k not in ("wall_time", "final_map", "final_control_points")})
    return write_sweep(out, docs)


def write_sweep(out: str, docs: Sequence[Dict[str, Any]]) -> List[Tuple[str, Dict[str, Any]]]:
    """Write the results documents of a sweep to ``out`` (:func:`pmet.evaluate.results_name`
    each) and their :func:`summary_table` to ``out/summary.md``; returns (path, document) per
    run."""
    from pmet.evaluate import results_name, write_document

    os.makedirs(out, exist_ok=True)
    paths = []
    for doc in docs:
        name = results_name(
            doc["agent"],
            doc["scenario"],
            doc["trials"],
            doc["iterations"],
            doc["seed"],
            doc["max_pushes"],
            doc["action_mode"],
        )
        path = os.path.join(out, name)
        write_document(doc, path)
        paths.append((path, doc))
    with open(os.path.join(out, "summary.md"), "w") as f:
        f.write(summary_table(docs))
    return paths
