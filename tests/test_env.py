"""PMETPush-v0 through Gymnasium: checker, vector envs, determinism, errors, snapshots, pickling."""

import json
import pickle
import subprocess
import sys
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from pmet.envs import PMETPushEnv
from pmet.errors import InvalidArgumentError, ScenarioError


@pytest.mark.parametrize(
    "kw",
    [
        {},
        {"action_mode": "discrete"},
        {"obs_mode": "goal"},
        {"obs_mode": "goal", "action_mode": "discrete"},
        {"privileged": True, "reward_mode": "dense", "render_mode": "rgb_array"},
    ],
)
def test_gymnasium_check_env_passes_without_warnings(kw):
    env = gym.make("PMETPush-v0", **kw)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped)


def test_make_by_string_entry_point_without_import():
    code = "import gymnasium as gym; e = gym.make('pmet:PMETPush-v0'); o, i = e.reset(seed=3); print(e.spec.max_episode_steps, o.shape)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert out == ["50", "(12,)"]


def test_step_types_and_info():
    env = gym.make("PMETPush-v0")
    obs, info = env.reset(seed=0)
    assert obs.dtype == np.float32 and env.observation_space.contains(obs)
    assert info["trial"] == 1 and info["iteration"] == 1 and info["model"].control_points.shape[1] == 2
    obs, r, term, trunc, info = env.step(np.array([0.3, 0.2], np.float32))
    # the sparse reward (version 2): 0 for a push that neither succeeds nor fails
    assert type(r) is float and r == 0.0 and not term and type(term) is bool and type(trunc) is bool
    assert info["pushes"] == 1 and info["push"]["contact_found"] and info["push"]["status"] == "ok"
    assert info["estimate_error"] < 1e-3, "localization keeps the estimate within 1 mm"
    # next iteration keeps the object where it is
    pose = info["true_pose"]
    obs, info = env.reset()
    assert info["iteration"] == 2 and np.allclose(info["true_pose"], pose)


def test_success_is_scored_on_ground_truth():
    env = gym.make("PMETPush-v0").unwrapped
    obs, info = env.reset(seed=4)
    # a goal where M truly is: success by the 1 mm criterion, before any push
    obs, info = env.reset(options={"goal": tuple(info["true_pose"])})
    assert info["is_success"] and info["true_max_error"] < 1e-9
    # a goal 5 mm away is not
    obs, info = env.reset(options={"goal": tuple(info["true_pose"] + [0.005, 0, 0])})
    assert not info["is_success"] and abs(info["true_max_error"] - 0.005) < 1e-9


def test_async_vector_env_over_make():
    envs = gym.vector.AsyncVectorEnv([lambda: gym.make("PMETPush-v0") for _ in range(2)])
    try:
        obs, info = envs.reset(seed=[1, 2])
        assert obs.shape == (2, 12)
        obs, r, term, trunc, info = envs.step(envs.action_space.sample())
        assert r.shape == (2,) and np.all(r == 0.0)
    finally:
        envs.close()


_ROLLOUT = """
import json, sys, numpy as np, gymnasium as gym, pmet
env = gym.make("PMETPush-v0", max_episode_steps=1000)
obs, info = env.reset(seed=11)
rng = np.random.default_rng(0)
out = [obs.tobytes().hex()]
for t in range(STEPS):
    obs, r, term, trunc, info = env.step(rng.uniform(-1, 1, 2).astype(np.float32))
    out.append([obs.tobytes().hex(), float(r).hex(), term, json.dumps({k: (v.tolist() if hasattr(v, "tolist") else v) for k, v in info.items() if k != "model"}, sort_keys=True)])
    if term or trunc:
        obs, info = env.reset()
        out.append(obs.tobytes().hex())
print(json.dumps(out))
"""


def test_seeded_rollout_is_identical_across_processes():
    code = _ROLLOUT.replace("STEPS", "200")
    runs = [
        subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
        for _ in range(2)
    ]
    assert runs[0] == runs[1] and len(json.loads(runs[0])) > 200


