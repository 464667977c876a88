"""A manipulation-map prior learned across trials: the agent that carries knowledge from one
trial of an object to the next.

The paper's map starts every trial from scratch (q = translation along the normal, a random
rotation), so the first iterations of a trial spend pushes learning what the last trial already
knew. A :class:`MapPrior` is what many trials of the same table learned: for each place on the
outline, the mean pose change per metre of push and how much evidence stands behind it.

**Why this model.** The push points are resampled from every trial's acquired shape and the
model frame M is where that trial's fit put it, so a map cannot be copied from one trial to the
next. The object frame C is trial-invariant (its origin is the area centroid and its axes the
principal axes, see ``docs/env.md``), and a push point's place is its outline position ``u`` in
C (``TrialModel.push_positions``). A prior is therefore a function of ``u``: the velocity of C's
origin per metre of push, expressed in C, and the turn per metre. It is a kernel regression
(Gaussian in arc length, ``bandwidth`` m) of the final maps of the training trials, each entry
weighted by the evidence its trial gathered (its weight above the initial one), on a grid of
``u``. Per trial it is converted into frame M at that trial's push points and given the weight
chosen on validation trials: the weight sets how far the first pushes go (the map's maximum push
length grows with it) and how fast the trial's own pushes override the prior (eqs. 6–7).

**Seeds.** Training uses the evaluation harness with its own seeds: ``seed`` for the trials it
learns from and ``seed + 1`` for the ones that choose the weight (trial seeds ``s · 10007 + t``,
as in :func:`pmet.evaluate.evaluate`). The defaults (1000, 1001) are disjoint from every
evaluation seed below 1000. The agent declares the trial seeds the prior learned from or was
validated on (``trained_trial_seeds``), and the evaluation refuses to score it on them. The
weight (and the shape prior's bandwidth) is the one with the fewest pushes to goal on the
validation trials.
"""

from __future__ import annotations

import functools
import json
import math
import os
from dataclasses import dataclass, field
from typing import Any, Dict, List, Optional, Sequence, Tuple

import numpy as np

import pmet
from pmet._schema import TRIAL_STRIDE
from pmet.agents import ManipulationMapAgent
from pmet.errors import InvalidArgumentError

__all__ = [
    "MapPrior",
    "ShapePrior",
    "train_prior",
    "train_shape_prior",
    "prior_factory",
    "prior_agent",
    "load_prior",
    "PRIOR_SCHEMA",
    "TRAIN_SEED",
]

PRIOR_SCHEMA = 1
"""Version of the saved prior's layout."""
TRAIN_SEED = 1000
"""Default harness seed of the training trials (``TRAIN_SEED + 1``: the validation trials)."""
GRID = 256
"""Outline positions the prior is stored at (every 1/256 of the outline)."""


def _perp(v: np.ndarray) -> np.ndarray:
    return np.stack([-v[..., 1], v[..., 0]], axis=-1)


def _rot(v: np.ndarray, a: np.ndarray) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.stack([c * v[..., 0] - s * v[..., 1], s * v[..., 0] + c * v[..., 1]], axis=-1)


