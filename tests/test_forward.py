"""The learned forward model as a map prior (:class:`pmet.agents.prior.ForwardPrior`): its
features, its numpy inference against a network written out by hand, its entries in frame M
against the rigid-motion law, its file and its seeds. Training (torch) is in tests/test_rl.py."""

import json
import math

import numpy as np
import pytest
from pmet.agents.prior import FORWARD_OFFSETS, ForwardPrior, forward_features, load_prior, shape_features
from pmet.errors import InvalidArgumentError
from pmet.evaluation.runner import evaluate
from test_beyond import ellipse_model


def _prior(seed=0, hidden=(5, 4), weight=5.0, low=-10.0, high=10.0):
    rng = np.random.default_rng(seed)
    sizes = [18, *hidden, 3]
    layers = [(rng.normal(size=(a, b)) / math.sqrt(a), rng.normal(size=b) * 0.1) for a, b in zip(sizes, sizes[1:])]
    return ForwardPrior(
        scenarios=["suite:train"],
        layers=layers,
        x_mean=rng.normal(size=18) * 0.1,
        x_scale=rng.uniform(0.5, 2.0, size=18),
        y_mean=np.array([0.8, 0.0, 0.1]),
        y_scale=np.array([0.2, 0.1, 0.5]),
        y_low=np.full(3, low),
        y_high=np.full(3, high),
        weight=weight,
        meta={"seed": 1000, "trials": 3, "validation_seed": 1001, "validation_trials": 2},
    )


def test_features_of_an_ellipse_are_its_geometry_around_each_point():
    a, b, k = 0.05, 0.03, 128
    model = ellipse_model(a, b, [0.02, -0.01, 0.7], k=k)
    x, n, t, size = forward_features(model)
    local = shape_features(model)[0]
    assert x.shape == (k, 18) and size == pytest.approx(math.sqrt(math.pi * a * b), rel=1e-3)
    # the point's own three, then each neighbourhood offset's on either side, in outline order
    assert np.array_equal(x[:, :3], local)
    for j, f in enumerate(FORWARD_OFFSETS):
        o = round(f * k)
        assert np.array_equal(x[:, 3 + 6 * j : 6 + 6 * j], np.roll(local, -o, axis=0))
        assert np.array_equal(x[:, 6 + 6 * j : 9 + 6 * j], np.roll(local, o, axis=0))
    # the whole outline's: moment-arm spread, elongation b/a (the points' second moments of an
    # ellipse sampled evenly in its parameter are a²/2 and b²/2), size over 0.1 m
    assert np.allclose(x[:, 16], b / a, rtol=1e-9)
    assert np.allclose(x[:, 17], size / 0.1)
    assert np.all(x[:, 15] > 0.05)
    # the features are those of the object, not of where the trial's model frame put it
    x2 = forward_features(ellipse_model(a, b, [-0.03, 0.04, -2.1], k=k))[0]
    assert np.allclose(x, x2, atol=1e-9)


def test_a_disc_has_no_spread_and_no_elongation_to_speak_of():
    x = forward_features(ellipse_model(0.04, 0.04, [0.0, 0.0, 0.3], k=200))[0]
    assert np.allclose(x[:, 15], 0.0, atol=1e-9) and np.allclose(x[:, 16], 1.0)


def test_inference_is_the_network_written_out_by_hand():
    prior = _prior(hidden=(5, 4))
    x = np.random.default_rng(3).normal(size=(7, 18))
    got = prior.predict(x)
    for i in range(len(x)):
        h = [(x[i, j] - prior.x_mean[j]) / prior.x_scale[j] for j in range(18)]
        for li, (w, b) in enumerate(prior.layers):
            h = [sum(h[r] * w[r, c] for r in range(len(h))) + b[c] for c in range(w.shape[1])]
            if li < len(prior.layers) - 1:
                h = [math.tanh(v) for v in h]
        want = [h[c] * prior.y_scale[c] + prior.y_mean[c] for c in range(3)]
        assert np.allclose(got[i], want, rtol=1e-12, atol=1e-12)
    # the prediction is never beyond the training targets' percentiles
    tight = _prior(hidden=(5, 4), low=0.7, high=0.9)
    assert np.all((tight.predict(x) >= 0.7) & (tight.predict(x) <= 0.9))


def test_entries_move_c_as_predicted_in_the_pushs_own_axes():
    prior = _prior(seed=1, weight=7.5)
    frame = np.array([0.015, -0.02, 1.3])
    model = ellipse_model(0.05, 0.035, frame, k=96)
    x, n, t, size = forward_features(model)
    y = prior.predict(x)
    q, w = prior.entries_for(model)
    assert q.shape == (96, 3) and np.all(w == 7.5)
    # M moves at q[:2] (in M) and turns at q[2]; C's origin sits at f in M and so moves at
    # q[:2] + ω × f, which in C (turned by -φ) is the predicted motion along n and t
    c, s = math.cos(frame[2]), math.sin(frame[2])
    for k in range(96):
        vx = q[k, 0] - q[k, 2] * frame[1]
        vy = q[k, 1] + q[k, 2] * frame[0]
        v_c = np.array([c * vx + s * vy, -s * vx + c * vy])
        assert v_c @ n[k] == pytest.approx(y[k, 0], abs=1e-12)
        assert v_c @ t[k] == pytest.approx(y[k, 1], abs=1e-12)
        assert q[k, 2] * size == pytest.approx(y[k, 2], abs=1e-12)


def test_a_saved_forward_prior_loads_evaluates_and_refuses_its_seeds(tmp_path):
    prior = _prior(seed=2)
    path = tmp_path / "fw.json"
    prior.save(str(path))
    again = load_prior(str(path))
    assert isinstance(again, ForwardPrior) and again.weight == prior.weight
    x = np.random.default_rng(5).normal(size=(4, 18))
    assert np.allclose(again.predict(x), prior.predict(x), atol=1e-9)
    prior.save(str(tmp_path / "fw2.json"))
    assert (tmp_path / "fw2.json").read_bytes() == path.read_bytes()
    r = evaluate(f"map_prior:{path}", "suite:validation", 1, 2, seed=0, progress=False)
    assert r["summary"]["pushes_to_goal"] > 0
    # the trial seeds it was trained (1000 · 10007 + t) or validated on are refused
    with pytest.raises(InvalidArgumentError, match="trained on"):
        evaluate(f"map_prior:{path}", "suite:validation", 1, 1, seed=1001, progress=False)


@pytest.mark.parametrize(
    "damage",
    [
        lambda d: d["layers"].pop(),  # the last layer no longer gives 3 outputs
        lambda d: d["layers"][0]["bias"].pop(),
        lambda d: d.pop("x_scale"),
    ],
)
def test_a_damaged_forward_prior_is_one_error(tmp_path, damage):
    d = _prior().to_json()
    damage(d)
    p = tmp_path / "bad.json"
    p.write_text(json.dumps(d))
    with pytest.raises(InvalidArgumentError, match="damaged map prior"):
        load_prior(str(p))
