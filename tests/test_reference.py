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


def test_a_lookahead_branch_continues_from_the_very_outcome_its_candidate_was_scored_at():
    """The lookahead reference follows a first push by replaying it on a snapshot with the
    candidate's own noise: the replay must end where ``try_pushes`` said, bit for bit."""
    env, task = _task()
    errors = task.try_pushes(CANDIDATES, 40)
    for k in (0, 7, 13):
        branch = task.snapshot()
        branch.reseed_noise(40 + k)
        info = branch.step_continuous(*CANDIDATES[k])[4]
        want = errors[k]
        assert (np.isnan(want) and info["failure"]) or info["true_max_error"] == want


def test_the_lookahead_reference_is_privileged_deterministic_and_looks_past_the_greedy_choice():
    from pmet.agents.base import AgentContext
    from pmet.agents.oracle import GreedyTrueStateReference, LookaheadTrueStateReference

    docs = [
        pmet.evaluate("lookahead_true_state_reference", "peanut", trials=1, iterations=2, seed=0, progress=False)
        for _ in range(2)
    ]
    assert docs[0]["privileged"] is True and docs[0]["summary"]["success_rate"] == 1.0
    assert docs[0]["runs"] == docs[1]["runs"]
    # it chooses among the greedy reference's candidates, and its choice is not always the greedy one
    env, task = _task(seed=8)
    ctx = AgentContext(env.observation_space, env.action_space, "continuous", "peanut", seed=3)
    greedy, ahead = GreedyTrueStateReference(ctx), LookaheadTrueStateReference(ctx)
    obs, info = env.reset(seed=8)
    differ = 0
    for _ in range(4):
        truth = {"true_max_error": info["true_max_error"], "simulation": env.unwrapped._task.snapshot()}
        a, g = ahead.act(obs, info, truth), greedy.act(obs, info, truth)
        assert any(np.allclose(a, c) for c in ahead.candidates(truth["true_max_error"]).astype(np.float32))
        differ += not np.allclose(a, g)
        obs, _, term, trunc, info = env.step(a)
        if term or trunc:
            break
    assert differ >= 1
