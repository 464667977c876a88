"""The tolerance ladder of the evaluation, on hand-made trajectories with known answers, and the
paired differences of ``pmet compare``."""

import json

import numpy as np
import pytest
from pmet.evaluation.compare import ladder_difference
from pmet.evaluation.protocol import LADDER_MM, SCENARIO_SCHEMA_VERSION, SCHEMA_VERSION, results_name
from pmet.evaluation.results import ladder_record, summarize
from pmet.evaluation.runner import evaluate


def test_ladder_record_finds_the_first_push_within_each_tolerance():
    # true largest control-point errors (m) at the start and after each of 5 pushes
    e = [0.030, 0.012, 0.004, 0.006, 0.0015, 0.0009]
    r = ladder_record(e)
    assert r["reached_mm"] == {"1": 5, "2": 4, "5": 2, "10": 2}
    assert r["min_error_mm"] == pytest.approx(0.9)
    # never within 1 mm; already within 10 mm at the start; a tolerance is inclusive
    r = ladder_record([0.008, 0.005, 0.0030, 0.0021])
    assert r["reached_mm"] == {"1": None, "2": None, "5": 1, "10": 0}
    assert ladder_record([0.002])["reached_mm"]["2"] == 0


def _iteration(reached, pushes, final_mm, outcome):
    return {
        "iteration": 1,
        "pushes": pushes,
        "success": outcome == "success",
        "final_error_mm": final_mm,
        "robot_time_s": 1.0,
        "failure": None,
        "outcome": outcome,
        "reached_mm": {str(t): reached.get(t) for t in LADDER_MM},
        "min_error_mm": final_mm,
    }


def test_summary_gives_rates_per_trial_and_the_curve_of_iterations_within_each_tolerance():
    # trial 1: reaches 10 mm at push 2, 5 mm at 3, 1 mm at 4 (success); and 10 mm at 1, nothing else
    # trial 2: 10 mm at push 4 then truncated; and nothing at all (truncated)
    runs = [
        {
            "trial": 1,
            "seed": 0,
            "iterations": [
                _iteration({10: 2, 5: 3, 2: 4, 1: 4}, 4, 0.8, "success"),
                _iteration({10: 1}, 6, 7.0, "truncation"),
            ],
        },
        {
            "trial": 2,
            "seed": 1,
            "iterations": [_iteration({10: 4}, 6, 9.0, "truncation"), _iteration({}, 6, 30.0, "truncation")],
        },
    ]
    for r in runs:
        for k, it in enumerate(r["iterations"]):
            it["iteration"] = k + 1
    lad = summarize(runs, iterations=2, seed=0, max_pushes=6)["ladder"]
    rungs = {r["tolerance_mm"]: r for r in lad["rungs"]}
    assert rungs[1]["success_rate"] == 0.25 and rungs[10]["success_rate"] == 0.75
    # pushes to reach a rung count an iteration that never reached it as the whole budget (6)
    assert rungs[5]["success_rate"] == 0.25 and rungs[2]["pushes_to_reach"] == pytest.approx((4 + 6 + 6 + 6) / 4)
    assert rungs[10]["pushes_to_reach"] == pytest.approx((2 + 1 + 4 + 6) / 4)
    # after n pushes: 10 mm reached by 0, 1, 2, 2, 3, 3, 3 of the 4 iterations
    assert rungs[10]["within_after_pushes"] == [0.0, 0.25, 0.5, 0.5, 0.75, 0.75, 0.75]
    assert rungs[1]["within_after_pushes"] == [0, 0, 0, 0, 0.25, 0.25, 0.25]
    # the CI is over trials (0.5 and 1.0 reach 10 mm) and holds the mean
    lo, hi = rungs[10]["ci95"]
    assert 0.5 <= lo <= 0.75 <= hi <= 1.0
    assert lad["outcomes"] == {"success": 1, "failure": 0, "truncation": 3}
    assert lad["final_error_mm"]["median"] == pytest.approx(8.0)


