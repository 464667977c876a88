"""A score that cannot be gamed: the ground truth stays with the scorer on every evaluation
path, a privileged lane apart, training seeds refused, and losing the object never pays."""

import json
import os
import sys

import gymnasium as gym
import numpy as np
import pytest
from pmet.agents import agent_seed, privileged
from pmet.agents.registry import AgentSpecError
from pmet.envs import GROUND_TRUTH_KEYS
from pmet.errors import InvalidArgumentError
from pmet.evaluation.runner import evaluate

HERE = os.path.dirname(os.path.abspath(__file__))
SPY = os.path.join(HERE, "agents", "spy.py") + ":make"


def pmet_cli(*args, cwd):
    import subprocess

    return subprocess.run(
        [sys.executable, "-c", "import sys; from pmet.cli import main; sys.exit(main(sys.argv[1:]))", *args],
        cwd=cwd,
        capture_output=True,
        text=True,
        env={**os.environ, "PMET_SPY_SEED": "3"},
    )


def test_the_ground_truth_keys_come_from_rust():
    from pmet import _core

    assert GROUND_TRUTH_KEYS == tuple(_core.GROUND_TRUTH_KEYS)
    assert set(GROUND_TRUTH_KEYS) == {"is_success", "true_max_error", "true_pose", "estimate_error"}
    # every one of them is in the env's info, where a training loop may read it
    _, info = gym.make("PMETPush-v0").reset(seed=0)
    assert set(GROUND_TRUTH_KEYS) <= set(info)


def test_the_spy_sees_no_truth_in_pmet_evaluate():
    doc = evaluate(SPY, "peanut", trials=3, iterations=2, seed=3, max_pushes=8, progress=False)
    # the spy ran every path: success or not, failure or truncation, the scoring had the truth
    outcomes = {i["outcome"] for r in doc["runs"] for i in r["iterations"]}
    assert outcomes and doc["privileged"] is False
    assert all("final_error_mm" in i for r in doc["runs"] for i in r["iterations"])


