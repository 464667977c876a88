"""The evaluation server (``pmet serve --evaluate``): what a client could do to an ordinary
server that withholds the truth, refused here; a remote evaluation by pmet's own client and by a
client that is not pmet's (Node.js), each with its results file."""

import json
import os
import queue
import shutil
import subprocess
import sys
import threading
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from pmet.envs.remote import Client, RemoteEnv, ServerProcess
from pmet.errors import PermissionDeniedError
from pmet.evaluation.keys import load_key, write_key
from pmet.evaluation.runner import evaluate

HERE = Path(__file__).resolve().parent


class EvaluationServer:
    """``pmet serve --evaluate`` in a subprocess: its URL, the operator's and clients' tokens."""

    def __init__(self, tmp_path, *args):
        self.key = tmp_path / "k.json"
        if not self.key.exists():
            write_key(str(self.key))
        self.out = tmp_path / "served.json"
        tokens = tmp_path / "tokens.json"
        cmd = [sys.executable, "-m", "pmet", "serve", "--port", "0", "--secret", str(self.key)]
        cmd += ["--out", str(self.out), "--tokens-file", str(tokens), "--evaluate", *args]
        self.proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        lines: "queue.Queue[str]" = queue.Queue()
        threading.Thread(target=lambda: [lines.put(x) for x in self.proc.stdout], daemon=True).start()
        deadline = time.monotonic() + 120
        self.url = None
        while self.url is None and time.monotonic() < deadline:
            try:
                line = lines.get(timeout=1.0)
            except queue.Empty:
                line = ""
            if "listening on " in line:
                self.url = line.split("listening on ", 1)[1].strip()
            elif not line and self.proc.poll() is not None:
                raise AssertionError(self.proc.stderr.read())
        assert self.url is not None, "the evaluation server did not say where it listens"
        t = json.loads(tokens.read_text())
        self.operator, self.clients = t["operator"], t["clients"]

    def wait(self, timeout=300):
        self.proc.wait(timeout=timeout)
        err = self.proc.stderr.read()
        assert self.proc.returncode == 0, err
        return json.loads(self.out.read_text())


def _bisect_true_error(url, token, seed, tolerance_of, steps):
    """The bisection attack on an ordinary server: shadow instances of one seed, each made with
    a client-chosen success tolerance, replay the same pushes; ``terminated`` (success) says
    whether the true error is within it. Returns the bracket found."""
    lo, hi = 0.0, 0.2
    for _ in range(14):
        mid = (lo + hi) / 2
        env = RemoteEnv(url, "PMETPush-v0", token=token, success_tolerance=mid, max_episode_steps=steps + 1)
        env.reset(seed=seed)
        term = False
        for a in tolerance_of:
            _, _, term, _, info = env.step(a)
            if term:
                break
        env.close()
        ok = term and not info.get("failure")
        lo, hi = (lo, mid) if ok else (mid, hi)
    return lo, hi


def test_a_client_reads_the_withheld_truth_by_bisection_but_not_from_an_evaluation_server(tmp_path):
    actions = [np.array([0.3, 0.2], np.float32), np.array([-0.5, -0.4], np.float32)]
    with ServerProcess(withhold_truth=True, truth_log=str(tmp_path / "t.jsonl")) as srv:
        lo, hi = _bisect_true_error(srv.url, None, 5, actions, len(actions))
    local = gym.make("PMETPush-v0").unwrapped
    local.reset(seed=5)
    for a in actions:
        _, _, _, _, info = local.step(a)
    true = info["true_max_error"]
    assert lo <= true <= hi and hi - lo < 2e-5  # the withheld truth, to 20 µm
    server = EvaluationServer(tmp_path, "peanut", "--trials", "1", "--iterations", "1", "--max-pushes", "5")
    try:
        c = Client(server.url, token=server.clients[0])
        for body in (
            {"env_id": "PMETPush-v0", "kwargs": {"success_tolerance": 0.05}},
            # the angled action (another action space, another track) and a history are settings too
            {"env_id": "PMETPush-v0", "kwargs": {"push_angles": True}},
            {"env_id": "PMETPush-v0", "kwargs": {"history": 4}},
            {"env_id": "PMETPush-v0", "seed": 5},
        ):
            with pytest.raises(PermissionDeniedError, match="fixes"):
                c.request("POST", "/v1/envs/", body)
        with pytest.raises(PermissionDeniedError, match="operator"):
            c.request("POST", "/v1/shutdown/", None)
    finally:
        Client(server.url, token=server.operator).request("POST", "/v1/shutdown/", None)
        doc = server.wait()
    # the trial no client played is scored as misses
    assert doc["runs"][0]["agent_error"]["reason"] == "no client played this trial"


