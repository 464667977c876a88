"""The paper's manipulation map (eqs. 5-7) and the reference agent that learns it across the
iterations of a trial, greedy or with a lookahead.
"""

from __future__ import annotations

from typing import Any, Dict, Optional, Sequence

import numpy as np

from pmet import _core
from pmet.agents.base import MIN_PUSH, AgentContext, length_action
from pmet.sim import NOT_EXECUTED


class ManipulationMap:
    """The manipulation map of paper section IV: for every push point y_k (frame M) with inward
    normal u_k, q_k = [dx, dy, dθ], the pose change of M per metre of push in the object frame at
    the start of the push (0.01 rad/mm = 10 rad/m), and a weight w_k.

    Initialised to q_k = [u_x, u_y, N(0,1)·10 rad/m], w_k = 0.3. With ``angles`` (one per entry,
    rad), entry k pushes ``push_points[k]`` along ``normals[k]``, the normal turned by its angle:
    the angled action's entries per (point, angle), whose eq. 5 spread also falls with the
    difference of angles (``pmet_agents::ANGLE_SIGMA``, 0.1 rad). ``config`` overrides fields of
    the Rust ``MapConfig`` (``sigma`` = 0.010 m, ``sigmoid_center`` = 0.005 m, ``sigmoid_scale`` =
    0.001 m, ``initial_weight`` = 0.3, ``initial_rotation_sd`` = 10 rad/m, ``length_step`` =
    0.0005 m, ``min_max_length`` = 0.005 m, ``max_max_length`` = 0.030 m, ``full_length_weight`` =
    2.0: the weight at which the maximum candidate length reaches 30 mm; ``angle_sigma`` = 0.1 rad,
    the spread of an update across the angles of a map with ``angles``)."""

    def __init__(
        self,
        push_points: Sequence[Sequence[float]],
        normals: Sequence[Sequence[float]],
        seed: int = 0,
        angles: Optional[Sequence[float]] = None,
        **config: Any,
    ):
        pts = np.asarray(push_points, dtype=float).reshape(-1, 2).tolist()
        nrm = np.asarray(normals, dtype=float).reshape(-1, 2).tolist()
        angles = None if angles is None else [float(a) for a in angles]
        self._m = _core.ManipulationMap(pts, nrm, int(seed), config, angles)

    def update(self, k: int, length: float, delta: Sequence[float]) -> None:
        """Learn from a push at point ``k`` of measured travel ``length`` (m) that changed the pose
        of M by ``delta`` = (dx, dy, dθ) in the frame of M at the start of the push (eqs. 5–7)."""
        d = tuple(float(v) for v in delta)
        self._m.update(int(k), float(length), d)

    def adjustments(self, k: int, length: float) -> np.ndarray:
        """The adjustments a_i of eq. 5 for a push of ``length`` at point ``k``."""
        return self._m.adjustments(int(k), float(length))

    def best_push(
        self, pose: Sequence[float], goal: Sequence[float], control_points, exclude: Sequence[int] = ()
    ) -> tuple:
        """The greedy push (index, length m, predicted metric m²) from ``pose`` towards ``goal``
        (poses of M): every push point not in ``exclude``, lengths every 0.5 mm up to its
        maximum."""
        cp = np.asarray(control_points, dtype=float).reshape(-1, 2).tolist()
        return self._m.best_push(tuple(map(float, pose)), tuple(map(float, goal)), cp, [int(k) for k in exclude])

    def plan_lookahead(
        self,
        pose: Sequence[float],
        goal: Sequence[float],
        control_points,
        exclude: Sequence[int] = (),
        **config: Any,
    ) -> Dict[str, Any]:
        """The lookahead plan from ``pose`` towards ``goal`` (poses of M): a beam search over
        push sequences through the map's predictions (see :class:`ManipulationMapAgent`).
        ``config`` overrides fields of the Rust ``LookaheadConfig`` (``depth`` = 3 pushes,
        ``beam`` = 16 sequences, chosen on validation seeds by ``pmet benchmark-agents``, ``per_point`` = 2, ``arrive_rms`` = 0.0005 m, ``score`` = ``"path"``:
        the sum of the predicted errors after each push of a sequence, or ``"final"``: the error
        after it). Returns a dict:
        ``first`` (``index``, ``length`` m, ``metric`` m² after it: the push to make now),
        ``pushes`` (the planned sequence of (index, length)), ``metric`` (predicted sum of
        squared control-point distances after the sequence, m²) and ``arrives``."""
        cp = np.asarray(control_points, dtype=float).reshape(-1, 2).tolist()
        return self._m.plan_lookahead(
            tuple(map(float, pose)), tuple(map(float, goal)), cp, [int(k) for k in exclude], config
        )

    def set_entries(self, q, w) -> None:
        """Replace every entry with a prior: ``q`` (k, 3) per metre of push in frame M, ``w``
        (k,) positive weights."""
        q = np.asarray(q, dtype=float).reshape(-1, 3).tolist()
        self._m.set_entries(q, np.asarray(w, dtype=float).reshape(-1).tolist())

    def predict(self, pose: Sequence[float], k: int, length: float) -> np.ndarray:
        return np.array(self._m.predict(tuple(map(float, pose)), int(k), float(length)))

    def max_length(self, k: int) -> float:
        return self._m.max_length(int(k))

    @property
    def q(self) -> np.ndarray:
        return self._read_only(self._m.q())

    @property
    def w(self) -> np.ndarray:
        return self._read_only(self._m.w())

    @property
    def push_points(self) -> np.ndarray:
        return self._read_only(self._m.push_points())

    @property
    def normals(self) -> np.ndarray:
        return self._read_only(self._m.normals())

    @staticmethod
    def _read_only(a: np.ndarray) -> np.ndarray:
        a.flags.writeable = False
        return a


