"""Well-known learners on ``PMETPush-v0``, benchmarked against the manipulation map.

Needs the ``rl`` extra (``pip install "pmet[rl]"``: Stable-Baselines3 and torch); everything
here imports them lazily, so ``import pmet`` and the default tests never need torch.

- :func:`train_ppo`: PPO on the continuous action mode (``obs_mode="vector"``, dense reward).
- :func:`train_sac_her`: SAC with hindsight experience replay on ``obs_mode="goal"``.
- :func:`load_agent` / ``pmet eval --agent sb3:DIR``: a trained model as a :class:`~pmet.agents.Policy`
  for :func:`pmet.evaluation.evaluate` (same protocol, same seeds, same JSON as the baseline).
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
*failure* (the object pushed out of the workspace, localization lost) terminates the episode
with the env's own −1 (reward version 2), which is below never arriving for a learner of any
discount, in every reward mode and in HER's relabelled rewards (``compute_reward`` reads it from
the info); training adds no price of its own. Success terminates.
(3) **The ground truth stays out of the learner's reach**: the infos SB3 stores and hands to
``compute_reward`` carry no ground-truth key (:data:`pmet.envs.GROUND_TRUTH_KEYS`); the
training envs log the truth to their own episode records (:class:`EpisodeTruth`), which the
learning curves (``curve.csv``: success, smallest error) read. A user's own training loop on
``gymnasium.make("PMETPush-v0")`` does see the truth in the info. Training trials are seeded
with ``1_000_000 + seed`` (env i of a vector env ``1_000_000 + seed + i``); a model declares
those trial seeds (``trained_trial_seeds``) and the evaluation refuses them.

**Hyperparameters** (:mod:`pmet.learn.algos`; ``pmet train --hyperparams KEY=VALUE``
overrides them):

- PPO: ``reward_mode="dense"`` (the env's success reward with its shaping at the env's default
  ``shaping_gamma`` of 1: the progress itself), in SB3's ``VecNormalize`` (running statistics of the
  observations and returns; the observation statistics are saved beside the model as
  ``obs_normalization.json`` and applied, frozen, at evaluation), rl-zoo's style for continuous
  control: 2 × 256 networks, 256 steps × 8 envs a rollout, batches of 256, 10 epochs, γ 0.99,
  λ 0.95, lr 3e-4, ``log_std_init=-1``; chosen on harness seeds 1001 and 1002
  (docs/learners.md).
- SAC+HER and TQC+HER: the goal env's own reward (+1 within the tolerance of the goal, else 0,
  from estimates; −1 for a failure), HER with ``n_sampled_goal=4`` and the ``future`` strategy
  (80 % relabelled goals), ``gamma=0.95``, ``tau=0.05``, ``learning_rate=1e-3``,
  ``batch_size=256``, ``learning_starts=1000`` (uniform random pushes first), ``train_freq=1``
  with one gradient step per push, ``ent_coef="auto"``, an MLP of 2 × 128 (ReLU), a replay
  buffer holding the whole budget.

**Reproducibility.** Everything is seeded: ``set_random_seed(seed)`` (Python, numpy, torch), the
algorithm's ``seed=``, the action space, and the env's first reset (``1_000_000 + seed``; later
trials draw their seeds from the env's seeded generator). On CPU with one torch thread the same
seed gives the same weights and the same evaluation, bit for bit, on the same machine and
versions (``tests/test_rl.py`` checks this at a tiny budget). Torch does not promise identical
floating-point results across versions, thread counts or CPUs (vectorised kernels differ), so
on another machine a rerun can diverge after the first differing rounding and give different
numbers of the same distribution; the evaluation of a given ``model.zip`` is deterministic
(``deterministic=True`` actions) and its results file byte-identical.

**Continuing a run** (:func:`train`'s ``init_from``: a training directory, or its
``model.zip``, of the same algorithm, continued for ``pushes`` more on envs of the new call's
settings: a curriculum stage, a new ``success_tolerance`` say). The model, its optimizers and a
HER learner's replay buffer carry on; the buffer's stored rewards are recomputed at the new
tolerance (:func:`relabel_buffer`; HER's relabelled ones are computed when sampled), its open
episodes closed, and the random generators and envs seeded as a first run's. The same stages
give the same weights as :func:`train_stages` in one process (tested). ``params`` then must be
left out: the hyperparameters are the model's.
"""

