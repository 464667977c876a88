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

**Training wrappers.** (1) A trial is cut after 10 iterations (``options={"new_trial": True}``),
as in the evaluation protocol, so training sees fresh tables, acquisitions and start poses.
(2) A *failure* (the object pushed out of the workspace, localization lost) is passed to the
learner as a *truncation*, not a termination: with −1 per push, ending the episode early by
pushing the object off the table would otherwise be the best thing a learner can find (it
ends the stream of −1s); as a truncation the value is bootstrapped, so failing earns nothing.
Success terminates, as in the env. Training trials are seeded with ``1_000_000 + seed``, far
from the evaluation's trial seeds (``seed × 10007 + t``), so no evaluated table was seen in
training.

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
from typing import Any, Dict, List, Optional

import gymnasium as gym
import numpy as np

import pmet
from pmet.agents import SB3Policy
from pmet.errors import InvalidArgumentError

__all__ = ["OBS_SCALE", "GOAL_SCALE", "PPO_PARAMS", "SAC_HER_PARAMS", "train_ppo", "train_sac_her", "load_agent",
           "sb3_agent", "benchmark_learners", "make_train_env"]

OBS_SCALE = np.array([20, 20, 1, 1, 20, 20, 1, 1, 100, 100, 1, 100], np.float32)
"""Fixed factors applied to the 12 vector observations before the network."""
GOAL_SCALE = np.array([20, 20, 1, 1], np.float32)
"""Fixed factors applied to ``achieved_goal`` / ``desired_goal`` ([x, y, cos θ, sin θ] of M)."""
TRAIN_SEED_OFFSET = 1_000_000
ITERATIONS_PER_TRIAL = 10

PPO_PARAMS: Dict[str, Any] = dict(n_steps=512, batch_size=64, n_epochs=10, gamma=0.98, gae_lambda=0.95,
                                  learning_rate=3e-4, clip_range=0.2, ent_coef=0.0,
                                  policy_kwargs=dict(net_arch=[64, 64], log_std_init=-0.5))
SAC_HER_PARAMS: Dict[str, Any] = dict(gamma=0.95, tau=0.05, learning_rate=1e-3, batch_size=256, learning_starts=1000,
                                      train_freq=1, gradient_steps=1, ent_coef="auto",
                                      policy_kwargs=dict(net_arch=[128, 128]),
                                      replay_buffer_kwargs=dict(n_sampled_goal=4, goal_selection_strategy="future"))


def _sb3():
    try:
        import stable_baselines3
        import torch  # noqa: F401
    except ImportError as e:  # pragma: no cover - exercised only without the extra
        raise ImportError(f"pmet.rl needs Stable-Baselines3 and torch ({e}); install them with "
                          "pip install \"pmet[rl]\"") from e
    return stable_baselines3


# -- observation scaling and training wrappers ---------------------------------------------

def scale_vector(o: np.ndarray) -> np.ndarray:
    return (np.asarray(o, np.float32) * OBS_SCALE).astype(np.float32)


def goal_obs_from_vector(o: np.ndarray) -> Dict[str, np.ndarray]:
    """The scaled goal-mode observation from a (raw) vector observation."""
    o = np.asarray(o, np.float32)
    return {"observation": scale_vector(o), "achieved_goal": o[0:4] * GOAL_SCALE, "desired_goal": o[4:8] * GOAL_SCALE}


