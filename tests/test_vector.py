"""The native vector env: registration, bitwise equality with single envs, autoreset modes."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import pmet
from pmet.envs import PMETPushVectorEnv
from pmet.errors import InvalidArgumentError


def test_make_vec_uses_the_native_vector_env():
    envs = gym.make_vec("PMETPush-v0", num_envs=3, vectorization_mode="vector_entry_point")
    assert isinstance(envs, PMETPushVectorEnv) and envs.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    obs, info = envs.reset(seed=5)
    assert obs.shape == (3, 12) and obs.dtype == np.float32 and envs.observation_space.contains(obs)
    assert list(info["trial"]) == [1, 1, 1]


@pytest.mark.parametrize("threads", [1, 2])
def test_env_i_equals_a_single_env_with_the_same_seed(threads):
    n = 3
    envs = PMETPushVectorEnv(num_envs=n, num_threads=threads)
    obs, _ = envs.reset(seed=[7, 8, 9])
    single = [gym.make("PMETPush-v0") for _ in range(n)]
    for i, e in enumerate(single):
        assert e.reset(seed=7 + i)[0].tobytes() == obs[i].tobytes()
    rng = np.random.default_rng(0)
    done = np.zeros(n, bool)
    for _ in range(25):
        a = rng.uniform(-1, 1, (n, 2)).astype(np.float32)
        obs, r, term, trunc, _ = envs.step(a)
        for i, e in enumerate(single):
            if done[i]:  # next-step autoreset: this step was the reset
                so, sr = e.reset()[0], 0.0
            else:
                so, sr, *_ = e.step(a[i])
            assert so.tobytes() == obs[i].tobytes() and sr == r[i]
        done = term | trunc


def test_same_step_autoreset_returns_final_obs():
    envs = PMETPushVectorEnv(num_envs=2, autoreset_mode=AutoresetMode.SAME_STEP, max_episode_steps=2)
    envs.reset(seed=1)
    envs.step(np.zeros((2, 2), np.float32))
    obs, r, term, trunc, info = envs.step(np.zeros((2, 2), np.float32))
    assert np.all(term | trunc)
    assert info["_final_obs"].all() and info["final_obs"][0].shape == (12,)
    assert np.all(info["iteration"] == 2), "the returned observation starts the next iteration"


def test_bad_vector_input_is_a_clear_error():
    envs = PMETPushVectorEnv(num_envs=2)
    with pytest.raises(InvalidArgumentError, match="reset"):
        envs.step(np.zeros((2, 2), np.float32))
    envs.reset(seed=0)
    with pytest.raises(InvalidArgumentError, match="shape"):
        envs.step(np.zeros((3, 2), np.float32))
    with pytest.raises(InvalidArgumentError, match=r"action\[1\]"):
        envs.step(np.array([[0.0, 0.0], [np.nan, 0.0]], np.float32))
    obs, r, *_ = envs.step(np.zeros((2, 2), np.float32))  # still usable
    assert r.shape == (2,)
    with pytest.raises(InvalidArgumentError, match="obs_mode"):
        PMETPushVectorEnv(num_envs=2, obs_mode="goal")