from __future__ import annotations

import csv
import json
import os
import platform
import sys
import time
from typing import Any, Dict, List, Optional, Sequence, Tuple

import gymnasium as gym
import numpy as np

from pmet import _core
from pmet._core import __version__ as pmet_version
from pmet.envs.args import REWARD_VERSION
from pmet.errors import InvalidArgumentError
from pmet.evaluation.provenance import command
from pmet.learn.algos import ALGOS, algo_class, her_buffer_class, make_model, require_sb3
from pmet.learn.envs import (
    FEATURES,
    GOAL_SCALE,
    ITERATIONS_PER_TRIAL,
    TRAIN_SEED_OFFSET,
    EpisodeTruth,
    make_train_env,
    obs_scale,
)
from pmet.learn.models import (
    load_normalization,
    load_replay_buffer,
    model_paths,
    model_trial_seeds,
    normalization_doc,
    set_normalization,
    write_meta,
    write_normalization,
)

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
                write_normalization(self.model.get_env(), os.path.join(out, f"model-{c}.zip"))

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


def library_versions() -> Dict[str, str]:
    import stable_baselines3
    import torch

    v = {
        "pmet": pmet_version,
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


def machine_info() -> Dict[str, Any]:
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


def make_venv(
    algo: str,
    scenario: str,
    num_envs: int = 1,
    privileged: bool = False,
    success_tolerance: Optional[float] = None,
    record: Optional[EpisodeTruth] = None,
    env_kwargs: Optional[Dict[str, Any]] = None,
    gamma: Optional[float] = None,
):
    """The training envs: one ``PMETPush-v0`` (``PMETPushAngles-v0`` with ``push_angles``) in
    SB3's ``DummyVecEnv`` (``num_envs=1``) or
    :class:`SB3VecEnv` (the native vector env, ``num_envs`` > 1); their ground truth goes to
    ``record`` (an :class:`EpisodeTruth` of ``num_envs``); the dense shaping's discount is the
    env's default (1), or ``env_kwargs["shaping_gamma"]``; ``gamma`` is the learner's, which
    ``VecNormalize`` discounts returns by (default: the learner's default γ). ``env_kwargs``:
    further env arguments (:data:`ENV_KWARGS`: ``num_tables``, ``shape_points``, ``history``, ``push_angles``,
    ``shaping_gamma``). A learner whose :data:`ALGOS` entry says ``normalize`` gets them in
    SB3's ``VecNormalize`` (running observation and return statistics)."""
    env_kwargs = check_env_kwargs(env_kwargs)
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    a = ALGOS[algo]
    gamma = _gamma(algo, None, None) if gamma is None else gamma
    record = record if record is not None else EpisodeTruth(num_envs)
    env_kwargs = dict(env_kwargs)
    shaping = env_kwargs.pop("shaping_gamma", None) if a["reward_mode"] == "dense" else None
    if num_envs == 1:
        venv = DummyVecEnv(
            [
                lambda: Monitor(
                    make_train_env(
                        scenario,
                        a["obs_mode"],
                        a["reward_mode"],
                        privileged=privileged,
                        success_tolerance=success_tolerance,
                        record=record,
                        shaping_gamma=shaping,
                        **env_kwargs,
                    )
                )
            ]
        )
    else:
        from pmet.learn.vecenv import SB3VecEnv  # imports SB3

        venv = SB3VecEnv(
            num_envs,
            scenario,
            a["obs_mode"],
            a["reward_mode"],
            privileged,
            success_tolerance,
            record=record,
            shaping_gamma=shaping,
            **env_kwargs,
        )
    if a.get("features"):
        venv = FeatureObs(venv)
    if a.get("normalize"):
        venv = VecNormalize(venv, norm_obs=True, norm_reward=True, gamma=float(gamma), clip_obs=10.0)
    return venv


def FeatureObs(venv):
    """``venv`` whose vector observations carry :func:`pmet.learn.envs.relative_features`."""
    import gymnasium as gym
    from stable_baselines3.common.vec_env import VecEnvWrapper

    from pmet.learn.envs import FEATURES, relative_features

    class _FeatureObs(VecEnvWrapper):
        def __init__(self, v):
            box = v.observation_space
            big = np.full(FEATURES, np.inf, np.float32)
            space = gym.spaces.Box(np.concatenate([box.low, -big]), np.concatenate([box.high, big]), dtype=np.float32)
            super().__init__(v, observation_space=space)

        def reset(self):
            return relative_features(self.venv.reset())

        def step_wait(self):
            obs, rewards, dones, infos = self.venv.step_wait()
            for info in infos:
                if "terminal_observation" in info:
                    info["terminal_observation"] = relative_features(info["terminal_observation"])
            return relative_features(obs), rewards, dones, infos

    return _FeatureObs(venv)


ENV_KWARGS = ("num_tables", "shape_points", "history", "push_angles", "shaping_gamma")
"""The env arguments a training run may add to :func:`pmet.learn.envs.training_task`'s:
``num_tables`` (a suite split's first tables only), ``shape_points`` (the model's outline
in the observation, which :class:`~pmet.learn.models.SB3Agent` rebuilds at evaluation from
``info["model"]``), ``history`` (the trial's last pushes, which it rebuilds from its own
actions and observations) and ``push_angles`` (the angled action of ``PMETPushAngles-v0``,
which a model trained with it needs at evaluation: ``pmet eval --push-angles``). Every other
env argument is the protocol's."""


def check_env_kwargs(env_kwargs: Optional[Dict[str, Any]]) -> Dict[str, Any]:
    """``env_kwargs`` as a dict, or :class:`~pmet.errors.InvalidArgumentError` naming a key
    that is not one of :data:`ENV_KWARGS` (the env checks the values)."""
    env_kwargs = dict(env_kwargs or {})
    bad = sorted(set(env_kwargs) - set(ENV_KWARGS))
    if bad:
        raise InvalidArgumentError(
            f"invalid argument `env_kwargs` = {env_kwargs!r}: {bad[0]!r} is not one of {list(ENV_KWARGS)}"
        )
    if not isinstance(env_kwargs.get("push_angles", False), (bool, np.bool_)):
        raise InvalidArgumentError(
            f"invalid argument `env_kwargs['push_angles']` = {env_kwargs['push_angles']!r}: must be True or False"
        )
    return env_kwargs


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
    recomputes the relabelled ones when it samples; these are the others).

    Args:
        model: a HER model (SAC or TQC with :class:`~pmet.learn.her.PenaltyHerReplayBuffer`).
        venv: the ``VecEnv`` whose ``compute_reward`` prices the transitions.

    Returns:
        The number of transitions recomputed.
    """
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


def _gamma(algo: str, params: Optional[Dict[str, Any]], init_from: Optional[str]) -> float:
    """The learner's discount: a continued run's own (its ``meta.json``), else the algorithm's
    default or ``params``'."""
    if init_from is not None:
        _, m = model_paths(init_from)
        if os.path.exists(m):
            with open(m) as f:
                hp = json.load(f).get("hyperparameters", {})
            if "gamma" in hp:
                return float(hp["gamma"])
    return float({**ALGOS[algo]["params"], **(params or {})}["gamma"])


