"""The argument types and option groups the ``pmet`` commands share.

Every type is an argparse ``type=``: it returns the parsed value or raises
:class:`argparse.ArgumentTypeError` with one line, which argparse prints as
``pmet CMD: error: argument --OPTION: ...`` before exiting with status 2. The checks that
need more than one argument, or a loaded agent, raise :class:`UsageError`, which
:func:`pmet.cli.main` prints the same way.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
from typing import Any, Callable, Dict, List, Tuple

import numpy as np

from pmet._core import DEFAULT_MAX_PUSHES
from pmet.agents.registry import AgentRef, AgentSpecError, agent_names, parse_agent, registry
from pmet.errors import PmetError
from pmet.sim import load_scenario, scenarios

FORMATTER = argparse.ArgumentDefaultsHelpFormatter
"""The help formatter of every parser: each option's help ends with its default."""


class UsageError(Exception):
    """A usage error found after parsing: one line, printed as ``pmet CMD: error: LINE``, exit 2."""


AGENT_ERROR = "invalid argument `agent`"
"""How every :class:`~pmet.agents.AgentSpecError` message starts."""


class ArgumentParser(argparse.ArgumentParser):
    """argparse's parser (its subparsers are of this class too), except that a bad agent string
    is one line, ``pmet CMD: error: argument --agent: ...``, without the usage above it: the
    same line as an agent that parses but does not load (found after parsing)."""

    def error(self, message: str):
        if AGENT_ERROR in message:
            self.exit(2, f"{self.prog}: error: {message}\n")
        super().error(message)


def int_at_least(low: int, what: str) -> Callable[[str], int]:
    """argparse type: an integer >= ``low``, described as ``what`` in its errors."""

    def parse(text: str) -> int:
        try:
            n = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be {what}, got {text!r}") from None
        if n < low:
            raise argparse.ArgumentTypeError(f"must be {what}, got {n}")
        return n

    parse.__name__ = what  # argparse names the type in its messages
    return parse


count = int_at_least(0, "a non-negative integer")
"""argparse type: an integer >= 0."""
positive = int_at_least(1, "a positive integer")
"""argparse type: an integer >= 1."""


def seed(text: str) -> int:
    """argparse type: a seed, a non-negative integer below 2**63."""
    n = count(text)
    if n >= 2**63:
        raise argparse.ArgumentTypeError(f"must be below 2**63, got {n}")
    return n


def scenario(text: str) -> str:
    """argparse type: a shipped scenario name, a scenario JSON file that loads, a suite table
    (``suite:SPLIT/INDEX``) or a suite split (``suite:SPLIT``)."""
    from pmet.suite import parse

    if text in scenarios():
        return text
    try:
        if parse(text) is not None:
            return text
    except PmetError as e:
        raise argparse.ArgumentTypeError(str(e)) from None
    if text.endswith(".json") and os.path.isfile(text):
        try:
            load_scenario(text)
        except PmetError as e:
            raise argparse.ArgumentTypeError(str(e)) from None
        return text
    raise argparse.ArgumentTypeError(
        f"unknown scenario {text!r}: a shipped name ({', '.join(scenarios())}), a scenario JSON file, "
        "suite:SPLIT or suite:SPLIT/INDEX (suite@2:... for suite version 2)"
    )


def comma_list(parse: Callable[[str], Any], what: str) -> Callable[[str], list]:
    """argparse type: comma-separated items, each parsed by ``parse``; at least one."""

    def parse_list(text: str) -> list:
        items = [parse(t.strip()) for t in text.split(",") if t.strip()]
        if not items:
            raise argparse.ArgumentTypeError(f"need at least one {what}")
        return items

    parse_list.__name__ = f"comma-separated {what}s"
    return parse_list


def _scenarios(text: str) -> List[str]:
    """One item of :func:`scenario_list`: a scenario, or a range of suite tables
    ``suite:SPLIT/A..B`` (A to B inclusive)."""
    head, sep, tail = text.rpartition("/")
    a, dots, b = tail.partition("..")
    if sep and dots and head.startswith(("suite:", "suite@")) and a.isdigit() and b.isdigit():
        if int(b) < int(a):
            raise argparse.ArgumentTypeError(f"empty table range {text!r}: {b} < {a}")
        return [scenario(f"{head}/{i}") for i in range(int(a), int(b) + 1)]
    return [scenario(text)]


def scenario_list(text: str) -> List[str]:
    """argparse type: comma-separated scenarios, each as :func:`scenario`, or a range of a
    suite split's tables, ``suite:train/0..39``; at least one."""
    return [s for item in comma_list(_scenarios, "scenario")(text) for s in item]


