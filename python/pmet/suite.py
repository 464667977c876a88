"""The table suite: generated objects and support-friction tables in fixed, versioned splits
(docs/suite.md). The generator is in Rust (``pmet_env::suite``); this module names its tables.

- ``"suite:SPLIT/INDEX"`` is one table, a scenario like any other (``pmet.load_scenario``,
  ``pmet scenario suite:test/3``);
- ``"suite:SPLIT"`` is a whole split: an env given it draws a table at every trial, and an
  evaluation on it runs one trial on each of tables 0…N−1.
- ``"suite@N:SPLIT"`` and ``"suite@N:SPLIT/INDEX"`` name version N's (:data:`VERSIONS`).
  ``suite:`` is version 1, as the suite was first published (every figure of the leaderboard
  is on it); ``suite@2:`` brings near-round objects back, for pushes off the normal.

A table is ground truth: the evaluation harness reads it (its family, to report per family);
an agent gets the split's name only.
"""

from __future__ import annotations

import functools
from typing import Any, Dict, Optional, Tuple

from pmet import _core
from pmet.errors import InvalidArgumentError

INFO: Dict[str, Any] = dict(_core.suite_info())
"""The generator's constants: ``version`` (the newest, :data:`LATEST`), ``versions`` (each
version's ``min_moment_spread``), ``splits``, ``max_index``, the shape bounds
(``min_moment_spread`` of version 1, ``concavity_train_max``, ``concavity_novel_min``),
``max_draws`` and the discrete action's ``point_bins`` on a split."""

LATEST: int = int(INFO["version"])
"""The newest suite version."""

VERSIONS: Tuple[int, ...] = tuple(sorted(int(v) for v in INFO["versions"]))
"""Every suite version (1, 2). Each stays reproducible byte for byte, and results of
different versions are never compared."""

VERSION: int = 1
"""The version that ``suite:`` names (version 1, as it was first published)."""

SPLITS: Tuple[str, ...] = tuple(INFO["splits"])
"""The splits: ``train``, ``validation``, ``test``, ``test-novel``."""


def _prefix(version: int) -> str:
    return "suite:" if version == 1 else f"suite@{int(version)}:"


def parse_versioned(name: Any) -> Optional[Tuple[int, str, Optional[int]]]:
    """``(version, split, index)`` of ``"suite[@N]:SPLIT/INDEX"``, ``(version, split, None)`` of
    ``"suite[@N]:SPLIT"``, None for anything else; a bad version, split or index raises
    :class:`InvalidArgumentError` naming the scenario."""
    if not isinstance(name, str):
        return None
    if name.startswith("suite:"):
        version, rest = 1, name[len("suite:") :]
    elif name.startswith("suite@") and ":" in name:
        v, _, rest = name[len("suite@") :].partition(":")
        if not (v.isdigit() and int(v) in VERSIONS):
            raise InvalidArgumentError(
                f"invalid argument `scenario` = {name!r}: the suite version (suite@N:SPLIT) must be one of {VERSIONS}"
            )
        version = int(v)
    else:
        return None
    split, slash, index = rest.partition("/")
    if split not in SPLITS:
        raise InvalidArgumentError(f"invalid argument `scenario` = {name!r}: the split must be one of {SPLITS}")
    if not slash:
        return version, split, None
    if not (index.isdigit() and int(index) <= INFO["max_index"]):
        raise InvalidArgumentError(
            f"invalid argument `scenario` = {name!r}: the table index must be an integer in 0..={INFO['max_index']}"
        )
    return version, split, int(index)


def parse(name: Any) -> Optional[Tuple[str, Optional[int]]]:
    """``(split, index)`` of a suite name (:func:`parse_versioned` without the version)."""
    p = parse_versioned(name)
    return None if p is None else (p[1], p[2])


def split_of(name: Any) -> Optional[str]:
    """The split of a whole-split name ``"suite[@N]:SPLIT"``, else None (a table or a scenario)."""
    p = parse_versioned(name)
    return p[1] if p is not None and p[2] is None else None


def version_of(name: Any) -> Optional[int]:
    """The suite version of a suite name (1 for ``suite:``), else None."""
    p = parse_versioned(name)
    return None if p is None else p[0]


def split_name(split: str, version: int = 1) -> str:
    """``"suite:SPLIT"`` (version 1) or ``"suite@N:SPLIT"``."""
    return f"{_prefix(version)}{split}"


def table(split: str, index: int, version: int = 1) -> Dict[str, Any]:
    """Table ``index`` of ``split`` of suite ``version``: ``name``, ``split``, ``index``,
    ``family``, ``scenario`` (a dict, as :func:`pmet.load_scenario` gives), ``measures``
    (``concavity``, ``moment_spread``, ``area``, ``size``) and ``redraws`` (why earlier draws
    were redrawn)."""
    return dict(_core.suite_table(split, int(index), int(version)))


@functools.lru_cache(maxsize=4096)
def family(split: str, index: int, version: int = 1) -> str:
    """The family of table ``index`` of ``split`` (suite ``version``), the table generated once
    per process: the harness names each trial's family, and generating a table runs its
    acquisition."""
    return str(table(split, index, version)["family"])


def table_name(split: str, index: int, version: int = 1) -> str:
    """``"suite:SPLIT/INDEX"`` (version 1) or ``"suite@N:SPLIT/INDEX"``."""
    return f"{_prefix(version)}{split}/{int(index)}"
