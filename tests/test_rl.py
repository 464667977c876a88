"""Smoke tests of the learners (pmet.learn): skipped unless Stable-Baselines3 is installed
(``pip install ".[rl]"``); a few hundred pushes each, about a minute in all."""

import json
import os
import subprocess
import sys

import pytest

pytest.importorskip("stable_baselines3")

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402
import torch  # noqa: E402
from pmet import cli, learn  # noqa: E402
from pmet.bench import learners  # noqa: E402
from pmet.envs import GROUND_TRUTH_KEYS  # noqa: E402
from pmet.errors import InvalidArgumentError  # noqa: E402
from pmet.evaluation.compare import paired_difference  # noqa: E402
from pmet.evaluation.report import seeds_table  # noqa: E402
from pmet.evaluation.results import scored_bytes  # noqa: E402
from pmet.evaluation.runner import evaluate  # noqa: E402
from pmet.learn import training as learn_train  # noqa: E402
from pmet.learn.vecenv import SB3VecEnv  # noqa: E402

TINY_PPO = dict(n_steps=128, batch_size=32, n_epochs=2)


def _keys(x):
    """The schema of a results document: nested keys (lists by their first element); a leaf
    by its type, integers and nulls alike (the ladder's push counts are null where a tolerance
    was never reached)."""
    if isinstance(x, dict):
        return {k: _keys(v) for k, v in x.items()}
    if isinstance(x, list) and x and isinstance(x[0], (dict, list)):
        return [_keys(x[0])]
    return "int or none" if x is None or type(x) is int else type(x).__name__


@pytest.fixture(scope="module")
def models(tmp_path_factory):
    d = tmp_path_factory.mktemp("rl")
    ppo = learn.train_ppo("peanut", 256, seed=3, out=str(d / "ppo"), report_every=0, **TINY_PPO)
    sac = learn.train_sac_her("peanut", 200, seed=3, out=str(d / "sac"), report_every=0, learning_starts=100)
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
    # the reward version, the normalization and the command are recorded; PPO keeps its
    # VecNormalize statistics beside the model, as JSON
    assert ppo["reward_version"] == sac["reward_version"] == 2 and ppo["normalize"] and not sac["normalize"]
    assert (d / "ppo" / "obs_normalization.json").exists() and not (d / "sac" / "obs_normalization.json").exists()
    assert ppo["shaping_gamma"] == 1.0 and sac["shaping_gamma"] is None and "command" in ppo
    assert ppo["features"] and not sac["features"] and learn.load_agent(str(d / "ppo")).features


def test_the_relative_features_resolve_the_last_millimetre():
    """PPO's appended features (pmet.learn.envs.relative_features): the goal's direction as a unit
    vector and its distance in logarithms, so 1 mm and 2 mm are as far apart as 1 cm and 2 cm."""
    from pmet.learn.envs import FEATURES, relative_features

    def obs(dx_mm, dy_mm, rms_mm=0.0, angle=0.0):
        x = np.zeros(12, np.float32)
        x[8:10] = [dx_mm / 10.0, dy_mm / 10.0]  # the scaled observation is in cm
        x[10], x[11] = angle, rms_mm / 10.0
        return x

    near, near2, far, far2 = (relative_features(obs(d, 0.0))[12:] for d in (1.0, 2.0, 10.0, 20.0))
    assert near.shape == (FEATURES,)
    assert np.allclose(near[:2], [1.0, 0.0], atol=2e-3)
    assert np.isclose(near2[2] - near[2], far2[2] - far[2], atol=1e-2) and np.isclose(
        near2[2] - near[2], np.log(2), atol=1e-2
    )
    up = relative_features(obs(0.0, -3.0, rms_mm=4.0, angle=-0.5))[12:]
    assert np.allclose(up[:2], [0.0, -1.0], atol=2e-3) and up[5] < -0.99 and up[3] > near[3]
    batch = np.stack([obs(1.0, 0.0), obs(0.0, -3.0, 4.0, -0.5)])
    assert np.array_equal(relative_features(batch)[:, 12:], np.stack([near, up]))  # a pure function, batched


def test_a_model_of_another_reward_version_is_refused_naming_both(models, tmp_path):
    import shutil

    d, _, _ = models
    old = tmp_path / "old"
    shutil.copytree(d / "ppo", old)
    meta = json.loads((old / "meta.json").read_text())
    meta["reward_version"] = 1
    (old / "meta.json").write_text(json.dumps(meta))
    with pytest.raises(InvalidArgumentError, match="reward version 1, and this pmet's env has reward version 2"):
        evaluate(f"sb3:{old}", "peanut", trials=1, iterations=1, progress=False)
    del meta["reward_version"]  # a model from before versions were recorded: version 1
    (old / "meta.json").write_text(json.dumps(meta))
    with pytest.raises(InvalidArgumentError, match="reward version 1"):
        evaluate(f"sb3:{old}", "peanut", trials=1, iterations=1, progress=False)


def test_sb3_agent_evaluates_through_the_cli_in_the_baseline_json_format(models, tmp_path):
    d, _, _ = models
    base = evaluate("manipulation_map", "peanut", trials=1, iterations=2, seed=1, max_pushes=4, progress=False)
    for name in ("ppo", "sac"):
        out = tmp_path / f"{name}.json"
        assert (
            cli.main(
                [
                    "eval",
                    "--agent",
                    f"sb3:{d / name}",
                    "--trials",
                    "1",
                    "--iterations",
                    "2",
                    "--seed",
                    "1",
                    "--max-pushes",
                    "4",
                    "--output",
                    str(out),
                    "--quiet",
                ]
            )
            == 0
        )
        doc = json.loads(out.read_text())
        ref = {k: v for k, v in base.items() if k not in ("wall_time", "final_map", "final_control_points")}
        ref = json.loads(json.dumps(ref))
        # a built-in agent's artifact has no path or hash (pmet's version names its code), a
        # model's has both: the same fields, of other types
        arts = [d_["provenance"].pop("agent_artifact") for d_ in (doc, ref)]
        assert set(arts[0]) == set(arts[1]) and arts[0]["kind"] == "path" and arts[1]["kind"] == "builtin"
        assert _keys(doc) == _keys(ref)
        assert doc["agent"] == f"sb3:{d / name}" and [r["seed"] for r in doc["runs"]] == [
            r["seed"] for r in base["runs"]
        ]
        assert all(it["pushes"] <= 4 for it in doc["runs"][0]["iterations"])
        assert paired_difference(doc, base)["ci95"][0] <= paired_difference(doc, base)["mean_difference"]
    # the same model gives the same file; its zip path works as well as its directory
    for name, spec in [("again", d / "sac"), ("zip", d / "sac" / "model.zip")]:
        cli.main(
            [
                "eval",
                "--agent",
                f"sb3:{spec}",
                "--trials",
                "1",
                "--iterations",
                "2",
                "--seed",
                "1",
                "--max-pushes",
                "4",
                "--output",
                str(tmp_path / f"{name}.json"),
                "--quiet",
            ]
        )
    # the same bytes but the provenance (whose command names the output file)
    again, first = (json.loads((tmp_path / f"{n}.json").read_text()) for n in ("again", "sac"))
    assert scored_bytes(again) == scored_bytes(first)
    assert (
        json.loads((tmp_path / "zip.json").read_text())["runs"]
        == json.loads((tmp_path / "sac.json").read_text())["runs"]
    )


def test_goal_model_sees_the_same_input_in_a_goal_mode_env(models):
    d, _, _ = models
    agent = learn.load_agent(str(d / "sac"))
    env = gym.make("PMETPush-v0", obs_mode="goal")
    obs, info = env.reset(seed=4)
    venv = gym.make("PMETPush-v0")
    vobs, _ = venv.reset(seed=4)
    assert np.array_equal(agent.act(obs, info), agent.act(vobs, info))
    with pytest.raises(InvalidArgumentError, match="continuous"):
        learn.load_agent(str(d / "ppo"), gym.make("PMETPush-v0", action_mode="discrete"))
    with pytest.raises(InvalidArgumentError, match="no file or directory"):
        evaluate(f"sb3:{d / 'missing'}", "peanut", trials=1, iterations=1, progress=False)
    (d / "empty").mkdir(exist_ok=True)
    with pytest.raises(InvalidArgumentError, match="no model"):
        evaluate(f"sb3:{d / 'empty'}", "peanut", trials=1, iterations=1, progress=False)