MAP_ANGLES = (-np.pi / 16, 0.0, np.pi / 16)
"""The push angles the map agent uses in an env with the angled action (rad): the normal and
±11.25°, the angled action's bins next to the normal. Inside the shipped friction cone (±11.3°,
finger–object friction 0.2) the finger sticks, so eq. 6's normalisation per metre of push
holds, as the paper requires; a sliding push would move the object by an amount that is not
proportional to the finger's travel. At a 40 mm radius the turned push acts about 8 mm off
the centre, enough to turn a round object."""


ANGLES_BELOW_SPREAD = 0.15
"""The map agent turns its pushes only on trials whose acquired outline has a moment-arm spread
(:func:`moment_spread`) below this; above it, it pushes along the normal as the paper's map
does. Why: angles on every trial cost pushes where normal pushes turn the object (on
`suite:validation` tables 0–19 × 10, seed 1001: 7.25–8.40 pushes to goal against the normal
map's 6.80, for each spread across angles tried, 0.1, 0.2 and 0.4 rad). The bound was chosen
among 0.12 (the suite's roundness bound on the true outline), 0.15 and 0.18 on the same tables
and on near-round ellipses (b/a 0.75 and 0.85, 5 trials × 10, seed 1001): 0.15 and 0.18 tie
(6.76 on validation, 12.42 and 20.76 on the ellipses), 0.12 gives 6.80 and 12.96. The acquired
outline's spread runs about 0.02–0.03 above the true one (noisy normals add to the RMS)
(docs/angles.md)."""


def moment_spread(points: np.ndarray, normals: np.ndarray) -> float:
    """The moment-arm spread of an outline from its push points and inward normals (an agent's
    own measure of the acquired model, as the suite's generator measures a true outline): the
    RMS distance from the centroid to the normal push lines, over √area. 0 for a disc.

    Args:
        points: ``(n, 2)`` push points, counter-clockwise, about equally spaced.
        normals: ``(n, 2)`` their inward unit normals.

    Returns:
        The spread (dimensionless).
    """
    p, n = np.asarray(points, np.float64), np.asarray(normals, np.float64)
    q = np.roll(p, -1, axis=0)
    cross = p[:, 0] * q[:, 1] - q[:, 0] * p[:, 1]
    area = abs(cross.sum()) / 2
    c = np.array([((p[:, 0] + q[:, 0]) * cross).sum(), ((p[:, 1] + q[:, 1]) * cross).sum()]) / (3 * cross.sum())
    d = p - c
    arm = d[:, 0] * n[:, 1] - d[:, 1] * n[:, 0]
    return float(np.sqrt(np.mean(arm**2)) / np.sqrt(area))


