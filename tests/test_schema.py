"""The one schema across the boundary: the plain serde form of Rust results becomes the
Python API's arrays in one generic place (pmet._schema), locally and from the server alike."""

from dataclasses import dataclass
from typing import Dict, Optional

import numpy as np
import pmet
from pmet import _core
from pmet._schema import arrays, build
from pmet.envs.push import info_from_core


def test_arrays_converts_poses_and_point_lists_and_passes_the_rest():
    d = arrays(
        {
            "pose": {"x": 1.0, "y": 2.0, "theta": 0.5},
            "pts": [(0.0, 1.0), [2.0, 3.0]],
            "pair": (0.25, 0.5),
            "terms": [("push", -1.0)],
            "empty": [],
            "n": 3,
            "s": "ok",
            "none": None,
            "new_field": {"nested": {"x": 0.0, "y": 0.0, "theta": 1.0}},
        }
    )
    assert d["pose"].dtype == np.float64 and d["pose"].tolist() == [1.0, 2.0, 0.5]
    assert d["pts"].shape == (2, 2) and d["pts"].dtype == np.float64
    assert d["pair"] == [0.25, 0.5] and d["terms"] == [["push", -1.0]] and d["empty"] == []
    assert (d["n"], d["s"], d["none"]) == (3, "ok", None)
    assert d["new_field"]["nested"].tolist() == [0.0, 0.0, 1.0]
    assert list(d) == ["pose", "pts", "pair", "terms", "empty", "n", "s", "none", "new_field"]


@dataclass(frozen=True)
class _Inner:
    a: np.ndarray


@dataclass(frozen=True)
class _Outer:
    inner: _Inner
    cloud: np.ndarray
    count: int
    per_tick: Optional[Dict[str, np.ndarray]] = None


def test_build_makes_dataclasses_by_their_fields_and_ignores_undeclared_keys():
    o = build(
        _Outer,
        arrays({"inner": {"a": [1.0, 2.0]}, "cloud": [], "count": 2, "per_tick": {"t": [0.0]}, "not_declared": 1}),
    )
    assert o.inner.a.tolist() == [1.0, 2.0] and o.cloud.shape == (0, 2) and o.count == 2
    assert isinstance(o.per_tick["t"], np.ndarray)


def test_the_core_info_is_the_plain_form_of_task_info_and_the_env_finishes_it():
    task = _core.Task("peanut", {"reward_mode": "dense"})
    _, raw = task.reset(0)
    assert isinstance(raw["true_pose"], dict) and list(raw["true_pose"]) == ["x", "y", "theta"]
    info = info_from_core(raw)
    assert isinstance(info["true_pose"], np.ndarray) and info["model"].control_points.shape[1] == 2
    assert info["true_pose"].tolist() == [raw["true_pose"][k] for k in ("x", "y", "theta")]
    assert pmet.Sim("disc").push((0.0, -0.2), (0.0, 1.0), 0.005).pose_after.shape == (3,)
