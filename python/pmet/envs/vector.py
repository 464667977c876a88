"""The native vector env of ``PMETPush-v0``: N tasks stepped in parallel in Rust (a rayon thread
pool, the GIL released), so ``gymnasium.make_vec("PMETPush-v0", num_envs=N,
vectorization_mode="vector_entry_point")`` needs no subprocesses. Env i gives exactly what a
single env with the same seed gives, for any thread count."""

from __future__ import annotations

import json
from typing import Any, Dict, List, Optional, Sequence, Union

import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from pmet import _core
from pmet.envs.push import PMETPushEnv
from pmet.errors import InvalidArgumentError

__all__ = ["PMETPushVectorEnv"]


class PMETPushVectorEnv(VectorEnv):
    """``num_envs`` copies of :class:`pmet.envs.PMETPushEnv` in one process.

    Args: those of :class:`PMETPushEnv` (``scenario``, ``action_mode``, ``obs_mode`` = "vector"
    only, ``reward_mode``, ``privileged``, ``point_bins``, ``render_mode``, ``width``,
    ``height``), plus ``num_envs``, ``num_threads`` (default: min(num_envs, 2)),
    ``max_episode_steps`` (default 50) and ``autoreset_mode`` (``AutoresetMode.NEXT_STEP``, the
    Gymnasium default, or ``SAME_STEP``, which returns ``final_obs`` / ``final_info`` in the infos).
    ``reset(seed=s)`` seeds env i with ``s + i``; ``reset(seed=[...])`` seeds each env.
    """

    def __init__(self, num_envs: int = 2, num_threads: Optional[int] = None, max_episode_steps: int = 50,
                 autoreset_mode: Union[str, AutoresetMode] = AutoresetMode.NEXT_STEP, scenario: Any = "peanut",
                 action_mode: str = "continuous", obs_mode: str = "vector", reward_mode: str = "sparse",
                 privileged: bool = False, render_mode: Optional[str] = None, width: int = 480, height: int = 480,
                 point_bins: Optional[int] = None):
        if obs_mode != "vector":
            raise InvalidArgumentError(f"invalid argument `obs_mode` = {obs_mode!r}: the native vector env supports "
                                       "'vector' (use gymnasium's SyncVectorEnv/AsyncVectorEnv for 'goal')")
        mode = AutoresetMode(autoreset_mode) if isinstance(autoreset_mode, str) else autoreset_mode
        if mode not in (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP):
            raise InvalidArgumentError(f"invalid argument `autoreset_mode` = {autoreset_mode!r}: NEXT_STEP or SAME_STEP")
        if not (isinstance(num_envs, (int, np.integer)) and num_envs >= 1):
            raise InvalidArgumentError(f"invalid argument `num_envs` = {num_envs!r}: must be a positive int")
        # one single env for the spaces (nothing is simulated until reset)
        proto = PMETPushEnv(scenario=scenario, action_mode=action_mode, obs_mode=obs_mode, reward_mode=reward_mode,
                            privileged=privileged, point_bins=point_bins)
        self.num_envs = int(num_envs)
        self.single_observation_space = proto.observation_space
        self.single_action_space = proto.action_space
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.metadata = {"autoreset_mode": mode, "render_modes": ["rgb_array"], "render_fps": 2}
        self.render_mode = render_mode
        self.width, self.height = int(width), int(height)
        self.action_mode = action_mode
        self.max_episode_steps = int(max_episode_steps)
        threads = int(num_threads) if num_threads is not None else min(self.num_envs, 2)
        settings = json.dumps({"action_mode": action_mode, "reward_mode": reward_mode, "privileged": bool(privileged),
                               "point_bins": point_bins})
        if isinstance(scenario, dict):
            self._batch = _core.Batch(scenario.get("name", "<dict>"), settings, self.num_envs, threads, json.dumps(scenario))
        else:
            self._batch = _core.Batch(str(scenario), settings, self.num_envs, threads)
        self._steps = np.zeros(self.num_envs, dtype=np.int64)
        self._autoreset = np.zeros(self.num_envs, dtype=bool)
        self._started = np.zeros(self.num_envs, dtype=bool)

    def _infos(self, texts: List[str], idx: Sequence[int], base: Optional[Dict[str, Any]] = None) -> Dict[str, Any]:
        infos: Dict[str, Any] = {} if base is None else base
        for i, t in zip(idx, texts):
            infos = self._add_info(infos, PMETPushEnv._info(t), int(i))
        return infos

    def reset(self, *, seed: Optional[Union[int, Sequence[Optional[int]]]] = None, options: Optional[dict] = None):
        super().reset(seed=seed if isinstance(seed, (int, np.integer)) else None)
        if options:
            raise InvalidArgumentError("invalid argument `options`: the native vector env takes no reset options")
        if seed is None:
            seeds = [None] * self.num_envs
        elif isinstance(seed, (int, np.integer)):
            seeds = [int(seed) + i for i in range(self.num_envs)]
        else:
            seeds = list(seed)
            if len(seeds) != self.num_envs:
                raise InvalidArgumentError(f"invalid argument `seed`: {len(seeds)} seeds for {self.num_envs} envs")
        for i, s in enumerate(seeds):
            if s is None and not self._started[i]:
                seeds[i] = int(self.np_random.integers(0, 2**63 - 1))
            elif s is not None and not (isinstance(s, (int, np.integer)) and 0 <= int(s) < 2**63):
                raise InvalidArgumentError(f"invalid argument `seed[{i}]` = {s!r}: must be an int in [0, 2**63)")
        idx = list(range(self.num_envs))
        obs, texts = self._batch.reset(idx, [None if s is None else int(s) for s in seeds])
        self._started[:] = True
        self._steps[:] = 0
        self._autoreset[:] = False
        return obs.astype(np.float32), self._infos(texts, idx)

    def step(self, actions):
        a = np.asarray(actions)
        if a.shape != (self.num_envs, 2):
            raise InvalidArgumentError(f"invalid argument `actions`: expected shape ({self.num_envs}, 2), got {a.shape}")
        if not self._started.all():
            raise InvalidArgumentError("invalid call `step`: call reset() first")
        n = self.num_envs
        obs = np.zeros((n, self.single_observation_space.shape[0]), dtype=np.float32)
        rewards = np.zeros(n, dtype=np.float64)
        terminated = np.zeros(n, dtype=bool)
        truncated = np.zeros(n, dtype=bool)
        infos: Dict[str, Any] = {}
        mode = self.metadata["autoreset_mode"]
        reset_idx = [int(i) for i in np.flatnonzero(self._autoreset)] if mode == AutoresetMode.NEXT_STEP else []
        step_idx = [i for i in range(n) if i not in reset_idx]
        if step_idx:
            sa = a[step_idx]
            if self.action_mode == "continuous":
                o, r, t, texts = self._batch.step_continuous(step_idx, np.ascontiguousarray(sa, dtype=np.float64))
            else:
                if not np.issubdtype(sa.dtype, np.integer) and (not np.all(np.isfinite(sa.astype(float)))
                                                             or np.any(sa != np.round(sa))):
                    raise InvalidArgumentError(f"invalid argument `actions`: discrete actions are integers")
                o, r, t, texts = self._batch.step_discrete(step_idx, np.ascontiguousarray(sa, dtype=np.int64))
            obs[step_idx] = o
            rewards[step_idx] = r
            terminated[step_idx] = t
            self._steps[step_idx] += 1
            truncated[step_idx] = (self._steps[step_idx] >= self.max_episode_steps) & ~np.asarray(t, dtype=bool)
            infos = self._infos(texts, step_idx, infos)
        if reset_idx:
            o, texts = self._batch.reset(reset_idx, [None] * len(reset_idx))
            obs[reset_idx] = o
            self._steps[reset_idx] = 0
            infos = self._infos(texts, reset_idx, infos)
        done = terminated | truncated
        if mode == AutoresetMode.SAME_STEP and done.any():
            idx = [int(i) for i in np.flatnonzero(done)]
            final_obs = np.full(n, None, dtype=object)
            final_info = {}
            for i in idx:
                final_obs[i] = obs[i].copy()
            final_info = {k: v for k, v in infos.items()}
            o, texts = self._batch.reset(idx, [None] * len(idx))
            obs[idx] = o
            self._steps[idx] = 0
            infos = self._infos(texts, idx, {})
            infos["final_obs"] = final_obs
            infos["final_info"] = final_info
            infos["_final_obs"] = done.copy()
            infos["_final_info"] = done.copy()
        self._autoreset = done if mode == AutoresetMode.NEXT_STEP else np.zeros(n, dtype=bool)
        return obs, rewards, terminated, truncated, infos

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        return tuple(self._batch.render(i, self.width, self.height) for i in range(self.num_envs))

    def close_extras(self, **kwargs):
        pass
