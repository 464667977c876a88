"""A manipulation-map prior learned across trials: the agent that carries knowledge from one
trial of an object to the next.

The paper's map starts every trial from scratch (q = translation along the normal, a random
rotation), so the first iterations of a trial spend pushes learning what the last trial already
knew. A :class:`OutlinePrior` is what many trials of the same table learned: for each place on the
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
as in :func:`pmet.evaluation.evaluate`). The defaults (1000, 1001) are disjoint from every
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
from typing import Any, Dict, List, Optional, Tuple

import numpy as np

from pmet._schema import TRIAL_STRIDE
from pmet.agents.map import ManipulationMapAgent, moment_spread
from pmet.errors import InvalidArgumentError

PRIOR_SCHEMA = 1
"""Version of the saved prior's layout."""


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


def perimeter(points: np.ndarray) -> float:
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
class OutlinePrior(_Prior):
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
    def from_json(cls, d: Dict[str, Any]) -> "OutlinePrior":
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
    def load(cls, path: str) -> "OutlinePrior":
        """A saved outline prior (see :func:`load_prior`)."""
        p = load_prior(path)
        if not isinstance(p, cls):
            raise InvalidArgumentError(f"invalid argument `prior` = {path!r}: a shape prior, not an outline prior")
        return p


MapPrior = OutlinePrior
"""The old name of :class:`OutlinePrior`, kept for one release."""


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
    """Training record, as :attr:`OutlinePrior.meta`."""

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


FORWARD_OFFSETS = (1 / 32, 1 / 16)
"""Where :func:`forward_features` looks beside a push point, as fractions of the outline (its
neighbours on each side): the neighbourhood that decides how a push rolls or slides the object."""


def forward_features(model) -> Tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """The forward model's inputs per push point of a trial's ``model``: the three
    :func:`shape_features` at the point and at its neighbours :data:`FORWARD_OFFSETS` of the
    outline on each side, then three of the whole outline: its moment-arm spread
    (:func:`pmet.agents.map.moment_spread`), its elongation √(I_min/I_max) (the principal second
    moments of the push points about their mean) and its size L in units of 0.1 m. Returns
    ``(k, 18)`` features, the inward normals and tangents in C, and L (m)."""
    x, n, t, size = shape_features(model)
    k = len(x)
    cols = [x]
    for f in FORWARD_OFFSETS:
        o = max(1, int(round(f * k)))
        cols += [np.roll(x, -o, axis=0), np.roll(x, o, axis=0)]
    pts = np.asarray(model.push_points, float)
    d = pts - pts.mean(axis=0)
    ev = np.linalg.eigvalsh(d.T @ d / len(d))
    glob = [moment_spread(pts, np.asarray(model.push_normals, float)), math.sqrt(max(ev[0], 0.0) / ev[1]), size / 0.1]
    cols.append(np.tile(np.asarray(glob, float), (k, 1)))
    return np.concatenate(cols, axis=1), n, t, size


