"""The harness's side of a sealed evaluation: the agent in a process of its own.

An :class:`AgentHost` starts the agent's fork server (:mod:`pmet.evaluation.host`) as a new
program — not a fork of the harness, so none of the harness's memory (the env, the truth, the
trial seeds, the evaluator's key) is in it — and :meth:`AgentHost.trial` forks one child per
trial from it. The harness drives that child through a :class:`RemotePolicy`, which implements
the :class:`~pmet.agents.Policy` protocol, so the evaluation loop is the same in both modes; the
env, the scorer and the results file stay in the harness.

**What the agent's process gets**: argv ``python -I -c BOOT PKGROOT`` (which runs
:mod:`pmet.evaluation.host` of the harness's own pmet); an environment of
``PATH``, ``LANG``, ``HOME``/``TMPDIR`` (its own directory) and one-thread settings for the
numeric libraries, nothing of the harness's; fd 0 (a Unix socket, the control channel), fds 1
and 2 (a log file of the harness's, whose tail a fault report quotes), and per trial one
socket passed over fd 0. Its replies are JSON; the harness never unpickles what it sends.

**Sandbox** (``sandbox=True``, ``pmet eval --sandbox``): bubblewrap (Debian's ``bubblewrap``)
runs the fork server in new namespaces (no network, its own PIDs, so no ``/proc`` of the
harness), with every capability dropped, a read-only view of the filesystem, a private
``/tmp``, ``/dev/shm`` and ``/run``, and the evaluator's key files replaced by empty ones.

**Faults** (:class:`AgentFault`): the agent raised, sent something that is not an action,
did not answer within ``act_timeout`` seconds (then it is killed: ``timed_out``), or its process
died. The harness scores the rest of that trial as misses and records the reason.
"""

from __future__ import annotations

import json
import os
import pickle
import select
import shutil
import signal
import socket
import struct
import subprocess
import sys
import tempfile
import time
from typing import Any, Dict, List, Optional, Sequence, Tuple

import numpy as np

from pmet.agents.registry import AgentRef, AgentSpecError

MAX_REPLY_BYTES = 1 << 22
"""Largest reply the harness reads from an agent's process, bytes (4 MiB): an action is tens of
bytes, a final map some kilobytes; anything larger is a fault."""

DEFAULT_ACT_TIMEOUT = 60.0
"""Default time an agent has for one push's decision (and for building its policy), s: a guard
against hangs only, since a timed-out trial depends on the machine's speed."""

START_TIMEOUT = 300.0
"""Time the agent's process has to start and load the agent (import its module, load a
model), s."""


FAULTS = {
    "raised": "the agent's code raised an exception",
    "bad_action": "the agent sent an action the env refused",
    "bad_reply": "the agent sent a reply the harness could not read",
    "timed_out": "the agent did not answer within its time limit",
    "exited": "the agent's process exited or closed its channel",
    "load_failed": "the agent could not be loaded in its trial's process",
}
"""The kinds of an agent's fault and the fixed sentence a results file records for each: no
text of the agent's reaches a published file (it could carry what the agent learned, such as its
seed); the agent's own message and traceback go to the harness's stderr."""


class AgentFault(Exception):
    """The agent broke the protocol: it raised, sent a bad reply, timed out or died. ``kind`` is
    one of :data:`FAULTS`, whose sentence (with the call, one of a fixed few) is the reason the
    results file records; ``detail`` is the agent's own message and traceback, for stderr only;
    ``timed_out`` says whether a time limit did it (a machine-dependent outcome)."""

    def __init__(self, kind: str, call: str = "", detail: str = "", message: str = ""):
        self.kind = kind if kind in FAULTS else "bad_reply"
        self.call = call if call in CALLS else ""
        self.reason = FAULTS[self.kind] + (f" (in {self.call})" if self.call else "")
        super().__init__(self.reason)
        self.timed_out = self.kind == "timed_out"
        self.detail = detail
        self.message = message or detail or self.reason
        """The agent's own message (a load error is reported to the user with it)."""


CALLS = ("factory", "reset_trial", "act", "observe", "end")
"""The calls a fault can be in, as the results file names them."""


