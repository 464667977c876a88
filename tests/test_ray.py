"""Distributed evaluation (``pmet eval --ray``, ``pmet sweep --ray``) on a local Ray runtime of 2
CPUs: the same bytes as the local run, a progress bar of trials, a worker killed mid-sweep
retried to the same result in process and scored as misses sealed, never rerun. Skipped unless
Ray is installed (``pip install ".[ray]"``)."""

import json
import os
import signal
import threading
import time
from pathlib import Path

import pytest

pytest.importorskip("ray.util")  # not a bare directory named ray

import numpy as np  # noqa: E402
from pmet import cli  # noqa: E402
from pmet.errors import InvalidArgumentError  # noqa: E402
from pmet.evaluation.results import scored_bytes  # noqa: E402
from pmet.evaluation.runner import Sealing, evaluate  # noqa: E402
from pmet.evaluation.sweep import sweep  # noqa: E402

EXAMPLE = str(Path(__file__).resolve().parents[1] / "examples" / "my_agent.py") + ":make"


def _scored(path):
    """A results file's bytes without its provenance (whose command names the output file and
    the backend's flag)."""
    return scored_bytes(json.loads(Path(path).read_text()))


def test_ray_results_files_are_the_local_bytes(ray_local, tmp_path):
    args = ["--trials", "4", "--iterations", "2", "--seed", "3", "--quiet"]
    for name, extra in (("local", []), ("ray", ["--ray"])):
        assert cli.main(["eval", *args, "--output", str(tmp_path / f"{name}.json"), *extra]) == 0
    assert _scored(tmp_path / "ray.json") == _scored(tmp_path / "local.json")
    # on a suite split: trial t on table t, the same on a worker
    args = ["--scenario", "suite:test-novel", "--tables", "3", "--iterations", "2", "--quiet"]
    for name, extra in (("suite-local", []), ("suite-ray", ["--ray"])):
        assert cli.main(["eval", *args, "--output", str(tmp_path / f"{name}.json"), *extra]) == 0
    assert _scored(tmp_path / "suite-ray.json") == _scored(tmp_path / "suite-local.json")
    # a sweep of three agents (one a user's file) and two scenarios: 12 tasks over 2 workers
    kw = dict(agents=["manipulation_map", "random", EXAMPLE], scenarios=["peanut", "kidney"], seeds=[0])
    local = sweep(**kw, trials=2, iterations=2, out=str(tmp_path / "a"), backend="local", progress=False)
    dist = sweep(**kw, trials=2, iterations=2, out=str(tmp_path / "b"), backend="ray", progress=False)
    assert len(local) == 6 and len(os.listdir(tmp_path / "b")) == 7  # six results files and summary.md
    for (pa, _), (pb, _) in zip(local, dist):
        assert Path(pa).name == Path(pb).name and Path(pa).read_bytes() == Path(pb).read_bytes()
    assert (tmp_path / "a" / "summary.md").read_bytes() == (tmp_path / "b" / "summary.md").read_bytes()
    # the last trial's map comes back from its worker, the same arrays as the local one
    a = evaluate("manipulation_map", "peanut", 2, 2, 3, progress=False)
    b = evaluate("manipulation_map", "peanut", 2, 2, 3, progress=False, backend="ray")
    for f in ("q", "w", "push_points", "normals"):
        assert np.array_equal(getattr(a["final_map"], f), getattr(b["final_map"], f))


def test_the_spy_sees_no_truth_on_ray_workers(ray_local, tmp_path, monkeypatch):
    # the spy agent of tests/agents/spy.py fails its trial if a ground-truth key reaches it or
    # its factory is handed the env, a trial seed or the scenario dict; on workers as here
    monkeypatch.setenv("PMET_SPY_SEED", "3")
    spy = str(Path(__file__).resolve().parent / "agents" / "spy.py") + ":make"
    args = ["--agent", spy, "--trials", "3", "--iterations", "2", "--seed", "3", "--max-pushes", "8", "--quiet"]
    for name, extra in (("local", []), ("ray", ["--ray"])):
        assert cli.main(["eval", *args, "--output", str(tmp_path / f"{name}.json"), *extra]) == 0
    assert _scored(tmp_path / "ray.json") == _scored(tmp_path / "local.json")


def test_the_progress_bar_counts_completed_trials(ray_local, monkeypatch):
    import tqdm.auto

    seen = []

    class Bar:
        def __init__(self, total, unit, **kw):
            seen.append({"total": total, "unit": unit, "n": 0})

        def update(self, n=1):
            seen[-1]["n"] += n

        def close(self):
            pass

    monkeypatch.setattr(tqdm.auto, "tqdm", Bar)
    evaluate("random", "peanut", trials=3, iterations=1, max_pushes=2, backend="ray", progress=True)
    assert seen == [{"total": 3, "unit": "trial", "n": 3}]


def _running_trial_pids():
    pids = []
    for pid in filter(str.isdigit, os.listdir("/proc")):
        try:
            with open(f"/proc/{pid}/cmdline", "rb") as f:
                if f.read().startswith(b"ray::_trial_task"):  # Ray's title of a worker running a trial
                    pids.append(int(pid))
        except OSError:
            pass
    return pids


