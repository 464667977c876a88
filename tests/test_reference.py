"""The greedy true-state reference (``greedy_true_state_reference``): privileged, it plans on a snapshot
of the simulation, and its candidates meet noise of their own, never the real future's draws."""

import gymnasium as gym
import numpy as np
import pmet
import pytest
from pmet.agents.oracle import LENGTH_FRACTIONS, PLACES


def _task(scenario="peanut", seed=3):
    env = gym.make("PMETPush-v0", scenario=scenario)
    env.reset(seed=seed)
    return env, env.unwrapped._task


CANDIDATES = np.array([[u, b] for u in np.linspace(-0.9, 0.9, 6) for b in (-0.8, 0.0, 0.6)])


def test_the_candidates_do_not_see_the_real_futures_noise():
    env, task = _task()
    same, other = task.snapshot(), task.snapshot()
    other.reseed_noise(987654321)  # the same state and table, another future
    a = same.try_pushes(CANDIDATES, 11)
    b = other.try_pushes(CANDIDATES, 11)
    # the reference's view of every candidate is the same whatever the real future holds
    np.testing.assert_array_equal(a, b)
    # while the real future does matter: the same push meets other noise and ends elsewhere
    k = int(np.nanargmin(a))
    ends = []
    for t in (same, other):
        info = t.step_continuous(*CANDIDATES[k])[4]
        ends.append(info["true_max_error"])
    assert ends[0] != ends[1]
    # and a candidate's own draws are fresh: another noise seed gives other outcomes
    assert not np.array_equal(task.try_pushes(CANDIDATES, 12), a)


def test_trying_pushes_changes_nothing_in_the_real_task():
    env, task = _task()
    ref_env, ref = _task()
    task.try_pushes(CANDIDATES, 5)
    for a in CANDIDATES[:4]:
        got, want = task.step_continuous(*a), ref.step_continuous(*a)
        np.testing.assert_array_equal(got[0], want[0])
        assert got[1:4] == want[1:4] and got[4]["true_max_error"] == want[4]["true_max_error"]


def test_the_reference_is_privileged_and_evaluates(tmp_path):
    doc = pmet.evaluate("greedy_true_state_reference", "peanut", trials=1, iterations=2, seed=0, progress=False)
    assert doc["privileged"] is True and doc["summary"]["success_rate"] == 1.0
    assert PLACES * len(LENGTH_FRACTIONS) == 128
    env, task = _task()
    with pytest.raises(pmet.errors.InvalidArgumentError, match="actions"):
        task.try_pushes(np.zeros((3, 3)), 0)
