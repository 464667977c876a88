"""The manipulation-map agent and the evaluation harness."""

import json
import sys

import gymnasium as gym
import numpy as np
import pytest
from pmet.agents import (
    CallablePolicy,
    ManipulationMap,
    ManipulationMapAgent,
    Policy,
    RandomAgent,
    SB3Policy,
    agent_seed,
)
from pmet.agents.registry import AgentSpecError
from pmet.errors import InvalidArgumentError
from pmet.evaluation.compare import paired_difference
from pmet.evaluation.runner import evaluate


def test_map_api_follows_eqs_5_to_7():
    pts = [[0.0, 0.0], [0.01, 0.0]]
    nrm = [[0.0, 1.0], [0.0, 1.0]]
    m = ManipulationMap(pts, nrm, seed=1)
    assert np.array_equal(m.q[:, :2], np.asarray(nrm)) and np.allclose(m.w, 0.3)
    a = m.adjustments(0, 0.005)
    assert np.allclose(a, [0.5, 0.5 * np.exp(-0.5)])
    q0 = m.q.copy()
    m.update(0, 0.005, (0.0, 0.005, 0.0))  # a clean 1:1 translation: r = (0, 1, 0)
    assert np.isclose(m.q[0, 1], (q0[0, 1] * 0.3 + 1.0 * 0.5) / 0.8)
    assert np.isclose(m.w[1], 0.3 + 0.5 * np.exp(-0.5))
    with pytest.raises(ValueError):
        m.q[0, 0] = 1.0  # read-only
    with pytest.raises(InvalidArgumentError, match="`k`"):
        m.update(5, 0.005, (0, 0, 0))
    k, length, metric = m.best_push((0, 0, 0), (0, 0.004, 0), [[0, 0], [0.01, 0]])
    assert length == pytest.approx(0.004, abs=1e-9) or metric < 1e-6


def test_a_push_that_moved_nothing_is_not_planned_again_until_the_object_moves():
    # The env keeps the estimate after a push that simulated nothing, so the greedy planner
    # would choose the same push again forever; the agent leaves the point out instead.
    pts, nrm = [[0.0, 0.0], [0.01, 0.0], [0.02, 0.0]], [[0.0, 1.0]] * 3
    m = ManipulationMap(pts, nrm, seed=1)
    cp = [[0, 0], [0.02, 0], [0.01, 0.01]]
    best = m.best_push((0, 0, 0), (0, 0.004, 0), cp)[0]
    assert m.best_push((0, 0, 0), (0, 0.004, 0), cp, exclude=[best])[0] != best
    with pytest.raises(InvalidArgumentError, match=r"excluded\[0\]"):
        m.best_push((0, 0, 0), (0, 0.004, 0), cp, exclude=[7])
    with pytest.raises(InvalidArgumentError, match="every push point"):
        m.best_push((0, 0, 0), (0, 0.004, 0), cp, exclude=[0, 1, 2])

    env = gym.make("PMETPush-v0", scenario="peanut")
    agent = ManipulationMapAgent.for_env(env)
    obs, info = env.reset(seed=0)
    agent.reset_trial(info)
    a = agent.act(obs, info)
    k = int(np.clip(np.floor((a[0] + 1) / 2 * len(agent.map.push_points)), 0, len(agent.map.push_points) - 1))
    blocked = dict(info, push={"index": k, "status": "lineup_blocked", "contact_found": False, "measured_length": 0.0})
    agent.observe(obs, -1.0, False, blocked)
    assert not np.array_equal(agent.act(obs, info), a)
    moved = dict(info, push={"index": k, "status": "ok", "contact_found": True, "measured_length": 0.0})
    agent.observe(obs, -1.0, False, moved)
    assert np.array_equal(agent.act(obs, info), a)
    # discrete mode with fewer bins than push points: the bin of the planned point can map back
    # to its neighbour, and the agent must still not plan the same point again
    n = len(agent.map.push_points)
    disc = ManipulationMapAgent("discrete", point_bins=n - 3)
    disc.reset_trial(info)
    disc.act(obs, info)
    first = disc._planned
    other = (first + 1) % n
    disc.observe(
        obs,
        -1.0,
        False,
        dict(info, push={"index": other, "status": "out_of_workspace", "contact_found": False, "measured_length": 0.0}),
    )
    disc.act(obs, info)
    assert disc._planned not in (first, other)


