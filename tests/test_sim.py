"""The low-level Python API: loading, pushing, errors that name the field, determinism."""

import json
import subprocess
import sys

import numpy as np
import pmet
import pytest
from pmet.errors import InvalidArgumentError, PmetError, ScenarioError


def test_shipped_scenarios_load_and_push():
    assert {"peanut", "peanut-sticky-small", "peanut-sticky-large", "kidney", "disc", "ellipse"} <= set(
        pmet.scenarios()
    )
    for name in pmet.scenarios():
        sim = pmet.Sim(name, seed=1)
        p, n = sim.surface_point(0.3)
        r = sim.push(p, n, 0.005)
        assert r.ok and r.contact_found, r.detail
        assert r.robot_time > r.simulated_time > 0
        assert r.object_travel > 0.6 * 0.005, "a normal push moves the object along the push"
        assert np.allclose(sim.object_pose, r.pose_after)


def test_push_trace_and_force_estimate():
    sim = pmet.Sim("disc", seed=0)
    p, n = sim.surface_point(0.0)
    r = sim.push(p, n, 0.01, trace=True)
    tr = r.trace
    assert set(tr) >= {"t", "tip", "object", "force_est", "contact_force", "contact", "stuck"}
    pushing = tr["phase"] == 1
    # steady pushing of a uniform disc: force ≈ mu m g, from motor torques and from the solver
    mu_m_g = 0.3 * sim.mass * 9.81
    assert abs(r.force_est.mean - mu_m_g) < 0.15 * mu_m_g
    assert abs(r.contact_force.mean - mu_m_g) < 0.15 * mu_m_g
    assert tr["contact"][pushing].mean() > 0.95


def test_bad_arguments_raise_and_the_sim_keeps_working():
    sim = pmet.Sim("peanut", seed=0)
    p, n = sim.surface_point(0.2)
    with pytest.raises(InvalidArgumentError, match="`length`"):
        sim.push(p, n, float("nan"))
    with pytest.raises(InvalidArgumentError, match="`direction`"):
        sim.push(p, (0.0, 0.0), 0.01)
    with pytest.raises(InvalidArgumentError, match="`pose`"):
        sim.set_object_pose((1.0, 0.0, 0.0))
    with pytest.raises(InvalidArgumentError, match="`u`"):
        sim.surface_point(1.5)
    assert sim.push(p, n, 0.005).ok


def test_bad_scenarios_name_the_field():
    sc = pmet.load_scenario("peanut")
    sc["object"]["mass"] = -1.0
    with pytest.raises(ScenarioError, match=r"`object\.mass`.*-1"):
        pmet.Sim(sc)
    sc = pmet.load_scenario("peanut")
    sc["object"]["support"]["cell_size"] = 0.004
    with pytest.raises(ScenarioError, match=r"object\.support\.cell_size.*unknown field"):
        pmet.Sim(sc)
    sc = pmet.load_scenario("peanut")
    sc["object"]["support"]["regions"] = []
    with pytest.raises(ScenarioError, match=r"`object\.support\.regions`"):
        pmet.Sim(sc)
    for bad in (0.0, -1e-4, float("nan")):  # NaN is refused when the scenario's JSON is parsed
        sc = pmet.load_scenario("peanut")
        sc["physics"]["contact_prediction"] = bad
        with pytest.raises(ScenarioError, match=r"`physics\.contact_prediction`"):
            pmet.Sim(sc)
    sc = pmet.load_scenario("peanut")
    sc["physics"]["finger_contact"] = "both"
    with pytest.raises(ScenarioError, match=r"physics\.finger_contact.*both"):
        pmet.Sim(sc)
    with pytest.raises(ScenarioError, match="unknown scenario"):
        pmet.Sim("no-such-scenario")
    assert issubclass(ScenarioError, PmetError)


def test_unreachable_and_missed_pushes_report_status():
    sim = pmet.Sim("disc", seed=0)
    r = sim.push((0.0, 0.09), (1.0, 0.0), 0.01)
    assert r.status == "no_contact" and not r.contact_found
    r = sim.push((0.149, 0.0), (-1.0, 0.0), 0.01)
    assert r.status == "out_of_workspace" and r.ticks == 0


def test_resting_object_does_not_creep():
    sim = pmet.Sim("kidney", seed=2)
    p, n = sim.surface_point(0.4)
    sim.push(p, n, 0.01)
    before = sim.object_pose
    sim.idle(2.0)
    assert np.array_equal(before, sim.object_pose)


_SCRIPT = """
import json, pmet
sim = pmet.Sim("peanut-sticky-large", seed=7)
out = []
for u, l in [(0.1, 0.004), (0.5, 0.012), (0.8, 0.002)]:
    p, n = sim.surface_point(u)
    r = sim.push(p, n, l)
    out.append([float(v).hex() for v in list(r.delta_table) + [r.robot_time, r.force_est.mean]])
print(json.dumps(out))
"""


def test_seeded_runs_are_bit_identical_across_processes():
    runs = [
        subprocess.run([sys.executable, "-c", _SCRIPT], capture_output=True, text=True, check=True).stdout
        for _ in range(2)
    ]
    assert runs[0] == runs[1]
    here = {}
    exec(compile(_SCRIPT.replace("print(json.dumps(out))", "here['out'] = out"), "<s>", "exec"), {"here": here})
    assert json.loads(runs[0]) == here["out"]


@pytest.mark.parametrize("name", ["disc", "peanut"])
def test_contact_threshold_separates_approach_from_impact(name):
    """At the default tick the accelerometer's contact threshold lies between the largest
    reading of the approach before any contact impulse and the smallest impact peak (the
    largest reading of the first three ticks with an impulse): the approach detects contact
    from the dynamics, for pushes at up to ±0.3 rad from the normal."""
    threshold = pmet.load_scenario(name)["push"]["contact_accel"]
    sim = pmet.Sim(name, seed=0)
    before, peaks = [], []
    for k in range(14):
        sim.set_object_pose((0.0, 0.0, 0.0))
        p, n = sim.surface_point(k / 14)
        tilt = (k % 7 - 3) * 0.1
        c, s = np.cos(tilt), np.sin(tilt)
        r = sim.push(p, (c * n[0] - s * n[1], s * n[0] + c * n[1]), 0.005, trace=True)
        assert r.status == "ok"
        a = np.hypot(*np.asarray(r.trace["accel"]).T)
        first = np.flatnonzero(np.hypot(*np.asarray(r.trace["contact_force"]).T) > 0)[0]
        before.append(a[:first].max() if first else 0.0)
        peaks.append(a[first : first + 3].max())
    assert max(before) < threshold < min(peaks), (max(before), min(peaks))
