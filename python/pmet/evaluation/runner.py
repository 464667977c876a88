"""Seeded evaluation of any policy on ``PMETPush-v0`` in the paper's protocol: trials of
iterations, each iteration one random goal, counting pushes to the goal.

**What an agent gets.** Its factory is called once per trial with an
:class:`~pmet.agents.AgentContext` (the spaces, the action mode, the scenario's name, the push
budget, an agent seed derived one-way from the trial seed): never the env, the trial seed or
the scenario dict. Its ``reset_trial``, ``act`` and ``observe`` get infos without the
ground-truth keys (:data:`pmet.envs.GROUND_TRUTH_KEYS`); the harness keeps those to score. An
agent marked :func:`~pmet.agents.privileged` gets them as an explicit ``truth`` argument, and
its results file says ``privileged: true``. An agent that declares ``trained_trial_seeds`` is
not evaluated on any of them.

**Pushes to goal** (the headline): per iteration, the push at which every control point first
came within 1 mm of its goal (the paper's criterion), and the push budget ``max_pushes`` for an
iteration that never did, whether it ended in failure or truncation; so losing the object never
scores better than trying. Each rung of the ladder is counted the same way at its tolerance.

**On a suite split** (``scenario="suite:SPLIT"``, docs/suite.md) trial ``t`` runs on table
``t`` of the split (``suite:SPLIT/t``), so ``trials`` is the number of tables; the agent's
context names the split, never the table, which is ground truth. Each trial's record names its
table and family, and the summary adds the families.

The results document is a pure function of (agent, scenario, trials, iterations, seed,
max_pushes, action_mode): the same arguments give a byte-identical JSON file. Wall-clock time
is reported separately (``wall_time`` in the returned dict, never in the file).
"""

from __future__ import annotations

import copy
import time
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple, Union

import gymnasium as gym

from pmet.agents import AgentContext, Policy, agent_seed
from pmet.agents.registry import ResolvedAgent, load_entry_point, make_agent, resolve_agent
from pmet.envs.push import split_truth
from pmet.errors import InvalidArgumentError
from pmet.evaluation.protocol import BACKENDS, RunSpec, check_protocol, check_trained_seeds, trial_seed
from pmet.evaluation.results import document, ladder_record, pushes_to_goal, write_document
from pmet.suite import family, split_of, table_name


def agent_context(env: gym.Env, trial_seed: int, max_pushes: int, scenario_name: Optional[str] = None) -> AgentContext:
    """The :class:`~pmet.agents.AgentContext` of trial seed ``trial_seed`` in ``env``: its
    spaces (the action space a copy), action mode, the scenario's name (``scenario_name``, else
    its ``name`` field; never its contents; on a suite split the split's name, never the
    table's), the push budget and the agent seed."""
    name = scenario_name if scenario_name is not None else str(env.unwrapped.scenario.get("name", ""))
    return AgentContext(
        observation_space=env.observation_space,
        action_space=copy.deepcopy(env.action_space),
        action_mode=env.unwrapped.action_mode,
        scenario=name,
        seed=agent_seed(trial_seed),
        max_pushes=int(max_pushes),
    )