def test_agents_satisfy_the_policy_protocol():
    env = gym.make("PMETPush-v0")
    assert isinstance(ManipulationMapAgent.for_env(env), Policy)
    assert isinstance(RandomAgent.for_env(env), Policy)


@pytest.mark.parametrize("mode", ["continuous", "discrete"])
def test_baseline_reaches_goals_in_both_action_modes(mode):
    r = evaluate("manipulation_map", "peanut", trials=1, iterations=3, seed=3, action_mode=mode, progress=False)
    assert r["summary"]["success_rate"] == 1.0


def test_learning_is_real_and_the_baseline_beats_random():
    mm = evaluate("manipulation_map", "peanut", trials=10, iterations=10, seed=0, progress=False)
    per = [p["pushes_to_goal"] for p in mm["summary"]["per_iteration"]]
    early, late = np.mean(per[:3]), np.mean(per[7:])
    print(f"mean pushes to goal, iterations 1-3: {early:.2f}; 8-10: {late:.2f}")
    assert late < 0.8 * early, (early, late)
    rnd = evaluate("random", "peanut", trials=3, iterations=2, seed=0, progress=False)
    assert rnd["summary"]["success_rate"] < 0.2 and mm["summary"]["success_rate"] > 0.9
    assert rnd["summary"]["pushes_to_goal"] > 3 * mm["summary"]["pushes_to_goal"]


def test_results_file_is_byte_identical_for_the_same_seed(tmp_path):
    paths = [tmp_path / "a.json", tmp_path / "b.json"]
    for p in paths:
        evaluate("manipulation_map", "kidney", trials=2, iterations=2, seed=5, output=str(p), progress=False)
    assert paths[0].read_bytes() == paths[1].read_bytes()
    doc = json.loads(paths[0].read_text())
    assert (
        "wall_time" not in doc
        and doc["summary"]["per_iteration"][0]["ci95"][0] <= doc["summary"]["per_iteration"][0]["pushes_to_goal"]
    )
    d = paired_difference(doc, doc)
    assert d["mean_difference"] == 0.0


def test_adapters_let_callables_and_sb3_like_models_be_evaluated():
    class FakeSB3:
        def predict(self, obs, deterministic=True):
            return np.array([0.0, 0.5], np.float32), None

    assert isinstance(CallablePolicy(lambda o: o), Policy) and isinstance(SB3Policy(FakeSB3()), Policy)
    r = evaluate(lambda ctx: SB3Policy(FakeSB3()), "disc", trials=1, iterations=1, seed=0, max_pushes=3, progress=False)
    assert r["runs"][0]["iterations"][0]["pushes"] <= 3
    r = evaluate(
        lambda ctx: CallablePolicy(lambda o: np.array([0.5, -0.5], np.float32)),
        "disc",
        trials=1,
        iterations=1,
        seed=0,
        max_pushes=2,
        progress=False,
    )
    assert r["runs"][0]["iterations"][0]["pushes"] <= 2


def test_bad_planner_and_harness_input_is_a_clear_error():
    m = ManipulationMap([[0.0, 0.0]], [[0.0, 1.0]])
    with pytest.raises(InvalidArgumentError, match="finite"):
        m.best_push((float("nan"), 0, 0), (0, 0, 0), [[0, 0]])
    with pytest.raises(InvalidArgumentError, match="push point"):
        ManipulationMap(np.zeros((0, 2)), np.zeros((0, 2)))
    with pytest.raises(InvalidArgumentError, match="agent"):
        evaluate("no-such-agent", "peanut", trials=1, iterations=1, progress=False)


def test_module_callable_agents_are_imported_and_called_per_trial(tmp_path, monkeypatch):
    (tmp_path / "my_pmet_agent.py").write_text(
        "import numpy as np\n"
        "from pmet.agents import CallablePolicy\n"
        "CALLS = []\n"
        "def make(ctx):\n"
        "    CALLS.append(ctx.seed)\n"
        "    return CallablePolicy(lambda obs: np.array([0.0, -1.0], np.float32))\n"
    )
    monkeypatch.syspath_prepend(str(tmp_path))  # found on the harness's path, sealed or not
    from pmet import cli

    args = ["eval", "--agent", "my_pmet_agent:make", "--scenario", "disc", "--trials", "2", "--iterations", "1"]
    args += ["--max-pushes", "2", "--quiet", "--output"]
    # sealed (the default): imported in the agent's own process only, never in the harness's
    assert cli.main(args + [str(tmp_path / "sealed.json")]) == 0
    assert "my_pmet_agent" not in sys.modules
    assert cli.main(args + [str(tmp_path / "r.json"), "--in-process"]) == 0
    import my_pmet_agent

    doc = json.loads((tmp_path / "r.json").read_text())
    sealed = json.loads((tmp_path / "sealed.json").read_text())
    # the agent seeds: one-way from the trial seeds 0 and 1, which the agent never sees
    assert my_pmet_agent.CALLS == [agent_seed(0), agent_seed(1)] and doc["agent"] == "my_pmet_agent:make"
    assert [r["seed"] for r in doc["runs"]] == [0, 1] and all(r["iterations"][0]["pushes"] <= 2 for r in doc["runs"])
    assert sealed["runs"] == doc["runs"] and sealed["sealed"] and not doc["sealed"]


