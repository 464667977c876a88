"""The leaderboard (``pmet leaderboard``): its table, its refusals, and its page as headless
Chromium renders it (Debian's ``chromium``, which ``.ci/run`` installs)."""

import json
import os
import shutil
import subprocess

import numpy as np
import pmet
import pytest
from pmet.errors import InvalidArgumentError
from pmet.evaluation import leaderboard as lb
from pmet.evaluation.results import write_document


def _evaluated(agent, split, trials, iterations, path):
    """``agent`` on ``suite:split``, seed 0, written to ``path`` as ``pmet eval`` writes it."""
    pmet.evaluate(
        agent, f"suite:{split}", trials=trials, iterations=iterations, seed=0, progress=False, output=str(path)
    )
    return str(path)


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("lb")
    out = {}
    for agent in ("manipulation_map", "random"):
        for split in ("test", "test-novel"):
            out[(agent, split)] = _evaluated(agent, split, 3, 2, d / f"{agent}-{split}.json")
    # a privileged row: the map's file under another name, marked privileged
    doc = json.loads(open(out[("manipulation_map", "test")]).read())
    doc |= {"agent": "peeker", "privileged": True}
    out[("peeker", "test")] = str(d / "peeker.json")
    write_document(doc, out[("peeker", "test")])
    return out


def test_the_table_ranks_privileged_rows_apart_and_pairs_with_the_map(files):
    docs = lb.load(list(files.values()))
    md = lb.markdown(docs)
    test_rows = [line for line in md.splitlines() if line.startswith("| test |")]
    names = [r.split("|")[2].strip() for r in test_rows]
    assert names.index("*privileged: given the ground truth*") < names.index("peeker")
    assert names.index("random") < names.index("*privileged: given the ground truth*")
    rows = {(r["agent"], r["where"]): r for r in lb.rows(docs)}
    # the paired difference from the map, table by table
    a, m = (json.loads(open(files[(k, "test")]).read()) for k in ("random", "manipulation_map"))
    per = [
        np.mean([i["pushes_to_goal"] for i in ra["iterations"]])
        - np.mean([i["pushes_to_goal"] for i in rm["iterations"]])
        for ra, rm in zip(a["runs"], m["runs"])
    ]
    assert rows[("random", "test")]["vs_map"]["pushes"] == pytest.approx(np.mean(per))
    assert rows[("manipulation_map", "test")]["vs_map"] is None
    # the misses: tables with an iteration that never came within 1 mm, and how iterations ended
    for agent, doc in (("random", a), ("manipulation_map", m)):
        missed = sum(any(i["reached_mm"]["1"] is None for i in r["iterations"]) for r in doc["runs"])
        assert rows[(agent, "test")]["tables_missed"] == missed
        ends = [i["outcome"] for r in doc["runs"] for i in r["iterations"]]
        assert rows[(agent, "test")]["outcomes"]["truncation"] == ends.count("truncation")
    assert "`pmet eval --agent random --scenario suite:test --tables 3 --iterations 2 --seed 0`" in md
    assert "| test | random | sealed | no |" in md  # how it ran, and unsigned
    assert "suite v1" in md and "| test-novel | random |" in md


def test_it_refuses_mixed_schemas_suite_versions_and_duplicates(files, tmp_path):
    scen = pmet.evaluate("random", "peanut", trials=2, iterations=1, seed=0, progress=False)
    p = tmp_path / "peanut.json"
    write_document(
        {k: v for k, v in scen.items() if k not in ("wall_time", "final_map", "final_control_points")}, str(p)
    )
    with pytest.raises(InvalidArgumentError, match="schemas"):
        lb.load([files[("random", "test")], str(p)])
    doc = json.loads(open(files[("random", "test-novel")]).read())
    doc["suite"]["version"] += 1
    q = tmp_path / "other-version.json"
    write_document(doc, str(q))
    # a suite version this pmet does not know: its tables cannot be checked (or compared)
    with pytest.raises(InvalidArgumentError, match=r"other-version\.json: field `suite`"):
        lb.load([files[("random", "test")], str(q)])
    with pytest.raises(InvalidArgumentError, match="two results files"):
        lb.load([files[("random", "test")], files[("random", "test")]])
    with pytest.raises(InvalidArgumentError, match="not a pmet results file"):
        (tmp_path / "x.json").write_text("{}")
        lb.load([str(tmp_path / "x.json")])


def _chromium():
    exe = shutil.which("chromium") or shutil.which("chromium-browser")
    if exe is None:  # a skip, which CI counts as a failure (tests/conftest.py): .ci/run installs it
        pytest.skip("headless Chromium is not installed (apt-get install chromium)")
    return [exe, "--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars", "--window-size=1200,1400"]


