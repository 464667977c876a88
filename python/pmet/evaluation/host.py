"""The agent's side of a sealed evaluation: the process in which a submitted agent runs.

:class:`pmet.evaluation.sealed.AgentHost` starts this module as a fork server in an isolated
interpreter, ``python -I`` (no ``PYTHON*`` variable, no user site, no current directory on the
path; the harness's pmet package root put first), with a clean environment, a working directory of its own and three descriptors:
fd 0 a Unix socket to the harness (the control channel), fds 1 and 2 the harness's log of the
agent's output. Under ``--sandbox`` bubblewrap starts it with no network, a read-only
filesystem and a private ``/tmp``.

**The template.** It loads the agent once (imports its module, a model), replies what the agent
declares (``privileged``, ``trained_trial_seeds``), then forks one child per trial, from the
same loaded state, so that no state carries from one trial to the next. It holds no harness
state: it was started fresh, not forked from the harness.

**A trial's child** gets a socket of its own, passed over the control channel, and nothing else
of the template's (it closes the control channel). It receives the trial's
:class:`~pmet.agents.AgentContext`, then batches of policy calls (``reset_trial``, ``act``,
``observe``, with the infos an agent may read), runs them in order and replies with the last
call's result, or the first error. When the trial ends, or its socket closes, it exits; the
template kills whatever it left behind and reports its exit status.

**The wire.** Each message is a 4-byte big-endian length and a payload. What the harness sends
is a pickle (the agent process may unpickle it: it comes from the harness); what this process
sends back is JSON only, which the harness parses without running anything of the agent's.
"""

from __future__ import annotations

import ctypes
import json
import os
import pickle
import shutil
import signal
import socket
import struct
import sys
import tempfile
import time
import traceback
from typing import Any, Dict, Optional

PR_SET_CHILD_SUBREAPER = 36
"""prctl(2) option: orphaned descendants are reparented to this process, which then reaps them."""
PR_SET_DUMPABLE = 4
"""prctl(2) option: 0 keeps processes of the same user from attaching to or reading this one."""


def _prctl(option: int, value: int) -> None:
    try:
        ctypes.CDLL(None, use_errno=True).prctl(option, value, 0, 0, 0)
    except (OSError, AttributeError):  # pragma: no cover - not Linux
        pass


_BUFFERS: Dict[int, bytearray] = {}
"""Bytes read past the last message, per socket: a message usually arrives in one read."""


SPIN = [0.0]
"""Seconds a read polls before it blocks (the harness's ``Sealing.spin``): a blocked process's
CPU may halt, and waking it costs a virtual machine some 100 µs per push."""


def _recv_some(sock: socket.socket, n: int) -> bytes:
    """At least one byte (or b"" at end of stream), polling for :data:`SPIN` seconds first."""
    if SPIN[0] > 0:
        t0 = time.perf_counter()
        while time.perf_counter() - t0 < SPIN[0]:
            try:
                return sock.recv(n, socket.MSG_DONTWAIT)
            except BlockingIOError:
                continue
    return sock.recv(n)


def _recv_exact(sock: socket.socket, n: int) -> Optional[bytes]:
    buf = _BUFFERS.setdefault(sock.fileno(), bytearray())
    while len(buf) < n:
        chunk = _recv_some(sock, max(65536, n - len(buf)))
        if not chunk:
            return None
        buf += chunk
    out = bytes(buf[:n])
    del buf[:n]
    return out


def recv_pickle(sock: socket.socket) -> Any:
    """The next message from the harness (a pickle), or None at end of stream."""
    head = _recv_exact(sock, 4)
    if head is None:
        return None
    data = _recv_exact(sock, struct.unpack("!I", head)[0])
    return None if data is None else pickle.loads(data)


def send_json(sock: socket.socket, obj: Dict[str, Any]) -> None:
    """One JSON message to the harness."""
    data = json.dumps(obj).encode()
    sock.sendall(struct.pack("!I", len(data)) + data)


def _error(what: str, e: BaseException) -> Dict[str, Any]:
    """The reply for an exception of the agent's: its type, message and the last frames."""
    tb = traceback.format_exception(type(e), e, e.__traceback__)
    return {"error": f"{what}: {type(e).__name__}: {e}", "traceback": "".join(tb)[-4000:]}


def _plain(x: Any) -> Any:
    """An action (or a map array) as JSON numbers: floats as exact doubles, ints as ints."""
    import numpy as np

    a = np.asarray(x)
    kind = "int" if a.dtype.kind in "iub" else "float"
    values = a.astype(np.int64 if kind == "int" else np.float64).tolist()
    return {"dtype": kind, "values": values, "shape": list(a.shape), "numpy": a.dtype.name}


def _map_of(pol: Any) -> Optional[Dict[str, Any]]:
    """The policy's manipulation map as JSON arrays (for the harness's map plot and the priors'
    training), or None for a policy without one."""
    m = getattr(pol, "map", None)
    if m is None:
        return None
    out = {k: _plain(getattr(m, k)) for k in ("push_points", "normals", "q", "w")}
    cp = getattr(pol, "control_points", None)
    out["control_points"] = None if cp is None else _plain(cp)
    return out


