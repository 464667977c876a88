"""Remote envs: :class:`RemoteEnv`, a ``gymnasium.Env`` over the pmet environment server
(``pmet serve``), and :class:`ServerProcess`, which starts one in a subprocess.

The server runs the same Rust task as the local env, so ``RemoteEnv(url, seed...)`` and
``gymnasium.make("PMETPush-v0", ...)`` give the same bits for the same seed and actions.
"""

from __future__ import annotations

import http.client
import json
import os
import select
import subprocess
import sys
import tempfile
import time
import urllib.parse
from typing import Any, Dict, Optional

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from pmet.envs.push import failure_penalties, info_from_core
from pmet.errors import (
    AuthenticationError,
    InvalidArgumentError,
    PerceptionError,
    PermissionDeniedError,
    ScenarioError,
    ServerError,
    SimulationError,
)

__all__ = ["RemoteEnv", "ServerProcess", "Client", "space_from_json"]


def space_from_json(d: Dict[str, Any]) -> spaces.Space:
    """A Gymnasium space from the server's space JSON (``Box``, ``MultiDiscrete``, ``Dict``)."""
    name = d.get("name")
    if name == "Box":
        dt = np.dtype(d.get("dtype", "float32"))
        return spaces.Box(np.array(d["low"], dt), np.array(d["high"], dt), tuple(d["shape"]), dt)
    if name == "MultiDiscrete":
        return spaces.MultiDiscrete(np.array(d["nvec"], np.int64))
    if name == "Discrete":
        return spaces.Discrete(int(d["n"]))
    if name == "Dict":
        return spaces.Dict({k: space_from_json(v) for k, v in d["spaces"].items()})
    raise ServerError(f"the server described a space this client does not know: {d!r}")


class Client:
    """A minimal keep-alive HTTP/JSON client of the server (stdlib only). Errors become pmet
    exceptions: 400 → :class:`InvalidArgumentError` (or :class:`ScenarioError`), 5xx with a
    simulation fault → :class:`SimulationError`, a perception failure →
    :class:`PerceptionError`, 401 → :class:`AuthenticationError`, 403 →
    :class:`PermissionDeniedError` (both :class:`ServerError`), anything else (404, 429, 503, a
    lost connection) → :class:`ServerError`; the message is the server's."""

    def __init__(self, url: str = "http://127.0.0.1:5000", token: Optional[str] = None, timeout: float = 120.0):
        u = urllib.parse.urlsplit(url)
        if u.scheme not in ("http", "https") or not u.hostname:
            raise InvalidArgumentError(f"invalid argument `url` = {url!r}: expected http://HOST:PORT")
        self.url, self._u, self.timeout = url.rstrip("/"), u, float(timeout)
        self._headers = {"Content-Type": "application/json", "Accept": "application/json"}
        if token:
            self._headers["Authorization"] = f"Bearer {token}"
        self._conn: Optional[http.client.HTTPConnection] = None

    def _connection(self) -> http.client.HTTPConnection:
        if self._conn is None:
            cls = http.client.HTTPSConnection if self._u.scheme == "https" else http.client.HTTPConnection
            self._conn = cls(self._u.hostname, self._u.port, timeout=self.timeout)
        return self._conn

    def request_raw(self, method: str, path: str, body: Any = None):
        """(status, headers, bytes) of one request. A request is re-sent only where it cannot
        have run: sending it on a reused keep-alive connection failed, or a GET (idempotent)
        lost its answer; a POST whose answer is lost is an error (it may have run)."""
        data = None if body is None else json.dumps(body).encode()
        for attempt in (0, 1):
            reused = self._conn is not None
            conn = self._connection()
            try:
                conn.request(method, self._u.path.rstrip("/") + path, body=data, headers=self._headers)
            except (ConnectionError, http.client.HTTPException, OSError) as e:
                self.close()
                if attempt == 0 and reused:
                    continue  # the server had closed the idle connection: nothing was sent
                raise ServerError(f"{method} {self.url}{path}: connection failed: {e}") from None
            try:
                r = conn.getresponse()
                return r.status, dict(r.getheaders()), r.read()
            except (ConnectionError, http.client.HTTPException, OSError) as e:
                self.close()
                if attempt == 0 and reused and method == "GET":
                    continue
                raise ServerError(f"{method} {self.url}{path}: no answer ({e}); the request may have run") from None
        raise AssertionError("unreachable")

    def request(self, method: str, path: str, body: Any = None) -> Any:
        status, _, raw = self.request_raw(method, path, body)
        if status == 204:
            return None
        try:
            doc = json.loads(raw) if raw else None
        except ValueError:
            doc = {"message": raw[:200].decode(errors="replace")}
        if status >= 400:
            raise self.error(status, doc or {}, f"{method} {path}")
        return doc

    @staticmethod
    def error(status: int, doc: Dict[str, Any], what: str) -> Exception:
        msg, kind = doc.get("message", f"HTTP {status}"), doc.get("kind", "")
        if status == 400:
            return (ScenarioError if kind == "scenario" else InvalidArgumentError)(msg)
        if status >= 500 and kind == "simulation":
            return SimulationError(msg)
        if status >= 500 and kind == "perception":
            return PerceptionError(msg)
        if status == 401:
            return AuthenticationError(f"{what}: HTTP 401: {msg}")
        if status == 403:
            return PermissionDeniedError(f"{what}: HTTP 403: {msg}")
        return ServerError(f"{what}: HTTP {status}: {msg}")

    def close(self) -> None:
        if self._conn is not None:
            self._conn.close()
            self._conn = None

    def __del__(self) -> None:
        self.close()


