"""Seeded evaluation of any policy on ``PMETPush-v0`` in the paper's protocol: trials of
iterations, each iteration one random goal, counting pushes to the goal.

**Where the agent runs.** An agent named by a string (a registered name, ``NAME:PATH``,
``module:factory``, ``file.py:factory``) runs *sealed*: in a process of its own, one fresh
child per trial (:mod:`pmet.evaluation.sealed`), which holds no reference to the env, the
harness, the truth or the results file; optionally under bubblewrap (``sandbox``). A factory
or a :class:`~pmet.agents.Policy` object given from Python, the privileged reference planners
that plan on the live simulation, and any agent with ``sealing=Sealing("in-process")`` run in
this process (the debugging path). The results file says which (``sealed``, ``sandbox``); an
in-process agent could reach what scores it (docs/env.md).

**What an agent gets.** Its factory is called once per trial with an
:class:`~pmet.agents.AgentContext` (the spaces, the action mode, the scenario's name, the push
budget, the agent seed): never the env, the trial seed or the scenario dict. Its
``reset_trial``, ``act`` and ``observe`` get infos without the ground-truth keys
(:data:`pmet.envs.GROUND_TRUTH_KEYS`). An agent marked :func:`~pmet.agents.privileged` gets
them as an explicit ``truth`` argument (in process also a snapshot of the simulation), and its
results file says ``privileged: true``. An agent that declares ``trained_trial_seeds`` is not
evaluated on any of them.

**Private seeds and tables** (``key``, ``pmet eval --secret``; :mod:`pmet.evaluation.keys`):
trial and agent seeds are HMACs under the evaluator's key, and on a suite split each trial
runs on a private table of the split's distribution. The file records the key's commitment
and lists no trial seed or table.

**Faults.** A sealed agent that raises, sends a bad action, does not answer within its time
or dies scores the rest of its trial as misses (``outcome: "agent_error"``), the trial records
why (``agent_error``), and the evaluation goes on. In process, an agent's exception propagates,
as debugging wants.

**Pushes to goal** (the headline): per iteration, the push at which every control point first
came within 1 mm of its goal (the paper's criterion), and the push budget ``max_pushes`` for an
iteration that never did, however it ended; so losing the object never scores better than
trying. Each rung of the ladder is counted the same way at its tolerance.

**On a suite split** (``scenario="suite:SPLIT"``, docs/suite.md) trial ``t`` runs on table
``t`` of the split (``suite:SPLIT/t``), or on a private table under a key; the agent's context
names the split, never the table. Each trial's record names its table and family.

The results document is a pure function of (agent, scenario, trials, iterations, seed,
max_pushes, action_mode, key): the same arguments give a byte-identical JSON file, sealed or
not, apart from the provenance fields (:data:`pmet.evaluation.results.PROVENANCE_FIELDS`).
Wall-clock time is reported separately (``wall_time`` in the returned dict, never in the file).
"""

from __future__ import annotations

import copy
import sys
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Dict, FrozenSet, List, Optional, Sequence, Tuple, Union

import gymnasium as gym

from pmet import _core
from pmet.agents import AgentContext, Policy, agent_seed
from pmet.agents.registry import AgentRef, ResolvedAgent, load_entry_point, make_agent, parse_agent, resolve_agent
from pmet.envs.push import split_truth
from pmet.errors import InvalidArgumentError
from pmet.evaluation.keys import EvaluatorKey
from pmet.evaluation.protocol import BACKENDS, RunSpec, check_protocol, trial_seed
from pmet.evaluation.results import ladder_record, pushes_to_goal, results_document, write_document
from pmet.evaluation.sealed import DEFAULT_ACT_TIMEOUT, DEFAULT_SPIN, AgentFault, AgentHost
from pmet.suite import family, split_of, table_name, version_of

SEALING_MODES = ("auto", "sealed", "in-process")
"""Where agents run: ``auto`` (sealed wherever the agent is named by a string and does not plan
on the live simulation), ``sealed`` (refuse an agent that cannot be), ``in-process``."""


