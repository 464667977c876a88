"""The table suite (docs/suite.md): deterministic tables, valid and acquirable, disjoint splits,
a novel family outside train's range, and the env, the vector env, the server and the
evaluation drawing from a split."""

import hashlib
import json
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pmet
import pytest
from pmet.errors import InvalidArgumentError
from pmet.suite import INFO, SPLITS, VERSION, parse, split_of, table

N_TABLES = 200


def _geometry_and_support(sc):
    """A table's object without its name and description: what makes two tables the same."""
    return json.dumps(sc["object"], sort_keys=True)


@pytest.fixture(scope="module")
def tables():
    """The first 200 tables of every split."""
    return {s: [table(s, i) for i in range(N_TABLES)] for s in SPLITS}


def test_a_table_is_the_same_bytes_in_another_process():
    code = "import json, pmet; print(json.dumps(pmet.load_scenario('suite:test/17'), sort_keys=True))"
    out = [
        subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout for _ in "ab"
    ]
    assert out[0] == out[1]
    assert json.loads(out[0]) == pmet.load_scenario("suite:test/17")


def test_the_first_200_tables_of_every_split_validate_and_acquire(tables):
    for split, ts in tables.items():
        for i, t in enumerate(ts):
            assert t["name"] == f"suite:{split}/{i}" and t["split"] == split and t["index"] == i
            # validated again from its plain form, as a user's saved file would be
            assert pmet.load_scenario(t["scenario"]) == t["scenario"]
        # generation checks the acquisition; check a sample independently, at another seed
        for t in ts[:: N_TABLES // 5]:
            sim = pmet.Sim(t["scenario"], seed=12345)
            acq = sim.acquire()
            assert acq.model.control_points.shape[0] >= 3


def test_the_splits_index_spaces_are_disjoint(tables):
    seen = {}
    for split, ts in tables.items():
        for t in ts:
            key = _geometry_and_support(t["scenario"])
            assert key not in seen, f"{t['name']} is also {seen.get(key)}"
            seen[key] = t["name"]


def test_test_novel_lies_outside_train_on_the_concavity(tables):
    train = [t["measures"]["concavity"] for t in tables["train"]]
    novel = [t["measures"]["concavity"] for t in tables["test-novel"]]
    assert max(train) < INFO["concavity_train_max"] <= INFO["concavity_novel_min"] <= min(novel)
    assert {t["family"] for t in tables["test-novel"]} == {"crescent"}
    assert "crescent" not in {t["family"] for s in ("train", "validation", "test") for t in tables[s]}


def test_no_table_is_too_round_to_turn(tables):
    spreads = [t["measures"]["moment_spread"] for ts in tables.values() for t in ts]
    assert min(spreads) >= INFO["min_moment_spread"]


def test_every_training_family_is_drawn_in_each_split(tables):
    for s in ("train", "validation", "test"):
        assert {t["family"] for t in tables[s]} == {"peanut", "kidney", "ellipse", "fourier"}


def test_the_oracle_sample_covers_every_family():
    from test_oracle import SUITE_SAMPLE

    fams = {table(*parse(n))["family"] for n in SUITE_SAMPLE}
    assert fams == {"peanut", "kidney", "ellipse", "fourier", "crescent"}


def test_names_and_bad_input():
    assert parse("suite:test-novel/3") == ("test-novel", 3)
    assert split_of("suite:train") == "train" and split_of("suite:train/2") is None and split_of("peanut") is None
    for bad in ("suite:nope", "suite:train/x", "suite:train/-1"):
        with pytest.raises(InvalidArgumentError, match="scenario"):
            parse(bad)
    with pytest.raises(InvalidArgumentError, match="split is many tables"):
        pmet.load_scenario("suite:train")
    with pytest.raises(InvalidArgumentError, match="split"):
        gym.make("PMETPush-v0", scenario="suite:tran")
    with pytest.raises(InvalidArgumentError, match="num_tables"):
        gym.make("PMETPush-v0", scenario="peanut", num_tables=3)
    with pytest.raises(InvalidArgumentError, match="num_tables"):
        gym.make("PMETPush-v0", scenario="suite:train", num_tables=0)


def test_the_env_draws_a_table_per_trial_from_the_first_k():
    env = gym.make("PMETPush-v0", scenario="suite:train", num_tables=3, trial_iterations=1)
    task = env.unwrapped._task
    seen = []
    for s in range(12):
        env.reset(seed=s)
        seen.append(task.table())
    assert {parse(t)[1] for t in seen} == {0, 1, 2}
    # unseeded resets start new trials (trial_iterations=1) on tables drawn from the task stream
    env.reset(seed=0)
    first = [task.table()] + [env.reset()[1] and task.table() for _ in range(6)]
    env.reset(seed=0)
    again = [task.table()] + [env.reset()[1] and task.table() for _ in range(6)]
    assert first == again and len(set(first)) > 1
    # the env's scenario is the trial's table (ground truth, never in an agent's context)
    assert env.unwrapped.scenario == table("train", parse(again[-1])[1])["scenario"]


def test_the_discrete_action_space_is_the_same_on_every_table():
    env = gym.make("PMETPush-v0", scenario="suite:validation", action_mode="discrete", trial_iterations=1)
    assert env.action_space == gym.spaces.MultiDiscrete([INFO["point_bins"], 60])
    for s in range(3):
        env.reset(seed=s)
        env.step(env.action_space.sample())
        assert env.action_space.nvec.tolist() == [INFO["point_bins"], 60]


def test_each_sub_env_of_the_vector_env_draws_its_own_table():
    venv = gym.make_vec("PMETPush-v0", num_envs=4, vectorization_mode="vector_entry_point", scenario="suite:train")
    venv.reset(seed=0)
    names = [venv.unwrapped._batch.table(i) for i in range(4)]
    assert len(set(names)) == 4
    # sub-env i is the single env seeded with seed + i
    for i in (0, 3):
        env = gym.make("PMETPush-v0", scenario="suite:train")
        env.reset(seed=i)
        assert env.unwrapped._task.table() == names[i]
    venv.close()


def test_a_seeded_suite_evaluation_is_the_same_file_twice(tmp_path):
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    for out in (a, b):
        pmet.evaluate("manipulation_map", "suite:test", trials=3, iterations=2, seed=1, output=str(out), progress=False)
    assert hashlib.sha256(a.read_bytes()).hexdigest() == hashlib.sha256(b.read_bytes()).hexdigest()
    doc = json.loads(a.read_text())
    assert doc["schema_version"] == 4
    assert doc["suite"] == {"version": VERSION, "split": "test", "tables": 3}
    assert [r["table"] for r in doc["runs"]] == ["suite:test/0", "suite:test/1", "suite:test/2"]
    fams = doc["summary"]["families"]
    assert sum(f["tables"] for f in fams.values()) == 3
    for name, f in fams.items():
        runs = [r for r in doc["runs"] if r["family"] == name]
        goal = np.mean([np.mean([i["pushes_to_goal"] for i in r["iterations"]]) for r in runs])
        assert f["pushes_to_goal"] == pytest.approx(goal)


def test_the_agent_gets_the_split_name_never_the_table():
    seen = []

    def factory(ctx):
        seen.append(ctx.scenario)
        from pmet.agents import RandomAgent

        return RandomAgent(ctx.action_space, ctx.seed)

    pmet.evaluate(factory, "suite:test-novel", trials=2, iterations=1, seed=0, progress=False)
    assert seen == ["suite:test-novel", "suite:test-novel"]


def test_compare_refuses_different_suite_versions_or_splits():
    from pmet.evaluation.compare import paired_difference

    a = pmet.evaluate("random", "suite:test", trials=2, iterations=1, seed=0, progress=False)
    b = pmet.evaluate("manipulation_map", "suite:test", trials=2, iterations=1, seed=0, progress=False)
    d = paired_difference(a, b)
    assert len(d["per_trial"]) == 2
    other = dict(b, suite={**b["suite"], "version": VERSION + 1})
    with pytest.raises(InvalidArgumentError, match="suite"):
        paired_difference(a, other)
    c = pmet.evaluate("manipulation_map", "peanut", trials=2, iterations=1, seed=0, progress=False)
    with pytest.raises(InvalidArgumentError, match="suite"):
        paired_difference(a, c)


def test_the_cli_prints_a_table_and_refuses_a_split_without_tables(tmp_path):
    run = lambda *a: subprocess.run([sys.executable, "-m", "pmet", *a], capture_output=True, text=True)  # noqa: E731
    r = run("scenario", "suite:train/4")
    assert r.returncode == 0 and json.loads(r.stdout) == pmet.load_scenario("suite:train/4")
    saved = tmp_path / "t.json"
    saved.write_text(r.stdout)
    assert pmet.load_scenario(str(saved)) == pmet.load_scenario("suite:train/4")
    r = run("eval", "--scenario", "suite:test", "--quiet")
    assert r.returncode == 2 and "--tables" in r.stderr
    r = run("eval", "--scenario", "peanut", "--tables", "3", "--quiet")
    assert r.returncode == 2 and "--tables" in r.stderr


def test_rllibs_creator_takes_a_split():
    from pmet.scale.rllib import env_creator

    env = env_creator({"scenario": "suite:train", "num_tables": 2, "seed": 5, "trial_iterations": 1})
    seen = set()
    for _ in range(6):
        env.reset()
        seen.add(env.unwrapped._task.table())
    assert seen <= {"suite:train/0", "suite:train/1"} and len(seen) == 2


def _measures_numpy(outline):
    """The moment-arm spread and the concavity of a closed outline ((n, 2), counter-clockwise),
    computed here independently of the Rust generator (scipy's hull, numpy's arithmetic)."""
    from scipy.spatial import ConvexHull

    p = np.asarray(outline, float)
    q = np.roll(p, -1, axis=0)
    cr = p[:, 0] * q[:, 1] - q[:, 0] * p[:, 1]
    area = cr.sum() / 2
    c = np.array([((p[:, 0] + q[:, 0]) * cr).sum(), ((p[:, 1] + q[:, 1]) * cr).sum()]) / (6 * area)
    t = np.roll(p, -1, axis=0) - np.roll(p, 1, axis=0)
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    arm = np.einsum("ij,ij->i", p - c, t)
    spread = np.sqrt(np.mean(arm**2)) / np.sqrt(area)
    h = p[ConvexHull(p).vertices]
    a, b = h, np.roll(h, -1, axis=0)
    ab = b - a
    s = np.clip(np.einsum("kij,ij->ki", p[:, None, :] - a[None], ab) / np.einsum("ij,ij->i", ab, ab), 0, 1)
    d = np.linalg.norm(a[None] + s[..., None] * ab[None] - p[:, None, :], axis=2).min(axis=1)
    return spread, d.max() / np.sqrt(area)


@pytest.mark.parametrize("name", ["suite:train/0", "suite:train/1", "suite:test/0", "suite:test-novel/2"])
def test_the_shape_measures_agree_with_an_independent_computation(name):
    t = table(*parse(name))
    sim = pmet.Sim(t["scenario"])
    spread, concavity = _measures_numpy(sim.body_outline)
    assert spread == pytest.approx(t["measures"]["moment_spread"], rel=1e-6)
    assert concavity == pytest.approx(t["measures"]["concavity"], rel=1e-6, abs=1e-9)


def test_benchmark_suite_describes_the_splits_and_writes_its_files(tmp_path, capsys):
    from pmet import cli

    args = ["--tables", "2", "--iterations", "1", "--stats-tables", "5", "--splits", "test-novel"]
    assert cli.main(["benchmark-suite", *args, "--agents", "random", "--out", str(tmp_path), "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "| test-novel | 5 | crescent 5 |" in out and "random on test-novel" in out
    summary = json.loads((tmp_path / "suite.json").read_text())
    assert summary["suite_version"] == VERSION and [s["split"] for s in summary["stats"]] == list(SPLITS)
    doc = json.loads((tmp_path / "eval-random-suite_test-novel-2x1-seed0.json").read_text())
    assert doc["suite"]["tables"] == 2 and (tmp_path / "suite.md").read_text() == out


def test_version_2_is_its_own_tables_with_near_round_objects_back():
    """``suite@2:`` draws from streams of its own; version 1 (``suite:`` and ``suite@1:``) is
    unchanged (tests/test_golden.py pins its bytes). Version 2 keeps every bound but the spread,
    whose lower bound admits the near-round objects version 1 redraws."""
    from pmet.suite import VERSIONS, parse_versioned, table_name, version_of

    assert VERSIONS == (1, 2) and INFO["versions"]["2"]["min_moment_spread"] < INFO["min_moment_spread"]
    assert parse_versioned("suite@2:test/4") == (2, "test", 4) and parse_versioned("suite:test") == (1, "test", None)
    assert version_of("suite@1:train") == 1 and version_of("peanut") is None
    assert table_name("test", 4, 2) == "suite@2:test/4" and table_name("test", 4) == "suite:test/4"
    assert pmet.load_scenario("suite@1:test/3") == pmet.load_scenario("suite:test/3")
    v2 = [table("test", i, 2) for i in range(60)]
    v1 = [_geometry_and_support(table("test", i)["scenario"]) for i in range(60)]
    spreads = [t["measures"]["moment_spread"] for t in v2]
    assert min(spreads) >= INFO["versions"]["2"]["min_moment_spread"]
    near_round = [t for t in v2 if t["measures"]["moment_spread"] < INFO["min_moment_spread"]]
    assert len(near_round) >= 3 and {t["family"] for t in near_round} <= {"ellipse", "fourier"}
    for i, t in enumerate(v2):
        assert t["name"] == f"suite@2:test/{i}" and t["scenario"]["name"] == f"suite-v2-test-{i}"
        assert _geometry_and_support(t["scenario"]) not in v1
        assert t["measures"]["concavity"] < INFO["concavity_train_max"]
    assert pmet.load_scenario("suite@2:test/7") == v2[7]["scenario"]
    for bad in ("suite@3:test", "suite@x:test", "suite@2:nope"):
        with pytest.raises(InvalidArgumentError, match="scenario"):
            parse(bad)


def test_a_version_2_evaluation_names_its_version_tables_and_private_tables(tmp_path):
    from pmet.evaluation.keys import EvaluatorKey
    from pmet.evaluation.runner import plan_trial
    from pmet.evaluation.verify import check_document

    out = tmp_path / "v2.json"
    doc = pmet.evaluate(
        "manipulation_map", "suite@2:test", trials=2, iterations=1, seed=0, output=str(out), progress=False
    )
    assert doc["suite"] == {"version": 2, "split": "test", "tables": 2}
    assert [r["table"] for r in doc["runs"]] == ["suite@2:test/0", "suite@2:test/1"]
    check_document(json.loads(out.read_text()), str(out))
    v1 = pmet.evaluate("manipulation_map", "suite:test", trials=2, iterations=1, seed=0, progress=False)
    from pmet.evaluation.compare import paired_difference

    with pytest.raises(InvalidArgumentError, match="suite"):
        paired_difference(doc, v1)
    # the sealed evaluation's private tables: each version its own keys and tables
    key = EvaluatorKey(bytes(range(32)), "<test>")
    p1, p2 = plan_trial("suite:test", 7, 0, key), plan_trial("suite@2:test", 7, 0, key)
    assert p1.private and p2.private and p1.table == p2.table == "private"
    assert p1.where["object"] != p2.where["object"] and p2.where["name"] == "suite-v2-test-private"
    assert key.table_key("test", 7, 0) != key.table_key("test", 7, 0, 2)
