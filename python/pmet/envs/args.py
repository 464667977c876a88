"""The one home of ``PMETPush-v0``'s task arguments: :class:`EnvArgs`, checked once, passed whole
to the Rust task's settings by every env class (the single env, the native vector env, the
learners' vector env). The defaults come from the Rust task's constants."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, Dict, Optional

import numpy as np

from pmet import _core
from pmet.errors import InvalidArgumentError

ACTION_MODES = ("continuous", "discrete")
"""The action modes: ``Box(-1, 1, (2,))`` or ``MultiDiscrete([point_bins, 60])`` (with
``push_angles``, ``Box(-1, 1, (3,))`` or ``MultiDiscrete([point_bins, 60, 9])``)."""

OBS_MODES = ("vector", "goal")
"""The observation modes: the flat vector, or the ``Dict`` of a goal-conditioned env (HER)."""

REWARD_MODES = ("sparse", "dense")
"""The reward modes (reward version :data:`REWARD_VERSION`): +1 at success and −1 at failure,
or that plus the potential-based shaping."""

REWARD_VERSION: int = _core.REWARD_VERSION
"""Version of the reward (``pmet_env::task::reward::REWARD_VERSION``); results files and
trained models record it."""


def _is_int(v: Any) -> bool:
    return isinstance(v, (int, np.integer)) and not isinstance(v, bool)


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool)


@dataclass(frozen=True)
class EnvArgs:
    """The arguments that define a ``PMETPush-v0`` task (everything but the rendering), checked
    when made. ``EnvArgs(**kwargs).task_settings()`` is the Rust task's settings dict. Each
    field's unit and default is in its own docstring below.

    Raises:
        InvalidArgumentError: a bad argument, naming it and its value.
    """

    scenario: Any = "peanut"
    """A shipped name, a JSON path, a scenario dict, ``suite:SPLIT/INDEX`` or ``suite:SPLIT``.
    Default ``peanut``."""
    action_mode: str = "continuous"
    """One of :data:`ACTION_MODES`. Default continuous."""
    obs_mode: str = "vector"
    """One of :data:`OBS_MODES`. Default vector."""
    reward_mode: str = "sparse"
    """One of :data:`REWARD_MODES`. Default sparse."""
    privileged: bool = False
    """Append the true pose of C to the observation. Default false."""
    point_bins: Optional[int] = None
    """Point bins of the discrete action. Default None: the outline's perimeter over 3 mm (100
    on a suite split)."""
    success_tolerance: Optional[float] = None
    """Success tolerance, m. Default None: the scenario's, 1 mm."""
    shape_points: int = 0
    """Outline points appended to the vector observation, 0..=1000. Default 0."""
    history: int = 0
    """Pushes of the trial's history appended to the vector observation after the shape points,
    newest first, 0..=64: per push the action as the continuous mode gives it, the estimated pose
    change of C it produced ``[dx, dy, dθ]`` (m, m, rad, in C before the push) and a 1 (a slot
    with no push yet is zeros). It spans the trial's iterations, so that a policy can adapt to
    the table as the map does. Default 0: none."""
    push_angles: bool = False
    """The angled action of ``PMETPushAngles-v0``: a third component, the push direction's angle
    to the inward normal, ``a₂ · MAX_PUSH_ANGLE`` (±45°). Default false: ``PMETPush-v0``'s
    two-component action, every push along the normal (that id refuses true)."""
    trial_iterations: Optional[int] = None
    """Iterations after which a reset starts a new trial. Default None: no limit."""
    max_pushes: int = _core.DEFAULT_MAX_PUSHES
    """The push budget of an iteration, which truncates it. Default 50."""
    failure_penalty: bool = True
    """The failing push earns −1. Default true."""
    shaping_gamma: float = _core.DEFAULT_SHAPING_GAMMA
    """Discount of the dense reward's shaping, in (0, 1]. Default 1: the progress itself (a learner's
    own γ gives the exactly potential-based shaping for it; docs/env.md)."""
    num_tables: Optional[int] = None
    """On a suite split: its first K tables only. Default None: any."""

    def __post_init__(self) -> None:
        for name, value, allowed in (
            ("action_mode", self.action_mode, ACTION_MODES),
            ("obs_mode", self.obs_mode, OBS_MODES),
            ("reward_mode", self.reward_mode, REWARD_MODES),
        ):
            if value not in allowed:
                raise InvalidArgumentError(f"invalid argument `{name}` = {value!r}: must be one of {allowed}")
        self._check()

    def _check(self) -> None:
        """The type and range checks of the scalar arguments, each naming its argument."""
        bad = None
        if self.point_bins is not None and not (_is_int(self.point_bins) and self.point_bins > 0):
            bad = ("point_bins", "must be a positive int or None")
        elif self.success_tolerance is not None and not (
            _is_number(self.success_tolerance) and np.isfinite(self.success_tolerance) and self.success_tolerance > 0
        ):
            bad = ("success_tolerance", "must be a positive number of metres or None (the scenario's, 1 mm)")
        elif not (_is_int(self.shape_points) and 0 <= self.shape_points <= 1000):
            bad = ("shape_points", "must be an int in 0..=1000")
        elif not (_is_int(self.history) and 0 <= self.history <= _core.MAX_HISTORY):
            bad = ("history", f"must be an int in 0..={_core.MAX_HISTORY} (pushes)")
        elif not isinstance(self.push_angles, (bool, np.bool_)):
            bad = ("push_angles", "must be True or False")
        elif self.trial_iterations is not None and not (_is_int(self.trial_iterations) and self.trial_iterations >= 1):
            bad = ("trial_iterations", "must be a positive int or None")
        elif not (_is_int(self.max_pushes) and 1 <= self.max_pushes < 2**32):
            bad = ("max_pushes", "must be a positive int (the push budget of an iteration)")
        elif not isinstance(self.failure_penalty, (bool, np.bool_)):
            bad = ("failure_penalty", "must be True or False")
        elif not (_is_number(self.shaping_gamma) and 0 < self.shaping_gamma <= 1):
            bad = ("shaping_gamma", "must be a number in (0, 1] (the learner's discount)")
        elif self.num_tables is not None and not (_is_int(self.num_tables) and 1 <= self.num_tables < 2**31):
            bad = ("num_tables", "must be a positive int (the first K tables of the suite split) or None")
        if bad is not None:
            name, why = bad
            raise InvalidArgumentError(f"invalid argument `{name}` = {getattr(self, name)!r}: {why}")

    @classmethod
    def names(cls) -> tuple:
        """The argument names.

        Returns:
            The field names, in order.
        """
        return tuple(f.name for f in dataclasses.fields(cls))

    def replace(self, **changes: Any) -> "EnvArgs":
        """These arguments with some changed.

        Args:
            **changes: new values of fields.

        Returns:
            A new :class:`EnvArgs`, checked again.

        Raises:
            InvalidArgumentError: a bad new value.
        """
        return dataclasses.replace(self, **changes)

    def kwargs(self) -> Dict[str, Any]:
        """The arguments as keyword arguments.

        Returns:
            A dict for ``gymnasium.make("PMETPush-v0", **kwargs)``.
        """
        return {n: getattr(self, n) for n in self.names()}

    def core_scenario(self) -> Any:
        """The scenario as the Rust task takes it.

        Returns:
            A dict, or a name or path as a string.
        """
        return self.scenario if isinstance(self.scenario, dict) else str(self.scenario)

    def task_settings(self) -> Dict[str, Any]:
        """The Rust task's settings.

        Returns:
            A dict of ``TaskSettings`` fields (everything but the scenario).
        """
        return {
            "action_mode": self.action_mode,
            "reward_mode": self.reward_mode,
            "privileged": bool(self.privileged),
            "point_bins": None if self.point_bins is None else int(self.point_bins),
            "success_tolerance": None if self.success_tolerance is None else float(self.success_tolerance),
            "shape_points": int(self.shape_points),
            "history": int(self.history),
            "push_angles": bool(self.push_angles),
            "trial_iterations": None if self.trial_iterations is None else int(self.trial_iterations),
            "max_pushes": int(self.max_pushes),
            "failure_penalty": bool(self.failure_penalty),
            "shaping_gamma": float(self.shaping_gamma),
            "num_tables": None if self.num_tables is None else int(self.num_tables),
        }
