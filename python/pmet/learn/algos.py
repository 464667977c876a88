"""The learners and their hyperparameters (:data:`ALGOS`), and building an SB3 model."""

from __future__ import annotations

from typing import Any, Dict, Optional

from pmet.errors import InvalidArgumentError

PPO_PARAMS: Dict[str, Any] = dict(
    n_steps=512,
    batch_size=64,
    n_epochs=10,
    gamma=0.98,
    gae_lambda=0.95,
    learning_rate=3e-4,
    clip_range=0.2,
    ent_coef=0.0,
    vf_coef=0.5,
    max_grad_norm=0.5,
    policy_kwargs=dict(net_arch=[64, 64], log_std_init=-0.5),
)
"""PPO's defaults: 512 steps × 8 envs a rollout, minibatches of 64, 10 epochs, γ 0.98, an MLP of
2 × 64 (tanh), ``log_std_init=-0.5``, in ``VecNormalize`` (observations and returns) on the
dense reward with the env's default shaping (γₛ = 1), on the vector observation with
:func:`~pmet.learn.envs.relative_features`. Chosen on harness seeds 1001 and 1002 among eight
variants at 300 000 pushes (docs/learners.md): 100 % of the evaluation iterations at 1 mm
with the features, 7–9 % without them, and rl-zoo's 2 × 256 networks with 256-step rollouts
and batches of 256 0 %."""


_HER_COMMON: Dict[str, Any] = dict(
    gamma=0.95,
    tau=0.05,
    learning_rate=1e-3,
    batch_size=256,
    learning_starts=1000,
    train_freq=1,
    ent_coef="auto",
    replay_buffer_kwargs=dict(n_sampled_goal=4, goal_selection_strategy="future"),
)
SAC_HER_PARAMS: Dict[str, Any] = {**_HER_COMMON, "gradient_steps": -1, "policy_kwargs": dict(net_arch=[128, 128])}
TQC_HER_PARAMS: Dict[str, Any] = {
    **_HER_COMMON,
    "gradient_steps": 1,
    "top_quantiles_to_drop_per_net": 2,
    "policy_kwargs": dict(net_arch=[128, 128], n_critics=2, n_quantiles=25),
}


ALGOS: Dict[str, Dict[str, Any]] = {
    "ppo": dict(obs_mode="vector", reward_mode="dense", params=PPO_PARAMS, normalize=True, features=True),
    "sac-her": dict(obs_mode="goal", reward_mode="sparse", params=SAC_HER_PARAMS),
    "tqc-her": dict(obs_mode="goal", reward_mode="sparse", params=TQC_HER_PARAMS),
}
"""The learners: observation mode, reward mode, default hyperparameters; ``normalize``, whether
they train in SB3's ``VecNormalize`` (whose observation statistics a saved model keeps beside
it, as JSON); ``features``, whether the vector observation gets
:func:`pmet.learn.envs.relative_features` appended (the goal's direction and log distances: a
pure function of the observation, so a model needs nothing else to act)."""


def require_sb3():
    try:
        import stable_baselines3
        import torch  # noqa: F401
    except ImportError as e:  # pragma: no cover - exercised only without the extra
        raise ImportError(
            f'pmet.learn needs Stable-Baselines3 and torch ({e}); install them with pip install "pmet[rl]"'
        ) from e
    return stable_baselines3


def algo_class(algo: str):
    sb3 = require_sb3()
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


def make_model(algo: str, venv, seed: int, pushes: int, params: Optional[Dict[str, Any]] = None, cls=None):
    """The SB3 model of a learner, with :data:`ALGOS`' hyperparameters; the replay buffer of the
    HER learners holds the whole budget.

    Args:
        algo: a key of :data:`ALGOS`.
        venv: the SB3 ``VecEnv`` it learns on.
        seed: the model's seed.
        pushes: the training budget, env steps (a HER learner's buffer size, at least 1000).
        params: hyperparameters that override :data:`ALGOS`'.
        cls: the SB3 class to build, a subclass of the learner's (default :func:`algo_class`'s;
            :class:`pmet.learn.tqcfd.DemoTQC` for a TQC learning from demonstrations).

    Returns:
        model: the SB3 model (on the CPU).
        hyperparameters: the ones it was built with.
    """
    cls = cls or algo_class(algo)
    hp = {**ALGOS[algo]["params"], **(params or {})}
    if algo == "ppo":
        return cls("MlpPolicy", venv, seed=seed, device="cpu", verbose=0, **hp), hp
    hp = {**hp, "replay_buffer_kwargs": dict(hp.get("replay_buffer_kwargs", {}))}
    hp.setdefault("buffer_size", max(int(pushes), 1000))
    return cls(
        "MultiInputPolicy", venv, replay_buffer_class=her_buffer_class(), seed=seed, device="cpu", verbose=0, **hp
    ), hp


def her_buffer_class():
    """The HER learners' replay buffer, :class:`pmet.learn.her.PenaltyHerReplayBuffer` (imported on
    first use, so that importing :mod:`pmet.learn` needs no SB3)."""
    from pmet.learn.her import PenaltyHerReplayBuffer

    return PenaltyHerReplayBuffer