def _run_trial(sock: socket.socket, agent: Any) -> None:
    """One trial's child: build the policy from the context, then answer batches of calls."""
    from pmet.agents.registry import make_agent

    if "torch" in sys.modules:  # inference on one thread, as the harness's own process would
        sys.modules["torch"].set_num_threads(1)
    ctx = recv_pickle(sock)
    if ctx is None:
        return
    try:
        pol = make_agent(agent, ctx)
    except Exception as e:
        send_json(sock, _error("the agent factory raised", e))
        return
    send_json(sock, {"ok": True})
    while True:
        batch = recv_pickle(sock)
        if batch is None:
            return
        reply: Dict[str, Any] = {"ok": True}
        for name, args, kwargs in batch:
            if name == "end":
                send_json(sock, {"ok": True, "map": _map_of(pol) if kwargs.get("want_map") else None})
                return
            try:
                result = getattr(pol, name)(*args, **kwargs)
            except Exception as e:
                reply = _error(f"the agent's {name} raised", e)
                break
            if name == "act":
                try:
                    reply = {"ok": True, "action": _plain(result)}
                except Exception as e:
                    reply = _error("the agent's act returned no array", e)
                    break
        send_json(sock, reply)


def _child(fd: int, ctrl: socket.socket, agent: Any, base: str) -> None:
    """The forked child of one trial: a session of its own, a fresh working directory, only
    its trial socket."""
    ctrl.close()
    os.setsid()
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    work = tempfile.mkdtemp(prefix="trial-", dir=base)
    os.chdir(work)
    os.environ["HOME"] = os.environ["TMPDIR"] = work
    tempfile.tempdir = work
    sock = socket.socket(fileno=fd)
    try:
        _run_trial(sock, agent)
    finally:
        sock.close()


def _reap() -> bool:
    """Reap the exited children; whether any child is still running."""
    while True:
        try:
            pid, _ = os.waitpid(-1, os.WNOHANG)
        except ChildProcessError:
            return False
        if pid == 0:
            return True


def _kill_descendants() -> None:
    """Kill and reap every process left over by a trial (a child's children, reparented here:
    this process is their subreaper). Scans /proc only if one is still running."""
    if not _reap():
        return
    me = str(os.getpid())
    for pid in os.listdir("/proc"):
        if not pid.isdigit():
            continue
        try:
            with open(f"/proc/{pid}/stat") as f:
                ppid = f.read().rsplit(")", 1)[1].split()[1]
        except (OSError, IndexError):
            continue
        if ppid == me:
            try:
                os.kill(int(pid), signal.SIGKILL)
            except OSError:
                pass
    _reap()


def _wait_child(pid: int, ctrl: socket.socket) -> Dict[str, Any]:
    """Wait for the trial's child to exit, or for the harness to ask for it to be killed (one
    byte ``K`` on the control channel: the agent timed out); returns its exit report."""
    import select

    pidfd = os.pidfd_open(pid)
    try:
        while True:
            ready, _, _ = select.select([pidfd, ctrl], [], [])
            if ctrl in ready:
                cmd = ctrl.recv(1)
                if cmd in (b"K", b""):
                    try:
                        os.killpg(pid, signal.SIGKILL)
                    except OSError:
                        os.kill(pid, signal.SIGKILL)
                if cmd == b"":
                    sys.exit(0)  # the harness is gone
            if pidfd in ready:
                break
    finally:
        os.close(pidfd)
    _, status = os.waitpid(pid, 0)
    try:
        os.killpg(pid, signal.SIGKILL)
    except OSError:
        pass
    _kill_descendants()
    if os.WIFSIGNALED(status):
        return {"exit": None, "signal": os.WTERMSIG(status)}
    return {"exit": os.WEXITSTATUS(status), "signal": None}


def _load(msg: Dict[str, Any]) -> Any:
    """Load the agent named by the harness: its module imported from the harness's working
    directory, as the in-process path imports it; returns the resolved agent."""
    from pmet.agents.registry import resolve_agent

    here = os.getcwd()
    os.chdir(msg["cwd"])
    for p in reversed([msg["cwd"], *msg.get("path", ())]):  # the harness's import path, then ours
        if p not in sys.path:
            sys.path.insert(0, p)
    try:
        return resolve_agent(msg["agent"])
    finally:
        os.chdir(here)


def main() -> int:
    """The fork server: load the agent, then one forked child per trial."""
    _prctl(PR_SET_CHILD_SUBREAPER, 1)
    _prctl(PR_SET_DUMPABLE, 0)
    ctrl = socket.socket(fileno=0)
    base = os.getcwd()
    msg = recv_pickle(ctrl)
    if msg is None:
        return 0
    SPIN[0] = float(msg.get("spin", 0.0))
    try:
        agent = _load(msg)
    except Exception as e:
        send_json(ctrl, _error("loading the agent failed", e) | {"message": str(e)})
        return 0
    send_json(
        ctrl,
        {
            "ok": True,
            "privileged": bool(agent.privileged),
            "trained_trial_seeds": sorted(int(s) for s in agent.trained_trial_seeds),
        },
    )
    while True:
        cmd, fds, _, _ = socket.recv_fds(ctrl, 1, 1)
        if not cmd:
            return 0
        if cmd != b"T" or len(fds) != 1:
            for fd in fds:
                os.close(fd)
            continue
        pid = os.fork()
        if pid == 0:
            code = 0
            try:
                _child(fds[0], ctrl, agent, base)
            except BaseException:
                traceback.print_exc()
                code = 1
            finally:
                sys.stdout.flush()
                sys.stderr.flush()
                os._exit(code)
        os.close(fds[0])
        report = _wait_child(pid, ctrl)
        for d in os.listdir(base):  # the trial's working directory, and anything it left there
            shutil.rmtree(os.path.join(base, d), ignore_errors=True)
        send_json(ctrl, report)


if __name__ == "__main__":
    sys.exit(main())