def sandbox_available() -> Tuple[bool, str]:
    """Whether bubblewrap can start a sandbox here, and why not: ``bwrap`` is missing, or it
    cannot create namespaces on this machine (a container without user namespaces, say)."""
    exe = shutil.which("bwrap")
    if exe is None:
        return False, "bubblewrap (bwrap) is not installed: apt-get install bubblewrap"
    try:
        r = subprocess.run(
            [exe, "--ro-bind", "/", "/", "--unshare-all", "--cap-drop", "ALL", "--dev", "/dev", "true"],
            capture_output=True,
            text=True,
            timeout=30,
        )
    except (OSError, subprocess.TimeoutExpired) as e:
        return False, f"bubblewrap could not start: {e}"
    if r.returncode != 0:
        return False, f"bubblewrap cannot create a sandbox on this machine: {r.stderr.strip() or r.returncode}"
    return True, ""


def _agent_env(work: str) -> Dict[str, str]:
    """The agent process's whole environment: nothing of the harness's."""
    one = "1"
    return {
        "PATH": "/usr/local/bin:/usr/bin:/bin",
        "LANG": "C.UTF-8",
        "HOME": work,
        "TMPDIR": work,
        "OMP_NUM_THREADS": one,
        "MKL_NUM_THREADS": one,
        "OPENBLAS_NUM_THREADS": one,
        "RAYON_NUM_THREADS": one,
    }


def _sandbox_argv(binds: Sequence[str], masks: Sequence[str], empty: str, work: str, env: Dict[str, str]) -> List[str]:
    """bubblewrap's arguments: new namespaces (network, PIDs, IPC, UTS, cgroup, user), no
    capability, the whole filesystem read-only, private temporary directories, the Python and
    the agent's files bound back read-only over them, and the key files replaced by ``empty``
    (an empty file)."""
    argv = ["bwrap", "--unshare-all", "--die-with-parent", "--new-session", "--cap-drop", "ALL", "--clearenv"]
    argv += ["--ro-bind", "/", "/", "--dev", "/dev", "--proc", "/proc"]
    argv += ["--tmpfs", "/tmp", "--tmpfs", "/dev/shm", "--tmpfs", "/run"]
    for b in binds:  # what the private /tmp hid: a venv or a checkout under /tmp
        argv += ["--ro-bind", b, b]
    argv += ["--dir", work, "--chdir", work]
    for m in masks:
        if os.path.exists(m):
            argv += ["--ro-bind", empty, m]
    for k, v in env.items():
        argv += ["--setenv", k, v]
    return argv + ["--"]


_HOST_BOOT = (
    "import sys, runpy; sys.path.insert(0, sys.argv.pop(1)); "
    "runpy.run_module('pmet.evaluation.host', run_name='__main__', alter_sys=True)"
)
"""What the isolated interpreter runs: the fork server of the very pmet the harness imported
(its package root first on the path, whether pmet is installed or on a ``PYTHONPATH``)."""


def _package_root() -> str:
    import pmet

    return os.path.dirname(os.path.dirname(os.path.abspath(pmet.__file__)))


def _frame(obj: Any) -> bytes:
    data = pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL)
    return struct.pack("!I", len(data)) + data


DEFAULT_SPIN = 0.02
"""Default time a read polls before it blocks, s (``Sealing.spin``): on a virtual machine a
blocked process's CPU halts, and waking it adds some 100 µs to each push's round trip
(`pmet bench-sealed`); polling for up to 20 ms covers a push's physics and a new goal's reset,
at the price of the core the agent's process would otherwise leave idle."""


