"""What a learner sees: the fixed observation scaling, the training wrappers and envs, and the
ground truth kept to the learning curves.
"""

from __future__ import annotations

from typing import Any, Dict, List, Optional

import gymnasium as gym
import numpy as np

from pmet._core import DEFAULT_MAX_PUSHES
from pmet.envs.push import split_truth
from pmet.errors import InvalidArgumentError

OBS_SCALE = np.array([20, 20, 1, 1, 20, 20, 1, 1, 100, 100, 1, 100], np.float32)
"""Fixed factors applied to the 12 vector observations before the network."""


PRIVILEGED_SCALE = np.array([20, 20, 1, 1], np.float32)
"""Factors of the 4 privileged observations (the true pose of C)."""


SHAPE_SCALE = 20.0
"""Factor of the shape points (m × 20: the object's ±5 cm become ±1)."""


GOAL_SCALE = np.array([20, 20, 1, 1], np.float32)
"""Fixed factors applied to ``achieved_goal`` / ``desired_goal`` ([x, y, cos θ, sin θ] of C)."""


TRAIN_SEED_OFFSET = 1_000_000


ITERATIONS_PER_TRIAL = 10


HISTORY_SCALE = np.array([1, 1, 100, 100, 10, 1], np.float32)
"""Factors of one history slot (``history``) of the two-component action: the action's
components as they are, the pose change in cm (× 100) and in 0.1 rad (× 10), the flag; its
length is ``_core.HISTORY_WIDTH``."""


def history_scale(push_angles: bool = False) -> np.ndarray:
    """The factors of one history slot: :data:`HISTORY_SCALE`, with the angled action's third
    component (``push_angles``, within ±1 as the other two) after the length, as the env's slot
    (``_core.HISTORY_WIDTH`` + 1 numbers) has it."""
    if not push_angles:
        return HISTORY_SCALE
    return np.concatenate([HISTORY_SCALE[:2], [1.0], HISTORY_SCALE[2:]]).astype(np.float32)


def obs_scale(n: int, privileged: bool = False, history: int = 0, push_angles: bool = False) -> np.ndarray:
    """The fixed factors of a vector observation.

    Args:
        n: the observation's length.
        privileged: it has the privileged items 12–15.
        history: its history slots (the env's ``history``).
        push_angles: the env has the angled action (its history slots are one wider).

    Returns:
        ``(n,)`` factors: :data:`OBS_SCALE`, then :data:`PRIVILEGED_SCALE` if privileged, then
        :data:`SHAPE_SCALE` for the shape points, then :func:`history_scale` per history slot.

    Raises:
        InvalidArgumentError: a length that does not fit them.
    """
    base = np.concatenate([OBS_SCALE, PRIVILEGED_SCALE]) if privileged else OBS_SCALE
    tail = np.tile(history_scale(push_angles), int(history))
    shape = n - len(base) - len(tail)
    if shape < 0 or shape % 2:
        raise InvalidArgumentError(
            f"a vector observation of {n} numbers does not fit privileged={privileged}, history={history}, "
            f"push_angles={push_angles}"
        )
    return np.concatenate([base, np.full(shape, SHAPE_SCALE, np.float32), tail]).astype(np.float32)


def scale_vector(o: np.ndarray, scale: np.ndarray = OBS_SCALE) -> np.ndarray:
    return (np.asarray(o, np.float32) * scale).astype(np.float32)


FEATURES = 6
"""Numbers :func:`relative_features` appends to a scaled vector observation."""


def relative_features(x: np.ndarray) -> np.ndarray:
    """A scaled vector observation (or a batch) with six numbers appended, a pure function of it:
    the direction of the goal from the estimate in C (a unit vector), the logarithms of its
    distance, of the estimated RMS error (both over 1 mm) and of the angle left (over 0.01 rad),
    and that angle's sign. Why: the observation gives millimetre offsets on the scale of the
    goal region's centimetres, which a network with normalized inputs resolves poorly near the
    goal; in logarithms the last millimetre is as far from the next as the first centimetre."""
    x = np.asarray(x, np.float32)
    rel = x[..., 8:10].astype(np.float64) / 100.0  # m (the scale puts them in cm)
    r = np.sqrt(np.sum(rel**2, axis=-1, keepdims=True))
    d = x[..., 11:12].astype(np.float64) / 100.0
    th = x[..., 10:11].astype(np.float64)
    f = np.concatenate(
        [
            rel / (r + 1e-6),
            np.log((r + 1e-5) / 1e-3),
            np.log((d + 1e-5) / 1e-3),
            np.log((np.abs(th) + 1e-4) / 1e-2),
            th / (np.abs(th) + 1e-3),
        ],
        axis=-1,
    )
    return np.concatenate([x, f.astype(np.float32)], axis=-1)


def goal_obs_from_vector(o: np.ndarray, scale: np.ndarray = OBS_SCALE) -> Dict[str, np.ndarray]:
    """The scaled goal-mode observation from a (raw) vector observation (or a batch of them)."""
    o = np.asarray(o, np.float32)
    return {
        "observation": scale_vector(o, scale),
        "achieved_goal": (o[..., 0:4] * GOAL_SCALE).astype(np.float32),
        "desired_goal": (o[..., 4:8] * GOAL_SCALE).astype(np.float32),
    }


def scaled_box(space: gym.spaces.Box, scale: np.ndarray) -> gym.spaces.Box:
    return gym.spaces.Box(space.low * scale, space.high * scale, space.shape, np.float32)


