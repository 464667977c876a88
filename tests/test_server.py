"""The environment server (``pmet serve``) over real loopback HTTP: every route, the
gym-http-api client's view, RemoteEnv's equivalence with the local env, load, and faults."""

import json
import socket
import time
import urllib.parse

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from pmet.bench.server import load
from pmet.envs.remote import Client, RemoteEnv, ServerProcess
from pmet.errors import AuthenticationError, InvalidArgumentError, ScenarioError, ServerError


@pytest.fixture(scope="module")
def server():
    with ServerProcess(max_envs=40) as srv:
        yield srv
        assert srv.alive(), "the server died during the tests:\n" + srv.stderr()


def raw(url, method, path, body=None, headers=None):
    """One request on a fresh connection with an exact body (bytes or None)."""
    u = urllib.parse.urlsplit(url)
    import http.client

    c = http.client.HTTPConnection(u.hostname, u.port, timeout=60)
    c.request(method, path, body=body, headers={"Content-Type": "application/json", **(headers or {})})
    r = c.getresponse()
    data = r.read()
    c.close()
    return r.status, (
        json.loads(data) if data and r.getheader("Content-Type", "").startswith("application/json") else data
    )


# -- protocol ---------------------------------------------------------------------------------


def test_every_route(server):
    c = Client(server.url)
    iid = c.request("POST", "/v1/envs/", {"env_id": "PMETPush-v0", "seed": 4})["instance_id"]
    assert c.request("GET", "/v1/envs/")["all_envs"][iid] == "PMETPush-v0"
    r = c.request("POST", f"/v1/envs/{iid}/reset/", {})
    assert len(r["observation"]) == 12 and r["info"]["trial"] == 1 and r["info"]["control_points"]
    r = c.request("POST", f"/v1/envs/{iid}/step/", {"action": [0.1, -0.3]})
    assert set(r) == {"observation", "reward", "terminated", "truncated", "done", "info"}
    assert r["done"] == (r["terminated"] or r["truncated"]) and r["reward"] == 0.0
    assert r["info"]["push"]["status"] in ("ok", "no_contact", "lineup_blocked", "out_of_workspace", "stalled")
    a = c.request("GET", f"/v1/envs/{iid}/action_space/")["info"]
    assert a == {"name": "Box", "shape": [2], "low": [-1.0, -1.0], "high": [1.0, 1.0], "dtype": "float32"}
    o = c.request("GET", f"/v1/envs/{iid}/observation_space/")["info"]
    assert o["name"] == "Box" and o["shape"] == [12] and len(o["low"]) == 12
    s = c.request("GET", f"/v1/envs/{iid}/action_space/sample")["action"]
    assert len(s) == 2 and all(-1 <= v <= 1 for v in s)
    assert c.request("GET", f"/v1/envs/{iid}/action_space/contains/[0.5,-1]")["member"] is True
    assert c.request("GET", f"/v1/envs/{iid}/action_space/contains/0.5,1.5")["member"] is False
    assert c.request("GET", f"/v1/envs/{iid}/action_space/contains/nonsense")["member"] is False
    status, headers, png = c.request_raw("GET", f"/v1/envs/{iid}/render/?width=64&height=48")
    assert status == 200 and png[:8] == b"\x89PNG\r\n\x1a\n"
    h = c.request("GET", "/v1/health/")
    assert h["status"] == "ok" and h["instances"] >= 1
    spec = c.request("GET", "/v1/openapi.json")
    for route in ("/v1/envs/", "/v1/envs/{id}/step/", "/v1/batch/step/", "/v1/shutdown/"):
        assert route in spec["paths"]
    assert c.request("POST", f"/v1/envs/{iid}/close/") is None
    with pytest.raises(ServerError, match="404"):
        c.request("POST", f"/v1/envs/{iid}/step/", {"action": [0, 0]})


def test_a_negative_seed_gets_the_python_envs_message(server):
    with pytest.raises(InvalidArgumentError) as local:
        gym.make("PMETPush-v0").reset(seed=-1)
    c = Client(server.url)
    with pytest.raises(InvalidArgumentError) as remote:
        c.request("POST", "/v1/envs/", {"env_id": "PMETPush-v0", "seed": -1})
    assert str(remote.value) == str(local.value) == "invalid argument `seed` = -1: must be an int in [0, 2**63)"
    iid = c.request("POST", "/v1/envs/", {"env_id": "PMETPush-v0"})["instance_id"]
    with pytest.raises(InvalidArgumentError) as remote:
        c.request("POST", f"/v1/envs/{iid}/reset/", {"seed": -1})
    assert str(remote.value) == str(local.value)
    c.request("POST", f"/v1/envs/{iid}/close/")