class ScaledObs(gym.ObservationWrapper):
    """Multiplies observations by :data:`OBS_SCALE` / :data:`GOAL_SCALE`; in goal mode
    ``compute_reward`` takes scaled goals (it unscales them for the env)."""

    def __init__(self, env):
        super().__init__(env)
        space = env.observation_space
        if isinstance(space, gym.spaces.Dict):
            v, g = space["observation"], space["achieved_goal"]
            if v.shape != OBS_SCALE.shape:
                raise InvalidArgumentError("pmet.rl supports privileged=False (12 observations)")
            vs = gym.spaces.Box(v.low * OBS_SCALE, v.high * OBS_SCALE, v.shape, np.float32)
            gs = gym.spaces.Box(g.low * GOAL_SCALE, g.high * GOAL_SCALE, g.shape, np.float32)
            self.observation_space = gym.spaces.Dict({"observation": vs, "achieved_goal": gs, "desired_goal": gs})
        else:
            if space.shape != OBS_SCALE.shape:
                raise InvalidArgumentError("pmet.rl supports privileged=False (12 observations)")
            self.observation_space = gym.spaces.Box(space.low * OBS_SCALE, space.high * OBS_SCALE, space.shape,
                                                    np.float32)

    def observation(self, obs):
        if isinstance(obs, dict):
            return {"observation": scale_vector(obs["observation"]),
                    "achieved_goal": (obs["achieved_goal"] * GOAL_SCALE).astype(np.float32),
                    "desired_goal": (obs["desired_goal"] * GOAL_SCALE).astype(np.float32)}
        return scale_vector(obs)

    def compute_reward(self, achieved_goal, desired_goal, info=None):
        a = np.asarray(achieved_goal, np.float64) / GOAL_SCALE
        d = np.asarray(desired_goal, np.float64) / GOAL_SCALE
        return self.env.unwrapped.compute_reward(a, d, info)


class FailureAsTruncation(gym.Wrapper):
    """A failure (object out of the workspace, localization lost) ends the episode as a
    truncation, so that learners are not rewarded for ending episodes early by failing."""

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        if terminated and info.get("failure") and not info.get("is_success"):
            terminated, truncated = False, True
        return obs, reward, terminated, truncated, info


class NewTrialEvery(gym.Wrapper):
    """Starts a new trial after ``iterations`` iterations (the evaluation protocol's trial)."""

    def __init__(self, env, iterations: int = ITERATIONS_PER_TRIAL):
        super().__init__(env)
        self.iterations, self._count = iterations, 0

    def reset(self, *, seed=None, options=None):
        options = dict(options or {})
        if seed is None and self._count >= self.iterations:
            options["new_trial"] = True
        obs, info = self.env.reset(seed=seed, options=options)
        self._count = 1 if "model" in info else self._count + 1
        return obs, info


def make_train_env(scenario: str = "peanut", obs_mode: str = "vector", reward_mode: str = "dense",
                   max_pushes: int = 50):
    """The single training env: ``PMETPush-v0`` (continuous actions) in the wrappers above."""
    env = gym.make("PMETPush-v0", scenario=scenario, action_mode="continuous", obs_mode=obs_mode,
                   reward_mode=reward_mode, max_episode_steps=max_pushes)
    return ScaledObs(NewTrialEvery(FailureAsTruncation(env)))


# -- training -------------------------------------------------------------------------------

def _curve_callback(out_rows: List[Dict[str, Any]], t0: float, report_every: int):
    from stable_baselines3.common.callbacks import BaseCallback

    class Curve(BaseCallback):
        def _on_step(self) -> bool:
            for done, info in zip(self.locals["dones"], self.locals["infos"]):
                ep = info.get("episode")
                if done and ep is not None:
                    out_rows.append({"pushes_total": int(self.num_timesteps), "episode": len(out_rows) + 1,
                                     "return": round(float(ep["r"]), 6), "pushes": int(ep["l"]),
                                     "success": int(bool(info.get("is_success"))),
                                     "failure": info.get("failure") or "",
                                     "wall_s": round(time.perf_counter() - t0, 3)})
            if report_every and self.num_timesteps % report_every == 0:
                last = out_rows[-100:]
                if last:
                    print(f"  {self.num_timesteps} pushes, {len(out_rows)} episodes; last {len(last)}: "
                          f"{np.mean([r['pushes'] for r in last]):.1f} pushes, "
                          f"{np.mean([r['success'] for r in last]):.0%} success, "
                          f"{self.num_timesteps / (time.perf_counter() - t0):.0f} pushes/s", file=sys.stderr, flush=True)
            return True

    return Curve()