@dataclass(frozen=True)
class Sealing:
    """How an evaluation runs its agents (the options of ``pmet eval``): not part of what is
    scored, but recorded in the results file (``sealed``, ``sandbox``)."""

    mode: str = "auto"
    """One of :data:`SEALING_MODES`. Default ``auto``."""
    sandbox: bool = False
    """Run the agent's process under bubblewrap (no network, a read-only filesystem, its own
    ``/tmp``). Default false; needs ``bwrap``."""
    act_timeout: float = DEFAULT_ACT_TIMEOUT
    """Seconds an agent has for one decision (and to build its policy), default 60: a guard
    against hangs; a trial that times out is marked ``timed_out``."""
    masks: Tuple[str, ...] = ()
    """Files the sandbox hides (the evaluator's key files)."""
    spin: float = DEFAULT_SPIN
    """Seconds the harness and the agent's process poll for each other's message before they
    block (default 20 ms, :data:`~pmet.evaluation.sealed.DEFAULT_SPIN`): on a virtual machine a
    blocked process's CPU halts, and waking it adds some 100 µs to a push's round trip; polling
    costs the core the agent's process would leave idle. The Ray backend sets 0, its workers
    filling the cores."""

    def __post_init__(self) -> None:
        if self.mode not in SEALING_MODES:
            raise InvalidArgumentError(
                f"invalid argument `sealing.mode` = {self.mode!r}: must be one of {SEALING_MODES}"
            )
        if not (isinstance(self.act_timeout, (int, float)) and self.act_timeout > 0):
            raise InvalidArgumentError(
                f"invalid argument `act_timeout` = {self.act_timeout!r}: must be a positive number of seconds"
            )
        if self.sandbox and self.mode == "in-process":
            raise InvalidArgumentError(
                "invalid arguments `sandbox` with `in_process`: the sandbox holds a sealed agent"
            )


@dataclass
class LoadedAgent:
    """An evaluation run's agent, loaded once: in this process (``resolved``) or in its own
    (``host``); what the results file says of it, and how a trial gets its policy."""

    label: str
    privileged: bool
    trained_trial_seeds: FrozenSet[int]
    sealed: bool
    sandbox: bool = False
    resolved: Optional[ResolvedAgent] = None
    host: Optional[AgentHost] = None
    needs_simulation: bool = field(default=False)
    artifact: Optional[Dict[str, Any]] = None
    """What the agent string names, hashed (:func:`pmet.evaluation.provenance.artifact`)."""
    text: Optional[str] = None
    """The agent string it was loaded from (None for a Python object)."""
    action_components: Optional[int] = None
    """The action width it declares (:attr:`~pmet.agents.ResolvedAgent.action_components`)."""

    def policy(self, ctx: AgentContext):
        """The policy of one trial (sealed: a fresh child of the agent's process)."""
        if self.host is not None:
            return self.host.trial(ctx)
        return make_agent(self.resolved, ctx)

    def close(self) -> None:
        if self.host is not None:
            self.host.close()


def _registry_text(agent: Any) -> Optional[str]:
    if isinstance(agent, AgentRef):
        return agent.text
    return agent if isinstance(agent, str) else None


def load_agent(agent: Any, sealing: Optional[Sealing] = None) -> LoadedAgent:
    """Load ``agent`` once for a run under ``sealing`` (default :class:`Sealing`): sealed, its
    module is imported in the agent's process only, never here; an agent that does not load
    raises :class:`~pmet.agents.AgentSpecError` before any trial."""
    sealing = sealing or Sealing()
    if isinstance(agent, LoadedAgent):
        return agent
    text = _registry_text(agent)
    ref = parse_agent(text) if text is not None else None
    needs_sim = bool(ref is not None and ref.spec is not None and ref.spec.needs_simulation)
    if sealing.mode == "in-process" or ref is None or needs_sim:
        if sealing.mode == "sealed" or sealing.sandbox:
            why = "it plans on the live simulation" if needs_sim else "it is a Python object, not an agent string"
            raise InvalidArgumentError(f"invalid argument `agent` = {agent!r}: cannot run sealed: {why}")
        r = resolve_agent(ref if ref is not None else agent)
        return LoadedAgent(
            r.label,
            r.privileged,
            r.trained_trial_seeds,
            False,
            resolved=r,
            needs_simulation=needs_sim,
            text=text,
            action_components=r.action_components,
        )
    host = AgentHost(
        ref, sandbox=sealing.sandbox, masks=sealing.masks, act_timeout=sealing.act_timeout, spin=sealing.spin
    )
    declared = host.start()
    return LoadedAgent(
        ref.text,
        bool(declared.get("privileged", False)),
        frozenset(int(s) for s in declared.get("trained_trial_seeds", ())),
        True,
        sandbox=sealing.sandbox,
        host=host,
        text=ref.text,
        action_components=declared.get("action_components"),
    )