def test_same_seed_gives_the_same_model_and_results(models, tmp_path):
    d, _, _ = models
    learn.train_ppo("peanut", 256, seed=3, out=str(tmp_path / "ppo2"), report_every=0, **TINY_PPO)
    a = torch.load(_policy_pth(d / "ppo"), weights_only=True)
    b = torch.load(_policy_pth(tmp_path / "ppo2"), weights_only=True)
    assert all(torch.equal(a[k], b[k]) for k in a)
    assert (d / "ppo" / "curve.csv").read_text().split("\n")[1].split(",")[:5] == (
        tmp_path / "ppo2" / "curve.csv"
    ).read_text().split("\n")[1].split(",")[:5]
    r1 = evaluate(f"sb3:{d / 'ppo'}", "peanut", trials=1, iterations=1, seed=2, max_pushes=5, progress=False)
    r2 = evaluate(f"sb3:{tmp_path / 'ppo2'}", "peanut", trials=1, iterations=1, seed=2, max_pushes=5, progress=False)
    assert r1["runs"] == r2["runs"]


def test_training_in_another_process_gives_the_same_weights(models, tmp_path):
    """Determinism across processes: the same tiny PPO trained in a fresh interpreter has the
    same weights, bit for bit, as the `models` fixture's (torch promises this only for the same
    versions and machine, which is the case here; a digest copied from another machine is not)."""
    import subprocess
    import sys

    d, _, _ = models
    code = (
        "import pmet.learn as learn; "
        f"learn.train_ppo('peanut', 256, seed=3, out={str(tmp_path / 'ppo')!r}, report_every=0, **{TINY_PPO!r})"
    )
    subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, timeout=600)
    a = torch.load(_policy_pth(d / "ppo"), weights_only=True)
    b = torch.load(_policy_pth(tmp_path / "ppo"), weights_only=True)
    assert sorted(a) == sorted(b) and all(torch.equal(a[k], b[k]) for k in a)


def _policy_pth(d, tmp=None):
    import zipfile

    with zipfile.ZipFile(d / "model.zip") as z:
        z.extract("policy.pth", d / "unzipped")
    return d / "unzipped" / "policy.pth"


def test_training_wrappers_keep_the_truth_away_and_cut_trials():
    from pmet.envs import GROUND_TRUTH_KEYS

    record = learn.EpisodeTruth(1)
    env = learn.make_train_env("peanut", "goal", "sparse", max_pushes=1, record=record)
    obs, info = env.reset(seed=0)
    assert not set(GROUND_TRUTH_KEYS) & set(info)
    _, _, term, trunc, info = env.step(np.zeros(2, np.float32))
    # a one-push budget truncates in the task; the truth went to the record, not the info
    assert trunc and not set(GROUND_TRUTH_KEYS) & set(info) and "failure_penalty" in info
    assert record.finished[0] is not None and np.isfinite(record.finished[0]["min_error_m"])
    env = gym.make("PMETPush-v0", obs_mode="goal", max_pushes=1, max_episode_steps=1, trial_iterations=2)
    env = learn.ScaledObs(learn.WithholdTruth(env, learn.EpisodeTruth(1)))
    obs, info = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    # the scaled goals give the env's reward: a goal is reached by itself, not by another
    assert env.compute_reward(obs["achieved_goal"], obs["achieved_goal"], None) == 1.0
    assert env.compute_reward(obs["achieved_goal"], obs["desired_goal"], None) == 0.0
    trials = []
    for _ in range(3):
        env.step(np.zeros(2, np.float32))
        obs, info = env.reset()
        trials.append((info["trial"], info["iteration"]))
    assert trials[0][0] == trials[1][0] - 1 == trials[2][0] - 1, trials


def _weights(zip_path):
    import io
    import zipfile

    with zipfile.ZipFile(zip_path) as z:
        return torch.load(io.BytesIO(z.read("policy.pth")), weights_only=True)


def _same_weights(a, b):
    return a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)


TINY_VEC_PPO = dict(n_steps=64, batch_size=32, n_epochs=2)


def test_vector_env_training_is_deterministic_and_its_checkpoints_are_the_shorter_runs(tmp_path):
    # two runs of 512 pushes on 2 native envs with a checkpoint at 256, and a run of 256
    for name, pushes, checkpoints in [("a", 512, [256]), ("b", 512, [256]), ("short", 256, [])]:
        learn.train(
            "ppo",
            "peanut",
            pushes,
            seed=5,
            out=str(tmp_path / name),
            num_envs=2,
            checkpoints=checkpoints,
            report_every=0,
            params=TINY_VEC_PPO,
        )
    a, b = _weights(tmp_path / "a" / "model.zip"), _weights(tmp_path / "b" / "model.zip")
    assert _same_weights(a, b)
    assert (tmp_path / "a" / "curve.csv").read_text().split("\n")[1:] != []
    strip = lambda t: [row.rsplit(",", 1)[0] for row in t.split("\n")]  # noqa: E731  (wall time last)
    assert strip((tmp_path / "a" / "curve.csv").read_text()) == strip((tmp_path / "b" / "curve.csv").read_text())
    # the checkpoint at 256 pushes is the model a 256-push run ends with, and training moved on after it
    ck = _weights(tmp_path / "a" / "model-256.zip")
    assert _same_weights(ck, _weights(tmp_path / "short" / "model.zip"))
    assert not _same_weights(ck, a)
    meta = json.loads((tmp_path / "a" / "meta.json").read_text())
    assert meta["num_envs"] == 2 and meta["checkpoints"] == [256] and meta["pushes_done"] == 512
    # a checkpoint evaluates like any model
    r = evaluate(
        f"sb3:{tmp_path / 'a' / 'model-256.zip'}", "peanut", trials=1, iterations=1, max_pushes=3, progress=False
    )
    assert r["runs"][0]["iterations"][0]["pushes"] <= 3


def test_the_sb3_vec_env_follows_sb3_conventions():
    venv = SB3VecEnv(3, "peanut", "vector", "dense")
    venv.seed(7)
    obs = venv.reset()
    assert obs.shape == (3, 12) and venv.observation_space.contains(obs[0])
    ends = 0
    for _ in range(60):
        obs, rew, done, infos = venv.step(np.tile([1.0, 1.0], (3, 1)))  # long pushes at one place
        assert obs.shape == (3, 12) and rew.shape == (3,) and len(infos) == 3
        for i, (d, info) in enumerate(zip(done, infos)):
            assert not set(GROUND_TRUTH_KEYS) & set(info)  # the learner never gets the truth
            if d:
                ends += 1
                assert info["terminal_observation"].shape == (12,) and "episode" in info
                fin = venv.truth.finished[i]  # the truth is in the env's own records
                # a failure terminates (with its penalty), a success too; only the budget truncates
                failed = "failure" in info
                assert info["TimeLimit.truncated"] == (not fin["success"] and not failed)
                assert (info["failure_penalty"] < 0) == failed
    assert ends >= 3  # every env's 50-push limit (or a failure) ended an episode
    venv.close()
    goal = SB3VecEnv(2, "peanut", "goal", "sparse", success_tolerance=0.005)
    goal.seed(1)
    o = goal.reset()
    r = goal.env_method("compute_reward", o["achieved_goal"], o["achieved_goal"], [{}, {}], indices=[0])[0]
    assert r.shape == (2,) and np.all(r == 1)
    r = goal.env_method("compute_reward", o["achieved_goal"], o["desired_goal"], [{}, {}], indices=[0])[0]
    assert np.all(r == 0)


@pytest.mark.parametrize(
    "kw",
    [
        {},
        {"action_mode": "discrete"},
        {"obs_mode": "goal"},
        {"privileged": True},
        {"shape_points": 8},
        {"obs_mode": "goal", "action_mode": "discrete"},
    ],
)
def test_sb3_check_env_passes_without_warnings(kw):
    import warnings

    from stable_baselines3.common.env_checker import check_env

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(gym.make("PMETPush-v0", **kw).unwrapped)