def _turned(normals: np.ndarray, angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.column_stack([c * normals[:, 0] - s * normals[:, 1], s * normals[:, 0] + c * normals[:, 1]])


def relative_change(before: np.ndarray, after: np.ndarray) -> np.ndarray:
    """The pose change from ``before`` to ``after`` (poses (x, y, θ)) in the frame of
    ``before``: what the map's entries (eq. 6) learn from."""
    c, s = np.cos(before[2]), np.sin(before[2])
    d = after[:2] - before[:2]
    return np.array([c * d[0] + s * d[1], -s * d[0] + c * d[1], after[2] - before[2]])


class ManipulationMapAgent:
    """The paper's reference policy for ``PMETPush-v0``: plan the greedy push with the map,
    execute it, learn from the estimated pose change. Works in both action modes; the map lives
    for a trial and keeps learning across its iterations. A push point whose push could not be
    executed (status ``out_of_workspace``, ``lineup_blocked`` or ``no_contact``) is left out of
    the planning until a push moves the object: the env does not re-localize after a push that
    simulated nothing, so the same estimate would plan the same push again.

    Beyond the paper (both off by default, which is the paper's agent):

    - ``lookahead``: a dict of ``LookaheadConfig`` fields (``{}`` for the defaults: 3 pushes
      ahead, a beam of 16). Each push is the first of the best planned sequence
      (:meth:`ManipulationMap.plan_lookahead`), replanned after every push.
    - ``prior``: a :class:`pmet.agents.prior.OutlinePrior` or ShapePrior; each trial's map starts from its q and weights
      at the trial's push points instead of the paper's translation along the normal.

    In an env with the angled action (``PMETPushAngles-v0``), on a trial whose acquired outline
    is near-round (:data:`ANGLES_BELOW_SPREAD`), the map has an entry per (point, angle) of
    :data:`MAP_ANGLES` (entry ``k · 3 + j``: point k at angle j), so the greedy planner and the
    lookahead search (point, angle, length); a prior starts the normal entries only. On any
    other trial it pushes along the normal (``a₂ = 0``)."""

    def __init__(
        self,
        action_mode: str = "continuous",
        point_bins: Optional[int] = None,
        seed: int = 0,
        lookahead: Optional[Dict[str, Any]] = None,
        prior: Any = None,
        angles: Optional[Sequence[float]] = None,
        angles_below: Optional[float] = None,
        **config: Any,
    ):
        if action_mode not in ("continuous", "discrete"):
            from pmet.errors import InvalidArgumentError

            raise InvalidArgumentError(
                f"invalid argument `action_mode` = {action_mode!r}: must be continuous or discrete"
            )
        self.action_mode, self.point_bins, self.seed, self.config = action_mode, point_bins, seed, config
        self.lookahead = None if lookahead is None else dict(lookahead)
        self.prior = prior
        self.angles = None if angles is None else np.asarray(angles, np.float64)
        self.angles_below = ANGLES_BELOW_SPREAD if angles_below is None else float(angles_below)
        self.map: Optional[ManipulationMap] = None
        self._trials = 0

    @classmethod
    def for_context(
        cls, ctx: AgentContext, lookahead: Optional[Dict[str, Any]] = None, prior: Any = None, **config: Any
    ) -> "ManipulationMapAgent":
        """The agent for an evaluation's :class:`AgentContext` (its action mode and seed; angles
        whenever its action has them)."""
        angles = MAP_ANGLES if ctx.action_space.shape[0] == 3 else None
        return cls(ctx.action_mode, ctx.point_bins, ctx.seed, lookahead=lookahead, prior=prior, angles=angles, **config)

    @classmethod
    def for_env(
        cls, env, seed: int = 0, lookahead: Optional[Dict[str, Any]] = None, prior: Any = None, **config: Any
    ) -> "ManipulationMapAgent":
        """The agent for an env of one's own (its action mode), with ``seed``."""
        u = env.unwrapped
        bins = int(u.action_space.nvec[0]) if u.action_mode == "discrete" else None
        angles = MAP_ANGLES if u.action_space.shape[0] == 3 else None
        return cls(u.action_mode, bins, seed, lookahead=lookahead, prior=prior, angles=angles, **config)

    def reset_trial(self, info: Dict[str, Any]) -> None:
        model = info["model"]
        self.model = model
        self.control_points = model.control_points
        # the map's draws come from the agent's own stream (Purpose::Agent) of this seed
        seed = (self.seed + 1_000_003 * self._trials) % 2**64
        self.trial_angles = self.angles
        if self.angles is not None and moment_spread(model.push_points, model.push_normals) >= self.angles_below:
            self.trial_angles = np.zeros(1)  # normal pushes turn this outline: the paper's map
        if self.trial_angles is None:
            self.map = ManipulationMap(model.push_points, model.push_normals, seed=seed, **self.config)
        else:
            self.map = self._angled_map(model, seed)
        if self.prior is not None:
            q, w = self.prior.entries_for(model)
            if self.trial_angles is not None:  # the prior's entries are the normal pushes'
                a = len(self.trial_angles)
                normal = int(np.argmin(np.abs(self.trial_angles)))
                q0, w0 = self.map.q.copy(), self.map.w.copy()
                q0[normal::a], w0[normal::a] = q, w
                q, w = q0, w0
            self.map.set_entries(q, w)
        self._trials += 1
        self._infeasible: set = set()

    def _angled_map(self, model, seed: int) -> ManipulationMap:
        """The trial's map of entries per (point, angle): entry k·A + j pushes point k along its
        normal turned by angle j (a single angle 0 is the paper's map, one entry a point, as
        ``pmet_agents``' tests check)."""
        angles = self.trial_angles
        a = len(angles)
        pts = np.repeat(np.asarray(model.push_points, np.float64), a, axis=0)
        nrm = np.asarray(model.push_normals, np.float64)
        dirs = np.stack([_turned(nrm, float(t)) for t in angles], axis=1).reshape(-1, 2)
        return ManipulationMap(pts, dirs, seed=seed, angles=np.tile(angles, len(nrm)), **self.config)

    def _action(self, v: int, length: float):
        """The env's action that pushes entry ``v`` (a point, or a (point, angle)) by ``length``."""
        angles = self.trial_angles
        k, j = (v, None) if angles is None else divmod(v, len(angles))
        extra = []
        if self.action_mode == "continuous":
            # the outline position of push point k, which the env maps back to k exactly
            a0 = self.model.action_for(k)
            a1 = length_action(length)
            if j is not None:
                extra = [angles[j] / _core.MAX_PUSH_ANGLE]
            return np.clip(np.array([a0, a1, *extra], dtype=np.float32), -1.0, 1.0)
        b = self.model.bin_for(k, self.point_bins)
        if j is not None:
            extra = [int(round((angles[j] / _core.MAX_PUSH_ANGLE + 1) / 2 * (_core.ANGLE_BINS - 1)))]
        # the length bins are MIN_PUSH apart, bin 0 at MIN_PUSH (pmet_env::task::decode)
        return np.array([b, int(round(length / MIN_PUSH)) - 1, *extra], dtype=np.int64)

    def _entry(self, k: int) -> int:
        """The map entry of executed push point ``k`` at the planned angle."""
        a = self.trial_angles
        return k if a is None else k * len(a) + self._planned % len(a)

    def act(self, obs: Any, info: Dict[str, Any]):
        pose, goal = info["estimated_pose"], info["goal"]
        n = len(self.map.push_points)
        if len(self._infeasible) >= n:
            self._infeasible.clear()
        if self.lookahead is None:
            k, length, _ = self.map.best_push(pose, goal, self.control_points, sorted(self._infeasible))
        else:
            first = self.map.plan_lookahead(
                pose, goal, self.control_points, sorted(self._infeasible), **self.lookahead
            )["first"]
            k, length = first["index"], first["length"]
        self._before, self._planned = np.array(pose), k
        return self._action(k, length)

    def observe(self, obs: Any, reward: float, terminated: bool, info: Dict[str, Any]) -> None:
        push = info.get("push")
        if not push:
            return
        # A push that moved nothing (line-up or end out of reach, line-up blocked, nothing met)
        # would be planned again from the same estimate: leave its point out until a push
        # moves the object. The planned point, which in discrete mode can differ from the one
        # its bin maps back to (the executed `index`), and the executed one.
        if push["status"] in NOT_EXECUTED:
            self._infeasible.update((int(self._planned), self._entry(int(push["index"]))))
            return
        self._infeasible.clear()
        if not push["contact_found"] or push["status"] != "ok" or push["measured_length"] <= 0:
            return
        delta = relative_change(self._before, np.asarray(info["estimated_pose"]))
        self.map.update(self._entry(int(push["index"])), push["measured_length"], delta)


def lookahead_factory(ctx: AgentContext) -> ManipulationMapAgent:
    """The map agent with the default lookahead (``manipulation_map_lookahead``)."""
    return ManipulationMapAgent.for_context(ctx, lookahead={})