@dataclass(frozen=True)
class TrialPlan:
    """What the harness alone knows of trial ``t``: its seeds and where it runs."""

    t: int
    seed: int
    """The trial seed (the env's reset seed)."""
    agent_seed: int
    where: Union[str, Dict[str, Any]]
    """The env's scenario: a name, or a private table's scenario dict."""
    table: Optional[str] = None
    """The record's table: ``suite:SPLIT/t``, ``private``, or None off the suite."""
    family: Optional[str] = None
    private: bool = False


def plan_trial(scenario: str, seed: int, t: int, key: Optional[EvaluatorKey] = None) -> TrialPlan:
    """Trial ``t`` of an evaluation on ``scenario`` with ``seed``: public (``seed * 10007 + t``,
    table ``t`` of a split) or, under ``key``, private (HMAC seeds, a private table)."""
    split, v = split_of(scenario), version_of(scenario)
    if key is None:
        s = trial_seed(seed, t)
        if split is None:
            return TrialPlan(t, s, agent_seed(s), scenario)
        name = table_name(split, t, v)
        return TrialPlan(t, s, agent_seed(s), name, name, family(split, t, v))
    s, a = key.trial_seed(seed, t), key.agent_seed(seed, t)
    if split is None:
        return TrialPlan(t, s, a, scenario, private=True)
    tab = _core.suite_private_table(split, key.table_key(split, seed, t, v), v)
    return TrialPlan(t, s, a, dict(tab["scenario"]), "private", str(tab["family"]), private=True)


def agent_context(
    env: gym.Env, trial_seed: int, max_pushes: int, scenario_name: Optional[str] = None, seed: Optional[int] = None
) -> AgentContext:
    """The :class:`~pmet.agents.AgentContext` of a trial in ``env``: its spaces (the action
    space a copy), action mode, the scenario's name (``scenario_name``, else its ``name``
    field; never its contents; on a suite split the split's name), the push budget and the agent
    seed (``seed``, else the public :func:`~pmet.agents.agent_seed` of ``trial_seed``)."""
    name = scenario_name if scenario_name is not None else str(env.unwrapped.scenario.get("name", ""))
    return AgentContext(
        observation_space=env.observation_space,
        action_space=copy.deepcopy(env.action_space),
        action_mode=env.unwrapped.action_mode,
        scenario=name,
        seed=agent_seed(trial_seed) if seed is None else int(seed),
        max_pushes=int(max_pushes),
    )


def run_trial(
    agent: Union[str, Callable, Policy, ResolvedAgent, LoadedAgent],
    scenario: str,
    iterations: int,
    max_pushes: int,
    action_mode: str,
    t: int,
    seed: int,
    on_iteration: Optional[Callable[[], None]] = None,
    env: Optional[gym.Env] = None,
    reset_options: Optional[Dict[str, Any]] = None,
    key: Optional[EvaluatorKey] = None,
    want_map: bool = False,
    push_angles: bool = False,
):
    """Trial ``t`` (0-based) of an evaluation with ``seed``: a fresh env and policy, the seeded
    reset, ``iterations`` goals. Returns the trial's record (``{"trial", "seed", "iterations"}``,
    a pure function of the arguments) and the policy (sealed: a proxy whose ``map`` is the final
    map with ``want_map``). ``agent``: a :class:`LoadedAgent` (:func:`load_agent`), or anything
    :func:`~pmet.agents.resolve_agent` takes, run in this process. ``on_iteration`` is called
    after each iteration (the progress bar). ``env``: the env to use instead of a new
    ``PMETPush-v0`` of these arguments (e.g. one in a ``minari.DataCollector``; the caller
    closes it), ``reset_options`` the options of the unseeded resets that start the later
    iterations; ``key``: private seeds and tables (:func:`plan_trial`); ``push_angles``: in
    ``PMETPushAngles-v0``, the angled action."""
    if not isinstance(agent, LoadedAgent):
        agent = load_agent(agent, Sealing("in-process"))
    plan = plan_trial(scenario, seed, t, key)
    if plan.seed in agent.trained_trial_seeds:
        raise InvalidArgumentError(
            f"invalid argument `seed` = {seed}: trial seed {plan.seed} (trial {t + 1}) is one the agent "
            f"{agent.label!r} trained on; evaluate on other seeds"
        )
    own_env = env is None
    if own_env:
        env = gym.make(
            "PMETPushAngles-v0" if push_angles else "PMETPush-v0",
            scenario=plan.where,
            action_mode=action_mode,
            max_pushes=max_pushes,
            max_episode_steps=max_pushes,
        )
    try:
        ctx = agent_context(
            env, plan.seed, max_pushes, None if split_of(scenario) is None else scenario, plan.agent_seed
        )
        its, fault, pol = _run_iterations(agent, env, ctx, iterations, max_pushes, reset_options, on_iteration, plan)
        if agent.sealed and pol is not None:
            _end_remote(pol, fault, want_map)
    finally:
        if own_env:
            env.close()
    record: Dict[str, Any] = {"trial": t + 1, "seed": None if plan.private else plan.seed, "iterations": its}
    if plan.table is not None:
        record |= {"table": plan.table, "family": plan.family}
    if fault is not None:
        record["agent_error"] = fault
    return record, pol


