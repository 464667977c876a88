"""Well-known learners on ``PMETPush-v0``, benchmarked against the manipulation map.

Needs the ``rl`` extra (``pip install "pmet[rl]"``: Stable-Baselines3 and torch); everything
here imports them lazily, so ``import pmet`` and the default tests never need torch.

- :func:`train_ppo`: PPO on the continuous action mode (``obs_mode="vector"``, dense reward).
- :func:`train_sac_her`: SAC with hindsight experience replay on ``obs_mode="goal"``.
- :func:`load_agent` / ``pmet eval --agent sb3:DIR``: a trained model as a :class:`~pmet.agents.Policy`
  for :func:`pmet.evaluate.evaluate` (same protocol, same seeds, same JSON as the baseline).
- :func:`benchmark_learners` / ``pmet benchmark-learners``: train both, evaluate random, the
  manipulation map, PPO and SAC+HER on the same seeds, paired differences against the map,
  a results JSON and a plot.

Each training run writes to its output directory ``model.zip`` (the SB3 model), ``curve.csv``
(one row per training episode: cumulative pushes, return, pushes, success, failure, wall time)
and ``meta.json`` (algorithm, scenario, budget, seeds, hyperparameters, wrappers, versions,
machine, wall time).

**What the learner sees.** Exactly the env's observation (estimates only), scaled by fixed
factors so that the millimetre-scale quantities the task is about are of order one for the
network (:data:`OBS_SCALE`: positions × 20, relative offsets and the error × 100, i.e. in cm,
angles and cos/sin as they are). The scaling is a fixed function, not running statistics, so a
saved model needs nothing else at evaluation. The SAC+HER model is trained on the goal-mode
``Dict`` observation; as that is a pure function of the vector observation (``observation`` = the
vector, ``achieved_goal`` = its items 0–3, ``desired_goal`` = items 4–7), it is evaluated in the
same vector-mode env as every other agent: the simulation does not depend on ``obs_mode``, so
every agent meets the same tables, start poses and goals for the same seeds.

**Training wrappers.** (1) A trial is cut after 10 iterations (``trial_iterations``), as in the
evaluation protocol, so training sees fresh tables, acquisitions and start poses. (2) A
*failure* (the object pushed out of the workspace, localization lost) terminates the episode,
as in the env, whose failure penalty (``failure_penalty``: −(B − n + 1) after n of B pushes)
makes it return less than pushing on to the budget, in every reward mode and in HER's
relabelled rewards (``compute_reward`` reads the penalty from the info). Success terminates.
(3) **The ground truth stays out of the learner's reach**: the infos SB3 stores and hands to
``compute_reward`` carry no ground-truth key (:data:`pmet.envs.GROUND_TRUTH_KEYS`); the
training envs log the truth to their own episode records (:class:`EpisodeTruth`), which the
learning curves (``curve.csv``: success, smallest error) read. A user's own training loop on
``gymnasium.make("PMETPush-v0")`` does see the truth in the info. Training trials are seeded
with ``1_000_000 + seed`` (env i of a vector env ``1_000_000 + seed + i``); a model declares
those trial seeds (``trained_trial_seeds``) and the evaluation refuses them.

**Hyperparameters** (chosen for ~50-push episodes and budgets of tens of thousands of pushes at
~15 ms each, one env, one torch thread; not tuned by search):

- PPO: ``reward_mode="dense"`` (−1 per push + 1 per centimetre of progress of the estimated
  control-point error: the sparse reward gives PPO no signal, as random pushes essentially
  never reach the 1 mm tolerance), ``n_steps=512`` (about 10 episodes per update, ~100 updates
  in 50k pushes), ``batch_size=64``, ``n_epochs=10``, ``gamma=0.98`` (horizon ≈ 50 pushes),
  ``gae_lambda=0.95``, ``learning_rate=3e-4``, ``clip_range=0.2``, ``ent_coef=0``, an MLP of 2 × 64
  (tanh), ``log_std_init=-0.5`` (initial action std 0.6 rather than 1 on a [−1, 1] box, fewer
  clipped actions).
- SAC+HER: the goal env's own reward (0 within the 1 mm tolerance of the goal, else −1, from
  estimates), HER with ``n_sampled_goal=4`` and the ``future`` strategy (80 % relabelled goals),
  ``gamma=0.95``, ``tau=0.05``, ``learning_rate=1e-3``, ``batch_size=256``, ``learning_starts=1000``
  (uniform random pushes first), ``train_freq=1`` with one gradient step per push,
  ``ent_coef="auto"``, an MLP of 2 × 128 (ReLU; 2 × 256 doubles the 6 ms gradient step on one
  thread), a replay buffer holding the whole budget.

**Reproducibility.** Everything is seeded: ``set_random_seed(seed)`` (Python, numpy, torch), the
algorithm's ``seed=``, the action space, and the env's first reset (``1_000_000 + seed``; later
trials draw their seeds from the env's seeded generator). On CPU with one torch thread the same
seed gives the same weights and the same evaluation, bit for bit, on the same machine and
versions (``tests/test_rl.py`` checks this at a tiny budget). Torch does not promise identical
floating-point results across versions, thread counts or CPUs (vectorised kernels differ), so
on another machine a rerun can diverge after the first differing rounding and give different
numbers of the same distribution; the evaluation of a given ``model.zip`` is deterministic
(``deterministic=True`` actions) and its results file byte-identical.
"""

from __future__ import annotations

import csv
import json
import os
import platform
import sys
import time
from dataclasses import dataclass
from typing import Any, Dict, List, Optional, Sequence, Tuple

import gymnasium as gym
import numpy as np

import pmet
from pmet import _core
from pmet.agents import SB3Policy
from pmet.envs.push import failure_penalties, split_truth
from pmet.errors import InvalidArgumentError

__all__ = [
    "OBS_SCALE",
    "GOAL_SCALE",
    "ALGOS",
    "PPO_PARAMS",
    "SAC_HER_PARAMS",
    "TQC_HER_PARAMS",
    "train",
    "train_ppo",
    "train_sac_her",
    "load_agent",
    "sb3_agent",
    "sb3_factory",
    "EpisodeTruth",
    "benchmark_learners",
    "make_train_env",
    "PMETVecEnv",
    "obs_scale",
]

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

PPO_PARAMS: Dict[str, Any] = dict(
    n_steps=512,
    batch_size=64,
    n_epochs=10,
    gamma=0.98,
    gae_lambda=0.95,
    learning_rate=3e-4,
    clip_range=0.2,
    ent_coef=0.0,
    policy_kwargs=dict(net_arch=[64, 64], log_std_init=-0.5),
)
SAC_HER_PARAMS: Dict[str, Any] = dict(
    gamma=0.95,
    tau=0.05,
    learning_rate=1e-3,
    batch_size=256,
    learning_starts=1000,
    train_freq=1,
    gradient_steps=-1,
    ent_coef="auto",
    policy_kwargs=dict(net_arch=[128, 128]),
    replay_buffer_kwargs=dict(n_sampled_goal=4, goal_selection_strategy="future"),
)
TQC_HER_PARAMS: Dict[str, Any] = dict(
    gamma=0.95,
    tau=0.05,
    learning_rate=1e-3,
    batch_size=256,
    learning_starts=1000,
    train_freq=1,
    gradient_steps=1,
    ent_coef="auto",
    top_quantiles_to_drop_per_net=2,
    policy_kwargs=dict(net_arch=[128, 128], n_critics=2, n_quantiles=25),
    replay_buffer_kwargs=dict(n_sampled_goal=4, goal_selection_strategy="future"),
)

