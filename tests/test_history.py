"""The history observation (``history`` = k): the trial's last k pushes, newest first, each the
action as the continuous mode gives it, the estimated pose change of C in C before the push, and
a flag. Checked against the env's own observations before and after each push (an independent
computation here), across iterations and trials, in both action modes and every front, and
against the ``sb3:`` agent's rebuild of it."""

import gymnasium as gym
import numpy as np
import pmet  # noqa: F401  (registers PMETPush-v0)
import pytest
from pmet import _core
from pmet.errors import InvalidArgumentError

W = _core.HISTORY_WIDTH


def change(before, after):
    """[dx, dy, dθ] of C from the observation items 0–3 before and after, in C before, from
    the angles (not the products the env and the agent use)."""
    b, a = np.asarray(before, np.float64), np.asarray(after, np.float64)
    t0, t1 = np.arctan2(b[3], b[2]), np.arctan2(a[3], a[2])
    d = a[:2] - b[:2]
    dx = np.cos(t0) * d[0] + np.sin(t0) * d[1]
    dy = -np.sin(t0) * d[0] + np.cos(t0) * d[1]
    return np.array([dx, dy, (t1 - t0 + np.pi) % (2 * np.pi) - np.pi])


def slots(obs, k):
    return np.asarray(obs, np.float64)[-k * W :].reshape(k, W)


def test_slots_hold_each_push_newest_first_across_iterations_then_clear_at_a_new_trial():
    k = 3
    env = gym.make("PMETPush-v0", history=k, shape_points=4)
    assert env.observation_space.shape == (12 + 8 + k * W,)
    obs, _ = env.reset(seed=5)
    assert not slots(obs, k).any()
    rng = np.random.default_rng(0)
    made = []
    for _ in range(5):  # two iterations of a budget of 3, so the history spans a reset
        a = rng.uniform(-1, 1, 2).astype(np.float32)
        after, _, term, trunc, _ = env.step(a)
        made.insert(0, (a.astype(np.float64), change(obs[:4], after[:4])))
        got = slots(after, k)
        for j, (act, ch) in enumerate(made[:k]):
            np.testing.assert_array_equal(got[j, :2], act)
            np.testing.assert_allclose(got[j, 2:5], ch, atol=2e-6)
            assert got[j, 5] == 1.0
        assert not got[len(made) :].any()
        assert env.observation_space.contains(after)
        obs = after
        if term or trunc:
            obs, _ = env.reset()
            np.testing.assert_array_equal(slots(obs, k), got)  # a new iteration keeps the trial's history
    obs, _ = env.reset(seed=6)
    assert not slots(obs, k).any()


def test_the_push_moves_the_estimate_as_its_slot_says():
    env = gym.make("PMETPush-v0", history=1)
    obs, _ = env.reset(seed=2)
    after, *_ = env.step(np.array([0.0, 1.0], np.float32))  # the longest push
    dx, dy, _ = slots(after, 1)[0, 2:5]
    assert np.hypot(dx, dy) > 1e-3  # a 30 mm push moves the object by millimetres at least


def test_discrete_actions_are_recorded_as_their_continuous_equivalent():
    env = gym.make("PMETPush-v0", history=2, action_mode="discrete", point_bins=40)
    env.reset(seed=3)
    after, *_ = env.step(np.array([10, 19]))
    u, length = (10 + 0.5) / 40, 20 * 0.0005
    want = [2 * u - 1, 2 * (length - _core.MIN_PUSH) / (_core.MAX_PUSH - _core.MIN_PUSH) - 1]
    np.testing.assert_allclose(slots(after, 2)[0, :2], want, atol=1e-7)


def test_the_vector_env_gives_the_single_envs_history_bit_for_bit():
    from pmet.envs.vector import PMETPushVectorEnv

    venv = PMETPushVectorEnv(num_envs=2, history=2)
    env = gym.make("PMETPush-v0", history=2)
    vo, _ = venv.reset(seed=[7, 8])
    o, _ = env.reset(seed=7)
    actions = np.array([[0.3, -0.2], [-0.5, 0.4]], np.float32)
    for _ in range(3):
        vo, *_ = venv.step(actions)
        o, *_ = env.step(actions[0])
        np.testing.assert_array_equal(vo[0], o)


@pytest.mark.parametrize("angles", [False, True])
def test_the_sb3_agents_rebuild_equals_the_envs_items(angles):
    from pmet.learn.envs import obs_scale
    from pmet.learn.models import PushHistory

    k, n = 4, 2 + int(angles)
    env = gym.make("PMETPushAngles-v0" if angles else "PMETPush-v0", history=k, max_pushes=6)
    rebuilt = PushHistory(k, push_angles=angles)
    w = W + int(angles)
    assert rebuilt.size == k * w and env.observation_space.shape == (12 + k * w,)
    scale = obs_scale(12 + k * w, history=k, push_angles=angles)
    assert list(scale[12 : 12 + n]) == [1.0] * n and list(scale[12 + n : 12 + w]) == [100, 100, 10, 1]
    rng = np.random.default_rng(1)
    obs, _ = env.reset(seed=11)
    for _ in range(9):
        np.testing.assert_allclose(rebuilt.observation(), obs[-k * w :], atol=2e-6)
        a = rng.uniform(-1, 1, n).astype(np.float32)
        rebuilt.before(obs, a)
        obs, _, term, trunc, _ = env.step(a)
        rebuilt.after(obs)
        if term or trunc:
            obs, _ = env.reset()
    np.testing.assert_allclose(rebuilt.observation(), obs[-k * w :], atol=2e-6)
    rebuilt.clear()
    assert not rebuilt.observation().any()


@pytest.mark.parametrize("bad", [-1, _core.MAX_HISTORY + 1, 1.5, True, "3"])
def test_a_bad_history_names_the_argument_and_the_env_keeps_working(bad):
    with pytest.raises(InvalidArgumentError, match=r"`history` = "):
        gym.make("PMETPush-v0", history=bad)
    env = gym.make("PMETPush-v0", history=2)
    env.reset(seed=0)
    env.step(np.zeros(2, np.float32))


def test_the_goal_env_carries_the_history_in_its_observation():
    env = gym.make("PMETPush-v0", obs_mode="goal", history=2)
    obs, _ = env.reset(seed=4)
    assert obs["observation"].shape == (12 + 2 * W,)
    obs, *_ = env.step(np.array([0.2, 0.5], np.float32))
    assert obs["observation"][-1] == 0.0 and obs["observation"][12 + W - 1] == 1.0


def test_the_server_gives_the_local_envs_history_bit_for_bit():
    from pmet.envs.remote import RemoteEnv, ServerProcess

    with ServerProcess(max_envs=2) as srv:
        remote = RemoteEnv(srv.url, history=3, shape_points=2)
        local = gym.make("PMETPush-v0", history=3, shape_points=2)
        ro, _ = remote.reset(seed=9)
        lo, _ = local.reset(seed=9)
        for a in ([0.1, 0.9], [-0.7, 0.2], [0.4, -0.3]):
            ro, *_ = remote.step(np.array(a, np.float32))
            lo, *_ = local.step(np.array(a, np.float32))
            np.testing.assert_array_equal(ro, lo)
        remote.close()
