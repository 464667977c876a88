"""Shape acquisition and localization from the proximity cloud (paper section II), as numpy.

The cloud is what the proximity sensor saw while the finger traced the object at about 10 mm,
in trace order, in the table frame (from the encoder-estimated sensor pose, so it carries the
kinematic error too). The model is a closed first-degree spline in the model frame M (origin at
the centroid of the control points, axes parallel to the table at acquisition), fitted by
Levenberg–Marquardt on the paper's eqs. 1–3; localization is LM on eq. 4.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from pmet import _core
from pmet._schema import arrays, build

__all__ = ["ShapeModel", "Trace", "Acquisition", "PoseEstimate", "Localization", "fit_shape", "localize"]


@dataclass(frozen=True)
class ShapeModel:
    """The fitted object model (model frame M)."""

    control_points: np.ndarray
    """(n, 2) control points, counter-clockwise, m."""
    push_points: np.ndarray
    """(k, 2) push points, about 3 mm apart along the spline, m."""
    push_normals: np.ndarray
    """(k, 2) inward unit normals at the push points."""
    acquisition_pose: np.ndarray
    """Where M was in the table at acquisition (x, y, 0)."""
    residual_rms: float
    """RMS distance of the acquisition cloud to the spline, m."""
    evaluations: int


@dataclass(frozen=True)
class Trace:
    """One contour trace."""

    cloud: np.ndarray
    """(m, 2) cloud points in trace order, table frame, m."""
    sensor: np.ndarray
    """(m, 2) where the sensor was for each point (encoder estimate), m."""
    readings: int
    dropouts: int
    path_length: float
    robot_time: float


@dataclass(frozen=True)
class Acquisition:
    trace: Trace
    model: ShapeModel
    scan_time: float
    """Robot time of the side-to-side scan that found the object, s."""


@dataclass(frozen=True)
class PoseEstimate:
    pose: np.ndarray
    """Estimated pose (x, y, theta) of M in the table frame."""
    residual_rms: float
    """RMS distance of the cloud to the placed model, m."""
    evaluations: int


@dataclass(frozen=True)
class Localization:
    trace: Trace
    estimate: PoseEstimate


def fit_shape(cloud: Sequence[Sequence[float]], **config: Any) -> ShapeModel:
    """Fit a shape model to a cloud in trace order (table frame). ``config`` overrides fields of
    the perception settings (``control_spacing``, ``curvature_weight``, ``push_point_spacing``, ...).
    An empty, collinear or non-finite cloud raises :class:`pmet.errors.InvalidArgumentError`."""
    pts = np.asarray(cloud, dtype=float).reshape(-1, 2).tolist()
    return build(ShapeModel, arrays(_core.fit_shape(pts, config)))


def localize(
    control_points: Sequence[Sequence[float]], cloud: Sequence[Sequence[float]], init: Sequence[float], **config: Any
) -> PoseEstimate:
    """The pose of the model frame that best explains ``cloud`` (eq. 4), from ``init``. A fit that
    does not converge or explains the cloud badly raises :class:`pmet.errors.PerceptionError`."""
    cp = np.asarray(control_points, dtype=float).reshape(-1, 2).tolist()
    pts = np.asarray(cloud, dtype=float).reshape(-1, 2).tolist()
    x, y, t = (float(v) for v in init)
    return build(PoseEstimate, arrays(_core.localize(cp, pts, (x, y, t), config)))