def _versions() -> Dict[str, str]:
    import stable_baselines3
    import torch

    return {"pmet": pmet.__version__, "stable_baselines3": stable_baselines3.__version__, "torch": torch.__version__,
            "numpy": np.__version__, "gymnasium": gym.__version__, "python": platform.python_version()}


def _machine() -> Dict[str, Any]:
    mem = None
    try:
        with open("/proc/meminfo") as f:
            mem = round(int(f.readline().split()[1]) / 2**20, 1)
    except OSError:
        pass
    import torch

    return {"platform": platform.platform(), "processor": platform.processor() or platform.machine(),
            "cpu_count": os.cpu_count(), "memory_gib": mem, "gpu": bool(torch.cuda.is_available())}


def _train(algo: str, scenario: str, pushes: int, seed: int, out: str, threads: int, report_every: int,
           params: Optional[Dict[str, Any]] = None) -> Dict[str, Any]:
    sb3 = _sb3()
    import torch
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.utils import set_random_seed
    from stable_baselines3.common.vec_env import DummyVecEnv

    if not (isinstance(pushes, (int, np.integer)) and pushes > 0):
        raise InvalidArgumentError(f"invalid argument `pushes` = {pushes!r}: must be a positive int")
    if not (isinstance(seed, (int, np.integer)) and 0 <= seed < 2**31):
        raise InvalidArgumentError(f"invalid argument `seed` = {seed!r}: must be an int in [0, 2**31)")
    torch.set_num_threads(threads)
    set_random_seed(seed)
    os.makedirs(out, exist_ok=True)
    obs_mode, reward_mode = ("vector", "dense") if algo == "ppo" else ("goal", "sparse")
    venv = DummyVecEnv([lambda: Monitor(make_train_env(scenario, obs_mode, reward_mode), info_keywords=("is_success",))])
    if algo == "ppo":
        hp = {**PPO_PARAMS, **(params or {})}
        model = sb3.PPO("MlpPolicy", venv, seed=seed, device="cpu", verbose=0, **hp)
    else:
        from stable_baselines3 import HerReplayBuffer

        hp = {**SAC_HER_PARAMS, **(params or {})}
        hp.setdefault("buffer_size", max(int(pushes), 1000))
        model = sb3.SAC("MultiInputPolicy", venv, replay_buffer_class=HerReplayBuffer, seed=seed, device="cpu",
                        verbose=0, **hp)
    train_seed = TRAIN_SEED_OFFSET + int(seed)
    venv.seed(train_seed)  # the first reset of learn(); later trials draw from the env's seeded generator
    rows: List[Dict[str, Any]] = []
    t0 = time.perf_counter()
    print(f"training {algo} on {scenario} for {pushes} pushes, seed {seed}", file=sys.stderr, flush=True)
    model.learn(total_timesteps=int(pushes), callback=_curve_callback(rows, t0, report_every))
    wall = time.perf_counter() - t0
    model.save(os.path.join(out, "model.zip"))
    with open(os.path.join(out, "curve.csv"), "w", newline="") as f:
        w = csv.DictWriter(f, ["pushes_total", "episode", "return", "pushes", "success", "failure", "wall_s"])
        w.writeheader()
        w.writerows(rows)
    last = rows[-100:]
    meta = {"algo": algo, "scenario": scenario, "pushes_budget": int(pushes), "pushes_done": int(model.num_timesteps),
            "episodes": len(rows), "seed": int(seed), "train_env_seed": train_seed,
            "iterations_per_trial": ITERATIONS_PER_TRIAL, "action_mode": "continuous", "obs_mode": obs_mode,
            "reward_mode": reward_mode, "failure_as_truncation": True, "obs_scale": OBS_SCALE.tolist(),
            "goal_scale": GOAL_SCALE.tolist(), "hyperparameters": json.loads(json.dumps(hp, default=str)),
            "torch_threads": threads, "last100_mean_pushes": float(np.mean([r["pushes"] for r in last])) if last else None,
            "last100_success_rate": float(np.mean([r["success"] for r in last])) if last else None,
            "wall_time_s": round(wall, 1), "versions": _versions(), "machine": _machine()}
    with open(os.path.join(out, "meta.json"), "w") as f:
        json.dump(meta, f, indent=1)
        f.write("\n")
    venv.close()
    print(f"trained {algo}: {model.num_timesteps} pushes, {len(rows)} episodes in {wall:.0f} s; wrote {out}/model.zip, "
          "curve.csv, meta.json", file=sys.stderr, flush=True)
    return meta