def test_old_gym_http_client_view(server):
    """Requests exactly as openai/gym-http-api's Python client sends them: JSON `null` bodies,
    only `env_id` at create, `render` in the step body, the 4-tuple keys in the answer."""
    st, r = raw(server.url, "POST", "/v1/envs/", json.dumps({"env_id": "PMETPush-v0"}))
    assert st == 200
    iid = r["instance_id"]
    st, r = raw(server.url, "POST", f"/v1/envs/{iid}/reset/", json.dumps(None))
    assert st == 200 and isinstance(r["observation"], list)
    st, r = raw(server.url, "POST", f"/v1/envs/{iid}/step/", json.dumps({"action": [0.0, 0.0], "render": False}))
    assert st == 200
    obs, reward, done, info = r["observation"], r["reward"], r["done"], r["info"]
    assert len(obs) == 12 and reward == 0.0 and isinstance(done, bool) and isinstance(info, dict)
    st, r = raw(server.url, "GET", f"/v1/envs/{iid}/action_space/")
    assert r["info"]["name"] == "Box"
    st, r = raw(server.url, "POST", f"/v1/envs/{iid}/monitor/start/", json.dumps({"directory": "/tmp/x"}))
    assert st == 404 and "monitor" in r["message"]
    st, _ = raw(server.url, "POST", f"/v1/envs/{iid}/close/", json.dumps(None))
    assert st == 204
    # routes answer with and without the trailing slash
    st, r = raw(server.url, "GET", "/v1/envs")
    assert st == 200 and "all_envs" in r


def test_goal_mode_discrete_and_batch(server):
    c = Client(server.url)
    ids = [
        c.request(
            "POST",
            "/v1/envs/",
            {"env_id": "PMETPush-v0", "seed": s, "kwargs": {"obs_mode": "goal", "action_mode": "discrete"}},
        )["instance_id"]
        for s in (1, 2)
    ]
    o = c.request("GET", f"/v1/envs/{ids[0]}/observation_space/")["info"]
    assert o["name"] == "Dict" and set(o["spaces"]) == {"observation", "achieved_goal", "desired_goal"}
    a = c.request("GET", f"/v1/envs/{ids[0]}/action_space/")["info"]
    assert a["name"] == "MultiDiscrete" and a["nvec"][1] == 60
    res = c.request("POST", "/v1/batch/reset/", {"resets": [{"instance_id": i, "seed": 7} for i in ids]})["results"]
    assert res[0]["observation"] == res[1]["observation"]  # same seed, same bits
    res = c.request(
        "POST",
        "/v1/batch/step/",
        {"steps": [{"instance_id": ids[0], "action": [3, 10]}, {"instance_id": ids[1], "action": [3, 99]}]},
    )["results"]
    assert res[0]["reward"] in (0.0, 1.0, -1.0) and set(res[0]["observation"]) == {
        "observation",
        "achieved_goal",
        "desired_goal",
    }
    assert res[1]["error"]["status"] == 400 and "length bin" in res[1]["error"]["message"]
    with pytest.raises(InvalidArgumentError, match="twice"):
        c.request("POST", "/v1/batch/step/", {"steps": [{"instance_id": ids[0], "action": [0, 0]}] * 2})
    g = res[0]["observation"]
    r = c.request(
        "POST",
        f"/v1/envs/{ids[0]}/compute_reward/",
        {
            "achieved_goal": [g["desired_goal"], g["achieved_goal"]],
            "desired_goal": [g["desired_goal"], g["desired_goal"]],
        },
    )["reward"]
    assert r[0] == 1.0  # achieved = desired: a success (reward v2: 1, else 0)
    for i in ids:
        c.request("POST", f"/v1/envs/{i}/close/")


# -- RemoteEnv --------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "kwargs",
    [
        {},
        {"obs_mode": "goal", "action_mode": "discrete", "reward_mode": "dense"},
        # a suite split: a table drawn at every trial (a trial per iteration), from the first 4
        {"scenario": "suite:train", "num_tables": 4, "trial_iterations": 1},
    ],
)
def test_remote_env_equals_local_env_bitwise(server, kwargs):
    local = gym.make("PMETPush-v0", **kwargs)
    remote = RemoteEnv(server.url, "PMETPush-v0", **kwargs)
    assert remote.observation_space == local.observation_space
    assert remote.action_space == local.action_space
    local.action_space.seed(0)
    lo, ilo = local.reset(seed=11)
    ro, iro = remote.reset(seed=11)
    steps = 0
    for k in range(40):
        np.testing.assert_array_equal(
            *(np.concatenate([np.ravel(v) for v in (x.values() if isinstance(x, dict) else [x])]) for x in (lo, ro))
        )
        assert list(ilo) == list(iro)  # same keys in the same order
        if "push" in ilo:
            assert list(ilo["push"]) == list(iro["push"])
        for key in ilo:
            if key == "model":
                np.testing.assert_array_equal(ilo[key].push_points, iro[key].push_points)
            else:
                np.testing.assert_array_equal(np.asarray(ilo[key], dtype=object), np.asarray(iro[key], dtype=object))
        a = local.action_space.sample()
        lo, lr, lt, ltr, ilo = local.step(a)
        ro, rr, rt, rtr, iro = remote.step(a)
        steps += 1
        assert (lr, lt, ltr) == (rr, rt, rtr)
        if lt or ltr:
            lo, ilo = local.reset()
            ro, iro = remote.reset()
    assert steps == 40
    remote.close()
    local.close()