@dataclass
class ForwardPrior(_Prior):
    """A learned forward model of a push, as a map prior: a multilayer perceptron (tanh hidden
    layers) from :func:`forward_features` at a push point to the motion of C per push in the
    push's own axes (along the normal and across it, per metre of push, and the turn times L),
    trained by gradient descent on single pushes of ``train`` tables (:mod:`pmet.learn.forward`).
    Where :class:`ShapePrior` regresses the final maps locally on three features, this model is
    fitted to every push's own outcome and sees the point's neighbourhood and the whole outline.
    Inference is numpy only: a saved model needs no torch."""

    scenarios: List[str]
    """The scenarios (tables) it was trained on."""
    layers: List[Tuple[np.ndarray, np.ndarray]]
    """(weight (n_in, n_out), bias (n_out,)) per layer, on standardised inputs and outputs."""
    x_mean: np.ndarray
    """(18,) input means (the standardisation)."""
    x_scale: np.ndarray
    """(18,) input standard deviations."""
    y_mean: np.ndarray
    """(3,) output means: [v·n, v·t, ωL]."""
    y_scale: np.ndarray
    """(3,) output standard deviations."""
    y_low: np.ndarray
    """(3,) lowest prediction: the 1st percentile of the training targets (a model is not
    trusted beyond what its training pushes did)."""
    y_high: np.ndarray
    """(3,) highest prediction: their 99th percentile."""
    weight: float
    """Weight w_k given to the prior's entries (the paper's initial weight is 0.3)."""
    meta: Dict[str, Any] = field(default_factory=dict)
    """Training record, as :attr:`OutlinePrior.meta`."""

    kind = "forward"

    def predict(self, x: np.ndarray) -> np.ndarray:
        """The model's (m, 3) prediction [v·n, v·t, ωL] at (m, 18) features, clipped to
        [:attr:`y_low`, :attr:`y_high`]."""
        h = (np.asarray(x, float) - self.x_mean) / self.x_scale
        for i, (w, b) in enumerate(self.layers):
            h = h @ w + b
            if i < len(self.layers) - 1:
                h = np.tanh(h)
        return np.clip(h * self.y_scale + self.y_mean, self.y_low, self.y_high)

    def entries_for(self, model) -> Tuple[np.ndarray, np.ndarray]:
        """The map entries (q (k, 3) in frame M, w (k,)) at the push points of ``model``."""
        x, n, t, size = forward_features(model)
        y = self.predict(x)
        v_c = y[:, 0:1] * n + y[:, 1:2] * t
        q = to_frame_m(v_c, y[:, 2] / size, np.asarray(model.frame, float))
        return q, np.full(len(x), self.weight)

    def to_json(self) -> Dict[str, Any]:
        def r(a):
            return np.round(np.asarray(a, float), 12).tolist()

        return {
            "schema": PRIOR_SCHEMA,
            "kind": "forward",
            "scenarios": self.scenarios,
            "weight": self.weight,
            "layers": [{"weight": r(w), "bias": r(b)} for w, b in self.layers],
            **{k: r(getattr(self, k)) for k in ("x_mean", "x_scale", "y_mean", "y_scale", "y_low", "y_high")},
            "meta": self.meta,
        }

    @classmethod
    def from_json(cls, d: Dict[str, Any]) -> "ForwardPrior":
        """From its JSON form; a missing key or a wrong shape is a KeyError or ValueError."""
        layers = [(np.asarray(la["weight"], float), np.asarray(la["bias"], float)) for la in d["layers"]]
        p = cls(
            scenarios=list(d["scenarios"]),
            layers=layers,
            weight=float(d["weight"]),
            meta=d["meta"],
            **{k: np.asarray(d[k], float) for k in ("x_mean", "x_scale", "y_mean", "y_scale", "y_low", "y_high")},
        )
        width = p.x_mean.shape[0]
        for w, b in layers:
            if w.ndim != 2 or w.shape[0] != width or b.shape != (w.shape[1],):
                raise ValueError("layer shapes")
            width = w.shape[1]
        if not layers or width != 3 or p.x_scale.shape != p.x_mean.shape or p.y_mean.shape != (3,):
            raise ValueError("array shapes")
        return p


def load_prior(path: str):
    """A saved :class:`OutlinePrior`, :class:`ShapePrior` or :class:`ForwardPrior`. Read once per file version (path,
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
    kinds = {"shape": ShapePrior, "forward": ForwardPrior}
    try:
        return kinds.get(d.get("kind"), OutlinePrior).from_json(d)
    except (KeyError, TypeError, ValueError) as e:
        raise InvalidArgumentError(f"invalid argument `prior` = {path!r}: a damaged map prior: {e!r}") from None


def prior_factory(path: str, lookahead: Optional[Dict[str, Any]] = None):
    """An agent factory ``(ctx) -> Policy`` for :func:`pmet.evaluation.evaluate`: the map agent
    started from the prior saved at ``path`` (greedy, or with ``lookahead``). It declares the
    trial seeds the prior was trained or validated on (``trained_trial_seeds``: the
    evaluation refuses them), and, for a :class:`OutlinePrior`, refuses a scenario it was not
    trained on (a :class:`ShapePrior` applies to any object)."""
    prior = load_prior(path)

    def make(ctx):
        if isinstance(prior, OutlinePrior) and ctx.scenario != prior.scenario:
            raise InvalidArgumentError(
                f"invalid argument `agent`: the map prior {path!r} was trained on {prior.scenario!r}, "
                f"not {ctx.scenario!r}"
            )
        return ManipulationMapAgent.for_context(ctx, prior=prior, lookahead=lookahead)

    make.trained_trial_seeds = frozenset(prior.trained_trial_seeds())
    return make


def lookahead_prior_factory(path: str):
    """:func:`prior_factory` with the map agent's default lookahead (``map_prior_lookahead:PATH``)."""
    return prior_factory(path, {})


