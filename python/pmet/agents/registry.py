"""The agent registry: every ``--agent`` string parsed once into a spec, and loaded once."""

from __future__ import annotations

import importlib
import importlib.util
import inspect
import os
import sys
from dataclasses import dataclass
from typing import Any, Callable, Dict, FrozenSet, Optional, Union

from pmet.agents.base import AgentContext, Policy, is_privileged
from pmet.errors import InvalidArgumentError


class AgentSpecError(InvalidArgumentError):
    """An ``--agent`` specification that names no importable factory."""


def _load_factory(spec: str) -> Callable:
    """The factory named by ``module:attr`` (imported with the current directory on the path, as
    ``python -m`` does) or ``path/to/file.py:attr``."""
    where, _, name = spec.rpartition(":")
    if not where or not name:
        raise AgentSpecError(f"invalid argument `agent` = {spec!r}: use {agent_names()}")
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
    action_components: Optional[int] = None
    """The action's width it acts with (2, or 3 in ``PMETPushAngles-v0``), if it declares one
    (``action_components`` on the factory): an evaluation in the other action space is refused
    before any trial. None (the default): it acts in either."""


def check_action_components(n: Any) -> Optional[int]:
    """A declared action width as the harness keeps it: 2 (position, length), 3 (with the angle
    to the normal) or None (undeclared); anything else raises :class:`AgentSpecError` (a
    ``ValueError``). The registry checks an agent's declaration with it, the sealed host the
    declaration its probe sends."""
    if n is None:
        return None
    if isinstance(n, bool) or not isinstance(n, int) or n not in (2, 3):
        raise AgentSpecError(f"invalid `action_components` = {n!r} on the agent: 2, 3 or None")
    return int(n)


def _action_components(obj: Any) -> Optional[int]:
    return check_action_components(getattr(obj, "action_components", None))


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
    return ResolvedAgent(label, factory, is_privileged(factory), _trained_seeds(factory), _action_components(factory))


@dataclass(frozen=True)
class AgentSpec:
    """One entry of the agent :data:`registry`: what an ``--agent`` name stands for."""

    name: str
    """The name: ``manipulation_map``, or the prefix before ``:PATH`` for one that takes a path."""
    entry_point: str
    """``"module:attr"`` of the factory (``attr`` may be dotted, ``Class.method``). One that takes
    no path is the agent factory ``(ctx) -> Policy``; one that takes a path is called with it
    and returns that factory. Imported only when the agent is resolved, so that the evaluation
    never imports the learners or Ray."""
    takes_path: bool = False
    """The name is written ``NAME:PATH`` and the path must exist."""
    kind: str = "builtin"
    """``builtin``, ``model`` (a trained model or prior, from a path), or ``user``."""
    description: str = ""
    """One line for the help text."""
    needs_simulation: bool = False
    """The agent plans on the live simulation (a privileged reference planner): it runs in the
    harness's process, not sealed, and its rows say so."""


registry: Dict[str, AgentSpec] = {}
"""The agent names, name → :class:`AgentSpec` (as Gymnasium's ``registry`` of env specs)."""


def register(
    name: str,
    entry_point: str,
    takes_path: bool = False,
    kind: str = "user",
    description: str = "",
    needs_simulation: bool = False,
) -> AgentSpec:
    """Add an agent name to the :data:`registry` (``pmet eval --agent NAME`` then works). A
    package can also register its agents through the ``pmet.agents`` entry-point group (name →
    ``"module:attr"``), loaded on first use.

    Args:
        name: the agent's name, without ``:`` or ``/``.
        entry_point: ``"module:attr"`` of the factory (see :attr:`AgentSpec.entry_point`);
            imported only when the agent is resolved.
        takes_path: the name is written ``NAME:PATH``, and the entry point is called with the path.
        kind: ``"user"`` (default), ``"builtin"`` or ``"model"``.
        description: one line for the help text.
        needs_simulation: the agent plans on the live simulation (it then runs in process).

    Returns:
        The :class:`AgentSpec` registered (it replaces one of the same name).

    Raises:
        AgentSpecError: a bad name or entry point.
    """
    if not isinstance(name, str) or not name or ":" in name or "/" in name or name.endswith(".py"):
        raise AgentSpecError(f"invalid argument `name` = {name!r}: an agent name has no ':' or '/'")
    if not isinstance(entry_point, str) or entry_point.count(":") != 1:
        raise AgentSpecError(f"invalid argument `entry_point` = {entry_point!r}: must be 'module:attr'")
    spec = AgentSpec(name, entry_point, bool(takes_path), kind, description, bool(needs_simulation))
    registry[name] = spec
    return spec