@pytest.mark.parametrize("kwargs", [{}, {"obs_mode": "goal"}, {"action_mode": "discrete", "render_mode": "rgb_array"}])
def test_remote_env_passes_check_env(server, kwargs):
    # through gymnasium.make, so that check_env finds a spec for its render-mode checks
    env = gym.make("PMETPushRemote-v0", url=server.url, **kwargs).unwrapped
    assert isinstance(env, RemoteEnv)
    with _no_warnings():
        check_env(env, skip_render_check=kwargs.get("render_mode") is None)
    if kwargs.get("render_mode"):
        env.reset(seed=0)
        img = env.render()
        assert img.shape == (480, 480, 3) and img.dtype == np.uint8
    env.close()


class _no_warnings:
    def __enter__(self):
        import warnings

        self._c = warnings.catch_warnings()
        self._c.__enter__()
        warnings.simplefilter("error")

    def __exit__(self, *exc):
        self._c.__exit__(*exc)


def test_remote_env_errors_name_the_problem_and_keep_working(server):
    with pytest.raises(ScenarioError, match="not a shipped scenario"):
        RemoteEnv(server.url, scenario="no-such-table")
    with pytest.raises(InvalidArgumentError, match="obs_mode"):
        RemoteEnv(server.url, obs_mode="pixels")
    env = RemoteEnv(server.url)
    env.reset(seed=2)
    with pytest.raises(InvalidArgumentError, match="within \\[-1, 1\\]"):
        env.step([5.0, 0.0])
    with pytest.raises(InvalidArgumentError, match="two numbers"):
        env.step([0.0, 0.0, 0.0])
    with pytest.raises(InvalidArgumentError, match="options"):
        env.reset(options={"colour": 1})
    obs, *_ = env.step([0.0, 0.0])
    assert env.observation_space.contains(obs)
    env.close()
    with pytest.raises(ServerError, match="closed"):
        env.step([0.0, 0.0])


# -- load ---------------------------------------------------------------------------------------


def test_32_concurrent_clients_200_steps_each(server):
    r = load(server.url, clients=32, steps=200, seed=5)
    assert r["errors"] == []
    assert r["steps"] == 32 * 200
    print(
        f"\n32 clients × 200 steps: {r['steps_per_s']:.1f} steps/s, p50 {r['p50_ms']:.1f} ms, p99 {r['p99_ms']:.1f} ms"
    )
    assert Client(server.url).request("GET", "/v1/envs/")["all_envs"] == {}


# -- faults ------------------------------------------------------------------------------------


def test_malformed_truncated_oversize_and_unknown(server):
    for body, status, needle in [
        (b'{"env_id": "PMETPush-v0"', 400, "malformed JSON"),
        (b'{"env_id": PMETPush}', 400, "malformed JSON"),
        (b"\xff\xfe", 400, "malformed"),
        (b"[]", 400, "create body"),
        (b" " * (2 << 20), 413, "too large"),
    ]:
        st, r = raw(server.url, "POST", "/v1/envs/", body)
        assert st == status and needle in r["message"], (body[:20], st, r)
    st, r = raw(server.url, "POST", "/v1/envs/nope/step/", b'{"action": [0, 0]}')
    assert st == 404 and "nope" in r["message"]
    st, r = raw(server.url, "GET", "/v1/envs/nope/action_space/")
    assert st == 404
    assert raw(server.url, "GET", "/v1/health/")[0] == 200


def _half_request(url, head: bytes, then_close_after: float = 0.0):
    u = urllib.parse.urlsplit(url)
    s = socket.create_connection((u.hostname, u.port))
    s.sendall(head)
    time.sleep(then_close_after)
    s.close()


