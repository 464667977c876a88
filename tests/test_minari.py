"""Minari datasets (``pmet collect``, :mod:`pmet.scale.minari`): write a small dataset, load it,
recover the env, replay episodes to the same bits; the metadata; errors before anything is
written; behaviour cloning from it. Skipped unless Minari is installed (``pip install
".[minari]"``; the behaviour-cloning test also needs ``.[rl]``)."""

import json

import pytest

pytest.importorskip("minari.dataset")  # not a bare directory named minari
import minari  # noqa: E402
import numpy as np  # noqa: E402
from pmet import cli  # noqa: E402
from pmet.evaluation.runner import evaluate  # noqa: E402
from pmet.scale import minari as dataset  # noqa: E402

ID = "pmet/peanut-test-v0"


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    mp = pytest.MonkeyPatch()
    root = tmp_path_factory.mktemp("minari")
    mp.setenv("MINARI_DATASETS_PATH", str(root))
    args = ["collect", "--dataset", ID, "--trials", "2", "--iterations", "3", "--seed", "4"]
    assert cli.main([*args, "--max-pushes", "20", "--reference-trials", "1", "--quiet"]) == 0
    yield root
    mp.undo()


def test_the_dataset_holds_the_evaluation_and_replays_bit_for_bit(store):
    ds = minari.load_dataset(ID)
    ref = evaluate("manipulation_map", "peanut", trials=2, iterations=3, seed=4, max_pushes=20, progress=False)
    pushes = [i["pushes"] for r in ref["runs"] for i in r["iterations"]]
    assert ds.total_episodes == 6 and [len(ep.actions) for ep in ds.iterate_episodes()] == pushes
    ep = ds[5]
    assert set(ep.infos) == set(dataset.INFO_KEYS) and ep.infos["true_pose"].shape == (len(ep.actions) + 1, 3)
    assert bool(ep.terminations[-1]) == ref["runs"][1]["iterations"][2]["success"]
    env = ds.recover_environment()
    assert env.spec.id == "PMETPush-v0" and env.spec.max_episode_steps == 20
    assert env.spec.kwargs == {"scenario": "peanut", "action_mode": "continuous", "max_pushes": 20}
    for k in (0, 5):  # a trial's first episode (seeded reset) and its last (after two unseeded resets)
        rep = dataset.replay_episode(ds, k, env)
        ep = ds[k]
        assert rep["observations"].tobytes() == np.asarray(ep.observations).tobytes()
        assert np.array_equal(rep["rewards"], ep.rewards) and np.array_equal(rep["terminations"], ep.terminations)
        assert np.array_equal(rep["truncations"], ep.truncations)
    assert dataset.trial_episodes(ds, 5) == [3, 4, 5]


def test_the_metadata_names_the_algorithm_version_seeds_and_reference_scores(store):
    meta = minari.load_dataset(ID).storage.metadata
    p = meta["pmet"]
    assert meta["algorithm_name"] == "manipulation_map" and meta["requirements"] == [f"pmet=={p['pmet_version']}"]
    assert p["trial_seeds"] == [4 * 10007, 4 * 10007 + 1] and p["reference"]["seed"] == 5
    rand = evaluate("random", "peanut", trials=1, iterations=3, seed=5, max_pushes=20, progress=False)
    # the mean sparse return with the failure penalty: a failure costs the budget and one more
    assert meta["ref_min_score"] == dataset.sparse_mean_return(rand) < meta["ref_max_score"]
    # reward version 2: +1 a success, -1 a failure, 0 else, so the mean is their difference's share
    o = rand["summary"]["ladder"]["outcomes"]
    assert meta["ref_min_score"] == (o.get("success", 0) - o.get("failure", 0)) / sum(o.values())
    eps = list(minari.load_dataset(ID).storage.get_episode_metadata([0, 1, 3]))
    assert [e["seed"] if "seed" in e else None for e in eps] == [40028, None, 40029]


def _exit_code(argv):
    try:
        return cli.main(argv)
    except SystemExit as e:  # argparse's usage errors
        return e.code


@pytest.mark.parametrize(
    "args, says",
    [(["--dataset", "no-version"], "name-vN"), (["--dataset", ID], "exists"), (["--trials", "0"], "--trials")],
)
def test_bad_input_exits_2_and_writes_nothing(store, args, says, capsys):
    before = sorted(str(p) for p in store.rglob("*"))
    assert _exit_code(["collect", "--iterations", "1", "--quiet", "--dataset", "pmet/new-v0", *args]) == 2
    assert says in capsys.readouterr().err
    assert sorted(str(p) for p in store.rglob("*")) == before


def test_behaviour_cloning_trains_from_the_dataset_and_evaluates(store, tmp_path):
    pytest.importorskip("stable_baselines3")
    out = tmp_path / "bc"
    args = ["train-bc", "--dataset", ID, "--out", str(out), "--epochs", "5", "--quiet"]
    assert cli.main(args) == 0
    meta = json.loads((out / "meta.json").read_text())
    # two trials: a tenth held out rounds to none, so every transition trains
    assert meta["algo"] == "bc" and meta["validation_trials"] == []
    assert meta["transitions"] == minari.load_dataset(ID).total_steps and meta["train_mse"] >= 0
    assert meta["reward_version"] is None  # learnt from actions: sb3: loads it under any reward
    res = tmp_path / "bc.json"
    assert (
        cli.main(
            ["eval", "--agent", f"sb3:{out}", "--trials", "1", "--iterations", "1", "--output", str(res), "--quiet"]
        )
        == 0
    )
    assert json.loads(res.read_text())["agent"] == f"sb3:{out}"


def test_the_arrow_format_replays_too(store):
    ds = dataset.collect(
        "pmet/arrow-test-v0",
        trials=1,
        iterations=2,
        seed=4,
        max_pushes=20,
        reference_trials=0,
        progress=False,
        data_format="arrow",
    )
    assert ds.storage.metadata["data_format"] == "arrow" and ds.total_episodes == 2
    rep = dataset.replay_episode(ds, 1)
    assert rep["observations"].tobytes() == np.asarray(ds[1].observations).tobytes()


def _episodes_digest(ds) -> str:
    """sha256 of every episode's arrays and infos, in order (the metadata, which holds the
    commit, is compared apart)."""
    import hashlib

    h = hashlib.sha256()
    for ep in ds.iterate_episodes():
        for a in (ep.observations, ep.actions, ep.rewards, ep.terminations, ep.truncations):
            h.update(np.ascontiguousarray(a).tobytes())
        for k in sorted(ep.infos):
            h.update(k.encode())
            h.update(np.ascontiguousarray(np.asarray(ep.infos[k], dtype=float)).tobytes())
    return h.hexdigest()


def test_the_collected_episodes_are_the_golden_bytes(store):
    # `pmet collect --trials 2 --iterations 3 --seed 4 --max-pushes 20 --reference-trials 1`
    ds = minari.load_dataset(ID)
    for ep in ds.iterate_episodes():  # the rewards are reward version 2's: +1 success, -1 failure, else 0
        want = np.zeros(len(ep.rewards))
        if ep.terminations[-1]:
            want[-1] = 1.0 if ep.infos["is_success"][-1] else -1.0
        assert np.array_equal(ep.rewards, want)
    assert _episodes_digest(ds) == GOLDEN_EPISODES


GOLDEN_EPISODES = "443471234ecdeccf4d871c2c566dee52b23aadda6d7fa58094f55671e90c484a"
"""Made under reward version 2, which changed the rewards and the reward infos of every episode
(the observations and actions are those tests/test_golden.py's observation fingerprint holds);
a change to it changes results."""
