"""The agents beyond the paper: the lookahead planner and the map prior learned across trials."""

import json
import os
import subprocess
import sys
from types import SimpleNamespace

import numpy as np
import pytest
from pmet.agents import ManipulationMap
from pmet.agents.prior import GRID, MapPrior, prior_agent, to_frame_c, to_frame_m
from pmet.errors import InvalidArgumentError
from pmet.evaluation.runner import evaluate
from pmet.learn.prior import fit_prior, train_prior


def trap():
    """A and B translate M along x turning it ±5 rad/m, C translates without turning but at most
    10 mm; the goal is 20 mm along x (the Rust unit test's case, through the Python API)."""
    m = ManipulationMap([[0, -0.01], [0, 0.01], [0, 0]], [[1, 0]] * 3, seed=0)
    m.set_entries([[1, 0, 5], [1, 0, -5], [1, 0, 0]], [2.0, 2.0, 0.3 + 0.2 * 1.7])
    cp = [[0.01, 0], [-0.01, 0], [0, 0.01], [0, -0.01]]
    return m, cp


def test_lookahead_finds_the_two_push_plan_that_greedy_misses():
    m, cp = trap()
    k, length, metric = m.best_push((0, 0, 0), (0.02, 0, 0), cp)
    assert (k, length) == (0, pytest.approx(0.02))
    plan = m.plan_lookahead((0, 0, 0), (0.02, 0, 0), cp)
    assert plan["first"]["index"] == 2 and plan["first"]["length"] == pytest.approx(0.01)
    assert [p[0] for p in plan["pushes"]] == [2, 2] and plan["arrives"] and plan["metric"] < 1e-20
    one = m.plan_lookahead((0, 0, 0), (0.02, 0, 0), cp, depth=1)
    assert (one["first"]["index"], one["first"]["length"], one["first"]["metric"]) == (k, length, metric)


def test_bad_lookahead_and_prior_entries_name_the_field():
    m, cp = trap()
    with pytest.raises(InvalidArgumentError, match="depth"):
        m.plan_lookahead((0, 0, 0), (0.02, 0, 0), cp, depth=0)
    with pytest.raises(InvalidArgumentError, match="bem"):
        m.plan_lookahead((0, 0, 0), (0.02, 0, 0), cp, bem=3)
    with pytest.raises(InvalidArgumentError, match=r"w\[1\]"):
        m.set_entries(np.zeros((3, 3)), [1.0, 0.0, 1.0])
    with pytest.raises(InvalidArgumentError, match="one row per push point"):
        m.set_entries(np.zeros((2, 3)), [1.0, 1.0])


def test_frame_c_conversion_is_the_rigid_motion_of_cs_origin():
    rng = np.random.default_rng(0)
    frame = np.array([0.013, -0.007, 0.9])
    q = rng.normal(size=(50, 3))
    v_c, om = to_frame_c(q, frame)
    assert np.allclose(to_frame_m(v_c, om, frame), q)
    # a pure turn about M's origin moves C's origin at ω × f, seen in C's axes
    v_c, _ = to_frame_c(np.array([[0.0, 0.0, 2.0]]), frame)
    f, phi = frame[:2], frame[2]
    v_m = 2.0 * np.array([-f[1], f[0]])
    c, s = np.cos(-phi), np.sin(-phi)
    assert np.allclose(v_c[0], [c * v_m[0] - s * v_m[1], s * v_m[0] + c * v_m[1]])


def test_a_prior_fitted_in_two_frames_gives_each_trial_the_same_motion_of_c():
    # The truth, in C: C's origin moves along the inward normal of a circle with a turn that
    # depends on the place. Two trials see it through different model frames M.
    k = 120
    u = (np.arange(k) + 0.5) / k
    ang = 2 * np.pi * u
    pts_c = 0.05 * np.column_stack([np.cos(ang), np.sin(ang)])
    v_true = -np.column_stack([np.cos(ang), np.sin(ang)])
    om_true = 8.0 * np.sin(ang)

    def trial(frame):
        # points in M: p_M = R(φ) p_C + f
        c, s = np.cos(frame[2]), np.sin(frame[2])
        pts_m = pts_c @ np.array([[c, s], [-s, c]]) + frame[:2]
        model = SimpleNamespace(
            frame=np.asarray(frame), push_positions=u, push_points=pts_m, push_normals=v_true @ [[c, s], [-s, c]]
        )
        m = SimpleNamespace(q=to_frame_m(v_true, om_true, np.asarray(frame)), w=np.full(k, 1.3))
        return model, m

    a, b = trial([0.01, 0.02, 0.4]), trial([-0.03, 0.005, -2.2])
    prior = fit_prior([a, b], "circle", bandwidth=0.002, weight=1.0)
    for model, m in (a, b):
        q, w = prior.entries_for(model)
        # the kernel smooths over ±2 mm of a 314 mm outline: the truth to within its curvature
        assert np.allclose(q, m.q, atol=0.02), np.abs(q - m.q).max()
        assert np.all(w == 1.0)


