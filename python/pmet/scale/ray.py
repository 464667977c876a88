"""Evaluation trials as Ray tasks: ``pmet.evaluate(..., backend="ray")``, ``pmet eval --ray
[ADDRESS]`` and ``pmet sweep`` (agents × scenarios × seeds in one submission).

Needs the ``ray`` extra (``pip install "pmet[ray]"``); ``import pmet`` never imports Ray.

**The unit of work is one trial** (:func:`pmet.evaluation.run_trial`): the iterations of a trial
share a table and the agent's learnt map, so they run in order; trials are independent, each
seeded ``seed * 10007 + t``. A task returns its trial's record, the driver puts the records in
trial order and builds the document exactly as the local run does, so the results file is the
same bytes whatever the worker count and whatever order the tasks finish in.

**Failures.** A sealed trial is never run again: its agent has acted, and an agent that knows
its score (from ``terminated``) could make its worker die after a poor attempt and keep its best
of several. A sealed trial whose worker dies (killed, out of memory, a lost node) is scored as
misses, with the reason (:func:`lost_trial`). An unsealed trial (an in-process agent, ranked
apart) is run again by Ray, up to :data:`MAX_RETRIES` times (``max_retries``); since a trial is
a pure function of its arguments, the retry gives the same record. An exception raised by the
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

import dataclasses
import os
import sys
from dataclasses import dataclass
from typing import Any, Dict, List, Optional, Sequence, Tuple

import numpy as np

from pmet.agents import AgentRef, Policy, parse_agent
from pmet.errors import InvalidArgumentError
from pmet.evaluation.keys import EvaluatorKey
from pmet.evaluation.protocol import RunSpec
from pmet.evaluation.results import ladder_record, pushes_to_goal
from pmet.evaluation.runner import (
    LoadedAgent,
    Sealing,
    load_agent,
    load_run_agents,
    record_private,
    run_document,
    run_trial,
)

MAX_RETRIES = 3
"""How many times Ray runs a trial again whose worker died (Ray's ``max_retries``; its default
is also 3). Each retry repeats the whole trial, which is deterministic."""


def _ray():
    try:
        import ray
    except ImportError as e:
        raise ImportError(f'distributed evaluation needs Ray ({e}); install it with pip install "pmet[ray]"') from e
    return ray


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
    """The agent as it travels to a worker: a string parsed once (:func:`pmet.agents.parse_agent`,
    its path made absolute), a user's ``file.py:factory`` with its file's absolute path."""
    if isinstance(agent, str):
        ref = parse_agent(agent)
        where, _, name = agent.rpartition(":")
        if ref.spec is None and (where.endswith(".py") or "/" in where or os.sep in where):
            return AgentRef(f"{os.path.abspath(where)}:{name}", None)
        return ref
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
    sealing: Optional[Sealing] = None,
    key: Optional[EvaluatorKey] = None,
    push_angles: bool = False,
) -> Tuple[Dict[str, Any], Optional[Dict[str, Any]]]:
    """The body of a Ray task: one trial (:func:`pmet.evaluation.run_trial`) and, if asked, the
    agent's final map. A sealed agent runs in a process of its own on the worker, started once
    per worker and agent (:func:`_worker_agent`)."""
    if cwd not in sys.path:
        sys.path.insert(0, cwd)  # module:factory agents resolve as they do in the driver
    loaded = _worker_agent(agent, sealing, cwd)
    run, pol = run_trial(
        loaded,
        scenario,
        iterations,
        max_pushes,
        action_mode,
        t,
        seed,
        key=key,
        want_map=want_map,
        push_angles=push_angles,
    )
    final = None
    if want_map and getattr(pol, "map", None) is not None:
        m = pol.map
        final = {
            "map": MapSnapshot(m.push_points.copy(), m.normals.copy(), m.q.copy(), m.w.copy()),
            "control_points": np.array(pol.control_points),
        }
    return run, final


_WORKER_AGENTS: Dict[Any, LoadedAgent] = {}
"""A worker's loaded agents (and sealed agents' processes), by agent and sealing."""


def _worker_agent(agent: Any, sealing: Optional[Sealing], cwd: str) -> LoadedAgent:
    """The agent as this worker runs it: loaded once per worker process (in process, or in an
    agent process of its own started from the driver's working directory ``cwd``)."""
    k = (agent.text if isinstance(agent, AgentRef) else agent, sealing)
    try:
        hash(k)
    except TypeError:
        k = None
    if k is not None and k in _WORKER_AGENTS and (_WORKER_AGENTS[k].host is None or _WORKER_AGENTS[k].host.alive()):
        return _WORKER_AGENTS[k]
    here = os.getcwd()
    os.chdir(cwd)
    try:
        loaded = load_agent(agent, sealing)
    finally:
        os.chdir(here)
    if k is not None:
        _WORKER_AGENTS[k] = loaded
    return loaded


_REMOTE: Dict[str, Any] = {}


def _remote(sealed: bool):
    """The trial task: an unsealed trial is run again by Ray if its worker dies
    (:data:`MAX_RETRIES`); a sealed one never (its agent has acted, and a rerun of the same seeds
    would let it keep its best attempt): the driver scores it as misses."""
    name = "sealed" if sealed else "trial"
    if name not in _REMOTE:
        ray = _ray()
        retries = 0 if sealed else MAX_RETRIES
        _REMOTE[name] = ray.remote(num_cpus=1, max_retries=retries, retry_exceptions=False)(_trial_task)
    return _REMOTE[name]


def lost_trial(spec: RunSpec, t: int, reason: str) -> Dict[str, Any]:
    """The record of trial ``t`` of ``spec`` whose worker was lost: every iteration a miss
    (``agent_error``), its errors those of the env left where it started (the env run here,
    without the agent, with the trial's own seeds)."""
    import gymnasium as gym

    from pmet.envs.push import split_truth
    from pmet.evaluation.runner import plan_trial

    plan = plan_trial(spec.scenario, spec.seed, t, spec.key)
    env_id = "PMETPushAngles-v0" if spec.push_angles else "PMETPush-v0"
    env = gym.make(env_id, scenario=plan.where, action_mode=spec.action_mode, max_pushes=spec.max_pushes)
    its = []
    try:
        for i in range(spec.iterations):
            _, info = env.reset(seed=plan.seed) if i == 0 else env.reset()
            public, truth = split_truth(info)
            e = float(truth["true_max_error"])
            its.append(
                {
                    "iteration": i + 1,
                    "pushes": 0,
                    "success": False,
                    "final_error_mm": round(e * 1e3, 6),
                    "robot_time_s": 0.0,
                    "failure": None,
                    "outcome": "agent_error",
                    **ladder_record([e]),
                }
            )
            its[-1]["pushes_to_goal"] = pushes_to_goal(its[-1], spec.max_pushes)
    finally:
        env.close()
    record: Dict[str, Any] = {"trial": t + 1, "seed": None if plan.private else plan.seed, "iterations": its}
    if plan.table is not None:
        record |= {"table": plan.table, "family": plan.family}
    record["agent_error"] = {"iteration": 1, "reason": reason, "timed_out": False}
    return record


def run_specs(
    specs: Sequence[RunSpec],
    address: Optional[str] = None,
    workers: Optional[int] = None,
    progress: bool = True,
    final_map: bool = False,
    sealing: Optional[Sealing] = None,
) -> Tuple[List[Dict[str, Any]], Dict[str, Any]]:
    """Every trial of every run in ``specs`` as one submission of Ray tasks; returns the results
    documents (in the order of ``specs``, each what :func:`pmet.evaluation.evaluate` gives for
    the same arguments) and, with ``final_map``, the last trial's map of the first run
    (``{"map": MapSnapshot, "control_points": array}``, empty for an agent without one).
    ``address`` / ``workers``: as :func:`init`; a runtime this call started is shut down.
    ``sealing``: as the local backend's; each worker starts its own agent process."""
    if not specs:
        raise InvalidArgumentError("invalid argument `specs`: no run to evaluate")
    # the workers fill the cores: an agent process that polls for its messages would take one
    sealing = dataclasses.replace(sealing or Sealing(), spin=0.0)
    loaded = load_run_agents(specs, sealing)  # a bad agent fails here, before Ray starts
    for a in loaded:
        a.close()  # the workers start their own agent processes
    portable = [_portable(s.agent) for s in specs]
    ray = _ray()
    started = init(address, workers)
    try:
        cwd = os.getcwd()
        refs, where = [], {}
        for r, (s, agent) in enumerate(zip(specs, portable)):
            task = _remote(loaded[r].sealed)
            for t in range(s.trials):
                want = final_map and r == 0 and t == s.trials - 1
                args = (agent, s.scenario, s.iterations, s.max_pushes, s.action_mode, t, s.seed, cwd, want)
                ref = task.remote(*args, sealing if loaded[r].sealed else Sealing("in-process"), s.key, s.push_angles)
                refs.append(ref)
                where[ref] = (r, t)
        records, final = _collect(ray, refs, where, specs, loaded, progress)
    finally:
        if started:
            ray.shutdown()
    docs = [run_document(s, loaded[r], [records[(r, t)] for t in range(s.trials)]) for r, s in enumerate(specs)]
    record_private(specs, loaded)
    return docs, final


def _collect(ray, refs, where, specs, loaded, progress: bool):
    """The tasks' records by (run, trial) and the final map, as they finish; a sealed trial
    whose worker was lost is scored as misses (:func:`lost_trial`)."""
    from ray.exceptions import RayError, RayTaskError

    records: Dict[Tuple[int, int], Dict[str, Any]] = {}
    final: Dict[str, Any] = {}
    bar = None
    if progress:
        from tqdm.auto import tqdm

        what = loaded[0].label + f" on {specs[0].scenario}" if len(specs) == 1 else f"{len(specs)} runs"
        bar = tqdm(total=len(refs), desc=what, unit="trial", leave=False)
    pending = list(refs)
    try:
        while pending:
            # up to 64 results at a time, or whatever is done within a second: a call per
            # result would make the driver's work grow with the square of the trial count
            done, pending = ray.wait(pending, num_returns=min(len(pending), 64), timeout=1.0)
            for ref in done:
                r, t = where[ref]
                try:
                    run, fin = ray.get(ref)
                except RayError as e:
                    if not loaded[r].sealed:
                        raise
                    # a sealed trial is never rerun, and no agent can end the run: a lost worker
                    # (or a task that raised) scores the trial as misses
                    why = "raised" if isinstance(e, RayTaskError) else "was lost"
                    print(f"pmet: the Ray task of trial {t + 1} {why}: {e}", file=sys.stderr)
                    reason = f"the Ray worker of this trial {why}; a sealed trial is never rerun"
                    run, fin = lost_trial(specs[r], t, reason), None
                records[(r, t)] = run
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
    return records, final