for _name, _ep, _path, _kind, _what in (
    (
        "manipulation_map",
        "pmet.agents.map:ManipulationMapAgent.for_context",
        False,
        "builtin",
        "the paper's greedy map",
    ),
    ("manipulation_map_lookahead", "pmet.agents.map:lookahead_factory", False, "builtin", "the map with a lookahead"),
    ("random", "pmet.agents.base:RandomAgent.for_context", False, "builtin", "uniformly random pushes"),
    (
        "greedy_true_state_reference",
        "pmet.agents.oracle:make",
        False,
        "builtin",
        "privileged: the best of 128 pushes tried on the true simulation with fresh noise",
    ),
    (
        "lookahead_true_state_reference",
        "pmet.agents.oracle:make_lookahead",
        False,
        "builtin",
        "privileged: two pushes ahead on the true simulation (260 simulated pushes a decision)",
    ),
    (
        "greedy_true_state_bound",
        "pmet.agents.oracle:make",
        False,
        "builtin",
        "the earlier name of greedy_true_state_reference (a reference, not a bound: agents beat it)",
    ),
    ("map_prior", "pmet.agents.prior:prior_factory", True, "model", "the map started from a prior (pmet train-prior)"),
    ("map_prior_lookahead", "pmet.agents.prior:lookahead_prior_factory", True, "model", "the same with the lookahead"),
    (
        "map_config",
        "pmet.agents.prior:config_factory",
        True,
        "model",
        "the map with the lookahead and prior of a JSON file (pmet choose-lookahead)",
    ),
    ("sb3", "pmet.learn.models:sb3_factory", True, "model", "a model trained by pmet train (the rl extra)"),
):
    register(
        _name, _ep, _path, _kind, _what, needs_simulation=_name.endswith(("true_state_reference", "true_state_bound"))
    )
del _name, _ep, _path, _kind, _what

_PLUGINS_LOADED = False


def _load_plugins() -> None:
    """Register the agents of installed packages' ``pmet.agents`` entry points, once."""
    global _PLUGINS_LOADED
    if _PLUGINS_LOADED:
        return
    _PLUGINS_LOADED = True
    from importlib.metadata import entry_points

    for ep in entry_points(group="pmet.agents"):
        if ep.name not in registry:
            register(ep.name, ep.value, kind="user", description=f"from the {ep.dist.name if ep.dist else '?'} package")


def agent_names() -> str:
    """The accepted agent forms, for help texts and errors.

    Returns:
        The registered names (``NAME:PATH`` for those taking a path) and the user forms, as one
        comma-separated line.
    """
    _load_plugins()
    forms = [f"{s.name}:PATH" if s.takes_path else s.name for s in registry.values()]
    return ", ".join(forms + ["module:factory", "path/to/file.py:factory"])


@dataclass(frozen=True)
class AgentRef:
    """An ``--agent`` string parsed once: a plain, picklable value (Ray ships it to its workers,
    which resolve it there)."""

    text: str
    """The string as given: the label results files give the agent."""
    spec: Optional[AgentSpec]
    """The registered spec, or None for a ``module:factory`` / ``file.py:factory``."""
    path: Optional[str] = None
    """The path of a spec that takes one, absolute."""


def parse_agent(text: str) -> AgentRef:
    """Parse an agent string; nothing is imported.

    Args:
        text: a registered name, ``NAME:PATH`` (the path checked to exist), or a user's
            ``module:factory`` / ``path/to/file.py:factory``.

    Returns:
        The :class:`AgentRef`.

    Raises:
        AgentSpecError: one line naming what is wrong.
    """
    if not isinstance(text, str) or not text:
        raise AgentSpecError(f"invalid argument `agent` = {text!r}: use {agent_names()}")
    _load_plugins()
    if text in registry and not registry[text].takes_path:
        return AgentRef(text, registry[text])
    name, sep, rest = text.partition(":")
    spec = registry.get(name)
    if sep and spec is not None and spec.takes_path:
        if not rest:
            raise AgentSpecError(f"invalid argument `agent` = {text!r}: {name}: needs a path ({name}:PATH)")
        path = os.path.abspath(rest)
        if not os.path.exists(path):
            raise AgentSpecError(f"invalid argument `agent` = {text!r}: no file or directory {path}")
        return AgentRef(text, spec, path)
    if spec is not None:
        raise AgentSpecError(f"invalid argument `agent` = {text!r}: {name} takes no path")
    if not sep:
        raise AgentSpecError(f"invalid argument `agent` = {text!r}: no such agent; use {agent_names()}")
    return AgentRef(text, None)