def to_frame_c(q: np.ndarray, frame: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """Map entries q (k, 3) of frame M as (velocity of C's origin per metre, frame C; turn per
    metre): a rigid motion whose M origin moves at v with turn ω moves C's origin, at ``f`` in
    M, at v + ω perp(f)."""
    f, phi = np.asarray(frame[:2], float), float(frame[2])
    v_m = q[:, :2] + q[:, 2:3] * _perp(f)
    return _rot(v_m, -phi), q[:, 2].copy()


def to_frame_m(v_c: np.ndarray, omega: np.ndarray, frame: np.ndarray) -> np.ndarray:
    """The inverse of :func:`to_frame_c`: entries q (k, 3) of frame M."""
    f, phi = np.asarray(frame[:2], float), float(frame[2])
    v_m = _rot(v_c, phi) - omega[:, None] * _perp(f)
    return np.column_stack([v_m, omega])


def _perimeter(points: np.ndarray) -> float:
    return float(np.linalg.norm(np.diff(points, axis=0, append=points[:1]), axis=1).sum())


def _circular_interp(grid_values: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Linear interpolation of values on the grid ``i / GRID`` at positions ``u``, wrapping."""
    x = np.mod(u, 1.0) * GRID
    i0 = np.floor(x).astype(int) % GRID
    t = (x - np.floor(x))[:, None] if grid_values.ndim == 2 else x - np.floor(x)
    return grid_values[i0] * (1 - t) + grid_values[(i0 + 1) % GRID] * t


PAPER_WEIGHT = 0.3
"""The paper's initial weight w_k (``MapConfig.initial_weight``): a push point the prior knows
nothing about keeps the paper's initial entry with it."""


class _Prior:
    """What both priors share: the training record, the seeds it used, the file."""

    meta: Dict[str, Any]

    def trained_trial_seeds(self) -> set:
        """The trial seeds it learned from or was validated on."""
        out = set()
        for s, n in (
            (self.meta.get("seed"), self.meta.get("trials")),
            (self.meta.get("validation_seed"), self.meta.get("validation_trials")),
        ):
            if s is not None and n:
                out.update(int(s) * TRIAL_STRIDE + t for t in range(int(n)))
        return out

    def to_json(self) -> Dict[str, Any]:  # pragma: no cover (each prior defines it)
        raise NotImplementedError

    def save(self, path: str) -> None:
        """Write it as JSON (arrays rounded to 12 decimals, keys sorted: the same prior gives
        the same bytes)."""
        os.makedirs(os.path.dirname(path) or ".", exist_ok=True)
        with open(path, "w") as f:
            json.dump(self.to_json(), f, indent=1, sort_keys=True)
            f.write("\n")

    @staticmethod
    def _paper_entries(q: np.ndarray, w: np.ndarray, weak: np.ndarray, model) -> None:
        """Give the push points ``weak`` the paper's initial entry, without its random turn:
        translation along the inward normal, weight :data:`PAPER_WEIGHT`."""
        if weak.any():
            n = np.asarray(model.push_normals, float)
            q[weak] = np.column_stack([n[weak], np.zeros(weak.sum())])
            w[weak] = PAPER_WEIGHT


@dataclass
class MapPrior(_Prior):
    """A map prior over outline positions in frame C, for one scenario (see the module doc)."""

    scenario: str
    """The scenario it was trained on."""
    velocity: np.ndarray
    """(GRID, 2) velocity of C's origin per metre of push, frame C (m/m)."""
    turn: np.ndarray
    """(GRID,) turn per metre of push (rad/m)."""
    evidence: np.ndarray
    """(GRID,) kernel-weighted evidence behind each grid value (sum of weight gains)."""
    weight: float
    """Weight w_k given to the prior's entries (the paper's initial weight is 0.3)."""
    min_evidence: float = 0.05
    """Below this evidence a push point keeps the paper's initial entry (translation along the
    normal, no turn) and weight."""
    meta: Dict[str, Any] = field(default_factory=dict)
    """Training record: scenario, seeds, trials, iterations, bandwidth, validation scores,
    pmet version."""

    def entries_for(self, model) -> Tuple[np.ndarray, np.ndarray]:
        """The map entries (q (k, 3) in frame M, w (k,)) at the push points of a trial's acquired
        ``model`` (a :class:`pmet.envs.TrialModel`)."""
        u = np.asarray(model.push_positions, float)
        v_c = _circular_interp(self.velocity, u)
        omega = _circular_interp(self.turn, u)
        ev = _circular_interp(self.evidence, u)
        q = to_frame_m(v_c, omega, np.asarray(model.frame, float))
        w = np.full(len(u), self.weight)
        self._paper_entries(q, w, ev < self.min_evidence, model)
        return q, w

    def to_json(self) -> Dict[str, Any]:
        return {
            "schema": PRIOR_SCHEMA,
            "scenario": self.scenario,
            "weight": self.weight,
            "min_evidence": self.min_evidence,
            "grid": GRID,
            "velocity": np.round(self.velocity, 12).tolist(),
            "turn": np.round(self.turn, 12).tolist(),
            "evidence": np.round(self.evidence, 12).tolist(),
            "meta": self.meta,
        }

    @classmethod
    def from_json(cls, d: Dict[str, Any]) -> "MapPrior":
        """From its JSON form; a missing key or a wrong shape is a KeyError or ValueError."""
        if d.get("grid") != GRID:
            raise ValueError(f"grid {d.get('grid')!r}, not {GRID}")
        p = cls(
            scenario=d["scenario"],
            velocity=np.asarray(d["velocity"], float),
            turn=np.asarray(d["turn"], float),
            evidence=np.asarray(d["evidence"], float),
            weight=float(d["weight"]),
            min_evidence=float(d["min_evidence"]),
            meta=d["meta"],
        )
        if p.velocity.shape != (GRID, 2) or p.turn.shape != (GRID,) or p.evidence.shape != (GRID,):
            raise ValueError("array shapes")
        return p

    @classmethod
    def load(cls, path: str) -> "MapPrior":
        """A saved outline prior (see :func:`load_prior`)."""
        p = load_prior(path)
        if not isinstance(p, cls):
            raise InvalidArgumentError(f"invalid argument `prior` = {path!r}: a shape prior, not an outline prior")
        return p


def _area(points: np.ndarray) -> float:
    x, y = points[:, 0], points[:, 1]
    return float(0.5 * abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))


def shape_features(model) -> Tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """Per push point of a trial's model, what the push's effect should depend on if it depends
    on the shape and not on the place: (k, 3) features ``[d/L, r/L, κL]`` with d the moment arm
    of the push line about C's origin (the area centroid), r the push point's distance along its
    normal from the origin, κ the outline's curvature there, and L = √area the object's size;
    and the push points' inward normals and tangents in C, and L."""
    frame = np.asarray(model.frame, float)
    f, phi = frame[:2], float(frame[2])
    p = _rot(np.asarray(model.push_points, float) - f, -phi)
    n = _rot(np.asarray(model.push_normals, float), -phi)
    t = _perp(n)
    size = math.sqrt(_area(np.asarray(model.push_points, float)))
    d = p[:, 0] * n[:, 1] - p[:, 1] * n[:, 0]
    r = np.sum(p * n, axis=1)
    # curvature: the turn of the normal between neighbours over the arc between them
    ang = np.unwrap(np.arctan2(n[:, 1], n[:, 0]))
    ds = np.linalg.norm(np.roll(p, -1, axis=0) - np.roll(p, 1, axis=0), axis=1)
    turn = np.angle(np.exp(1j * (np.roll(ang, -1) - np.roll(ang, 1))))
    kappa = turn / np.maximum(ds, 1e-9)  # positive where the outline is convex
    return np.column_stack([d / size, r / size, kappa * size]), n, t, size


@dataclass
class ShapePrior(_Prior):
    """A map prior over push-point geometry rather than outline position: it applies to any
    object, including one it never saw (the paper's "a map cannot be applied to any other
    object"). Local linear regression, with a Gaussian kernel in the standardised features of
    :func:`shape_features`, of the training maps' motion of C per push in the push's own axes:
    along the normal, across it (both per metre of push) and the turn times L."""

    scenarios: List[str]
    """The scenarios it was trained on."""
    features: np.ndarray
    """(m, 3) training features."""
    targets: np.ndarray
    """(m, 3) training targets: [v·n, v·t, ωL]."""
    evidence: np.ndarray
    """(m,) weight gain of each training entry."""
    scale: np.ndarray
    """(3,) standard deviation of each feature (the kernel's units)."""
    bandwidth: float
    """Kernel width in standardised feature units."""
    weight: float
    """Weight w_k given to the prior's entries."""
    meta: Dict[str, Any] = field(default_factory=dict)
    """Training record, as :attr:`MapPrior.meta`."""

    kind = "shape"

    def entries_for(self, model) -> Tuple[np.ndarray, np.ndarray]:
        """The map entries (q (k, 3) in frame M, w (k,)) at the push points of ``model``."""
        x, n, t, size = shape_features(model)
        z = (self.features[None, :, :] - x[:, None, :]) / self.scale  # (k, m, 3)
        k = np.exp(-0.5 * np.sum(z * z, axis=2) / self.bandwidth**2) * self.evidence[None, :]
        s = k.sum(axis=1)
        # local linear regression: per push point, weighted least squares of the targets on
        # [1, z], whose intercept is the prediction (less biased than a kernel average where the
        # training features thin out, as they do on an object the prior never saw)
        weak = s < 1e-6  # no training push near: the paper's initial entry (below)
        X = np.concatenate([np.ones(z.shape[:2] + (1,)), z], axis=2)  # (k, m, 4)
        A = np.einsum("km,kmi,kmj->kij", k, X, X) + 1e-6 * s[:, None, None] * np.eye(4)
        b = np.einsum("km,kmi,mj->kij", k, X, self.targets)
        A[weak] = np.eye(4)
        y = np.linalg.solve(A, b)[:, 0, :]
        # never beyond what any training push did
        y = np.clip(y, self.targets.min(axis=0), self.targets.max(axis=0))
        v_c = y[:, 0:1] * n + y[:, 1:2] * t
        q = to_frame_m(v_c, y[:, 2] / size, np.asarray(model.frame, float))
        w = np.full(len(x), self.weight)
        self._paper_entries(q, w, weak, model)
        return q, w

    def to_json(self) -> Dict[str, Any]:
        return {
            "schema": PRIOR_SCHEMA,
            "kind": "shape",
            "scenarios": self.scenarios,
            "weight": self.weight,
            "bandwidth": self.bandwidth,
            "scale": np.round(self.scale, 12).tolist(),
            "features": np.round(self.features, 12).tolist(),
            "targets": np.round(self.targets, 12).tolist(),
            "evidence": np.round(self.evidence, 12).tolist(),
            "meta": self.meta,
        }

    @classmethod
    def from_json(cls, d: Dict[str, Any]) -> "ShapePrior":
        """From its JSON form; a missing key or a wrong shape is a KeyError or ValueError."""
        p = cls(
            scenarios=list(d["scenarios"]),
            features=np.asarray(d["features"], float).reshape(-1, 3),
            targets=np.asarray(d["targets"], float).reshape(-1, 3),
            evidence=np.asarray(d["evidence"], float),
            scale=np.asarray(d["scale"], float),
            bandwidth=float(d["bandwidth"]),
            weight=float(d["weight"]),
            meta=d["meta"],
        )
        m = len(p.evidence)
        if m == 0 or p.features.shape != (m, 3) or p.targets.shape != (m, 3) or p.scale.shape != (3,):
            raise ValueError("array shapes")
        return p


def _learned(samples: Sequence[Tuple[Any, Any]], initial_weight: float):
    """Per (model, final map) pair whose map learned anything: the model, which entries learned
    (weight gain above zero), their gains, and every entry as (velocity of C's origin in C, turn)."""
    for model, m in samples:
        gain = np.asarray(m.w) - initial_weight
        keep = gain > 1e-9
        if keep.any():
            v_c, omega = to_frame_c(np.asarray(m.q), np.asarray(model.frame, float))
            yield model, keep, gain[keep], v_c, omega


def fit_shape_prior(
    samples: Sequence[Tuple[Any, Any]],
    scenarios: List[str],
    bandwidth: float,
    weight: float,
    initial_weight: float = PAPER_WEIGHT,
) -> ShapePrior:
    """The regression of :class:`ShapePrior` over (model, final map) pairs."""
    xs, ys, evs = [], [], []
    for model, keep, gain, v_c, omega in _learned(samples, initial_weight):
        x, n, t, size = shape_features(model)
        y = np.column_stack([np.sum(v_c * n, axis=1), np.sum(v_c * t, axis=1), omega * size])
        xs.append(x[keep])
        ys.append(y[keep])
        evs.append(gain)
    if not xs:
        raise InvalidArgumentError("no training trial learned anything: cannot fit a map prior")
    x, y, ev = np.concatenate(xs), np.concatenate(ys), np.concatenate(evs)
    scale = np.where(x.std(axis=0) > 0, x.std(axis=0), 1.0)
    return ShapePrior(list(scenarios), x, y, ev, scale, bandwidth, weight)


class _Recorder(ManipulationMapAgent):
    """The greedy map agent, keeping every trial's model and final map (a trial restarts when
    the object leaves the workspace, so one evaluation trial can hold several)."""

    def __init__(self, sink: List, *args: Any, **kwargs: Any):
        super().__init__(*args, **kwargs)
        self._sink = sink

    def reset_trial(self, info: Dict[str, Any]) -> None:
        super().reset_trial(info)
        self._sink.append((self.model, self.map))


def fit_prior(
    samples: Sequence[Tuple[Any, Any]],
    scenario: str,
    bandwidth: float,
    weight: float,
    initial_weight: float = PAPER_WEIGHT,
) -> MapPrior:
    """The kernel regression of the module doc over (model, final map) pairs."""
    us, vs, ws, evs, per = [], [], [], [], []
    for model, keep, gain, v_c, omega in _learned(samples, initial_weight):
        us.append(np.asarray(model.push_positions)[keep])
        vs.append(v_c[keep])
        ws.append(omega[keep])
        evs.append(gain)
        per.append(np.full(keep.sum(), _perimeter(np.asarray(model.push_points))))
    if not us:
        raise InvalidArgumentError("no training trial learned anything: cannot fit a map prior")
    u, v, om, ev, p = (np.concatenate(a) for a in (us, vs, ws, evs, per))
    grid = np.arange(GRID) / GRID
    du = np.abs(grid[:, None] - u[None, :])
    d = np.minimum(du, 1.0 - du) * p[None, :]  # arc length, m
    k = np.exp(-0.5 * (d / bandwidth) ** 2) * ev[None, :]
    s = k.sum(axis=1)
    safe = np.where(s > 0, s, 1.0)
    return MapPrior(
        scenario=scenario,
        velocity=(k @ v) / safe[:, None],
        turn=(k @ om) / safe,
        evidence=s,
        weight=weight,
    )


def train_prior(
    scenario: str = "peanut",
    trials: int = 80,
    iterations: int = 10,
    seed: int = TRAIN_SEED,
    validation_trials: int = 20,
    bandwidth: float = 0.005,
    weights: Sequence[float] = (0.3, 1.0, 2.0, 5.0, 10.0, 20.0),
    progress: bool = True,
) -> MapPrior:
    """Train a :class:`MapPrior` on ``scenario``: run the paper's agent for ``trials`` ×
    ``iterations`` (harness seed ``seed``), fit the prior to its final maps, then choose the
    prior's weight among ``weights`` by the mean pushes to goal of the prior-started agent
    on ``validation_trials`` other trials (harness seed ``seed + 1``; the smaller weight on a
    tie). Deterministic: the same arguments give the same prior, bit for bit."""
    from pmet.evaluate import evaluate

    for name, value, low in (("trials", trials, 1), ("iterations", iterations, 1), ("seed", seed, 0)):
        if isinstance(value, bool) or not isinstance(value, int) or value < low:
            raise InvalidArgumentError(f"invalid argument `{name}` = {value!r}: must be an int >= {low}")
    if not (isinstance(bandwidth, (int, float)) and math.isfinite(bandwidth) and bandwidth > 0):
        raise InvalidArgumentError(f"invalid argument `bandwidth` = {bandwidth!r}: must be a length > 0 m")
    if not weights or any(not (math.isfinite(w) and w > 0) for w in weights):
        raise InvalidArgumentError(f"invalid argument `weights` = {weights!r}: must be positive weights")
    samples: List = []
    evaluate(
        lambda ctx: _Recorder(samples, ctx.action_mode, ctx.point_bins, seed=ctx.seed),
        scenario,
        trials,
        iterations,
        seed,
        progress=progress,
    )
    # the scenario's own name (a JSON path names its file, the env its `name`)
    name = pmet.load_scenario(scenario)["name"]
    base = fit_prior(samples, name, bandwidth, weights[0])
    scores = []
    for w in weights:
        prior = MapPrior(name, base.velocity, base.turn, base.evidence, float(w))
        r = evaluate(
            lambda ctx, p=prior: ManipulationMapAgent.for_context(ctx, prior=p),
            scenario,
            validation_trials,
            iterations,
            seed + 1,
            progress=progress,
        )
        scores.append(r["summary"]["pushes_to_goal"])
    best = int(np.argmin(scores))
    base.weight = float(weights[best])
    base.meta = {
        "algorithm": "kernel regression over outline position in frame C of the paper agent's final maps",
        "scenario": name,
        "seed": seed,
        "trials": trials,
        "iterations": iterations,
        "validation_seed": seed + 1,
        "validation_trials": validation_trials,
        "bandwidth_m": bandwidth,
        "weights": [float(w) for w in weights],
        "validation_pushes_to_goal": [round(float(s), 6) for s in scores],
        "maps": len(samples),
        "pmet_version": pmet.__version__,
    }
    return base


def train_shape_prior(
    scenarios: Sequence[str] = ("peanut", "ellipse", "peanut-sticky-small", "peanut-sticky-large"),
    trials: int = 20,
    iterations: int = 10,
    seed: int = TRAIN_SEED,
    validation_trials: int = 5,
    bandwidths: Sequence[float] = (0.25, 0.5),
    weights: Sequence[float] = (0.3, 1.0, 2.0, 5.0),
    max_samples: int = 3000,
    progress: bool = True,
) -> ShapePrior:
    """Train a :class:`ShapePrior` on several tables (``trials`` × ``iterations`` of the paper's
    agent on each, harness seed ``seed``), keeping at most ``max_samples`` entries (a seeded
    draw), and choose its bandwidth and weight by the mean pushes to goal over the same
    tables' ``validation_trials`` (harness seed ``seed + 1``). Evaluate it on a table it never
    saw. Deterministic."""
    from pmet.evaluate import evaluate

    samples: List = []
    for sc in scenarios:
        evaluate(
            lambda ctx: _Recorder(samples, ctx.action_mode, ctx.point_bins, seed=ctx.seed),
            sc,
            trials,
            iterations,
            seed,
            progress=progress,
        )
    best, scores = None, []
    for bw in bandwidths:
        base = fit_shape_prior(samples, list(scenarios), float(bw), 0.3)
        if len(base.evidence) > max_samples:
            keep = np.sort(np.random.default_rng(seed).choice(len(base.evidence), max_samples, replace=False))
            base.features, base.targets, base.evidence = base.features[keep], base.targets[keep], base.evidence[keep]
        for w in weights:
            prior = ShapePrior(**{**base.__dict__, "weight": float(w)})
            total = 0.0
            for sc in scenarios:
                r = evaluate(
                    lambda ctx, p=prior: ManipulationMapAgent.for_context(ctx, prior=p),
                    sc,
                    validation_trials,
                    iterations,
                    seed + 1,
                    progress=progress,
                )
                total += r["summary"]["pushes_to_goal"]
            scores.append(
                {"bandwidth": float(bw), "weight": float(w), "pushes_to_goal": round(total / len(scenarios), 6)}
            )
            if best is None or total / len(scenarios) < scores[best[0]]["pushes_to_goal"] - 1e-12:
                best = (len(scores) - 1, prior)
    prior = best[1]
    prior.meta = {
        "algorithm": "local linear regression over push-point geometry (moment arm, normal offset, curvature) "
        "of the paper agent's final maps",
        "scenarios": list(scenarios),
        "seed": seed,
        "trials": trials,
        "iterations": iterations,
        "validation_seed": seed + 1,
        "validation_trials": validation_trials,
        "validation": scores,
        "samples": int(len(prior.evidence)),
        "maps": len(samples),
        "pmet_version": pmet.__version__,
    }
    return prior


def load_prior(path: str):
    """A saved :class:`MapPrior` or :class:`ShapePrior`. Read once per file version (path,
    modification time, size): the evaluation makes its agent once per trial."""
    try:
        st = os.stat(path)
    except OSError as e:
        raise InvalidArgumentError(f"invalid argument `prior` = {path!r}: cannot read a map prior: {e}") from None
    return _read_prior(os.path.abspath(path), st.st_mtime_ns, st.st_size)


@functools.lru_cache(maxsize=16)
def _read_prior(path: str, mtime_ns: int, size: int):
    try:
        with open(path) as f:
            d = json.load(f)
    except (OSError, ValueError) as e:
        raise InvalidArgumentError(f"invalid argument `prior` = {path!r}: cannot read a map prior: {e}") from None
    if not isinstance(d, dict) or d.get("schema") != PRIOR_SCHEMA:
        raise InvalidArgumentError(
            f"invalid argument `prior` = {path!r}: not a pmet map prior of schema {PRIOR_SCHEMA} "
            "(train one with `pmet train-prior`)"
        )
    try:
        return (ShapePrior if d.get("kind") == "shape" else MapPrior).from_json(d)
    except (KeyError, TypeError, ValueError) as e:
        raise InvalidArgumentError(f"invalid argument `prior` = {path!r}: a damaged map prior: {e!r}") from None


def prior_factory(path: str, lookahead: Optional[Dict[str, Any]] = None):
    """An agent factory ``(ctx) -> Policy`` for :func:`pmet.evaluate.evaluate`: the map agent
    started from the prior saved at ``path`` (greedy, or with ``lookahead``). It declares the
    trial seeds the prior was trained or validated on (``trained_trial_seeds``: the
    evaluation refuses them), and, for a :class:`MapPrior`, refuses a scenario it was not
    trained on (a :class:`ShapePrior` applies to any object)."""
    prior = load_prior(path)

    def make(ctx):
        if isinstance(prior, MapPrior) and ctx.scenario != prior.scenario:
            raise InvalidArgumentError(
                f"invalid argument `agent`: the map prior {path!r} was trained on {prior.scenario!r}, "
                f"not {ctx.scenario!r}"
            )
        return ManipulationMapAgent.for_context(ctx, prior=prior, lookahead=lookahead)

    make.trained_trial_seeds = frozenset(prior.trained_trial_seeds())
    return make


prior_agent = prior_factory
"""The old name of :func:`prior_factory`."""