def _end_remote(pol, fault: Optional[Dict[str, Any]], want_map: bool) -> None:
    """End a sealed trial: the child's last calls and its exit (killed after a fault). Every
    iteration is scored by now: whatever the child does or sends at the end changes nothing."""
    if fault is None:
        try:
            pol.end(want_map)
        except Exception:  # noqa: BLE001 - a bad final map is only a missing plot
            pol.map = None
    pol.close(killed=fault is not None)


def _truth_extra(agent: LoadedAgent, env) -> Callable[[Dict[str, Any]], Dict[str, Any]]:
    """The keyword arguments a policy call gets besides the public info: a privileged agent's
    ``truth`` (in process also a snapshot of the simulation), nothing for any other."""
    if not agent.privileged:
        return lambda truth: {}
    if agent.sealed:
        return lambda truth: {"truth": dict(truth)}
    return lambda truth: {"truth": {**truth, "simulation": env.unwrapped._task.snapshot()}}


def _run_iterations(agent, env, ctx, iterations, max_pushes, reset_options, on_iteration, plan):
    """The trial's iterations: the policy built, reset, pushed. Returns the records, the fault
    (or None) and the policy. After a sealed agent's fault the rest are scored as misses."""
    extra = _truth_extra(agent, env)
    its: List[Dict[str, Any]] = []
    pol, fault = None, None
    try:
        pol = _contained(agent, lambda: agent.policy(ctx), "factory")  # sealed: it forks while the env resets
    except AgentFault as e:
        fault = _fault_record(e, 0)
    obs, info = env.reset(seed=plan.seed)
    public, truth = split_truth(info)
    if fault is None:
        try:
            _contained(agent, lambda: pol.reset_trial(public, **extra(truth)), "reset_trial")
        except AgentFault as e:
            fault = _fault_record(e, 0)
    for i in range(iterations):
        if i > 0:
            obs, info = env.reset(options=reset_options)
            public, truth = split_truth(info)
            if fault is None and "model" in public:  # a new trial began (object or localization lost)
                try:
                    _contained(agent, lambda: pol.reset_trial(public, **extra(truth)), "reset_trial")
                except AgentFault as e:
                    fault = _fault_record(e, i)
        if fault is not None:
            unplayed = [float(truth["true_max_error"])]
            its.append(_iteration_record(i, 0, unplayed, truth, public, public, max_pushes, agent_error=True))
        else:
            record, err = _run_iteration(env, pol, extra, obs, public, truth, i, max_pushes, agent)
            its.append(record)
            if err is not None:
                fault = _fault_record(err, i)
        if on_iteration is not None:
            on_iteration()
    return its, fault, pol


def _fault_record(e: AgentFault, i: int) -> Dict[str, Any]:
    """A trial's ``agent_error``: the iteration (1-based) it happened in, why (a fixed sentence
    of :data:`~pmet.evaluation.sealed.FAULTS`: no text of the agent's reaches the file), and
    whether a time limit did it. The agent's message and traceback go to stderr."""
    print(f"pmet: the agent failed in iteration {i + 1}: {e.reason}", file=sys.stderr)
    if e.detail:
        print(e.detail.rstrip(), file=sys.stderr)
    return {"iteration": i + 1, "reason": e.reason, "timed_out": bool(e.timed_out)}


