"""``PMETPush-v0`` for RLlib: an env creator for Ray's ``register_env`` that builds the env from
an ``env_config`` and seeds every copy from its ``worker_index`` and ``vector_index``.

Needs the ``ray`` extra (``pip install "pmet[ray]"``: Ray with RLlib, and torch).

.. code-block:: python

    import pmet.scale.rllib
    from ray.rllib.algorithms.ppo import PPOConfig

    config = (
        PPOConfig()
        .environment(pmet.scale.rllib.register(), env_config={"scenario": "peanut", "seed": 0})
        .env_runners(num_env_runners=2)
    )
    algo = config.build_algo()
    algo.train()

**env_config.** Every key but the three below is an argument of ``gymnasium.make("PMETPush-v0",
...)`` (``scenario``, ``action_mode``, ``obs_mode``, ``reward_mode``, ``privileged``,
``success_tolerance``, ``shape_points``, ``history``, ``trial_iterations``, ...; an unknown key is an
:class:`~pmet.errors.InvalidArgumentError` naming it); ``push_angles=True`` builds
``PMETPushAngles-v0``, the angled action. ``seed`` (int, default 0): the run's base
seed. ``max_episode_steps`` (default 50): the push budget, the env's ``max_pushes`` (it truncates
the episode and prices a failure). ``train_wrappers`` (default False): the training setup of
:mod:`pmet.learn` — the ground truth moved out of the infos (:class:`pmet.learn.envs.WithholdTruth`) and the
observation scaled by fixed factors (:class:`pmet.learn.envs.ScaledObs`); with it ``trial_iterations``
defaults to 10, as there.

**Seeding.** Copy ``vector_index`` of env runner ``worker_index`` (0: the driver's local runner)
starts its first trial from :func:`copy_seed` ``(seed, worker_index, vector_index)``, a 63-bit
seed from NumPy's ``SeedSequence``, so that no two copies share a trial and a rerun with the same
config meets the same tables; later trials draw from the env's own generator, seeded by that
first reset. The creator owns the first reset's seed: one passed by RLlib (``config.debugging(seed=...)``
gives ``seed + worker_index`` to each runner, which gymnasium's vector env spreads as
``+ vector_index``, so copies of neighbouring runners would repeat each other) is replaced by the
copy's; RLlib's seed still seeds the runners' torch and NumPy. RLlib's new API stack builds every
copy of a runner with ``EnvContext.vector_index`` 0, so the creator numbers the copies it builds
for each ``worker_index`` in its process (0, 1, ...), which on the old stack equals
``vector_index``; an explicit nonzero ``vector_index`` is used as it is.
"""

from __future__ import annotations

from typing import Any, Dict, Mapping, Optional

import gymnasium as gym
import numpy as np

from pmet._core import DEFAULT_MAX_PUSHES
from pmet.errors import InvalidArgumentError

__all__ = ["ENV_NAME", "register", "env_creator", "copy_seed", "SeedFirstReset"]

ENV_NAME = "PMETPush-v0"
"""The name :func:`register` gives the creator in Ray's registry by default (RLlib then resolves
``config.environment("PMETPush-v0")`` to it rather than to a plain ``gymnasium.make``)."""

_OWN_KEYS = ("seed", "max_episode_steps", "train_wrappers")
_made: Dict[int, int] = {}
"""Copies built in this process, per worker_index (the vector index of the next one)."""