def run_trial(
    agent: Union[str, Callable, Policy, ResolvedAgent],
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
    caller may read. ``agent`` is anything :func:`resolve_agent` takes (resolve it once for
    many trials); its factory gets the trial's :func:`agent_context`, its policy infos without
    the ground truth (a privileged one gets it as ``truth=``), and a trial seed it declares
    it trained on is refused. ``on_iteration`` is called after each iteration (the progress
    bar). ``env``: the env to use instead of a new ``PMETPush-v0`` of these arguments (e.g. one
    in a ``minari.DataCollector``; the caller closes it), ``reset_options`` the options of the
    unseeded resets that start the later iterations. On a suite split (``"suite:SPLIT"``) the
    trial runs on table ``t`` of the split, and the record names it and its family."""
    agent = resolve_agent(agent)
    split = split_of(scenario)
    where = scenario if split is None else table_name(split, t)
    s = trial_seed(seed, t)
    if s in agent.trained_trial_seeds:
        raise InvalidArgumentError(
            f"invalid argument `seed` = {seed}: trial seed {s} (trial {t + 1}) is one the agent {agent.label!r} "
            "trained on; evaluate on other seeds"
        )
    own_env = env is None
    if own_env:
        env = gym.make(
            "PMETPush-v0",
            scenario=where,
            action_mode=action_mode,
            max_pushes=max_pushes,
            max_episode_steps=max_pushes,
        )
    try:
        pol = make_agent(agent, agent_context(env, s, max_pushes, None if split is None else scenario))
        # the ground truth stays here: the policy gets `public`, a privileged one `truth` too,
        # with a snapshot of the simulation (the true state and the true table)
        extra: Callable[[Dict[str, Any]], Dict[str, Any]] = (
            (lambda truth: {"truth": {**truth, "simulation": env.unwrapped._task.snapshot()}})
            if agent.privileged
            else (lambda truth: {})
        )
        obs, info = env.reset(seed=s)
        public, truth = split_truth(info)
        pol.reset_trial(public, **extra(truth))
        its = []
        for i in range(iterations):
            if i > 0:
                obs, info = env.reset(options=reset_options)
                public, truth = split_truth(info)
                if "model" in public:  # the object had left the workspace: a new trial began
                    pol.reset_trial(public, **extra(truth))
            its.append(_run_iteration(env, pol, extra, obs, public, truth, i, max_pushes))
            if on_iteration is not None:
                on_iteration()
    finally:
        if own_env:
            env.close()
    record: Dict[str, Any] = {"trial": t + 1, "seed": s, "iterations": its}
    if split is not None:
        record |= {"table": where, "family": family(split, t)}
    return record, pol


def _run_iteration(env, pol, extra, obs, public, truth, i: int, max_pushes: int) -> Dict[str, Any]:
    """Iteration ``i`` (0-based) of a trial from its reset's observation and split info: the
    agent pushes until the env ends it; returns the iteration's record, scored on the truth."""
    t_start = public["robot_time"]
    n, terminated, truncated = 0, False, False
    errors = [float(truth["true_max_error"])]
    while not (terminated or truncated):
        action = pol.act(obs, public, **extra(truth))
        obs, reward, terminated, truncated, info = env.step(action)
        public, truth = split_truth(info)
        pol.observe(obs, reward, terminated, public, **extra(truth))
        errors.append(float(truth["true_max_error"]))
        n += 1
    success = bool(truth["is_success"])
    outcome = "success" if success else "failure" if public.get("failure") else "truncation"
    record = {
        "iteration": i + 1,
        "pushes": n,
        "success": success,
        "final_error_mm": round(float(truth["true_max_error"]) * 1e3, 6),
        "robot_time_s": round(float(public["robot_time"] - t_start), 6),
        "failure": public.get("failure"),
        "outcome": outcome,
        **ladder_record(errors),
    }
    record["pushes_to_goal"] = pushes_to_goal(record, max_pushes)
    return record


def run_specs_local(
    specs: Sequence[RunSpec],
    address: Optional[str] = None,
    workers: Optional[int] = None,
    progress: bool = True,
    final_map: bool = False,
) -> Tuple[List[Dict[str, Any]], Dict[str, Any]]:
    """The ``local`` backend: every run of ``specs`` in this process, trial after trial. Returns
    the results documents (in the order of ``specs``) and, with ``final_map``, the first run's
    last map (``{"map", "control_points"}``, empty for an agent without one)."""
    if address is not None or workers is not None:
        raise InvalidArgumentError("invalid arguments `address` / `workers`: they apply to backend='ray' only")
    resolved = []
    for s in specs:
        check_protocol(s.trials, s.iterations, s.seed, s.max_pushes)
        agent = resolve_agent(s.agent)
        check_trained_seeds(agent, s.trials, s.seed)
        resolved.append(agent)
    docs, final = [], {}
    for r, (s, agent) in enumerate(zip(specs, resolved)):
        bar = progress_bar(s.trials * s.iterations, f"{agent.label} on {s.scenario}", "iter") if progress else None
        runs, pol = [], None
        for t in range(s.trials):
            run, pol = run_trial(
                agent,
                s.scenario,
                s.iterations,
                s.max_pushes,
                s.action_mode,
                t,
                s.seed,
                bar.update if bar is not None else None,
            )
            runs.append(run)
        if bar is not None:
            bar.close()
        if final_map and r == 0 and getattr(pol, "map", None) is not None:
            final = {"map": pol.map, "control_points": getattr(pol, "control_points", None)}
        docs.append(
            document(
                agent.label,
                s.scenario,
                s.trials,
                s.iterations,
                s.seed,
                s.max_pushes,
                s.action_mode,
                runs,
                agent.privileged,
            )
        )
    return docs, final


def progress_bar(total: int, desc: str, unit: str):
    """A tqdm progress bar that leaves no line behind, or None without tqdm."""
    try:
        from tqdm.auto import tqdm
    except ImportError:  # pragma: no cover
        return None
    return tqdm(total=total, desc=desc, unit=unit, leave=False)


def run_backend(backend: str, specs: Sequence[RunSpec], **options: Any) -> Tuple[List[Dict[str, Any]], Dict[str, Any]]:
    """Run ``specs`` on ``backend``, a name of :data:`BACKENDS`, whose entry point is imported
    only now (the Ray backend needs the ``ray`` extra), with its ``options`` (``address``,
    ``workers``, ``progress``, ``final_map``: see :func:`run_specs_local`). Every backend gives
    the same documents, byte for byte."""
    if backend not in BACKENDS:
        raise InvalidArgumentError(f"invalid argument `backend` = {backend!r}: must be one of {tuple(BACKENDS)}")
    if not specs:
        raise InvalidArgumentError("invalid argument `specs`: no run to evaluate")
    return load_entry_point(BACKENDS[backend])(specs, **options)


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
    ``backend="ray"`` runs each trial as a Ray task (the ``ray`` extra, :mod:`pmet.scale.ray`)
    on the cluster at ``address`` (None: the running Ray runtime, else a local one started with
    ``workers`` CPUs, default all). Either gives the same file, byte for byte."""
    check_protocol(trials, iterations, seed, max_pushes)
    t0 = time.perf_counter()
    spec = RunSpec(agent, scenario, trials, iterations, seed, max_pushes, action_mode)
    (doc,), final = run_backend(backend, [spec], address=address, workers=workers, progress=progress, final_map=True)
    if output:
        write_document(doc, output)
    return {
        **doc,
        "wall_time": time.perf_counter() - t0,
        "final_map": final.get("map"),
        "final_control_points": final.get("control_points"),
    }
