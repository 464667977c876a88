"""``pmet.Sim``: the simulated PMET table, for physics checks and for studying the table itself.

All quantities are SI: metres, seconds, kilograms, radians. Poses are ``(x, y, theta)`` of the
object's body frame (origin at the centre of mass) in the table frame (x right, y away from the
robot, counter-clockwise angles positive).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Dict, Optional, Sequence, Tuple, Union

import numpy as np

from pmet import _core
from pmet._schema import arrays, build

if TYPE_CHECKING:  # perception imports this module: the names are for annotations only
    from pmet.perception import Acquisition, Localization

__all__ = ["Sim", "PushResult", "ForceSummary", "scenarios", "load_scenario", "NOT_EXECUTED"]

NOT_EXECUTED = tuple(_core.NOT_EXECUTED)
"""Push statuses of a push that moved nothing (``pmet_env::sim::PushStatus::moved_nothing``):
its line-up or end out of reach, its line-up inside the object, or nothing met."""

Vec2 = Tuple[float, float]


def scenarios() -> list:
    """The shipped scenarios.

    Returns:
        Their names, for :func:`load_scenario` and ``scenario=``.
    """
    return list(_core.shipped_scenarios())


def load_scenario(scenario: Union[str, Dict[str, Any]]) -> Dict[str, Any]:
    """Load and validate a scenario.

    Args:
        scenario: a shipped scenario's name, a JSON file's path, or a scenario dict.

    Returns:
        The scenario as a dict with every default written out (the JSON data model: dicts in the
        file's field order, lists, numbers, strings).

    Raises:
        ScenarioError: a bad field, naming it (:class:`pmet.errors.ScenarioError`).
    """
    return _core.load_scenario(scenario if isinstance(scenario, dict) else str(scenario))


@dataclass(frozen=True)
class ForceSummary:
    """A force signal over the pushing phase, resolved along the push direction."""

    peak: float
    """Largest component along the push, N."""
    mean: float
    """Mean component along the push, N."""
    mean_lateral: float
    """Mean magnitude across the push, N."""
    impulse: float
    """Impulse along the push, N·s."""


@dataclass(frozen=True)
class PushResult:
    """What one push did. ``status`` is ``"ok"``, ``"no_contact"``, ``"lineup_blocked"``,
    ``"out_of_workspace"`` or ``"stalled"``; ``detail`` says why when it is not ``"ok"``."""

    status: str
    detail: str
    direction: np.ndarray
    commanded_length: float
    measured_length: float
    max_travel: float
    object_travel: float
    start_point: np.ndarray
    contact_found: bool
    pose_before: np.ndarray
    pose_after: np.ndarray
    delta_table: np.ndarray
    """Pose change (dx, dy, dtheta) in the table frame."""
    delta_body: np.ndarray
    """Pose change in the body frame at the start of the push."""
    force_est: ForceSummary
    """From the motor torques (what the robot measures)."""
    contact_force: ForceSummary
    """From the contact solver (its normal impulses; finger friction is not included)."""
    robot_time: float
    simulated_time: float
    ticks: int
    physics_steps: int
    substeps: int
    saturated: bool
    object_in_workspace: bool
    trace: Optional[Dict[str, np.ndarray]] = field(default=None, repr=False)
    """Per-tick arrays (t, phase, tip, tip_enc, object, force_est, contact_force, friction_force, accel,
    contact, stuck) when the push was asked with ``trace=True``."""

    @property
    def ok(self) -> bool:
        """Whether ``status`` is ``"ok"``."""
        return self.status == "ok"

    @classmethod
    def _from(cls, d: Dict[str, Any]) -> "PushResult":
        return build(cls, arrays(d))


class Sim:
    """The PMET table of one scenario: the object on its support cells, the 2-link finger and
    its sensors, and the paper's push primitive.

    Args:
        scenario: a shipped scenario name (see :func:`scenarios`), a path to a JSON file, or a
            scenario dict (validated; unknown fields are errors naming the field).
        seed: fixes the surface imperfection, the per-push variation and the sensor noise. The
            same scenario and seed give bit-identical results in any process.

    Raises:
        ScenarioError: a bad scenario field, naming it.

    Example::

        sim = pmet.Sim("peanut", seed=0)
        point, normal = sim.surface_point(0.1)
        r = sim.push(point, normal, 0.01)
        r.delta_table, r.robot_time
    """

    def __init__(self, scenario: Union[str, Dict[str, Any]] = "peanut", seed: int = 0):
        self._sim = _core.Sim(scenario if isinstance(scenario, dict) else str(scenario), seed)
        self.seed = seed
        self._model = arrays(self._sim.model())

    @property
    def scenario(self) -> Dict[str, Any]:
        """The scenario in force, every default written out."""
        return self._sim.scenario()

    @property
    def object_pose(self) -> np.ndarray:
        """True pose (x, y, theta) of the object's body frame; theta is continuous (unwrapped)."""
        return np.array(self._sim.object_pose())

    def set_object_pose(self, pose: Sequence[float]) -> None:
        """Place the object at rest.

        Args:
            pose: (x, y, theta) of the body frame, table frame (m, rad).
        """
        x, y, theta = (float(v) for v in pose)
        self._sim.set_object_pose(x, y, theta)

    @property
    def finger_position(self) -> np.ndarray:
        """The fingertip's position (x, y), table frame, m."""
        return np.array(self._sim.finger_position())

    @property
    def robot_time(self) -> float:
        """Robot time used so far, s (transit and approach included)."""
        return self._sim.robot_time()

    @property
    def pushes(self) -> int:
        """The pushes executed so far."""
        return self._sim.pushes()

    def push(
        self, point: Sequence[float], direction: Sequence[float], length: float, trace: bool = False
    ) -> PushResult:
        """Execute one push by the paper's procedure: line up 20 mm out, approach until the
        accelerometer and the proximity sensor report contact, record the start, push the
        length, retract at once.

        Args:
            point: a point of the push line, table frame (m).
            direction: the push direction, table frame.
            length: the commanded length, m (encoder travel after contact).
            trace: also record the per-tick arrays (:attr:`PushResult.trace`).

        Returns:
            What the push did: a :class:`PushResult` (its ``status`` says whether it ran).
        """
        p = (float(point[0]), float(point[1]))
        d = (float(direction[0]), float(direction[1]))
        return PushResult._from(self._sim.push(p, d, float(length), bool(trace)))

    def surface_point(self, u: float) -> Tuple[np.ndarray, np.ndarray]:
        """A point of the true outline.

        Args:
            u: arc-length fraction along the outline, in [0, 1).

        Returns:
            point: the point, table frame (m).
            normal: the inward unit normal there, table frame.
        """
        p, n = self._sim.surface_point(float(u))
        return np.array(p), np.array(n)

    def idle(self, duration: float) -> None:
        """Let time pass with the finger parked (the object should not creep).

        Args:
            duration: s.
        """
        self._sim.idle(float(duration))

    def outline(self) -> np.ndarray:
        """The true outline at the current pose.

        Returns:
            (N, 2) points, table frame (m).
        """
        return np.array(self._sim.outline_world())

    @property
    def body_outline(self) -> np.ndarray:
        """The outline in the body frame (origin at the centre of mass), (N, 2), 1 mm spacing."""
        return np.array(self._model["outline"])

    @property
    def mass(self) -> float:
        """The object's mass, kg."""
        return self._model["mass"]

    @property
    def inertia(self) -> float:
        """Moment of inertia about the centre of mass, kg·m²."""
        return self._model["inertia"]

    @property
    def tip_radius(self) -> float:
        """The fingertip's radius, m."""
        return self._model["tip_radius"]

    def acquire(self) -> "Acquisition":
        """Find the object by a side-to-side scan, trace it with the proximity sensor and fit its
        shape (paper section II-A). Fixes the model frame M used by :attr:`true_model_pose`.

        Returns:
            The :class:`pmet.perception.Acquisition`: the contour trace, the fitted shape model
            and the scan's robot time.

        Raises:
            PerceptionError: the scan found no object, the trace lost it, or the fit failed.
        """
        from pmet.perception import Acquisition

        return build(Acquisition, arrays(self._sim.acquire()))

    def localize(self, model: Any, estimate: Sequence[float]) -> "Localization":
        """Retrace the contour near an estimate and fit the pose of M (eq. 4).

        Args:
            model: a :class:`pmet.perception.ShapeModel` or an (n, 2) array of control points (M).
            estimate: the estimated pose (x, y, θ) of M, table frame.

        Returns:
            The :class:`pmet.perception.Localization`: the retrace and the pose estimate.

        Raises:
            PerceptionError: the trace lost the object or the fit failed.
        """
        from pmet.perception import Localization

        cp = getattr(model, "control_points", model)
        x, y, t = (float(v) for v in estimate)
        d = self._sim.localize(np.asarray(cp, dtype=float).reshape(-1, 2).tolist(), (x, y, t))
        return build(Localization, arrays(d))

    @property
    def true_model_pose(self) -> Optional[np.ndarray]:
        """Ground-truth pose of the model frame M (for scoring), once :meth:`acquire` has run."""
        p = self._sim.true_model_pose()
        return None if p is None else np.array(p)

    def support_cells(self) -> Dict[str, np.ndarray]:
        """The support cells in the body frame.

        Returns:
            Arrays per cell: ``x``, ``y`` (m), ``load`` (N), ``mu``, ``region`` and
            ``friction_force`` = mu·load with the last push's per-push variation (N).
        """
        cells = self._sim.model()["cells"]
        return {k: np.asarray(v) for k, v in cells.items() if k != "pitch"}
