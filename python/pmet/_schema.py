"""The one schema across the boundary: what Rust returns, locally (``pmet._core``, through
pythonize) or from the server (JSON), arrives as the plain Python form of its serde type — dicts
in field order, lists, numbers, strings, None. This module is the one place that turns that
form into what the Python API promises, whatever the fields:

- a pose ``{"x", "y", "theta"}`` becomes a float64 array ``[x, y, θ]``;
- a non-empty list of ``[x, y]`` pairs of floats becomes a float64 ``(n, 2)`` array;
- a tuple (pythonize's form of a Rust array or tuple) becomes a list, as in JSON;

so a field added to a Rust result type arrives with no edit here or in ``pmet._core``.
:func:`build` makes a frozen dataclass of the Python API from such a dict by its fields.
"""

from __future__ import annotations

import dataclasses
import typing
from typing import Any, Dict, Type, TypeVar

import numpy as np

TRIAL_STRIDE = 10_007
"""The evaluation protocol's trial seeds: trial t of harness seed s is seeded ``s · TRIAL_STRIDE
+ t``, so that two harness seeds' trial seeds never meet in runs of at most 10 007 trials."""

__all__ = ["arrays", "build"]

_POSE_KEYS = frozenset(("x", "y", "theta"))

T = TypeVar("T")


def _is_pair(r: Any) -> bool:
    return (type(r) is list or type(r) is tuple) and len(r) == 2 and type(r[0]) is float and type(r[1]) is float


def arrays(v: Any) -> Any:
    """``v`` (the plain form of a serde value) with poses and point lists as numpy arrays."""
    t = type(v)
    if t is dict:
        if len(v) == 3 and _POSE_KEYS.issuperset(v):
            return np.array([v["x"], v["y"], v["theta"]], dtype=np.float64)
        return {k: arrays(x) for k, x in v.items()}
    if t is list or t is tuple:
        if v and all(_is_pair(r) for r in v):
            return np.array(v, dtype=np.float64)
        return [arrays(x) for x in v]
    return v


_HINTS: Dict[type, Dict[str, Any]] = {}


def _coerce(hint: Any, v: Any) -> Any:
    if v is None:
        return None
    if typing.get_origin(hint) is typing.Union:  # Optional[X]
        hint = next(a for a in typing.get_args(hint) if a is not type(None))
    if hint is np.ndarray:
        a = np.asarray(v, dtype=np.float64)
        return a.reshape(0, 2) if a.size == 0 else a  # an empty point list
    if dataclasses.is_dataclass(hint):
        return build(hint, v)
    if typing.get_origin(hint) is dict and typing.get_args(hint)[1:] == (np.ndarray,):
        return {k: np.asarray(x) for k, x in v.items()}
    return v


def build(cls: Type[T], d: Dict[str, Any]) -> T:
    """The dataclass ``cls`` from the dict ``d`` (after :func:`arrays`): each field from the key
    of its name, ``np.ndarray`` fields as float64 arrays, dataclass fields built in turn, and
    ``Dict[str, np.ndarray]`` fields with each value an array. Keys the class does not declare
    are left out, so a new Rust field appears in Python where its class declares it."""
    hints = _HINTS.get(cls)
    if hints is None:
        hints = _HINTS[cls] = typing.get_type_hints(cls)
    kw = {f.name: _coerce(hints[f.name], d[f.name]) for f in dataclasses.fields(cls) if f.name in d}
    return cls(**kw)