def load_entry_point(entry_point: str) -> Any:
    """Import the object an entry point names.

    Args:
        entry_point: ``"module:attr"`` (``attr`` may be dotted).

    Returns:
        The object.

    Raises:
        ImportError: the module does not import.
        AttributeError: it has no such attribute.
    """
    mod, _, attr = entry_point.partition(":")
    obj: Any = importlib.import_module(mod)
    for part in attr.split("."):
        obj = getattr(obj, part)
    return obj


def _resolve_ref(ref: AgentRef) -> ResolvedAgent:
    if ref.spec is None:
        return _user_agent(ref.text, _load_factory(ref.text), repr(ref.text))
    try:
        target = load_entry_point(ref.spec.entry_point)
        factory = target(ref.path) if ref.spec.takes_path else target
    except ImportError as e:
        raise AgentSpecError(f"invalid argument `agent` = {ref.text!r}: {e}") from None
    except InvalidArgumentError as e:
        msg = str(e)
        raise AgentSpecError(
            msg if msg.startswith("invalid argument") else f"invalid argument `agent` = {ref.text!r}: {msg}"
        ) from None
    if ref.spec.kind == "user":
        return _user_agent(ref.text, factory, repr(ref.text))
    return ResolvedAgent(
        ref.text, factory, is_privileged(factory), _trained_seeds(factory), _action_components(factory)
    )


def resolve_agent(spec: Union[str, AgentRef, Callable, Policy, ResolvedAgent]) -> ResolvedAgent:
    """Check an agent specification before anything runs and load it once.

    Args:
        spec: an agent string (:func:`parse_agent`: a registered name such as
            ``manipulation_map``, ``manipulation_map_lookahead`` and ``random``,
            ``map_prior:PATH`` or ``map_prior_lookahead:PATH`` (the map agent started from a
            prior saved by ``pmet train-prior``), ``sb3:PATH`` (a model trained by
            :mod:`pmet.learn`; the ``rl`` extra), a ``module:factory`` or
            ``path/to/file.py:factory`` (imported once, the module from the current
            directory)), an :class:`AgentRef`, a factory, a ready :class:`Policy` (shared by the
            trials), or a :class:`ResolvedAgent` (returned as it is).

    Returns:
        The :class:`ResolvedAgent`: its label, factory, privilege and declared training seeds.

    Raises:
        AgentSpecError: one line naming what is wrong (a factory of the old ``(env, seed)``
            form among them).
    """
    if isinstance(spec, ResolvedAgent):
        return spec
    if isinstance(spec, str):
        spec = parse_agent(spec)
    if isinstance(spec, AgentRef):
        return _resolve_ref(spec)
    if isinstance(spec, Policy) and not isinstance(spec, type):
        pol = spec
        return ResolvedAgent(
            type(pol).__name__, lambda ctx: pol, is_privileged(pol), _trained_seeds(pol), _action_components(pol)
        )
    if callable(spec):
        return _user_agent(getattr(spec, "__name__", type(spec).__name__), spec, repr(spec))
    raise AgentSpecError(f"invalid argument `agent` = {spec!r}: a name, a specification string, a factory or a Policy")


def make_agent(spec: Union[str, Callable, Policy, ResolvedAgent], ctx: AgentContext):
    """Build one trial's policy.

    Args:
        spec: anything :func:`resolve_agent` takes.
        ctx: the trial's :class:`~pmet.agents.AgentContext`.

    Returns:
        The policy the factory returns for ``ctx``.

    Raises:
        AgentSpecError: ``spec`` does not resolve, or the factory returned no :class:`Policy`
            (``reset_trial``, ``act``, ``observe``).
    """
    agent = resolve_agent(spec)
    pol = agent.factory(ctx)
    missing = [m for m in ("reset_trial", "act", "observe") if not callable(getattr(pol, m, None))]
    if missing:
        raise AgentSpecError(
            f"the agent factory {agent.label!r} returned {type(pol).__name__}, "
            f"which lacks {', '.join(missing)} of the Policy protocol (reset_trial, act, observe)"
        )
    return pol


def agent_label(agent: Union[str, AgentRef, Callable, Policy, ResolvedAgent]) -> str:
    """The name results files give an agent.

    Args:
        agent: an agent string, :class:`AgentRef`, factory, policy or :class:`ResolvedAgent`.

    Returns:
        Its string, its ``label`` (a resolved or loaded agent), or its factory's or class's name.
    """
    if isinstance(getattr(agent, "label", None), str):
        return agent.label
    if isinstance(agent, AgentRef):
        return agent.text
    return agent if isinstance(agent, str) else getattr(agent, "__name__", type(agent).__name__)
