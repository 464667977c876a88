"""``PMETPush-v0``: push an object of unknown support friction to a goal pose with one finger."""

from __future__ import annotations

from array import array
from dataclasses import dataclass
from typing import Any, Dict, List, Optional, Tuple

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.error import DependencyNotInstalled

from pmet import _core
from pmet._schema import arrays
from pmet.envs.args import EnvArgs
from pmet.errors import InvalidArgumentError

__all__ = [
    "PMETPushEnv",
    "PMETPushGoalEnv",
    "TrialModel",
    "make_env",
    "GROUND_TRUTH_KEYS",
    "split_truth",
]

GROUND_TRUTH_KEYS = tuple(_core.GROUND_TRUTH_KEYS)
"""The info keys that are ground truth (``pmet_env::task::GROUND_TRUTH_KEYS``): what scores an
agent, which an agent under evaluation never receives."""


def split_truth(info: Dict[str, Any]) -> Tuple[Dict[str, Any], Dict[str, Any]]:
    """Split an info into what an agent may read and the ground truth.

    Args:
        info: a step's or reset's info.

    Returns:
        public: ``info`` without the :data:`GROUND_TRUTH_KEYS` (a new dict: what an agent may read).
        truth: those keys on their own (what the scorer reads).
    """
    public = {k: v for k, v in info.items() if k not in GROUND_TRUTH_KEYS}
    return public, {k: info[k] for k in GROUND_TRUTH_KEYS if k in info}


@dataclass(frozen=True)
class TrialModel:
    """The acquired model at the start of a trial, in ``info["model"]``: points in the model
    frame M, and the object frame C that the observation and the action use. One object, not
    arrays, so that vector envs can carry models of different sizes."""

    control_points: np.ndarray
    """(n, 2) control points, frame M, m."""
    push_points: np.ndarray
    """(k, 2) push points, frame M, m (counter-clockwise)."""
    push_normals: np.ndarray
    """(k, 2) inward unit normals at the push points, frame M."""
    frame: Optional[np.ndarray] = None
    """Pose ``[x, y, θ]`` of the object frame C in M (m, rad): a pose ``p`` of M is the pose
    ``p ∘ frame`` of C."""
    push_positions: Optional[np.ndarray] = None
    """(k,) outline position of each push point in C: the arc-length fraction in [0, 1)
    counter-clockwise from C's start. The continuous action ``[2u − 1, ·]`` pushes at the push
    point of position ``u``."""

    def action_for(self, k: int) -> float:
        """The continuous action component a₀ that pushes at a push point.

        Args:
            k: the push point's index (in :attr:`push_points`).

        Returns:
            a₀ = 2u − 1 of the point's outline position u, in [-1, 1).
        """
        return float(2.0 * self.push_positions[int(k)] - 1.0)

    def bin_for(self, k: int, point_bins: int) -> int:
        """The discrete point bin whose arc holds a push point.

        Args:
            k: the push point's index (in :attr:`push_points`).
            point_bins: the discrete action's point bins (``action_space.nvec[0]``).

        Returns:
            The bin, in [0, point_bins).
        """
        return int(min(np.floor(self.push_positions[int(k)] * point_bins), point_bins - 1))

    def shape_points(self, n: int) -> np.ndarray:
        """The outline points that the observation's ``shape_points = n`` appends: the push-point
        polygon at outline positions ``j / n``, ``j = 0..n``, from C's start, counter-clockwise.
        Why: an agent evaluated in an env without ``shape_points`` (as the evaluation harness
        builds it) rebuilds the same numbers from ``info["model"]``.

        Args:
            n: the number of points.

        Returns:
            ``(n, 2)`` points in C, m.
        """
        fx, fy, fth = (float(v) for v in self.frame)
        c, s = np.cos(fth), np.sin(fth)
        d = self.push_points - np.array([fx, fy])
        pts = np.column_stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]])
        order = np.argsort(self.push_positions, kind="stable")
        u, pts = self.push_positions[order], pts[order]
        gap = 1.0 - u[-1] + u[0]  # C's start lies on the edge from the last point to the first
        start = pts[-1] + (pts[0] - pts[-1]) * ((1.0 - u[-1]) / gap) if gap > 0 else pts[0]
        u = np.concatenate([[0.0], u, [1.0]])
        pts = np.vstack([start, pts, start])
        s_j = np.arange(n) / n
        return np.column_stack([np.interp(s_j, u, pts[:, 0]), np.interp(s_j, u, pts[:, 1])])