ALGOS: Dict[str, Dict[str, Any]] = {
    "ppo": dict(obs_mode="vector", reward_mode="dense", params=PPO_PARAMS),
    "sac-her": dict(obs_mode="goal", reward_mode="sparse", params=SAC_HER_PARAMS),
    "tqc-her": dict(obs_mode="goal", reward_mode="sparse", params=TQC_HER_PARAMS),
}
"""The learners: observation mode, reward mode and default hyperparameters of each."""


def _sb3():
    try:
        import stable_baselines3
        import torch  # noqa: F401
    except ImportError as e:  # pragma: no cover - exercised only without the extra
        raise ImportError(
            f'pmet.rl needs Stable-Baselines3 and torch ({e}); install them with pip install "pmet[rl]"'
        ) from e
    return stable_baselines3


def _algo_class(algo: str):
    sb3 = _sb3()
    if algo == "ppo":
        return sb3.PPO
    if algo == "sac-her":
        return sb3.SAC
    if algo == "tqc-her":
        try:
            from sb3_contrib import TQC
        except ImportError as e:  # pragma: no cover - exercised only without the extra
            raise ImportError(f'tqc-her needs sb3-contrib ({e}); install it with pip install "pmet[rl]"') from e
        return TQC
    raise InvalidArgumentError(f"invalid argument `algo` = {algo!r}: must be one of {sorted(ALGOS)}")


# -- observation scaling and training wrappers ---------------------------------------------


def obs_scale(n: int, privileged: bool = False) -> np.ndarray:
    """The fixed factors of a vector observation of length ``n``: :data:`OBS_SCALE`, then
    :data:`PRIVILEGED_SCALE` if privileged, then :data:`SHAPE_SCALE` for the shape points."""
    base = np.concatenate([OBS_SCALE, PRIVILEGED_SCALE]) if privileged else OBS_SCALE
    if n < len(base) or (n - len(base)) % 2:
        raise InvalidArgumentError(f"a vector observation of {n} numbers does not fit privileged={privileged}")
    return np.concatenate([base, np.full(n - len(base), SHAPE_SCALE, np.float32)]).astype(np.float32)


def scale_vector(o: np.ndarray, scale: np.ndarray = OBS_SCALE) -> np.ndarray:
    return (np.asarray(o, np.float32) * scale).astype(np.float32)


def goal_obs_from_vector(o: np.ndarray, scale: np.ndarray = OBS_SCALE) -> Dict[str, np.ndarray]:
    """The scaled goal-mode observation from a (raw) vector observation (or a batch of them)."""
    o = np.asarray(o, np.float32)
    return {
        "observation": scale_vector(o, scale),
        "achieved_goal": (o[..., 0:4] * GOAL_SCALE).astype(np.float32),
        "desired_goal": (o[..., 4:8] * GOAL_SCALE).astype(np.float32),
    }


def _scaled_box(space: gym.spaces.Box, scale: np.ndarray) -> gym.spaces.Box:
    return gym.spaces.Box(space.low * scale, space.high * scale, space.shape, np.float32)


class ScaledObs(gym.ObservationWrapper):
    """Multiplies observations by :func:`obs_scale` / :data:`GOAL_SCALE`; in goal mode
    ``compute_reward`` takes scaled goals (it unscales them for the env)."""

    def __init__(self, env):
        super().__init__(env)
        space = env.observation_space
        privileged = bool(getattr(env.unwrapped, "_kwargs", {}).get("privileged", False))
        if isinstance(space, gym.spaces.Dict):
            v, g = space["observation"], space["achieved_goal"]
            self.scale = obs_scale(v.shape[0], privileged)
            gs = _scaled_box(g, GOAL_SCALE)
            self.observation_space = gym.spaces.Dict(
                {"observation": _scaled_box(v, self.scale), "achieved_goal": gs, "desired_goal": gs}
            )
        else:
            self.scale = obs_scale(space.shape[0], privileged)
            self.observation_space = _scaled_box(space, self.scale)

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


def make_train_env(
    scenario: str = "peanut",
    obs_mode: str = "vector",
    reward_mode: str = "dense",
    max_pushes: int = 50,
    privileged: bool = False,
    success_tolerance: Optional[float] = None,
    record: Optional[EpisodeTruth] = None,
):
    """The single training env: ``PMETPush-v0`` (continuous actions, a new trial every
    :data:`ITERATIONS_PER_TRIAL` iterations, the budget ``max_pushes``) in the wrappers above;
    its ground truth goes to ``record`` (a new one of one env if None)."""
    env = gym.make(
        "PMETPush-v0",
        scenario=scenario,
        action_mode="continuous",
        obs_mode=obs_mode,
        reward_mode=reward_mode,
        max_pushes=max_pushes,
        max_episode_steps=max_pushes,
        privileged=privileged,
        success_tolerance=success_tolerance,
        trial_iterations=ITERATIONS_PER_TRIAL,
    )
    return ScaledObs(WithholdTruth(env, record if record is not None else EpisodeTruth(1)))


def _vec_env_base():
    from stable_baselines3.common.vec_env import VecEnv

    return VecEnv


class PMETVecEnv:
    """An SB3 ``VecEnv`` over the native :class:`~pmet.envs.PMETPushVectorEnv`: ``num_envs``
    tasks stepped in parallel in Rust, with the training protocol of :func:`make_train_env`
    (a new trial every :data:`ITERATIONS_PER_TRIAL` iterations, failures terminating with the
    env's penalty, the fixed observation scaling, the goal ``Dict`` for HER) and SB3's
    conventions (autoreset in the same step, ``terminal_observation``, ``TimeLimit.truncated``,
    Monitor-style ``episode`` infos). The infos it returns carry ``failure`` and
    ``failure_penalty`` and no ground truth; the truth goes to its :class:`EpisodeTruth`
    (``truth``). Env i of ``seed(s)`` starts its first trial from seed ``s + i``. The class is
    built on first use, so that importing :mod:`pmet.rl` needs no SB3."""

    def __new__(cls, *args: Any, **kwargs: Any):
        return _pmet_vec_env_class()(*args, **kwargs)


_PMET_VEC_ENV = None


