"""Where a result comes from: the agent's artifact, the command, the versions.

:func:`artifact` hashes what an agent string names, without importing it: a user's
``file.py:factory`` or ``module:factory`` (its module's source file, or every file of its
package), a ``NAME:PATH`` agent's path (a file, or every file of a model directory), and a
built-in agent is pmet's own code (its version says which). The hash is SHA-256 over the
files' relative paths and bytes, in sorted order, so the same artifact hashes the same on any
machine.
"""

from __future__ import annotations

import hashlib
import importlib.metadata
import importlib.util
import os
import platform
import sys
from typing import Any, Dict, List, Optional, Sequence

from pmet import _core

MAX_ARTIFACT_BYTES = 1 << 30
"""Most bytes :func:`artifact` reads (1 GiB): a model directory larger than that is refused."""

KEY_PACKAGES = ("numpy", "gymnasium", "stable-baselines3", "sb3-contrib", "torch", "ray")
"""The dependencies whose resolved versions a results file records (those installed)."""


def _files(path: str) -> List[str]:
    if os.path.isfile(path):
        return [path]
    out = []
    for root, dirs, names in os.walk(path):
        dirs[:] = sorted(d for d in dirs if d != "__pycache__" and not d.startswith("."))
        out += [os.path.join(root, n) for n in sorted(names) if not n.endswith(".pyc")]
    return out


def hash_files(path: str) -> Dict[str, Any]:
    """SHA-256 of the file at ``path``, or of a directory's files (relative paths and bytes,
    sorted; ``__pycache__``, dot-directories and ``.pyc`` left out), and their count and size."""
    root = path if os.path.isdir(path) else os.path.dirname(path)
    h, n, size = hashlib.sha256(), 0, 0
    for f in _files(path):
        rel = os.path.relpath(f, root).replace(os.sep, "/")
        with open(f, "rb") as fh:
            data = fh.read(MAX_ARTIFACT_BYTES + 1 - size)
        size += len(data)
        if size > MAX_ARTIFACT_BYTES:
            raise ValueError(f"{path} holds more than {MAX_ARTIFACT_BYTES} bytes")
        h.update(rel.encode() + b"\0" + len(data).to_bytes(8, "little") + data)
        n += 1
    return {"sha256": h.hexdigest(), "files": n, "bytes": size}


def _module_path(where: str, cwd: str) -> Optional[str]:
    """The source file (a module) or directory (a package) of ``module`` as the agent's
    process would import it (from ``cwd`` first), found without importing it."""
    top = where.partition(".")[0]
    cand = os.path.join(cwd, *where.split("."))
    if os.path.isdir(os.path.join(cwd, top)):
        return os.path.join(cwd, top)
    if os.path.isfile(cand + ".py"):
        return cand + ".py"
    try:
        spec = importlib.util.find_spec(top)
    except (ImportError, ValueError):
        return None
    if spec is None or not spec.origin or spec.origin in ("built-in", "frozen"):
        return None
    return os.path.dirname(spec.origin) if spec.submodule_search_locations else spec.origin


def artifact(text: str, cwd: Optional[str] = None) -> Dict[str, Any]:
    """What the agent string ``text`` names, hashed: ``{"kind", "path", "sha256", "files",
    "bytes"}`` (``kind`` ``builtin``, ``path`` or ``module``); a built-in agent has no files
    (pmet's version names its code)."""
    from pmet.agents.registry import parse_agent

    cwd = os.path.abspath(cwd or os.getcwd())
    ref = parse_agent(text)
    if ref.spec is not None and not ref.spec.takes_path and ref.spec.kind == "builtin":
        return {"kind": "builtin", "path": None, "sha256": None, "files": 0, "bytes": 0}
    if ref.spec is not None:
        path = ref.path
        kind = "path"
    else:
        where = text.rpartition(":")[0]
        if where.endswith(".py") or "/" in where or os.sep in where:
            path, kind = os.path.join(cwd, where), "path"
        else:
            path, kind = _module_path(where, cwd), "module"
    if path is None or not os.path.exists(path):
        return {"kind": kind, "path": path, "sha256": None, "files": 0, "bytes": 0}
    return {"kind": kind, "path": os.path.abspath(path), **hash_files(path)}


def versions() -> Dict[str, str]:
    """The resolved versions of pmet, Python and :data:`KEY_PACKAGES` (those installed)."""
    out = {"pmet": _core.__version__, "python": platform.python_version()}
    for name in KEY_PACKAGES:
        try:
            out[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            pass
    return out


_CLI_ARGV: Optional[List[str]] = None
"""The arguments ``pmet`` 's command line ran with (set by :func:`pmet.cli.main`), or None."""


def set_cli_argv(argv: Sequence[str]) -> None:
    """Record the arguments of the ``pmet`` command this process runs, for :func:`command`."""
    global _CLI_ARGV
    _CLI_ARGV = [str(a) for a in argv]


def command() -> List[str]:
    """The command line of this process: ``pmet ARGS`` when it runs the CLI (whatever started
    the interpreter), else the Python program's ``sys.argv``."""
    if _CLI_ARGV is not None:
        return ["pmet", *_CLI_ARGV]
    argv = list(sys.argv)
    if argv and os.path.basename(argv[0]) in ("pmet", "__main__.py"):
        argv[0] = "pmet"
    return argv