def budgets(text: str) -> Tuple[int, ...]:
    """argparse type: comma-separated positive push budgets (empty: none), sorted, unique."""
    out = []
    for part in filter(None, (p.strip() for p in text.split(","))):
        out.append(positive(part.replace("_", "")))
    return tuple(sorted(set(out)))


def _positive_number(text: str, what: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a positive {what}, got {text!r}") from None
    if not (np.isfinite(v) and v > 0):
        raise argparse.ArgumentTypeError(f"must be a positive {what}, got {text}")
    return v


def millimetres(text: str) -> float:
    """argparse type: a positive, finite number of millimetres (returned in mm)."""
    return _positive_number(text, "number of millimetres")


def positive_float(text: str) -> float:
    """argparse type: a positive, finite number."""
    return _positive_number(text, "number")


def stages(text: str) -> List[Tuple[float, int]]:
    """argparse type: comma-separated TOLERANCE_MM:PUSHES curriculum stages, as (m, pushes)."""
    out = []
    for part in filter(None, (p.strip() for p in text.split(","))):
        tol, sep, pushes = part.partition(":")
        if not sep:
            raise argparse.ArgumentTypeError(f"stage {part!r}: use TOLERANCE_MM:PUSHES, e.g. 5:40000")
        out.append((millimetres(tol) * 1e-3, positive(pushes.replace("_", ""))))
    if not out:
        raise argparse.ArgumentTypeError("need at least one stage")
    return out


def agent(text: str) -> AgentRef:
    """argparse type: an agent string parsed by :func:`pmet.agents.parse_agent` (a registered
    name, ``NAME:PATH`` with the path checked to exist, ``module:factory`` or
    ``path/to/file.py:factory``); nothing is imported yet."""
    try:
        return parse_agent(text)
    except AgentSpecError as e:
        raise argparse.ArgumentTypeError(str(e)) from None


agent.__name__ = "agent"
agent_list = comma_list(agent, "agent")
"""argparse type: comma-separated agents, each as :func:`agent`."""


def agent_help() -> str:
    """The accepted agent forms (:func:`pmet.agents.agent_names`) and what the registry says of
    those that take a path."""
    paths = [f"{s.name}: {s.description}" for s in registry.values() if s.takes_path and s.description]
    return (
        agent_names()
        + (f" ({'; '.join(paths)})" if paths else "")
        + "; a module:factory is imported from the current directory, and a factory is called as factory(ctx) "
        "per trial, ctx a pmet.agents.AgentContext, and returns a Policy"
    )


def resolve_agents(args: argparse.Namespace, dest: str, portable: bool = False, sealing: Any = None) -> None:
    """Load the agent (an :class:`AgentRef`) or agents (a list of them) in ``args.<dest>`` once,
    under the command's sealing options (:func:`sealing`; or ``sealing``), and store the result
    back: a :class:`~pmet.evaluation.runner.LoadedAgent` (sealed: its module imported in the
    agent's own process only, never in this one), which the evaluation runs as it is. With
    ``portable`` (the trials run as Ray tasks, each worker loading the agent itself) the agent's
    string is kept, and the Ray backend checks that it loads. An agent that cannot be loaded
    raises :class:`AgentSpecError`, one line."""
    from pmet.evaluation.runner import load_agent

    chosen = sealing if sealing is not None else sealing_of(args)

    def load(ref: AgentRef) -> Any:
        return ref.text if portable else load_agent(ref, chosen)

    value = getattr(args, dest)
    setattr(args, dest, [load(r) for r in value] if isinstance(value, list) else load(value))


def check_model_action(ref: Any, push_angles: bool) -> None:
    """Refuse, before any trial, an ``sb3:`` model (a training directory or a model file beside
    its ``meta.json``) trained in the other action space than the one asked for (its
    ``meta.json`` says ``push_angles``), naming the option to give. Other agents, and a model
    whose ``meta.json`` cannot be found or read (its loading names that), pass."""
    if not isinstance(ref, AgentRef) or ref.spec is None or ref.spec.name != "sb3" or ref.path is None:
        return
    from pmet.learn.models import model_paths

    try:
        _, meta = model_paths(ref.path)
        with open(meta) as f:
            angled = bool(json.load(f).get("env_kwargs", {}).get("push_angles", False))
    except (PmetError, OSError, ValueError):
        return
    if angled != bool(push_angles):
        raise UsageError(
            f"argument --agent: {ref.text} was trained with push_angles={angled}; "
            + ("give --push-angles (PMETPushAngles-v0)" if angled else "drop --push-angles (PMETPush-v0)")
        )


def add_sealing_options(p: argparse.ArgumentParser) -> None:
    """Where the agent runs, and the evaluator's key: ``--in-process``, ``--sandbox``,
    ``--act-timeout``, ``--secret`` (:func:`sealing_of`, :func:`evaluator_key`)."""
    p.add_argument(
        "--in-process",
        action="store_true",
        help="run the agent in this process, for debugging: it could reach what scores it, so its results file says "
        "sealed: false and the leaderboard ranks it apart (default: sealed, the agent in a process of its own, "
        "one fresh child per trial)",
    )
    p.add_argument(
        "--sandbox",
        action="store_true",
        help="run the sealed agent's process under bubblewrap (Debian's bubblewrap): no network, a read-only "
        "filesystem, its own /tmp; an error where bwrap cannot start",
    )
    p.add_argument(
        "--act-timeout",
        type=positive_float,
        default=60.0,
        help="seconds a sealed agent has for one push (a guard against hangs: a trial that runs out is scored as "
        "misses and marked timed_out, which depends on the machine's speed)",
    )
    p.add_argument(
        "--sign",
        default=None,
        metavar="SIGNING_KEY",
        help="sign the results file with this Ed25519 key (pmet keygen --signing SIGNING_KEY), which pmet "
        "leaderboard --trust checks",
    )
    p.add_argument(
        "--secret",
        default=None,
        metavar="KEYFILE",
        help="an evaluator key (pmet keygen KEYFILE): private trial seeds, agent seeds and suite tables; the results "
        "file records the key's SHA-256 commitment and no trial seed (default: the public seeds, seed*10007 + t)",
    )


def sealing_of(args: argparse.Namespace) -> Any:
    """The :class:`~pmet.evaluation.runner.Sealing` of :func:`add_sealing_options`' arguments
    (the default, sealed where possible, for a command without them)."""
    from pmet.evaluation.runner import Sealing

    if getattr(args, "in_process", False) and getattr(args, "sandbox", False):
        raise UsageError("argument --sandbox: not with --in-process (the sandbox holds a sealed agent)")
    masks = tuple(p for p in (getattr(args, "secret", None), getattr(args, "sign", None)) if p)
    return Sealing(
        "in-process" if getattr(args, "in_process", False) else "auto",
        sandbox=bool(getattr(args, "sandbox", False)),
        act_timeout=float(getattr(args, "act_timeout", 60.0)),
        masks=masks,
    )


def evaluator_key(args: argparse.Namespace) -> Any:
    """The evaluator key of ``--secret`` (loaded once into ``args.key``), or None."""
    if getattr(args, "key", None) is None and getattr(args, "secret", None):
        from pmet.evaluation.keys import load_key

        try:
            args.key = load_key(args.secret)
        except PmetError as e:
            raise UsageError(f"argument --secret: {e}") from None
    return getattr(args, "key", None)


def installed(package: str) -> bool:
    """Whether ``package`` is installed, without importing it: a module with a file (a directory
    of that name without ``__init__.py``, such as Ray's ``/tmp/ray``, is only a namespace)."""
    spec = importlib.util.find_spec(package)
    return spec is not None and spec.origin is not None


def require_ray() -> None:
    """Refuse a command that needs Ray when Ray is not installed."""
    if not installed("ray"):
        raise UsageError('argument --ray: Ray is not installed: pip install "pmet[ray]"')


def require_minari() -> None:
    """Refuse a command that needs Minari when Minari is not installed."""
    if not installed("minari"):
        raise UsageError('Minari is not installed: pip install "pmet[minari]"')


def add_protocol_options(p: argparse.ArgumentParser) -> None:
    """The evaluation protocol of ``pmet eval`` and ``pmet compare``: scenario, trials,
    iterations, seed, push budget, action mode, and ``--quiet``."""
    p.add_argument(
        "--scenario",
        default="peanut",
        type=scenario,
        help="a shipped scenario (pmet scenarios), a scenario JSON file, a suite table suite:SPLIT/INDEX, or "
        "a suite split suite:SPLIT (with --tables)",
    )
    p.add_argument("--trials", type=positive, default=10, help="trials: fresh tables, start poses and models")
    p.add_argument(
        "--tables",
        type=positive,
        default=None,
        help="on a suite split: its tables 0..N-1, one trial each (in place of --trials)",
    )
    p.add_argument("--iterations", type=positive, default=10, help="iterations (goals) per trial")
    p.add_argument("--seed", type=seed, default=0, help="evaluation seed; trial t uses seed*10007 + t")
    p.add_argument(
        "--max-pushes", type=positive, default=DEFAULT_MAX_PUSHES, help="pushes before an iteration is truncated"
    )
    add_action_mode(p)
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def add_action_mode(p: argparse.ArgumentParser) -> None:
    """``--action-mode``: the env's continuous or discrete actions."""
    p.add_argument(
        "--action-mode", default="continuous", choices=["continuous", "discrete"], help="the env's action mode"
    )


def add_backend_options(p: argparse.ArgumentParser) -> None:
    """``--ray [ADDRESS]`` and ``--workers``: where the trials run (:func:`backend`)."""
    p.add_argument(
        "--ray",
        nargs="?",
        const="",
        default=None,
        metavar="ADDRESS",
        help='run the trials as Ray tasks (needs pip install "pmet[ray]"): on the cluster at ADDRESS '
        "('auto', 'ray://HOST:10001'), or without one on a local cluster started for this run; the results "
        "file is the same bytes as without --ray (default: no Ray, trials one after the other here)",
    )
    p.add_argument(
        "--workers",
        type=positive,
        default=None,
        help="CPUs of the local Ray cluster, i.e. trials at once (default: all cores; --ray without ADDRESS only)",
    )


def check_backend(args: argparse.Namespace) -> None:
    """The checks of :func:`add_backend_options` that take both options: ``--workers`` only with
    ``--ray`` without an address, and Ray installed when asked for."""
    if args.workers is not None and (args.ray is None or args.ray):
        raise UsageError("argument --workers: applies to --ray without an ADDRESS only")
    if args.ray is not None:
        require_ray()


def backend(args: argparse.Namespace) -> Dict[str, Any]:
    """The evaluate() arguments of ``--ray [ADDRESS]`` and ``--workers``, and of the sealing
    options (``sealing``, ``key``)."""
    out: Dict[str, Any] = {"sealing": sealing_of(args), "key": evaluator_key(args)}
    if getattr(args, "sign", None):
        from pmet.evaluation.signing import load_signing_key

        try:
            out["signer"] = load_signing_key(args.sign)
        except PmetError as e:
            raise UsageError(f"argument --sign: {e}") from None
    if getattr(args, "ray", None) is None:
        return out
    return out | {"backend": "ray", "address": args.ray or None, "workers": args.workers}


def protocol(args: argparse.Namespace) -> Tuple[str, int, int, int, int, str]:
    """The evaluation protocol of :func:`add_protocol_options`' arguments, in
    :func:`pmet.evaluation.evaluate`'s order: scenario, trials, iterations, seed, max_pushes,
    action_mode. On a suite split the trials are ``--tables``, one per table."""
    from pmet.suite import split_of

    trials, tables = args.trials, getattr(args, "tables", None)
    if split_of(args.scenario) is not None:
        if tables is None:
            raise UsageError(f"--scenario {args.scenario} is a suite split: give --tables N (its tables 0..N-1)")
        trials = tables
    elif tables is not None:
        raise UsageError(f"--tables applies to a suite split (--scenario suite:SPLIT), not to {args.scenario}")
    return args.scenario, trials, args.iterations, args.seed, args.max_pushes, args.action_mode


def add_observation_arguments(p: argparse.ArgumentParser) -> None:
    """The training env's observation options (``pmet train``, ``pmet train-curriculum``):
    ``--shape-points``, ``--history``, ``--num-tables`` and ``--push-angles``, each rebuilt or
    checked by ``pmet eval`` for the trained model."""
    p.add_argument(
        "--shape-points",
        type=count,
        default=0,
        help="add the acquired outline, this many points in C, to the observation (0: none); "
        "pmet eval rebuilds it from the trial's model",
    )
    p.add_argument(
        "--history",
        type=count,
        default=0,
        help="add the trial's last K pushes (action and estimated pose change in C) to the observation "
        "(0: none); pmet eval rebuilds it from the agent's own actions and observations",
    )
    p.add_argument(
        "--num-tables",
        type=positive,
        default=None,
        help="on a suite split, train on its first N tables only (default: the whole split)",
    )
    p.add_argument(
        "--push-angles",
        action="store_true",
        help="train in PMETPushAngles-v0: a third action component, the push angle to the normal; "
        "pmet eval --push-angles evaluates the model",
    )


def observation_kwargs(args: argparse.Namespace, **more: Any) -> Dict[str, Any]:
    """The env arguments of :func:`add_observation_arguments` (and ``more``) that differ from
    the env's defaults, as a training run's ``env_kwargs``."""
    given = {
        "shape_points": args.shape_points,
        "history": args.history,
        "num_tables": args.num_tables,
        "push_angles": args.push_angles,
        **more,
    }
    return {k: v for k, v in given.items() if v not in (None, 0)}
