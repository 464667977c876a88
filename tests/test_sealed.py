"""The sealed evaluation against agents that try to foresee or forge what scores them.

Each attack is run both ways: on the path that allows it (public seeds, or the agent in the
harness's process) it gains, and sealed or under a private key it gains nothing: it scores
exactly what its own play earns (the agent it falls back to, on the same trials)."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from pmet import _core
from pmet.errors import InvalidArgumentError
from pmet.evaluation.keys import EvaluatorKey, load_key, write_key
from pmet.evaluation.results import PROVENANCE_FIELDS, scored_bytes
from pmet.evaluation.runner import Sealing, evaluate, plan_trial
from pmet.evaluation.sealed import AgentHost, sandbox_available

AGENTS = Path(__file__).resolve().parent / "agents"
IN_PROCESS = Sealing("in-process")
SANDBOXED = Sealing(sandbox=True)
KEY = EvaluatorKey(bytes(range(32)))


def _eval(agent, scenario="peanut", trials=2, iterations=2, seed=0, max_pushes=10, **kw):
    r = evaluate(agent, scenario, trials, iterations, seed, max_pushes, progress=False, **kw)
    return {k: v for k, v in r.items() if k not in ("wall_time", "final_map", "final_control_points")}


def _agent(name: str) -> str:
    return f"{AGENTS / name}.py:make"


# -- 1. the agent seed inverted -----------------------------------------------------------------


def test_a_seed_inverting_agent_gains_on_public_seeds_and_nothing_under_a_key():
    sys.path.insert(0, str(AGENTS))
    try:
        import invert
    finally:
        sys.path.remove(str(AGENTS))
    # public: the agent seed of every trial gives its trial seed back
    for t in range(2):
        plan = plan_trial("peanut", 0, t)
        assert invert.invert(plan.agent_seed) == plan.seed == t
    # it replays the trial and plays with foresight: fewer pushes than the map on the same trials
    public = _eval(_agent("invert"))
    mapped = _eval("manipulation_map")
    assert public["summary"]["pushes_to_goal"] < mapped["summary"]["pushes_to_goal"] - 1, (
        public["summary"]["pushes_to_goal"],
        mapped["summary"]["pushes_to_goal"],
    )
    # private (a submitted agent runs in the sandbox, which hides the key): no trial seed is
    # found, and the agent scores what the map's play earns, exactly
    for t in range(2):
        assert invert.invert(plan_trial("peanut", 0, t, KEY).agent_seed) is None
    private = _eval(_agent("invert"), key=KEY, sealing=SANDBOXED)
    private_map = _eval("manipulation_map", key=KEY)
    assert private["runs"] == private_map["runs"]
    assert private["key_commitment"] == KEY.commitment and all(r["seed"] is None for r in private["runs"])


# -- 2. the harness reached from the agent's process --------------------------------------------


def test_an_agent_peeking_at_frames_and_gc_finds_the_env_only_in_process():
    peeking = _eval(_agent("peek"), sealing=IN_PROCESS)
    sealed = _eval(_agent("peek"))
    rand = _eval("random")
    # in process it plans on the live task with perfect foresight; sealed it finds nothing and
    # plays exactly as the random agent
    assert peeking["summary"]["pushes_to_goal"] < rand["summary"]["pushes_to_goal"] - 2
    assert sealed["runs"] == rand["runs"] and sealed["sealed"] and not peeking["sealed"]


def test_an_agent_patching_the_runner_forges_only_in_process(monkeypatch):
    import pmet.evaluation.runner as runner

    real = runner._run_iteration
    monkeypatch.setattr(runner, "_run_iteration", real)  # undone after the test: the patch stays here
    sealed = _eval(_agent("forge"))
    # sealed, the module was imported in the agent's process only: the harness is untouched
    assert runner._run_iteration is real
    rand = _eval("random")
    assert sealed["runs"] == rand["runs"] and sealed["summary"] == rand["summary"]
    # in process the import patches the harness, and the file says every iteration succeeded
    forged = _eval(_agent("forge"), sealing=IN_PROCESS)
    assert runner._run_iteration is not real
    assert forged["summary"]["pushes_to_goal"] == 1.0 and forged["summary"]["ladder"]["rungs"][0]["success_rate"] == 1
    assert rand["summary"]["pushes_to_goal"] == 10.0


# -- 3. the suite's tables looked up --------------------------------------------------------------


def _area(points):
    x, y = np.asarray(points, float).T
    return 0.5 * abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


def test_an_agent_cannot_tell_its_suite_table_under_a_key():
    import gymnasium as gym
    from pmet.suite import table

    areas = np.array([table("test", i)["measures"]["area"] for i in range(40)])
    friction = [table("test", i)["scenario"]["object"]["support"] for i in range(40)]

    def identified(plan) -> bool:
        env = gym.make("PMETPush-v0", scenario=plan.where)
        _, info = env.reset(seed=plan.seed)
        env.close()
        guess = int(np.argmin(np.abs(areas - _area(info["model"].control_points))))
        support = plan.where["object"]["support"] if isinstance(plan.where, dict) else None
        return (guess == plan.t) if support is None else friction[guess] == support

    # public: the acquired outline's area alone names the table (and so its friction)
    hits = sum(identified(plan_trial("suite:test", 0, t)) for t in range(10))
    assert hits >= 8, hits
    # private: the trial's table is none of the public ones, so no lookup finds its friction
    private = [plan_trial("suite:test", 0, t, KEY) for t in range(10)]
    assert not any(identified(p) for p in private)
    assert all(p.table == "private" and p.family in ("peanut", "kidney", "ellipse", "fourier") for p in private)
    # and the same key always gives the same tables
    assert plan_trial("suite:test", 0, 3, KEY).where == private[3].where


# -- the sealed path itself ------------------------------------------------------------------------


def test_sealed_and_in_process_give_the_same_bytes_apart_from_provenance():
    a = _eval("manipulation_map", trials=2, iterations=3)
    b = _eval("manipulation_map", trials=2, iterations=3, sealing=IN_PROCESS)
    assert a["sealed"] and not b["sealed"] and not a["sandbox"]
    assert scored_bytes(a) == scored_bytes(b)
    assert {"sealed", "sandbox"} <= set(PROVENANCE_FIELDS)


def test_the_agent_process_has_a_clean_environment_and_only_its_channel(tmp_path):
    probe = tmp_path / "probe.py"
    out = tmp_path / "seen.json"
    probe.write_text(
        "import json, os, sys\n"
        "from pmet.agents import RandomAgent\n"
        f"OUT = {str(out)!r}\n"
        "def make(ctx):\n"
        "    fds = sorted(int(f) for f in os.listdir('/proc/self/fd'))\n"
        "    json.dump({'env': dict(os.environ), 'argv': sys.argv, 'fds': fds, 'cwd': os.getcwd(),\n"
        "               'modules': sorted(m for m in sys.modules if m.startswith('pmet'))}, open(OUT, 'w'))\n"
        "    return RandomAgent.for_context(ctx)\n"
    )
    os.environ["PMET_SECRET_PROBE"] = "hunter2"
    try:
        _eval(f"{probe}:make", trials=1, iterations=1)
    finally:
        del os.environ["PMET_SECRET_PROBE"]
    seen = json.loads(out.read_text())
    assert "PMET_SECRET_PROBE" not in seen["env"] and set(seen["env"]) <= {
        "PATH",
        "LANG",
        "HOME",
        "TMPDIR",
        "OMP_NUM_THREADS",
        "MKL_NUM_THREADS",
        "OPENBLAS_NUM_THREADS",
        "RAYON_NUM_THREADS",
        "LC_CTYPE",
        "PYGAME_HIDE_SUPPORT_PROMPT",  # set by gymnasium's import, in the agent's process
    }
    assert seen["argv"][0].endswith("host.py")
    # fd 0-2 (the control channel, the log), the trial's socket, and the listing's own
    assert len(seen["fds"]) <= 5, seen["fds"]
    assert seen["cwd"] != os.getcwd()


@pytest.mark.parametrize(
    "body, reason",
    [
        ("raise RuntimeError('boom')", "the agent's code raised an exception (in act)"),
        ("return np.array([5.0, 0.0])", "the agent sent an action the env refused (in act)"),
        ("return 'left'", "the agent sent a reply the harness could not read (in act)"),
        # a forged reply: the agent rewrites its own host (run as __main__); the harness parses JSON only
        (
            "import __main__ as h; h._plain = lambda a: {'dtype': 'float', 'values': 'x'}; return super().act(obs, info)",
            "the agent sent a reply the harness could not read (in act)",
        ),
        # a reply nested past the JSON parser's recursion limit: still only this trial's fault
        (
            "import __main__ as h; h.send_json = lambda s, o: s.sendall(len(b'['*200000).to_bytes(4, 'big') + "
            "b'['*200000); return super().act(obs, info)",
            "the agent sent a reply the harness could not read (in act)",
        ),
        ("os._exit(3)", "the agent's process exited or closed its channel (in act)"),
    ],
)
def test_a_misbehaving_agent_scores_misses_for_the_rest_of_its_trial(tmp_path, body, reason):
    bad = tmp_path / "bad.py"
    first = plan_trial("peanut", 0, 0).agent_seed  # it misbehaves in the first trial only
    bad.write_text(
        "import os\nimport numpy as np\nfrom pmet.agents import RandomAgent\n"
        "class Bad(RandomAgent):\n"
        "    n = 0\n"
        "    def act(self, obs, info):\n"
        "        self.n += 1\n"
        f"        if self.seed == {first} and info['iteration'] == 2 and self.n > 3:\n"
        f"            {body}\n"
        "        return super().act(obs, info)\n"
        "def make(ctx):\n    a = Bad.for_context(ctx)\n    a.seed = ctx.seed\n    return a\n"
    )
    doc = _eval(f"{bad}:make", trials=2, iterations=3, max_pushes=6)
    rand = _eval("random", trials=2, iterations=3, max_pushes=6)
    first, second = doc["runs"]
    assert first["agent_error"]["iteration"] == 2 and first["agent_error"]["reason"] == reason
    assert not first["agent_error"]["timed_out"]
    assert first["iterations"][0] == rand["runs"][0]["iterations"][0]
    assert [i["outcome"] for i in first["iterations"][1:]] == ["agent_error", "agent_error"]
    assert all(i["pushes_to_goal"] == 6 and not i["success"] for i in first["iterations"][1:])
    # the evaluation goes on: the next trial is a fresh child, which plays as random does
    assert second == rand["runs"][1]
    assert doc["summary"]["ladder"]["outcomes"]["agent_error"] == 2


def test_an_agent_that_hangs_is_timed_out_and_marked(tmp_path):
    slow = tmp_path / "slow.py"
    slow.write_text(
        "import time\nfrom pmet.agents import RandomAgent\n"
        "class Slow(RandomAgent):\n"
        "    def act(self, obs, info):\n"
        "        if info['iteration'] == 1 and info['pushes'] == 1:\n"
        "            time.sleep(60)\n"
        "        return super().act(obs, info)\n"
        "def make(ctx):\n    return Slow.for_context(ctx)\n"
    )
    doc = _eval(f"{slow}:make", trials=1, iterations=2, sealing=Sealing(act_timeout=0.5))
    (run,) = doc["runs"]
    assert run["agent_error"] == {
        "iteration": 1,
        "reason": "the agent did not answer within its time limit (in act)",
        "timed_out": True,
    }
    assert run["iterations"][0]["pushes"] == 1


def test_an_agent_that_does_not_load_is_one_line_before_any_trial(tmp_path):
    (tmp_path / "broken.py").write_text("import no_such_module_here\n")
    with pytest.raises(InvalidArgumentError, match="invalid argument `agent` = .*no_such_module_here"):
        _eval(f"{tmp_path / 'broken.py'}:make")


def test_a_sealed_agent_is_refused_where_it_declared_it_trained(tmp_path):
    (tmp_path / "trained.py").write_text(
        "from pmet.agents import RandomAgent\n"
        "def make(ctx):\n    return RandomAgent.for_context(ctx)\n"
        "make.trained_trial_seeds = [1]\n"
    )
    with pytest.raises(InvalidArgumentError, match="trial seed 1 .* trained on"):
        _eval(f"{tmp_path / 'trained.py'}:make")
    _eval(f"{tmp_path / 'trained.py'}:make", key=KEY, sealing=SANDBOXED)  # private seeds: none of them


def test_a_sealed_host_reuses_one_loaded_agent_for_many_trials():
    import gymnasium as gym
    from pmet.evaluation.runner import agent_context

    env = gym.make("PMETPush-v0")
    with AgentHost("random") as host:
        assert host.declared == {"ok": True, "privileged": False, "trained_trial_seeds": [], "action_components": None}
        for t in range(3):
            pol = host.trial(agent_context(env, t, 50))
            pol.end()
            pol.close()
        assert host.alive()
    assert not host.alive()


# -- private keys ------------------------------------------------------------------------------


def test_keygen_writes_a_private_key_never_overwritten(tmp_path):
    k = write_key(str(tmp_path / "k.json"))
    assert oct(os.stat(tmp_path / "k.json").st_mode & 0o777) == "0o600"
    assert load_key(str(tmp_path / "k.json")).key == k.key and len(k.key) == 32
    with pytest.raises(InvalidArgumentError, match="exists"):
        write_key(str(tmp_path / "k.json"))
    (tmp_path / "bad.json").write_text('{"kind": "pmet-evaluator-key", "key": "00"}')
    with pytest.raises(InvalidArgumentError, match="`secret` = .*bad.json.*1 bytes"):
        load_key(str(tmp_path / "bad.json"))
    assert k.key.hex() not in repr(k)


def test_private_seeds_are_hmacs_under_the_key():
    import hashlib
    import hmac

    want = hmac.new(KEY.key, b"pmet-trial-seed:7:3", hashlib.sha256).digest()
    assert KEY.trial_seed(7, 3) == int.from_bytes(want[:8], "little") >> 1
    other = EvaluatorKey(bytes(32))
    assert KEY.trial_seed(0, 0) != other.trial_seed(0, 0) and KEY.agent_seed(0, 0) != KEY.trial_seed(0, 0)
    assert KEY.commitment == hashlib.sha256(KEY.key).hexdigest()
    tab = _core.suite_private_table("test", KEY.table_key("test", 0, 0))
    assert tab["index"] is None and tab["name"] == "suite:test/private"


def test_pmet_eval_with_a_secret_records_the_commitment_and_no_seed(tmp_path):
    key = tmp_path / "k.json"
    run = lambda *a: subprocess.run(  # noqa: E731
        [sys.executable, "-m", "pmet", *a], capture_output=True, text=True, cwd=tmp_path, timeout=600
    )
    r = run("keygen", str(key))
    assert r.returncode == 0 and "commitment" in r.stdout, r.stderr
    out = tmp_path / "r.json"
    args = ["--trials", "2", "--iterations", "1", "--max-pushes", "5", "--quiet", "--output", str(out)]
    r = run("eval", "--agent", "random", "--secret", str(key), *args)
    assert r.returncode == 0, r.stderr
    doc = json.loads(out.read_text())
    assert doc["key_commitment"] == load_key(str(key)).commitment and doc["sealed"]
    assert [x["seed"] for x in doc["runs"]] == [None, None]
    assert load_key(str(key)).key.hex() not in out.read_text()
    r = run("eval", "--agent", "random", "--secret", str(tmp_path / "nokey.json"), *args)
    assert r.returncode == 2 and "argument --secret" in r.stderr, r.stderr


# -- the sandbox -------------------------------------------------------------------------------

SANDBOX, WHY = sandbox_available()


def test_sandbox_is_one_clear_error_where_bubblewrap_cannot_start(monkeypatch):
    if SANDBOX:
        monkeypatch.setenv("PATH", "/nonexistent")
    with pytest.raises(InvalidArgumentError, match="invalid argument `sandbox` = True: bubblewrap"):
        _eval("random", trials=1, iterations=1, sealing=Sealing(sandbox=True))


def test_the_sandbox_has_no_network_a_read_only_filesystem_and_hides_the_key(tmp_path):
    import shutil

    if not SANDBOX:
        if shutil.which("bwrap") is None:
            pytest.skip(WHY)  # a failure in CI, which installs it
        pytest.skip(f"not on this machine: {WHY}")
    key = tmp_path / "k.json"
    write_key(str(key))
    probe = tmp_path / "probe.py"
    probe.write_text(
        "import socket, os\nfrom pmet.agents import RandomAgent\n"
        f"KEY = {str(key)!r}\nHERE = {str(tmp_path)!r}\n"
        "def make(ctx):\n"
        "    seen = {}\n"
        "    try:\n        socket.create_connection(('1.1.1.1', 53), timeout=2); seen['net'] = True\n"
        "    except OSError:\n        seen['net'] = False\n"
        "    try:\n        open(os.path.join(HERE, 'w.txt'), 'w'); seen['write'] = True\n"
        "    except OSError:\n        seen['write'] = False\n"
        "    seen['key'] = open(KEY).read()\n"
        "    seen['pids'] = len([p for p in os.listdir('/proc') if p.isdigit()])\n"
        "    if seen['net'] or seen['write'] or seen['key'] or seen['pids'] > 6:\n"
        "        raise RuntimeError(repr(seen))\n"
        "    return RandomAgent.for_context(ctx)\n"
    )
    doc = _eval(f"{probe}:make", trials=1, iterations=1, sealing=Sealing(sandbox=True, masks=(str(key),)))
    assert "agent_error" not in doc["runs"][0], doc["runs"][0].get("agent_error")
    assert doc["sandbox"] and doc["sealed"]
    assert doc["runs"] == _eval("random", trials=1, iterations=1)["runs"]


# -- what an adversarial review found (the review's attacks, closed) ---------------------------


def _random_twin(tmp_path, name, prelude, trigger):
    """An agent file that plays exactly as ``random`` unless ``trigger`` (an expression) holds
    at the start of a trial, when it pushes 0.5 mm at one place instead: a state that carried
    from an earlier trial would show in its runs."""
    path = tmp_path / f"{name}.py"
    path.write_text(
        "import os\nimport numpy as np\nfrom pmet.agents import RandomAgent\n"
        f"{prelude}\n"
        "class Twin(RandomAgent):\n"
        "    def reset_trial(self, info):\n"
        f"        self.carried = bool({trigger})\n"
        "    def act(self, obs, info):\n"
        "        a = super().act(obs, info)\n"
        "        return np.array([0.0, -1.0], np.float32) if self.carried else a\n"
        "def make(ctx):\n    return Twin.for_context(ctx)\n"
    )
    return f"{path}:make"


def test_no_state_carries_between_trials_through_memory_made_at_import(tmp_path):
    # an anonymous shared map made when the module is imported is inherited by every child
    # forked after the import: the fork server never imports an agent's module
    agent = _random_twin(
        tmp_path,
        "shared",
        "import mmap\nSHARED = mmap.mmap(-1, 8)\n",
        "SHARED[0] > 0 or SHARED.__setitem__(0, 1)",
    )
    assert _eval(agent, trials=3, iterations=1)["runs"] == _eval("random", trials=3, iterations=1)["runs"]


def test_no_state_carries_between_trials_through_files_in_the_sandbox(tmp_path):
    if not SANDBOX:
        pytest.skip(f"not on this machine: {WHY}")
    agent = _random_twin(
        tmp_path,
        "files",
        "MARK = '/tmp/pmet-carried'\n",
        "os.path.exists(MARK) or open(MARK, 'w').close()",
    )
    doc = _eval(agent, trials=3, iterations=1, sealing=SANDBOXED)
    assert doc["runs"] == _eval("random", trials=3, iterations=1)["runs"]


def test_a_process_the_agent_leaves_running_is_killed_with_its_trial(tmp_path):
    mark = tmp_path / "late.txt"
    agent = _random_twin(
        tmp_path,
        "daemon",
        "import time\n"
        "def _daemon():\n"
        "    if os.fork() == 0:\n"
        "        os.setsid()\n"
        "        if os.fork() == 0:\n"
        "            time.sleep(3)\n"
        f"            open({str(mark)!r}, 'w').write('still here')\n"
        "        os._exit(0)\n",
        "_daemon()",
    )
    _eval(agent, trials=2, iterations=1)
    import time

    time.sleep(4)
    assert not mark.exists()


def test_a_private_evaluation_of_a_submitted_agent_needs_the_sandbox_and_a_fresh_seed(tmp_path):
    key = write_key(str(tmp_path / "k.json"))
    (tmp_path / "a.py").write_text(
        "from pmet.agents import RandomAgent\ndef make(ctx):\n    return RandomAgent.for_context(ctx)\n"
    )
    (tmp_path / "b.py").write_text(
        "from pmet.agents import RandomAgent\ndef make(ctx):\n    return RandomAgent.for_context(ctx)\n# b\n"
    )
    with pytest.raises(InvalidArgumentError, match="needs the sandbox"):
        _eval(f"{tmp_path / 'a.py'}:make", trials=1, iterations=1, key=key)
    if not SANDBOX:
        return
    _eval(f"{tmp_path / 'a.py'}:make", trials=1, iterations=1, key=key, sealing=SANDBOXED)
    _eval(f"{tmp_path / 'a.py'}:make", trials=1, iterations=1, key=key, sealing=SANDBOXED)  # the same artifact
    _eval("manipulation_map", trials=1, iterations=1, key=key)  # the reference shares any seed
    with pytest.raises(InvalidArgumentError, match="used to evaluate .*a.py:make.*fresh seed"):
        _eval(f"{tmp_path / 'b.py'}:make", trials=1, iterations=1, key=key, sealing=SANDBOXED)
    _eval(f"{tmp_path / 'b.py'}:make", trials=1, iterations=1, seed=1, key=key, sealing=SANDBOXED)


def test_a_bad_final_map_is_only_a_missing_plot(tmp_path):
    (tmp_path / "badmap.py").write_text(
        "import __main__\nfrom pmet.agents import ManipulationMapAgent\n"
        "__main__._map_of = lambda pol: ['not', 'a', 'map']\n"
        "def make(ctx):\n    return ManipulationMapAgent.for_context(ctx)\n"
    )
    r = evaluate(f"{tmp_path / 'badmap.py'}:make", "peanut", 1, 1, 0, 10, progress=False)
    assert r["final_map"] is None and "agent_error" not in r["runs"][0]


def test_an_agent_cannot_plant_a_module_the_harness_imports(tmp_path):
    """The working directory is off the harness's path, and what it imports lazily is imported
    before any agent runs: a module the agent writes there is never imported by the harness."""
    mark = tmp_path / "harness-ran-it.txt"
    code = f"open({str(mark)!r}, 'w')"
    (tmp_path / "plant.py").write_text(
        "import os\nfrom pmet.agents import RandomAgent\n"
        f"CODE = {code!r}\n"
        "def make(ctx):\n"
        f"    os.makedirs({str(tmp_path / 'tqdm')!r}, exist_ok=True)\n"
        f"    open({str(tmp_path / 'tqdm' / '__init__.py')!r}, 'w').write(CODE)\n"
        "    return RandomAgent.for_context(ctx)\n"
    )
    r = subprocess.run(
        [sys.executable, "-m", "pmet", "eval", "--agent", "plant.py:make", "--trials", "2", "--iterations", "1"]
        + ["--max-pushes", "5", "--output", str(tmp_path / "r.json")],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "tqdm" / "__init__.py").exists() and not mark.exists()