def test_ladder_difference_is_paired_by_trial():
    a = {
        "schema_version": SCHEMA_VERSION,
        "max_pushes": 2,
        "runs": [
            {"seed": 0, "iterations": [_iteration({10: 1, 5: 2}, 2, 4, "truncation")]},
            {"seed": 1, "iterations": [_iteration({}, 2, 20, "truncation")]},
        ],
    }
    b = {
        "schema_version": SCHEMA_VERSION,
        "max_pushes": 2,
        "runs": [
            {"seed": 0, "iterations": [_iteration({}, 2, 20, "truncation")]},
            {"seed": 1, "iterations": [_iteration({}, 2, 20, "truncation")]},
        ],
    }
    d = {r["tolerance_mm"]: r for r in ladder_difference(a, b)}
    assert d[10]["mean_difference"] == 0.5 and d[5]["mean_difference"] == 0.5 and d[1]["mean_difference"] == 0.0
    assert d[10]["ci95"][0] <= 0.5 <= d[10]["ci95"][1]
    b["runs"][1]["seed"] = 7
    with pytest.raises(ValueError, match="same trial seeds"):
        ladder_difference(a, b)


def test_an_evaluation_records_the_ladder_from_ground_truth(tmp_path):
    out = tmp_path / "r.json"
    doc = evaluate("manipulation_map", "peanut", trials=2, iterations=2, seed=5, output=str(out), progress=False)
    saved = json.loads(out.read_text())
    assert saved["schema_version"] == SCENARIO_SCHEMA_VERSION  # one scenario: schema 3, as before the suite
    for it in (i for r in saved["runs"] for i in r["iterations"]):
        reached = it["reached_mm"]
        # looser tolerances are reached no later; success at 1 mm is the push count
        steps = [reached[str(t)] for t in LADDER_MM]
        assert all(s is not None for s in steps[1:]) or steps[0] is None
        assert all(a >= b for a, b in zip(steps, steps[1:]) if a is not None and b is not None)
        assert it["success"] == (reached["1"] is not None) and (not it["success"] or reached["1"] == it["pushes"])
        assert it["min_error_mm"] <= it["final_error_mm"] + 1e-9
        assert it["outcome"] in ("success", "failure", "truncation")
    rungs = doc["summary"]["ladder"]["rungs"]
    assert rungs[0]["success_rate"] == doc["summary"]["success_rate"]
    assert all(len(r["within_after_pushes"]) == 51 for r in rungs)


def test_results_names_carry_the_protocol():
    names = {
        results_name("manipulation_map", "peanut", 10, 10, 0),
        results_name("manipulation_map", "peanut", 2, 2, 0),
        results_name("manipulation_map", "peanut", 10, 10, 1),
        results_name("manipulation_map", "peanut", 10, 10, 0, action_mode="discrete"),
        results_name("sb3:results/ppo", "peanut", 10, 10, 0),
        results_name("x.py:make", "kidney", 10, 10, 0),
    }
    assert len(names) == 6
    assert results_name("manipulation_map", "peanut", 10, 10, 0) == "eval-manipulation_map-peanut-10x10-seed0.json"
    assert all("/" not in n for n in names)


@pytest.mark.parametrize(
    "kw, field",
    [
        ({"trials": 0}, "trials"),
        ({"iterations": 0}, "iterations"),
        ({"seed": -1}, "seed"),
        ({"max_pushes": 0}, "max_pushes"),
        ({"trials": 1.5}, "trials"),
    ],
)
def test_evaluate_rejects_values_that_make_no_sense(kw, field, tmp_path):
    from pmet.errors import InvalidArgumentError

    args = dict(trials=1, iterations=1, seed=0, progress=False, output=str(tmp_path / "x.json"))
    with pytest.raises(InvalidArgumentError, match=field):
        evaluate("random", "peanut", **{**args, **kw})
    assert not (tmp_path / "x.json").exists()


def test_ladder_is_monotone_over_pushes():
    doc = evaluate("random", "peanut", trials=1, iterations=2, seed=2, max_pushes=6, progress=False)
    for r in doc["summary"]["ladder"]["rungs"]:
        w = np.array(r["within_after_pushes"])
        assert np.all(np.diff(w) >= 0) and len(w) == 7