def test_bad_input_is_a_clear_error_and_the_env_survives():
    env = gym.make("PMETPush-v0").unwrapped
    env.reset(seed=0)
    for bad, match in [
        (np.array([np.nan, 0.0]), "finite"),
        (np.array([1.5, 0.0]), r"\[-1, 1\]"),
        (np.zeros(3), "shape"),
        (np.array([np.inf, 0.0]), "finite"),
    ]:
        with pytest.raises(InvalidArgumentError, match=match):
            env.step(bad)
    with pytest.raises(InvalidArgumentError, match="options"):
        env.reset(options={"goal_pose": (0, 0, 0)})
    with pytest.raises(InvalidArgumentError, match="options.goal"):
        env.reset(options={"goal": (0.0, float("nan"), 0.0)})
    with pytest.raises(ScenarioError, match="unknown scenario"):
        gym.make("PMETPush-v0", scenario="no-such-table")
    with pytest.raises(InvalidArgumentError, match="action_mode"):
        gym.make("PMETPush-v0", action_mode="joystick")
    d = gym.make("PMETPush-v0", action_mode="discrete").unwrapped
    d.reset(seed=0)
    with pytest.raises(InvalidArgumentError, match="length bin"):
        d.step(np.array([0, 60]))
    # still usable
    obs, r, term, trunc, info = env.step(np.array([0.0, 0.0], np.float32))
    assert info["pushes"] == 1


def test_snapshot_restore_and_pickle_continue_bit_identically():
    env = gym.make("PMETPush-v0").unwrapped
    env.reset(seed=5)
    env.step(np.array([0.1, 0.1], np.float32))
    snap = env.get_state()
    blob = pickle.dumps(env)
    a = [env.step(np.array([x, 0.3], np.float32))[0] for x in (-0.5, 0.4)]
    env.set_state(snap)
    b = [env.step(np.array([x, 0.3], np.float32))[0] for x in (-0.5, 0.4)]
    c_env = pickle.loads(blob)
    c = [c_env.step(np.array([x, 0.3], np.float32))[0] for x in (-0.5, 0.4)]
    for x, y, z in zip(a, b, c):
        assert x.tobytes() == y.tobytes() == z.tobytes()


@pytest.mark.parametrize("mode", ["continuous", "discrete"])
def test_pickling_replays_resets_and_steps_in_order_and_keeps_16_bytes_a_step(mode):
    env = gym.make("PMETPush-v0", action_mode=mode).unwrapped
    act = (
        (lambda x: np.array([x, 0.3], np.float32))
        if mode == "continuous"
        else (lambda x: np.array([int(40 * (x + 1)), 9]))
    )
    env.reset(seed=2)
    env.step(act(0.1))
    env.reset()  # the next iteration, unseeded
    env.step(act(-0.6))
    env.step(act(0.7))
    env.reset(options={"new_trial": True})
    env.step(act(0.2))
    assert len(env._replay.actions) == 2 * 4 and len(env._replay.resets) == 3
    twin = pickle.loads(pickle.dumps(env))
    for x in (-0.2, 0.5):
        a, b = env.step(act(x)), twin.step(act(x))
        assert (
            a[0].tobytes() == b[0].tobytes()
            and a[1] == b[1]
            and a[4]["estimated_pose"].tobytes() == b[4]["estimated_pose"].tobytes()
        )
    env.reset(seed=3)  # a seeded reset forgets what came before
    assert len(env._replay.actions) == 0 and len(env._replay.resets) == 1


def test_a_pickle_with_the_old_event_list_still_loads():
    env = gym.make("PMETPush-v0").unwrapped
    env.reset(seed=4)
    env.step(np.array([0.2, 0.1], np.float32))
    env.reset()
    old = {
        "kwargs": env._kwargs,
        "np_random": None,
        "history": [
            ("reset", (4, False, None, None)),
            ("step", (float(np.float32(0.2)), float(np.float32(0.1)))),
            ("reset", (None, False, None, None)),
        ],
    }
    twin = PMETPushEnv.__new__(PMETPushEnv)
    twin.__setstate__(old)
    a, b = env.step(np.array([-0.3, 0.4], np.float32)), twin.step(np.array([-0.3, 0.4], np.float32))
    assert (
        a[0].tobytes() == b[0].tobytes() and a[4]["trial"] == b[4]["trial"] and a[4]["iteration"] == b[4]["iteration"]
    )


def test_render_rgb_array():
    env = gym.make("PMETPush-v0", render_mode="rgb_array", width=200, height=160)
    env.reset(seed=0)
    img = env.render()
    assert img.shape == (160, 200, 3) and img.dtype == np.uint8
    # the object (brown) and the goal (green) are drawn
    assert (np.abs(img.astype(int) - [196, 150, 100]).sum(axis=2) < 30).sum() > 200
    assert ((img[..., 1] > 120) & (img[..., 0] < 80)).sum() > 20


