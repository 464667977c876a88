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

Schema: ``schema_version`` 3 (:data:`SCHEMA_VERSION`; ``CHANGELOG.md`` says what earlier
versions held). :func:`upgrade` turns a version-2 document into version 3 from its
per-iteration records; :func:`paired_difference` refuses to pair documents it cannot bring to
one version or that differ in push budget.
"""

from __future__ import annotations

import copy
import importlib
import importlib.util
import inspect
import json
import os
import sys
import time
import types
from dataclasses import dataclass
from typing import Any, Callable, Dict, FrozenSet, List, Optional, Sequence, Tuple, Union

import gymnasium as gym
import numpy as np

import pmet  # noqa: F401  (registers the env)
from pmet._schema import TRIAL_STRIDE
from pmet.agents import AgentContext, ManipulationMapAgent, Policy, RandomAgent, agent_seed, is_privileged
from pmet.envs.push import split_truth
from pmet.errors import InvalidArgumentError

__all__ = [
    "evaluate",
    "make_agent",
    "resolve_agent",
    "ResolvedAgent",
    "agent_context",
    "AgentSpecError",
    "pushes_to_goal",
    "upgrade",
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
    "check_trained_seeds",
    "BACKENDS",
    "LADDER_MM",
    "SCHEMA_VERSION",
]

SCHEMA_VERSION = 3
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


@dataclass(frozen=True)
class ResolvedAgent:
    """An agent specification checked and loaded once: what :func:`run_trial` runs."""

    label: str
    """The name results files give it."""
    factory: Callable[[AgentContext], Any]
    """Called once per trial with the trial's :class:`~pmet.agents.AgentContext`; returns a
    :class:`~pmet.agents.Policy`."""
    privileged: bool = False
    """It is given the ground truth (``truth=``) and ranked apart."""
    trained_trial_seeds: FrozenSet[int] = frozenset()
    """Trial seeds it learned from: evaluating on one of them is refused."""


def _factory_arity_check(f: Callable, what: str) -> None:
    """Refuse a factory of the old ``(env, seed)`` form with a line saying what changed."""
    try:
        params = inspect.signature(f).parameters.values()
    except (TypeError, ValueError):  # a builtin or C callable: called as it is
        return
    required = [
        p
        for p in params
        if p.kind in (p.POSITIONAL_ONLY, p.POSITIONAL_OR_KEYWORD) and p.default is inspect.Parameter.empty
    ]
    if len(required) > 1:
        raise AgentSpecError(
            f"invalid argument `agent` = {what}: the factory takes {len(required)} arguments "
            f"({', '.join(p.name for p in required)}); an agent factory takes one, an AgentContext "
            "(observation_space, action_space, action_mode, scenario name, seed, max_pushes): "
            "`def make(ctx)`. Agents are no longer handed the env or the trial seed"
        )


def _trained_seeds(obj: Any) -> FrozenSet[int]:
    seeds = getattr(obj, "trained_trial_seeds", None)
    if seeds is None:
        return frozenset()
    if callable(seeds):
        seeds = seeds()
    try:
        return frozenset(int(s) for s in seeds)
    except (TypeError, ValueError):
        raise AgentSpecError(
            f"invalid `trained_trial_seeds` = {seeds!r} on the agent: an iterable of ints (trial seeds)"
        ) from None


def _user_agent(label: str, factory: Callable, what: str) -> ResolvedAgent:
    _factory_arity_check(factory, what)
    return ResolvedAgent(label, factory, is_privileged(factory), _trained_seeds(factory))


def resolve_agent(spec: Union[str, Callable, Policy, ResolvedAgent]) -> ResolvedAgent:
    """Check an agent specification before anything runs and load it once: a built-in name
    (``manipulation_map``, ``manipulation_map_lookahead``, ``random``), ``map_prior:PATH`` or
    ``map_prior_lookahead:PATH`` (the map agent started from a prior saved by ``pmet
    train-prior``), ``sb3:PATH`` (a model trained by :mod:`pmet.rl`; the ``rl`` extra), a
    ``module:factory`` or ``path/to/file.py:factory`` (imported once, the module from the
    current directory), a factory, or a ready :class:`Policy` (shared by the trials). Raises
    :class:`AgentSpecError` with one line naming what is wrong."""
    if isinstance(spec, ResolvedAgent):
        return spec
    if isinstance(spec, str):
        if spec == "manipulation_map":
            return ResolvedAgent(spec, ManipulationMapAgent.for_context)
        if spec == "manipulation_map_lookahead":
            return ResolvedAgent(spec, lambda ctx: ManipulationMapAgent.for_context(ctx, lookahead={}))
        if spec == "random":
            return ResolvedAgent(spec, RandomAgent.for_context)
        for name, lookahead in (("map_prior:", None), ("map_prior_lookahead:", {})):
            if spec.startswith(name):
                from pmet.prior import prior_factory

                try:
                    f = prior_factory(spec[len(name) :], lookahead)
                except InvalidArgumentError as e:
                    raise AgentSpecError(str(e)) from None
                return ResolvedAgent(spec, f, False, _trained_seeds(f))
        if spec.startswith("sb3:"):
            from pmet.rl import sb3_factory

            try:
                f = sb3_factory(spec[4:])
            except (InvalidArgumentError, ImportError) as e:
                raise AgentSpecError(f"invalid argument `agent` = {spec!r}: {e}") from None
            return ResolvedAgent(spec, f, is_privileged(f), _trained_seeds(f))
        if ":" not in spec:
            raise AgentSpecError(
                f"invalid argument `agent` = {spec!r}: use manipulation_map, manipulation_map_lookahead, random, "
                "map_prior:PATH, map_prior_lookahead:PATH, sb3:PATH, module:factory or path/to/file.py:factory"
            )
        return _user_agent(spec, _load_factory(spec), repr(spec))
    if isinstance(spec, Policy) and not isinstance(spec, type):
        pol = spec
        return ResolvedAgent(type(pol).__name__, lambda ctx: pol, is_privileged(pol), _trained_seeds(pol))
    if callable(spec):
        return _user_agent(getattr(spec, "__name__", type(spec).__name__), spec, repr(spec))
    raise AgentSpecError(f"invalid argument `agent` = {spec!r}: a name, a specification string, a factory or a Policy")


def agent_context(env: gym.Env, trial_seed: int, max_pushes: int) -> AgentContext:
    """The :class:`~pmet.agents.AgentContext` of trial seed ``trial_seed`` in ``env``: its
    spaces (the action space a copy), action mode, the scenario's name (its ``name`` field, not
    its contents), the push budget and the agent seed."""
    return AgentContext(
        observation_space=env.observation_space,
        action_space=copy.deepcopy(env.action_space),
        action_mode=env.unwrapped.action_mode,
        scenario=str(env.unwrapped.scenario.get("name", "")),
        seed=agent_seed(trial_seed),
        max_pushes=int(max_pushes),
    )


def make_agent(spec: Union[str, Callable, Policy, ResolvedAgent], ctx: AgentContext):
    """The policy of ``spec`` (anything :func:`resolve_agent` takes) for one trial."""
    agent = resolve_agent(spec)
    pol = agent.factory(ctx)
    missing = [m for m in ("reset_trial", "act", "observe") if not callable(getattr(pol, m, None))]
    if missing:
        raise AgentSpecError(
            f"the agent factory {agent.label!r} returned {type(pol).__name__}, "
            f"which lacks {', '.join(missing)} of the Policy protocol (reset_trial, act, observe)"
        )
    return pol


def _agent_label(agent: Union[str, Callable, Policy, ResolvedAgent]) -> str:
    if isinstance(agent, ResolvedAgent):
        return agent.label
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


def pushes_to_goal(iteration: Dict[str, Any], max_pushes: int, tolerance_mm: int = 1) -> int:
    """An iteration's pushes to goal at ``tolerance_mm`` (a rung of :data:`LADDER_MM`; 1 mm,
    the paper's criterion, is the headline): the push at which it first came within the
    tolerance, or the whole budget ``max_pushes`` if it never did, however it ended (a
    failure after 3 pushes scores the budget, as a truncation does)."""
    hit = iteration["reached_mm"][str(tolerance_mm)]
    return int(max_pushes) if hit is None else int(hit)


def _per_trial(runs: List[Dict[str, Any]], f: Callable[[Dict[str, Any]], float]) -> np.ndarray:
    """The mean of ``f`` over each trial's iterations, one value per trial (trials are the
    independent units: a trial's iterations share a table and a learning map)."""
    return np.array([np.mean([f(i) for i in r["iterations"]]) for r in runs], dtype=float)