def test_training_is_deterministic_and_seeds_are_kept_apart(tmp_path):
    kw = dict(trials=2, iterations=2, seed=1000, validation_trials=1, weights=(0.3, 2.0), progress=False)
    p1, p2 = train_prior("peanut", **kw), train_prior("peanut", **kw)
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    p1.save(str(a))
    p2.save(str(b))
    assert a.read_bytes() == b.read_bytes()
    d = json.loads(a.read_text())
    assert d["meta"]["seed"] == 1000 and d["meta"]["validation_seed"] == 1001 and len(d["turn"]) == GRID
    assert MapPrior.load(str(a)).weight in (0.3, 2.0)
    # evaluation on trial seeds it never saw works, in the protocol, from the saved file
    r = evaluate(f"map_prior:{a}", "peanut", 1, 2, seed=0, progress=False)
    assert r["summary"]["pushes_to_goal"] > 0 and r["agent"] == f"map_prior:{a}"
    # its training trial seeds (1000 · 10007 + t) are refused, and so is another table
    with pytest.raises(InvalidArgumentError, match="trained on"):
        evaluate(prior_agent(str(a)), "peanut", 1, 1, seed=1000, progress=False)
    with pytest.raises(InvalidArgumentError, match="trained on 'peanut'"):
        evaluate(prior_agent(str(a)), "kidney", 1, 1, seed=0, progress=False)


def test_a_bad_prior_path_is_one_error_line_and_exit_2(tmp_path):
    bad = tmp_path / "nope.json"
    bad.write_text("{}")
    for spec in (f"map_prior:{tmp_path / 'missing.json'}", f"map_prior_lookahead:{bad}"):
        r = subprocess.run(
            [sys.executable, "-m", "pmet", "eval", "--agent", spec, "--trials", "1", "--iterations", "1"],
            capture_output=True,
            text=True,
            cwd=tmp_path,
        )
        assert r.returncode == 2, r.stderr
        # the missing file is refused as the argument is parsed, the damaged one as it is loaded
        assert ("no file or directory" in r.stderr or "map prior" in r.stderr) and "Traceback" not in r.stderr
        assert len(r.stderr.strip().splitlines()) == 1, r.stderr
        assert not os.path.exists(tmp_path / "results")


def ellipse_model(a, b, frame, k=120):
    """A TrialModel-like ellipse with semi-axes a, b (m) in C, seen through model frame ``frame``
    (the pose of C in M): push points counter-clockwise, inward unit normals."""
    from pmet.agents.prior import _rot

    t = 2 * np.pi * (np.arange(k) + 0.5) / k
    p_c = np.column_stack([a * np.cos(t), b * np.sin(t)])
    n_c = -np.column_stack([np.cos(t) / a, np.sin(t) / b])
    n_c /= np.linalg.norm(n_c, axis=1, keepdims=True)
    frame = np.asarray(frame, float)
    return SimpleNamespace(
        frame=frame,
        push_positions=t / (2 * np.pi),
        push_points=_rot(p_c, frame[2]) + frame[:2],
        push_normals=_rot(n_c, frame[2]),
    )


def test_shape_features_of_a_disc_are_its_analytic_geometry():
    from pmet.agents.prior import shape_features

    r = 0.04
    x, n, t, size = shape_features(ellipse_model(r, r, [0.01, -0.02, 1.1], k=400))
    # L = √(πR²) (the polygon's area, within its discretisation); the push line passes through
    # the centre, the point lies R behind it along the inward normal, and κ = 1/R
    assert size == pytest.approx(r * np.sqrt(np.pi), rel=1e-4)
    assert np.allclose(x[:, 0], 0.0, atol=1e-9)
    assert np.allclose(x[:, 1], -1 / np.sqrt(np.pi), rtol=1e-4)
    assert np.allclose(x[:, 2], np.sqrt(np.pi), rtol=1e-3)
    assert np.allclose(np.sum(n * t, axis=1), 0.0)