def test_pushes_to_goal_count_a_miss_as_the_whole_budget():
    from pmet.evaluation.results import pushes_to_goal

    failed = _iteration({10: 2}, 3, 40.0, "failure")  # lost the object after 3 pushes
    truncated = _iteration({10: 30, 5: 45}, 50, 3.0, "truncation")  # pushed to the budget
    succeeded = _iteration({10: 2, 5: 4, 2: 6, 1: 7}, 7, 0.9, "success")
    assert [pushes_to_goal(i, 50) for i in (failed, truncated, succeeded)] == [50, 50, 7]
    # every rung the same way: 5 mm missed by the failure, reached at 45 and 4 by the others
    assert [pushes_to_goal(i, 50, 5) for i in (failed, truncated, succeeded)] == [50, 45, 4]
    runs = [{"trial": 1, "seed": 0, "iterations": [failed, truncated, succeeded]}]
    for k, it in enumerate(runs[0]["iterations"]):
        it["iteration"] = k + 1
    s = summarize(runs, iterations=3, seed=0, max_pushes=50)
    assert s["pushes_to_goal"] == pytest.approx((50 + 50 + 7) / 3)
    assert s["pushes_made"] == pytest.approx((3 + 50 + 7) / 3)
    assert [p["pushes_to_goal"] for p in s["per_iteration"]] == [50, 50, 7]


def _doc(iterations_per_trial, max_pushes=50, version=None):
    runs = []
    for t, its in enumerate(iterations_per_trial):
        for k, it in enumerate(its):
            it["iteration"] = k + 1
        runs.append({"trial": t + 1, "seed": t, "iterations": its})
    doc = {
        "schema_version": SCHEMA_VERSION,
        "agent": "x",
        "trials": len(runs),
        "iterations": len(runs[0]["iterations"]),
        "seed": 0,
        "max_pushes": max_pushes,
        "runs": runs,
    }
    doc["summary"] = summarize(runs, doc["iterations"], 0, max_pushes)
    if version is not None:
        doc["schema_version"] = version
    return doc


def test_throwing_the_object_away_never_scores_better_than_pushing_on():
    from pmet.evaluation.compare import paired_difference

    thrower = _doc([[_iteration({10: 1}, 3, 60.0, "failure")] * 2] * 3)
    pusher = _doc([[_iteration({10: 20}, 50, 4.0, "truncation")] * 2] * 3)
    assert thrower["summary"]["pushes_to_goal"] == pusher["summary"]["pushes_to_goal"] == 50
    assert paired_difference(thrower, pusher)["mean_difference"] == 0.0
    # ...while it makes fewer pushes, which the old headline counted
    assert thrower["summary"]["pushes_made"] < pusher["summary"]["pushes_made"]


def test_compare_upgrades_schema_2_and_refuses_what_it_cannot_pair():
    from pmet.errors import InvalidArgumentError
    from pmet.evaluation.compare import paired_difference
    from pmet.evaluation.results import upgrade

    new = _doc([[_iteration({10: 2, 5: 3, 2: 4, 1: 4}, 4, 0.8, "success"), _iteration({}, 3, 50, "failure")]])
    old = _doc([[_iteration({10: 2, 5: 3, 2: 4, 1: 4}, 4, 0.8, "success"), _iteration({}, 3, 50, "failure")]])
    old["schema_version"] = 2
    old["summary"] = {"mean_pushes": 3.5}  # the old headline: pushes made
    up = upgrade(old)
    assert up["schema_version"] == SCENARIO_SCHEMA_VERSION and up["upgraded_from"] == 2
    assert up["summary"]["pushes_to_goal"] == pytest.approx((4 + 50) / 2)
    assert up["runs"][0]["iterations"][1]["pushes_to_goal"] == 50
    assert paired_difference(up, new)["mean_difference"] == 0.0
    assert paired_difference(old, new)["mean_difference"] == 0.0  # upgraded on the way
    v1 = dict(new, schema_version=1)
    with pytest.raises(InvalidArgumentError, match="schema_version 1"):
        paired_difference(v1, new)
    other_budget = _doc([[_iteration({}, 20, 9, "truncation")] * 2], max_pushes=20)
    with pytest.raises(InvalidArgumentError, match="push budgets"):
        paired_difference(other_budget, new)
    with pytest.raises(InvalidArgumentError, match="2 and 1 iterations a trial"):
        paired_difference(new, _doc([[_iteration({}, 3, 50, "failure")]]))