def test_privileged_and_tqc_models_train_and_evaluate(tmp_path):
    learn.train(
        "ppo",
        "peanut",
        128,
        seed=1,
        out=str(tmp_path / "priv"),
        num_envs=2,
        privileged=True,
        report_every=0,
        params=TINY_VEC_PPO,
    )
    learn.train(
        "tqc-her",
        "peanut",
        200,
        seed=1,
        out=str(tmp_path / "tqc"),
        num_envs=2,
        success_tolerance=0.005,
        report_every=0,
        params=dict(learning_starts=110, batch_size=32),
    )
    for name in ("priv", "tqc"):
        r = evaluate(f"sb3:{tmp_path / name}", "peanut", trials=1, iterations=1, max_pushes=3, progress=False)
        assert r["runs"][0]["iterations"][0]["pushes"] <= 3
        # the privileged model is in the privileged lane: given the truth, and said so in its file
        assert r["privileged"] == (name == "priv")
        # it declares the trial seeds its training envs started from (train seed 1, 2 envs)
        assert learn.sb3_factory(str(tmp_path / name)).trained_trial_seeds == {1_000_001, 1_000_002}
    with pytest.raises(InvalidArgumentError, match="privileged"):
        learn.load_agent(str(tmp_path / "priv")).act(np.zeros(12, np.float32), {})  # no truth, no action
    meta = json.loads((tmp_path / "tqc" / "meta.json").read_text())
    assert meta["algo"] == "tqc-her" and meta["success_tolerance"] == 0.005 and meta["obs_mode"] == "goal"


def test_her_relabels_a_failure_with_its_penalty():
    # the HER buffer hands compute_reward each transition's failure_penalty, so a relabelled
    # failure costs what the env charged (SB3's own buffer would pass empty infos)
    venv = SB3VecEnv(2, "peanut", "goal", "sparse", max_pushes=4)
    model, _ = learn.make_model("tqc-her", venv, 0, 1000, dict(learning_starts=10, batch_size=8))
    buf = model.replay_buffer
    assert buf.copy_info_dict
    venv.seed(0)
    obs = venv.reset()
    infos = [{"failure_penalty": -1.0, "TimeLimit.truncated": False, "x": 1}, {"failure_penalty": 0.0}]
    buf.add(obs, obs, np.zeros((2, 2)), np.array([-1.0, 0.0]), np.array([True, False]), infos)
    assert buf.infos[0].tolist() == [
        {"failure_penalty": -1.0, "TimeLimit.truncated": False},
        {"failure_penalty": 0.0, "TimeLimit.truncated": False},
    ]
    a = obs["achieved_goal"]
    r = venv.env_method("compute_reward", a, a, buf.infos[0], indices=[0])[0]
    # relabelled onto the goal it reached: the success (+1) and the failure's own −1
    assert r.tolist() == [1.0 - 1.0, 1.0]
    venv.close()


@pytest.mark.parametrize("algo", ["tqc-her", "ppo"])
def test_continuing_a_run_gives_the_weights_of_one_uninterrupted_curriculum(algo, tmp_path):
    # two stages, 5 mm then 2 mm: once in one process (train_stages), once as two runs, the second
    # continued from the first's directory (--init-from); the same weights, bit for bit
    if algo == "tqc-her":
        params = dict(learning_starts=110, batch_size=16, buffer_size=400)
        stages = [(0.005, 160), (0.002, 160)]
    else:
        params = dict(TINY_VEC_PPO)
        stages = [(0.005, 128), (0.002, 128)]
    kw = dict(num_envs=2, report_every=0)
    metas = learn.train_stages(algo, stages, "peanut", seed=4, out=str(tmp_path / "one"), params=params, **kw)
    assert [m["success_tolerance"] for m in metas[-1]["stages"]] == [0.005, 0.002]
    (t1, p1), (t2, p2) = stages
    learn.train(algo, "peanut", p1, 4, str(tmp_path / "a"), success_tolerance=t1, params=params, **kw)
    m = learn.train(
        algo, "peanut", p2, 4, str(tmp_path / "b"), success_tolerance=t2, init_from=str(tmp_path / "a"), **kw
    )
    assert m["pushes_done"] == metas[-1]["pushes_done"] and m["stages"] == metas[-1]["stages"]
    for stage, other in (("stage-1", "a"), ("stage-2", "b")):
        a = torch.load(_policy_pth(tmp_path / "one" / stage), weights_only=True)
        b = torch.load(_policy_pth(tmp_path / other), weights_only=True)
        assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a), (algo, stage)
    # a continued HER run learns from rewards at its own tolerance: the buffer was relabelled
    if algo == "tqc-her":
        venv = SB3VecEnv(2, "peanut", "goal", "sparse", success_tolerance=t2)
        venv.seed(0)
        venv.reset()
        model, _ = learn_train._load_for_continuing(algo, str(tmp_path / "b"), venv, None)
        stored = model.replay_buffer.rewards[: model.replay_buffer.pos].copy()
        assert model.replay_buffer.pos == p1 // 2 + p2 // 2
        learn.relabel_buffer(model, venv)
        assert np.array_equal(stored, model.replay_buffer.rewards[: model.replay_buffer.pos])


def test_init_from_refuses_another_algo_and_a_missing_buffer(tmp_path, models):
    d, _, _ = models
    with pytest.raises(InvalidArgumentError, match="a ppo model, not tqc-her"):
        learn.train("tqc-her", "peanut", 64, 0, str(tmp_path / "x"), init_from=str(d / "ppo"), report_every=0)


def test_a_benchmark_over_seeds_reports_the_mean_the_range_and_each_seed(tmp_path):
    runs = [learners.LearnerRun("ppo", "ppo", (512,))]
    kw = dict(eval_seed=0, trials=1, iterations=2, out=str(tmp_path), docs=None, num_envs=2, progress=False)
    doc = learners.benchmark_learners("peanut", runs, seeds=[0, 1], **kw)
    a = doc["aggregates"]["ppo@512"]
    assert a["members"] == ["ppo@512/seed0", "ppo@512/seed1"] and doc["train_seeds"] == [0, 1]
    per = [doc["results"][m]["summary"]["pushes_to_goal"] for m in a["members"]]
    assert a["pushes_to_goal"]["per_seed"] == [round(p, 4) for p in per]
    assert a["pushes_to_goal"]["min"] <= a["pushes_to_goal"]["mean"] <= a["pushes_to_goal"]["max"]
    assert a["pushes_to_goal"]["mean"] == pytest.approx(np.mean(per), abs=1e-4)
    table = seeds_table(doc)
    assert "| ppo@512 (2) |" in table and set(doc["training"]) == {"ppo/seed0", "ppo/seed1"}
    # a table rebuilt from what is trained: seed 2 is left out, not trained, the rest evaluated again
    again = learners.benchmark_learners("peanut", runs, seeds=[0, 1, 2], trained_only=True, **kw)
    assert again["left_out"] == ["ppo/seed2"] and not (tmp_path / "ppo-seed2").exists()
    assert sorted(again["reused_models"]) == ["ppo/seed0", "ppo/seed1"]
    assert again["results"] == doc["results"] and again["aggregates"] == doc["aggregates"]


def test_bench_train_runs_both_sides(capsys):
    assert cli.main(["bench-train", "--num-envs", "2", "--pushes", "1024", "--chunk", "512"]) == 0
    assert "vector / single" in capsys.readouterr().out


def test_train_curriculum_writes_every_stage_and_the_curves(tmp_path):
    out = tmp_path / "cur"
    args = ["train-curriculum", "tqc-her", "--stages", "5:200,2:200", "--num-envs", "2", "--out", str(out)]
    assert cli.main(args) == 0
    for k in (1, 2):
        for f in ("model.zip", "replay_buffer.pkl", "curve.csv", "meta.json"):
            assert (out / f"stage-{k}" / f).exists()
    meta = json.loads((out / "stage-2" / "meta.json").read_text())
    assert [s["success_tolerance"] for s in meta["stages"]] == [0.005, 0.002] and meta["pushes_done"] == 400
    assert (out / "curves.png").stat().st_size > 0