class RemoteEnv(gym.Env):
    """
    ``PMETPush-v0`` running in a pmet environment server (``pmet serve``), as a local
    ``gymnasium.Env``.

    ## Arguments

    ```python
    env = pmet.RemoteEnv("http://127.0.0.1:5000", "PMETPush-v0", scenario="peanut",
                         action_mode="continuous", obs_mode="vector", reward_mode="sparse",
                         privileged=False, point_bins=None, max_episode_steps=50,
                         render_mode=None, width=480, height=480, token=None, timeout=120.0)
    ```

    Also registered: ``gymnasium.make("PMETPushRemote-v0", url=..., **kwargs)``.

    Args:
        url: the server's address.
        env_id: the registered env to make on the server.
        token: the server's bearer token.
        timeout: seconds to wait for a reply.
        **kwargs: those of ``gymnasium.make("PMETPush-v0", ...)`` (see
            :class:`pmet.envs.PMETPushEnv`, whose docstring is the spec of spaces, rewards,
            termination and info); ``max_episode_steps`` is the push budget (default 50, as
            registered), which the server's task truncates at and prices a failure against
            (``max_pushes`` of the local env). ``scenario`` is a shipped name or a whole scenario
            dict (the server reads no files). A server started with ``--withhold-truth`` sends
            no ground-truth keys in the info and refuses ``privileged`` and rendering.

    ## Equivalence

    For the same seed and actions, observations, rewards, ``terminated``, ``truncated`` and
    info equal those of the local ``gymnasium.make("PMETPush-v0", ...)`` bit for bit: the
    server runs the same Rust task and sends float64 values that JSON carries exactly.

    ## Errors

    Bad actions, options and kwargs raise :class:`pmet.errors.InvalidArgumentError` (or
    ``ScenarioError``) with the server's message; the instance keeps working. A lost server or
    instance raises :class:`pmet.errors.ServerError`.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 2}

    def __init__(
        self,
        url: str = "http://127.0.0.1:5000",
        env_id: str = "PMETPush-v0",
        *,
        token: Optional[str] = None,
        timeout: float = 120.0,
        **kwargs: Any,
    ):
        render_mode = kwargs.get("render_mode")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise InvalidArgumentError(f"invalid argument `render_mode` = {render_mode!r}: must be None or 'rgb_array'")
        self.client = Client(url, token=token, timeout=timeout)
        self.env_id, self.kwargs = env_id, dict(kwargs)
        self.render_mode = render_mode
        self.instance_id: Optional[str] = None
        self.created: Dict[str, Any] = self.client.request("POST", "/v1/envs/", {"env_id": env_id, "kwargs": kwargs})
        """The server's reply to the create: ``instance_id``, and from an evaluation server the
        trial it handed out (``trial``, ``trials``, ``iterations``, ``agent_seed``, ``scenario``,
        ``kwargs``)."""
        self.instance_id = self.created["instance_id"]
        try:
            self.action_space = space_from_json(self.client.request("GET", self._path("action_space/"))["info"])
            self.observation_space = space_from_json(
                self.client.request("GET", self._path("observation_space/"))["info"]
            )
        except BaseException:
            self.close()  # do not leave the instance behind on the server
            raise
        self._goal = isinstance(self.observation_space, spaces.Dict)

    def _path(self, route: str) -> str:
        if self.instance_id is None:
            raise ServerError("the remote env is closed")
        return f"/v1/envs/{self.instance_id}/{route}"

    def _obs(self, o: Any):
        if self._goal:
            return {
                k: np.asarray(o[k], np.float64).astype(np.float32)
                for k in ("observation", "achieved_goal", "desired_goal")
            }
        return np.asarray(o, np.float64).astype(np.float32)

    def reset(self, *, seed: Optional[int] = None, options: Optional[Dict[str, Any]] = None):
        """As :meth:`pmet.envs.PMETPushEnv.reset`, run by the server.

        Args:
            seed: None (the next iteration) or an int in [0, 2**63) (a new trial).
            options: ``new_trial``, ``goal``, ``start_pose``, as the local env takes them.

        Returns:
            observation: the first observation of the iteration.
            info: the info, finished as the local env's (:func:`pmet.envs.push.info_from_core`).

        Raises:
            InvalidArgumentError: a bad seed or option (the server's message).
            ServerError: the server or the instance is gone.
        """
        if seed is not None and not (isinstance(seed, (int, np.integer)) and 0 <= int(seed) < 2**63):
            raise InvalidArgumentError(f"invalid argument `seed` = {seed!r}: must be an int in [0, 2**63)")
        super().reset(seed=seed)
        body: Dict[str, Any] = {}
        if seed is not None:
            body["seed"] = int(seed)
        if options:
            body["options"] = {
                k: (np.asarray(v, np.float64).tolist() if k in ("goal", "start_pose") and v is not None else v)
                for k, v in options.items()
            }
        r = self.client.request("POST", self._path("reset/"), body)
        return self._obs(r["observation"]), info_from_core(r["info"])

    def step(self, action):
        """As :meth:`pmet.envs.PMETPushEnv.step`, run by the server.

        Args:
            action: an action of :attr:`action_space`.

        Returns:
            observation, reward, terminated, truncated, info: bit for bit the local env's.

        Raises:
            InvalidArgumentError: a bad action (the server's message).
            ServerError: the server or the instance is gone.
        """
        a = np.asarray(action)
        r = self.client.request("POST", self._path("step/"), {"action": a.tolist()})
        return (
            self._obs(r["observation"]),
            float(r["reward"]),
            bool(r["terminated"]),
            bool(r["truncated"]),
            info_from_core(r["info"]),
        )

    def compute_reward(self, achieved_goal, desired_goal, info=None):
        """As :meth:`pmet.envs.PMETPushGoalEnv.compute_reward`, computed by the server.

        Args:
            achieved_goal: ``(..., 4)`` achieved goals.
            desired_goal: ``(..., 4)`` desired goals, broadcast against ``achieved_goal``.
            info: None (no penalty), one info dict, or one per row.

        Returns:
            A float for one pair, else an array of the broadcast batch shape.
        """
        a = np.asarray(achieved_goal, np.float64)
        d = np.asarray(desired_goal, np.float64)
        shape = np.broadcast_shapes(a.shape, d.shape)[:-1]
        a2 = np.broadcast_to(a, shape + (4,)).reshape(-1, 4)
        d2 = np.broadcast_to(d, shape + (4,)).reshape(-1, 4)
        body = {"achieved_goal": a2.tolist(), "desired_goal": d2.tolist()}
        if info is not None:
            body["failure_penalty"] = failure_penalties(info, len(a2)).tolist()
        r = np.array(self.client.request("POST", self._path("compute_reward/"), body)["reward"])
        return r.reshape(shape) if shape else float(r[0])

    def render(self):
        """The server's rendering (see :meth:`pmet.envs.PMETPushEnv.render`).

        Returns:
            A uint8 ``(height, width, 3)`` image; None, with a warning, without a render mode.

        Raises:
            PermissionDeniedError: a server that withholds the truth (rendering draws it).
        """
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; make the env with render_mode='rgb_array'")
            return None
        status, headers, raw = self.client.request_raw("GET", self._path("render/?format=raw"))
        if status != 200:
            raise self.client.error(status, json.loads(raw or b"{}"), "render")
        h = {k.lower(): v for k, v in headers.items()}
        return np.frombuffer(raw, np.uint8).reshape(int(h["x-height"]), int(h["x-width"]), 3).copy()

    def close(self):
        """Close the instance on the server (if the server is still there) and the connection."""
        if self.instance_id is not None:
            try:
                self.client.request("POST", self._path("close/"))
            except ServerError:
                pass  # the server is gone or the instance expired: nothing left to free
            self.instance_id = None
        self.client.close()


class ServerProcess:
    """Run ``pmet serve`` in a subprocess (a free port by default) for the duration of a
    ``with`` block::

        with ServerProcess() as srv:
            env = pmet.RemoteEnv(srv.url)

    Extra keyword arguments become ``pmet serve`` flags (``max_envs=8`` → ``--max-envs 8``)."""

    def __init__(self, host: str = "127.0.0.1", port: int = 0, startup_timeout: float = 60.0, **flags: Any):
        self.args = [sys.executable, "-m", "pmet", "serve", "--host", host, "--port", str(port)]
        for k, v in flags.items():
            if v is True:
                self.args.append("--" + k.replace("_", "-"))
            elif v not in (None, False):
                self.args += ["--" + k.replace("_", "-"), str(v)]
        self.startup_timeout = startup_timeout
        self.proc: Optional[subprocess.Popen] = None
        self.url = ""

    def start(self) -> "ServerProcess":
        env = dict(os.environ, PYTHONUNBUFFERED="1")
        self._stderr = tempfile.TemporaryFile("w+")  # a file, not a pipe: nobody has to drain it
        self.proc = subprocess.Popen(self.args, stdout=subprocess.PIPE, stderr=self._stderr, text=True, env=env)
        t0 = time.monotonic()
        assert self.proc.stdout is not None
        ready, _, _ = select.select([self.proc.stdout], [], [], self.startup_timeout)
        line = self.proc.stdout.readline() if ready else "(no address printed within the startup timeout)"
        if "listening on " not in line:
            try:
                self.proc.wait(5)
            except subprocess.TimeoutExpired:
                pass
            err = self.stderr()
            self.stop()
            raise ServerError(f"pmet serve did not start: {line.strip()} {err.strip()}")
        self.url = line.split("listening on ", 1)[1].strip()
        self.startup_s = time.monotonic() - t0
        return self

    def stderr(self) -> str:
        """What the server wrote to stderr so far."""
        self._stderr.seek(0)
        return self._stderr.read()

    @property
    def pid(self) -> int:
        assert self.proc is not None
        return self.proc.pid

    def rss_bytes(self) -> int:
        """Resident memory of the server process (Linux /proc)."""
        with open(f"/proc/{self.pid}/status") as f:
            for line in f:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1]) * 1024
        raise ServerError("no VmRSS")

    def cpu_seconds(self) -> float:
        """User + system CPU time of the server process so far, s (Linux /proc)."""
        with open(f"/proc/{self.pid}/stat") as f:
            fields = f.read().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")

    def alive(self) -> bool:
        return self.proc is not None and self.proc.poll() is None

    def stop(self, timeout: float = 10.0) -> Optional[int]:
        if self.proc is None:
            return None
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        if self.proc.stdout:
            self.proc.stdout.close()
        return self.proc.returncode

    def __del__(self) -> None:
        if getattr(self, "_stderr", None) is not None:
            self._stderr.close()

    def __enter__(self) -> "ServerProcess":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()
