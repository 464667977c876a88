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
    """``info`` without the ground-truth keys (a new dict: what an agent may read), and those
    keys on their own (what the scorer reads)."""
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
        """The continuous action component a₀ that pushes at push point ``k``."""
        return float(2.0 * self.push_positions[int(k)] - 1.0)

    def bin_for(self, k: int, point_bins: int) -> int:
        """The discrete point bin whose arc holds push point ``k``."""
        return int(min(np.floor(self.push_positions[int(k)] * point_bins), point_bins - 1))

    def shape_points(self, n: int) -> np.ndarray:
        """The ``(n, 2)`` outline points in C (m) that the observation's ``shape_points = n``
        appends: the push-point polygon at outline positions ``j / n``, ``j = 0..n``, from C's
        start, counter-clockwise. Why: an agent evaluated in an env without ``shape_points``
        (as the evaluation harness builds it) rebuilds the same numbers from ``info["model"]``."""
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
    are kept as they came (few); each step as its two action numbers in one float64 array
    (16 bytes a step; discrete actions are small integers, exact in a float64)."""

    __slots__ = ("resets", "actions")

    def __init__(self) -> None:
        self.resets: List[Tuple[int, Any]] = []  # (steps before it, reset arguments)
        self.actions = array("d")

    def reset(self, args: Tuple[Any, ...], seeded: bool) -> None:
        if seeded:
            self.resets.clear()
            self.actions = array("d")
        self.resets.append((len(self.actions) // 2, args))

    def step(self, a0: float, a1: float) -> None:
        self.actions.extend((a0, a1))

    def events(self):
        """("reset", args) and ("step", (a0, a1)) in the order they happened."""
        k = 0
        for at, args in self.resets + [(len(self.actions) // 2, None)]:  # None: the end
            for i in range(k, at):
                yield "step", (self.actions[2 * i], self.actions[2 * i + 1])
            if args is not None:
                yield "reset", args
            k = at

    def copy(self) -> "_Replay":
        c = _Replay()
        c.resets, c.actions = list(self.resets), array("d", self.actions)
        return c

    def __getstate__(self):
        return {"resets": self.resets, "actions": self.actions.tobytes()}

    def __setstate__(self, state) -> None:
        self.resets = list(state["resets"])
        self.actions = array("d")
        self.actions.frombytes(state["actions"])


_MODEL_FIELDS = ("control_points", "push_points", "push_normals", "object_frame", "push_positions")
"""The ``TaskInfo`` fields (at the start of a trial) that ``info["model"]`` gathers."""


class PMETPushEnv(gym.Env):
    """
    ## Description

    The Probabilistic Manipulation Experiment Table of *Pushing Using Learned Manipulation Maps*:
    a 2-DOF robot finger pushes one rigid wooden object (a peanut by default) on a table whose
    support friction is unknown and uneven, towards a goal position and orientation. The robot
    never sees the object: at the start of a *trial* it finds it by a side-to-side scan, traces it
    with a proximity sensor and fits its shape; after every push it retraces it and localizes it
    (a push that simulated nothing — its line-up or end out of reach or blocked, or nothing in its
    path — leaves the object where it was, and the estimate stands: no retrace and no retrace
    time).
    An episode is one *iteration*: one random goal in the goal region (a 4 cm square and a 90°
    range). The object stays where the last iteration left it, so learning carries over within a
    trial, as in the paper. Physics: rapier2d with a support-friction model over ~200 support
    cells, a compliant finger servo, and the paper's push primitive.

    ## Frames

    The acquisition defines the *model frame* M (origin at the centroid of the fitted control
    points, axes those of the table at the moment of acquisition); goals, the baseline and the
    `info` poses speak of M. What a learner sees and does is expressed in the *object frame* C,
    derived from the acquired model's own geometry so that it means the same part of the object
    in every trial, whatever the start pose and wherever the contour trace began:

    - origin at the area centroid of the model's outline;
    - x axis along the major principal axis of its second moment of area;
    - the sign from the more skewed principal axis (third moment of area): positive skew along
      +x (peanut: towards the larger lobe's side) or along +y (kidney: the concave side's
      direction), completed right-handed;
    - outline positions `u ∈ [0, 1)`: arc-length fractions counter-clockwise from where C's +x
      axis leaves the outline.

    A half-turn-symmetric shape (ellipse) has C only up to a half turn, and a disc keeps M's axes.
    `info["model"].frame` is the pose of C in M; `push_positions` the position of each push
    point.

    ## Action Space

    `action_mode="continuous"` (default): `Box(-1, 1, (2,), float32)`.

    | Num | Action | Min | Max |
    |-----|--------|-----|-----|
    | 0 | position on the outline, `u = (a₀ + 1)/2` from C's start (the nearest push point) | -1 | 1 |
    | 1 | push length, mapped linearly to 0.5 mm … 30 mm | -1 | 1 |

    `action_mode="discrete"`: `MultiDiscrete([point_bins, 60])` — a point bin (equal arcs of the
    outline from C's start; the push point nearest to the bin's centre, push points being about
    3 mm apart) and a length bin (0.5 mm × (bin + 1)), the baseline agent's own choice set. Every
    push is along the model's inward normal at the push point, as in the paper.
    `TrialModel.action_for(k)` / `bin_for(k, bins)` give the action of push point k.

    ## Observation Space

    From estimates only (poses of the object frame C, localized after every push), float32.
    `obs_mode="vector"` (default): `Box(low, high, (12 + 2·shape_points,))`, or 16 + … with
    `privileged=True`; positions are bounded by ±0.5 m, cos/sin by ±1, relative offsets by ±1 m,
    the angle by ±π, the error by [0, 1] m, shape points by ±0.25 m:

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

    `obs_mode="goal"` (class `PMETPushGoalEnv`): `Dict(observation=<the vector above>,
    achieved_goal=Box(4), desired_goal=Box(4))`, goals as `[x, y, cos θ, sin θ]` of C, with a
    vectorised `compute_reward(achieved_goal, desired_goal, info)` usable with HER. The vector
    mode has no `compute_reward`, so that checkers do not take it for a goal env.

    ## Rewards

    Reward version 2 (`pmet.envs.args.REWARD_VERSION`; results files and trained models record
    it). Success-based, so that losing the object never pays a learner of any discount:

    - `reward_mode="sparse"` (default): +1 for the push that ends the iteration in success
      (ground truth), −1 for one that ends it in failure, 0 for every other push. The returns
      are γⁿ⁻¹, 0 (never arriving, however long) and −γⁿ⁻¹: failing is below never arriving for
      every discount γ < 1, and the discount alone prices the pushes.
    - `reward_mode="dense"`: the sparse reward plus the potential-based shaping
      `shaping_gamma · Φ(s′) − Φ(s)`, Φ = −ln(1 + d / 1 mm) of the estimated RMS control-point
      distance to the goal d (item 11 of the observation; Φ = 0 after a success). The default
      `shaping_gamma=1` pays the progress itself, at every distance down to the goal (halving d
      earns about 0.69 far off, 0.41 from 2 mm to 1 mm), and nothing for a push that changes
      nothing; for a learner whose discount is `shaping_gamma` the shaping keeps the optimal
      policy exactly (Ng et al., 1999). A failing push's estimate stands, so it earns −1 plus
      what a push that changes nothing earns.
    - `obs_mode="goal"`: the step reward is `compute_reward(achieved_goal, desired_goal, info)`:
      +1 when every control point of the achieved goal is within the success tolerance of the
      desired goal, else 0 (from estimates), plus the info's `failure_penalty`; `reward_mode`
      does not apply.

    The terms are in `info["reward_terms"]` (`success`, `progress`, `failure`), and the failure's
    in `info["failure_penalty"]` too (−1, or 0), so that HER's relabelled rewards charge it.
    `failure_penalty=False` makes failing worth what never arriving is. Why this design, and the
    discounted values of failing against trying for γ = 0.9 … 0.999 in every mode:
    docs/env.md.

    ## Starting State

    `reset(seed=s)` starts a new trial deterministically: a fresh table (support imperfection,
    sensor noise), the object at a random pose around the scenario's start pose, shape
    acquisition, a random goal. `reset()` without a seed starts the next iteration of the current
    trial (a new trial if none is running or the object left the workspace). `options`:
    `{"new_trial": True}`, `{"goal": (x, y, θ)}` for M, `{"start_pose": (x, y, θ)}` for the body;
    `minari_autoseed` (the option by which a `minari.DataCollector` continues a trial instead of
    seeding every reset) is accepted and ignored.

    ## Episode End

    Terminated on success — ground truth, the paper's criterion: every model control point
    within `success_tolerance` (1 mm) of its goal position — or on failure (`info["failure"]`:
    the object left the workspace, or localization lost it; the next `reset()` then starts a
    new trial). Truncated by the env itself at the push budget `max_pushes` (default 50, the
    registered `max_episode_steps`). `gymnasium.make` adds its
    `TimeLimit` on top; as Gymnasium does not hand the env the `max_episode_steps` given to
    `make`, pass the budget as `max_pushes` (`gymnasium.make("PMETPush-v0", max_pushes=20,
    max_episode_steps=20)`): a shorter `max_episode_steps` alone truncates earlier while a
    failure is still priced against `max_pushes`, which only makes failing cost more.
    `make_vec`, the server and `pmet.rllib` feed their `max_episode_steps` into `max_pushes`.

    ## Arguments

    ```python
    gymnasium.make("PMETPush-v0", scenario="peanut", action_mode="continuous", obs_mode="vector",
                   reward_mode="sparse", privileged=False, render_mode=None, width=480, height=480,
                   point_bins=None, success_tolerance=None, shape_points=0, trial_iterations=None,
                   max_pushes=50, failure_penalty=True, shaping_gamma=1.0, num_tables=None)
    ```

    The task's arguments are :class:`pmet.envs.args.EnvArgs` (their one home, with each one's
    unit and default); `render_mode`, `width` and `height` (px) are the env's own.

    `scenario` is a shipped name (`pmet.scenarios()`), a JSON path, a scenario dict, a
    generated table `"suite:SPLIT/INDEX"`, or a whole suite split `"suite:SPLIT"` (`train`,
    `validation`, `test`, `test-novel`; docs/suite.md): each trial then draws its table by an
    index from the task stream, and `num_tables=K` restricts the draws to the split's first K
    tables (Procgen's `num_levels`). On a split the discrete action keeps 100 point bins on
    every table, so that its space does not change.
    `success_tolerance` (m; None: the scenario's 1 mm) sets the success criterion and the goal
    reward, for training with looser goals. `shape_points` appends the model's outline to the
    observation. `trial_iterations` starts a new trial at the reset after that many iterations.
    `max_pushes` is the push budget of an iteration; `failure_penalty` prices a failure and
    `shaping_gamma` is the dense shaping's discount (see Rewards).

    `info` has, from estimates and the robot's own records (an agent may use these):
    `pushes`, `estimated_rms_error`, `estimated_pose`, `goal` (poses of M), `robot_time`,
    `trial`, `iteration`, the executed `push` (point, direction, commanded and measured length,
    contact found, status), `failure`, `reward_terms`, `failure_penalty`; at the start of a
    trial also `model` (a :class:`TrialModel`: `control_points`, `push_points`, `push_normals`
    in M, `frame`, `push_positions`). **Ground truth, for scoring only** (`GROUND_TRUTH_KEYS`,
    the list the Rust task exports): `is_success`, `true_max_error`, `true_pose`,
    `estimate_error`. The env hands them to whoever steps it (a training loop may log them);
    `pmet.evaluate` moves them out of the info before an agent sees it and computes the
    tolerance ladder from `true_max_error`.

    Rendering: `render_mode="rgb_array"` gives a uint8 `(height, width, 3)` image drawn in Rust
    (tiny-skia): the table, the true object (brown), the estimated outline (blue), the goal outline
    (green, dashed), the fingertip, the last push line and the last proximity cloud (red).
    `gymnasium.make(..., render_mode="human")` shows it in a window through Gymnasium's
    `HumanRendering` wrapper (needs pygame: `pip install "pmet[human]"`).

    `get_state()` / `set_state(s)` snapshot and restore the whole simulation (bit-identical
    continuation); the env also pickles, by deterministic replay of its actions since the last
    seeded reset, which it keeps for that: 16 bytes per step (1.6 MB per 100 000 steps without a
    seeded reset; the vector env keeps none).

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
        self.observation_space, self.action_space = self._spaces()
        self._replay = _Replay()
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
        if self.action_mode == "continuous":
            return obs_space, spaces.Box(-1.0, 1.0, (2,), np.float32)
        return obs_space, spaces.MultiDiscrete([self._task.point_bins(), _core.LENGTH_BINS])

    # -- gymnasium API --------------------------------------------------------------------

    @property
    def settings(self) -> Dict[str, Any]:
        """The task settings in force: the core's ``TaskSettings`` fields, as a new dict."""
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
        a = np.asarray(action)
        if a.shape != (2,):
            raise InvalidArgumentError(f"invalid argument `action`: expected shape (2,), got {a.shape}")
        if self.action_mode == "continuous":
            a = a.astype(np.float64)
            obs, reward, terminated, truncated, info = self._task.step_continuous(float(a[0]), float(a[1]))
            self._replay.step(float(a[0]), float(a[1]))
        else:
            if not np.issubdtype(a.dtype, np.integer):
                if not np.all(np.isfinite(a.astype(float))) or np.any(a != np.round(a)):
                    raise InvalidArgumentError(
                        f"invalid argument `action` = {a.tolist()}: discrete actions are integers"
                    )
            ai = a.astype(np.int64)
            obs, reward, terminated, truncated, info = self._task.step_discrete(int(ai[0]), int(ai[1]))
            self._replay.step(float(ai[0]), float(ai[1]))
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
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; make the env with render_mode='rgb_array'")
            return None
        return self._task.render(self.width, self.height)

    def save_png(self, path: str) -> None:
        """Write the current rendering (width × height) to a PNG file."""
        with open(path, "wb") as f:
            f.write(self._task.render_png(self.width, self.height))

    def timings(self) -> Dict[str, float]:
        """Where the wall time of this env's resets and steps went on the Rust side, s:
        ``rapier``, ``friction_and_tick`` (the rest of the control ticks), ``push_other``,
        ``sensing``, ``fit``, ``task``, and the ``ticks`` / ``rapier_steps`` counts."""
        return dict(self._task.timings())

    def clear_timings(self) -> None:
        """Zero the counters of :meth:`timings`."""
        self._task.clear_timings()

    # -- snapshots and pickling ----------------------------------------------------------

    def get_state(self):
        """An opaque snapshot of the whole simulation; `set_state` continues bit-identically."""
        return (self._task.snapshot(), self._replay.copy(), self._started)

    def set_state(self, state) -> None:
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
                self._task.step_discrete(int(args[0]), int(args[1]))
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
        """+1 where every control point of ``achieved_goal`` lies within the success tolerance of
        ``desired_goal`` (both ``[x, y, cos θ, sin θ]`` of the object frame C, as in the
        observation; any leading batch shape), else 0; plus the ``failure_penalty`` of ``info``
        (one info dict, or one per row as HER passes them; None: no penalty), so that a
        relabelled failure costs what the env's own reward does.

        Args:
            achieved_goal: ``(..., 4)`` achieved goals.
            desired_goal: ``(..., 4)`` desired goals, broadcast against ``achieved_goal``.
            info: None, an info dict, or one info per row.

        Returns:
            A float for one pair, else an array of the broadcast batch shape."""
        return self._goal_rewards(achieved_goal, desired_goal, info)


def info_from_core(raw) -> Dict[str, Any]:
    """The info from the core's ``TaskInfo`` in its plain form, local (``pmet._core``) or
    from the server's JSON: the same structure, finished the same way. Poses and point
    lists become arrays (:func:`pmet._schema.arrays`), ``reward_terms`` a dict, the model
    parts a :class:`TrialModel`; a ``push`` or ``failure`` of None is left out. Any other
    field passes through as the core gives it."""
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
    """The ``failure_penalty`` of each of ``n`` rows from ``info``: None (0), one info dict (its
    penalty for every row), or a sequence or array of ``n`` info dicts (HER's)."""
    if info is None:
        return np.zeros(n)
    if isinstance(info, dict):
        return np.full(n, float(info.get("failure_penalty", 0.0)))
    rows = list(np.ravel(np.asarray(info, dtype=object)))
    if len(rows) != n:
        raise InvalidArgumentError(f"invalid argument `info`: {len(rows)} infos for {n} goal pairs")
    return np.array([float(i.get("failure_penalty", 0.0)) if isinstance(i, dict) else 0.0 for i in rows])


def make_env(render_mode: Optional[str] = None, **kwargs: Any) -> gym.Env:
    """The entry point of ``gymnasium.make("PMETPush-v0", ...)``: a :class:`PMETPushEnv` (or
    :class:`PMETPushGoalEnv`), and for ``render_mode="human"`` one drawing ``rgb_array`` frames in
    Gymnasium's ``HumanRendering`` window, which needs pygame: without it this raises
    ``DependencyNotInstalled`` naming pmet's extra, ``pip install "pmet[human]"``."""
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
