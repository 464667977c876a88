"""``pmet.scale.rllib``: the env creator for Ray's ``register_env`` (env_config, per-copy seeds from
worker_index and vector_index) and a smoke run of RLlib's PPO with two env runners. Skipped
unless RLlib is installed (``pip install ".[ray]"``)."""

import pytest

pytest.importorskip("ray.rllib")

import numpy as np  # noqa: E402
from pmet.errors import InvalidArgumentError  # noqa: E402
from pmet.scale import rllib  # noqa: E402
from ray.rllib.env.env_context import EnvContext  # noqa: E402


def test_copies_are_built_from_env_config_and_seeded_by_their_indices():
    def first_obs(worker, vector, **cfg):
        env = rllib.env_creator(EnvContext({"seed": 7, "max_episode_steps": 5, **cfg}, worker, vector_index=vector))
        obs, _ = env.reset(seed=123)  # the creator owns the first reset's seed
        return env, obs

    a, oa = first_obs(1, 1)
    b, ob = first_obs(1, 1)
    c, oc = first_obs(2, 1)
    assert a.get_wrapper_attr("pmet_seed") == rllib.copy_seed(7, 1, 1) != c.get_wrapper_attr("pmet_seed")
    assert np.array_equal(oa, ob) and not np.array_equal(oa, oc)
    assert a.spec.max_episode_steps == 5
    d, _ = first_obs(1, 1, scenario="kidney", action_mode="discrete", train_wrappers=True)
    assert d.unwrapped.action_mode == "discrete" and d.unwrapped.scenario["name"] == "kidney"
    assert d.unwrapped.settings["trial_iterations"] == 10  # the training setup of pmet.learn
    with pytest.raises(InvalidArgumentError, match="unknown keys \\['scenery'\\]"):
        rllib.env_creator({"scenery": "peanut"})
    e, _ = first_obs(1, 1, push_angles=True)  # the angled action: its own id
    assert e.spec.id == "PMETPushAngles-v0" and e.action_space.shape == (3,)


def test_ppo_trains_a_few_iterations_on_two_env_runners(ray_local):
    from ray.rllib.algorithms.ppo import PPOConfig

    config = (
        PPOConfig()
        .environment(rllib.register(), env_config={"seed": 3, "max_episode_steps": 20, "train_wrappers": True})
        .env_runners(num_env_runners=2, num_envs_per_env_runner=2)
        .training(train_batch_size_per_learner=160, minibatch_size=80, num_epochs=1)
        .debugging(seed=3)
    )
    algo = config.build_algo()
    try:
        for i in range(2):
            r = algo.train()
        assert r["training_iteration"] == 2 and r["num_env_steps_sampled_lifetime"] >= 2 * 160
        seeds = algo.env_runner_group.foreach_env_runner(
            lambda er: (er.worker_index, [e.get_wrapper_attr("pmet_seed") for e in er.env.unwrapped.envs]),
            local_env_runner=False,
        )
    finally:
        algo.stop()
    assert sorted(seeds) == [(w, [rllib.copy_seed(3, w, v) for v in (0, 1)]) for w in (1, 2)]
