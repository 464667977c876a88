"""Training the map priors of :mod:`pmet.agents.prior` from the greedy map's final maps, the
weight (and the shape prior's bandwidth) chosen on validation trials.
"""

from __future__ import annotations

import math
from typing import Any, Dict, List, Optional, Sequence, Tuple

import numpy as np

from pmet._core import __version__ as pmet_version
from pmet.agents.map import ManipulationMapAgent
from pmet.agents.prior import GRID, PAPER_WEIGHT, OutlinePrior, ShapePrior, perimeter, shape_features, to_frame_c
from pmet.errors import InvalidArgumentError
from pmet.evaluation.runner import evaluate
from pmet.sim import load_scenario

TRAIN_SEED = 1000
"""Default harness seed of the training trials (``TRAIN_SEED + 1``: the validation trials)."""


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
) -> OutlinePrior:
    """The kernel regression of the module doc over (model, final map) pairs."""
    us, vs, ws, evs, per = [], [], [], [], []
    for model, keep, gain, v_c, omega in _learned(samples, initial_weight):
        us.append(np.asarray(model.push_positions)[keep])
        vs.append(v_c[keep])
        ws.append(omega[keep])
        evs.append(gain)
        per.append(np.full(keep.sum(), perimeter(np.asarray(model.push_points))))
    if not us:
        raise InvalidArgumentError("no training trial learned anything: cannot fit a map prior")
    u, v, om, ev, p = (np.concatenate(a) for a in (us, vs, ws, evs, per))
    grid = np.arange(GRID) / GRID
    du = np.abs(grid[:, None] - u[None, :])
    d = np.minimum(du, 1.0 - du) * p[None, :]  # arc length, m
    k = _exp(-0.5 * (d / bandwidth) ** 2) * ev[None, :]
    s = _row_sums(k)
    safe = np.where(s > 0, s, 1.0)
    return OutlinePrior(
        scenario=scenario,
        velocity=np.column_stack([_row_sums(k * v[None, :, j]) for j in range(v.shape[1])]) / safe[:, None],
        turn=_row_sums(k * om[None, :]) / safe,
        evidence=s,
        weight=weight,
    )


def _exp(x: np.ndarray) -> np.ndarray:
    """``exp`` element by element through the C library's ``exp``, not numpy's: numpy chooses its
    vectorised ``exp`` by the CPU's vector width, and a prior fitted on a CPU without AVX-512
    differed in its last bits from the shipped one (its golden hash)."""
    return np.fromiter(map(math.exp, x.ravel().tolist()), float, x.size).reshape(x.shape)


def _row_sums(a: np.ndarray) -> np.ndarray:
    """The sum of each row, correctly rounded (``math.fsum``): numpy's and BLAS's reductions
    add in an order that depends on the CPU's vector width, and so in their last bits."""
    return np.array([math.fsum(row) for row in a.tolist()], float)


def _final_maps(scenarios, trials: int, iterations: int, seed: int, progress: bool) -> List:
    """The (model, final map) pairs of the greedy map's training trials on every scenario."""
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
    return samples


def _validation_score(prior, scenarios, trials: int, iterations: int, seed: int, progress: bool) -> float:
    """The prior-started greedy agent's pushes to goal on validation trials, summed over the
    ``scenarios``: what a prior's weight (and bandwidth) is chosen by."""
    total = 0.0
    for sc in scenarios:
        r = evaluate(
            lambda ctx, p=prior: ManipulationMapAgent.for_context(ctx, prior=p),
            sc,
            trials,
            iterations,
            seed,
            progress=progress,
        )
        total += r["summary"]["pushes_to_goal"]
    return total