def test_the_spy_sees_no_truth_through_the_cli(tmp_path):
    common = ["--trials", "2", "--iterations", "2", "--max-pushes", "6", "--seed", "3", "--quiet"]
    r = pmet_cli("eval", "--agent", SPY, *common, "--output", "r.json", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    r = pmet_cli("compare", SPY, "manipulation_map", *common, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    r = pmet_cli("sweep", "--agents", f"{SPY},random", "--seeds", "3", "--out", "sw", *common[:-3], cwd=tmp_path)
    assert r.returncode == 0, r.stderr


def test_an_old_two_argument_factory_is_refused_with_what_changed():
    with pytest.raises(AgentSpecError, match="AgentContext"):
        evaluate(lambda env, seed: None, "peanut", trials=1, iterations=1, progress=False)


def test_the_agent_seed_is_one_way_and_its_own():
    seeds = [agent_seed(s) for s in range(1000)]
    assert len(set(seeds)) == 1000 and all(0 <= s < 2**63 for s in seeds)
    assert agent_seed(0) == agent_seed(0) and agent_seed(0) not in range(1000)


# a privileged agent's truth: the ground-truth keys and a snapshot of the simulation
PRIVILEGED_TRUTH = set(GROUND_TRUTH_KEYS) | {"simulation"}


def test_a_privileged_agent_gets_the_truth_apart_and_is_ranked_apart(tmp_path):
    seen = []

    class Oracle:
        def reset_trial(self, info, truth):
            assert not set(GROUND_TRUTH_KEYS) & set(info)
            seen.append(set(truth))

        def act(self, obs, info, truth):
            assert not set(GROUND_TRUTH_KEYS) & set(info) and set(truth) == PRIVILEGED_TRUTH
            return np.zeros(2, np.float32)

        def observe(self, obs, reward, terminated, info, truth):
            seen.append(set(truth))

    @privileged
    def make(ctx):
        return Oracle()

    doc = evaluate(make, "peanut", trials=1, iterations=1, max_pushes=2, progress=False)
    assert doc["privileged"] is True and seen and all(s == PRIVILEGED_TRUTH for s in seen)
    from pmet.evaluation.report import summary_table

    honest = evaluate("random", "peanut", trials=1, iterations=1, max_pushes=2, progress=False)
    rows = summary_table([doc, honest]).splitlines()[2:]
    assert rows[0].startswith("| random") and "(privileged)" in rows[1]


def test_declared_training_seeds_are_refused():
    def make(ctx):
        from pmet.agents import RandomAgent

        return RandomAgent.for_context(ctx)

    make.trained_trial_seeds = {7 * 10_007 + 1}
    with pytest.raises(InvalidArgumentError, match="trained on"):
        evaluate(make, "peanut", trials=2, iterations=1, seed=7, progress=False)
    evaluate(make, "peanut", trials=1, iterations=1, seed=7, max_pushes=2, progress=False)  # trial 1 is fine


# -- a relabelled failure costs what the env charged ---------------------------------------------
# (the discounted values of failing against trying, in every reward mode: tests/test_reward.py)


def test_a_relabelled_failure_costs_what_the_env_charged():
    env = gym.make("PMETPush-v0", obs_mode="goal", max_pushes=20, max_episode_steps=20)
    rng = np.random.default_rng(1)
    for seed in range(200):
        obs, _ = env.reset(seed=seed)
        while True:
            obs, r, term, trunc, info = env.step(rng.uniform(-1, 1, 2).astype(np.float32))
            if term or trunc:
                break
        if info.get("failure"):
            break
    assert info.get("failure"), "no failure in 200 random iterations"
    u = env.unwrapped
    a = obs["achieved_goal"]
    # HER relabels the failed step with its own achieved goal: +1 for "reaching" it, −1 for the failure
    assert info["failure_penalty"] == -1.0
    assert u.compute_reward(a, a, info) == 1.0 + info["failure_penalty"] == 0.0
    assert r == u.compute_reward(a, obs["desired_goal"], info) == -1.0
    batch = u.compute_reward(np.stack([a, a]), np.stack([a, a]), np.array([info, {}], dtype=object))
    assert batch.tolist() == [0.0, 1.0]
    off = gym.make("PMETPush-v0", failure_penalty=False).unwrapped
    with pytest.raises(InvalidArgumentError, match="failure_penalty"):
        gym.make("PMETPush-v0", failure_penalty="yes")
    assert off.max_pushes == 50


def test_the_budget_truncates_in_every_front():
    env = gym.make("PMETPush-v0", max_pushes=3, max_episode_steps=3)
    env.reset(seed=0)
    for k in range(3):
        _, _, term, trunc, _ = env.step(np.array([0.0, -1.0], np.float32))  # 0.5 mm pushes
        if term:
            pytest.skip("the object reached the goal by chance")
    assert trunc
    raw = gym.make("PMETPush-v0").unwrapped  # no TimeLimit: the task itself truncates at 50
    raw.reset(seed=0)
    trunc = False
    for _ in range(50):
        _, _, term, trunc, _ = raw.step(np.array([0.0, -1.0], np.float32))
        if term:
            pytest.skip("ended early")
    assert trunc
    with pytest.raises(InvalidArgumentError, match="max_pushes"):
        gym.make("PMETPush-v0", max_pushes=0)
    venv = gym.make_vec("PMETPush-v0", num_envs=2, vectorization_mode="vector_entry_point", max_episode_steps=2)
    venv.reset(seed=0)
    venv.step(np.zeros((2, 2)))
    _, _, term, trunc, _ = venv.step(np.zeros((2, 2)))
    assert np.all(trunc | term)


# -- the server withholds the truth ------------------------------------------------------------


def test_the_server_withholds_the_truth_and_records_it(tmp_path):
    from pmet.envs.remote import RemoteEnv, ServerProcess
    from pmet.errors import PermissionDeniedError, ServerError

    log = tmp_path / "truth.jsonl"
    with ServerProcess(withhold_truth=True, truth_log=str(log)) as srv:
        env = RemoteEnv(srv.url, "PMETPush-v0", max_episode_steps=5)
        iid = env.instance_id
        _, info = env.reset(seed=3)
        assert not set(GROUND_TRUTH_KEYS) & set(info) and "model" in info
        for _ in range(2):
            _, _, _, _, info = env.step(np.array([0.0, 0.0], np.float32))
            assert not set(GROUND_TRUTH_KEYS) & set(info)
        # a 403 is its own class, still a ServerError for code that catches those
        with pytest.raises(PermissionDeniedError, match="403.*withholds the ground truth"):
            RemoteEnv(srv.url, "PMETPush-v0", privileged=True)
        assert issubclass(PermissionDeniedError, ServerError)
        render = RemoteEnv(srv.url, "PMETPush-v0", render_mode="rgb_array")
        render.reset(seed=0)
        with pytest.raises(PermissionDeniedError, match="403.*rendering"):
            render.render()
        env.close()
        render.close()
    lines = [json.loads(x) for x in log.read_text().splitlines()]
    mine = [x for x in lines if x["instance_id"] == iid]
    assert [x["event"] for x in mine] == ["reset", "step", "step"]
    assert all(set(GROUND_TRUTH_KEYS) <= set(x) for x in mine)
    # the record is the local env's truth, bit for bit
    local = gym.make("PMETPush-v0", max_pushes=5, max_episode_steps=5)
    _, li = local.reset(seed=3)
    assert np.allclose(li["true_pose"], [mine[0]["true_pose"][k] for k in ("x", "y", "theta")], rtol=0, atol=0)


def test_behaviour_clones_and_continued_models_declare_their_trials():
    from pmet.learn.models import model_trial_seeds

    # a behaviour clone learned from its dataset's trials; an old model from its envs' seeds
    assert model_trial_seeds({"dataset_trial_seeds": [40028, 40029]}) == {40028, 40029}
    assert model_trial_seeds({"train_env_seed": 1_000_000, "num_envs": 2}) == {1_000_000, 1_000_001}
    assert model_trial_seeds({"trained_trial_seeds": [5], "train_env_seed": 9}) == {5}


def test_a_local_evaluation_refuses_training_seeds_before_any_trial_runs():
    ran = []

    def make(ctx):
        from pmet.agents import RandomAgent

        ran.append(ctx.seed)
        return RandomAgent.for_context(ctx)

    make.trained_trial_seeds = {7 * 10_007 + 2}
    with pytest.raises(InvalidArgumentError, match=r"trial 3\)"):
        evaluate(make, "peanut", trials=3, iterations=1, seed=7, max_pushes=2, progress=False)
    assert ran == []  # refused up front, not after two trials