def _ladder_summary(runs: List[Dict[str, Any]], max_pushes: int, seed: int) -> Dict[str, Any]:
    its = [i for r in runs for i in r["iterations"]]
    rungs = []
    for k, tol in enumerate(LADDER_MM):
        key = str(tol)
        per_trial = _per_trial(runs, lambda i: i["reached_mm"][key] is not None)
        to_reach = _per_trial(runs, lambda i: pushes_to_goal(i, max_pushes, tol))
        within = [
            float(np.mean([h is not None and h <= n for h in (i["reached_mm"][key] for i in its)]))
            for n in range(max_pushes + 1)
        ]
        rungs.append(
            {
                "tolerance_mm": tol,
                "success_rate": float(per_trial.mean()),
                "ci95": bootstrap_ci(per_trial, seed + 7919 * (k + 1)),
                "pushes_to_reach": float(to_reach.mean()),
                "pushes_to_reach_ci95": bootstrap_ci(to_reach, seed + 7919 * (k + 1) + 1),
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
    """The summary of a results document from its trials' records: the headline pushes to goal
    (:func:`pushes_to_goal` at 1 mm) with a bootstrap CI over trials, the same per iteration,
    the success rate, the pushes actually made, and the whole ladder."""
    goal = np.array([[pushes_to_goal(it, max_pushes) for it in r["iterations"]] for r in runs], dtype=float)
    made = np.array([[it["pushes"] for it in r["iterations"]] for r in runs], dtype=float)
    success = np.array([[it["success"] for it in r["iterations"]] for r in runs], dtype=float)
    per_iter = []
    for i in range(iterations):
        per_iter.append(
            {
                "iteration": i + 1,
                "pushes_to_goal": float(goal[:, i].mean()),
                "ci95": bootstrap_ci(goal[:, i], seed + i),
                "success_rate": float(success[:, i].mean()),
            }
        )
    return {
        "pushes_to_goal": float(goal.mean()),
        "pushes_to_goal_ci95": bootstrap_ci(goal.mean(axis=1), seed),
        "pushes_made": float(made.mean()),
        "success_rate": float(success.mean()),
        "per_iteration": per_iter,
        "ladder": _ladder_summary(runs, max_pushes, seed),
    }


def upgrade(doc: Dict[str, Any]) -> Dict[str, Any]:
    """A results document in the current schema: a version-3 one as it is, a version-2 one
    rebuilt from its per-iteration records (pushes to goal and every rung counted against
    the budget; ``upgraded_from`` says so). Version 1 has no ladder records to count from and
    is refused."""
    v = doc.get("schema_version", 1)
    if v == SCHEMA_VERSION:
        return doc
    if v != 2:
        raise InvalidArgumentError(
            f"a results file of schema_version {v} cannot be compared with schema {SCHEMA_VERSION}: it has no "
            "per-iteration ladder records to count pushes to goal from; evaluate the agent again"
        )
    out = dict(doc)
    out["schema_version"] = SCHEMA_VERSION
    out["upgraded_from"] = v
    out.setdefault("privileged", False)
    out["runs"] = [
        {**r, "iterations": [{**i, "pushes_to_goal": pushes_to_goal(i, doc["max_pushes"])} for i in r["iterations"]]}
        for r in doc["runs"]
    ]
    out["summary"] = summarize(doc["runs"], doc["iterations"], doc["seed"], doc["max_pushes"])
    return out


def trial_seed(seed: int, t: int) -> int:
    """The seed of trial ``t`` (0-based) of an evaluation with ``seed``: ``seed * 10007 + t``."""
    return int(seed) * TRIAL_STRIDE + int(t)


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


def check_trained_seeds(agent: ResolvedAgent, trials: int, seed: int) -> None:
    """Refuse, before any trial runs, an evaluation whose trial seeds include one ``agent``
    declares it trained on."""
    bad = [t for t in range(trials) if trial_seed(seed, t) in agent.trained_trial_seeds]
    if bad:
        raise InvalidArgumentError(
            f"invalid argument `seed` = {seed}: trial seed {trial_seed(seed, bad[0])} (trial {bad[0] + 1}) is one "
            f"the agent {agent.label!r} trained on; evaluate on other seeds"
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
    unseeded resets that start the later iterations."""
    agent = resolve_agent(agent)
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
            scenario=scenario,
            action_mode=action_mode,
            max_pushes=max_pushes,
            max_episode_steps=max_pushes,
        )
    try:
        pol = make_agent(agent, agent_context(env, s, max_pushes))
        # the ground truth stays here: the policy gets `public`, a privileged one `truth` too
        extra: Callable[[Dict[str, Any]], Dict[str, Any]] = (
            (lambda truth: {"truth": truth}) if agent.privileged else (lambda truth: {})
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
            its.append(record)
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
    privileged: bool = False,
) -> Dict[str, Any]:
    """The results document from the trials' records (in trial order)."""
    return {
        "schema_version": SCHEMA_VERSION,
        "agent": agent,
        "privileged": bool(privileged),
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
    resolved = resolve_agent(agent)
    check_trained_seeds(resolved, trials, seed)
    t0 = time.perf_counter()
    runs = []
    bar = None
    if progress:
        try:
            from tqdm.auto import tqdm

            bar = tqdm(total=trials * iterations, desc=f"{resolved.label} on {scenario}", unit="iter", leave=False)
        except ImportError:  # pragma: no cover
            bar = None
    pol = None
    for t in range(trials):
        run, pol = run_trial(
            resolved, scenario, iterations, max_pushes, action_mode, t, seed, bar.update if bar is not None else None
        )
        runs.append(run)
    if bar is not None:
        bar.close()
    doc = document(
        resolved.label, scenario, trials, iterations, seed, max_pushes, action_mode, runs, resolved.privileged
    )
    if output:
        write_document(doc, output)
    return {
        **doc,
        "wall_time": time.perf_counter() - t0,
        "final_map": getattr(pol, "map", None),
        "final_control_points": getattr(pol, "control_points", None),
    }


def _pair(a: Dict[str, Any], b: Dict[str, Any]) -> Tuple[Dict[str, Any], Dict[str, Any]]:
    """Two results documents brought to the current schema, checked to be pairable: the same
    trial seeds (the same tables, start poses and goals) and the same push budget."""
    a, b = upgrade(a), upgrade(b)
    sa, sb = [r["seed"] for r in a["runs"]], [r["seed"] for r in b["runs"]]
    if sa != sb:
        raise InvalidArgumentError(
            f"the two evaluations did not use the same trial seeds: {sa[:3]}... against {sb[:3]}... "
            f"({len(sa)} and {len(sb)} trials)"
        )
    if a["max_pushes"] != b["max_pushes"]:
        raise InvalidArgumentError(
            f"the two evaluations have different push budgets (max_pushes {a['max_pushes']} and {b['max_pushes']}): "
            "their pushes to goal count a miss differently"
        )
    return a, b


def paired_difference(a: Dict[str, Any], b: Dict[str, Any], seed: int = 0) -> Dict[str, Any]:
    """Paired difference of the mean pushes to goal per trial (a − b) over the same trial
    seeds, with a bootstrap 95% CI over trials. Schema-2 documents are upgraded first
    (:func:`upgrade`)."""
    a, b = _pair(a, b)
    pa = _per_trial(a["runs"], lambda i: pushes_to_goal(i, a["max_pushes"]))
    pb = _per_trial(b["runs"], lambda i: pushes_to_goal(i, b["max_pushes"]))
    d = pa - pb
    return {"mean_difference": float(d.mean()), "ci95": bootstrap_ci(d, seed), "per_trial": d.tolist()}


def ladder_difference(a: Dict[str, Any], b: Dict[str, Any], seed: int = 0) -> List[Dict[str, Any]]:
    """For each rung of the ladder, the paired difference (a − b) of the per-trial success
    rate and of the pushes to reach it, over the same trial seeds, with bootstrap 95% CIs over
    trials."""
    a, b = _pair(a, b)
    out = []
    for k, tol in enumerate(LADDER_MM):
        key = str(tol)
        rate = _per_trial(a["runs"], lambda i: i["reached_mm"][key] is not None) - _per_trial(
            b["runs"], lambda i: i["reached_mm"][key] is not None
        )
        to_reach = _per_trial(a["runs"], lambda i: pushes_to_goal(i, a["max_pushes"], tol)) - _per_trial(
            b["runs"], lambda i: pushes_to_goal(i, b["max_pushes"], tol)
        )
        out.append(
            {
                "tolerance_mm": tol,
                "mean_difference": float(rate.mean()),
                "ci95": bootstrap_ci(rate, seed + 7919 * (k + 1)),
                "pushes_difference": float(to_reach.mean()),
                "pushes_ci95": bootstrap_ci(to_reach, seed + 7919 * (k + 1) + 1),
            }
        )
    return out


def print_table(doc: Dict[str, Any]) -> None:
    doc = upgrade(doc)
    s = doc["summary"]
    lane = " (privileged: sees the ground truth)" if doc.get("privileged") else ""
    print(
        f"{doc['agent']}{lane} on {doc['scenario']}: {doc['trials']} trials × {doc['iterations']} iterations, "
        f"seed {doc['seed']}, budget {doc['max_pushes']} pushes"
    )
    print(f"{'iteration':>9} {'pushes to goal':>14} {'95% CI':>15} {'success':>8}")
    for p in s["per_iteration"]:
        print(
            f"{p['iteration']:>9} {p['pushes_to_goal']:>14.2f} {p['ci95'][0]:>7.2f}–{p['ci95'][1]:<7.2f}"
            f" {p['success_rate']:>8.0%}"
        )
    lo, hi = s["pushes_to_goal_ci95"]
    print(f"{'all':>9} {s['pushes_to_goal']:>14.2f} {lo:>7.2f}–{hi:<7.2f} {s['success_rate']:>8.0%}")
    print(f"(a miss counts as the budget; pushes made per iteration: {s['pushes_made']:.2f})")
    print_ladder(doc)


def print_ladder(doc: Dict[str, Any]) -> None:
    """The tolerance ladder of a results document."""
    lad = upgrade(doc)["summary"]["ladder"]
    print("tolerance ladder (ground truth: every control point within the tolerance of its goal):")
    print(f"{'tolerance':>9} {'reached':>8} {'95% CI':>13} {'pushes to reach':>16}")
    for r in lad["rungs"]:
        print(
            f"{r['tolerance_mm']:>6} mm {r['success_rate']:>8.0%} {r['ci95'][0]:>6.0%}–{r['ci95'][1]:<6.0%}"
            f" {r['pushes_to_reach']:>16.2f}"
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