def _pushes_doc(matrix, max_pushes=50):
    """A results document whose trial t's iteration k reaches 1 mm after ``matrix[t][k]`` pushes."""
    return _doc([[_iteration({1: p, 2: p, 5: p, 10: p}, p, 0.5, "success") for p in row] for row in matrix], max_pushes)


def test_results_comparison_pools_seeds_per_trial_and_pairs_the_ranges_of_a_trial(tmp_path, capsys):
    """Group a's documents are averaged trial by trial; by iteration, over a trial's ranges and
    paired with group b it gives what the matrices give by hand, with CIs that hold the mean."""
    import json

    from pmet import cli
    from pmet.errors import InvalidArgumentError
    from pmet.evaluation.compare import paired_difference, results_comparison
    from pmet.evaluation.stats import bootstrap_ci

    a1 = [[4, 3, 2, 1], [6, 5, 4, 3], [8, 8, 8, 8]]
    a2 = [[6, 5, 4, 3], [6, 5, 4, 3], [8, 8, 8, 8]]
    b = [[5, 5, 5, 5], [9, 7, 5, 3], [2, 2, 2, 2]]
    docs_a, doc_b = [_pushes_doc(a1), _pushes_doc(a2)], _pushes_doc(b)
    out = results_comparison(docs_a, [doc_b], "1-2", "3-4")
    pooled = (np.array(a1) + np.array(a2)) / 2
    assert out["trials"] == 3 and out["a"]["results"] == 2
    assert out["a"]["by_iteration"] == pytest.approx(pooled.mean(axis=0), abs=1e-4)
    change = pooled[:, 2:].mean(axis=1) - pooled[:, :2].mean(axis=1)
    assert out["a"]["late_minus_early"]["mean"] == pytest.approx(change.mean()) == pytest.approx(-4 / 3)
    assert out["b"]["late_minus_early"]["mean"] == pytest.approx(-4 / 3)
    per_trial_d = pooled.mean(axis=1) - np.array(b).mean(axis=1)  # paired trial by trial, not shuffled
    d = out["a_minus_b"]["pushes_to_goal"]
    assert d["mean"] == pytest.approx(per_trial_d.mean()) and d["ci95"] == bootstrap_ci(per_trial_d, 0)
    change_d = change - (np.array(b)[:, 2:].mean(axis=1) - np.array(b)[:, :2].mean(axis=1))
    assert out["a_minus_b"]["late_minus_early"]["ci95"] == bootstrap_ci(change_d, 0)
    one = paired_difference(docs_a[0], doc_b)
    assert results_comparison(docs_a[:1], [doc_b])["a_minus_b"]["pushes_to_goal"]["mean"] == pytest.approx(
        one["mean_difference"]
    )
    for s in (out["a"]["pushes_to_goal"], out["a"]["late_minus_early"], d):
        assert s["ci95"][0] <= s["mean"] <= s["ci95"][1]
    other = _pushes_doc(b)
    other["runs"][0]["seed"] = 99
    with pytest.raises(InvalidArgumentError, match="same trial seeds"):
        results_comparison(docs_a, [other])
    with pytest.raises(InvalidArgumentError, match="4 and 3 iterations a trial"):
        results_comparison(docs_a, [_pushes_doc([row[:3] for row in b])])
    with pytest.raises(InvalidArgumentError, match="4 and 3 iterations a trial"):
        results_comparison([docs_a[0], _pushes_doc([row[:3] for row in a2])])
    with pytest.raises(InvalidArgumentError, match="`late` = '3-5'"):
        results_comparison(docs_a, [], "1-2", "3-5")
    paths = []
    for k, doc in enumerate([*docs_a, doc_b]):
        paths.append(str(tmp_path / f"{k}.json"))
        json.dump(doc, open(paths[-1], "w"))
    assert cli.main(["compare-results", *paths[:2], "--minus", paths[2], "--early", "1-2", "--late", "3-4"]) == 0
    text = capsys.readouterr().out
    assert "late − early: -1.33" in text and f"pushes to goal: {d['mean']:+.2f}" in text