class _Channel:
    """One socket to the agent's process: pickles out, JSON in, with deadlines. ``watch`` is the
    control channel, whose becoming readable while a reply is awaited means the child exited;
    ``spin``: seconds a read polls before it blocks."""

    def __init__(self, sock: socket.socket, watch: Optional[socket.socket] = None, spin: float = 0.0):
        self.sock, self.watch, self.spin = sock, watch, spin
        self.buf = bytearray()

    def _poll(self) -> bool:
        """Poll the socket for up to ``spin`` seconds; whether bytes (or the end) arrived."""
        t0 = time.perf_counter()
        while time.perf_counter() - t0 < self.spin:
            try:
                chunk = self.sock.recv(65536, socket.MSG_DONTWAIT)
            except BlockingIOError:
                continue
            except OSError:
                return False
            if not chunk:
                return False
            self.buf += chunk
            return True
        return False

    def send(self, obj: Any) -> None:
        try:
            self.sock.sendall(_frame(obj))
        except OSError as e:
            raise AgentFault("exited", detail=str(e)) from None

    def _fill(self, n: int, deadline: float, what: str) -> None:
        if self.spin > 0 and len(self.buf) < n:
            self._poll()
        while len(self.buf) < n:
            left = deadline - time.monotonic()
            if left <= 0:
                raise AgentFault("timed_out", what)
            # a blocking read with a deadline (no select on the common path: a push's round trip
            # is what sealing costs); the control channel is looked at when it times out, in case
            # the child died while a process it started holds its socket open
            self.sock.settimeout(min(left, 1.0) if self.watch is not None else left)
            try:
                chunk = self.sock.recv(65536)
            except socket.timeout:
                if self.watch is not None and select.select([self.watch], [], [], 0)[0]:
                    raise AgentFault("exited", what) from None
                continue
            except OSError as e:
                raise AgentFault("exited", what, detail=str(e)) from None
            if not chunk:
                raise AgentFault("exited", what)
            self.buf += chunk

    def recv(self, timeout: float, what: str) -> Dict[str, Any]:
        """The next reply, a JSON object, within ``timeout`` seconds; anything else (a
        reply too large, not JSON, nested too deep, an error the agent's process reports) is
        an :class:`AgentFault`."""
        deadline = time.monotonic() + timeout
        self._fill(4, deadline, what)
        n = struct.unpack("!I", bytes(self.buf[:4]))[0]
        if n > MAX_REPLY_BYTES:
            raise AgentFault("bad_reply", what, detail=f"a reply of {n} bytes (at most {MAX_REPLY_BYTES})")
        self._fill(4 + n, deadline, what)
        data, self.buf = bytes(self.buf[4 : 4 + n]), self.buf[4 + n :]
        try:
            doc = json.loads(data)
        except Exception:  # noqa: BLE001 - not JSON, or nested past the parser's recursion limit
            raise AgentFault("bad_reply", what, detail="a reply that is not JSON") from None
        if not isinstance(doc, dict):
            raise AgentFault("bad_reply", what, detail="a reply that is not a JSON object")
        if "error" in doc:
            kind = str(doc.get("kind", "raised"))
            raise AgentFault(
                kind,
                str(doc.get("call", what)),
                detail=(str(doc["error"])[:1000] + "\n" + str(doc.get("traceback", ""))[-4000:]).strip(),
                message=str(doc.get("message", ""))[:1000],
            )
        return doc


NUMERIC_DTYPES = frozenset(
    ["float16", "float32", "float64", "int8", "int16", "int32", "int64", "uint8", "uint16", "uint32", "uint64", "bool"]
)
"""The numpy dtypes an agent's array may come back as (its own, as an in-process agent's would)."""


def _array(reply: Dict[str, Any], key: str, what: str) -> np.ndarray:
    """An array the agent sent: ``{"dtype": "float" | "int", "values", "shape", "numpy"}``, in
    its numpy dtype (one of :data:`NUMERIC_DTYPES`; the values are exact in float64 or int64)."""
    v = reply.get(key)
    try:
        if not isinstance(v, dict) or v.get("dtype") not in ("float", "int"):
            raise ValueError
        a = np.asarray(v["values"], dtype=np.float64 if v["dtype"] == "float" else np.int64)
        a = a.reshape([int(s) for s in v["shape"]])
        dtype = v.get("numpy", a.dtype.name)
        if dtype not in NUMERIC_DTYPES:
            raise ValueError
        return a.astype(dtype)
    except Exception:  # noqa: BLE001 - anything the agent made of it
        raise AgentFault("bad_reply", "act" if what == "action" else "end", detail=f"{what}: {str(v)[:200]}") from None


class MapSnapshot:
    """A manipulation map as the agent's process sent it at the end of a trial (read-only
    arrays): what the harness's map plot and the priors' training read, ``push_points``,
    ``normals``, ``q`` and ``w``, as :class:`~pmet.agents.map.ManipulationMap` has them."""

    def __init__(self, doc: Dict[str, Any]):
        for k in ("push_points", "normals", "q", "w"):
            a = _array(doc, k, f"final map's {k}")
            a.flags.writeable = False
            setattr(self, k, a)


