"""The agent's side of a sealed evaluation: the process in which a submitted agent runs.

:class:`pmet.evaluation.sealed.AgentHost` starts this module as a fork server in an isolated
interpreter, ``python -I`` (no ``PYTHON*`` variable, no user site, no current directory on the
path; the harness's pmet package root put first), with a clean environment, a working directory of its own and three descriptors:
fd 0 a Unix socket to the harness (the control channel), fds 1 and 2 the harness's log of the
agent's output. Under ``--sandbox`` bubblewrap starts it with no network, a read-only
filesystem and a private ``/tmp``.

**The template.** It checks the agent and replies what it declares (``privileged``,
``trained_trial_seeds``), then forks one child per trial. It runs none of the agent's code: a
built-in agent (pmet's own code, reading data only) is loaded in it once, and every other agent
(a user's module, an ``sb3:`` model) is loaded by each trial's child after the fork (its
declarations come from a throwaway child), the libraries it imports loaded ahead here
(:data:`LIBRARIES`, and the installed packages its module imports). So nothing the agent does
at import, or in a trial, reaches the next trial: after each one the template kills whatever the
child left running (it is their subreaper) and removes its files; in the sandbox it kills every
other process of the namespace and empties the private ``/tmp``, ``/dev/shm`` and ``/run``. It
holds no harness state: it was started fresh, not forked from the harness.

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


def _error(what: str, e: BaseException, call: str = "", kind: str = "raised") -> Dict[str, Any]:
    """The reply for an exception of the agent's: its kind (``raised``, ``bad_reply``,
    ``load_failed``), the call it was in, its type, message and last frames (which the harness
    prints to its stderr, never into a results file)."""
    tb = traceback.format_exception(type(e), e, e.__traceback__)
    return {
        "error": f"{what}: {type(e).__name__}: {e}",
        "kind": kind,
        "call": call,
        "traceback": "".join(tb)[-4000:],
    }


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
        send_json(sock, _error("the agent factory raised", e, "factory"))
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
                reply = _error(f"the agent's {name} raised", e, name)
                break
            if name == "act":
                try:
                    reply = {"ok": True, "action": _plain(result)}
                except Exception as e:
                    reply = _error("the agent's act returned no array", e, "act", "bad_reply")
                    break
        send_json(sock, reply)


def _child(fd: int, ctrl: socket.socket, agent: Any, base: str, msg: Dict[str, Any]) -> None:
    """The forked child of one trial: a session of its own, a fresh working directory, only
    its trial socket; an agent the fork server did not load (``agent`` None) is loaded here."""
    ctrl.close()
    os.setsid()
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    work = tempfile.mkdtemp(prefix="trial-", dir=base)
    os.environ["HOME"] = os.environ["TMPDIR"] = work
    tempfile.tempdir = work
    sock = socket.socket(fileno=fd)
    try:
        if agent is None:
            try:
                agent = _load(msg)
            except Exception as e:
                recv_pickle(sock)  # the context, answered with the load error
                send_json(sock, _error("loading the agent failed", e, "factory", "load_failed"))
                return
        os.chdir(work)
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
    if os.WIFSIGNALED(status):
        return {"exit": None, "signal": os.WTERMSIG(status)}
    return {"exit": os.WEXITSTATUS(status), "signal": None}


TRUSTED_LOADERS = ("map_prior", "map_prior_lookahead", "map_config")
"""Registered agents that take a path but whose loaders read data only (JSON): like the
built-in agents they are pmet's own code, loaded once in the fork server. Every other agent (a
user's module or file, an ``sb3:`` model, whose zip holds pickles) is agent code, which the fork
server never runs: each trial's child loads it afresh after the fork, so nothing it does at
import (a shared memory map, an at-fork hook, a thread) reaches the next trial."""

LIBRARIES = {"sb3": ("torch", "stable_baselines3", "sb3_contrib", "pmet.learn.models")}
"""Libraries the fork server imports ahead for a registered agent kind, so that a trial's child
does not pay for them: installed code, not the agent's."""


