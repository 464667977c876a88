"""The reward (version 2, ``pmet_env::task::reward``) on real transitions of the env.

The values are computed here from the env's own rewards, with the discounts of the learners
that use pmet (γ = 0.9 … 0.999), never from a copy of the env's formula: the one formula this
file writes down, the shaping potential, is checked against the env's rewards first."""

import gymnasium as gym
import numpy as np
import pytest
from pmet import _core

GAMMAS = (0.9, 0.95, 0.98, 0.99, 0.999)
MODES = {"sparse": dict(reward_mode="sparse"), "dense": dict(reward_mode="dense"), "goal": dict(obs_mode="goal")}
BUDGET = 20


def potential(d: float) -> float:
    """Φ(d) = −ln(1 + d/d₀), d the estimated RMS error (the info's ``estimated_rms_error``, the
    observation's item 11 in float64), m."""
    return -np.log1p(max(d, 0.0) / _core.SHAPING_SCALE)


def _failures(mode, n=3, **kw):
    """Snapshots of states from which a random push failed: (env, state, the failing action, the
    estimated error there), from random pushes on peanut; ``kw``: more env arguments."""
    env = gym.make("PMETPush-v0", max_pushes=BUDGET, max_episode_steps=BUDGET, **MODES[mode], **kw).unwrapped
    rng = np.random.default_rng(0)
    out = []
    for seed in range(200):
        _, info = env.reset(seed=seed)
        for _ in range(BUDGET):
            state, d = env.get_state(), float(info["estimated_rms_error"])
            a = rng.uniform(-1, 1, 2).astype(np.float32)
            _, r, term, trunc, info = env.step(a)
            if info.get("failure") and not info["is_success"]:
                out.append((env, state, a, d))
                break
            if term or trunc:
                break
        if len(out) >= n:
            return out
    raise AssertionError(f"{len(out)} failures in 200 random iterations")


def _stay(mode, d):
    """What a push that changes nothing earns at estimated error d: 0, or the dense shaping's
    (γₛ − 1)Φ(d)."""
    return (_core.DEFAULT_SHAPING_GAMMA - 1.0) * potential(d) if mode == "dense" else 0.0


def _try_value(env, state, gamma, mode, rng):
    """The discounted value of trying from ``state``: random pushes that do not fail (a
    continuation that fails is redrawn), the env's own rewards, and after the budget the value a
    bootstrapping learner gives never arriving, the estimate standing forever."""
    for _ in range(50):
        env.set_state(state)
        v, g = 0.0, 1.0
        for _ in range(BUDGET):
            _, r, term, trunc, info = env.step(rng.uniform(-1, 1, 2).astype(np.float32))
            v, g = v + g * r, g * gamma
            if term or trunc:
                break
        if info.get("failure"):
            continue
        if not term:
            v += g * _stay(mode, float(info["estimated_rms_error"])) / (1 - gamma)
        return v
    raise AssertionError("no continuation without a failure in 50 draws")


@pytest.mark.parametrize("mode", sorted(MODES))
def test_failing_is_worth_less_than_trying_for_every_discount(mode):
    rng = np.random.default_rng(1)
    for env, state, a, d in _failures(mode):
        env.set_state(state)
        _, r_fail, term, _, info = env.step(a)
        assert term and info["failure"] and info["failure_penalty"] == _core.FAILURE_REWARD == -1.0
        # the failing push: −1, plus in dense mode the shaping of an estimate that stands
        assert r_fail == pytest.approx(-1.0 + _stay(mode, d), abs=1e-12)
        for gamma in GAMMAS:
            never = _stay(mode, d) / (1 - gamma)  # never arriving from here, bootstrapped
            assert r_fail < never, (mode, gamma, r_fail, never)
            tried = _try_value(env, state, gamma, mode, rng)
            assert r_fail < tried, (mode, gamma, r_fail, tried)
    # without the penalty failing is worth exactly what never arriving is, not more
    off, state, a, d = _failures(mode, 1, failure_penalty=False)[0]
    off.set_state(state)
    _, r, _, _, info = off.step(a)
    assert info["failure"] and r == pytest.approx(_stay(mode, d), abs=1e-12)


def test_the_dense_shaping_is_potential_based():
    """Along a real trajectory, with the learner's discount equal to the shaping's, the
    discounted dense return is the sparse one plus γᵀΦ(s_T) − Φ(s_0): the shaping telescopes,
    so it changes no policy's ranking."""
    g = 0.97
    dense = gym.make("PMETPush-v0", reward_mode="dense", shaping_gamma=g, max_pushes=30).unwrapped
    sparse = gym.make("PMETPush-v0", reward_mode="sparse", max_pushes=30).unwrapped
    from pmet.agents import ManipulationMapAgent

    for seed in range(3):
        agent = ManipulationMapAgent.for_env(dense, seed=seed)
        od, info = dense.reset(seed=seed)
        sparse.reset(seed=seed)
        agent.reset_trial(info)
        d0, vd, vs, k = float(info["estimated_rms_error"]), 0.0, 0.0, 0
        while True:
            a = agent.act(od, info)
            od, rd, term, trunc, info = dense.step(a)
            _, rs, _, _, _ = sparse.step(a)
            agent.observe(od, rd, term, info)
            vd, vs, k = vd + g**k * rd, vs + g**k * rs, k + 1
            if term or trunc:
                break
        end = 0.0 if info["is_success"] else potential(float(info["estimated_rms_error"]))
        assert vd == pytest.approx(vs + g**k * end - potential(d0), abs=1e-9)
        assert info["is_success"] and rs == _core.SUCCESS_REWARD == 1.0  # the map arrives: +1, at its last push


def test_progress_is_rewarded_at_every_distance_down_to_the_goal():
    env = gym.make("PMETPush-v0", reward_mode="dense", max_pushes=50).unwrapped
    from pmet.agents import ManipulationMapAgent

    seen = []
    for seed in range(4):
        agent = ManipulationMapAgent.for_env(env, seed=seed)
        obs, info = env.reset(seed=seed)
        agent.reset_trial(info)
        for _ in range(50):
            before = float(info["estimated_rms_error"])
            obs, r, term, trunc, info = env.step(agent.act(obs, info))
            agent.observe(obs, r, term, info)
            if not term and info["estimated_rms_error"] <= before:
                seen.append(before)
                assert r > 0, (before, info["estimated_rms_error"], r)
            if term or trunc:
                break
    assert min(seen) < 0.002 and max(seen) > 0.02  # from centimetres to under 2 mm


def test_shaping_gamma_is_checked_and_the_version_exported():
    from pmet.errors import InvalidArgumentError

    for bad in (0.0, 1.5, "0.9", True):
        with pytest.raises(InvalidArgumentError, match="shaping_gamma"):
            gym.make("PMETPush-v0", shaping_gamma=bad)
    assert _core.REWARD_VERSION == 2 and 0.0 < _core.DEFAULT_SHAPING_GAMMA <= 1.0
    env = gym.make("PMETPush-v0").unwrapped
    assert env.args.shaping_gamma == _core.DEFAULT_SHAPING_GAMMA  # the documented default is the env's