def test_a_shape_prior_carries_a_geometric_law_to_an_object_it_never_saw():
    # The law: C moves along the push normal at 1 m/m, across it at 0.3·(d/L), and turns at
    # 4·(d/L)/L rad/m: a push off the centre turns the object in proportion to its moment arm.
    from pmet.agents.prior import shape_features, to_frame_c
    from pmet.learn.prior import fit_shape_prior

    def maps(model):
        x, n, t, size = shape_features(model)
        d = x[:, 0]
        v_c = n + (0.3 * d)[:, None] * t
        return SimpleNamespace(q=to_frame_m(v_c, 4.0 * d / size, model.frame), w=np.full(len(d), 1.3))

    # training objects of aspect ratios around the unseen one's, each in its own model frame
    train = [
        ellipse_model(0.06, 0.03, [0.002, 0.001, 0.3]),
        ellipse_model(0.05, 0.035, [-0.01, 0.0, -2.0]),
        ellipse_model(0.06, 0.05, [0.0, 0.01, 1.0]),
        ellipse_model(0.07, 0.045, [0.004, -0.002, -0.7]),
    ]
    prior = fit_shape_prior([(m, maps(m)) for m in train], ["a", "b", "c", "d"], bandwidth=0.1, weight=1.0)
    unseen = ellipse_model(0.055, 0.04, [0.005, -0.004, 2.5])
    q, w = prior.entries_for(unseen)
    truth = maps(unseen).q
    v_got, om_got = to_frame_c(q, unseen.frame)
    v_true, om_true = to_frame_c(truth, unseen.frame)
    assert np.abs(v_got - v_true).max() < 0.05
    assert np.abs(om_got - om_true).max() < 0.1 * np.abs(om_true).max(), np.abs(om_got - om_true).max()
    assert np.all(w == 1.0)


def test_benchmark_agents_reports_every_agent_against_the_greedy_map(tmp_path):
    # the shipped priors, so nothing is trained here; one tiny evaluation per agent
    from pmet.bench.agents import main

    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    args = dict(
        scenarios=["peanut", "kidney"],
        seeds=[0],
        trials=1,
        iterations=2,
        out=str(tmp_path),
        models=os.path.join(root, "models"),
        validation_seed=1001,
    )
    with pytest.raises(InvalidArgumentError, match="validation_seed"):
        main(**{**args, "validation_seed": 0})  # a choice made on the evaluation seed
    assert main(**args) == 0
    d = json.loads((tmp_path / "agents.json").read_text())
    assert (tmp_path / "agents_curves.png").stat().st_size > 0
    peanut, kidney = d["scenarios"]["peanut"]["agents"], d["scenarios"]["kidney"]["agents"]
    assert len(peanut) == 4 and len(kidney) == 6  # the shape prior never saw the kidney
    assert peanut["map (paper, greedy)"]["seeds"][0]["vs_greedy"] is None
    for a in list(peanut.values())[1:] + list(kidney.values())[1:]:
        v = a["seeds"][0]["vs_greedy"]
        assert set(v["ladder"]) == {"1", "2", "5", "10"} and len(v["pushes_ci95"]) == 2
    assert d["decision_ms"]["scenario"] == "peanut"
    assert all(ms > 0 for k, ms in d["decision_ms"].items() if k != "scenario")
    # the lookahead's settings were chosen on the validation seed, among every variant
    from pmet.bench.agents import LOOKAHEAD_VARIANTS

    assert d["validation_seed"] == 1001 and len(d["lookahead"]["validation"]) == len(LOOKAHEAD_VARIANTS)
    assert d["lookahead"]["chosen"] in [c for _, c in LOOKAHEAD_VARIANTS]


def test_a_prior_trained_on_a_scenario_file_evaluates_on_that_file(tmp_path):
    import pmet

    sc = pmet.load_scenario("peanut")
    sc["name"] = "my-peanut"
    path = tmp_path / "my.json"
    path.write_text(json.dumps(sc))
    prior = train_prior(str(path), trials=1, iterations=2, validation_trials=1, weights=(1.0,), progress=False)
    assert prior.scenario == "my-peanut"  # the table's own name, not the file's path
    prior.save(str(tmp_path / "p.json"))
    r = evaluate(f"map_prior:{tmp_path / 'p.json'}", str(path), 1, 1, seed=0, progress=False)
    assert r["summary"]["pushes_to_goal"] > 0


def test_a_shape_prior_far_from_its_training_falls_back_to_the_papers_entry():
    from pmet.agents.prior import ShapePrior

    model = ellipse_model(0.05, 0.03, [0.0, 0.0, 0.4])
    far = ShapePrior(
        scenarios=["x"],
        features=np.array([[50.0, 50.0, 50.0], [51.0, 49.0, 52.0]]),
        targets=np.array([[1.0, 0.0, 0.0], [1.0, 0.1, 0.2]]),
        evidence=np.array([1.0, 1.0]),
        scale=np.array([0.1, 0.1, 0.1]),
        bandwidth=0.25,
        weight=5.0,
    )
    q, w = far.entries_for(model)
    assert np.allclose(q[:, :2], model.push_normals) and np.all(q[:, 2] == 0) and np.all(w == 0.3)


def test_a_damaged_prior_file_is_one_error(tmp_path):
    from pmet.agents.prior import load_prior

    for body in ({"schema": 1, "grid": GRID}, {"schema": 1, "kind": "shape", "features": [1, 2]}):
        p = tmp_path / "bad.json"
        p.write_text(json.dumps(body))
        with pytest.raises(InvalidArgumentError, match="damaged map prior"):
            load_prior(str(p))
