"""Smoke tests of the learners (pmet.rl): skipped unless Stable-Baselines3 is installed
(``pip install ".[rl]"``); a few hundred pushes each, about a minute in all."""

import json

import pytest

pytest.importorskip("stable_baselines3")

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402
import torch  # noqa: E402

from pmet import cli, rl  # noqa: E402
from pmet.errors import InvalidArgumentError  # noqa: E402
from pmet.evaluate import evaluate, paired_difference  # noqa: E402

TINY_PPO = dict(n_steps=128, batch_size=32, n_epochs=2)


def _keys(x):
    """The schema of a results document: nested keys (lists by their first element)."""
    if isinstance(x, dict):
        return {k: _keys(v) for k, v in x.items()}
    if isinstance(x, list) and x and isinstance(x[0], (dict, list)):
        return [_keys(x[0])]
    return type(x).__name__ if x is not None else "none"


@pytest.fixture(scope="module")
def models(tmp_path_factory):
    d = tmp_path_factory.mktemp("rl")
    ppo = rl.train_ppo("peanut", 256, seed=3, out=str(d / "ppo"), report_every=0, **TINY_PPO)
    sac = rl.train_sac_her("peanut", 200, seed=3, out=str(d / "sac"), report_every=0, learning_starts=100)
    return d, ppo, sac


def test_both_trainers_write_model_curve_and_metadata(models):
    d, ppo, sac = models
    for name, meta, obs_mode in [("ppo", ppo, "vector"), ("sac", sac, "goal")]:
        for f in ("model.zip", "curve.csv", "meta.json"):
            assert (d / name / f).exists()
        m = json.loads((d / name / "meta.json").read_text())
        assert m["obs_mode"] == obs_mode and m["seed"] == 3 and m["train_env_seed"] == 1_000_003
        assert m["pushes_done"] >= m["pushes_budget"] and m["wall_time_s"] > 0 and "torch" in m["versions"]
        rows = (d / name / "curve.csv").read_text().splitlines()
        assert rows[0].startswith("pushes_total,episode,return,pushes,success") and len(rows) > 2
    assert ppo["pushes_done"] == 256 and sac["pushes_done"] == 200


def test_sb3_agent_evaluates_through_the_cli_in_the_baseline_json_format(models, tmp_path):
    d, _, _ = models
    base = evaluate("manipulation_map", "peanut", trials=1, iterations=2, seed=1, max_pushes=4, progress=False)
    for name in ("ppo", "sac"):
        out = tmp_path / f"{name}.json"
        assert cli.main(["eval", "--agent", f"sb3:{d / name}", "--trials", "1", "--iterations", "2", "--seed", "1",
                         "--max-pushes", "4", "--output", str(out), "--quiet"]) == 0
        doc = json.loads(out.read_text())
        ref = {k: v for k, v in base.items() if k not in ("wall_time", "final_map", "final_control_points")}
        assert _keys(doc) == _keys(json.loads(json.dumps(ref)))
        assert doc["agent"] == f"sb3:{d / name}" and [r["seed"] for r in doc["runs"]] == [r["seed"] for r in base["runs"]]
        assert all(it["pushes"] <= 4 for it in doc["runs"][0]["iterations"])
        assert paired_difference(doc, base)["ci95"][0] <= paired_difference(doc, base)["mean_difference"]
    # the same model gives the same file; its zip path works as well as its directory
    for name, spec in [("again", d / "sac"), ("zip", d / "sac" / "model.zip")]:
        cli.main(["eval", "--agent", f"sb3:{spec}", "--trials", "1", "--iterations", "2", "--seed", "1",
                  "--max-pushes", "4", "--output", str(tmp_path / f"{name}.json"), "--quiet"])
    assert (tmp_path / "again.json").read_bytes() == (tmp_path / "sac.json").read_bytes()
    assert json.loads((tmp_path / "zip.json").read_text())["runs"] == json.loads((tmp_path / "sac.json").read_text())["runs"]


def test_goal_model_sees_the_same_input_in_a_goal_mode_env(models):
    d, _, _ = models
    agent = rl.load_agent(str(d / "sac"))
    env = gym.make("PMETPush-v0", obs_mode="goal")
    obs, info = env.reset(seed=4)
    venv = gym.make("PMETPush-v0")
    vobs, _ = venv.reset(seed=4)
    assert np.array_equal(agent.act(obs, info), agent.act(vobs, info))
    with pytest.raises(InvalidArgumentError, match="continuous"):
        rl.load_agent(str(d / "ppo"), gym.make("PMETPush-v0", action_mode="discrete"))
    with pytest.raises(InvalidArgumentError, match="no model"):
        evaluate(f"sb3:{d / 'missing'}", "peanut", trials=1, iterations=1, progress=False)


def test_same_seed_gives_the_same_model_and_results(models, tmp_path):
    d, _, _ = models
    rl.train_ppo("peanut", 256, seed=3, out=str(tmp_path / "ppo2"), report_every=0, **TINY_PPO)
    a = torch.load(_policy_pth(d / "ppo"), weights_only=True)
    b = torch.load(_policy_pth(tmp_path / "ppo2"), weights_only=True)
    assert all(torch.equal(a[k], b[k]) for k in a)
    assert (d / "ppo" / "curve.csv").read_text().split("\n")[1].split(",")[:5] == \
        (tmp_path / "ppo2" / "curve.csv").read_text().split("\n")[1].split(",")[:5]
    r1 = evaluate(f"sb3:{d / 'ppo'}", "peanut", trials=1, iterations=1, seed=2, max_pushes=5, progress=False)
    r2 = evaluate(f"sb3:{tmp_path / 'ppo2'}", "peanut", trials=1, iterations=1, seed=2, max_pushes=5, progress=False)
    assert r1["runs"] == r2["runs"]


def _policy_pth(d, tmp=None):
    import zipfile

    with zipfile.ZipFile(d / "model.zip") as z:
        z.extract("policy.pth", d / "unzipped")
    return d / "unzipped" / "policy.pth"


def test_training_wrappers_turn_failures_into_truncations_and_cut_trials():
    class Failing(gym.Env):
        observation_space = gym.spaces.Box(-1, 1, (1,))
        action_space = gym.spaces.Box(-1, 1, (1,))

        def reset(self, *, seed=None, options=None):
            return np.zeros(1, np.float32), {}

        def step(self, action):
            return np.zeros(1, np.float32), -1.0, True, False, {"failure": "object_left_workspace", "is_success": False}

    _, _, term, trunc, _ = rl.FailureAsTruncation(Failing()).step(np.zeros(1))
    assert trunc and not term
    env = gym.make("PMETPush-v0", obs_mode="goal", max_episode_steps=1)
    env = rl.ScaledObs(rl.NewTrialEvery(rl.FailureAsTruncation(env), iterations=2))
    obs, info = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    # the scaled goals give the env's reward: a goal is reached by itself, not by another
    assert env.compute_reward(obs["achieved_goal"], obs["achieved_goal"], None) == 0.0
    assert env.compute_reward(obs["achieved_goal"], obs["desired_goal"], None) == -1.0
    trials = []
    for _ in range(3):
        env.step(np.zeros(2, np.float32))
        obs, info = env.reset()
        trials.append((info["trial"], info["iteration"]))
    assert trials[0][0] == trials[1][0] - 1 == trials[2][0] - 1, trials