def _contained(agent: LoadedAgent, call: Callable[[], Any], name: str) -> Any:
    """``call()``, and for a sealed agent any exception it raises (a reply the harness could not
    handle) made an :class:`AgentFault`, so that no agent can end the evaluation."""
    if not agent.sealed:
        return call()
    try:
        return call()
    except AgentFault:
        raise
    except Exception as e:  # noqa: BLE001 - whatever the agent's reply made the harness raise
        raise AgentFault("bad_reply", name, detail=f"{type(e).__name__}: {e}") from None


def _iteration_record(i, n, errors, truth, public, start, max_pushes, agent_error=False) -> Dict[str, Any]:
    """Iteration ``i``'s record from its pushes ``n``, its true errors at the start and after
    each push, its last truth and public info, and its first public info (``start``); with
    ``agent_error`` an iteration the agent's fault cut short or left unplayed (a miss)."""
    success = bool(truth["is_success"]) and not agent_error
    if agent_error:
        outcome = "agent_error"
    else:
        outcome = "success" if success else "failure" if public.get("failure") else "truncation"
    record = {
        "iteration": i + 1,
        "pushes": n,
        "success": success,
        "final_error_mm": round(float(truth["true_max_error"]) * 1e3, 6),
        "robot_time_s": round(float(public["robot_time"] - start["robot_time"]), 6),
        "failure": None if agent_error else public.get("failure"),
        "outcome": outcome,
        **ladder_record(errors),
    }
    record["pushes_to_goal"] = pushes_to_goal(record, max_pushes)
    return record


def _run_iteration(env, pol, extra, obs, public, truth, i: int, max_pushes: int, agent=None):
    """Iteration ``i`` (0-based) of a trial from its reset's observation and split info: the
    agent pushes until the env ends it. Returns the iteration's record, scored on the truth,
    and the sealed agent's fault that cut it short (None if none)."""
    start = public
    sealed = bool(agent is not None and agent.sealed)
    n, terminated, truncated = 0, False, False
    errors = [float(truth["true_max_error"])]
    try:
        while not (terminated or truncated):
            action = (
                _contained(agent, lambda: pol.act(obs, public, **extra(truth)), "act")
                if sealed
                else (pol.act(obs, public, **extra(truth)))
            )
            try:
                obs, reward, terminated, truncated, info = env.step(action)
            except InvalidArgumentError as e:
                if not sealed:
                    raise
                raise AgentFault("bad_action", "act", detail=str(e)) from None
            public, truth = split_truth(info)
            pol.observe(obs, reward, terminated, public, **extra(truth))
            errors.append(float(truth["true_max_error"]))
            n += 1
    except AgentFault as e:
        return _iteration_record(i, n, errors, truth, public, start, max_pushes, agent_error=True), e
    return _iteration_record(i, n, errors, truth, public, start, max_pushes), None


def progress_bar(total: int, desc: str, unit: str):
    """A tqdm progress bar that leaves no line behind, or None without tqdm."""
    try:
        from tqdm.auto import tqdm
    except ImportError:  # pragma: no cover
        return None
    return tqdm(total=total, desc=desc, unit=unit, leave=False)


def check_run(spec: RunSpec, agent: LoadedAgent) -> None:
    """Refuse, before any trial runs, a run whose trial seeds include one ``agent`` declares it
    trained on (a public run's: a private one's cannot be known to any agent), or whose action
    space is not the one it declares it acts in."""
    want = agent.action_components
    if want is not None and want != 2 + int(spec.push_angles):
        raise InvalidArgumentError(
            f"invalid argument `push_angles` = {spec.push_angles}: the agent {agent.label!r} acts with {want} "
            f"components, in {'PMETPushAngles-v0' if want == 3 else 'PMETPush-v0'}"
            + (
                "; evaluate it with push_angles=True (--push-angles)"
                if want == 3
                else "; evaluate it without push_angles"
            )
        )
    for t in range(spec.trials):
        s = plan_trial_seed(spec, t)
        if s in agent.trained_trial_seeds:
            raise InvalidArgumentError(
                f"invalid argument `seed` = {spec.seed}: trial seed {s} (trial {t + 1}) is one the agent "
                f"{agent.label!r} trained on; evaluate on other seeds"
            )


def plan_trial_seed(spec: RunSpec, t: int) -> int:
    """The trial seed of trial ``t`` of ``spec`` (private under its key)."""
    return spec.key.trial_seed(spec.seed, t) if spec.key is not None else trial_seed(spec.seed, t)