def test_her_relabels_each_transition_under_its_own_tables_model():
    from pmet import _core
    from pmet.learn.envs import GOAL_SCALE
    from pmet.learn.vecenv import SB3VecEnv

    venv = SB3VecEnv(2, scenario="suite:train", obs_mode="goal", reward_mode="sparse", success_tolerance=0.005)
    venv.seed(3)
    venv.reset()
    assert venv.venv._batch.table(0) != venv.venv._batch.table(1)
    venv.step_async(np.zeros((2, 2)))
    obs, rewards, dones, infos = venv.step_wait()
    a = obs["achieved_goal"].astype(np.float64)
    models = [i["goal_model"] for i in infos]
    assert not np.array_equal(models[0], models[1])
    penalty = np.array([i["failure_penalty"] for i in infos])
    np.testing.assert_array_equal(venv.env_method("compute_reward", a, a, infos, indices=[0])[0], 1.0 + penalty)

    # goals turned about C's origin: find a turn that is within the tolerance on one table and
    # not on the other (their control points lie at different distances), and check that each
    # row is relabelled under its own table's model, not env 0's
    def turned(dth):
        g = a.copy()
        th = np.arctan2(a[:, 3], a[:, 2]) + dth
        g[:, 2], g[:, 3] = np.cos(th), np.sin(th)
        return g

    def under(model, g):
        return _core.goal_rewards_with(model, a / GOAL_SCALE, g / GOAL_SCALE)

    dth = next(
        t for t in np.linspace(0.01, 0.5, 200) if under(models[0], turned(t))[1] != under(models[1], turned(t))[1]
    )
    g = turned(dth)
    r = venv.env_method("compute_reward", a, g, infos, indices=[0])[0]
    np.testing.assert_array_equal(r, [under(models[k], g)[k] + penalty[k] for k in range(2)])
    assert r[1] - penalty[1] != under(models[0], g)[1]
    venv.close()


def test_her_keeps_each_transitions_table_model_for_relabelling():
    # on a split the buffer keeps the trial's goal_model, so that the goals HER relabels when
    # it samples are judged on the table the transition was taken on, not on env 0's
    venv = SB3VecEnv(2, scenario="suite:train", obs_mode="goal", reward_mode="sparse", success_tolerance=0.005)
    model, _ = learn.make_model("tqc-her", venv, 0, 1000, dict(learning_starts=10, batch_size=8))
    venv.seed(3)
    obs = venv.reset()
    venv.step_async(np.zeros((2, 2)))
    nxt, rewards, dones, infos = venv.step_wait()
    model.replay_buffer.add(obs, nxt, np.zeros((2, 2)), rewards, dones, infos)
    kept = model.replay_buffer.infos[0].tolist()
    for k in range(2):
        np.testing.assert_array_equal(kept[k]["goal_model"], infos[k]["goal_model"])
    assert not np.array_equal(kept[0]["goal_model"], kept[1]["goal_model"])
    venv.close()


@pytest.mark.parametrize("scenario", ["peanut", "suite:train"])
def test_the_goal_mode_stores_the_reward_her_would_relabel_it_with(scenario):
    # the goal mode stores what compute_reward gives for the reached goal (+1 there, from the
    # estimates), as HER relabels, not the vector env's own reward (from the truth)
    venv = SB3VecEnv(2, scenario=scenario, obs_mode="goal", reward_mode="sparse", success_tolerance=0.2)
    venv.seed(5)
    venv.reset()
    venv.step_async(np.array([[0.0, -1.0], [0.5, -1.0]]))  # the shortest pushes: within 20 cm of any goal
    obs, rewards, dones, infos = venv.step_wait()
    assert dones.all() and not any("failure" in i for i in infos)
    assert rewards.tolist() == [1.0, 1.0]
    reached = np.stack([i["terminal_observation"]["achieved_goal"] for i in infos])
    desired = np.stack([i["terminal_observation"]["desired_goal"] for i in infos])
    np.testing.assert_array_equal(rewards, venv.env_method("compute_reward", reached, desired, infos)[0])
    venv.close()


def test_a_shape_points_model_trains_on_a_split_and_evaluates_on_another(tmp_path):
    out = tmp_path / "shape"
    meta = learn.train(
        "tqc-her",
        "suite:train",
        160,
        seed=2,
        out=str(out),
        num_envs=2,
        success_tolerance=0.005,
        report_every=0,
        params=dict(learning_starts=100, batch_size=16),
        env_kwargs=dict(shape_points=8, num_tables=4),
    )
    assert meta["env_kwargs"] == {"shape_points": 8, "num_tables": 4}
    assert meta["obs_scale"][-16:] == [20.0] * 16
    agent = learn.load_agent(str(out))
    assert agent.shape_points == 8
    # the agent rebuilds the outline the training env observed from the trial's model
    env = gym.make("PMETPush-v0", scenario="suite:test", shape_points=8)
    obs, info = env.reset(seed=4)
    plain = gym.make("PMETPush-v0", scenario="suite:test")
    o12, info12 = plain.reset(seed=4)
    agent.reset_trial(info12)
    np.testing.assert_array_equal(o12, obs[:12])
    np.testing.assert_allclose(agent._shape, obs[12:], rtol=0, atol=1e-12)
    gs = np.array([20, 20, 1, 1], np.float32)  # the goal scale: positions in m × 20, cos and sin as they are
    a_full = agent.model.predict(
        {"observation": obs * agent.scale, "achieved_goal": obs[0:4] * gs, "desired_goal": obs[4:8] * gs},
        deterministic=True,
    )[0]
    np.testing.assert_allclose(agent.act(o12, info12), a_full, rtol=0, atol=1e-6)
    r = evaluate(f"sb3:{out}", "suite:test", trials=2, iterations=1, max_pushes=3, progress=False)
    assert [t["table"] for t in r["runs"]] == ["suite:test/0", "suite:test/1"]
    with pytest.raises(InvalidArgumentError, match="`env_kwargs`.*'obs_mode'"):
        learn.train("ppo", "peanut", 64, out=str(tmp_path / "bad"), env_kwargs={"obs_mode": "goal"})


@pytest.mark.parametrize("num_envs", [1, 2])
def test_an_angled_model_trains_acts_with_three_components_and_needs_the_angled_env(num_envs, tmp_path):
    out = tmp_path / "angled"
    meta = learn.train(
        "tqc-her",
        "suite@2:train",
        200,
        seed=1,
        out=str(out),
        num_envs=num_envs,
        success_tolerance=0.005,
        report_every=0,
        params=dict(learning_starts=120, batch_size=16),
        env_kwargs=dict(history=2, push_angles=True, num_tables=4),
    )
    from pmet import _core

    w = _core.HISTORY_WIDTH + 1
    assert meta["env_kwargs"] == {"history": 2, "push_angles": True, "num_tables": 4}
    assert len(meta["obs_scale"]) == 12 + 2 * w and meta["obs_scale"][12:15] == [1.0, 1.0, 1.0]
    agent = learn.load_agent(str(out))
    assert agent.push_angles and agent.history.width == w
    # the agent's input is the angled training env's scaled observation, its history rebuilt
    env = gym.make("PMETPushAngles-v0", scenario="suite@2:test", history=2)
    obs, info = env.reset(seed=3)
    agent.reset_trial(info)
    gs = np.array([20, 20, 1, 1], np.float32)
    for _ in range(3):
        a = agent.act(obs[:12], info)
        want = agent.model.predict(
            {"observation": obs * agent.scale, "achieved_goal": obs[0:4] * gs, "desired_goal": obs[4:8] * gs},
            deterministic=True,
        )[0]
        assert a.shape == (3,)
        np.testing.assert_allclose(a, want, rtol=0, atol=1e-6)
        obs, _, term, trunc, info = env.step(a)
        agent.observe(obs[:12], 0.0, term, info)
        np.testing.assert_allclose(agent.history.observation(), obs[12:], atol=2e-6)
        if term or trunc:
            break
    r = evaluate(f"sb3:{out}", "suite@2:test", trials=1, iterations=1, max_pushes=3, progress=False, push_angles=True)
    assert r["push_angles"] is True and "agent_error" not in r["runs"][0]
    with pytest.raises(InvalidArgumentError, match="push_angles=True.*--push-angles"):
        learn.load_agent(str(out), gym.make("PMETPush-v0", scenario="suite@2:test", history=2))
    from pmet.evaluation.runner import Sealing

    for mode in ("sealed", "in-process"):  # refused before any trial, sealed or not
        with pytest.raises(InvalidArgumentError, match="`push_angles` = False.*acts with 3 components.*--push-angles"):
            evaluate(f"sb3:{out}", "suite@2:test", 1, 1, 3, max_pushes=3, progress=False, sealing=Sealing(mode))
    for agent in (f"sb3:{out}", f"sb3:{out}/model.zip"):  # a directory, or a model file beside meta.json
        args = ["eval", "--agent", agent, "--scenario", "suite@2:test", "--tables", "1", "--iterations", "1"]
        r = subprocess.run([sys.executable, "-m", "pmet", *args], capture_output=True, text=True, cwd=tmp_path)
        assert r.returncode == 2 and "push_angles=True" in r.stderr and "--push-angles" in r.stderr
    args = ["sweep", "--agents", f"sb3:{out}", "--scenarios", "peanut", "--trials", "1", "--out", str(tmp_path / "s")]
    r = subprocess.run([sys.executable, "-m", "pmet", *args], capture_output=True, text=True, cwd=tmp_path)
    assert r.returncode == 2 and "--push-angles" in r.stderr
    if num_envs == 1:  # a continued run keeps the model's action space; a non-bool is named
        with pytest.raises(InvalidArgumentError, match="`init_from`.*push_angles=True.*push_angles=False"):
            learn.train(
                "tqc-her",
                "suite@2:train",
                50,
                seed=1,
                out=str(tmp_path / "c"),
                init_from=str(out),
                report_every=0,
                env_kwargs=dict(history=2, num_tables=4),
            )
        with pytest.raises(InvalidArgumentError, match=r"`env_kwargs\['push_angles'\]` = 'false'"):
            learn.train("tqc-her", "suite@2:train", 50, out=str(tmp_path / "d"), env_kwargs=dict(push_angles="false"))