def _pmet_vec_env_class():
    global _PMET_VEC_ENV
    if _PMET_VEC_ENV is not None:
        return _PMET_VEC_ENV
    from gymnasium.vector import AutoresetMode

    from pmet.envs import PMETPushVectorEnv

    class _PMETVecEnv(_vec_env_base()):
        __doc__ = PMETVecEnv.__doc__

        def __init__(
            self,
            num_envs: int,
            scenario: str = "peanut",
            obs_mode: str = "vector",
            reward_mode: str = "dense",
            privileged: bool = False,
            success_tolerance: Optional[float] = None,
            max_pushes: int = 50,
            num_threads: Optional[int] = None,
            record: Optional[EpisodeTruth] = None,
        ):
            if obs_mode not in ("vector", "goal"):
                raise InvalidArgumentError(f"invalid argument `obs_mode` = {obs_mode!r}: vector or goal")
            self.venv = PMETPushVectorEnv(
                num_envs=num_envs,
                num_threads=num_threads,
                max_episode_steps=max_pushes,
                autoreset_mode=AutoresetMode.SAME_STEP,
                scenario=scenario,
                action_mode="continuous",
                reward_mode=reward_mode,
                privileged=privileged,
                success_tolerance=success_tolerance,
                trial_iterations=ITERATIONS_PER_TRIAL,
            )
            single = self.venv.single_observation_space
            self.scale = obs_scale(single.shape[0], privileged)
            self.goal = obs_mode == "goal"
            vec = _scaled_box(single, self.scale)
            if self.goal:
                gh = np.array(_core.GOAL_HIGH, np.float32) * GOAL_SCALE
                g = gym.spaces.Box(-gh, gh, (4,), np.float32)
                space = gym.spaces.Dict({"observation": vec, "achieved_goal": g, "desired_goal": g})
            else:
                space = vec
            self.render_mode = None
            super().__init__(num_envs, space, self.venv.single_action_space)
            self._actions = np.zeros((num_envs, 2))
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
            return self._obs(obs)

        def step_async(self, actions: np.ndarray) -> None:
            self._actions = np.clip(np.asarray(actions, np.float64).reshape(self.num_envs, 2), -1.0, 1.0)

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
            return self._obs(obs), rewards.astype(np.float32), done, out

        def close(self) -> None:
            self.venv.close()

        def get_attr(self, attr_name: str, indices=None):
            return [getattr(self, attr_name)] * len(self._get_indices(indices))

        def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
            setattr(self, attr_name, value)

        def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs):
            if method_name != "compute_reward":
                raise AttributeError(f"PMETVecEnv has no env method {method_name!r}")
            achieved, desired = method_args[0], method_args[1]
            infos = method_args[2] if len(method_args) > 2 else method_kwargs.get("info")
            a = np.asarray(achieved, np.float64) / GOAL_SCALE
            d = np.asarray(desired, np.float64) / GOAL_SCALE
            shape = a.shape[:-1]
            # every env's model is the same object's acquisition; HER asks env 0 (as SB3's own
            # vectorised envs do)
            r = self.venv._batch.goal_rewards(
                0, np.ascontiguousarray(a.reshape(-1, 4)), np.ascontiguousarray(d.reshape(-1, 4))
            )
            r = r + failure_penalties(infos, len(r))
            return [r.reshape(shape).astype(np.float32) for _ in self._get_indices(indices)]

        def env_is_wrapped(self, wrapper_class, indices=None):
            return [False] * len(self._get_indices(indices))

        def get_images(self):
            return [None] * self.num_envs

    _PMET_VEC_ENV = _PMETVecEnv
    return _PMET_VEC_ENV


# -- training -------------------------------------------------------------------------------

CURVE_FIELDS = ["pushes_total", "episode", "return", "pushes", "success", "failure", "min_error_mm", "wall_s"]
"""Columns of ``curve.csv``: one row per finished training episode. ``success`` and
``min_error_mm`` (the smallest largest control-point error after any push of the episode) are
ground truth, read from the training envs' :class:`EpisodeTruth` for the learning curves of the
ladder (the learner never sees them)."""


def _curve_callback(
    out_rows: List[Dict[str, Any]],
    t0: float,
    report_every: int,
    checkpoints: Sequence[int] = (),
    out: Optional[str] = None,
    truth: Optional[EpisodeTruth] = None,
):
    from stable_baselines3.common.callbacks import BaseCallback

    class Curve(BaseCallback):
        """Rows of curve.csv, progress lines, and the checkpoints: a model saved at the first
        update boundary at or past each budget is the model a run of that budget ends with."""

        def _on_training_start(self) -> None:
            self.pending = sorted(int(c) for c in checkpoints)
            self.start = int(self.num_timesteps)  # a continued run starts past 0
            self.next_report = self.start + report_every

        def _on_rollout_start(self) -> None:
            # after the previous rollout's update: where learn(total_timesteps=c) would stop
            while self.pending and self.num_timesteps >= self.pending[0]:
                c = self.pending.pop(0)
                self.model.save(os.path.join(out, f"model-{c}.zip"))

        def _on_training_end(self) -> None:
            # budgets the last update passed (a run of that budget would stop there too)
            self._on_rollout_start()

        def _on_step(self) -> bool:
            for i, (done, info) in enumerate(zip(self.locals["dones"], self.locals["infos"])):
                ep = info.get("episode")
                if done and ep is not None:
                    fin = (truth.finished[i] if truth is not None else None) or {
                        "success": False,
                        "min_error_m": np.nan,
                    }
                    out_rows.append(
                        {
                            "pushes_total": int(self.num_timesteps),
                            "episode": len(out_rows) + 1,
                            "return": round(float(ep["r"]), 6),
                            "pushes": int(ep["l"]),
                            "success": int(fin["success"]),
                            "failure": info.get("failure") or "",
                            "min_error_mm": round(fin["min_error_m"] * 1e3, 3),
                            "wall_s": round(time.perf_counter() - t0, 3),
                        }
                    )
            if report_every and self.num_timesteps >= self.next_report:
                self.next_report += report_every
                last = out_rows[-200:]
                if last:
                    e = np.array([r["min_error_mm"] for r in last])
                    print(
                        f"  {self.num_timesteps} pushes, {len(out_rows)} episodes; last {len(last)}: "
                        f"{np.mean([r['pushes'] for r in last]):.1f} pushes, reached 10 mm {np.mean(e <= 10):.0%}, "
                        f"5 mm {np.mean(e <= 5):.0%}, success {np.mean([r['success'] for r in last]):.0%}; "
                        f"{(self.num_timesteps - self.start) / (time.perf_counter() - t0):.0f} pushes/s",
                        file=sys.stderr,
                        flush=True,
                    )
            return True

    return Curve()


def _versions() -> Dict[str, str]:
    import stable_baselines3
    import torch

    v = {
        "pmet": pmet.__version__,
        "stable_baselines3": stable_baselines3.__version__,
        "torch": torch.__version__,
        "numpy": np.__version__,
        "gymnasium": gym.__version__,
        "python": platform.python_version(),
    }
    try:
        import sb3_contrib

        v["sb3_contrib"] = sb3_contrib.__version__
    except ImportError:  # pragma: no cover
        pass
    return v


def _machine() -> Dict[str, Any]:
    mem = None
    try:
        with open("/proc/meminfo") as f:
            mem = round(int(f.readline().split()[1]) / 2**20, 1)
    except OSError:
        pass
    import torch

    return {
        "platform": platform.platform(),
        "processor": platform.processor() or platform.machine(),
        "cpu_count": os.cpu_count(),
        "memory_gib": mem,
        "gpu": bool(torch.cuda.is_available()),
    }


def make_model(algo: str, venv, seed: int, pushes: int, params: Optional[Dict[str, Any]] = None):
    """The SB3 model of ``algo`` on ``venv`` with :data:`ALGOS`' hyperparameters (``params``
    override them); the replay buffer of the HER learners holds the whole budget. Returns
    ``(model, hyperparameters)``."""
    cls = _algo_class(algo)
    hp = {**ALGOS[algo]["params"], **(params or {})}
    if algo == "ppo":
        return cls("MlpPolicy", venv, seed=seed, device="cpu", verbose=0, **hp), hp
    hp = {**hp, "replay_buffer_kwargs": dict(hp.get("replay_buffer_kwargs", {}))}
    hp.setdefault("buffer_size", max(int(pushes), 1000))
    return cls(
        "MultiInputPolicy", venv, replay_buffer_class=her_buffer_class(), seed=seed, device="cpu", verbose=0, **hp
    ), hp


def her_buffer_class():
    """The HER learners' replay buffer, :class:`pmet.rl_her.PenaltyHerReplayBuffer` (imported on
    first use, so that importing :mod:`pmet.rl` needs no SB3)."""
    from pmet.rl_her import PenaltyHerReplayBuffer

    return PenaltyHerReplayBuffer


def make_venv(
    algo: str,
    scenario: str,
    num_envs: int = 1,
    privileged: bool = False,
    success_tolerance: Optional[float] = None,
    record: Optional[EpisodeTruth] = None,
):
    """The training envs: one ``PMETPush-v0`` in SB3's ``DummyVecEnv`` (``num_envs=1``) or
    :class:`PMETVecEnv` (the native vector env, ``num_envs`` > 1); their ground truth goes to
    ``record`` (an :class:`EpisodeTruth` of ``num_envs``)."""
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv

    a = ALGOS[algo]
    record = record if record is not None else EpisodeTruth(num_envs)
    if num_envs == 1:
        return DummyVecEnv(
            [
                lambda: Monitor(
                    make_train_env(
                        scenario,
                        a["obs_mode"],
                        a["reward_mode"],
                        privileged=privileged,
                        success_tolerance=success_tolerance,
                        record=record,
                    )
                )
            ]
        )
    return PMETVecEnv(num_envs, scenario, a["obs_mode"], a["reward_mode"], privileged, success_tolerance, record=record)