def train_ppo(scenario: str = "peanut", pushes: int = 50_000, seed: int = 0, out: str = "results/ppo",
              threads: int = 1, report_every: int = 5000, **params: Any) -> Dict[str, Any]:
    """Train PPO (continuous actions, vector observation, dense reward) for ``pushes`` env
    steps (rounded up to a multiple of ``n_steps``); writes ``model.zip``, ``curve.csv`` and
    ``meta.json`` to ``out`` and returns the metadata. ``params`` override :data:`PPO_PARAMS`."""
    return _train("ppo", scenario, pushes, seed, out, threads, report_every, params)


def train_sac_her(scenario: str = "peanut", pushes: int = 25_000, seed: int = 0, out: str = "results/sac_her",
                  threads: int = 1, report_every: int = 5000, **params: Any) -> Dict[str, Any]:
    """Train SAC + HER (continuous actions, goal observation, the goal env's 0/−1 reward) for
    ``pushes`` env steps; writes ``model.zip``, ``curve.csv`` and ``meta.json`` to ``out`` and
    returns the metadata. ``params`` override :data:`SAC_HER_PARAMS`."""
    return _train("sac-her", scenario, pushes, seed, out, threads, report_every, params)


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


def load_model(path: str):
    """The SB3 model and its metadata from a training directory (or its ``model.zip``); the
    algorithm comes from ``meta.json``, or, without one, PPO then SAC is tried."""
    sb3 = _sb3()
    from stable_baselines3.common.buffers import DictReplayBuffer

    z, m = _paths(path)
    key = (os.path.abspath(z), os.path.getmtime(z))
    if key in _MODELS:
        return _MODELS[key]
    meta = json.load(open(m)) if os.path.exists(m) else {}
    algo = meta.get("algo")
    # HER needs an env to build its buffer; inference needs no buffer at all
    sac_objects = {"replay_buffer_class": DictReplayBuffer, "replay_buffer_kwargs": {}, "buffer_size": 1}
    if algo == "ppo":
        model = sb3.PPO.load(z, device="cpu")
    elif algo == "sac-her":
        model = sb3.SAC.load(z, device="cpu", custom_objects=sac_objects)
    else:
        try:
            model = sb3.PPO.load(z, device="cpu")
        except Exception:
            model = sb3.SAC.load(z, device="cpu", custom_objects=sac_objects)
    if not meta:
        meta = {"algo": "ppo" if isinstance(model, sb3.PPO) else "sac-her",
                "obs_mode": "goal" if isinstance(model.observation_space, gym.spaces.Dict) else "vector"}
    _MODELS[key] = (model, meta)
    return model, meta


class SB3Agent(SB3Policy):
    """A trained model of :mod:`pmet.rl` as a :class:`~pmet.agents.Policy`: the env's vector
    observation, scaled (and turned into the goal ``Dict`` for a goal-mode model), deterministic
    actions. Works in a vector- or goal-mode env."""

    def __init__(self, model, obs_mode: str, deterministic: bool = True):
        super().__init__(model, deterministic)
        self.obs_mode = obs_mode

    def act(self, obs: Any, info: Dict[str, Any]):
        o = obs["observation"] if isinstance(obs, dict) else obs
        x = goal_obs_from_vector(o) if self.obs_mode == "goal" else scale_vector(o)
        action, _ = self.model.predict(x, deterministic=self.deterministic)
        return action