def test_the_suite_learner_benchmark_trains_once_and_scores_held_out_tables(tmp_path, capsys):
    from pmet.bench.suite_learners import benchmark_suite_learners

    kw = dict(
        pushes=160,
        checkpoints=(120,),
        shape_points=4,
        num_envs=2,
        tables=2,
        iterations=1,
        out=str(tmp_path / "runs"),
        board=str(tmp_path / "board"),
    )
    doc = benchmark_suite_learners([3], docs=str(tmp_path / "docs"), **kw)
    s = doc["seeds"]["3"]
    assert [c["pushes"] for c in s["validation_curve"]] == [120, 160]
    assert set(s) >= {"test", "test-novel"} and doc["validation"]["seed"] == 1002
    files = sorted(os.listdir(tmp_path / "board"))  # the end on three splits; the checkpoint beside the runs
    assert len(files) == 3 and all(f.startswith("eval-sb3_") for f in files)
    assert len(os.listdir(tmp_path / "runs" / "curve")) == 1
    for f in ("suite_learners.json", "suite_learners.png", "suite_learners_training.png"):
        assert (tmp_path / "docs" / f).stat().st_size > 0
    # the trained run is reused, not trained again, and gives the same figures
    capsys.readouterr()
    again = benchmark_suite_learners([3], trained_only=True, **kw)
    assert "reusing" in capsys.readouterr().err
    assert again["seeds"] == doc["seeds"]
    assert benchmark_suite_learners([4], trained_only=True, **kw)["seeds"] == {}


def _as_saved_before_the_move(run_dir):
    """Rewrite a HER run's ``model.zip`` and ``replay_buffer.pkl`` as the code before the move
    saved them: their buffer class named ``pmet.rl_her.PenaltyHerReplayBuffer``."""
    import base64
    import pickle
    import sys
    import types
    import zipfile

    import cloudpickle
    from pmet.learn.her import PenaltyHerReplayBuffer

    old = types.ModuleType("pmet.rl_her")
    legacy = type("PenaltyHerReplayBuffer", (PenaltyHerReplayBuffer,), {"__module__": "pmet.rl_her"})
    old.PenaltyHerReplayBuffer = legacy
    sys.modules["pmet.rl_her"] = old
    try:
        z = run_dir / "model.zip"
        with zipfile.ZipFile(z) as f:
            files = {n: f.read(n) for n in f.namelist()}
        data = json.loads(files["data"])
        data["replay_buffer_class"][":serialized:"] = base64.b64encode(cloudpickle.dumps(legacy)).decode()
        files["data"] = json.dumps(data).encode()
        with zipfile.ZipFile(z, "w") as f:
            for n, b in files.items():
                f.writestr(n, b)
        rb = run_dir / "replay_buffer.pkl"
        buffer = pickle.loads(rb.read_bytes())
        buffer.__class__ = legacy
        rb.write_bytes(pickle.dumps(buffer, protocol=pickle.HIGHEST_PROTOCOL))
    finally:
        del sys.modules["pmet.rl_her"]


def test_a_her_run_saved_under_the_old_module_path_still_loads_and_continues(tmp_path):
    """Saved HER runs name their buffer class under ``pmet.rl_her``, a module that is gone: the
    loaders read them (``custom_objects`` for the zip, ``MOVED_MODULES`` for the buffer)."""
    import pickle

    from pmet.learn.her import PenaltyHerReplayBuffer

    params = dict(learning_starts=110, batch_size=16, buffer_size=400)
    kw = dict(num_envs=2, report_every=0, params=params)
    learn.train("tqc-her", "peanut", 160, 4, str(tmp_path / "a"), success_tolerance=0.005, **kw)
    _as_saved_before_the_move(tmp_path / "a")
    with pytest.raises(ModuleNotFoundError, match="pmet.rl_her"):  # the artifact names the old path
        pickle.loads((tmp_path / "a" / "replay_buffer.pkl").read_bytes())
    assert b"pmet.rl_her" in (tmp_path / "a" / "replay_buffer.pkl").read_bytes()
    agent = learn.load_agent(str(tmp_path / "a"))
    assert agent.act is not None
    venv = SB3VecEnv(2, "peanut", "goal", "sparse", success_tolerance=0.002)
    venv.seed(0)
    venv.reset()
    model, _ = learn_train._load_for_continuing("tqc-her", str(tmp_path / "a"), venv, None)
    assert type(model.replay_buffer) is PenaltyHerReplayBuffer and model.replay_buffer.pos == 80
    m = learn.train(
        "tqc-her", "peanut", 160, 4, str(tmp_path / "b"), init_from=str(tmp_path / "a"), num_envs=2, report_every=0
    )
    assert m["pushes_done"] == 320
    venv.close()


def test_a_shipped_model_scores_as_its_run_and_its_card_says_how_it_was_made(models, tmp_path):
    from pmet.learn.card import ship_model

    d, _, _ = models
    run = str(d / "ppo")
    first = evaluate(f"sb3:{run}", "peanut", 1, 2, 5, max_pushes=4, progress=False, output=str(tmp_path / "r.json"))
    card = ship_model(run, str(tmp_path / "ppo-tiny"), [str(tmp_path / "r.json")])
    assert sorted(os.listdir(tmp_path / "ppo-tiny")) == [
        "README.md",
        "meta.json",
        "model.zip",
        "obs_normalization.json",
    ]
    again = evaluate(f"sb3:{tmp_path / 'ppo-tiny'}", "peanut", 1, 2, 5, max_pushes=4, progress=False)
    assert again["runs"] == first["runs"]
    text = open(card).read()
    meta = json.load(open(d / "ppo" / "meta.json"))
    assert f"reward version {meta['reward_version']}" in text and f"{meta['pushes_budget']:,} pushes" in text
    assert f"{first['summary']['pushes_to_goal']:.2f}" in text and "| peanut | 5 | 1×2 |" in text
    # an evaluation of another model is refused, naming the file
    other = evaluate("random", "peanut", 1, 1, 5, max_pushes=2, progress=False, output=str(tmp_path / "o.json"))
    assert other["agent"] == "random"
    with pytest.raises(InvalidArgumentError, match="o.json.*not of this model"):
        ship_model(run, str(tmp_path / "x"), [str(tmp_path / "o.json")])