def train_prior(
    scenario: str = "peanut",
    trials: int = 80,
    iterations: int = 10,
    seed: int = TRAIN_SEED,
    validation_trials: int = 20,
    bandwidth: float = 0.005,
    weights: Sequence[float] = (0.3, 1.0, 2.0, 5.0, 10.0, 20.0),
    progress: bool = True,
) -> OutlinePrior:
    """Train a :class:`OutlinePrior` on ``scenario``: run the paper's agent for ``trials`` ×
    ``iterations`` (harness seed ``seed``), fit the prior to its final maps, then choose the
    prior's weight among ``weights`` by the mean pushes to goal of the prior-started agent
    on ``validation_trials`` other trials (harness seed ``seed + 1``; the smaller weight on a
    tie). Deterministic: the same arguments give the same prior, bit for bit."""

    for name, value, low in (("trials", trials, 1), ("iterations", iterations, 1), ("seed", seed, 0)):
        if isinstance(value, bool) or not isinstance(value, int) or value < low:
            raise InvalidArgumentError(f"invalid argument `{name}` = {value!r}: must be an int >= {low}")
    if not (isinstance(bandwidth, (int, float)) and math.isfinite(bandwidth) and bandwidth > 0):
        raise InvalidArgumentError(f"invalid argument `bandwidth` = {bandwidth!r}: must be a length > 0 m")
    if not weights or any(not (math.isfinite(w) and w > 0) for w in weights):
        raise InvalidArgumentError(f"invalid argument `weights` = {weights!r}: must be positive weights")
    samples = _final_maps([scenario], trials, iterations, seed, progress)
    # the scenario's own name (a JSON path names its file, the env its `name`)
    name = load_scenario(scenario)["name"]
    base = fit_prior(samples, name, bandwidth, weights[0])
    scores = []
    for w in weights:
        prior = OutlinePrior(name, base.velocity, base.turn, base.evidence, float(w))
        scores.append(_validation_score(prior, [scenario], validation_trials, iterations, seed + 1, progress))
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
        "pmet_version": pmet_version,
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
    validation_scenarios: Optional[Sequence[str]] = None,
) -> ShapePrior:
    """Train a :class:`ShapePrior` on several tables (``trials`` × ``iterations`` of the paper's
    agent on each, harness seed ``seed``), keeping at most ``max_samples`` entries (a seeded
    draw), and choose its bandwidth and weight by the mean pushes to goal over the same
    tables' ``validation_trials`` (harness seed ``seed + 1``). Evaluate it on a table it never
    saw. Deterministic.

    ``validation_scenarios``: choose them on these tables instead (``validation_trials`` trials
    each; on a suite split such as ``"suite:validation"``, its first ``validation_trials``
    tables), so that a prior fitted on ``train`` tables has its settings chosen on the
    ``validation`` split, as the benchmark's hygiene asks."""

    if validation_scenarios is not None and not list(validation_scenarios):
        raise InvalidArgumentError("invalid argument `validation_scenarios` = []: name at least one table")
    chooser = list(scenarios if validation_scenarios is None else validation_scenarios)
    samples = _final_maps(scenarios, trials, iterations, seed, progress)
    best, scores = None, []
    for bw in bandwidths:
        base = fit_shape_prior(samples, list(scenarios), float(bw), 0.3)
        if len(base.evidence) > max_samples:
            keep = np.sort(np.random.default_rng(seed).choice(len(base.evidence), max_samples, replace=False))
            base.features, base.targets, base.evidence = base.features[keep], base.targets[keep], base.evidence[keep]
        for w in weights:
            prior = ShapePrior(**{**base.__dict__, "weight": float(w)})
            total = _validation_score(prior, chooser, validation_trials, iterations, seed + 1, progress)
            scores.append(
                {"bandwidth": float(bw), "weight": float(w), "pushes_to_goal": round(total / len(chooser), 6)}
            )
            if best is None or total / len(chooser) < scores[best[0]]["pushes_to_goal"] - 1e-12:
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
        "validation_scenarios": chooser,
        "validation": scores,
        "samples": int(len(prior.evidence)),
        "maps": len(samples),
        "pmet_version": pmet_version,
    }
    return prior