def load_agent(path: str, env=None) -> SB3Agent:
    """A policy from a training directory (``pmet eval --agent sb3:PATH``); with ``env``, checks
    that the env has the continuous actions and 12 observations the model needs."""
    model, meta = load_model(path)
    if env is not None:
        u = env.unwrapped
        n = u.observation_space["observation"].shape[0] if u.obs_mode == "goal" else u.observation_space.shape[0]
        if u.action_mode != meta.get("action_mode", "continuous") or n != len(OBS_SCALE):
            raise InvalidArgumentError(f"the model at {path!r} needs action_mode='continuous' and privileged=False, "
                                       f"the env has action_mode={u.action_mode!r} and {n} observations")
    return SB3Agent(model, meta.get("obs_mode", "vector"))


def sb3_agent(path: str, env, seed: int) -> SB3Agent:
    """The ``sb3:PATH`` agent factory of :func:`pmet.evaluate.make_agent` (the model is loaded
    once per path; ``seed`` is unused, as actions are deterministic)."""
    return load_agent(path, env)


# -- the whole comparison -------------------------------------------------------------------

def benchmark_learners(scenario: str = "peanut", ppo_pushes: int = 50_000, sac_pushes: int = 25_000, seed: int = 0,
                       eval_seed: int = 0, trials: int = 10, iterations: int = 10, out: str = "results/learners",
                       docs: Optional[str] = "docs", threads: int = 1, progress: bool = True,
                       reuse_models: bool = False) -> Dict[str, Any]:
    """Train PPO and SAC+HER (``seed``), evaluate random, the manipulation map, PPO and SAC+HER
    on the same trial seeds (``eval_seed``), and compute each one's paired difference of mean
    pushes per iteration against the manipulation map. Writes the models and evaluation files
    under ``out`` and, with ``docs``, ``learners_<scenario>.json`` and ``learners_<scenario>.png``
    there. With ``reuse_models``, models already trained under ``out`` with the same budget and
    seed are evaluated again instead of retrained (the evaluation files then come out
    byte-identical). Returns the summary document."""
    from pmet.evaluate import evaluate, paired_difference, print_table

    t_all = time.perf_counter()
    os.makedirs(out, exist_ok=True)
    ppo_dir, sac_dir = os.path.join(out, f"ppo-seed{seed}"), os.path.join(out, f"sac_her-seed{seed}")
    metas, reused = {}, []
    for name, d, fn, budget in [("ppo", ppo_dir, train_ppo, ppo_pushes), ("sac_her", sac_dir, train_sac_her, sac_pushes)]:
        m = os.path.join(d, "meta.json")
        old = json.load(open(m)) if reuse_models and os.path.exists(m) else None
        if old and old["pushes_budget"] == budget and old["seed"] == seed and old["scenario"] == scenario:
            metas[name] = old
            reused.append(name)
            print(f"reusing the {name} model in {d} (trained in {old['wall_time_s']} s)", file=sys.stderr)
        else:
            metas[name] = fn(scenario, budget, seed, d, threads)
    agents = {"random": "random", "manipulation_map": "manipulation_map", "ppo": f"sb3:{ppo_dir}",
              "sac_her": f"sb3:{sac_dir}"}
    evals, eval_wall = {}, {}
    for name, spec in agents.items():
        path = os.path.join(out, f"eval-{name}-{scenario}-seed{eval_seed}.json")
        r = evaluate(spec, scenario, trials, iterations, eval_seed, output=path, progress=progress)
        print_table(r)
        evals[name], eval_wall[name] = r, round(r["wall_time"], 1)
    diffs = {name: paired_difference(evals[name], evals["manipulation_map"], eval_seed)
             for name in agents if name != "manipulation_map"}
    total = time.perf_counter() - t_all
    doc = {"scenario": scenario, "train_seed": seed, "eval_seed": eval_seed, "trials": trials, "iterations": iterations,
           "eval_trial_seeds": [r["seed"] for r in evals["manipulation_map"]["runs"]],
           "training": {k: {x: m[x] for x in ("pushes_budget", "pushes_done", "episodes", "train_env_seed", "obs_mode",
                                              "reward_mode", "hyperparameters", "last100_mean_pushes",
                                              "last100_success_rate", "wall_time_s")} for k, m in metas.items()},
           "results": {k: {"agent": agents[k], "summary": r["summary"], **outcome_summary(r)} for k, r in evals.items()},
           "paired_difference_vs_manipulation_map": diffs,
           "wall_time_s": {"train_ppo": metas["ppo"]["wall_time_s"], "train_sac_her": metas["sac_her"]["wall_time_s"],
                           **{f"eval_{k}": v for k, v in eval_wall.items()}, "total": round(total, 1),
                           "total_with_training": round(total + sum(metas[k]["wall_time_s"] for k in reused), 1)},
           "reused_models": reused,
           "versions": metas["ppo"]["versions"], "machine": metas["ppo"]["machine"], "torch_threads": threads}
    print(markdown_table(doc))
    if docs:
        os.makedirs(docs, exist_ok=True)
        with open(os.path.join(docs, f"learners_{scenario}.json"), "w") as f:
            json.dump(doc, f, indent=1)
            f.write("\n")
        from pmet.plots import learners

        learners(doc, {"ppo": os.path.join(ppo_dir, "curve.csv"), "sac_her": os.path.join(sac_dir, "curve.csv")},
                 os.path.join(docs, f"learners_{scenario}.png"))
        print(f"wrote {docs}/learners_{scenario}.json and .png (total wall time {total:.0f} s)")
    return doc