def _kill_a_worker_mid_sweep(tmp_path, name, sealing):
    """A sweep of random on Ray (2 seeds × 3 trials × 4 iterations) whose first worker seen
    running a trial is killed; returns the local sweep's and this one's (path, doc) pairs."""
    kw = dict(agents=["random"], scenarios=["peanut"], seeds=[0, 1], trials=3, iterations=4, progress=False)
    local = sweep(**kw, out=str(tmp_path / f"{name}-local"), backend="local", sealing=sealing)
    killed, result = [], {}

    def run():
        result["paths"] = sweep(**kw, out=str(tmp_path / name), backend="ray", sealing=sealing)

    th = threading.Thread(target=run)
    th.start()
    deadline = time.monotonic() + 60
    while not killed and th.is_alive() and time.monotonic() < deadline:
        pids = _running_trial_pids()
        if pids:
            time.sleep(0.2)  # well into the trial
            os.kill(pids[0], signal.SIGKILL)
            killed.append(pids[0])
        time.sleep(0.02)
    th.join(timeout=120)
    assert killed, "no worker was seen running a trial"
    assert not th.is_alive() and "paths" in result
    return local, result["paths"]


def test_an_unsealed_trial_whose_worker_is_killed_is_retried_to_the_same_files(ray_local, tmp_path):
    local, dist = _kill_a_worker_mid_sweep(tmp_path, "in-process", Sealing("in-process"))
    for (pa, _), (pb, _) in zip(local, dist):
        assert Path(pa).read_bytes() == Path(pb).read_bytes()


def test_a_sealed_trial_whose_worker_is_killed_is_scored_as_misses_never_rerun(ray_local, tmp_path):
    local, dist = _kill_a_worker_mid_sweep(tmp_path, "sealed", None)
    lost = []
    for (_, a), (_, b) in zip(local, dist):
        for ra, rb in zip(a["runs"], b["runs"]):
            if "agent_error" in rb:
                lost.append(rb)
                assert "worker of this trial was lost" in rb["agent_error"]["reason"]
                assert all(i["outcome"] == "agent_error" and i["pushes_to_goal"] == 50 for i in rb["iterations"])
            else:
                assert ra == rb
    assert len(lost) == 1


def _worker_killer(tmp_path):
    """An agent that records each attempt at its trial, then kills the Ray worker running it: in
    process the worker is its own process; sealed it is its fork server's parent."""
    attempts = tmp_path / "attempts.txt"
    (tmp_path / "killer.py").write_text(
        "import os, signal, sys\n"
        "from pmet.agents import RandomAgent\n"
        f"ATTEMPTS = {str(attempts)!r}\n"
        "def make(ctx):\n"
        "    open(ATTEMPTS, 'a').write('attempt\\n')\n"
        "    if getattr(sys.modules['__main__'], '__spec__', None) and "
        "sys.modules['__main__'].__spec__.name == 'pmet.evaluation.host':\n"
        "        server = os.getppid()\n"
        "        worker = int(open(f'/proc/{server}/stat').read().rsplit(')', 1)[1].split()[1])\n"
        "        os.kill(worker, signal.SIGKILL)\n"
        "    else:\n"
        "        os._exit(1)\n"
        "    return RandomAgent.for_context(ctx)\n"
    )
    return f"{tmp_path / 'killer.py'}:make", attempts


def test_best_of_n_is_impossible_sealed_and_possible_in_process(ray_local, tmp_path):
    """Attack 6: an agent that knows its score could end its worker after a poor attempt and be
    run again on the same seeds. In process Ray reruns the trial (here every time, 1 + 3 retries);
    sealed, the trial is run once and scored as misses."""
    from ray.exceptions import RayError

    agent, attempts = _worker_killer(tmp_path)
    doc = evaluate(agent, "peanut", trials=1, iterations=2, max_pushes=5, backend="ray", progress=False)
    assert attempts.read_text().count("attempt") == 1
    (run,) = doc["runs"]
    assert "worker of this trial was lost" in run["agent_error"]["reason"] and doc["sealed"]
    assert doc["summary"]["pushes_to_goal"] == 5
    attempts.unlink()
    with pytest.raises(RayError):
        evaluate(agent, "peanut", 1, 2, 0, 5, backend="ray", progress=False, sealing=Sealing("in-process"))
    assert attempts.read_text().count("attempt") == 4


def test_a_ready_policy_is_refused_before_any_task(ray_local):
    import gymnasium as gym
    from pmet.agents import RandomAgent

    pol = RandomAgent.for_env(gym.make("PMETPush-v0"), 0)
    with pytest.raises(InvalidArgumentError, match="ready Policy"):
        evaluate(pol, trials=1, iterations=1, backend="ray", progress=False)
    with pytest.raises(InvalidArgumentError, match="already initialized"):
        evaluate("random", trials=1, iterations=1, backend="ray", workers=2, progress=False)