def test_the_page_renders_its_table_and_plots_in_headless_chromium(files, tmp_path):
    from matplotlib.image import imread

    md_path, page = lb.write(list(files.values()), str(tmp_path / "out"), str(tmp_path / "docs.md"))
    assert open(md_path).read() == open(tmp_path / "docs.md").read()
    url = "file://" + os.path.abspath(page)
    dom = subprocess.run([*_chromium(), "--dump-dom", url], capture_output=True, text=True, timeout=120).stdout
    for text in ("manipulation_map", "random", "peeker", "privileged: given the ground truth", "vs the greedy map"):
        assert text in dom
    row = next(r for r in lb.rows(lb.load(list(files.values()))) if r["agent"] == "random" and r["where"] == "test")
    assert f"{row['pushes_to_goal']:.2f}" in dom
    shot = tmp_path / "shot.png"
    subprocess.run([*_chromium(), f"--screenshot={shot}", url], capture_output=True, timeout=120, check=True)
    img = imread(str(shot))[..., :3]
    top, h = lb.PLOT_TOP_PX, lb.PLOT_HEIGHT_PX
    plot = img[top + 10 : top + h - 10, 20:1000]
    blank = img[top - 60 : top - 40, 600:1100]  # beside the title: nothing drawn
    inked = np.mean(plot.min(axis=2) < 0.9)
    assert inked > 0.03, f"only {inked:.1%} of the ladder plot's area is drawn"
    # the lines are in colour, not only axes and text
    colour = np.mean(plot.max(axis=2) - plot.min(axis=2) > 0.3)
    assert colour > 0.002, f"no coloured line in the ladder plot ({colour:.2%})"
    assert np.mean(blank.min(axis=2) < 0.9) < 0.01


def test_a_models_row_says_its_budget_observation_and_seed(tmp_path):
    from pmet.evaluation.leaderboard import training

    d = tmp_path / "run"
    d.mkdir()
    meta = {"algo": "tqc-her", "pushes_budget": 200000, "scenario": "suite:train", "seed": 2}
    (d / "meta.json").write_text(json.dumps({**meta, "env_kwargs": {"shape_points": 16}}))
    assert training({"agent": f"sb3:{d}"}) == "tqc-her 200,000 pushes on suite:train, 16 shape points, seed 2"
    # a checkpoint is the run at its own budget
    assert training({"agent": f"sb3:{d}/model-50000.zip"}).startswith("tqc-her 50,000 pushes on suite:train")
    assert training({"agent": f"sb3:{tmp_path}/none"}) == "a model (no meta.json beside it)"


def test_a_split_at_two_scales_is_two_groups_each_paired_with_its_own_map(files, tmp_path):
    small = {a: _evaluated(a, "test", 2, 1, tmp_path / f"{a}-2x1.json") for a in ("manipulation_map", "random")}
    docs = lb.load([files[("manipulation_map", "test")], files[("random", "test")], *small.values()])
    rows = {(r["agent"], r["where"]): r for r in lb.rows(docs)}
    assert set(rows) == {
        ("manipulation_map", "test (3×2)"),
        ("random", "test (3×2)"),
        ("manipulation_map", "test (2×1)"),
        ("random", "test (2×1)"),
    }
    # each random row is paired with the map's file of its own scale
    m, r = (json.loads(open(small[k]).read()) for k in ("manipulation_map", "random"))
    diff = np.mean(
        [
            a["iterations"][0]["pushes_to_goal"] - b["iterations"][0]["pushes_to_goal"]
            for a, b in zip(r["runs"], m["runs"])
        ]
    )
    assert rows[("random", "test (2×1)")]["vs_map"]["pushes"] == pytest.approx(diff)
    assert "| test (2×1) | random |" in lb.markdown(docs)


def test_each_submission_is_paired_with_the_maps_run_on_its_own_seed(files, tmp_path):
    """Under a key each submitted agent gets a seed of its own, so the map runs once per seed:
    every run of it is a row, and each other row is paired with the one on its seed only."""
    paths = {}
    for agent, seed in (("manipulation_map", 0), ("manipulation_map", 5), ("random", 5)):
        doc = pmet.evaluate(agent, "suite:test", trials=2, iterations=1, seed=seed, progress=False)
        paths[(agent, seed)] = str(tmp_path / f"{agent}-{seed}.json")
        write_document(
            {k: v for k, v in doc.items() if k not in ("wall_time", "final_map", "final_control_points")},
            paths[(agent, seed)],
        )
    docs = lb.load(list(paths.values()))
    rows = {(r["agent"], r["seed"]): r for r in lb.rows(docs)}
    assert set(rows) == {("manipulation_map", 0), ("manipulation_map", 5), ("random", 5)}
    m, r = (json.loads(open(paths[k]).read()) for k in (("manipulation_map", 5), ("random", 5)))
    diff = np.mean(
        [
            a["iterations"][0]["pushes_to_goal"] - b["iterations"][0]["pushes_to_goal"]
            for a, b in zip(r["runs"], m["runs"])
        ]
    )
    assert rows[("random", 5)]["vs_map"]["pushes"] == pytest.approx(diff)
    assert "| test | random | 5 |" in lb.markdown(docs)
    with pytest.raises(InvalidArgumentError, match="two results files of manipulation_map"):
        lb.load([paths[("manipulation_map", 5)], paths[("manipulation_map", 5)]])


