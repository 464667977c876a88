"""The Stable-Baselines3 ``VecEnv`` over pmet's Rust vector env."""

from __future__ import annotations

import time
from typing import Any, Dict, List, Optional

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode
from stable_baselines3.common.vec_env import VecEnv

from pmet import _core
from pmet.envs import PMETPushVectorEnv
from pmet.envs.push import failure_penalties
from pmet.errors import InvalidArgumentError
from pmet.learn.envs import (
    GOAL_SCALE,
    EpisodeTruth,
    goal_obs_from_vector,
    obs_scale,
    scale_vector,
    scaled_box,
    training_task,
)
from pmet.suite import split_of


class SB3VecEnv(VecEnv):
    """An SB3 ``VecEnv`` over the native :class:`~pmet.envs.PMETPushVectorEnv`: ``num_envs``
    tasks stepped in parallel in Rust, with the training protocol of :func:`make_train_env`
    (a new trial every :data:`ITERATIONS_PER_TRIAL` iterations, failures terminating with the
    env's penalty, the fixed observation scaling, the goal ``Dict`` for HER) and SB3's
    conventions (autoreset in the same step, ``terminal_observation``, ``TimeLimit.truncated``,
    Monitor-style ``episode`` infos). The infos it returns carry ``failure`` and
    ``failure_penalty`` and no ground truth; the truth goes to its :class:`EpisodeTruth`
    (``truth``). Env i of ``seed(s)`` starts its first trial from seed ``s + i``. This module
    imports SB3; :mod:`pmet.learn` imports it only when training.

    On a suite split (``scenario="suite:SPLIT"``, each env drawing its own tables; ``num_tables``
    restricts them) every info also carries ``goal_model``, the goal model of the trial the
    step was taken in, and ``compute_reward`` relabels each transition under its own: the
    tables differ, so no one env's model is right for all. On one scenario every env's model is
    the same object's acquisition and HER asks env 0, as SB3's own vectorised envs do."""

    def __init__(
        self,
        num_envs: int,
        scenario: str = "peanut",
        obs_mode: str = "vector",
        reward_mode: str = "dense",
        privileged: bool = False,
        success_tolerance: Optional[float] = None,
        max_pushes: int = _core.DEFAULT_MAX_PUSHES,
        num_threads: Optional[int] = None,
        record: Optional[EpisodeTruth] = None,
        shaping_gamma: Optional[float] = None,
        **env_kwargs: Any,
    ):
        if obs_mode not in ("vector", "goal"):
            raise InvalidArgumentError(f"invalid argument `obs_mode` = {obs_mode!r}: vector or goal")
        task = training_task(scenario, reward_mode, privileged, success_tolerance, shaping_gamma)
        self.venv = PMETPushVectorEnv(
            num_envs=num_envs,
            num_threads=num_threads,
            max_episode_steps=max_pushes,
            autoreset_mode=AutoresetMode.SAME_STEP,
            **task,
            **env_kwargs,
        )
        self.args = self.venv.args  # the task's arguments (EnvArgs), as every env class keeps them
        self._per_table = split_of(scenario) is not None
        self._models: List[Optional[np.ndarray]] = [None] * num_envs
        single = self.venv.single_observation_space
        self.scale = obs_scale(single.shape[0], privileged, self.args.history, self.args.push_angles)
        self.goal = obs_mode == "goal"
        vec = scaled_box(single, self.scale)
        if self.goal:
            gh = np.array(_core.GOAL_HIGH, np.float32) * GOAL_SCALE
            g = gym.spaces.Box(-gh, gh, (4,), np.float32)
            space = gym.spaces.Dict({"observation": vec, "achieved_goal": g, "desired_goal": g})
        else:
            space = vec
        self.render_mode = None
        super().__init__(num_envs, space, self.venv.single_action_space)
        self._width = self.venv.single_action_space.shape[0]  # 2, or 3 with push_angles
        self._actions = np.zeros((num_envs, self._width))
        self._ret = np.zeros(num_envs)
        self._len = np.zeros(num_envs, dtype=np.int64)
        self._t0 = time.perf_counter()
        self.truth = record if record is not None else EpisodeTruth(num_envs)

    def _obs(self, o: np.ndarray):
        return goal_obs_from_vector(o, self.scale) if self.goal else scale_vector(o, self.scale)

    def _one(self, o: Any, i: int):
        return {k: v[i] for k, v in o.items()} if self.goal else o[i]

    def reset(self):
        seeds = [None if s is None else int(s) for s in self._seeds]
        obs, _ = self.venv.reset(seed=seeds if any(s is not None for s in seeds) else None)
        self._reset_seeds()
        self._ret[:] = 0.0
        self._len[:] = 0
        if self._per_table:
            self._models = [self.venv.goal_model(i) for i in range(self.num_envs)]
        return self._obs(obs)

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.clip(np.asarray(actions, np.float64).reshape(self.num_envs, self._width), -1.0, 1.0)

    def step_wait(self):
        obs, rewards, terminated, truncated, infos = self.venv.step(self._actions)
        n = self.num_envs
        done = terminated | truncated
        # a finished env's step info is in final_info (its reset's in infos)
        final = infos.get("final_info", {})

        def field(key: str, default: Any) -> List[Any]:
            out = []
            for i in range(n):
                src = final if done[i] else infos
                out.append(src[key][i] if src.get(f"_{key}", np.zeros(n, bool))[i] else default)
            return out

        failure = field("failure", None)
        penalty = field("failure_penalty", 0.0)
        # the ground truth goes to the episode records, never into the learner's infos
        truth = {k: field(k, None) for k in ("is_success", "true_max_error")}
        for i in range(n):
            self.truth.step(i, {k: v[i] for k, v in truth.items() if v[i] is not None}, bool(done[i]))
        self._ret += rewards
        self._len += 1
        final_obs = infos.get("final_obs")
        out: List[Dict[str, Any]] = []
        for i in range(n):
            info: Dict[str, Any] = {"failure_penalty": float(penalty[i])}
            if failure[i] is not None:
                info["failure"] = failure[i]
            if self._per_table:
                info["goal_model"] = self._models[i]
            if done[i]:
                info["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
                info["terminal_observation"] = self._one(self._obs(final_obs[i][None]), 0)
                info["episode"] = {
                    "r": float(self._ret[i]),
                    "l": int(self._len[i]),
                    "t": round(time.perf_counter() - self._t0, 6),
                }
                self._ret[i], self._len[i] = 0.0, 0
            out.append(info)
        if self.goal:  # the stored reward is the one HER's relabelling would compute
            rewards = self._stored_goal_rewards(obs, final_obs, done, out)
        if self._per_table:  # a done env may have begun a new trial on another table
            for i in np.flatnonzero(done):
                self._models[i] = self.venv.goal_model(int(i))
        return self._obs(obs), rewards.astype(np.float32), done, out

    def _stored_goal_rewards(self, obs: np.ndarray, final_obs: Any, done: np.ndarray, infos: List[Dict[str, Any]]):
        """The goal mode's rewards of a step: :meth:`env_method` ``("compute_reward", ...)`` of
        each env's reached (its final observation if done) and desired goals, as the HER
        buffer stores and relabels them, the failure penalty included. Why: the vector env's
        sparse reward is −1 for the push that reaches the goal, where the goal reward is 0, so
        the transitions HER leaves unrelabelled would say that arriving costs as much as not."""
        reached = np.array([final_obs[i] if done[i] else obs[i] for i in range(self.num_envs)], np.float64)
        g = goal_obs_from_vector(reached, self.scale)
        return self.env_method("compute_reward", g["achieved_goal"], g["desired_goal"], infos, indices=[0])[0]

    def close(self) -> None:
        self.venv.close()

    def get_attr(self, attr_name: str, indices=None):
        return [getattr(self, attr_name)] * len(self._get_indices(indices))

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        setattr(self, attr_name, value)

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs):
        if method_name != "compute_reward":
            raise AttributeError(f"SB3VecEnv has no env method {method_name!r}")
        achieved, desired = method_args[0], method_args[1]
        infos = method_args[2] if len(method_args) > 2 else method_kwargs.get("info")
        a = np.asarray(achieved, np.float64) / GOAL_SCALE
        d = np.asarray(desired, np.float64) / GOAL_SCALE
        shape = a.shape[:-1]
        a, d = a.reshape(-1, 4), d.reshape(-1, 4)
        r = self._goal_rewards(a, d, infos)
        r = r + failure_penalties(infos, len(r))
        return [r.reshape(shape).astype(np.float32) for _ in self._get_indices(indices)]

    def _goal_rewards(self, a: np.ndarray, d: np.ndarray, infos: Any) -> np.ndarray:
        """The goal rewards of rows ``a`` / ``d`` ((n, 4) unscaled): each row under its info's
        ``goal_model`` where it has one (a split), the others under env 0's current model."""
        rows = list(np.asarray(infos, dtype=object).reshape(-1)) if infos is not None else []
        models = [i.get("goal_model") if isinstance(i, dict) else None for i in rows]
        if len(models) != len(a) or all(m is None for m in models):
            return self.venv.goal_rewards(0, a, d)
        r = np.empty(len(a))
        groups: Dict[bytes, List[int]] = {}
        for k, m in enumerate(models):
            groups.setdefault(b"" if m is None else np.asarray(m, np.float64).tobytes(), []).append(k)
        for key, ks in groups.items():
            idx = np.array(ks)
            if key == b"":
                r[idx] = self.venv.goal_rewards(0, a[idx], d[idx])
            else:
                r[idx] = _core.goal_rewards_with(np.frombuffer(key, np.float64), a[idx], d[idx])
        return r

    def env_is_wrapped(self, wrapper_class, indices=None):
        return [False] * len(self._get_indices(indices))

    def get_images(self):
        return [None] * self.num_envs


PMETVecEnv = SB3VecEnv
"""The old name of :class:`SB3VecEnv`, kept for one release."""