def test_every_shipped_learner_loads_and_its_cards_command_scores_it(tmp_path):
    """Each model in models/ loads, and the command its card gives to score it runs (shrunk to
    one trial of one iteration of one push): on a suite split the held-out tables, in the
    model's own action space."""
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    dirs = sorted(n for n in os.listdir(os.path.join(root, "models")) if os.path.isdir(os.path.join(root, "models", n)))
    assert dirs, "no shipped learner"
    shrink = {"--tables": "1", "--trials": "1", "--iterations": "1"}
    for n in dirs:
        learn.load_agent(os.path.join(root, "models", n))  # refuses a model of another reward version
        text = open(os.path.join(root, "models", n, "README.md")).read()
        (line,) = [x for x in text.splitlines() if x.startswith(f"pmet eval --agent sb3:models/{n} ")]
        argv = line.split()[1:]
        argv = [shrink.get(argv[i - 1], a) if i else a for i, a in enumerate(argv)]
        out = tmp_path / f"{n}.json"
        cwd = os.getcwd()
        os.chdir(root)  # the card's path is the repository's
        try:
            assert cli.main(argv + ["--max-pushes", "1", "--in-process", "--quiet", "--output", str(out)]) == 0, line
        finally:
            os.chdir(cwd)
        doc = json.load(open(out))
        assert doc["summary"]["pushes_made"] >= 1, n
        meta = json.load(open(os.path.join(root, "models", n, "meta.json")))
        assert bool(doc.get("push_angles")) == bool(meta.get("env_kwargs", {}).get("push_angles", False))


def test_the_forward_model_learns_a_known_push_law_and_is_deterministic():
    """:func:`pmet.learn.forward.fit_forward` on pushes whose motion per metre is a known smooth
    function of the features, with the map's error per push (Δ − ℓ·f, so short pushes count
    less): it recovers the law on fresh features, and the same data give the same weights."""
    from pmet.learn.forward import fit_forward

    rng = np.random.default_rng(0)

    def law(x):
        return np.column_stack([0.8 + 0.15 * np.tanh(x[:, 0]), 0.2 * x[:, 1] * x[:, 2], -1.5 * np.sin(x[:, 0])])

    x = rng.normal(size=(3000, 18))
    ell = rng.uniform(0.001, 0.03, size=3000)
    # noise on the displacement, not the rate: the rate of a short push is the noisiest
    y = law(x) + rng.normal(scale=1e-4, size=(3000, 3)) / ell[:, None]
    data = {"x": x, "length": ell, "y": y}
    a = fit_forward(data, ["synthetic"], hidden=(32, 32), steps=600, seed=3)
    b = fit_forward(data, ["synthetic"], hidden=(32, 32), steps=600, seed=3)
    assert all(np.array_equal(wa, wb) and np.array_equal(ba, bb) for (wa, ba), (wb, bb) in zip(a.layers, b.layers))
    fresh = rng.normal(size=(500, 18)) * 0.7
    err = a.predict(fresh) - law(fresh)
    spread = law(fresh).std(axis=0)
    assert np.all(np.sqrt((err**2).mean(axis=0)) < 0.2 * spread), (np.sqrt((err**2).mean(axis=0)), spread)
    # numpy inference is the torch network's forward pass
    net = torch.nn.Sequential(
        torch.nn.Linear(18, 32), torch.nn.Tanh(), torch.nn.Linear(32, 32), torch.nn.Tanh(), torch.nn.Linear(32, 3)
    ).double()
    with torch.no_grad():
        for m, (w, bias) in zip([net[0], net[2], net[4]], a.layers):
            m.weight.copy_(torch.tensor(w.T))
            m.bias.copy_(torch.tensor(bias))
        z = net(torch.tensor((fresh - a.x_mean) / a.x_scale)).numpy() * a.y_scale + a.y_mean
    assert np.allclose(np.clip(z, a.y_low, a.y_high), a.predict(fresh), atol=1e-9)


def test_train_prior_forward_trains_chooses_its_weight_and_evaluates(tmp_path):
    out = tmp_path / "fw.json"
    args = ["train-prior", "--kind", "forward", "--scenarios", "suite:train/0..1", "--trials", "1"]
    args += ["--iterations", "2", "--steps", "30", "--hidden", "8", "--validation-trials", "1"]
    args += ["--weights", "2,5", "--output", str(out), "--quiet"]
    assert cli.main(args) == 0
    d = json.loads(out.read_text())
    meta = d["meta"]
    assert d["kind"] == "forward" and d["weight"] in (2.0, 5.0) and meta["samples"] > 0
    assert [v["weight"] for v in meta["validation"]] == [2.0, 5.0] and meta["validation_seed"] == 1001
    assert meta["validation_scenarios"] == ["suite:validation"]
    r = evaluate(f"map_prior:{out}", "suite:test", 1, 2, seed=0, progress=False)
    assert r["summary"]["pushes_to_goal"] > 0


def test_dagger_clones_the_teacher_then_labels_the_students_own_states(tmp_path):
    """Round 0 pushes with the teacher alone, a β = 0 round with the student alone (the teacher
    only labels); the student evaluates as an ``sb3:`` agent with its outline and history, and
    declares its training trials; any number of workers gives the same weights."""
    from pmet.learn.dagger import train_dagger

    kw = dict(
        scenario="peanut", teacher="manipulation_map", rounds="2:1,1:0", shape_points=4, history=2, epochs=2, seed=1
    )
    meta = train_dagger(str(tmp_path / "a"), workers=1, progress=False, **kw)
    r0, r1 = meta["rounds"]
    assert r0["student_pushes"] == 0 and r1["student_pushes"] == r1["pushes"] > 0
    assert r1["dataset"] == r0["pushes"] + r1["pushes"] and meta["pushes_total"] == r1["dataset"]
    assert r0["collected"]["success"] > 0.5  # the teacher's pushes reach the goal
    assert len(meta["trained_trial_seeds"]) == 3 and meta["env_kwargs"]["history"] == 2
    for f in ("model.zip", "obs_normalization.json", "model-r0.zip", "model-r1.zip", "meta.json"):
        assert (tmp_path / "a" / f).exists()
    agent = learn.load_agent(str(tmp_path / "a"))
    assert agent.history.capacity == 2 and agent.shape_points == 4 and agent.features
    assert agent.trained_trial_seeds == frozenset(meta["trained_trial_seeds"])
    doc = evaluate(
        f"sb3:{tmp_path / 'a'}", "peanut", 1, 2, 0, max_pushes=3, progress=False, output=str(tmp_path / "e.json")
    )
    assert doc["summary"]["pushes_made"] >= 1
    from pmet.learn.card import ship_model

    text = open(ship_model(str(tmp_path / "a"), str(tmp_path / "shipped"), [str(tmp_path / "e.json")])).read()
    assert "A DAgger policy" in text and "| teacher | `manipulation_map`" in text
    assert f"| 1 | 1 | 0 | {r1['pushes']:,} | {r1['pushes']:,} |" in text  # round 1: every push the student's
    assert sorted(os.listdir(tmp_path / "shipped")) == ["README.md", "meta.json", "model.zip", "obs_normalization.json"]
    # a round chosen on validation ships as the model, its budget that round's
    r0_eval = str(tmp_path / "e0.json")
    evaluate(f"sb3:{tmp_path / 'a'}/model-r0.zip", "peanut", 1, 2, 0, max_pushes=3, progress=False, output=r0_eval)
    with pytest.raises(InvalidArgumentError, match="not of this model"):  # the final model's evaluation
        ship_model(str(tmp_path / "a"), str(tmp_path / "r0"), [str(tmp_path / "e.json")], checkpoint="r0")
    text = open(ship_model(str(tmp_path / "a"), str(tmp_path / "r0"), [r0_eval], checkpoint="r0")).read()
    m0 = json.load(open(tmp_path / "r0" / "meta.json"))
    assert m0["pushes_total"] == r0["pushes"] and len(m0["rounds"]) == 1 and len(m0["rounds_run"]) == 2
    assert len(m0["trained_trial_seeds"]) == 2 and "the student of round 0, chosen on validation" in text
    assert (tmp_path / "r0" / "model.zip").read_bytes() == (tmp_path / "a" / "model-r0.zip").read_bytes()
    again = evaluate(f"sb3:{tmp_path / 'r0'}", "peanut", 1, 2, 0, max_pushes=3, progress=False)
    assert again["runs"] == json.load(open(r0_eval))["runs"]
    with pytest.raises(InvalidArgumentError, match="`checkpoint` = 'r7'"):
        ship_model(str(tmp_path / "a"), str(tmp_path / "r7"), [], checkpoint="r7")
    train_dagger(str(tmp_path / "b"), workers=2, progress=False, **kw)
    wa = learn.load_model(str(tmp_path / "a"))[0].policy.state_dict()
    wb = learn.load_model(str(tmp_path / "b"))[0].policy.state_dict()
    assert all(torch.equal(wa[k], wb[k]) for k in wa)