def test_human_render_mode_without_pygame_names_the_pmet_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "pygame", None)  # import pygame raises ImportError
    with pytest.raises(gym.error.DependencyNotInstalled, match=r'pip install "pmet\[human\]"'):
        gym.make("PMETPush-v0", render_mode="human")
    # the other render modes are unaffected
    assert type(gym.make("PMETPush-v0", render_mode="rgb_array").unwrapped) is PMETPushEnv


def test_compute_reward_is_vectorised():
    env = gym.make("PMETPush-v0", obs_mode="goal").unwrapped
    obs, info = env.reset(seed=0)
    a = np.stack([obs["desired_goal"], obs["achieved_goal"]])
    d = np.stack([obs["desired_goal"], obs["desired_goal"]])
    r = env.compute_reward(a, d, [info, info])
    assert r.shape == (2,) and r[0] == 1.0 and r[1] == 0.0


def test_seed_and_compute_reward_misuse_are_clear_errors():
    env = gym.make("PMETPush-v0", obs_mode="goal").unwrapped
    with pytest.raises(InvalidArgumentError, match="reset"):
        env.compute_reward(np.zeros(4), np.zeros(4), {})
    with pytest.raises(InvalidArgumentError, match="`seed`"):
        env.reset(seed=-1)
    obs, info = env.reset(seed=2)
    assert info["trial"] == 1


def test_the_task_contract_comes_from_rust():
    from pmet import _core
    from pmet.agents import MAX_PUSH, MIN_PUSH
    from pmet.sim import NOT_EXECUTED

    assert (MIN_PUSH, MAX_PUSH, _core.LENGTH_BINS) == (0.0005, 0.030, 60)
    assert set(NOT_EXECUTED) == {"out_of_workspace", "lineup_blocked", "no_contact"}
    assert set(NOT_EXECUTED) < set(_core.PUSH_STATUSES) and "ok" in _core.PUSH_STATUSES
    env = gym.make("PMETPush-v0", action_mode="discrete").unwrapped
    assert env.action_space.nvec[1] == _core.LENGTH_BINS
    goal = gym.make("PMETPush-v0", obs_mode="goal").unwrapped
    assert goal.observation_space["desired_goal"].high.tolist() == _core.GOAL_HIGH


@pytest.mark.parametrize("scenario", ["peanut", "kidney", "suite:train", "suite:test-novel"])
def test_the_trial_model_gives_the_shape_points_the_observation_appends(scenario):
    # an agent in an env without shape_points rebuilds them from info["model"]; the same
    # points, up to float32 rounding of a coordinate that is zero by construction
    env = gym.make("PMETPush-v0", scenario=scenario, shape_points=12)
    for seed in range(3):
        obs, info = env.reset(seed=seed)
        pts = info["model"].shape_points(12)
        assert pts.shape == (12, 2)
        np.testing.assert_allclose(obs[12:], pts.ravel().astype(np.float32), rtol=0, atol=1e-12)
        # the first point is where C's positive x axis leaves the outline
        assert pts[0, 0] > 0 and abs(pts[0, 1]) < 1e-12
    env.close()


def test_a_lost_localization_starts_a_new_trial_at_the_next_reset():
    """After an iteration that ends with the localization lost, the estimate is known to be
    wrong: the next reset starts a new trial (a fresh acquisition, handed to the agent as
    ``info["model"]``) rather than a new goal from that estimate. The case: random pushes of
    ``default_rng(14)`` on ``suite:test-novel/14``, seed 14, lose the localization at the third
    push."""
    env = gym.make("PMETPush-v0", scenario="suite:test-novel/14")
    rng = np.random.default_rng(14)
    _, info = env.reset(seed=14)
    assert info["trial"] == 1 and "model" in info
    for _ in range(50):
        _, _, terminated, truncated, info = env.step(rng.uniform(-1, 1, 2).astype(np.float32))
        if terminated or truncated:
            break
    assert info["failure"].startswith("lost: "), info.get("failure")
    assert info["trial"] == 1 and info["pushes"] == 3
    _, info = env.reset()
    assert info["trial"] == 2 and info["iteration"] == 1 and "model" in info
    # the new trial starts from its own acquisition, not from the lost estimate
    assert info["estimate_error"] < 1e-9
    # and a further reset continues that trial
    _, info = env.reset()
    assert info["trial"] == 2 and info["iteration"] == 2 and "model" not in info