def outcome_summary(r: Dict[str, Any]) -> Dict[str, Any]:
    """How iterations ended: the true final error (median, quartiles, mm) and the failures."""
    its = [i for run in r["runs"] for i in run["iterations"]]
    e = np.array([i["final_error_mm"] for i in its])
    return {"final_error_mm": {"median": round(float(np.median(e)), 2), "q25": round(float(np.percentile(e, 25)), 2),
                               "q75": round(float(np.percentile(e, 75)), 2)},
            "failures": int(sum(1 for i in its if i.get("failure")))}


LABELS = {"random": "random", "manipulation_map": "manipulation map", "ppo": "PPO", "sac_her": "SAC+HER"}


def markdown_table(doc: Dict[str, Any]) -> str:
    """The README's table from a :func:`benchmark_learners` document."""
    names = list(doc["results"])
    its = doc["iterations"]
    head = "| iteration | " + " | ".join(LABELS.get(n, n) for n in names) + " |"
    lines = [head, "|---" * (len(names) + 1) + "|"]
    for i in range(its):
        cells = []
        for n in names:
            p = doc["results"][n]["summary"]["per_iteration"][i]
            cells.append(f"{p['mean_pushes']:.1f} ({p['ci95'][0]:.1f}–{p['ci95'][1]:.1f}), {p['success_rate']:.0%}")
        lines.append(f"| {i + 1} | " + " | ".join(cells) + " |")
    cells = []
    for n in names:
        s = doc["results"][n]["summary"]
        cells.append(f"**{s['mean_pushes']:.1f} ({s['mean_pushes_ci95'][0]:.1f}–{s['mean_pushes_ci95'][1]:.1f}), "
                     f"{s['success_rate']:.0%}**")
    lines.append("| all | " + " | ".join(cells) + " |")
    if all("final_error_mm" in doc["results"][n] for n in names):
        lines.append("| final error, mm (median, quartiles) | " + " | ".join(
            "{median:.1f} ({q25:.1f}–{q75:.1f})".format(**doc["results"][n]["final_error_mm"]) for n in names) + " |")
        lines.append("| iterations ended by failure | " + " | ".join(str(doc["results"][n]["failures"]) for n in names)
                     + " |")
    return "\n".join(lines)