def test_the_quoted_command_names_a_whole_directory_by_its_pattern(files, tmp_path):
    d = os.path.dirname(files[("random", "test")])
    every = sorted(os.path.join(d, f) for f in os.listdir(d) if f.endswith(".json"))
    assert lb._globbed(every) == [os.path.join(d, "*.json")]
    assert lb._globbed(every[:2]) == every[:2]


ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BOARD = os.path.join(ROOT, "leaderboard")


@pytest.mark.parametrize(
    "results, page, out",
    [("results", "leaderboard.md", lb.DEFAULT_OUT), ("results-v2", "leaderboard-v2.md", "results/leaderboard-v2")],
)
def test_the_committed_page_is_rebuilt_from_the_committed_results(results, page, out):
    """docs/leaderboard.md (suite version 1) and docs/leaderboard-v2.md (version 2) are what
    ``pmet leaderboard`` makes of the files in leaderboard/results/ and leaderboard/results-v2/
    (each checked against its records and signed by the board's key in leaderboard/keys/): a
    new row is a file added there, and a page edited by hand, or a file edited, fails here."""
    import glob

    paths = sorted(glob.glob(os.path.join(BOARD, results, "*.json")))
    keys = sorted(glob.glob(os.path.join(BOARD, "keys", "*.pub")))
    assert paths and keys
    cwd = os.getcwd()
    os.chdir(ROOT)  # the page quotes the paths as the command in its first line gives them
    try:
        rel = [os.path.relpath(p, ROOT) for p in paths]
        trust = [os.path.relpath(k, ROOT) for k in keys]
        md = lb.render(lb.load(rel, trust), rel, out, f"docs/{page}", trust)
    finally:
        os.chdir(cwd)
    with open(os.path.join(ROOT, "docs", page)) as f:
        committed = f.read()
    assert md == committed, f"docs/{page} is stale: rebuild it with the command in its first line"
    total = sum(os.path.getsize(p) for p in paths)
    assert total < 20e6, f"leaderboard/results holds {total / 1e6:.1f} MB: too much for git"


def test_each_row_has_its_share_of_the_gap_to_the_headroom_planner(files, tmp_path):
    small = {
        a: _evaluated(a, "test", 2, 2, tmp_path / f"{a}-2x2.json") for a in ("manipulation_map", "random", lb.HEADROOM)
    }
    docs = lb.load([files[("manipulation_map", "test")], files[("random", "test")], *small.values()])
    rows = {(r["agent"], r["where"]): r for r in lb.rows(docs)}
    planner = rows[(lb.HEADROOM, "test (2×2)")]
    assert planner["privileged"] and planner["vs_map"]["relative"] < 0  # it beats the map
    gap = -planner["vs_map"]["relative"]
    # every row of the split, at either scale, is measured against the planner's reduction
    for where in ("test (2×2)", "test (3×2)"):
        r = rows[("random", where)]
        assert r["share_of_gap"] == pytest.approx(-r["vs_map"]["relative"] / gap)
        assert r["share_of_gap"] < 0  # random is worse than the map
        assert rows[("manipulation_map", where)]["share_of_gap"] is None
    md = lb.markdown(docs)
    assert f"({lb.HEADROOM}, privileged" in md and "on 2 tables × 2 iterations" in md


def test_a_dagger_students_row_says_its_pushes_rounds_and_teacher(tmp_path):
    from pmet.evaluation.leaderboard import training

    d = tmp_path / "student"
    d.mkdir()
    meta = {
        "algo": "dagger",
        "pushes_total": 55898,
        "scenario": "suite:train",
        "seed": 0,
        "teacher": "manipulation_map",
    }
    meta |= {"rounds": [{"round": 0}, {"round": 1}], "env_kwargs": {"shape_points": 16, "history": 8}}
    (d / "meta.json").write_text(json.dumps(meta))
    assert training({"agent": f"sb3:{d}"}) == (
        "DAgger 55,898 pushes on suite:train, 16 shape points, a history of 8 pushes, 2 rounds from "
        "manipulation_map, seed 0"
    )
    meta |= {"evidence": 16, "env_kwargs": {"shape_points": 16, "history": 0}}
    (d / "meta.json").write_text(json.dumps(meta))
    assert training({"agent": f"sb3:{d}"}) == (
        "DAgger 55,898 pushes on suite:train, 16 shape points, the trial's evidence at 16 places, 2 rounds from "
        "manipulation_map, seed 0"
    )
    fd = {"algo": "tqc-her", "scenario": "suite:train", "seed": 1, "env_kwargs": {"shape_points": 16}}
    fd |= {"stages": [{"success_tolerance": 0.005, "pushes": 800}, {"success_tolerance": 0.002, "pushes": 200}]}
    fd |= {"demonstrations": {"pushes": 120, "teacher": "manipulation_map"}}
    (d / "meta.json").write_text(json.dumps(fd))
    assert training({"agent": f"sb3:{d}"}) == (
        "tqc-her 1,120 pushes on suite:train, 16 shape points, curriculum 5 → 2 mm, 120 of the pushes "
        "demonstrated by manipulation_map, seed 1"
    )
