"""The native vector env of ``PMETPush-v0``: N tasks stepped in parallel in Rust (a rayon thread
pool, the GIL released), so ``gymnasium.make_vec("PMETPush-v0", num_envs=N,
vectorization_mode="vector_entry_point")`` needs no subprocesses. Env i gives exactly what a
single env with the same seed gives, for any thread count."""

from __future__ import annotations

from typing import Any, Dict, List, Optional, Sequence, Union

import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from pmet import _core
from pmet.envs.push import PMETPushEnv, info_from_core
from pmet.errors import InvalidArgumentError

__all__ = ["PMETPushVectorEnv", "make_angles_vector_env"]


class PMETPushVectorEnv(VectorEnv):
    """``num_envs`` copies of :class:`pmet.envs.PMETPushEnv` in one process.

    Rust writes each step's observations (float32), rewards and terminated flags straight into
    preallocated numpy buffers of this object, in parallel and without the GIL. Env i equals a
    single env with the same seed bit for bit; the vector env keeps no replay log (docs/env.md).

    Args:
        num_envs: the number of envs.
        num_threads: the thread pool's size. Default None: min(num_envs, 2).
        max_episode_steps: the push budget (default 50), which ``make_vec`` passes from the
            registration and which becomes every task's ``max_pushes``, so that it truncates in
            Rust as in the single env.
        autoreset_mode: ``AutoresetMode.NEXT_STEP`` (the Gymnasium default), or ``SAME_STEP``,
            which returns ``final_obs`` / ``final_info`` in the infos.
        render_mode: None or ``"rgb_array"``.
        width: the rendered image's width, px.
        height: the rendered image's height, px.
        copy: True (the default, as Gymnasium's vector envs): ``step`` and ``reset`` return
            copies of the buffers; False: the buffers themselves, which the next call overwrites.
        **kwargs: the task's arguments of :class:`PMETPushEnv` (:class:`~pmet.envs.args.EnvArgs`),
            with ``obs_mode`` = "vector" only and no ``max_pushes`` (it is ``max_episode_steps``).

    Raises:
        InvalidArgumentError: a bad argument, naming it.
    """

    def __init__(
        self,
        num_envs: int = 2,
        num_threads: Optional[int] = None,
        max_episode_steps: int = _core.DEFAULT_MAX_PUSHES,
        autoreset_mode: Union[str, AutoresetMode] = AutoresetMode.NEXT_STEP,
        render_mode: Optional[str] = None,
        width: int = 480,
        height: int = 480,
        copy: bool = True,
        **kwargs: Any,
    ):  # the task's arguments: EnvArgs, their one home
        if kwargs.get("obs_mode", "vector") != "vector":
            raise InvalidArgumentError(
                f"invalid argument `obs_mode` = {kwargs['obs_mode']!r}: the native vector env supports "
                "'vector' (use gymnasium's SyncVectorEnv/AsyncVectorEnv for 'goal')"
            )
        if "max_pushes" in kwargs:
            raise InvalidArgumentError(
                f"invalid argument `max_pushes` = {kwargs['max_pushes']!r}: the vector env's budget is "
                "max_episode_steps, which becomes every task's max_pushes"
            )
        mode = AutoresetMode(autoreset_mode) if isinstance(autoreset_mode, str) else autoreset_mode
        if mode not in (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP):
            raise InvalidArgumentError(
                f"invalid argument `autoreset_mode` = {autoreset_mode!r}: NEXT_STEP or SAME_STEP"
            )
        if not (isinstance(num_envs, (int, np.integer)) and num_envs >= 1):
            raise InvalidArgumentError(f"invalid argument `num_envs` = {num_envs!r}: must be a positive int")
        if isinstance(max_episode_steps, bool) or not (
            isinstance(max_episode_steps, (int, np.integer)) and max_episode_steps >= 1
        ):
            raise InvalidArgumentError(
                f"invalid argument `max_episode_steps` = {max_episode_steps!r}: must be a positive int (the push "
                "budget of every env)"
            )
        # one single env for the spaces (nothing is simulated until reset)
        proto = PMETPushEnv(**kwargs, max_pushes=max_episode_steps)
        self.args = proto.args
        self.num_envs = int(num_envs)
        self.single_observation_space = proto.observation_space
        self.single_action_space = proto.action_space
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.metadata = {"autoreset_mode": mode, "render_modes": ["rgb_array"], "render_fps": 2}
        self.render_mode = render_mode
        self.width, self.height = int(width), int(height)
        self.action_mode = self.args.action_mode
        self.max_episode_steps = int(max_episode_steps)
        threads = int(num_threads) if num_threads is not None else min(self.num_envs, 2)
        self._batch = _core.Batch(self.args.core_scenario(), proto.settings, self.num_envs, threads)
        self.copy = bool(copy)
        d = self.single_observation_space.shape[0]
        self._obs = np.zeros((self.num_envs, d), dtype=np.float32)
        self._rewards = np.zeros(self.num_envs, dtype=np.float64)
        self._terminated = np.zeros(self.num_envs, dtype=bool)
        self._truncated = np.zeros(self.num_envs, dtype=bool)
        self._autoreset = np.zeros(self.num_envs, dtype=bool)
        self._started = np.zeros(self.num_envs, dtype=bool)

    def _infos(
        self, raw: List[Dict[str, Any]], idx: Sequence[int], base: Optional[Dict[str, Any]] = None
    ) -> Dict[str, Any]:
        infos: Dict[str, Any] = {} if base is None else base
        return self._merge_infos(infos, [info_from_core(r) for r in raw], [int(i) for i in idx])

    def _merge_infos(self, out: Dict[str, Any], infos: List[Dict[str, Any]], idx: List[int]) -> Dict[str, Any]:
        """What ``self._add_info(out, infos[k], idx[k])`` for k = 0, 1, ... gives, built one key
        at a time instead of one env at a time (cheaper with many envs): each key's
        array takes its type from the first env that has the key, and ``_key`` is its mask."""
        n = self.num_envs
        for key in dict.fromkeys(k for info in infos for k in info):
            have = [(i, info[key]) for i, info in zip(idx, infos) if key in info]
            rows = [i for i, _ in have]
            first = have[0][1]
            if key != "final_obs" and any(isinstance(v, dict) for _, v in have):
                if not all(isinstance(v, dict) for _, v in have):  # mixed: Gymnasium's own path
                    for i, v in have:
                        out = self._add_info(out, {key: v}, i)
                    continue
                array = self._merge_infos(out.get(key, {}), [v for _, v in have], rows)
            else:
                array = out.get(key)
                if array is None:
                    if key == "final_obs":
                        array = np.full(n, fill_value=None, dtype=object)
                    elif type(first) in (int, float, bool) or issubclass(type(first), np.number):
                        array = np.zeros(n, dtype=type(first))
                    elif isinstance(first, np.ndarray):
                        array = np.zeros((n, *first.shape), dtype=first.dtype)
                    else:
                        array = np.full(n, fill_value=None, dtype=object)
                for i, v in have:
                    array[i] = v
            mask = out.get(f"_{key}")
            if mask is None:
                mask = np.zeros(n, dtype=np.bool_)
            mask[rows] = True
            out.update({key: array, f"_{key}": mask})
        return out

    def reset(self, *, seed: Optional[Union[int, Sequence[Optional[int]]]] = None, options: Optional[dict] = None):
        """Reset every env: as :meth:`PMETPushEnv.reset` each.

        Args:
            seed: None (each env's next iteration), an int ``s`` (env i gets ``s + i``), or a
                sequence of ``num_envs`` seeds or Nones.
            options: none are taken.

        Returns:
            observations: ``(num_envs, obs_len)`` float32.
            infos: the infos in Gymnasium's vector form (each key an array, ``_key`` its mask).

        Raises:
            InvalidArgumentError: options, a seed out of range, or a seed list of the wrong length.
        """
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
        raw = self._batch.reset_into(idx, [None if s is None else int(s) for s in seeds], self._obs)
        self._started[:] = True
        self._autoreset[:] = False
        return self._out(self._obs), self._infos(raw, idx)

    def _out(self, a: np.ndarray) -> np.ndarray:
        return a.copy() if self.copy else a

    def step(self, actions):
        """Step every env (or reset the ones that finished, under ``NEXT_STEP``) in one parallel
        pass.

        Args:
            actions: ``(num_envs, 2)``, one action of the single env's action space per env.

        Returns:
            observations: ``(num_envs, obs_len)`` float32.
            rewards: ``(num_envs,)`` float64.
            terminations: ``(num_envs,)`` bool.
            truncations: ``(num_envs,)`` bool: the push budget ``max_episode_steps`` is spent.
            infos: the infos in Gymnasium's vector form; under ``SAME_STEP`` also ``final_obs``
                and ``final_info`` of the envs that finished.

        Raises:
            InvalidArgumentError: actions of the wrong shape, discrete actions that are not
                integers, or a step before :meth:`reset`.
        """
        a = np.asarray(actions)
        width = self.single_action_space.shape[0]
        if a.shape != (self.num_envs, width):
            raise InvalidArgumentError(
                f"invalid argument `actions`: expected shape ({self.num_envs}, {width}), got {a.shape}"
            )
        if not self._started.all():
            raise InvalidArgumentError("invalid call `step`: call reset() first")
        n = self.num_envs
        obs, rewards, terminated, truncated = self._obs, self._rewards, self._terminated, self._truncated
        rewards[:] = 0.0
        terminated[:] = False
        truncated[:] = False
        mode = self.metadata["autoreset_mode"]
        reset_idx = [int(i) for i in np.flatnonzero(self._autoreset)] if mode == AutoresetMode.NEXT_STEP else []
        step_idx = [i for i in range(n) if i not in reset_idx]
        if step_idx or reset_idx:
            sa = a[step_idx] if step_idx else np.zeros((0, width))
            # the autoresets run in the same parallel pass as the steps
            if (
                self.action_mode == "discrete"
                and not np.issubdtype(sa.dtype, np.integer)
                and (not np.all(np.isfinite(sa.astype(float))) or np.any(sa != np.round(sa)))
            ):
                raise InvalidArgumentError("invalid argument `actions`: discrete actions are integers")
            # the tasks truncate themselves at their budget (max_pushes = max_episode_steps)
            raw = self._batch.step_into(
                step_idx, np.ascontiguousarray(sa, dtype=np.float64), reset_idx, obs, rewards, terminated, truncated
            )
        else:
            raw = []
        done = terminated | truncated
        ran = step_idx + reset_idx
        if mode == AutoresetMode.SAME_STEP and done.any():
            # as Gymnasium's vector envs: a finished env's info and observation move to
            # final_info / final_obs, and its reset's take their place
            idx = [int(i) for i in np.flatnonzero(done)]
            final_obs = np.full(n, None, dtype=object)
            for i in idx:
                final_obs[i] = obs[i].copy()
            pos = {i: k for k, i in enumerate(ran)}
            final_info = self._infos([raw[pos[i]] for i in idx], idx, {})
            reset_raw = self._batch.reset_into(idx, [None] * len(idx), obs)
            keep = [i for i in ran if not done[i]]
            infos = self._infos([raw[pos[i]] for i in keep] + reset_raw, keep + idx, {})
            infos["final_obs"] = final_obs
            infos["final_info"] = final_info
            infos["_final_obs"] = done.copy()
            infos["_final_info"] = done.copy()
        else:
            infos = self._infos(raw, ran, {})
        self._autoreset = done if mode == AutoresetMode.NEXT_STEP else np.zeros(n, dtype=bool)
        return self._out(obs), self._out(rewards), self._out(terminated), self._out(truncated), infos

    def goal_rewards(self, index: int, achieved_goal: np.ndarray, desired_goal: np.ndarray) -> np.ndarray:
        """The goal reward by the trial model of one sub-env: what HER's ``compute_reward`` needs.

        Args:
            index: the sub-env.
            achieved_goal: ``(n, 4)`` float64, ``[x, y, cos θ, sin θ]`` of C.
            desired_goal: ``(n, 4)`` float64, the same.

        Returns:
            ``(n,)``: 0 within the success tolerance, else −1 (no failure penalty).
        """
        return self._batch.goal_rewards(
            int(index), np.ascontiguousarray(achieved_goal, np.float64), np.ascontiguousarray(desired_goal, np.float64)
        )

    def goal_model(self, index: int) -> np.ndarray:
        """The goal model of a sub-env's current trial, under which
        ``pmet._core.goal_rewards_with`` gives the goal rewards of that trial (its table) after the
        env has moved on.

        Args:
            index: the sub-env.

        Returns:
            ``[tolerance, x, y, θ of C in M, control points in M...]`` (m, rad).
        """
        return self._batch.goal_model(int(index))

    def timings(self) -> Dict[str, float]:
        """Where the wall time of the Rust side went.

        Returns:
            Seconds per part, summed over the envs (see ``pmet_env::profile::Timings`` and
            :meth:`PMETPushEnv.timings`).
        """
        return dict(self._batch.timings())

    def clear_timings(self) -> None:
        """Zero the counters of :meth:`timings`."""
        self._batch.clear_timings()

    def render(self):
        """Draw every env, as :meth:`PMETPushEnv.render`.

        Returns:
            A tuple of ``num_envs`` uint8 ``(height, width, 3)`` images with
            ``render_mode="rgb_array"``, else None.
        """
        if self.render_mode != "rgb_array":
            return None
        return tuple(self._batch.render(i, self.width, self.height) for i in range(self.num_envs))

    def close_extras(self, **kwargs):
        pass


def make_angles_vector_env(**kwargs: Any) -> PMETPushVectorEnv:
    """The vector entry point of ``gymnasium.make_vec("PMETPushAngles-v0", ...)``: the native
    vector env with ``push_angles=True``.

    Args:
        **kwargs: as :class:`PMETPushVectorEnv` takes them.

    Returns:
        The vector env of the angled action.
    """
    return PMETPushVectorEnv(**{**kwargs, "push_angles": True})
