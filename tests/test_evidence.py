"""The trial's evidence (:class:`pmet.learn.models.PushEvidence`): every push of the trial as the
response per metre of push at places of the outline, the statistics of the manipulation map
for a network. Checked against a weighted least-squares fit solved here by ``numpy.linalg.lstsq``
(an independent computation) from the env's own ``history`` items, across iterations, and in the
``sb3:`` agent's input."""

import gymnasium as gym
import numpy as np
import pmet  # noqa: F401  (registers PMETPush-v0)
import pytest
from pmet import _core
from pmet.errors import InvalidArgumentError
from pmet.learn.models import EVIDENCE_PRIOR_LENGTH, EVIDENCE_RADIUS, PushEvidence, SB3Agent

W = _core.HISTORY_WIDTH


def reference(pushes, m):
    """Per place j of m: the q minimizing Σ k_ij (Δ_i − q ℓ_i)² / ℓ_i + ℓ₀ |q|² (each push
    weighted by its kernel over its length, and ℓ₀ of pushing that moved nothing), solved as an
    augmented least-squares system, and the evidence Σ k ℓ / (Σ k ℓ + ℓ₀)."""
    out = []
    for j in range(m):
        rows, rhs, mass = [], [], 0.0
        for u, length, change in pushes:
            d = (u - j / m + 0.5) % 1.0 - 0.5
            k = np.exp(-0.5 * (d * m) ** 2)
            w = np.sqrt(k / length)
            rows.append(w * length)
            rhs.append(w * np.asarray(change))
            mass += k * length
        rows.append(np.sqrt(EVIDENCE_PRIOR_LENGTH))
        rhs.append(np.zeros(3))
        q = np.linalg.lstsq(np.array(rows)[:, None], np.array(rhs), rcond=None)[0][0]
        out.append([q[0], q[1], q[2] * EVIDENCE_RADIUS, mass / (mass + EVIDENCE_PRIOR_LENGTH)])
    return np.array(out).ravel()


def test_the_evidence_is_the_least_squares_fit_of_the_trials_pushes_across_iterations():
    m, k = 8, 12
    env = gym.make("PMETPush-v0", history=k, max_pushes=4)
    ev = PushEvidence(m)
    assert ev.size == 4 * m
    obs, _ = env.reset(seed=3)
    rng = np.random.default_rng(2)
    iterations = 1
    for _ in range(k):
        a = rng.uniform(-1, 1, 2).astype(np.float32)
        ev.before(obs, a)
        obs, _, term, trunc, _ = env.step(a)
        ev.after(obs)
        if term or trunc:
            obs, _ = env.reset()
            iterations += 1
    assert iterations >= 3  # the evidence spans the trial's iterations
    slots = np.asarray(obs, np.float64)[-k * W :].reshape(k, W)  # the env's own record, newest first
    pushes = [
        ((s[0] + 1) / 2, _core.MIN_PUSH + (s[1] + 1) / 2 * (_core.MAX_PUSH - _core.MIN_PUSH), s[2:5]) for s in slots
    ]
    np.testing.assert_allclose(ev.observation(), reference(pushes, m), atol=2e-5)


def test_nothing_pushed_is_no_evidence_and_a_new_trial_forgets():
    ev = PushEvidence(4)
    assert ev.observation().shape == (16,) and not ev.observation().any()
    obs = np.zeros(12, np.float32)
    obs[2] = 1.0
    ev.before(obs, np.array([0.0, 0.0]))
    after = obs.copy()
    after[0] = 0.01
    ev.after(after)
    assert ev.observation().any()
    ev.clear()
    assert not ev.observation().any()
    assert PushEvidence(0).observation().shape == (0,)


def push(ev, a, change):
    """One push ``a`` from C at the origin (θ = 0) that moves C by ``change`` (x, y, θ)."""
    before = np.zeros(12, np.float32)
    before[2] = 1.0
    after = before.copy()
    after[:4] = [change[0], change[1], np.cos(change[2]), np.sin(change[2])]
    ev.before(before, np.asarray(a, np.float32))
    ev.after(after)


