"""The evaluation protocol: trial seeds, the tolerance ladder, the argument checks and the
results file's name.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any, Dict, Optional

import numpy as np

from pmet._core import DEFAULT_MAX_PUSHES
from pmet._schema import TRIAL_STRIDE
from pmet.agents.registry import ResolvedAgent
from pmet.errors import InvalidArgumentError
from pmet.evaluation.keys import EvaluatorKey

SCHEMA_VERSION = 4
"""Version of the results document's layout: 4 is 3 plus the suite (a ``suite`` block with its
version, split and table count, each trial's ``table`` and ``family``, the summary's
``families``). A document of one scenario has none of these and is written as version 3
(:data:`SCENARIO_SCHEMA_VERSION`), byte for byte as before."""

SCENARIO_SCHEMA_VERSION = 3
"""The schema version written for an evaluation on one scenario (not a suite split)."""


LADDER_MM = (1, 2, 5, 10)
"""The tolerance ladder, mm: 1 mm is the paper's criterion and the headline."""


def results_name(
    agent: str,
    scenario: str,
    trials: int,
    iterations: int,
    seed: int,
    max_pushes: int = DEFAULT_MAX_PUSHES,
    action_mode: str = "continuous",
    push_angles: bool = False,
) -> str:
    """The default results file name: agent, scenario, protocol and seed (the action mode and
    push limit only where they differ from the defaults), so that runs of different protocols
    never overwrite each other."""
    safe = lambda t: "".join(c if c.isalnum() or c in "-_." else "_" for c in str(t)).strip("_.")  # noqa: E731
    extra = (
        ("" if action_mode == "continuous" else f"-{action_mode}")
        + ("-angles" if push_angles else "")
        + ("" if max_pushes == DEFAULT_MAX_PUSHES else f"-max{max_pushes}")
    )
    return (
        f"eval-{safe(agent)}-{safe(os.path.splitext(os.path.basename(str(scenario)))[0])}-{trials}x{iterations}"
        f"{extra}-seed{seed}.json"
    )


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


BACKENDS: Dict[str, str] = {
    "local": "pmet.evaluation.runner:run_specs_local",
    "ray": "pmet.scale.ray:run_specs",
}
"""Where :func:`evaluate` runs its trials: in this process, or as Ray tasks (:mod:`pmet.scale.ray`)."""


@dataclass(frozen=True)
class RunSpec:
    """One evaluation: the arguments of :func:`pmet.evaluation.evaluate` that define its results
    document."""

    agent: Any
    scenario: str = "peanut"
    trials: int = 10
    iterations: int = 10
    seed: int = 0
    max_pushes: int = DEFAULT_MAX_PUSHES
    action_mode: str = "continuous"
    key: Optional[EvaluatorKey] = None
    """The evaluator's key (``--secret``): private trial seeds, agent seeds and tables. None:
    the public seeds ``seed * 10007 + t``."""
    push_angles: bool = False
    """Evaluate in ``PMETPushAngles-v0`` (the angled action, its own leaderboard track) instead
    of ``PMETPush-v0``. Default false."""