def test_a_remote_evaluation_by_pmets_client_is_the_local_evaluation(tmp_path):
    server = EvaluationServer(tmp_path, "suite:test", "--tables", "2", "--iterations", "2", "--max-pushes", "8")
    r = subprocess.run(
        [sys.executable, "-m", "pmet", "eval", "--agent", "manipulation_map", "--remote", server.url]
        + ["--token", server.clients[0], "--quiet"],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert r.returncode == 0 and "played 2 trial(s)" in r.stdout, r.stderr
    doc = server.wait()
    local = evaluate("manipulation_map", "suite:test", 2, 2, 0, 8, progress=False, key=load_key(str(server.key)))
    assert doc["runs"] == local["runs"] and doc["key_commitment"] == local["key_commitment"]
    assert doc["sealed"] and doc["provenance"]["agent_artifact"]["kind"] == "remote"
    assert [r["table"] for r in doc["runs"]] == ["private", "private"]


def test_an_angled_remote_evaluation_is_the_local_angled_evaluation(tmp_path):
    """``serve --evaluate --push-angles``: every instance has the three-component action (a
    client may not ask for the two-component one), and the results file is the local angled
    run's, trial for trial."""
    from pmet.evaluation.served import run_remote

    server = EvaluationServer(
        tmp_path, "suite@2:test", "--tables", "2", "--iterations", "2", "--max-pushes", "6", "--push-angles"
    )
    with pytest.raises(PermissionDeniedError, match="push_angles"):
        RemoteEnv(server.url, "PMETPush-v0", token=server.clients[0], push_angles=False)
    assert run_remote("manipulation_map", server.url, server.clients[0], progress=False) == 2
    doc = server.wait()
    local = evaluate(
        "manipulation_map", "suite@2:test", 2, 2, 0, 6, progress=False, key=load_key(str(server.key)), push_angles=True
    )
    assert doc["push_angles"] is True and doc["runs"] == local["runs"]


@pytest.mark.skipif(shutil.which("node") is None, reason="not on this machine: Node.js is not installed")
def test_a_remote_evaluation_by_a_client_that_is_not_pmets(tmp_path):
    """A gym-http-api client in JavaScript (tests/clients/pusher.mjs: Node's own fetch, no pmet)
    plays every trial; the server writes an ordinary results file that verifies."""
    from pmet.evaluation.verify import check_document

    server = EvaluationServer(tmp_path, "peanut", "--trials", "2", "--iterations", "2", "--max-pushes", "6")
    r = subprocess.run(
        ["node", str(HERE / "clients" / "pusher.mjs"), server.url, server.clients[0]],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert r.returncode == 0, r.stderr
    assert "played 2 trials" in r.stdout, r.stdout
    doc = server.wait()
    check_document(doc, str(server.out))
    assert all("agent_error" not in run for run in doc["runs"])
    assert sum(i["pushes"] for run in doc["runs"] for i in run["iterations"]) > 0
    (tmp_path / "node-results.json").write_text(json.dumps(doc))
    assert os.path.exists(server.out)