def test_a_dagger_student_of_the_trials_evidence_keeps_it_through_training_loading_and_its_card(tmp_path):
    """With ``evidence`` = m the student's input has the trial's evidence at m places (4 numbers
    each, after the observation and outline, before the features) in training, as the loaded
    ``sb3:`` agent rebuilds it; its meta and card say so."""
    from pmet.learn.card import ship_model
    from pmet.learn.dagger import input_size, train_dagger

    out = tmp_path / "ev"
    kw = dict(scenario="peanut", teacher="manipulation_map", rounds="2:1,1:0", shape_points=4, history=0, epochs=1)
    meta = train_dagger(str(out), workers=1, progress=False, evidence=4, **kw)
    assert meta["evidence"] == 4 and input_size(4, 0, 4) == 12 + 8 + 16 + 6
    agent = learn.load_agent(str(out))
    assert agent.evidence.points == 4 and agent.model.observation_space.shape == (input_size(4, 0, 4),)
    norm = json.load(open(out / "obs_normalization.json"))
    assert len(norm["obs_mean"]) == input_size(4, 0, 4)
    assert max(norm["obs_mean"][20 + 3 : 36 : 4]) > 0  # round 0's pushes gave evidence at some place
    doc = evaluate(f"sb3:{out}", "peanut", 1, 2, 0, max_pushes=3, progress=False, output=str(tmp_path / "e.json"))
    assert doc["summary"]["pushes_made"] >= 1
    card = open(ship_model(str(out), str(tmp_path / "shipped"), [str(tmp_path / "e.json")])).read()
    assert "history 0, the whole trial as evidence at 4 places, the relative features" in card
    with pytest.raises(InvalidArgumentError, match=r"`evidence` = -1"):
        train_dagger(str(tmp_path / "bad"), progress=False, evidence=-1, **kw)


def test_dagger_compares_the_outline_position_around_the_outline():
    """The ±1 ends of the outline position are one point: a prediction across them costs the
    distance around, not across; the length is compared as it is, and leaving ±1 costs."""
    from pmet.learn.dagger import wrapped_loss

    def loss(p, t):
        return float(wrapped_loss(torch.tensor([p], dtype=torch.float64), torch.tensor([t], dtype=torch.float64)))

    assert loss([-0.99, 0.0], [0.99, 0.0]) == pytest.approx(0.02**2)
    assert loss([0.0, 0.0], [0.99, 0.0]) == pytest.approx(0.99**2)
    assert loss([0.5, -0.5], [0.5, 0.5]) == pytest.approx(1.0)
    assert loss([1.1, 0.0], [1.0, 0.0]) == pytest.approx(0.1**2 + 0.1**2)


def test_evidence_dropout_shows_the_fit_the_trials_start_in_the_evidence_columns_only():
    """With evidence dropout p, about a share p of the fitted inputs have their evidence columns
    (where the agent puts the evidence) replaced by the normalized trial start, raw zeros; the
    other columns, and the other inputs, are what the data holds. Without it nothing changes."""
    from pmet.learn.dagger import Dropout, check_dropout, evidence_columns, fit, input_size
    from pmet.learn.models import SB3Agent

    lo, hi = evidence_columns(4, 2, 3)
    agent = SB3Agent(None, "vector", shape_points=4, history=2, evidence=3, features=True)
    agent.evidence._record(np.array([0.25, 0.5]), np.array([0.001, 0.0, 0.01]))
    x0 = np.asarray(agent.inputs(np.linspace(0.1, 0.5, 12).astype(np.float32)))
    assert len(x0) == input_size(4, 2, 3) and hi - lo == 12
    np.testing.assert_array_equal(x0[lo:hi], agent.evidence.observation())

    class Recorder(torch.nn.Module):
        def __init__(self):
            super().__init__()
            self.w, self.seen = torch.nn.Parameter(torch.zeros(2)), []

        def get_distribution(self, xb):
            self.seen.append(xb.clone())
            return type("D", (), {"distribution": type("N", (), {"mean": self.w.expand(len(xb), 2)})()})()

    rng = np.random.default_rng(0)
    x = rng.normal(1.0, 1.0, (4000, hi + 3)).astype(np.float32)
    mean, std = x.mean(axis=0), x.std(axis=0) + 0.1
    z = np.clip((x - mean) / std, -10, 10)
    start = -mean[lo:hi] / std[lo:hi]
    assert check_dropout(0.0, 4, 2, 3) is None and check_dropout(0.5, 4, 2, 3) == Dropout(lo, hi, 0.5)
    for p, want in ((0.0, 0.0), (0.5, 0.5)):
        policy, g, plain = Recorder(), np.random.default_rng(1), np.random.default_rng(1)
        fit(policy, x, np.zeros((len(x), 2)), (mean, std), 1, 4000, 1e-3, g, check_dropout(p, 4, 2, 3))
        plain.permutation(len(x))  # what one epoch draws without dropout: the minibatch order only
        if not p:  # no dropout draws nothing more, so earlier runs keep their bits
            assert g.bit_generator.state == plain.bit_generator.state
        (seen,) = [s.numpy() for s in policy.seen]
        dropped = np.all(np.isclose(seen[:, lo:hi], start, atol=1e-5), axis=1)
        assert abs(dropped.mean() - want) < 0.03
        rows = {tuple(np.round(r, 4)) for r in np.delete(z, range(lo, hi), axis=1)}
        assert {tuple(np.round(r, 4)) for r in np.delete(seen, range(lo, hi), axis=1)} == rows
        kept = {tuple(np.round(r, 4)) for r in seen[~dropped]}
        assert kept <= {tuple(np.round(r, 4)) for r in z}


def test_train_dagger_refuses_a_bad_evidence_dropout_naming_it(tmp_path):
    from pmet.learn.dagger import train_dagger

    kw = dict(scenario="peanut", teacher="manipulation_map", rounds="1:1", shape_points=4, history=0, epochs=1)
    for p, evidence, says in ((1.0, 4, "in \\[0, 1\\)"), (-0.1, 4, "in \\[0, 1\\)"), (0.5, 0, "`evidence` = 0")):
        with pytest.raises(InvalidArgumentError, match=f"`evidence_dropout` = {p}.*{says}"):
            train_dagger(str(tmp_path / "bad"), progress=False, evidence=evidence, evidence_dropout=p, **kw)
    assert not (tmp_path / "bad").exists()


@pytest.mark.parametrize(
    "rounds, says", [("5:0.5", "first round's beta must be 1"), ("5", "is not TRIALS:BETA"), ("0:1", "trials >= 1")]
)
def test_train_dagger_refuses_bad_rounds_naming_them(rounds, says, capsys):
    with pytest.raises(SystemExit) as e:
        cli.main(["train-dagger", "--rounds", rounds, "--out", "/nonexistent/x"])
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert "rounds" in err and rounds in err and says in err


def _goal_inputs_of_a_trial(shape_points: int):
    """A suite trial's first observation and public info, and the goal- and vector-mode inputs
    (the latter with the features, as DAgger's student sees them) that :class:`SB3Agent` builds."""
    from pmet.envs.push import split_truth
    from pmet.learn.models import SB3Agent

    env = gym.make("PMETPush-v0", scenario="suite:train")
    obs, info = env.reset(seed=11)
    public, _ = split_truth(info)
    goal = SB3Agent(None, "goal", shape_points=shape_points)
    vec = SB3Agent(None, "vector", shape_points=shape_points, features=True)
    for a in (goal, vec):
        a.reset_trial(public)
    return goal.inputs(obs), vec.inputs(obs)


def test_demonstrations_are_the_goal_observation_a_goal_model_is_given():
    from pmet.learn.demos import goal_demonstrations

    goal, vec = _goal_inputs_of_a_trial(4)
    got = goal_demonstrations(np.stack([vec, vec]), 4)
    assert sorted(got) == sorted(goal)
    for k in goal:
        np.testing.assert_array_equal(got[k][1], goal[k])
    with pytest.raises(InvalidArgumentError, match="shape"):
        goal_demonstrations(np.stack([vec]), 5)