def run_provenance(agent: LoadedAgent) -> Dict[str, Any]:
    """Where a run's results come from (a provenance field, left out of the scored bytes): the
    reward version of the env, the agent's artifact (what its string names, hashed), the command
    and the resolved versions of pmet and its key dependencies."""
    from pmet.envs.args import REWARD_VERSION
    from pmet.evaluation.provenance import artifact, command, versions

    art = agent.artifact
    if art is None:
        art = artifact(agent.text) if agent.text is not None else {"kind": "object", "sha256": None}
    return {"reward_version": REWARD_VERSION, "agent_artifact": art, "command": command(), "versions": versions()}


def run_document(spec: RunSpec, agent: LoadedAgent, runs: List[Dict[str, Any]]) -> Dict[str, Any]:
    """The results document of ``spec``'s trial records, as every backend writes it."""
    doc = results_document(
        agent.label,
        spec.scenario,
        spec.trials,
        spec.iterations,
        spec.seed,
        spec.max_pushes,
        spec.action_mode,
        runs,
        agent.privileged,
        sealed=agent.sealed,
        sandbox=agent.sandbox,
        key_commitment=None if spec.key is None else spec.key.commitment,
    )
    if spec.push_angles:  # the angled action's track; a two-component file has no such field
        doc["push_angles"] = True
    doc["provenance"] = run_provenance(agent)
    return doc


def check_private(spec: RunSpec, agent: LoadedAgent) -> Optional[Dict[str, Any]]:
    """The checks of a private run (``spec.key``), before any trial; returns the agent's
    artifact (for the key's ledger) or None. A sealed agent that is not pmet's own must run in
    the sandbox: without it its process runs as the evaluator's user and can read the key (the
    harness's command line names it). And a submitted agent is refused on a seed another
    agent was evaluated on under the key (:func:`pmet.evaluation.keys.check_ledger`)."""
    if spec.key is None:
        return None
    from pmet.evaluation.keys import check_ledger
    from pmet.evaluation.provenance import artifact

    art = artifact(agent.text) if agent.text is not None else {"kind": "object", "sha256": None}
    if agent.sealed and not agent.sandbox and art["kind"] != "builtin":
        raise InvalidArgumentError(
            f"invalid argument `secret` = {spec.key.path or '<key>'!r}: a private evaluation of {agent.label!r} needs "
            "the sandbox (--sandbox): without it the agent's process runs as your user and can read the key"
        )
    check_ledger(spec.key, spec.seed, art, agent.label)
    return art


def load_run_agents(specs: Sequence[RunSpec], sealing: Optional[Sealing]) -> List[LoadedAgent]:
    """Every run's agent, loaded and checked before any trial runs (closed again on an error)."""
    loaded: List[LoadedAgent] = []
    try:
        for s in specs:
            check_protocol(s.trials, s.iterations, s.seed, s.max_pushes)
            agent = load_agent(s.agent, sealing)
            loaded.append(agent)
            check_run(s, agent)
            agent.artifact = check_private(s, agent)
    except BaseException:
        for a in loaded:
            a.close()
        raise
    return loaded


def record_private(specs: Sequence[RunSpec], loaded: Sequence[LoadedAgent]) -> None:
    """Write each private run's (seed, artifact) to its key's ledger, once it has run."""
    from pmet.evaluation.keys import record_ledger

    for s, a in zip(specs, loaded):
        if s.key is not None and a.artifact is not None:
            record_ledger(s.key, s.seed, a.artifact, a.label)


def run_specs_local(
    specs: Sequence[RunSpec],
    address: Optional[str] = None,
    workers: Optional[int] = None,
    progress: bool = True,
    final_map: bool = False,
    sealing: Optional[Sealing] = None,
) -> Tuple[List[Dict[str, Any]], Dict[str, Any]]:
    """The ``local`` backend: every run of ``specs`` here, trial after trial (sealed agents in
    their own processes). Returns the results documents (in the order of ``specs``) and, with
    ``final_map``, the first run's last map (``{"map", "control_points"}``, empty for an agent
    without one)."""
    if address is not None or workers is not None:
        raise InvalidArgumentError("invalid arguments `address` / `workers`: they apply to backend='ray' only")
    loaded = load_run_agents(specs, sealing)
    docs, final = [], {}
    try:
        for r, (s, agent) in enumerate(zip(specs, loaded)):
            bar = progress_bar(s.trials * s.iterations, f"{agent.label} on {s.scenario}", "iter") if progress else None
            runs, pol = [], None
            for t in range(s.trials):
                want = final_map and r == 0 and t == s.trials - 1
                run, pol = run_trial(
                    agent,
                    s.scenario,
                    s.iterations,
                    s.max_pushes,
                    s.action_mode,
                    t,
                    s.seed,
                    bar.update if bar is not None else None,
                    key=s.key,
                    want_map=want,
                    push_angles=s.push_angles,
                )
                runs.append(run)
            if bar is not None:
                bar.close()
            if final_map and r == 0 and getattr(pol, "map", None) is not None:
                final = {"map": pol.map, "control_points": getattr(pol, "control_points", None)}
            docs.append(run_document(s, agent, runs))
        record_private(specs, loaded)
    finally:
        for a in loaded:
            a.close()
    return docs, final


