"""The angled action (``PMETPushAngles-v0``): a third component, the push direction's angle to
the inward normal. Its own id (Gymnasium's convention for a new action space), the same task
otherwise: ``a₂ = 0`` is ``PMETPush-v0``'s push bit for bit, the direction is the normal turned
by ``a₂ · MAX_PUSH_ANGLE``, and an off-normal push turns a disc the way the torque of a force at
its rim says."""

import json
import os
import pickle

import gymnasium as gym
import numpy as np
import pmet  # noqa: F401  (registers the ids)
import pytest
from pmet import _core
from pmet.errors import InvalidArgumentError


def test_its_own_id_with_a_three_component_action_and_the_two_component_id_unchanged():
    env = gym.make("PMETPushAngles-v0")
    assert env.action_space == gym.spaces.Box(-1, 1, (3,), np.float32)
    d = gym.make("PMETPushAngles-v0", action_mode="discrete", point_bins=40)
    assert list(d.action_space.nvec) == [40, _core.LENGTH_BINS, _core.ANGLE_BINS]
    assert gym.make("PMETPush-v0").action_space.shape == (2,)
    with pytest.raises(InvalidArgumentError, match="`push_angles` = True.*PMETPushAngles-v0"):
        gym.make("PMETPush-v0", push_angles=True)
    with pytest.raises(InvalidArgumentError, match="`push_angles` = False"):
        gym.make("PMETPushAngles-v0", push_angles=False)
    env.reset(seed=0)
    with pytest.raises(InvalidArgumentError, match=r"expected shape \(3,\)"):
        env.step(np.zeros(2, np.float32))
    with pytest.raises(InvalidArgumentError, match="within \\[-1, 1\\]"):
        env.step(np.array([0.0, 0.0, 1.5], np.float32))
    env.step(np.zeros(3, np.float32))  # the env keeps working


def test_a_zero_angle_is_the_normal_push_bit_for_bit_and_the_two_component_info_has_no_angle():
    plain, angled = gym.make("PMETPush-v0"), gym.make("PMETPushAngles-v0")
    po, _ = plain.reset(seed=4)
    ao, _ = angled.reset(seed=4)
    np.testing.assert_array_equal(po, ao)
    for a in ([0.1, 0.4], [-0.6, -0.2], [0.8, 0.9]):
        po, pr, pt, ptr, pi = plain.step(np.array(a, np.float32))
        ao, ar, at, atr, ai = angled.step(np.array(a + [0.0], np.float32))
        np.testing.assert_array_equal(po, ao)
        assert (pr, pt, ptr) == (ar, at, atr)
        assert "angle" not in pi["push"] and ai["push"]["angle"] == 0.0
        assert pi["push"]["direction"] == ai["push"]["direction"]


@pytest.mark.parametrize("a2", [-1.0, -0.3, 0.5, 1.0])
def test_the_direction_is_the_normal_turned_by_the_angle(a2):
    plain, angled = gym.make("PMETPush-v0"), gym.make("PMETPushAngles-v0")
    plain.reset(seed=6)
    angled.reset(seed=6)
    n = np.array(plain.step(np.array([0.3, 0.0], np.float32))[4]["push"]["direction"])
    info = angled.step(np.array([0.3, 0.0, a2], np.float32))[4]
    alpha = float(np.float32(a2)) * _core.MAX_PUSH_ANGLE
    c, s = np.cos(alpha), np.sin(alpha)
    np.testing.assert_allclose(info["push"]["direction"], [c * n[0] - s * n[1], s * n[0] + c * n[1]], atol=1e-12)
    assert info["push"]["angle"] == pytest.approx(alpha)