LOOKAHEAD_FIELDS = ("depth", "beam", "per_point", "arrive_rms", "score")
"""The ``LookaheadConfig`` fields a map configuration file may set."""


def load_map_config(path: str) -> Dict[str, Any]:
    """A map configuration file (``map_config:PATH``): a JSON object with ``lookahead`` (a dict
    of :data:`LOOKAHEAD_FIELDS`, or null for the greedy map) and ``prior`` (the path of a
    prior saved by ``pmet train-prior``, relative to the file's directory, or null); any other
    key (``pmet choose-lookahead`` writes ``chosen_on``, the validation it was chosen by) is a
    record. Returns ``{"lookahead", "prior"}`` with the prior's path resolved. Raises
    :class:`~pmet.errors.InvalidArgumentError` naming the field and value that is wrong."""
    try:
        with open(path) as f:
            d = json.load(f)
    except (OSError, ValueError) as e:
        raise InvalidArgumentError(f"invalid argument `agent` = 'map_config:{path}': cannot read it: {e}") from None
    if not isinstance(d, dict) or "lookahead" not in d:
        raise InvalidArgumentError(
            f"invalid argument `agent` = 'map_config:{path}': not a map configuration (a JSON object with "
            "`lookahead` and `prior`; pmet choose-lookahead writes one)"
        )
    look = d["lookahead"]
    if look is not None and not isinstance(look, dict):
        raise InvalidArgumentError(f"invalid field `lookahead` = {look!r} in {path}: a dict of fields or null")
    bad = sorted(set(look or {}) - set(LOOKAHEAD_FIELDS))
    if bad:
        raise InvalidArgumentError(
            f"invalid field `lookahead.{bad[0]}` in {path}: not a lookahead setting (one of {list(LOOKAHEAD_FIELDS)})"
        )
    prior = d.get("prior")
    if prior is not None and not isinstance(prior, str):
        raise InvalidArgumentError(f"invalid field `prior` = {prior!r} in {path}: a path or null")
    if prior is not None:
        prior = os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(path)), prior))
    return {"lookahead": None if look is None else dict(look), "prior": prior}


def config_factory(path: str):
    """The agent factory of a map configuration file (``map_config:PATH``,
    :func:`load_map_config`): the map agent with the file's lookahead, started from its prior
    if it names one (declaring the prior's trial seeds, as :func:`prior_factory` does)."""
    cfg = load_map_config(path)
    if cfg["prior"] is not None:
        return prior_factory(cfg["prior"], cfg["lookahead"])
    look = cfg["lookahead"]

    def make(ctx):
        return ManipulationMapAgent.for_context(ctx, lookahead=look)

    return make


def write_map_config(path: str, lookahead: Optional[Dict[str, Any]], prior: Optional[str], **record: Any) -> None:
    """Write a map configuration file that :func:`config_factory` reads, the prior's path made
    relative to the file's directory, with ``record`` (how it was chosen) beside."""
    rel = None if prior is None else os.path.relpath(os.path.abspath(prior), os.path.dirname(os.path.abspath(path)))
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    with open(path, "w") as f:
        json.dump({"lookahead": lookahead, "prior": rel, **record}, f, indent=1, sort_keys=True)
        f.write("\n")


prior_agent = prior_factory
"""The old name of :func:`prior_factory`, kept for one release."""
