"""Perception from Python: arrays out, errors for bad clouds, determinism, accuracy."""

import numpy as np
import pmet
import pytest
from pmet.bench.perception import point_to_polyline
from pmet.errors import InvalidArgumentError, PerceptionError
from pmet.perception import fit_shape, localize


def test_acquire_returns_arrays_and_fixes_the_model_frame():
    sim = pmet.Sim("kidney", seed=3)
    assert sim.true_model_pose is None
    acq = sim.acquire()
    m = acq.model
    assert m.control_points.ndim == 2 and m.control_points.shape[1] == 2
    assert m.push_points.shape == m.push_normals.shape
    assert np.allclose(np.linalg.norm(m.push_normals, axis=1), 1.0)
    assert np.allclose(m.control_points.mean(axis=0), 0.0, atol=1e-12), "M is at the control points' centroid"
    assert np.array_equal(sim.true_model_pose, m.acquisition_pose)
    # the fitted outline lies on the true one
    d = point_to_polyline(sim.outline(), m.control_points + m.acquisition_pose[:2])
    assert d.mean() < 6e-4 and d.max() < 2e-3
    assert acq.trace.cloud.shape == acq.trace.sensor.shape and acq.trace.robot_time > 0


def test_localization_after_a_push_tracks_the_true_model_pose():
    sim = pmet.Sim("peanut", seed=0)
    acq = sim.acquire()
    est = acq.model.acquisition_pose
    for u in [0.1, 0.4, 0.7]:
        p, n = sim.surface_point(u)
        assert sim.push(p, n, 0.008).ok
        loc = sim.localize(acq.model, est)  # warm start from the previous estimate
        est = loc.estimate.pose
        err = est - sim.true_model_pose
        assert np.hypot(err[0], err[1]) < 5e-4 and abs(np.degrees(err[2])) < 0.6, err


def test_bad_clouds_raise_clear_errors():
    with pytest.raises(InvalidArgumentError, match="`cloud`"):
        fit_shape(np.zeros((0, 2)))
    line = np.stack([np.linspace(0, 0.05, 60), np.zeros(60)], axis=1)
    with pytest.raises(InvalidArgumentError, match="collinear"):
        fit_shape(line)
    a = np.linspace(0, 2 * np.pi, 100, endpoint=False)
    circle = np.stack([0.04 * np.cos(a), 0.04 * np.sin(a)], axis=1)
    bad = circle.copy()
    bad[5, 0] = np.nan
    with pytest.raises(InvalidArgumentError, match=r"cloud\[5\]"):
        fit_shape(bad)
    model = fit_shape(circle)
    with pytest.raises(PerceptionError, match="badly"):
        localize(model.control_points * 0.5, circle, model.acquisition_pose)


def test_acquisition_is_bit_identical_per_seed():
    a = pmet.Sim("ellipse", seed=5).acquire()
    b = pmet.Sim("ellipse", seed=5).acquire()
    assert np.array_equal(a.model.control_points, b.model.control_points)
    assert np.array_equal(a.trace.cloud, b.trace.cloud)


def test_perception_settings_are_validated():
    a = np.linspace(0, 2 * np.pi, 100, endpoint=False)
    circle = np.stack([0.04 * np.cos(a), 0.04 * np.sin(a)], axis=1)
    with pytest.raises(InvalidArgumentError, match="push_point_spacing"):
        fit_shape(circle, push_point_spacing=0.0)
    with pytest.raises(InvalidArgumentError, match="control_spacing"):
        fit_shape(circle, control_spacing=1e-9)
    # settings cross as a dict; a value of the wrong type or an unknown field is named
    with pytest.raises(InvalidArgumentError, match="field `control_spacing`"):
        fit_shape(circle, control_spacing="1 mm")
    with pytest.raises(InvalidArgumentError, match="unknown field `bogus`"):
        fit_shape(circle, bogus=1.0)
    sc = pmet.load_scenario("disc")
    sc["perception"]["reading_spacing"] = 1e-9
    with pytest.raises(pmet.errors.ScenarioError, match=r"perception\.reading_spacing"):
        pmet.Sim(sc)