SPACE_KWARGS = ("shape_points", "history", "push_angles")
"""The :data:`ENV_KWARGS` that shape the observation or the action: a continued run keeps them."""


def _check_same_spaces(init_from: str, meta: Dict[str, Any], want: Dict[str, Any]) -> None:
    """Refuse to continue a model whose observation or action settings (:data:`SPACE_KWARGS`)
    differ from the new run's ``want`` (its env kwargs), naming the first that differs and both
    values."""
    if not meta:
        return
    had = meta.get("env_kwargs", {})
    for k in SPACE_KWARGS:
        a, b = had.get(k, False if k == "push_angles" else 0), want.get(k, False if k == "push_angles" else 0)
        if a != b:
            flag = "--" + k.replace("_", "-")
            raise InvalidArgumentError(
                f"invalid argument `init_from` = {init_from!r}: the model was trained with {k}={a!r}, this run has "
                f"{k}={b!r}; a continued run keeps the model's observation and action ({flag})"
            )


def _load_for_continuing(
    algo: str, init_from: str, venv, params: Optional[Dict[str, Any]], env_kwargs: Optional[Dict[str, Any]] = None
):
    """The model at ``init_from`` (a training directory of ``algo``) on ``venv`` (made with
    ``env_kwargs``, which must shape the spaces as the model's did), with its replay buffer for
    the HER learners."""
    z, m = model_paths(init_from)
    meta = json.load(open(m)) if os.path.exists(m) else {}
    if meta.get("algo", algo) != algo:
        raise InvalidArgumentError(
            f"invalid argument `init_from` = {init_from!r}: a {meta.get('algo')} model, not {algo}"
        )
    _check_same_spaces(init_from, meta, env_kwargs or {})
    custom: Dict[str, Any] = {}
    if algo != "ppo":
        custom["replay_buffer_class"] = her_buffer_class()
    load_normalization(venv, z)  # a learner trained with VecNormalize continues from its statistics
    cls = demo_class() if meta.get("demonstrations") else algo_class(algo)
    model = cls.load(z, env=venv, device="cpu", custom_objects=custom)
    if meta.get("demonstrations"):
        _reattach_demonstrations(model, init_from, os.path.dirname(z))
    if algo != "ppo":
        rb = os.path.join(os.path.dirname(z), "replay_buffer.pkl")
        if not os.path.exists(rb):
            raise InvalidArgumentError(
                f"invalid argument `init_from` = {init_from!r}: no replay_buffer.pkl beside {z} (a HER learner "
                "continues from the run's directory, which pmet train writes it to)"
            )
        load_replay_buffer(model, rb, truncate_last_traj=False)  # _start_stage closes its episodes
    return model, meta