def test_clients_that_disconnect_mid_request(server):
    c = Client(server.url)
    iid = c.request("POST", "/v1/envs/", {"env_id": "PMETPush-v0", "seed": 9})["instance_id"]
    # a body announced but never finished
    _half_request(
        server.url,
        b"POST /v1/envs/ HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\n"
        b'Content-Length: 1000\r\n\r\n{"env_id": ',
    )
    # a reset (an acquisition, ~0.1 s) whose client leaves before the answer
    body = b"{}"
    _half_request(
        server.url,
        f"POST /v1/envs/{iid}/reset/ HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\n"
        f"Content-Length: {len(body)}\r\n\r\n".encode()
        + body,
        0.01,
    )
    # garbage instead of HTTP
    _half_request(server.url, b"\x00\x01 not http at all\r\n\r\n")
    # the server goes on serving, and the abandoned reset completed on its instance
    time.sleep(0.5)
    r = c.request("POST", f"/v1/envs/{iid}/step/", {"action": [0.0, 0.0]})
    assert r["info"]["pushes"] == 1
    c.request("POST", f"/v1/envs/{iid}/close/")


def test_flood_of_creates_past_the_limit_and_memory_returns(server):
    c = Client(server.url)

    def fill():
        ids, refused = [], 0
        for k in range(60):
            try:
                ids.append(c.request("POST", "/v1/envs/", {"env_id": "PMETPush-v0", "seed": k})["instance_id"])
            except ServerError as e:
                assert "429" in str(e) and "limit" in str(e)
                refused += 1
        for i in ids:
            c.request("POST", f"/v1/envs/{i}/reset/", None)
            c.request("POST", f"/v1/envs/{i}/step/", {"action": [0.0, 0.5]})
        return ids, refused

    ids, _ = fill()  # warm-up: the allocator and the runtime reach their working size
    for i in ids:
        c.request("POST", f"/v1/envs/{i}/close/")
    base = server.rss_bytes()
    ids, refused = fill()
    assert len(ids) == 40 and refused == 20
    peak = server.rss_bytes()
    # others are still served while the server is full
    assert c.request("GET", "/v1/health/")["instances"] == 40
    for i in ids:
        c.request("POST", f"/v1/envs/{i}/close/")
    after = server.rss_bytes()
    print(
        f"\nRSS: baseline {base / 2**20:.1f} MiB, 40 instances {peak / 2**20:.1f} MiB, closed {after / 2**20:.1f} MiB"
    )
    assert after <= base + 2 * 2**20, (base, peak, after)


def test_token_limits_expiry_and_timeout():
    # 2 ms: far below a batch of eight new trials (a single trial's reset, 2-4 ms since a trial
    # no longer validates its scenario, finished before a busy machine's timer fired)
    with ServerProcess(token="hunter2", idle_timeout=0.5, request_timeout=0.002) as srv:
        st, r = raw(srv.url, "GET", "/v1/envs/")
        assert st == 401 and "token" in r["message"]
        st, _ = raw(srv.url, "GET", "/v1/envs/", headers={"Authorization": "Bearer hunter3"})
        assert st == 401
        st, _ = raw(srv.url, "GET", "/v1/envs/", headers={"Authorization": "bearer hunter2"})
        assert st == 200  # the scheme is case-insensitive
        # the client raises a 401 as its own class (a ServerError), without or with a wrong token
        for token in (None, "hunter3"):
            with pytest.raises(AuthenticationError, match="401.*token"):
                Client(srv.url, token=token).request("GET", "/v1/envs/")
        c = Client(srv.url, token="hunter2")

        def small(method, path, body=None):
            """A small request fits in 2 ms; retried if a busy machine made it miss."""
            for _ in range(20):
                try:
                    return c.request(method, path, body)
                except ServerError as e:
                    if "503" not in str(e):
                        raise
                    time.sleep(0.05)
            raise AssertionError(f"the server no longer answers {method} {path}")

        ids = [small("POST", "/v1/envs/", {"env_id": "PMETPush-v0"})["instance_id"] for _ in range(8)]
        # eight new trials in one batch (a scan, two tracing loops and a shape fit each, 2-4 ms
        # apiece here) exceed the 2 ms request limit many times over, however late a busy
        # machine fires the timer: 503, and the server goes on
        resets = [{"instance_id": iid, "seed": 8 + k} for k, iid in enumerate(ids)]
        with pytest.raises(ServerError, match="503.*time limit"):
            c.request("POST", "/v1/batch/reset/", {"resets": resets})
        assert small("GET", "/v1/health/")["status"] == "ok"
        time.sleep(2.0)  # idle for 4× the idle timeout: expired
        assert small("GET", "/v1/envs/")["all_envs"] == {}
        # shutdown needs the token, too
        st, _ = raw(srv.url, "POST", "/v1/shutdown/")
        assert st == 401
        assert small("POST", "/v1/shutdown/")["message"] == "Server shutting down"
        srv.proc.wait(10)
        assert srv.proc.returncode == 0
        c.close()


def test_refuses_a_non_loopback_bind_without_token():
    with pytest.raises(ServerError, match="requires a token"):
        ServerProcess(host="0.0.0.0").start()