def copy_seed(seed: int, worker_index: int, vector_index: int) -> int:
    """The seed of the first trial of copy ``vector_index`` on env runner ``worker_index`` of a
    run with base ``seed``: 63 bits of ``numpy.random.SeedSequence([seed, worker_index,
    vector_index])``, distinct for distinct triples (up to a 2⁻⁶³ chance) and far from the
    evaluation's trial seeds (``seed * 10007 + t``) but by chance."""
    for name, v in (("seed", seed), ("worker_index", worker_index), ("vector_index", vector_index)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 0:
            raise InvalidArgumentError(f"invalid argument `{name}` = {v!r}: must be a non-negative int")
    state = np.random.SeedSequence([int(seed), int(worker_index), int(vector_index)]).generate_state(2, np.uint32)
    return int((int(state[0]) << 32 | int(state[1])) >> 1)


class SeedFirstReset(gym.Wrapper):
    """Starts the env's first trial from ``seed`` (the first ``reset``, whatever seed it is
    given); later resets pass through. ``seed`` is the copy's :func:`copy_seed`."""

    def __init__(self, env: gym.Env, seed: int):
        super().__init__(env)
        self.pmet_seed = int(seed)
        self._first = True

    def reset(self, *, seed: Optional[int] = None, options: Optional[Dict[str, Any]] = None):
        if self._first:
            self._first, seed = False, self.pmet_seed
        return self.env.reset(seed=seed, options=options)


def _env_kwargs() -> set:
    from pmet.envs.args import EnvArgs

    # max_pushes comes from max_episode_steps, so that one value sets the budget
    return (set(EnvArgs.names()) | {"render_mode", "width", "height"}) - {"max_pushes"}


def env_creator(env_config: Mapping[str, Any]) -> gym.Env:
    """Build one copy of ``PMETPush-v0`` from RLlib's ``env_config`` (a dict, or the
    ``EnvContext`` that carries ``worker_index`` and ``vector_index``); see the module's
    docstring for the keys and the seeding. Ray's ``register_env`` takes it as it is."""
    cfg = dict(env_config or {})
    seed = cfg.pop("seed", 0)
    max_steps = cfg.pop("max_episode_steps", DEFAULT_MAX_PUSHES)
    train = cfg.pop("train_wrappers", False)
    unknown = sorted(set(cfg) - _env_kwargs())
    if unknown:
        raise InvalidArgumentError(
            f"invalid argument `env_config`: unknown keys {unknown}; allowed: {sorted(_env_kwargs() | set(_OWN_KEYS))}"
        )
    if isinstance(max_steps, bool) or not isinstance(max_steps, (int, np.integer)) or max_steps < 1:
        raise InvalidArgumentError(
            f"invalid argument `env_config.max_episode_steps` = {max_steps!r}: must be an int >= 1"
        )
    worker = int(getattr(env_config, "worker_index", 0) or 0)
    vector = int(getattr(env_config, "vector_index", 0) or 0)
    if not vector:
        vector = _made.get(worker, 0)
    _made[worker] = max(_made.get(worker, 0), vector + 1)
    s = copy_seed(seed, worker, vector)
    # the budget truncates in the task and prices a failure there (max_pushes)
    budget = {"max_pushes": int(max_steps), "max_episode_steps": int(max_steps)}
    # push_angles: True is the angled action, its own id (PMETPushAngles-v0)
    env_id = "PMETPushAngles-v0" if cfg.get("push_angles") is True else "PMETPush-v0"
    if train:
        from pmet.learn.envs import ITERATIONS_PER_TRIAL, EpisodeTruth, ScaledObs, WithholdTruth

        cfg.setdefault("trial_iterations", ITERATIONS_PER_TRIAL)
        env = gym.make(env_id, **budget, **cfg)
        env = ScaledObs(WithholdTruth(env, EpisodeTruth(1)))
    else:
        env = gym.make(env_id, **budget, **cfg)
    return SeedFirstReset(env, s)


def register(name: str = ENV_NAME) -> str:
    """Register :func:`env_creator` with Ray's ``register_env`` under ``name`` (default
    ``"PMETPush-v0"``) and return the name, for ``config.environment(name, env_config=...)``."""
    try:
        from ray.tune.registry import register_env
    except ImportError as e:
        raise ImportError(
            f'pmet.scale.rllib needs Ray with RLlib ({e}); install it with pip install "pmet[ray]"'
        ) from e
    register_env(name, env_creator)
    return name