DEMOS_FILE = "demonstrations.npz"
"""The demonstrations of a run that learns from them, in its directory, which a continued run
reads back (:func:`pmet.learn.demos.save_demonstrations`)."""


def demo_class():
    """:class:`pmet.learn.tqcfd.DemoTQC` (imported on first use: it imports sb3-contrib)."""
    from pmet.learn.tqcfd import DemoTQC

    return DemoTQC


def _reattach_demonstrations(model, init_from: str, run_dir: str) -> None:
    """Give a loaded :class:`~pmet.learn.tqcfd.DemoTQC` its run's demonstrations again."""
    from pmet.learn.tqcfd import load_demonstrations

    path = os.path.join(run_dir, DEMOS_FILE)
    if not os.path.exists(path):
        raise InvalidArgumentError(
            f"invalid argument `init_from` = {init_from!r}: the run learnt from demonstrations, and there is "
            f"no {DEMOS_FILE} beside its model to continue with"
        )
    model.set_demonstrations(*load_demonstrations(path))


def _check_demonstrations(algo: str, demos, env_kwargs: Dict[str, Any]) -> Dict[str, Any]:
    """Refuse ``demos`` (:class:`~pmet.learn.demos.Demonstrations`) that do not fit the run,
    naming what differs; returns the hyperparameters they add (the cloning's)."""
    if algo != "tqc-her":
        raise InvalidArgumentError(f"invalid argument `demos`: learning from demonstrations is for tqc-her, not {algo}")
    want = (int(env_kwargs.get("shape_points", 0)), 0, False)
    got = (int(demos.record["shape_points"]), env_kwargs.get("history", 0), env_kwargs.get("push_angles", False))
    if want != got:
        raise InvalidArgumentError(
            f"invalid argument `demos`: they have {demos.record['shape_points']} outline points, no history and two "
            f"action components; the run has shape_points={want[0]}, history={got[1]!r}, push_angles={got[2]!r}"
        )
    return {"bc_weight": float(demos.record["bc_weight"]), "q_filter": bool(demos.record["q_filter"])}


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
    ) - (FEATURES if a.get("features") else 0)  # the env's own observation, before the features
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
        "reward_version": REWARD_VERSION,
        "shaping_gamma": (
            float(run.get("env_kwargs", {}).get("shaping_gamma", _core.DEFAULT_SHAPING_GAMMA))
            if a["reward_mode"] == "dense"
            else None
        ),
        "normalize": bool(a.get("normalize", False)),
        "features": bool(a.get("features", False)),
        "failure_penalty": True,
        "trained_trial_seeds": [train_seed + i for i in range(int(num_envs))],
        "obs_scale": obs_scale(
            n,
            privileged,
            int(run.get("env_kwargs", {}).get("history", 0)),
            bool(run.get("env_kwargs", {}).get("push_angles", False)),
        ).tolist(),
        "goal_scale": GOAL_SCALE.tolist(),
        "hyperparameters": json.loads(json.dumps(hp, default=str)),
        **{k: run[k] for k in ("env_kwargs",) if k in run},
    }