def test_discrete_angle_bins_span_the_maximum_angle():
    env = gym.make("PMETPushAngles-v0", action_mode="discrete", point_bins=40)
    env.reset(seed=1)
    for j, want in (
        (0, -_core.MAX_PUSH_ANGLE),
        (_core.ANGLE_BINS // 2, 0.0),
        (_core.ANGLE_BINS - 1, _core.MAX_PUSH_ANGLE),
    ):
        e = gym.make("PMETPushAngles-v0", action_mode="discrete", point_bins=40)
        e.reset(seed=1)
        assert e.step(np.array([5, 10, j]))[4]["push"]["angle"] == pytest.approx(want)
    with pytest.raises(InvalidArgumentError, match=f"angle bin in 0..{_core.ANGLE_BINS}"):
        env.step(np.array([5, 10, _core.ANGLE_BINS]))


def test_an_off_normal_push_turns_a_disc_as_the_torque_at_its_rim_says():
    """A force along d at rim point p of a disc of centre c has torque (p − c) × d. With the
    inward normal n = (c − p)/r turned by α, the torque is −r sin α: a normal push (through the
    centre) turns nothing, a counter-clockwise turned one turns the disc clockwise, and more the
    larger |α|."""
    turns = {}
    for a2 in (-1.0, -0.5, 0.0, 0.5, 1.0):
        env = gym.make("PMETPushAngles-v0", scenario="disc")
        _, info = env.reset(seed=3)
        before = info["true_pose"][2]
        after = env.step(np.array([0.2, 0.3, a2], np.float32))[4]
        assert after["push"]["status"] == "ok"
        turns[a2] = after["true_pose"][2] - before
    assert abs(turns[0.0]) < 0.01
    for a2 in (0.5, 1.0):
        assert turns[a2] < -0.05 and turns[-a2] > 0.05  # the sign of −sin α
    assert abs(turns[1.0]) > abs(turns[0.5]) and abs(turns[-1.0]) > abs(turns[-0.5])


def test_every_front_gives_the_single_envs_bits():
    from pmet.envs.remote import RemoteEnv, ServerProcess

    actions = np.array([[0.2, 0.1, 0.4], [-0.5, 0.6, -0.8], [0.9, -0.3, 0.0]], np.float32)

    def run(env, reset):
        out = [reset()]
        out += [env.step(a)[0] for a in actions]
        return out

    single = gym.make("PMETPushAngles-v0", history=2)
    want = run(single, lambda: single.reset(seed=12)[0])
    venv = gym.make_vec("PMETPushAngles-v0", num_envs=2, history=2)
    got = [venv.reset(seed=[12, 13])[0][0]] + [venv.step(np.stack([a, a]))[0][0] for a in actions]
    np.testing.assert_array_equal(np.array(got), np.array(want))
    clone = pickle.loads(pickle.dumps(single.unwrapped))
    a = np.array([0.1, 0.2, -0.3], np.float32)
    np.testing.assert_array_equal(clone.step(a)[0], single.unwrapped.step(a)[0])
    with ServerProcess(max_envs=2) as srv:
        remote = RemoteEnv(srv.url, push_angles=True, history=2)
        assert remote.action_space.shape == (3,)
        got = run(remote, lambda: remote.reset(seed=12)[0])
        np.testing.assert_array_equal(np.array(got), np.array(want))
        remote.close()


def test_the_history_records_the_angle_as_the_third_action_component():
    env = gym.make("PMETPushAngles-v0", history=1)
    env.reset(seed=2)
    obs = env.step(np.array([0.1, 0.2, -0.7], np.float32))[0]
    w = _core.HISTORY_WIDTH + 1
    assert env.observation_space.shape == (12 + w,)
    np.testing.assert_array_equal(obs[12:15], np.array([0.1, 0.2, -0.7], np.float32))
    assert obs[-1] == 1.0


def _near_round(ratio: float) -> dict:
    """The shipped ellipse scenario with semi-axes 45 mm and 45·ratio mm: near-round (a
    moment-arm spread of 0.089 at 0.80, 0.065 at 0.85), its orientation still observable."""
    sc = pmet.load_scenario("ellipse")
    sc["object"]["outline"] = {"ellipse": {"semi_axes": [0.045, 0.045 * ratio]}}
    sc["name"] = f"ellipse-{ratio:.2f}"
    return sc


def test_the_map_agent_turns_its_pushes_on_near_round_trials_only():
    from pmet.agents.map import MAP_ANGLES, ManipulationMapAgent

    for scenario, turned in ((_near_round(0.85), True), ("peanut", False)):
        for mode in ("continuous", "discrete"):
            env = gym.make("PMETPushAngles-v0", scenario=scenario, action_mode=mode)
            agent = ManipulationMapAgent.for_env(env, seed=3)
            obs, info = env.reset(seed=3)
            agent.reset_trial(info)
            n = len(info["model"].push_points)
            assert len(agent.map.push_points) == (len(MAP_ANGLES) if turned else 1) * n
            angles = set()
            for _ in range(12):
                a = agent.act(obs, info)
                assert env.action_space.contains(a)
                obs, r, term, trunc, info = env.step(a)
                agent.observe(obs, r, term, info)
                angles.add(round(info["push"]["angle"], 6))
                if term or trunc:
                    obs, info = env.reset()
            if turned:  # (point, angle, length) searched, and more than one angle used
                assert angles <= {round(t, 6) for t in MAP_ANGLES} and len(angles) >= 2
            else:  # an elongated outline: the paper's map, every push along the normal
                assert angles == {0.0}


def test_the_agents_moment_spread_of_the_acquired_outline_tracks_the_true_one():
    """The agent's measure of its acquired model against an independent computation on the true
    outline (tests/test_suite.py's): a disc near 0, and the order of the outlines kept."""
    import sys

    sys.path.insert(0, os.path.dirname(__file__))
    from pmet.agents.map import moment_spread
    from test_suite import _measures_numpy

    got, true = [], []
    for sc in ("disc", _near_round(0.85), _near_round(0.75), "ellipse", "peanut"):
        env = gym.make("PMETPush-v0", scenario=sc)
        _, info = env.reset(seed=1)
        m = info["model"]
        got.append(moment_spread(m.push_points, m.push_normals))
        true.append(
            _measures_numpy(pmet.Sim(sc if isinstance(sc, dict) else pmet.load_scenario(sc), 0).body_outline)[0]
        )
    assert got[0] < 0.04 and true[0] < 1e-9
    assert np.all(np.abs(np.array(got) - np.array(true)) < 0.04)
    assert got == sorted(got)


def test_pmet_eval_push_angles_is_its_own_track_and_verifies(tmp_path):
    from pmet.evaluation import leaderboard as lb
    from pmet.evaluation.runner import evaluate
    from pmet.evaluation.verify import reevaluate

    plain = evaluate("manipulation_map", "peanut", 2, 2, 0, progress=False, output=str(tmp_path / "p.json"))
    angled = evaluate(
        "manipulation_map", "peanut", 2, 2, 0, progress=False, push_angles=True, output=str(tmp_path / "a.json")
    )
    assert "push_angles" not in plain and angled["push_angles"] is True
    assert reevaluate(json.loads((tmp_path / "a.json").read_text()))["same"]
    rows = lb.rows(lb.load([str(tmp_path / "p.json"), str(tmp_path / "a.json")]))
    assert sorted(r["where"] for r in rows) == ["peanut", "peanut, angled"]


def test_the_angled_map_turns_a_near_round_object_that_normal_pushes_cannot():
    from pmet.evaluation.runner import evaluate

    sc = _near_round(0.85)
    plain = evaluate("manipulation_map", sc, 3, 4, 0, progress=False)
    angled = evaluate("manipulation_map", sc, 3, 4, 0, progress=False, push_angles=True)
    assert angled["summary"]["success_rate"] >= plain["summary"]["success_rate"] + 0.2
    assert angled["summary"]["pushes_to_goal"] < plain["summary"]["pushes_to_goal"]


def test_compare_pairs_the_angled_map_with_the_map_and_says_the_action_spaces_differ(tmp_path):
    import subprocess
    import sys

    args = ["compare", "manipulation_map", "manipulation_map", "--push-angles", "a", "--scenario", "suite@2:test"]
    args += ["--tables", "1", "--iterations", "1", "--max-pushes", "4", "--quiet"]
    r = subprocess.run([sys.executable, "-m", "pmet", *args], capture_output=True, text=True, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "the action spaces differ" in r.stdout and "PMETPushAngles-v0" in r.stdout
    assert "paired difference of mean pushes to goal" in r.stdout
    r = subprocess.run([sys.executable, "-m", "pmet", *args[:4], "c"], capture_output=True, text=True, cwd=tmp_path)
    assert r.returncode == 2 and "--push-angles" in r.stderr and "'c'" in r.stderr


@pytest.mark.parametrize(
    "args",
    [["serve", "--push-angles"], ["eval", "--remote", "http://127.0.0.1:9", "--token", "t", "--push-angles"]],
)
def test_push_angles_where_the_server_fixes_the_action_space_is_refused(args):
    import subprocess
    import sys

    r = subprocess.run([sys.executable, "-m", "pmet", *args], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "--push-angles" in r.stderr, r.stderr


def test_a_sweep_with_push_angles_writes_the_angled_track(tmp_path):
    import subprocess
    import sys

    out = tmp_path / "sw"
    args = ["sweep", "--agents", "manipulation_map", "--scenarios", "peanut", "--trials", "1", "--iterations", "1"]
    args += ["--max-pushes", "4", "--push-angles", "--in-process", "--quiet", "--out", str(out)]
    r = subprocess.run([sys.executable, "-m", "pmet", *args], capture_output=True, text=True, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    (path,) = out.glob("eval-*.json")
    assert path.name.endswith("-angles-max4-seed0.json")
    doc = json.loads(path.read_text())
    assert doc["push_angles"] is True
    assert "manipulation_map (angled)" in (out / "summary.md").read_text()
    from pmet.evaluation.runner import evaluate

    local = evaluate("manipulation_map", "peanut", 1, 1, 0, 4, progress=False, push_angles=True)
    assert doc["runs"] == local["runs"]
