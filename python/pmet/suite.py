"""The table suite: generated objects and support-friction tables in fixed, versioned splits
(docs/suite.md). The generator is in Rust (``pmet_env::suite``); this module names its tables.

- ``"suite:SPLIT/INDEX"`` is one table, a scenario like any other (``pmet.load_scenario``,
  ``pmet scenario suite:test/3``);
- ``"suite:SPLIT"`` is a whole split: an env given it draws a table at every trial, and an
  evaluation on it runs one trial on each of tables 0…N−1.

A table is ground truth: the evaluation harness reads it (its family, to report per family);
an agent gets the split's name only.
"""

from __future__ import annotations

import functools
from typing import Any, Dict, Optional, Tuple

from pmet import _core
from pmet.errors import InvalidArgumentError

INFO: Dict[str, Any] = dict(_core.suite_info())
"""The generator's constants: ``version`` (:data:`VERSION`), ``splits``, ``max_index``, the
shape bounds (``min_moment_spread``, ``concavity_train_max``, ``concavity_novel_min``),
``max_draws`` and the discrete action's ``point_bins`` on a split."""

VERSION: int = int(INFO["version"])
"""The suite version: any change to the generator's output bumps it, and results of different
versions are never compared."""

SPLITS: Tuple[str, ...] = tuple(INFO["splits"])
"""The splits: ``train``, ``validation``, ``test``, ``test-novel``."""


def parse(name: Any) -> Optional[Tuple[str, Optional[int]]]:
    """``(split, index)`` of ``"suite:SPLIT/INDEX"``, ``(split, None)`` of ``"suite:SPLIT"``, None
    for anything else; a bad split or index raises :class:`InvalidArgumentError`."""
    if not isinstance(name, str) or not name.startswith("suite:"):
        return None
    split, slash, index = name[len("suite:") :].partition("/")
    if split not in SPLITS:
        raise InvalidArgumentError(f"invalid argument `scenario` = {name!r}: the split must be one of {SPLITS}")
    if not slash:
        return split, None
    if not (index.isdigit() and int(index) <= INFO["max_index"]):
        raise InvalidArgumentError(
            f"invalid argument `scenario` = {name!r}: the table index must be an integer in 0..={INFO['max_index']}"
        )
    return split, int(index)


def split_of(name: Any) -> Optional[str]:
    """The split of a whole-split name ``"suite:SPLIT"``, else None (a table or a scenario)."""
    p = parse(name)
    return p[0] if p is not None and p[1] is None else None


def table(split: str, index: int) -> Dict[str, Any]:
    """Table ``index`` of ``split``: ``name``, ``split``, ``index``, ``family``, ``scenario`` (a
    dict, as :func:`pmet.load_scenario` gives), ``measures`` (``concavity``,
    ``moment_spread``, ``area``, ``size``) and ``redraws`` (why earlier draws were redrawn)."""
    return dict(_core.suite_table(split, int(index)))


@functools.lru_cache(maxsize=4096)
def family(split: str, index: int) -> str:
    """The family of table ``index`` of ``split``, the table generated once per process: the
    harness names each trial's family, and generating a table runs its acquisition."""
    return str(table(split, index)["family"])


def table_name(split: str, index: int) -> str:
    """``"suite:SPLIT/INDEX"``."""
    return f"suite:{split}/{int(index)}"