def _write_run(out: str, model, rows: List[Dict[str, Any]], meta: Dict[str, Any], wall: float, threads: int):
    """``model.zip`` (and a HER learner's ``replay_buffer.pkl``, to continue from), ``curve.csv``
    and ``meta.json`` of a run, with the wall-clock fields; returns the metadata."""
    model.save(os.path.join(out, "model.zip"))
    write_normalization(model.get_env(), os.path.join(out, "model.zip"))
    if meta["algo"] != "ppo":
        model.save_replay_buffer(os.path.join(out, "replay_buffer.pkl"))
    if hasattr(model, "save_demonstrations"):
        model.save_demonstrations(os.path.join(out, DEMOS_FILE))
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
        "versions": library_versions(),
        "machine": machine_info(),
        "command": command(),
    }
    write_meta(out, meta)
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
    demo = run.get("demonstrations")
    if demo:  # their pushes are the budget's too, their trials the model's
        meta["demonstrations"] = {k: v for k, v in demo.items() if k != "trial_seeds"}
        meta["pushes_with_demonstrations"] = meta["pushes_done"] + int(demo["pushes"])
        meta["trained_trial_seeds"] = sorted(set(meta["trained_trial_seeds"]) | set(demo["trial_seeds"]))
    return _write_run(out, model, rows, meta, wall, threads)


def _run_settings(algo, scenario, pushes, seed, num_envs, privileged, success_tolerance) -> Dict[str, Any]:
    """The settings of one training run (or stage), as its metadata records them."""
    return dict(
        algo=algo,
        scenario=scenario,
        pushes=pushes,
        seed=seed,
        num_envs=num_envs,
        privileged=privileged,
        success_tolerance=success_tolerance,
    )