def _demo_tqc(tmp_path, **kw):
    from pmet.learn.tqcfd import DemoTQC

    venv = learn_train.make_venv("tqc-her", "peanut", 1, env_kwargs={"shape_points": 4})
    params = dict(learning_starts=50, batch_size=32, **kw)
    model, _ = learn.make_model("tqc-her", venv, 5, 1000, params, cls=DemoTQC)
    return model, venv


def test_demo_tqc_clones_the_teachers_actions_and_saves_as_a_plain_tqc(tmp_path):
    from sb3_contrib import TQC

    model, venv = _demo_tqc(tmp_path)
    obs = venv.reset()
    rng = np.random.default_rng(0)
    rows = []
    for _ in range(64):  # states of the env, and a teacher that is a known function of them
        rows.append({k: v[0] for k, v in obs.items()})
        obs, *_ = venv.step(rng.uniform(-1, 1, (1, 2)).astype(np.float32))
    demo_obs = {k: np.stack([r[k] for r in rows]) for k in rows[0]}
    teacher = np.stack([np.tanh(demo_obs["observation"][:, 0]), np.tanh(demo_obs["observation"][:, 1])], 1)
    model.set_demonstrations(demo_obs, teacher)

    def error():
        with torch.no_grad():
            pred = model.actor({k: torch.as_tensor(v) for k, v in demo_obs.items()}, deterministic=True).numpy()
        return float(np.mean(np.sum((pred - teacher) ** 2, axis=1)))

    before = error()
    for _ in range(300):
        loss, kept = model._clone_step(32)
        assert kept == 1.0  # no Q filter: every row counts
    assert error() < 0.2 * before
    model.save(tmp_path / "m.zip")
    from stable_baselines3.common.buffers import DictReplayBuffer

    no_buffer = {"replay_buffer_class": DictReplayBuffer, "replay_buffer_kwargs": {}, "buffer_size": 1}
    plain = TQC.load(tmp_path / "m.zip", device="cpu", custom_objects=no_buffer)
    o = {k: v[:5] for k, v in demo_obs.items()}
    np.testing.assert_array_equal(plain.predict(o, deterministic=True)[0], model.predict(o, deterministic=True)[0])
    assert not any(k.startswith("_demo") for k in plain.__dict__)


def test_the_q_filter_clones_only_where_the_critic_rates_the_teacher_higher(tmp_path):
    model, venv = _demo_tqc(tmp_path, bc_weight=2.0, q_filter=True)
    obs = venv.reset()
    demo_obs = {k: np.repeat(v, 8, axis=0) for k, v in obs.items()}
    teacher = np.tile(np.array([[0.5, -0.5]], np.float32), (8, 1))
    model.set_demonstrations(demo_obs, teacher)
    o = {k: torch.as_tensor(v) for k, v in demo_obs.items()}
    with torch.no_grad():
        pred = model.actor(o, deterministic=True)
        better = (model.critic(o, torch.as_tensor(teacher)).mean() > model.critic(o, pred).mean()).item()
    np.random.seed(0)
    loss, kept = model._clone_step(16)
    assert kept == float(better)  # one state: every row is kept, or none
    assert (loss > 0) == better


def test_demo_tqc_without_demonstrations_learns_as_tqc_does():
    from sb3_contrib import TQC

    weights = []
    for cls in (TQC, learn_train.demo_class()):
        venv = learn_train.make_venv("tqc-her", "peanut", 1, env_kwargs={"shape_points": 4})
        model, _ = learn.make_model("tqc-her", venv, 7, 1000, dict(learning_starts=50, batch_size=32), cls=cls)
        venv.seed(3)
        model.learn(120)
        weights.append(torch.cat([p.detach().flatten() for p in model.actor.parameters()]))
    assert torch.equal(weights[0], weights[1])


def test_a_curriculum_from_demonstrations_counts_their_pushes_and_continues_with_them(tmp_path):
    from pmet.learn.demos import DemoSettings, collect_demonstrations
    from pmet.learn.models import model_trial_seeds

    out = tmp_path / "fd"
    demos = collect_demonstrations(DemoSettings(1, teacher="manipulation_map"), "peanut", 2, 4)
    with pytest.raises(InvalidArgumentError, match="demos.*shape_points=5"):
        learn.train_stages(
            "tqc-her", [(0.005, 100)], "peanut", 2, str(out), env_kwargs={"shape_points": 5}, demos=demos
        )
    with pytest.raises(InvalidArgumentError, match="demos.*not sac-her"):
        learn.train_stages(
            "sac-her", [(0.005, 100)], "peanut", 2, str(out), env_kwargs={"shape_points": 4}, demos=demos
        )
    metas = learn.train_stages(
        "tqc-her",
        [(0.005, 150), (0.002, 100)],
        "peanut",
        seed=2,
        out=str(out),
        num_envs=2,
        report_every=0,
        params=dict(learning_starts=110, batch_size=32),  # after the first episodes end (HER samples them)
        env_kwargs={"shape_points": 4},
        demos=demos,
    )
    for m in metas:
        d = m["demonstrations"]
        assert d["trials"] == 1 and d["harness_seed"] == 4902 and d["pushes"] > 0
        assert m["pushes_with_demonstrations"] == m["pushes_done"] + d["pushes"]
        assert m["hyperparameters"]["bc_weight"] == 1.0 and m["hyperparameters"]["q_filter"] is False
    assert len(model_trial_seeds(metas[-1])) == 3  # two training envs and the demonstrated trial
    from pmet.learn.card import model_card

    card = model_card("fd", metas[-1], [], "0" * 64)
    assert f"| demonstrations | {metas[-1]['demonstrations']['pushes']:,} pushes of `manipulation_map`" in card
    assert f"the budget is {metas[-1]['pushes_with_demonstrations']:,} pushes" in card
    with np.load(out / "stage-2" / "demonstrations.npz") as z:
        assert z["actions"].shape == (metas[0]["demonstrations"]["pushes"], 2)
        assert z["observation"].shape[1] == 12 + 8
    more = learn.train(
        "tqc-her",
        "peanut",
        60,
        seed=2,
        out=str(tmp_path / "more"),
        num_envs=2,
        success_tolerance=0.001,
        init_from=str(out / "stage-2"),
        env_kwargs={"shape_points": 4},
        report_every=0,
    )
    assert more["demonstrations"] == metas[-1]["demonstrations"] and (tmp_path / "more" / "demonstrations.npz").exists()
    assert model_trial_seeds(more) == model_trial_seeds(metas[-1])
    (out / "stage-2" / "demonstrations.npz").unlink()
    with pytest.raises(InvalidArgumentError, match="init_from.*demonstrations.npz"):
        learn.train(
            "tqc-her",
            "peanut",
            60,
            seed=2,
            out=str(tmp_path / "again"),
            num_envs=2,
            init_from=str(out / "stage-2"),
            env_kwargs={"shape_points": 4},
            report_every=0,
        )


@pytest.mark.parametrize(
    "extra, says",
    [
        (["tqc-her", "--bc-weight", "2"], "--bc-weight needs --demos"),
        (["tqc-her", "--q-filter"], "--q-filter needs --demos"),
        (["sac-her", "--demos", "4"], "--demos is for tqc-her, not sac-her"),
        (["tqc-her", "--demos", "4", "--history", "2"], "--demos has no history"),
        (["tqc-her", "--demos", "4", "--teacher", "map_config:/nonexistent.json"], "nonexistent.json"),
        (["tqc-her", "--workers", "2"], "--workers needs --demos"),
        (["tqc-her", "--demos", "4", "--num-tables", "3"], "not --num-tables 3"),
        (["tqc-her", "--demos", "4", "--teacher", "greedy_true_state_reference"], "a privileged agent"),
    ],
)
def test_train_curriculum_refuses_demonstration_options_that_do_not_fit(extra, says, capsys):
    with pytest.raises(SystemExit) as e:
        cli.main(["train-curriculum", *extra, "--out", "/nonexistent/x"])
    assert e.value.code == 2 and says in capsys.readouterr().err