def _paths(msg: Dict[str, Any]) -> None:
    """Put the harness's import path (a PYTHONPATH, say) and working directory before ours."""
    for p in reversed([msg["cwd"], *msg.get("path", ())]):
        if p not in sys.path:
            sys.path.insert(0, p)


def _load(msg: Dict[str, Any]) -> Any:
    """Load the agent named by the harness: its module imported from the harness's working
    directory, as the in-process path imports it; returns the resolved agent."""
    from pmet.agents.registry import resolve_agent

    here = os.getcwd()
    os.chdir(msg["cwd"])
    try:
        return resolve_agent(msg["agent"])
    finally:
        os.chdir(here)


def _trusted(ref: Any) -> bool:
    """Whether the agent is pmet's own code reading data only (the fork server may load it)."""
    return ref.spec is not None and (ref.spec.kind == "builtin" or ref.spec.name in TRUSTED_LOADERS)


def _agent_source(ref: Any, cwd: str) -> Optional[str]:
    """The source file of a user's agent module (``file.py:factory`` or ``module:factory``),
    found without importing it, or None."""
    import importlib.util

    where = ref.text.rpartition(":")[0]
    if where.endswith(".py") or "/" in where:
        path = os.path.join(cwd, where)
        return path if os.path.isfile(path) else None
    try:
        spec = importlib.util.find_spec(where.partition(".")[0])
    except (ImportError, ValueError):
        return None
    return spec.origin if spec is not None and spec.origin and spec.origin.endswith(".py") else None