def test_rl_module_imports_without_sb3_and_says_how_to_install_it(monkeypatch, tmp_path):
    import sys

    from pmet import learn  # no torch needed to import
    from pmet.evaluation.runner import Sealing

    monkeypatch.setitem(sys.modules, "stable_baselines3", None)  # in this process only: in process
    with pytest.raises(ImportError, match=r"pmet\[rl\]"):
        learn.train_ppo("peanut", 10)
    with pytest.raises(AgentSpecError, match=r"pmet\[rl\]"):
        evaluate(f"sb3:{tmp_path}", "peanut", trials=1, iterations=1, progress=False, sealing=Sealing("in-process"))
    with pytest.raises(AgentSpecError, match=r"no file or directory"):  # checked before anything imports
        evaluate("sb3:nowhere", "peanut", trials=1, iterations=1, progress=False)


def test_a_map_configuration_file_is_the_agent_it_describes(tmp_path):
    from pmet.agents.prior import write_map_config

    path = tmp_path / "cfg" / "lookahead.json"
    write_map_config(str(path), {"depth": 2, "beam": 8, "score": "final"}, None, chosen_on={"seed": 1001})
    assert json.loads(path.read_text())["chosen_on"] == {"seed": 1001}
    got = evaluate(f"map_config:{path}", "peanut", trials=1, iterations=2, seed=4, progress=False)
    want = evaluate(
        lambda ctx: ManipulationMapAgent.for_context(ctx, lookahead={"depth": 2, "beam": 8, "score": "final"}),
        "peanut",
        trials=1,
        iterations=2,
        seed=4,
        progress=False,
    )
    assert got["runs"] == want["runs"]
    greedy = tmp_path / "greedy.json"
    write_map_config(str(greedy), None, None)
    g = evaluate(f"map_config:{greedy}", "peanut", trials=1, iterations=2, seed=4, progress=False)
    assert g["runs"] == evaluate("manipulation_map", "peanut", trials=1, iterations=2, seed=4, progress=False)["runs"]
    # a wrong field is named, with the file
    path.write_text(json.dumps({"lookahead": {"depth": 2, "breadth": 3}, "prior": None}))
    with pytest.raises(AgentSpecError, match=r"lookahead\.breadth"):
        evaluate(f"map_config:{path}", "peanut", trials=1, iterations=1, progress=False)
    path.write_text(json.dumps({"prior": None}))
    with pytest.raises(AgentSpecError, match="not a map configuration"):
        evaluate(f"map_config:{path}", "peanut", trials=1, iterations=1, progress=False)


def test_an_agent_that_declares_its_action_width_is_refused_in_the_other_space():
    """A factory's ``action_components`` (2, or 3 for ``PMETPushAngles-v0``) is checked before
    any trial, naming the option; a width that is neither is refused at load."""
    from pmet.agents import RandomAgent

    def make(ctx):
        return RandomAgent(ctx.action_space, ctx.seed)

    make.action_components = 3
    with pytest.raises(InvalidArgumentError, match="`push_angles` = False.*acts with 3 components.*PMETPushAngles-v0"):
        evaluate(make, "peanut", 1, 1, 0, max_pushes=1, progress=False)
    assert evaluate(make, "peanut", 1, 1, 0, max_pushes=1, progress=False, push_angles=True)["push_angles"] is True
    make.action_components = 2
    with pytest.raises(InvalidArgumentError, match="`push_angles` = True.*acts with 2 components.*without push_angles"):
        evaluate(make, "peanut", 1, 1, 0, max_pushes=1, progress=False, push_angles=True)
    make.action_components = 4
    with pytest.raises(AgentSpecError, match="`action_components` = 4"):
        evaluate(make, "peanut", 1, 1, 0, max_pushes=1, progress=False)