def _check_train_args(algo, pushes, seed, num_envs, threads, checkpoints) -> None:
    if algo not in ALGOS:
        raise InvalidArgumentError(f"invalid argument `algo` = {algo!r}: must be one of {sorted(ALGOS)}")
    for name, v, low in (("pushes", pushes, 1), ("num_envs", num_envs, 1), ("threads", threads, 1)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < low:
            raise InvalidArgumentError(f"invalid argument `{name}` = {v!r}: must be an int >= {low}")
    if not (isinstance(seed, (int, np.integer)) and 0 <= seed < 2**31):
        raise InvalidArgumentError(f"invalid argument `seed` = {seed!r}: must be an int in [0, 2**31)")
    bad = [c for c in checkpoints if not (isinstance(c, (int, np.integer)) and 0 < c < pushes)]
    if bad:
        raise InvalidArgumentError(
            f"invalid argument `checkpoints` = {list(checkpoints)}: each must be an int in (0, pushes = {pushes})"
        )


def relabel_buffer(model, venv) -> int:
    """Recompute every stored reward of a HER model's replay buffer with ``venv``'s
    ``compute_reward`` (its success tolerance, each transition's failure penalty), so that a
    model continued at another tolerance learns from rewards of that tolerance only (HER
    recomputes the relabelled ones when it samples; these are the others). Returns the
    transitions recomputed."""
    buf = model.replay_buffer
    n = buf.buffer_size if buf.full else buf.pos
    if n == 0:
        return 0
    a = buf.next_observations["achieved_goal"][:n].reshape(-1, 4)
    d = buf.observations["desired_goal"][:n].reshape(-1, 4)
    infos = buf.infos[:n].reshape(-1)
    r = venv.env_method("compute_reward", a, d, infos, indices=[0])[0]
    buf.rewards[:n] = np.asarray(r, np.float32).reshape(buf.rewards[:n].shape)
    return int(a.shape[0])


def _start_stage(model, venv, algo: str, seed: int, relabel: bool) -> None:
    """Put a model trained by an earlier stage on ``venv`` for the next one: the same in
    memory (:func:`train_stages`) as after loading it (:func:`train` with ``init_from``), so
    that both give the same weights. The random generators and the envs are seeded as at a
    first stage; a HER buffer's unfinished episodes are closed and, with ``relabel`` (the
    success tolerance changed), its rewards recomputed. The recomputed goal rewards use env
    0's acquired model for every transition, as HER's own relabelling does; the env's rewards
    they replace used each transition's own (acquisitions of one object differ by tenths of a
    millimetre)."""
    import warnings

    from stable_baselines3.common.utils import set_random_seed

    if algo != "ppo":
        buf = model.replay_buffer
        buf.env = None  # HerReplayBuffer.set_env refuses to replace an env
        buf.set_env(venv)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # SB3 warns that it closes the open episodes
            buf.truncate_last_trajectory()
        # the goal reward needs an acquired model: a seeded reset gives one, and the seeding
        # below makes learn()'s own first reset the same trials again
        if relabel:
            venv.seed(TRAIN_SEED_OFFSET + int(seed))
            venv.reset()
            relabel_buffer(model, venv)
    set_random_seed(seed)
    model.set_random_seed(seed)
    venv.seed(TRAIN_SEED_OFFSET + int(seed))


def _load_for_continuing(algo: str, init_from: str, venv, params: Optional[Dict[str, Any]]):
    """The model at ``init_from`` (a training directory of ``algo``) on ``venv``, with its
    replay buffer for the HER learners."""
    z, m = _paths(init_from)
    meta = json.load(open(m)) if os.path.exists(m) else {}
    if meta.get("algo", algo) != algo:
        raise InvalidArgumentError(
            f"invalid argument `init_from` = {init_from!r}: a {meta.get('algo')} model, not {algo}"
        )
    custom: Dict[str, Any] = {}
    if algo != "ppo":
        custom["replay_buffer_class"] = her_buffer_class()
    model = _algo_class(algo).load(z, env=venv, device="cpu", custom_objects=custom)
    if algo != "ppo":
        rb = os.path.join(os.path.dirname(z), "replay_buffer.pkl")
        if not os.path.exists(rb):
            raise InvalidArgumentError(
                f"invalid argument `init_from` = {init_from!r}: no replay_buffer.pkl beside {z} (a HER learner "
                "continues from the run's directory, which pmet train writes it to)"
            )
        model.load_replay_buffer(rb, truncate_last_traj=False)  # _start_stage closes its episodes
    return model, meta


def _run_meta(run: Dict[str, Any], checkpoints, venv, hp, model) -> Dict[str, Any]:
    """The settings part of a run's ``meta.json`` (``run`` as :func:`_learn_and_write` takes it)."""
    algo, scenario, pushes, seed = run["algo"], run["scenario"], run["pushes"], run["seed"]
    num_envs, privileged, success_tolerance = run["num_envs"], run["privileged"], run["success_tolerance"]
    a = ALGOS[algo]
    train_seed = TRAIN_SEED_OFFSET + int(seed)
    n = int(
        np.prod(
            venv.observation_space["observation"].shape if a["obs_mode"] == "goal" else venv.observation_space.shape
        )
    )
    return {
        "algo": algo,
        "scenario": scenario,
        "pushes_budget": int(pushes),
        "pushes_done": int(model.num_timesteps),
        "seed": int(seed),
        "train_env_seed": train_seed,
        "num_envs": int(num_envs),
        "checkpoints": [int(c) for c in sorted(checkpoints)],
        "privileged": bool(privileged),
        "success_tolerance": success_tolerance,
        "iterations_per_trial": ITERATIONS_PER_TRIAL,
        "action_mode": "continuous",
        "obs_mode": a["obs_mode"],
        "reward_mode": a["reward_mode"],
        "failure_penalty": True,
        "trained_trial_seeds": [train_seed + i for i in range(int(num_envs))],
        "obs_scale": obs_scale(n, privileged).tolist(),
        "goal_scale": GOAL_SCALE.tolist(),
        "hyperparameters": json.loads(json.dumps(hp, default=str)),
    }


def _write_run(out: str, model, rows: List[Dict[str, Any]], meta: Dict[str, Any], wall: float, threads: int):
    """``model.zip`` (and a HER learner's ``replay_buffer.pkl``, to continue from), ``curve.csv``
    and ``meta.json`` of a run, with the wall-clock fields; returns the metadata."""
    model.save(os.path.join(out, "model.zip"))
    if meta["algo"] != "ppo":
        model.save_replay_buffer(os.path.join(out, "replay_buffer.pkl"))
    with open(os.path.join(out, "curve.csv"), "w", newline="") as f:
        w = csv.DictWriter(f, CURVE_FIELDS)
        w.writeheader()
        w.writerows(rows)
    last = rows[-100:]
    meta = {
        **meta,
        "episodes": len(rows),
        "torch_threads": threads,
        "last100_mean_pushes": float(np.mean([r["pushes"] for r in last])) if last else None,
        "last100_success_rate": float(np.mean([r["success"] for r in last])) if last else None,
        "wall_time_s": round(wall, 1),
        "pushes_per_s": round(meta["pushes_this_run"] / wall, 1) if wall > 0 else None,
        "versions": _versions(),
        "machine": _machine(),
    }
    with open(os.path.join(out, "meta.json"), "w") as f:
        json.dump(meta, f, indent=1)
        f.write("\n")
    return meta


def _learn_and_write(
    model,
    venv,
    record: "EpisodeTruth",
    hp: Dict[str, Any],
    run: Dict[str, Any],
    out: str,
    threads: int,
    report_every: int,
    checkpoints: Sequence[int] = (),
    init_from: Optional[str] = None,
    earlier: Sequence[Dict[str, Any]] = (),
    earlier_seeds: frozenset = frozenset(),
) -> Dict[str, Any]:
    """Learn ``run["pushes"]`` more (a continued run if ``init_from``) and write the run to
    ``out`` (:func:`_write_run`): what :func:`train` and each stage of :func:`train_stages`
    do alike. ``run``: ``algo``, ``scenario``, ``pushes``, ``seed``, ``num_envs``,
    ``privileged``, ``success_tolerance``; ``earlier``: the stages before this one;
    ``earlier_seeds``: the trial seeds they trained on."""
    start = int(model.num_timesteps)
    rows: List[Dict[str, Any]] = []
    t0 = time.perf_counter()
    model.learn(
        total_timesteps=int(run["pushes"]),
        callback=_curve_callback(rows, t0, report_every, checkpoints, out, record),
        reset_num_timesteps=init_from is None,
    )
    wall = time.perf_counter() - t0
    meta = _run_meta(run, checkpoints, venv, hp, model)
    meta["pushes_this_run"] = int(model.num_timesteps) - start
    meta["init_from"] = None if init_from is None else os.path.abspath(init_from)
    meta["stages"] = list(earlier) + [{"success_tolerance": run["success_tolerance"], "pushes": int(run["pushes"])}]
    meta["trained_trial_seeds"] = sorted(set(meta["trained_trial_seeds"]) | set(earlier_seeds))
    return _write_run(out, model, rows, meta, wall, threads)


def train(
    algo: str,
    scenario: str = "peanut",
    pushes: int = 50_000,
    seed: int = 0,
    out: str = "results/model",
    threads: int = 1,
    num_envs: int = 1,
    privileged: bool = False,
    success_tolerance: Optional[float] = None,
    checkpoints: Sequence[int] = (),
    report_every: int = 10_000,
    params: Optional[Dict[str, Any]] = None,
    init_from: Optional[str] = None,
) -> Dict[str, Any]:
    """Train ``algo`` (:data:`ALGOS`) for ``pushes`` env steps on ``num_envs`` envs (1: the
    Gymnasium env in SB3's ``DummyVecEnv``; more: :class:`PMETVecEnv`, stepped in parallel in
    Rust). Writes ``model.zip``, ``curve.csv``, ``meta.json`` (a HER learner also its
    ``replay_buffer.pkl``) and ``model-<c>.zip`` for each budget c in ``checkpoints`` (the
    model a run of budget c ends with: the schedules are constant) to ``out``; returns the
    metadata.

    ``init_from``: a training directory (or its ``model.zip``) of ``algo`` to continue for
    ``pushes`` more, on envs of this call's settings (a curriculum stage: a new
    ``success_tolerance``, say). The model, its optimizers and a HER learner's replay buffer
    carry on; the buffer's stored rewards are recomputed at the new tolerance (HER's
    relabelled ones are computed when sampled), its open episodes closed, and the random
    generators and envs seeded as a first run's. The same stages give the same weights as
    :func:`train_stages` in one process (tested). ``params`` then must be left out: the
    hyperparameters are the model's."""
    _sb3()
    import torch
    from stable_baselines3.common.utils import set_random_seed

    _check_train_args(algo, pushes, seed, num_envs, threads, checkpoints)
    if init_from is not None and (checkpoints or params):
        raise InvalidArgumentError(
            f"invalid arguments `init_from` = {init_from!r} with `checkpoints` = {list(checkpoints)} or `params` = "
            f"{params!r}: a continued run keeps the model's hyperparameters and saves its end only"
        )
    torch.set_num_threads(threads)
    set_random_seed(seed)
    os.makedirs(out, exist_ok=True)
    record = EpisodeTruth(num_envs)
    venv = make_venv(algo, scenario, num_envs, privileged, success_tolerance, record)
    prev: Dict[str, Any] = {}
    if init_from is None:
        model, hp = make_model(algo, venv, seed, pushes, params)
        venv.seed(TRAIN_SEED_OFFSET + int(seed))  # the first reset of learn(); later trials draw from the envs
    else:
        model, prev = _load_for_continuing(algo, init_from, venv, params)
        hp = prev.get("hyperparameters", {})
        earlier = prev.get("stages", [])
        last = earlier[-1]["success_tolerance"] if earlier else prev.get("success_tolerance")
        _start_stage(model, venv, algo, seed, relabel=last != success_tolerance)
    print(
        f"training {algo} on {scenario} for {pushes} pushes on {num_envs} env(s), seed {seed}"
        + (f", continuing {init_from} from {model.num_timesteps} pushes" if init_from else ""),
        file=sys.stderr,
        flush=True,
    )
    run = dict(
        algo=algo,
        scenario=scenario,
        pushes=pushes,
        seed=seed,
        num_envs=num_envs,
        privileged=privileged,
        success_tolerance=success_tolerance,
    )
    meta = _learn_and_write(
        model,
        venv,
        record,
        hp,
        run,
        out,
        threads,
        report_every,
        checkpoints,
        init_from,
        prev.get("stages", []),
        model_trial_seeds(prev) if prev else frozenset(),
    )
    venv.close()
    print(
        f"trained {algo}: {model.num_timesteps} pushes, {meta['episodes']} episodes in {meta['wall_time_s']:.0f} s; "
        f"wrote {out}/model.zip, curve.csv, meta.json",
        file=sys.stderr,
        flush=True,
    )
    return meta


def train_stages(
    algo: str,
    stages: Sequence[Tuple[Optional[float], int]],
    scenario: str = "peanut",
    seed: int = 0,
    out: str = "results/curriculum",
    threads: int = 1,
    num_envs: int = 1,
    report_every: int = 10_000,
    params: Optional[Dict[str, Any]] = None,
) -> List[Dict[str, Any]]:
    """A curriculum in one process: ``stages`` of (success tolerance m, pushes), one model
    trained through them in order (a HER learner's buffer holding every stage's pushes), each
    stage's end written to ``out/stage-<k>`` as :func:`train` writes a run, so that each can be
    evaluated and continued. Stage k starts as a continued :func:`train` (``init_from``) does,
    so the two give the same weights. Returns the stages' metadata."""
    _sb3()
    import torch
    from stable_baselines3.common.utils import set_random_seed

    if not stages:
        raise InvalidArgumentError("invalid argument `stages`: at least one (tolerance, pushes)")
    total = sum(int(p) for _, p in stages)
    for tol, p in stages:
        _check_train_args(algo, p, seed, num_envs, threads, ())
        if tol is not None and not (np.isfinite(tol) and tol > 0):
            raise InvalidArgumentError(f"invalid argument `stages`: tolerance {tol!r} must be a positive number of m")
    torch.set_num_threads(threads)
    params = dict(params or {})
    if algo != "ppo":
        params.setdefault("buffer_size", max(total, 1000))  # the whole curriculum's pushes
    model, hp, metas = None, None, []
    for k, (tol, pushes) in enumerate(stages):
        out_k = os.path.join(out, f"stage-{k + 1}")
        os.makedirs(out_k, exist_ok=True)
        record = EpisodeTruth(num_envs)
        if model is None:
            set_random_seed(seed)
        venv = make_venv(algo, scenario, num_envs, False, tol, record)
        if model is None:
            model, hp = make_model(algo, venv, seed, total, params)
            venv.seed(TRAIN_SEED_OFFSET + int(seed))
        else:
            model.set_env(venv)
            _start_stage(model, venv, algo, seed, relabel=stages[k - 1][0] != tol)
        print(f"stage {k + 1}: {algo}, tolerance {tol} m, {pushes} pushes", file=sys.stderr, flush=True)
        run = dict(
            algo=algo,
            scenario=scenario,
            pushes=pushes,
            seed=seed,
            num_envs=num_envs,
            privileged=False,
            success_tolerance=tol,
        )
        init_from = None if k == 0 else os.path.join(out, f"stage-{k}")
        earlier = metas[-1]["stages"] if metas else []
        metas.append(
            _learn_and_write(model, venv, record, hp, run, out_k, threads, report_every, (), init_from, earlier)
        )
        venv.close()
    return metas


def train_ppo(
    scenario: str = "peanut",
    pushes: int = 50_000,
    seed: int = 0,
    out: str = "results/ppo",
    threads: int = 1,
    report_every: int = 10_000,
    num_envs: int = 1,
    **params: Any,
) -> Dict[str, Any]:
    """Train PPO (continuous actions, vector observation, dense reward); see :func:`train`.
    ``params`` override :data:`PPO_PARAMS`."""
    return train("ppo", scenario, pushes, seed, out, threads, num_envs, report_every=report_every, params=params)


def train_sac_her(
    scenario: str = "peanut",
    pushes: int = 25_000,
    seed: int = 0,
    out: str = "results/sac_her",
    threads: int = 1,
    report_every: int = 10_000,
    num_envs: int = 1,
    **params: Any,
) -> Dict[str, Any]:
    """Train SAC + HER (goal observation, the goal env's 0/−1 reward); see :func:`train`.
    ``params`` override :data:`SAC_HER_PARAMS`."""
    return train("sac-her", scenario, pushes, seed, out, threads, num_envs, report_every=report_every, params=params)


# -- evaluation -----------------------------------------------------------------------------

_MODELS: Dict[Any, Any] = {}


def _paths(path: str):
    if os.path.isdir(path):
        d, z = path, os.path.join(path, "model.zip")
    else:
        z = path if path.endswith(".zip") else path + ".zip"
        d = os.path.dirname(z) or "."
    if not os.path.exists(z):
        raise InvalidArgumentError(f"invalid argument `agent` = 'sb3:{path}': no model at {z}")
    return z, os.path.join(d, "meta.json")


def check_model_path(path: str) -> None:
    """Raise :class:`~pmet.errors.InvalidArgumentError` unless ``path`` (a training directory,
    its ``model.zip`` or a checkpoint ``model-<c>.zip``) holds a model; needs neither torch nor
    SB3."""
    _paths(path)


def load_model(path: str):
    """The SB3 model and its metadata from a training directory (or its ``model.zip``, or a
    checkpoint ``model-<c>.zip`` beside the run's ``meta.json``); the algorithm comes from
    ``meta.json``, or, without one, PPO then SAC is tried."""
    sb3 = _sb3()
    from stable_baselines3.common.buffers import DictReplayBuffer

    z, m = _paths(path)
    key = (os.path.abspath(z), os.path.getmtime(z))
    if key in _MODELS:
        return _MODELS[key]
    meta = json.load(open(m)) if os.path.exists(m) else {}
    algo = meta.get("algo")
    # HER needs an env to build its buffer; inference needs no buffer at all
    her_objects = {"replay_buffer_class": DictReplayBuffer, "replay_buffer_kwargs": {}, "buffer_size": 1}
    if algo in ("sac-her", "tqc-her"):
        model = _algo_class(algo).load(z, device="cpu", custom_objects=her_objects)
    elif algo in ("ppo", "bc"):  # bc: a PPO policy fitted by behaviour cloning (pmet.dataset.train_bc)
        model = sb3.PPO.load(z, device="cpu")
    else:
        try:
            model = sb3.PPO.load(z, device="cpu")
        except Exception:
            model = sb3.SAC.load(z, device="cpu", custom_objects=her_objects)
    if not meta:
        meta = {
            "algo": "ppo" if isinstance(model, sb3.PPO) else "sac-her",
            "obs_mode": "goal" if isinstance(model.observation_space, gym.spaces.Dict) else "vector",
        }
    _MODELS[key] = (model, meta)
    return model, meta


class SB3Agent(SB3Policy):
    """A trained model of :mod:`pmet.rl` as a :class:`~pmet.agents.Policy`: the env's vector
    observation, scaled (and turned into the goal ``Dict`` for a goal-mode model), deterministic
    actions. Works in a vector- or goal-mode env. A model trained with ``privileged=True`` is a
    privileged agent: it gets its ground-truth observations (the true pose of C) from the
    evaluation's ``truth`` argument and the trial's frame, so that it runs in the same env as
    every other agent, and it is ranked apart."""

    def __init__(self, model, obs_mode: str, deterministic: bool = True, privileged: bool = False):
        super().__init__(model, deterministic)
        self.obs_mode, self.privileged = obs_mode, privileged
        self.scale = obs_scale(len(OBS_SCALE) + (4 if privileged else 0), privileged)
        self._frame = np.zeros(3)

    def reset_trial(self, info: Dict[str, Any], truth: Optional[Dict[str, Any]] = None) -> None:
        self._frame = np.asarray(info["model"].frame, dtype=float)

    def act(self, obs: Any, info: Dict[str, Any], truth: Optional[Dict[str, Any]] = None):
        o = np.asarray(obs["observation"] if isinstance(obs, dict) else obs, np.float32)[: len(OBS_SCALE)]
        if self.privileged:
            if truth is None:
                raise InvalidArgumentError(
                    "this model was trained with privileged=True: it needs the ground truth, which only a "
                    "privileged evaluation hands it (pmet.evaluate does, for sb3:PATH)"
                )
            x, y, th = truth["true_pose"]  # privileged: ground truth by design
            fx, fy, fth = self._frame
            c, s = np.cos(th), np.sin(th)
            o = np.concatenate(
                [
                    o,
                    np.array(
                        [x + c * fx - s * fy, y + s * fx + c * fy, np.cos(th + fth), np.sin(th + fth)], np.float32
                    ),
                ]
            )
        x = goal_obs_from_vector(o, self.scale) if self.obs_mode == "goal" else scale_vector(o, self.scale)
        action, _ = self.model.predict(x, deterministic=self.deterministic)
        return action

    def observe(
        self, obs: Any, reward: float, terminated: bool, info: Dict[str, Any], truth: Optional[Dict[str, Any]] = None
    ) -> None:
        pass


def load_agent(path: str, env=None) -> SB3Agent:
    """A policy from a training directory (``pmet eval --agent sb3:PATH``); with ``env`` (or an
    :class:`~pmet.agents.AgentContext`), checks that it has the continuous actions the model
    needs."""
    model, meta = load_model(path)
    if env is not None:
        mode = getattr(env, "action_mode", None) or env.unwrapped.action_mode
        if mode != meta.get("action_mode", "continuous"):
            raise InvalidArgumentError(
                f"the model at {path!r} needs action_mode='continuous', the env has action_mode={mode!r}"
            )
    agent = SB3Agent(model, meta.get("obs_mode", "vector"), privileged=bool(meta.get("privileged", False)))
    agent.trained_trial_seeds = model_trial_seeds(meta)
    return agent


def _model_meta(path: str) -> Dict[str, Any]:
    _, m = _paths(path)
    if not os.path.exists(m):
        return {}
    try:
        with open(m) as f:
            return json.load(f)
    except (OSError, ValueError) as e:
        raise InvalidArgumentError(f"invalid argument `agent` = 'sb3:{path}': cannot read {m}: {e}") from None


def sb3_factory(path: str):
    """The ``sb3:PATH`` agent factory ``(ctx) -> SB3Agent`` (the model is loaded once per path,
    on first use). It is privileged if the model was trained with ``privileged=True``, and
    declares the trial seeds its training envs started from (``trained_trial_seeds``). Needs
    the ``rl`` extra, and says how to install it where it is missing."""
    _sb3()
    meta = _model_meta(path)

    def make(ctx):
        return load_agent(path, ctx)

    if meta.get("privileged"):
        make.privileged = True
    make.trained_trial_seeds = model_trial_seeds(meta)
    return make


def model_trial_seeds(meta: Dict[str, Any]) -> frozenset:
    """The trial seeds a model of this metadata learned from: its ``trained_trial_seeds``, or
    for a model that did not record them, its training envs' first seeds
    (``train_env_seed`` + i) or a behaviour clone's dataset trials."""
    seeds = meta.get("trained_trial_seeds")
    if seeds is None and "train_env_seed" in meta:
        seeds = [int(meta["train_env_seed"]) + i for i in range(int(meta.get("num_envs", 1)))]
    if seeds is None:
        seeds = meta.get("dataset_trial_seeds")
    return frozenset(int(x) for x in seeds or ())


def sb3_agent(path: str, ctx) -> SB3Agent:
    """One trial's policy of the ``sb3:PATH`` agent (see :func:`sb3_factory`)."""
    return sb3_factory(path)(ctx)


# -- the whole comparison -------------------------------------------------------------------


@dataclass(frozen=True)
class LearnerRun:
    """One training run of :func:`benchmark_learners` and the budgets evaluated from it (its
    checkpoints and its end)."""

    name: str
    algo: str
    budgets: Tuple[int, ...]
    privileged: bool = False
    success_tolerance: Optional[float] = None

    @property
    def pushes(self) -> int:
        return max(self.budgets)


def default_runs(
    ppo_budgets: Sequence[int] = (50_000, 200_000, 1_000_000),
    her_algo: str = "tqc-her",
    her_budgets: Sequence[int] = (50_000, 100_000),
    her_tolerance: Optional[float] = 0.005,
    privileged_budgets: Sequence[int] = (200_000,),
) -> List[LearnerRun]:
    """The learner runs of the benchmark, each one run to its largest budget with checkpoints at
    the smaller ones: PPO, the HER learner with a looser training tolerance, and PPO with the
    privileged observation (an empty list: no such run)."""
    runs = []
    if ppo_budgets:
        runs.append(LearnerRun("ppo", "ppo", tuple(sorted(ppo_budgets))))
    if her_budgets:
        runs.append(
            LearnerRun(
                her_algo.replace("-", "_"), her_algo, tuple(sorted(her_budgets)), success_tolerance=her_tolerance
            )
        )
    if privileged_budgets:
        runs.append(LearnerRun("ppo_privileged", "ppo", tuple(sorted(privileged_budgets)), privileged=True))
    return runs


def _budget_label(n: int) -> str:
    return f"{n // 1_000_000}M" if n % 1_000_000 == 0 else f"{n // 1000}k" if n % 1000 == 0 else str(n)


def benchmark_learners(
    scenario: str = "peanut",
    runs: Optional[Sequence[LearnerRun]] = None,
    seed: int = 0,
    eval_seed: int = 0,
    trials: int = 10,
    iterations: int = 10,
    out: str = "results/learners",
    docs: Optional[str] = "docs",
    threads: int = 1,
    num_envs: int = 8,
    progress: bool = True,
    reuse_models: bool = False,
    seeds: Optional[Sequence[int]] = None,
) -> Dict[str, Any]:
    """Train each of ``runs`` (:func:`default_runs` by default) with each training seed of
    ``seeds`` (default: ``seed`` alone) on ``num_envs`` envs, evaluate random, the manipulation
    map and every budget of every run and seed on the same trial seeds (``eval_seed``) on the
    whole tolerance ladder, and compute the paired differences against the manipulation map;
    with several seeds, ``aggregates`` gives each run and budget's mean over the seeds, their
    spread (min, max, standard deviation) and the per-seed figures. Writes the models and evaluation files under ``out`` and,
    with ``docs``, ``learners_<scenario>.json``, ``learners_<scenario>.png`` (the ladder
    curves) and ``learners_training_<scenario>.png`` (success at 5 and 10 mm against training
    pushes) there. With ``reuse_models``, runs already trained under ``out`` with the same
    settings are evaluated again instead of retrained. Returns the summary document."""
    from pmet.evaluate import evaluate, ladder_difference, paired_difference, print_table

    runs = list(default_runs() if runs is None else runs)
    seeds = [int(seed)] if seeds is None else [int(x) for x in seeds]
    t_all = time.perf_counter()
    os.makedirs(out, exist_ok=True)
    metas, reused, agents, curves = {}, [], {"random": "random", "manipulation_map": "manipulation_map"}, {}
    groups: Dict[str, List[str]] = {}
    for run, seed in ((r, s) for r in runs for s in seeds):
        key = run.name if len(seeds) == 1 else f"{run.name}/seed{seed}"
        d = os.path.join(out, f"{run.name}-seed{seed}")
        m = os.path.join(d, "meta.json")
        old = json.load(open(m)) if reuse_models and os.path.exists(m) else None
        want = {
            "pushes_budget": run.pushes,
            "seed": seed,
            "scenario": scenario,
            "algo": run.algo,
            "privileged": run.privileged,
            "success_tolerance": run.success_tolerance,
            "num_envs": num_envs,
            "checkpoints": sorted(b for b in run.budgets if b < run.pushes),
            "failure_penalty": True,  # a model trained when failures passed as truncations is not reused
        }
        if old and all(old.get(k) == v for k, v in want.items()):
            metas[key] = old
            reused.append(key)
            print(f"reusing the {key} model in {d} (trained in {old['wall_time_s']} s)", file=sys.stderr)
        else:
            metas[key] = train(
                run.algo,
                scenario,
                run.pushes,
                seed,
                d,
                threads,
                num_envs,
                run.privileged,
                run.success_tolerance,
                checkpoints=want["checkpoints"],
            )
        curves[key] = os.path.join(d, "curve.csv")
        for b in run.budgets:
            model = "model.zip" if b == run.pushes else f"model-{b}.zip"
            name = f"{run.name}@{_budget_label(b)}"
            agents[name if len(seeds) == 1 else f"{name}/seed{seed}"] = f"sb3:{os.path.join(d, model)}"
            groups.setdefault(name, []).append(name if len(seeds) == 1 else f"{name}/seed{seed}")
    evals, eval_wall = {}, {}
    for name, spec in agents.items():
        safe = name.replace("@", "-").replace("/", "-")
        path = os.path.join(out, f"eval-{safe}-{scenario}-{trials}x{iterations}-seed{eval_seed}.json")
        r = evaluate(spec, scenario, trials, iterations, eval_seed, output=path, progress=progress)
        print_table(r)
        evals[name], eval_wall[name] = r, round(r["wall_time"], 1)
    ref = evals["manipulation_map"]
    diffs = {
        name: {
            "pushes": paired_difference(evals[name], ref, eval_seed),
            "ladder": ladder_difference(evals[name], ref, eval_seed),
        }
        for name in agents
        if name != "manipulation_map"
    }
    total = time.perf_counter() - t_all
    keys = (
        "algo",
        "pushes_budget",
        "pushes_done",
        "checkpoints",
        "episodes",
        "num_envs",
        "train_env_seed",
        "obs_mode",
        "reward_mode",
        "privileged",
        "success_tolerance",
        "hyperparameters",
        "last100_mean_pushes",
        "last100_success_rate",
        "wall_time_s",
        "pushes_per_s",
    )
    doc = {
        "scenario": scenario,
        "train_seed": seeds[0],
        "train_seeds": seeds,
        "eval_seed": eval_seed,
        "trials": trials,
        "iterations": iterations,
        "eval_trial_seeds": [r["seed"] for r in ref["runs"]],
        "training": {k: {x: m.get(x) for x in keys} for k, m in metas.items()},
        "results": {
            k: {"agent": agents[k], "privileged": bool(r.get("privileged")), "summary": r["summary"]}
            for k, r in evals.items()
        },
        "paired_difference_vs_manipulation_map": diffs,
        "aggregates": {g: seed_aggregate({m: evals[m] for m in members}) for g, members in groups.items()}
        if len(seeds) > 1
        else {},
        "wall_time_s": {
            **{f"train_{k}": m["wall_time_s"] for k, m in metas.items()},
            **{f"eval_{k}": v for k, v in eval_wall.items()},
            "total": round(total, 1),
            "total_with_training": round(total + sum(metas[k]["wall_time_s"] for k in reused), 1),
        },
        "reused_models": reused,
        "versions": next(iter(metas.values()))["versions"] if metas else None,
        "machine": next(iter(metas.values()))["machine"] if metas else None,
        "torch_threads": threads,
    }
    print(markdown_table(doc))
    if doc["aggregates"]:
        print(seeds_table(doc))
    if docs:
        os.makedirs(docs, exist_ok=True)
        with open(os.path.join(docs, f"learners_{scenario}.json"), "w") as f:
            json.dump(doc, f, indent=1)
            f.write("\n")
        from pmet.plots import ladder_curves, training_curves

        ladder_curves(
            {k: v["summary"] for k, v in doc["results"].items()},
            os.path.join(docs, f"learners_{scenario}.png"),
            title=f"{scenario}: {trials} trials × {iterations} iterations, eval seed {eval_seed}",
        )
        training_curves(curves, os.path.join(docs, f"learners_training_{scenario}.png"))
        print(
            f"wrote {docs}/learners_{scenario}.json, learners_{scenario}.png and learners_training_{scenario}.png "
            f"(total wall time {total:.0f} s)"
        )
    return doc


def seed_aggregate(evals: Dict[str, Dict[str, Any]]) -> Dict[str, Any]:
    """The figures of one run and budget over its training seeds (``evals``: label → results
    document, one per seed): pushes to goal, pushes to 5 mm and each rung's success rate, each
    as the mean over the seeds, their min, max and standard deviation (ddof 1), and the
    per-seed values."""
    from pmet.evaluate import LADDER_MM

    def stat(values: List[float]) -> Dict[str, Any]:
        a = np.asarray(values, float)
        return {
            "mean": round(float(a.mean()), 4),
            "min": round(float(a.min()), 4),
            "max": round(float(a.max()), 4),
            "sd": round(float(a.std(ddof=1)), 4) if len(a) > 1 else 0.0,
            "per_seed": [round(float(v), 4) for v in a],
        }

    rungs = lambda doc: {x["tolerance_mm"]: x for x in doc["summary"]["ladder"]["rungs"]}  # noqa: E731
    docs = list(evals.values())
    return {
        "members": list(evals),
        "privileged": any(bool(d.get("privileged")) for d in docs),
        "pushes_to_goal": stat([d["summary"]["pushes_to_goal"] for d in docs]),
        "pushes_to_5mm": stat([rungs(d)[5]["pushes_to_reach"] for d in docs]),
        "success_rate": {str(t): stat([rungs(d)[t]["success_rate"] for d in docs]) for t in LADDER_MM},
        "ended_by_failure": stat(
            [
                d["summary"]["ladder"]["outcomes"]["failure"] / max(1, sum(d["summary"]["ladder"]["outcomes"].values()))
                for d in docs
            ]
        ),
    }


def seeds_table(doc: Dict[str, Any]) -> str:
    """The Markdown table of a several-seed :func:`benchmark_learners` document: per run and
    budget, the mean over the training seeds and their range (min–max) of pushes to goal, each
    rung's success rate and pushes to 5 mm, and the per-seed pushes to goal; privileged runs
    apart, below the others."""
    from pmet.evaluate import LADDER_MM

    lines = [
        "| agent (seeds) | pushes to goal, mean (min–max) | "
        + " | ".join(f"≤ {t} mm" for t in LADDER_MM)
        + " | pushes to 5 mm | ended by failure | per seed: pushes to goal |",
        "|---" * (5 + len(LADDER_MM)) + "|",
    ]
    apart = False
    for name, a in sorted(doc.get("aggregates", {}).items(), key=lambda kv: bool(kv[1].get("privileged"))):
        if a.get("privileged") and not apart:
            lines.append("| *privileged: given the ground truth* |" + " |" * (4 + len(LADDER_MM)))
            apart = True
        g = a["pushes_to_goal"]
        cells = [
            f"{a['success_rate'][str(t)]['mean']:.0%} ({a['success_rate'][str(t)]['min']:.0%}–"
            f"{a['success_rate'][str(t)]['max']:.0%})"
            for t in LADDER_MM
        ]
        p5, f = a["pushes_to_5mm"], a["ended_by_failure"]
        lines.append(
            f"| {name} ({len(a['members'])}) | {g['mean']:.1f} ({g['min']:.1f}–{g['max']:.1f}) | "
            + " | ".join(cells)
            + f" | {p5['mean']:.1f} ({p5['min']:.1f}–{p5['max']:.1f}) | {f['mean']:.0%} | "
            + ", ".join(f"{v:.1f}" for v in g["per_seed"])
            + " |"
        )
    return "\n".join(lines)


def markdown_table(doc: Dict[str, Any]) -> str:
    """The docs' table from a :func:`benchmark_learners` document: per agent, the mean pushes
    to goal (1 mm; a miss counts as the budget) with its 95% CI, each rung's success rate with
    its CI, the pushes to 5 mm (counted the same way), the median smallest and final errors,
    and the share of iterations ended by failure. Privileged agents (given the ground truth)
    are ranked apart, below the others."""
    from pmet.evaluate import LADDER_MM

    head = (
        "| agent | pushes to goal (95% CI) | "
        + " | ".join(f"≤ {t} mm" for t in LADDER_MM)
        + " | pushes to 5 mm | error, mm: smallest / final (median) | ended by failure |"
    )
    lines = [head, "|---" * (5 + len(LADDER_MM)) + "|"]
    results = sorted(doc["results"].items(), key=lambda kv: bool(kv[1].get("privileged")))
    apart = False
    for name, r in results:
        if r.get("privileged") and not apart:
            lines.append("| *privileged: given the ground truth* |" + " |" * (4 + len(LADDER_MM)))
            apart = True
        s = r["summary"]
        lad = s["ladder"]
        rungs = {x["tolerance_mm"]: x for x in lad["rungs"]}
        cells = [
            f"{rungs[t]['success_rate']:.0%} ({rungs[t]['ci95'][0]:.0%}–{rungs[t]['ci95'][1]:.0%})" for t in LADDER_MM
        ]
        fails = lad["outcomes"]["failure"] / max(1, sum(lad["outcomes"].values()))
        lo, hi = s["pushes_to_goal_ci95"]
        lines.append(
            f"| {name} | {s['pushes_to_goal']:.1f} ({lo:.1f}–{hi:.1f}) | "
            + " | ".join(cells)
            + f" | {rungs[5]['pushes_to_reach']:.1f} "
            f"| {lad['min_error_mm']['median']:.1f} / {lad['final_error_mm']['median']:.1f} | {fails:.0%} |"
        )
    return "\n".join(lines)