class RemotePolicy:
    """One trial's policy in the agent's process, as a :class:`~pmet.agents.Policy`. ``observe``
    is sent with the next call that needs an answer, so a push costs one round trip; the
    policy's construction is awaited at the first call, so that the child forks while the
    harness resets the env."""

    def __init__(self, host: "AgentHost", chan: _Channel):
        self.host, self.chan = host, chan
        self.pending: List[Tuple[str, tuple, dict]] = []
        self.built = False
        self.control_points = None
        self.map = None

    def _call(self, name: str, args: tuple, kwargs: dict, what: str) -> Dict[str, Any]:
        self.pending.append((name, args, kwargs))
        batch, self.pending = self.pending, []
        self.chan.send(batch)
        if not self.built:
            self.chan.recv(self.host.act_timeout, "factory")
            self.built = True
        return self.chan.recv(self.host.act_timeout, what)

    def reset_trial(self, info: Dict[str, Any], **truth: Any) -> None:
        self._call("reset_trial", (info,), truth, "reset_trial")

    def act(self, obs: Any, info: Dict[str, Any], **truth: Any) -> np.ndarray:
        reply = self._call("act", (obs, info), truth, "act")
        return _array(reply, "action", "action")

    def observe(self, obs: Any, reward: float, terminated: bool, info: Dict[str, Any], **truth: Any) -> None:
        self.pending.append(("observe", (obs, reward, terminated, info), truth))

    def end(self, want_map: bool = False) -> None:
        """End the trial: the pending calls run, the child exits; with ``want_map`` its final
        map becomes :attr:`map` (a :class:`MapSnapshot`)."""
        reply = self._call("end", (), {"want_map": want_map}, "end")
        m = reply.get("map")
        if m is None or not want_map:
            return
        if not isinstance(m, dict):
            raise AgentFault("bad_reply", "end", detail="a final map that is not a JSON object")
        self.map = MapSnapshot(m)
        cp = m.get("control_points")
        self.control_points = None if cp is None else _array({"cp": cp}, "cp", "control points")

    def close(self, killed: bool = False) -> None:
        """Close the trial's channel and collect the child's exit (killing it if ``killed``)."""
        self.host._finish_trial(self.chan, kill=killed)