def test_a_push_informs_its_place_most_and_the_outline_wraps():
    m = 8
    a, b = PushEvidence(m), PushEvidence(m)
    push(a, [-1.0, 1.0], [0.01, 0.0, 0.0])  # u = 0, a 30 mm push that moved C 10 mm along x
    push(b, [1.0, 1.0], [0.01, 0.0, 0.0])  # u = 1: the same place
    np.testing.assert_allclose(a.observation(), b.observation(), atol=1e-7)
    e = a.observation().reshape(m, 4)
    assert np.argmax(e[:, 3]) == 0 and e[1, 3] == pytest.approx(e[m - 1, 3])  # symmetric about it
    # 30 mm of push for 10 mm of motion, shrunk by the 5 mm of no evidence
    assert e[0, 0] == pytest.approx(0.01 / (0.03 + EVIDENCE_PRIOR_LENGTH), rel=1e-5)
    assert e[0, 1] == pytest.approx(0.0, abs=1e-7) and e[0, 3] == pytest.approx(0.03 / 0.035, rel=1e-5)


def test_the_evidence_grows_with_pushing_and_the_response_converges_to_the_measured_one():
    ev = PushEvidence(4)
    seen = []
    for _ in range(30):
        push(ev, [0.0, 0.0], [0.004, -0.002, 0.05])  # u = 0.5 (place 2), 15.25 mm of push
        seen.append(ev.observation().reshape(4, 4)[2])
    seen = np.array(seen)
    length = _core.MIN_PUSH + 0.5 * (_core.MAX_PUSH - _core.MIN_PUSH)
    n = np.arange(1, 31)
    np.testing.assert_allclose(seen[:, 3], n * length / (n * length + EVIDENCE_PRIOR_LENGTH), rtol=1e-5)
    assert np.all(np.diff(seen[:, 3]) > 0)
    want = np.array([0.004, -0.002, 0.05 * EVIDENCE_RADIUS]) / length  # the measured response per metre
    np.testing.assert_allclose(seen[-1, :3], want * seen[-1, 3], rtol=1e-4)
    assert np.all(np.abs(seen[-1, :3] - want) < np.abs(seen[0, :3] - want))  # nearer it with every push


def test_the_agents_input_carries_the_evidence_after_the_observation_through_the_trial():
    env = gym.make("PMETPush-v0", shape_points=4, max_pushes=3)
    agent = SB3Agent(None, "vector", shape_points=4, features=True, evidence=8)
    plain = SB3Agent(None, "vector", shape_points=4, features=True)
    obs, info = env.reset(seed=1)
    agent.reset_trial(info)
    plain.reset_trial(info)
    n = 12 + 8
    rng = np.random.default_rng(0)
    reset = False
    for _ in range(5):
        x, y = agent.inputs(obs[:12]), plain.inputs(obs[:12])
        assert x.shape == (n + 32 + 6,)
        np.testing.assert_array_equal(x[:n], y[:n])  # the scaled observation and outline as without
        np.testing.assert_array_equal(x[n : n + 32], agent.evidence.observation())
        np.testing.assert_array_equal(x[n + 32 :], y[n:])  # the features, last
        a = rng.uniform(-1, 1, 2).astype(np.float32)
        agent.note_push(obs, a)
        obs, _, term, trunc, _ = env.step(a)
        agent.observe(obs, 0.0, term, {})
        if term or trunc:
            obs, _ = env.reset()
            reset = True
    assert reset and len(agent.evidence._pushes) == 5  # a new iteration keeps the trial's pushes
    agent.reset_trial(env.reset(seed=2)[1])
    assert not agent.evidence.observation().any()


@pytest.mark.parametrize("kw", [dict(obs_mode="goal"), dict(obs_mode="vector", push_angles=True)])
def test_evidence_is_refused_where_it_is_not_built_naming_it(kw):
    mode = kw.pop("obs_mode")
    with pytest.raises(InvalidArgumentError, match=r"`evidence` = 4"):
        SB3Agent(None, mode, evidence=4, **kw)


def test_push_length_is_the_envs_decoding_and_length_action_its_inverse():
    """−1 and +1 are the shortest and the longest push, linear between (as the test's own
    decoding above); the map's actions come back to the lengths it chose."""
    from pmet.agents.base import length_action, push_length

    assert push_length(-1.0) == _core.MIN_PUSH and push_length(1.0) == pytest.approx(_core.MAX_PUSH)
    for a in np.linspace(-1.0, 1.0, 9):
        want = _core.MIN_PUSH + (a + 1) / 2 * (_core.MAX_PUSH - _core.MIN_PUSH)
        assert push_length(a) == pytest.approx(want) and length_action(push_length(a)) == pytest.approx(a)