def _preimport(ref: Any, msg: Dict[str, Any]) -> None:
    """Import ahead, in the fork server, the libraries an untrusted agent needs (its kind's,
    and the top-level packages its module imports that are installed outside the agent's own
    directories), never the agent's own code."""
    import ast
    import importlib
    import importlib.util

    names = list(LIBRARIES.get(ref.spec.name, ())) if ref.spec is not None else []
    source = _agent_source(ref, msg["cwd"]) if ref.spec is None else None
    own = [os.path.abspath(msg["cwd"])] + ([os.path.dirname(os.path.abspath(source))] if source else [])
    if source:
        try:
            tree = ast.parse(open(source).read())
        except (OSError, SyntaxError, ValueError):
            tree = None
        for node in ast.walk(tree) if tree is not None else ():
            if isinstance(node, ast.Import):
                names += [a.name.partition(".")[0] for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names.append(node.module.partition(".")[0])
    for name in dict.fromkeys(names):
        try:
            spec = importlib.util.find_spec(name.partition(".")[0])
        except (ImportError, ValueError):
            continue
        origin = os.path.abspath(spec.origin) if spec is not None and spec.origin else ""
        if spec is None or any(origin.startswith(d + os.sep) for d in own):
            continue  # not installed, or the agent's own
        try:
            importlib.import_module(name)
        except Exception:  # noqa: BLE001 - the trial's child will say what fails
            pass


def _declarations(agent: Any) -> Dict[str, Any]:
    return {
        "ok": True,
        "privileged": bool(agent.privileged),
        "trained_trial_seeds": sorted(int(s) for s in agent.trained_trial_seeds),
        "action_components": agent.action_components,
    }


def _probe(msg: Dict[str, Any], base: str, sandbox: bool) -> Dict[str, Any]:
    """Load an untrusted agent in a throwaway child (its own session and directory) and return
    what it declares, or its load error: the fork server itself never runs the agent's code."""
    mine, theirs = socket.socketpair(socket.AF_UNIX, socket.SOCK_STREAM)
    pid = os.fork()
    if pid == 0:
        mine.close()
        os.setsid()
        os.chdir(tempfile.mkdtemp(prefix="probe-", dir=base))
        try:
            send_json(theirs, _declarations(_load(msg)))
        except Exception as e:
            send_json(theirs, _error("loading the agent failed", e, kind="load_failed") | {"message": str(e)})
        finally:
            sys.stdout.flush()
            sys.stderr.flush()
            os._exit(0)
    theirs.close()
    head = _recv_exact(mine, 4)
    body = _recv_exact(mine, min(struct.unpack("!I", head)[0], 1 << 20)) if head else None
    mine.close()
    os.waitpid(pid, 0)
    _clean_up(base, sandbox, pid)
    try:
        doc = json.loads(body) if body else None
    except Exception:  # noqa: BLE001 - anything the agent made of it
        doc = None
    if not isinstance(doc, dict):
        return {"error": "loading the agent failed: its process sent no answer", "message": ""}
    if "error" in doc:
        return {k: str(doc.get(k, ""))[:4000] for k in ("error", "message", "traceback")}
    from pmet.agents.registry import check_action_components

    try:
        return {
            "ok": True,
            "privileged": bool(doc["privileged"]),
            "trained_trial_seeds": sorted(int(s) for s in doc["trained_trial_seeds"]),
            "action_components": check_action_components(doc.get("action_components")),
        }
    except (KeyError, TypeError, ValueError):
        return {"error": "loading the agent failed: its declarations are not readable", "message": ""}


def _clean_up(base: str, sandbox: bool, pid: int) -> None:
    """After a trial's (or the probe's) child exited: kill what it left running, remove its
    files. In the sandbox (its own PID namespace and temporary file systems) every process but
    this one and the namespace's init is killed, and /tmp, /dev/shm and /run are emptied."""
    try:
        os.killpg(pid, signal.SIGKILL)
    except OSError:
        pass
    if sandbox:
        me = os.getpid()
        for p in filter(str.isdigit, os.listdir("/proc")):
            if int(p) not in (1, me):
                try:
                    os.kill(int(p), signal.SIGKILL)
                except OSError:
                    pass
        _reap()
        for root in ("/tmp", "/dev/shm", "/run"):
            for name in os.listdir(root):
                path = os.path.join(root, name)
                if path != base and not base.startswith(path + os.sep):
                    shutil.rmtree(path, ignore_errors=True) if os.path.isdir(path) else _unlink(path)
    else:
        _kill_descendants()
    for d in os.listdir(base):  # the trial's working directory, and anything it left there
        shutil.rmtree(os.path.join(base, d), ignore_errors=True)


def _unlink(path: str) -> None:
    try:
        os.unlink(path)
    except OSError:
        pass


def main() -> int:
    """The fork server: check the agent (loading it here only if it is pmet's own), then one
    forked child per trial, which loads any other agent itself."""
    from pmet.agents.registry import parse_agent

    _prctl(PR_SET_CHILD_SUBREAPER, 1)
    _prctl(PR_SET_DUMPABLE, 0)
    ctrl = socket.socket(fileno=0)
    base = os.getcwd()
    msg = recv_pickle(ctrl)
    if msg is None:
        return 0
    SPIN[0] = float(msg.get("spin", 0.0))
    sandbox = bool(msg.get("sandbox", False))
    _paths(msg)
    try:
        os.chdir(msg["cwd"])  # the agent's string is the harness's: its paths are relative to its directory
        try:
            ref = parse_agent(msg["agent"])
        finally:
            os.chdir(base)
        agent = _load(msg) if _trusted(ref) else None
    except Exception as e:
        send_json(ctrl, _error("loading the agent failed", e, kind="load_failed") | {"message": str(e)})
        return 0
    if agent is None:
        _preimport(ref, msg)
        declared = _probe(msg, base, sandbox)
    else:
        declared = _declarations(agent)
    send_json(ctrl, declared)
    if "error" in declared:
        return 0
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
                _child(fds[0], ctrl, agent, base, msg)
            except BaseException:
                traceback.print_exc()
                code = 1
            finally:
                sys.stdout.flush()
                sys.stderr.flush()
                os._exit(code)
        os.close(fds[0])
        report = _wait_child(pid, ctrl)
        _clean_up(base, sandbox, pid)
        send_json(ctrl, report)


if __name__ == "__main__":
    sys.exit(main())