class AgentHost:
    """The agent's fork server for one evaluation run (:mod:`pmet.evaluation.host`).

    ``agent``: the agent string (an :class:`~pmet.agents.AgentRef` or its text), loaded in the
    agent's process only; ``cwd``: the directory a ``module:factory`` is imported from (default
    the current one); ``sandbox``: run it under bubblewrap; ``masks``: files the sandbox replaces
    by empty ones (the evaluator's key files); ``act_timeout``: seconds per decision; ``spin``:
    seconds each side polls for the other's message before blocking (:data:`DEFAULT_SPIN`)."""

    def __init__(
        self,
        agent: Any,
        cwd: Optional[str] = None,
        sandbox: bool = False,
        masks: Sequence[str] = (),
        act_timeout: float = DEFAULT_ACT_TIMEOUT,
        spin: float = DEFAULT_SPIN,
    ):
        self.text = agent.text if isinstance(agent, AgentRef) else str(agent)
        self.spin = float(spin)
        self.cwd = os.path.abspath(cwd or os.getcwd())
        self.sandbox, self.masks = bool(sandbox), [os.path.abspath(m) for m in masks if m]
        self.act_timeout = float(act_timeout)
        self.proc: Optional[subprocess.Popen] = None
        self.declared: Dict[str, Any] = {}
        self.exit_pending = False

    # -- the fork server ---------------------------------------------------------------------

    def start(self) -> Dict[str, Any]:
        """Start the fork server and load the agent in it. Returns what the agent declares
        (``privileged``, ``trained_trial_seeds``); an agent that does not load raises
        :class:`~pmet.agents.AgentSpecError` with the agent process's message."""
        if self.sandbox:
            ok, why = sandbox_available()
            if not ok:
                raise AgentSpecError(f"invalid argument `sandbox` = True: {why}")
        self.exit_pending = False
        self.dir = tempfile.mkdtemp(prefix="pmet-agent-")
        work = "/tmp/agent" if self.sandbox else self.dir
        env = _agent_env(work)
        argv = [sys.executable, "-I", "-c", _HOST_BOOT, _package_root()]
        if self.sandbox:
            empty = os.path.join(self.dir, "empty")
            open(empty, "w").close()
            argv = _sandbox_argv(self._binds(), self.masks, empty, work, env) + argv
        self.log = open(os.path.join(self.dir, "agent.log"), "w+b")
        parent, child = socket.socketpair(socket.AF_UNIX, socket.SOCK_STREAM)
        try:
            # a session of its own: closing it kills its whole process group, whatever it started
            self.proc = subprocess.Popen(
                argv,
                stdin=child.fileno(),
                stdout=self.log,
                stderr=self.log,
                env=env,
                cwd=self.dir,
                close_fds=True,
                start_new_session=True,
            )
        finally:
            child.close()
        self.ctrl = parent
        self.chan = _Channel(parent)
        # the harness's import path (a PYTHONPATH, say), which the isolated interpreter ignores
        path = [p for p in sys.path if p and os.path.isabs(p)]
        self.chan.send({"agent": self.text, "cwd": self.cwd, "spin": self.spin, "path": path, "sandbox": self.sandbox})
        try:
            reply = self.chan.recv(START_TIMEOUT, "loading the agent")
        except AgentFault as e:
            msg, tail = e.message, "" if e.message != e.reason else self._log_tail()
            self.close()
            if not msg.startswith("invalid argument"):
                msg = f"invalid argument `agent` = {self.text!r}: {msg}"
            raise AgentSpecError(msg.split("\n")[0] + tail) from None
        self.declared = reply
        return reply

    def _binds(self) -> List[str]:
        """What the sandbox binds back over its private directories: the Python, the path it
        imports from, the agent's directory and files, and the agent process's directory."""
        paths = {sys.prefix, sys.base_prefix, sys.exec_prefix, self.cwd}
        paths |= {p for p in sys.path if p and os.path.isabs(p)}
        _, _, rest = self.text.partition(":")
        for cand in (rest, self.text.rpartition(":")[0]):
            if cand and os.path.exists(os.path.abspath(cand)):
                paths.add(os.path.dirname(os.path.abspath(cand)))
        tmps = ("/tmp", "/dev/shm", "/run")
        return sorted(p for p in paths if os.path.exists(p) and p.startswith(tmps) and p not in tmps)

    def _log_tail(self) -> str:
        try:
            self.log.flush()
            self.log.seek(0)
            tail = self.log.read()[-600:].decode(errors="replace").strip().splitlines()
        except (OSError, ValueError):
            return ""
        return f" (the agent's process said: {tail[-1]})" if tail else ""

    def alive(self) -> bool:
        return self.proc is not None and self.proc.poll() is None

    def trial(self, ctx: Any) -> RemotePolicy:
        """Fork a child for one trial and have it build its policy from ``ctx`` (an
        :class:`~pmet.agents.AgentContext`); the construction's answer (an :class:`AgentFault` if
        the factory fails) comes with the policy's first call. A fork server that died (the
        agent killed it) is started again first."""
        self._collect_exit()
        if not self.alive():  # the agent killed its fork server: start another
            self.close()
            try:
                self.start()
            except Exception as e:  # noqa: BLE001 - it no longer loads: this trial's fault
                raise AgentFault("load_failed", "factory", detail=str(e)) from None
        mine, theirs = socket.socketpair(socket.AF_UNIX, socket.SOCK_STREAM)
        try:
            socket.send_fds(self.ctrl, [b"T"], [theirs.fileno()])
        except OSError as e:
            mine.close()
            raise AgentFault("exited", "factory", detail=str(e)) from None
        finally:
            theirs.close()
        chan = _Channel(mine, watch=self.ctrl, spin=self.spin)
        pol = RemotePolicy(self, chan)
        try:
            chan.send(ctx)
        except AgentFault:
            pol.close(killed=True)
            raise
        return pol

    def _finish_trial(self, chan: _Channel, kill: bool) -> None:
        """Close a trial's channel (asking the fork server to kill the child if ``kill``); its
        report of the child's exit is read before the next trial, so that the child exits and
        is cleaned up while the harness goes on."""
        chan.sock.close()
        if kill:
            try:
                self.ctrl.sendall(b"K")
            except OSError:
                pass
        self.exit_pending = True

    def _collect_exit(self) -> Dict[str, Any]:
        """The fork server's report of the last trial's exit, once (``{}`` if none is due)."""
        if not self.exit_pending:
            return {}
        self.exit_pending = False
        try:
            return self.chan.recv(30.0, "the trial's exit")
        except AgentFault:
            self.close()  # the fork server is gone or stuck: the next trial starts another
            return {}

    def close(self) -> None:
        """Stop the fork server (and the sandbox) and remove its directory."""
        if self.proc is not None and self.proc.poll() is None:
            self._collect_exit()
        if self.proc is not None:
            try:
                self.ctrl.close()
            except OSError:
                pass
            # it holds nothing to save: killed with its process group, not left to tear its
            # interpreter down (0.1 s); under bubblewrap the sandbox dies with it
            try:
                os.killpg(self.proc.pid, signal.SIGKILL)
            except OSError:
                self.proc.kill()
            self.proc.wait()
            self.proc = None
        if getattr(self, "log", None) is not None:
            self.log.close()
            self.log = None
        if getattr(self, "dir", None):
            shutil.rmtree(self.dir, ignore_errors=True)
            self.dir = None

    def __enter__(self) -> "AgentHost":
        self.start()
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()