def _model_for_run(algo, venv, seed, pushes, params, init_from, success_tolerance, env_kwargs=None):
    """The model a :func:`train` call learns on ``venv``: a new one (the envs seeded for the
    first reset of ``learn``), or the one of ``init_from`` continued (the envs and generators
    seeded as a first run's, the buffer relabelled if the tolerance changed). Returns the
    model, its hyperparameters and the metadata of the run continued (empty for a new one)."""
    if init_from is None:
        model, hp = make_model(algo, venv, seed, pushes, params)
        venv.seed(TRAIN_SEED_OFFSET + int(seed))  # the first reset of learn(); later trials draw from the envs
        return model, hp, {}
    model, prev = _load_for_continuing(algo, init_from, venv, params, env_kwargs)
    earlier = prev.get("stages", [])
    last = earlier[-1]["success_tolerance"] if earlier else prev.get("success_tolerance")
    _start_stage(model, venv, algo, seed, relabel=last != success_tolerance)
    return model, prev.get("hyperparameters", {}), prev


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
    env_kwargs: Optional[Dict[str, Any]] = None,
) -> Dict[str, Any]:
    """Train a learner on the env's own reward (no price of its own; a dense learner's shaping
    uses its ``gamma``) and write ``model.zip``, ``curve.csv``, ``meta.json`` (a HER learner also
    ``replay_buffer.pkl``) to ``out``.

    Args:
        algo: a key of :data:`ALGOS`.
        scenario: the scenario, as ``PMETPush-v0`` takes it.
        pushes: the budget, env steps.
        seed: the training seed (the model's; the envs' from ``TRAIN_SEED_OFFSET + seed`` on).
        out: the run's directory.
        threads: torch's threads.
        num_envs: 1: the env in SB3's ``DummyVecEnv``; more: :class:`SB3VecEnv`, stepped in Rust.
        privileged: the observation has the true pose of C.
        success_tolerance: m; None: the scenario's.
        checkpoints: budgets c to save ``model-<c>.zip`` at (schedules are constant).
        report_every: print progress to stderr every this many pushes.
        params: hyperparameters over :data:`ALGOS`'; not with ``init_from`` (the model's stay).
        init_from: a run of ``algo`` to continue for ``pushes`` more (the module's "Continuing a run").
        env_kwargs: env arguments beyond the protocol's (:data:`ENV_KWARGS`), in ``meta.json``.

    Returns:
        The run's metadata (``meta.json``); a bad argument raises InvalidArgumentError naming it.
    """
    require_sb3()
    import torch
    from stable_baselines3.common.utils import set_random_seed

    _check_train_args(algo, pushes, seed, num_envs, threads, checkpoints)
    env_kwargs = check_env_kwargs(env_kwargs)
    if init_from is not None and (checkpoints or params):
        raise InvalidArgumentError(
            f"invalid arguments `init_from` = {init_from!r} with `checkpoints` = {list(checkpoints)} or `params` = "
            f"{params!r}: a continued run keeps the model's hyperparameters and saves its end only"
        )
    torch.set_num_threads(threads)
    set_random_seed(seed)
    os.makedirs(out, exist_ok=True)
    record = EpisodeTruth(num_envs)
    gamma = _gamma(algo, params, init_from)
    venv = make_venv(algo, scenario, num_envs, privileged, success_tolerance, record, env_kwargs, gamma)
    model, hp, prev = _model_for_run(algo, venv, seed, pushes, params, init_from, success_tolerance, env_kwargs)
    print(
        f"training {algo} on {scenario} for {pushes} pushes on {num_envs} env(s), seed {seed}"
        + (f", continuing {init_from} from {model.num_timesteps} pushes" if init_from else ""),
        file=sys.stderr,
        flush=True,
    )
    run = _run_settings(algo, scenario, pushes, seed, num_envs, privileged, success_tolerance)
    if env_kwargs:
        run.update(env_kwargs=env_kwargs)
    if prev.get("demonstrations"):  # their trials are in the continued run's seeds already
        run.update(demonstrations={**prev["demonstrations"], "trial_seeds": []})
    earlier, seen = prev.get("stages", []), model_trial_seeds(prev) if prev else frozenset()
    meta = _learn_and_write(
        model, venv, record, hp, run, out, threads, report_every, checkpoints, init_from, earlier, seen
    )
    venv.close()
    print(
        f"trained {algo}: {model.num_timesteps} pushes, {meta['episodes']} episodes in {meta['wall_time_s']:.0f} s; "
        f"wrote {out}/model.zip, curve.csv, meta.json",
        file=sys.stderr,
        flush=True,
    )
    return meta


def _check_stages(algo: str, stages, seed: int, num_envs: int, threads: int) -> int:
    """Refuse a bad curriculum, naming what is wrong; returns its pushes in all."""
    if not stages:
        raise InvalidArgumentError("invalid argument `stages`: at least one (tolerance, pushes)")
    for tol, p in stages:
        _check_train_args(algo, p, seed, num_envs, threads, ())
        if tol is not None and not (np.isfinite(tol) and tol > 0):
            raise InvalidArgumentError(f"invalid argument `stages`: tolerance {tol!r} must be a positive number of m")
    return sum(int(p) for _, p in stages)