class ScaledObs(gym.ObservationWrapper):
    """Multiplies observations by :func:`obs_scale` / :data:`GOAL_SCALE`; in goal mode
    ``compute_reward`` takes scaled goals (it unscales them for the env)."""

    def __init__(self, env):
        super().__init__(env)
        space = env.observation_space
        settings = getattr(env.unwrapped, "settings", {})
        privileged, history = bool(settings.get("privileged", False)), int(settings.get("history", 0))
        angles = bool(settings.get("push_angles", False))
        if isinstance(space, gym.spaces.Dict):
            v, g = space["observation"], space["achieved_goal"]
            self.scale = obs_scale(v.shape[0], privileged, history, angles)
            gs = scaled_box(g, GOAL_SCALE)
            self.observation_space = gym.spaces.Dict(
                {"observation": scaled_box(v, self.scale), "achieved_goal": gs, "desired_goal": gs}
            )
        else:
            self.scale = obs_scale(space.shape[0], privileged, history, angles)
            self.observation_space = scaled_box(space, self.scale)

    def observation(self, obs):
        if isinstance(obs, dict):
            return {
                "observation": scale_vector(obs["observation"], self.scale),
                "achieved_goal": (obs["achieved_goal"] * GOAL_SCALE).astype(np.float32),
                "desired_goal": (obs["desired_goal"] * GOAL_SCALE).astype(np.float32),
            }
        return scale_vector(obs, self.scale)

    def compute_reward(self, achieved_goal, desired_goal, info=None):
        a = np.asarray(achieved_goal, np.float64) / GOAL_SCALE
        d = np.asarray(desired_goal, np.float64) / GOAL_SCALE
        return self.env.unwrapped.compute_reward(a, d, info)


class EpisodeTruth:
    """The ground truth of ``n`` training envs' episodes, kept beside the learner (never in
    what it is given) for the learning curves: per env the smallest true error of the running
    episode, and the record of its last finished one (``success``, ``min_error_m``)."""

    def __init__(self, n: int):
        self.min_err = np.full(n, np.inf)
        self.finished: List[Optional[Dict[str, Any]]] = [None] * n

    def step(self, i: int, truth: Dict[str, Any], done: bool) -> None:
        """Log env ``i``'s step truth (a dict of the ground-truth keys); ``done`` ends its episode."""
        if "true_max_error" in truth:
            self.min_err[i] = min(self.min_err[i], float(truth["true_max_error"]))
        if done:
            self.finished[i] = {"success": bool(truth.get("is_success", False)), "min_error_m": float(self.min_err[i])}
            self.min_err[i] = np.inf


class WithholdTruth(gym.Wrapper):
    """Moves the ground-truth keys out of every info into an :class:`EpisodeTruth` (env 0 of
    it), so that the learner never gets them."""

    def __init__(self, env, record: EpisodeTruth):
        super().__init__(env)
        self.record = record

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        return obs, split_truth(info)[0]

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        public, truth = split_truth(info)
        self.record.step(0, truth, terminated or truncated)
        return obs, reward, terminated, truncated, public


def training_task(
    scenario: str,
    reward_mode: str,
    privileged: bool,
    success_tolerance: Optional[float],
    shaping_gamma: Optional[float] = None,
):
    """The env arguments every training env shares: continuous actions and a new trial every
    :data:`ITERATIONS_PER_TRIAL` iterations, as in the evaluation protocol; the dense shaping's
    discount ``shaping_gamma`` is the learner's (None: the env's default)."""
    task = dict(
        scenario=scenario,
        action_mode="continuous",
        reward_mode=reward_mode,
        privileged=privileged,
        success_tolerance=success_tolerance,
        trial_iterations=ITERATIONS_PER_TRIAL,
    )
    if shaping_gamma is not None:
        task["shaping_gamma"] = float(shaping_gamma)
    return task


def make_train_env(
    scenario: str = "peanut",
    obs_mode: str = "vector",
    reward_mode: str = "dense",
    max_pushes: int = DEFAULT_MAX_PUSHES,
    privileged: bool = False,
    success_tolerance: Optional[float] = None,
    record: Optional[EpisodeTruth] = None,
    shaping_gamma: Optional[float] = None,
    **env_kwargs: Any,
):
    """The single training env: ``PMETPush-v0``, or ``PMETPushAngles-v0`` with
    ``push_angles=True`` (continuous actions, a new trial every :data:`ITERATIONS_PER_TRIAL`
    iterations, the env's own reward) in the wrappers above.

    Args:
        scenario: the scenario (as ``PMETPush-v0`` takes it).
        obs_mode: ``"vector"`` or ``"goal"``.
        reward_mode: ``"dense"`` (default) or ``"sparse"``.
        max_pushes: the push budget of an iteration.
        privileged: the observation has the true pose of C.
        success_tolerance: m; None: the scenario's.
        record: where the ground truth goes (an :class:`EpisodeTruth`; None: a new one of one env).
        shaping_gamma: the learner's discount, as the dense shaping's; None: the env's default.
        **env_kwargs: further env arguments (``num_tables``, ``shape_points``, ``history``,
            ``push_angles``).

    Returns:
        The wrapped env.
    """
    task = training_task(scenario, reward_mode, privileged, success_tolerance, shaping_gamma)
    env_id = "PMETPushAngles-v0" if env_kwargs.pop("push_angles", False) else "PMETPush-v0"
    env = gym.make(env_id, obs_mode=obs_mode, max_pushes=max_pushes, max_episode_steps=max_pushes, **task, **env_kwargs)
    return ScaledObs(WithholdTruth(env, record if record is not None else EpisodeTruth(1)))