class _Replay:
    """What a pickled env replays: the events since the last seeded reset, compactly. Resets
    are kept as they came (few); each step as its action numbers (two, or three with
    ``push_angles``) in one float64 array (16 or 24 bytes a step; discrete actions are small
    integers, exact in a float64)."""

    __slots__ = ("resets", "actions", "width")

    def __init__(self, width: int = 2) -> None:
        self.resets: List[Tuple[int, Any]] = []  # (steps before it, reset arguments)
        self.actions = array("d")
        self.width = int(width)

    def reset(self, args: Tuple[Any, ...], seeded: bool) -> None:
        if seeded:
            self.resets.clear()
            self.actions = array("d")
        self.resets.append((len(self.actions) // self.width, args))

    def step(self, *a: float) -> None:
        self.actions.extend(a)

    def events(self):
        """("reset", args) and ("step", (a0, a1[, a2])) in the order they happened."""
        k, w = 0, self.width
        for at, args in self.resets + [(len(self.actions) // w, None)]:  # None: the end
            for i in range(k, at):
                yield "step", tuple(self.actions[w * i : w * (i + 1)])
            if args is not None:
                yield "reset", args
            k = at

    def copy(self) -> "_Replay":
        c = _Replay(self.width)
        c.resets, c.actions = list(self.resets), array("d", self.actions)
        return c

    def __getstate__(self):
        return {"resets": self.resets, "actions": self.actions.tobytes(), "width": self.width}

    def __setstate__(self, state) -> None:
        self.resets = list(state["resets"])
        self.actions = array("d")
        self.actions.frombytes(state["actions"])
        self.width = int(state.get("width", 2))


_MODEL_FIELDS = ("control_points", "push_points", "push_normals", "object_frame", "push_positions")
"""The ``TaskInfo`` fields (at the start of a trial) that ``info["model"]`` gathers."""


class PMETPushEnv(gym.Env):
    """
    ## Description

    The Probabilistic Manipulation Experiment Table of *Pushing Using Learned Manipulation Maps*:
    a 2-DOF robot finger pushes one rigid wooden object (a peanut by default), which it never
    sees, to a goal pose on a table whose support friction is unknown and uneven. At the start of
    a *trial* the robot scans for the object, traces it with a proximity sensor and fits its
    shape; after every push it retraces and localizes it. An episode is one *iteration*: one
    random goal in the goal region (a 4 cm square, a 90° range); the object stays where the last
    one left it, so learning carries over within a trial. Goals and `info` poses are of the model
    frame M (fixed by the acquisition), observations and actions of the object frame C, which
    means the same part of the object in every trial. The user guide: docs/env.md.

    ## Action Space

    `action_mode="continuous"` (default): `Box(-1, 1, (2,), float32)`.

    | Num | Action | Min | Max |
    |-----|--------|-----|-----|
    | 0 | position on the outline, `u = (a₀ + 1)/2` from C's start (the nearest push point) | -1 | 1 |
    | 1 | push length, mapped linearly to 0.5 mm … 30 mm | -1 | 1 |

    `action_mode="discrete"`: `MultiDiscrete([point_bins, 60])`: a point bin (equal arcs of the
    outline from C's start) and a length bin (0.5 mm × (bin + 1)). Every push is along the model's
    inward normal; `TrialModel.action_for(k)` / `bin_for(k, bins)` give push point k's action.

    `PMETPushAngles-v0` (`push_angles=True`) adds a third component, the push direction's angle
    to the inward normal: `a₂ · 45°` (`_core.MAX_PUSH_ANGLE`), or 9 angle bins from −45° to 45°.

    ## Observation Space

    From estimates only (poses of C, localized after every push), float32. `obs_mode="vector"`
    (default): `Box(low, high, (12 + 2·shape_points + 6·history,))`, or 16 + … with `privileged=True`:

    | Num | Observation | Unit |
    |-----|-------------|------|
    | 0–1 | estimated position of C (x, y), table frame | m |
    | 2–3 | cos, sin of the estimated orientation of C | |
    | 4–5 | goal position of C | m |
    | 6–7 | cos, sin of the goal orientation of C | |
    | 8–9 | goal position relative to the estimate, in C | m |
    | 10 | goal orientation minus the estimate, wrapped to (−π, π] | rad |
    | 11 | estimated RMS control-point distance to the goal | m |
    | 12–15 | (privileged only) true position and cos, sin of the true orientation of C | m |
    | then | (`shape_points` = n > 0) n outline points `x, y` of the model in C at positions j/n | m |
    | then | (`history` = k > 0) k pushes of the trial, newest first: `a₀, a₁`, the estimated pose change `dx, dy, dθ` of C in C before it, 1 (0: no push yet) | m, rad |

    `obs_mode="goal"` (class `PMETPushGoalEnv`): `Dict(observation=<the vector above>,
    achieved_goal=Box(4), desired_goal=Box(4))`, goals as `[x, y, cos θ, sin θ]` of C, with a
    vectorised `compute_reward` for HER (the vector mode has none: checkers see no goal env).

    ## Rewards

    Reward version 2 (`pmet.envs.args.REWARD_VERSION`), success-based, so that losing the object
    never pays a learner of any discount; the terms are in `info["reward_terms"]`:

    - `reward_mode="sparse"` (default): +1 for the push that ends the iteration in success
      (ground truth), −1 for one that ends it in failure, 0 for every other push.
    - `reward_mode="dense"`: that plus the potential-based shaping `shaping_gamma · Φ(s′) − Φ(s)`,
      Φ = −ln(1 + d / 1 mm) of the estimated RMS control-point distance d (observation item 11).
    - `obs_mode="goal"`: `compute_reward(achieved_goal, desired_goal, info)` (see there), plus
      the info's `failure_penalty` (−1, or 0); `reward_mode` does not apply.

    ## Starting State

    `reset(seed=s)` starts a new trial deterministically: a fresh table (support imperfection,
    sensor noise), the object at a random pose around the scenario's start pose, shape
    acquisition, a random goal. `reset()` starts the next iteration of the trial (a new trial if
    none is running or the object left the workspace). `options`: see :meth:`reset`.

    ## Episode End

    Terminated on success (ground truth, the paper's criterion: every model control point within
    `success_tolerance`, 1 mm, of its goal position) or on failure (`info["failure"]`: the object
    left the workspace, or localization lost it). Truncated by the env itself at the push budget
    `max_pushes` (default 50, the registered `max_episode_steps`, which `gymnasium.make` does not
    pass on: give another budget as `max_pushes`). Ground truth (`GROUND_TRUTH_KEYS`) is in the
    info for scoring only; `pmet.evaluate` keeps it from agents.

    ## Arguments

    ```python
    gymnasium.make("PMETPush-v0", scenario="peanut", action_mode="continuous", obs_mode="vector",
                   reward_mode="sparse", privileged=False, render_mode=None, width=480, height=480,
                   point_bins=None, success_tolerance=None, shape_points=0, history=0, trial_iterations=None,
                   max_pushes=50, failure_penalty=True, shaping_gamma=1.0, num_tables=None)
    ```

    The task's arguments are :class:`pmet.envs.args.EnvArgs` (their one home, with units and
    defaults; docs/env.md#arguments); `render_mode` (None, `"rgb_array"`; `gymnasium.make` also
    takes `"human"`), `width` and `height` (px) are the env's own.

    ## Version History

    - v0: initial release (unreleased; `CHANGELOG.md` lists the changes that alter seeded
      results, among them the object frame C of the observation and the action).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 2}

    def __init__(
        self, render_mode: Optional[str] = None, width: int = 480, height: int = 480, **kwargs: Any
    ):  # the task's arguments: EnvArgs, their one home
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise InvalidArgumentError(
                f"invalid argument `render_mode` = {render_mode!r}: must be None or 'rgb_array' "
                "('human' comes from gymnasium.make, which wraps the env in HumanRendering)"
            )
        try:
            self.args = EnvArgs(**kwargs)
        except TypeError:
            unknown = sorted(set(kwargs) - set(EnvArgs.names()))
            raise InvalidArgumentError(
                f"invalid argument `{unknown[0]}` = {kwargs[unknown[0]]!r}: PMETPush-v0 takes "
                f"{', '.join(EnvArgs.names() + ('render_mode', 'width', 'height'))}"
            ) from None
        if (self.args.obs_mode == "goal") != isinstance(self, PMETPushGoalEnv):
            raise InvalidArgumentError(
                f"invalid argument `obs_mode` = {self.args.obs_mode!r}: PMETPushGoalEnv is the goal env (it has "
                "compute_reward) and PMETPushEnv the vector one; gymnasium.make('PMETPush-v0', obs_mode=...) "
                "chooses the class"
            )
        self._kwargs = {**self.args.kwargs(), "render_mode": render_mode, "width": width, "height": height}
        self._settings = self.args.task_settings()
        self._task = _core.Task(self.args.core_scenario(), self._settings)
        self.action_mode, self.obs_mode, self.reward_mode = (
            self.args.action_mode,
            self.args.obs_mode,
            self.args.reward_mode,
        )
        self.max_pushes = int(self.args.max_pushes)
        self.render_mode = render_mode
        self.width, self.height = int(width), int(height)
        self.push_angles = bool(self.args.push_angles)
        self.observation_space, self.action_space = self._spaces()
        self._replay = _Replay(self.action_space.shape[0])
        self._started = False

    def _spaces(self):
        """The observation and action spaces of the task's modes (bounds from the core)."""
        n = self._task.obs_len()
        low, high = (np.array(b, np.float32) for b in self._task.observation_bounds())
        vec = spaces.Box(low, high, (n,), np.float32)
        if self.obs_mode == "goal":
            gh = np.array(_core.GOAL_HIGH, np.float32)
            g = spaces.Box(-gh, gh, (4,), np.float32)
            obs_space = spaces.Dict({"observation": vec, "achieved_goal": g, "desired_goal": g})
        else:
            obs_space = vec
        n = 3 if self.push_angles else 2
        if self.action_mode == "continuous":
            return obs_space, spaces.Box(-1.0, 1.0, (n,), np.float32)
        bins = [self._task.point_bins(), _core.LENGTH_BINS] + ([_core.ANGLE_BINS] if self.push_angles else [])
        return obs_space, spaces.MultiDiscrete(bins)

    # -- gymnasium API --------------------------------------------------------------------

    @property
    def settings(self) -> Dict[str, Any]:
        """The task settings in force: the core's ``TaskSettings`` fields
        (:meth:`pmet.envs.args.EnvArgs.task_settings`), as a new dict."""
        return dict(self._settings)

    @property
    def scenario(self) -> Dict[str, Any]:
        """The scenario in force (a dict, every default written out; ``name`` names it)."""
        return self._task.scenario()

    def _obs(self, o: np.ndarray):
        if self.obs_mode == "vector":
            return o.astype(np.float32)
        # the core's split, the one the server and the goal reward use
        observation, achieved, desired = _core.goal_observation(o)
        return {"observation": observation, "achieved_goal": achieved, "desired_goal": desired}

    def reset(self, *, seed: Optional[int] = None, options: Optional[Dict[str, Any]] = None):
        """Start the next iteration of the trial, or with a seed a new trial (see Starting State).

        Args:
            seed: None: the next iteration (a new trial if none is running, the object left the
                workspace, or ``trial_iterations`` are done; the first one seeded from the env's
                ``np_random``). An int in [0, 2**63): a new trial, deterministically.
            options: ``{"new_trial": True}`` starts a new trial without a seed;
                ``{"goal": (x, y, θ)}`` sets the goal, a pose of M (m, rad);
                ``{"start_pose": (x, y, θ)}`` starts a new trial with the body at that pose.
                ``minari_autoseed`` (the option by which a ``minari.DataCollector`` continues a
                trial instead of seeding every reset) is accepted and ignored.

        Returns:
            observation: the first observation of the iteration (see Observation Space).
            info: the info (docs/env.md#info); at the start of a trial it has ``model``, the
                acquired :class:`TrialModel`.

        Raises:
            InvalidArgumentError: a seed out of range, an unknown option, or a pose option that is
                not three finite numbers.
            PerceptionError: the acquisition failed after the task's redraws of the table.
        """
        if seed is not None and not (isinstance(seed, (int, np.integer)) and 0 <= int(seed) < 2**63):
            raise InvalidArgumentError(f"invalid argument `seed` = {seed!r}: must be an int in [0, 2**63)")
        super().reset(seed=seed)
        options = dict(options or {})
        options.pop("minari_autoseed", None)  # minari.DataCollector's own option, passed on to the env
        unknown = set(options) - {"new_trial", "goal", "start_pose"}
        if unknown:
            raise InvalidArgumentError(
                f"invalid argument `options`: unknown keys {sorted(unknown)}; allowed: new_trial, goal, start_pose"
            )
        if seed is None and not self._started:
            seed = int(self.np_random.integers(0, 2**63 - 1))
        goal = self._pose_option(options, "goal")
        start = self._pose_option(options, "start_pose")
        args = (None if seed is None else int(seed), bool(options.get("new_trial", False)), goal, start)
        obs, info = self._task.reset(*args)
        self._started = True
        self._replay.reset(args, seeded=seed is not None)
        return self._obs(obs), info_from_core(info)

    @staticmethod
    def _pose_option(options, key):
        if key not in options or options[key] is None:
            return None
        try:
            p = tuple(float(v) for v in options[key])
        except (TypeError, ValueError):
            p = ()
        if len(p) != 3 or not np.all(np.isfinite(p)):
            raise InvalidArgumentError(
                f"invalid argument `options.{key}` = {options[key]!r}: must be three finite numbers (x, y, theta)"
            )
        return p

    def step(self, action):
        """Execute one push, then retrace and localize the object.

        Args:
            action: shape ``(2,)``: ``[a₀, a₁]`` in [-1, 1] (continuous), or integer
                ``[point bin, length bin]`` (discrete); see Action Space.

        Returns:
            observation: after the push, from the new estimate (see Observation Space).
            reward: see Rewards (in ``obs_mode="goal"``, :meth:`PMETPushGoalEnv.compute_reward`).
            terminated: the iteration ended in success or in failure (``info["failure"]``).
            truncated: the push budget ``max_pushes`` is spent.
            info: the executed ``push`` (point, direction, commanded and measured length,
                contact found, status), ``reward_terms``, ``failure_penalty``, the estimates and
                the ground truth (docs/env.md#info).

        Raises:
            InvalidArgumentError: an action not of shape ``(2,)``, or a discrete one that is not
                integers.
        """
        a = np.asarray(action)
        n = self.action_space.shape[0]
        if a.shape != (n,):
            raise InvalidArgumentError(f"invalid argument `action`: expected shape ({n},), got {a.shape}")
        if self.action_mode == "continuous":
            a = a.astype(np.float64)
            obs, reward, terminated, truncated, info = self._task.step_continuous(*(float(v) for v in a))
            self._replay.step(*(float(v) for v in a))
        else:
            if not np.issubdtype(a.dtype, np.integer):
                if not np.all(np.isfinite(a.astype(float))) or np.any(a != np.round(a)):
                    raise InvalidArgumentError(
                        f"invalid argument `action` = {a.tolist()}: discrete actions are integers"
                    )
            ai = a.astype(np.int64)
            obs, reward, terminated, truncated, info = self._task.step_discrete(*(int(v) for v in ai))
            self._replay.step(*(float(v) for v in ai))
        info = info_from_core(info)
        o = self._obs(obs)
        if self.obs_mode == "goal":
            reward = float(self._goal_rewards(o["achieved_goal"], o["desired_goal"], info))
        return o, float(reward), bool(terminated), bool(truncated), info

    def _goal_rewards(self, achieved_goal, desired_goal, info=None):
        if not self._started:
            raise InvalidArgumentError("compute_reward needs the acquired model: call reset() first")
        a = np.asarray(achieved_goal, dtype=np.float64)
        d = np.asarray(desired_goal, dtype=np.float64)
        shape = np.broadcast_shapes(a.shape, d.shape)[:-1]
        a2 = np.broadcast_to(a, shape + (4,)).reshape(-1, 4)
        d2 = np.broadcast_to(d, shape + (4,)).reshape(-1, 4)
        r = self._task.goal_rewards(np.ascontiguousarray(a2), np.ascontiguousarray(d2))
        r = r + failure_penalties(info, len(r))
        return r.reshape(shape) if shape else float(r[0])

    def render(self):
        """Draw the table in Rust (tiny-skia): the table, the true object (brown), the estimated
        outline (blue), the goal outline (green, dashed), the fingertip, the last push line and
        the last proximity cloud (red). ``gymnasium.make(..., render_mode="human")`` shows the
        frames in Gymnasium's ``HumanRendering`` window (pygame: ``pip install "pmet[human]"``).

        Returns:
            A uint8 ``(height, width, 3)`` image with ``render_mode="rgb_array"``; None, with a
            warning, without a render mode.
        """
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; make the env with render_mode='rgb_array'")
            return None
        return self._task.render(self.width, self.height)

    def save_png(self, path: str) -> None:
        """Write the current rendering (width × height) to a PNG file.

        Args:
            path: the file to write.
        """
        with open(path, "wb") as f:
            f.write(self._task.render_png(self.width, self.height))

    def timings(self) -> Dict[str, float]:
        """Where the wall time of this env's resets and steps went on the Rust side.

        Returns:
            Seconds in ``rapier``, ``friction_and_tick`` (the rest of the control ticks),
            ``push_other``, ``sensing``, ``fit``, ``task``, and the ``ticks`` / ``rapier_steps``
            counts.
        """
        return dict(self._task.timings())

    def clear_timings(self) -> None:
        """Zero the counters of :meth:`timings`."""
        self._task.clear_timings()

    # -- snapshots and pickling ----------------------------------------------------------

    def get_state(self):
        """Snapshot the whole simulation. (The env also pickles: by deterministic replay of its
        actions since the last seeded reset, 16 bytes a step.)

        Returns:
            An opaque state, from which :meth:`set_state` continues bit-identically.
        """
        return (self._task.snapshot(), self._replay.copy(), self._started)

    def set_state(self, state) -> None:
        """Restore a snapshot: the env then continues bit-identically to the one it was taken of.

        Args:
            state: a :meth:`get_state` of an env made with the same arguments.
        """
        task, replay, started = state
        self._task = task.snapshot()
        self._replay = replay.copy()
        self._started = started

    def __getstate__(self):
        return {
            "kwargs": self._kwargs,
            "replay": self._replay,
            "np_random": self.np_random.bit_generator.state if self._np_random is not None else None,
        }

    def __setstate__(self, state):
        self.__init__(**state["kwargs"])
        if "replay" not in state:  # pickled before the compact log: a list of events
            replay = _Replay()
            for kind, args in state["history"]:
                if kind == "reset":
                    replay.reset(tuple(args), seeded=False)
                else:
                    replay.step(float(args[0]), float(args[1]))
            state = dict(state, replay=replay)
        for kind, args in state["replay"].events():
            if kind == "reset":
                seed, new_trial, goal, start = args
                self._task.reset(seed, new_trial, goal, start)
                self._started = True
            elif self.action_mode == "continuous":
                self._task.step_continuous(*args)
            else:
                self._task.step_discrete(*(int(v) for v in args))
        self._replay = state["replay"]
        if state.get("np_random") is not None:
            from gymnasium.utils import seeding

            rng, _ = seeding.np_random(0)
            rng.bit_generator.state = state["np_random"]
            self._np_random = rng


class PMETPushGoalEnv(PMETPushEnv):
    """``PMETPush-v0`` with ``obs_mode="goal"``: the same env with a vectorised
    ``compute_reward`` for hindsight experience replay. ``gymnasium.make("PMETPush-v0",
    obs_mode="goal")`` builds it (:func:`make_env` chooses the class); a :class:`PMETPushEnv`
    has no ``compute_reward`` and refuses ``obs_mode="goal"``."""

    def compute_reward(self, achieved_goal, desired_goal, info=None):
        """The goal reward: +1 where every control point of ``achieved_goal`` lies within the
        success tolerance of ``desired_goal``, else 0; plus the ``failure_penalty`` of ``info``,
        so that a relabelled failure costs what the env's own reward does.

        Args:
            achieved_goal: ``(..., 4)`` achieved goals, ``[x, y, cos θ, sin θ]`` of the object
                frame C as in the observation (any leading batch shape).
            desired_goal: ``(..., 4)`` desired goals, broadcast against ``achieved_goal``.
            info: None (no penalty), one info dict, or one per row (as HER passes them).

        Returns:
            A float for one pair, else an array of the broadcast batch shape.

        Raises:
            InvalidArgumentError: called before the first :meth:`reset` (the reward needs the
                acquired model), or a number of infos that is not the number of goal pairs.
        """
        return self._goal_rewards(achieved_goal, desired_goal, info)


def info_from_core(raw) -> Dict[str, Any]:
    """The info from the core's ``TaskInfo`` in its plain form, local (``pmet._core``) or
    from the server's JSON: the same structure, finished the same way.

    Args:
        raw: the ``TaskInfo`` as a dict.

    Returns:
        The info: poses and point lists as arrays (:func:`pmet._schema.arrays`),
        ``reward_terms`` a dict, the model parts a :class:`TrialModel`; a ``push`` or
        ``failure`` of None is left out. Any other field passes through as the core gives it.
    """
    info = arrays(raw)
    info["reward_terms"] = dict(info["reward_terms"])
    model = {k: info.pop(k, None) for k in _MODEL_FIELDS}
    if model["control_points"] is not None:
        info["model"] = TrialModel(
            *(np.asarray(model[k], dtype=np.float64).reshape(-1, 2) for k in _MODEL_FIELDS[:3]),
            frame=np.asarray(model["object_frame"], dtype=np.float64),
            push_positions=np.asarray(model["push_positions"], dtype=np.float64),
        )
    if info.get("push") is None:
        info.pop("push", None)
    if info.get("failure") is None:
        info.pop("failure", None)
    return info


def failure_penalties(info, n: int) -> np.ndarray:
    """The ``failure_penalty`` of each of ``n`` goal pairs.

    Args:
        info: None (0), one info dict (its penalty for every row), or a sequence or array of
            ``n`` info dicts (HER's).
        n: the number of rows.

    Returns:
        ``(n,)`` penalties (−1 or 0).

    Raises:
        InvalidArgumentError: a sequence of infos whose length is not ``n``.
    """
    if info is None:
        return np.zeros(n)
    if isinstance(info, dict):
        return np.full(n, float(info.get("failure_penalty", 0.0)))
    rows = list(np.ravel(np.asarray(info, dtype=object)))
    if len(rows) != n:
        raise InvalidArgumentError(f"invalid argument `info`: {len(rows)} infos for {n} goal pairs")
    return np.array([float(i.get("failure_penalty", 0.0)) if isinstance(i, dict) else 0.0 for i in rows])


def make_env(render_mode: Optional[str] = None, **kwargs: Any) -> gym.Env:
    """The entry point of ``gymnasium.make("PMETPush-v0", ...)``.

    Args:
        render_mode: None, ``"rgb_array"``, or ``"human"``: an env drawing ``rgb_array`` frames
            in Gymnasium's ``HumanRendering`` window.
        **kwargs: the task's arguments (:class:`~pmet.envs.args.EnvArgs`), ``width`` and
            ``height``; ``obs_mode="goal"`` chooses :class:`PMETPushGoalEnv`.

    Returns:
        A :class:`PMETPushEnv` or :class:`PMETPushGoalEnv`, for ``"human"`` in ``HumanRendering``.

    Raises:
        DependencyNotInstalled: ``render_mode="human"`` without pygame; it names pmet's extra,
            ``pip install "pmet[human]"``.
        InvalidArgumentError: a bad or unknown argument, naming it.
    """
    if kwargs.get("push_angles"):
        raise InvalidArgumentError(
            f"invalid argument `push_angles` = {kwargs['push_angles']!r}: PMETPush-v0's action has two components "
            "(every push along the normal); the angled action is its own id, gymnasium.make('PMETPushAngles-v0')"
        )
    return _make(render_mode, **kwargs)


def make_angles_env(render_mode: Optional[str] = None, **kwargs: Any) -> gym.Env:
    """The entry point of ``gymnasium.make("PMETPushAngles-v0", ...)``: ``PMETPush-v0`` with the
    angled action (``push_angles=True``: a third component, the push angle to the normal).

    Args:
        render_mode, **kwargs: as :func:`make_env` takes them; ``push_angles`` may only be true.

    Returns:
        The env, as :func:`make_env` returns it.

    Raises:
        InvalidArgumentError: ``push_angles=False``, or a bad argument.
    """
    if kwargs.get("push_angles", True) is not True:
        raise InvalidArgumentError(
            f"invalid argument `push_angles` = {kwargs['push_angles']!r}: PMETPushAngles-v0 is the angled action; "
            "the two-component one is gymnasium.make('PMETPush-v0')"
        )
    return _make(render_mode, **{**kwargs, "push_angles": True})


def _make(render_mode: Optional[str], **kwargs: Any) -> gym.Env:
    cls = PMETPushGoalEnv if kwargs.get("obs_mode") == "goal" else PMETPushEnv
    if render_mode != "human":
        return cls(render_mode=render_mode, **kwargs)
    try:
        import pygame  # noqa: F401
    except ImportError:
        raise DependencyNotInstalled(
            'render_mode="human" needs pygame, which is not installed: run `pip install "pmet[human]"`'
        ) from None
    return gym.wrappers.HumanRendering(cls(render_mode="rgb_array", **kwargs))


# what gymnasium.make reads to route render modes: "human" comes here, not to its own wrapper
make_env.metadata = {"render_modes": ["rgb_array", "human"], "render_fps": 2}  # type: ignore[attr-defined]
make_angles_env.metadata = make_env.metadata  # type: ignore[attr-defined]