def run_backend(backend: str, specs: Sequence[RunSpec], **options: Any) -> Tuple[List[Dict[str, Any]], Dict[str, Any]]:
    """Run ``specs`` on ``backend``, a name of :data:`BACKENDS`, whose entry point is imported
    only now (the Ray backend needs the ``ray`` extra), with its ``options`` (``address``,
    ``workers``, ``progress``, ``final_map``, ``sealing``: see :func:`run_specs_local`). Every
    backend gives the same documents, byte for byte."""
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
    max_pushes: int = _core.DEFAULT_MAX_PUSHES,
    action_mode: str = "continuous",
    output: Optional[str] = None,
    progress: bool = True,
    backend: str = "local",
    address: Optional[str] = None,
    workers: Optional[int] = None,
    sealing: Optional[Sealing] = None,
    key: Optional[EvaluatorKey] = None,
    signer: Any = None,
    push_angles: bool = False,
) -> Dict[str, Any]:
    """Run ``trials`` × ``iterations`` of the paper's protocol on an agent.

    Args:
        agent: an agent name or specification string, a factory ``(AgentContext) -> Policy``,
            or a :class:`~pmet.agents.Policy` (anything :func:`pmet.agents.resolve_agent` takes).
        scenario: a shipped scenario's name, or a suite split ``"suite:SPLIT"``.
        trials: trials, each a fresh table and shape acquisition.
        iterations: iterations (goals) per trial.
        seed: the evaluation seed, from which the trial seeds come.
        max_pushes: the push budget of an iteration.
        action_mode: ``"continuous"`` or ``"discrete"``.
        output: write the results document as JSON to this path. Default None: do not write.
        progress: show a progress bar (tqdm, where installed).
        backend: ``"local"`` (default) runs the trials one after the other here; ``"ray"`` runs
            each trial as a Ray task (the ``ray`` extra, :mod:`pmet.scale.ray`). Either gives
            the same file, byte for byte.
        address: the Ray cluster. Default None: the running Ray runtime, else a local one.
        workers: the CPUs of a local Ray runtime started here. Default None: all.
        sealing: where the agent runs (a :class:`Sealing`). Default None: ``auto``.
        key: an evaluator key (:func:`pmet.evaluation.keys.load_key`): private seeds and tables.
        signer: an Ed25519 private key (:func:`pmet.evaluation.signing.load_signing_key`) that
            signs the document.
        push_angles: evaluate in ``PMETPushAngles-v0`` (the angled action); the document then
            says ``push_angles: true``. Default false.

    Returns:
        The results document, with ``wall_time`` (s) and, of a map agent, the last trial's
        ``final_map`` and ``final_control_points`` added (else None; not in the written file).

    Raises:
        InvalidArgumentError: a protocol argument out of range, or an agent that cannot be
            resolved (:class:`~pmet.agents.AgentSpecError`).
    """
    check_protocol(trials, iterations, seed, max_pushes)
    t0 = time.perf_counter()
    spec = RunSpec(agent, scenario, trials, iterations, seed, max_pushes, action_mode, key, bool(push_angles))
    (doc,), final = run_backend(
        backend, [spec], address=address, workers=workers, progress=progress, final_map=True, sealing=sealing
    )
    if signer is not None:
        from pmet.evaluation.signing import sign_document

        doc = sign_document(doc, signer)
    if output:
        write_document(doc, output)
    return {
        **doc,
        "wall_time": time.perf_counter() - t0,
        "final_map": final.get("map"),
        "final_control_points": final.get("control_points"),
    }