def _first_stage_model(algo: str, venv, seed: int, total: int, params: Dict[str, Any], demos):
    """The new model of a curriculum's first stage (a :class:`~pmet.learn.tqcfd.DemoTQC` holding
    ``demos`` if any), the envs seeded for ``learn``'s first reset; returns it and its
    hyperparameters."""
    model, hp = make_model(algo, venv, seed, total, params, None if demos is None else demo_class())
    if demos is not None:
        model.set_demonstrations(demos.obs, demos.actions)
    venv.seed(TRAIN_SEED_OFFSET + int(seed))
    return model, hp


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
    env_kwargs: Optional[Dict[str, Any]] = None,
    demos=None,
) -> List[Dict[str, Any]]:
    """A curriculum in one process: one model trained through the stages in order (a HER
    learner's buffer holding every stage's pushes), each stage's end written to
    ``out/stage-<k>`` as :func:`train` writes a run, so that each can be evaluated and
    continued. Stage k starts as a continued :func:`train` (``init_from``) does, so the two give
    the same weights.

    Args:
        algo: a key of :data:`ALGOS`.
        stages: (success tolerance m, or None for the scenario's; pushes) per stage.
        scenario, seed, threads, num_envs, report_every, params, env_kwargs: as :func:`train`
            takes them (every stage has the same env arguments).
        out: the directory of the ``stage-<k>`` runs.
        demos: a teacher's :class:`~pmet.learn.demos.Demonstrations` to clone while learning
            (``tqc-her`` only, as :class:`~pmet.learn.tqcfd.DemoTQC`; their pushes and trials
            are recorded as the run's); None (default) for none.

    Returns:
        The stages' metadata, in order.

    Raises:
        InvalidArgumentError: a bad argument, naming it.
    """
    require_sb3()
    import torch
    from stable_baselines3.common.utils import set_random_seed

    total = _check_stages(algo, stages, seed, num_envs, threads)
    env_kwargs = check_env_kwargs(env_kwargs)
    torch.set_num_threads(threads)
    params = dict(params or {})
    if algo != "ppo":
        params.setdefault("buffer_size", max(total, 1000))  # the whole curriculum's pushes
    if demos is not None:
        params.update(_check_demonstrations(algo, demos, env_kwargs))
    model, hp, metas = None, None, []
    for k, (tol, pushes) in enumerate(stages):
        out_k = os.path.join(out, f"stage-{k + 1}")
        os.makedirs(out_k, exist_ok=True)
        record = EpisodeTruth(num_envs)
        if model is None:
            set_random_seed(seed)
        venv = make_venv(algo, scenario, num_envs, False, tol, record, env_kwargs, gamma=_gamma(algo, params, None))
        if model is None:
            model, hp = _first_stage_model(algo, venv, seed, total, params, demos)
        else:
            stats = normalization_doc(model.get_env())  # PPO's running statistics carry on
            set_normalization(venv, stats)
            model.set_env(venv)
            _start_stage(model, venv, algo, seed, relabel=stages[k - 1][0] != tol)
        print(f"stage {k + 1}: {algo}, tolerance {tol} m, {pushes} pushes", file=sys.stderr, flush=True)
        run = _run_settings(algo, scenario, pushes, seed, num_envs, False, tol)
        if env_kwargs:
            run.update(env_kwargs=env_kwargs)
        if demos is not None:
            run.update(demonstrations=demos.record)
        init_from = None if k == 0 else os.path.join(out, f"stage-{k}")
        earlier = metas[-1]["stages"] if metas else []
        metas.append(
            _learn_and_write(model, venv, record, hp, run, out_k, threads, report_every, (), init_from, earlier)
        )
        venv.close()
    return metas


def _trainer(algo: str, default_pushes: int, default_out: str, what: str, params_name: str):
    """:func:`train` for one ``algo``, its budget and output directory defaulted."""

    def run(
        scenario: str = "peanut",
        pushes: int = default_pushes,
        seed: int = 0,
        out: str = default_out,
        threads: int = 1,
        report_every: int = 10_000,
        num_envs: int = 1,
        **params: Any,
    ) -> Dict[str, Any]:
        return train(algo, scenario, pushes, seed, out, threads, num_envs, report_every=report_every, params=params)

    run.__doc__ = f"""Train {what}; see :func:`train`.

    Args:
        scenario, pushes, seed, out, threads, report_every, num_envs: as :func:`train` takes them
            (``pushes`` default {default_pushes:_}, ``out`` default ``{default_out}``).
        **params: hyperparameters that override :data:`{params_name}`.

    Returns:
        The run's metadata (what ``meta.json`` holds).
    """
    return run


train_ppo = _trainer(
    "ppo", 50_000, "results/ppo", "PPO (continuous actions, vector observation, dense reward)", "PPO_PARAMS"
)
train_sac_her = _trainer(
    "sac-her", 25_000, "results/sac_her", "SAC + HER (goal observation, the goal env's +1/0 reward)", "SAC_HER_PARAMS"
)
