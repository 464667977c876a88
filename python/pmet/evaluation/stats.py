"""Statistics over trials, the independent units of an evaluation (a trial's iterations share
a table and a learning map).
"""

from __future__ import annotations

from typing import Any, Callable, Dict, List

import numpy as np


def per_trial(runs: List[Dict[str, Any]], f: Callable[[Dict[str, Any]], float]) -> np.ndarray:
    """The mean of ``f`` over each trial's iterations, one value per trial (trials are the
    independent units: a trial's iterations share a table and a learning map)."""
    return np.array([np.mean([f(i) for i in r["iterations"]]) for r in runs], dtype=float)


def bootstrap_ci(values: np.ndarray, seed: int, n: int = 2000, level: float = 0.95) -> List[float]:
    """Percentile bootstrap CI of the mean (seeded)."""
    values = np.asarray(values, dtype=float)
    if len(values) < 2:
        return [float(values.mean()), float(values.mean())] if len(values) else [float("nan")] * 2
    rng = np.random.default_rng(seed)
    means = rng.choice(values, size=(n, len(values)), replace=True).mean(axis=1)
    lo, hi = np.percentile(means, [100 * (1 - level) / 2, 100 * (1 + level) / 2])
    return [float(lo), float(hi)]


def rung_cis(values: np.ndarray, pushes: np.ndarray, seed: int, k: int):
    """The bootstrap CIs of rung ``k`` (0-based) of the ladder: of its per-trial ``values``
    (success rates, or their differences) and of its per-trial ``pushes`` to reach it, each
    from its own seed, so that every rung's intervals are reproducible apart."""
    return bootstrap_ci(values, seed + 7919 * (k + 1)), bootstrap_ci(pushes, seed + 7919 * (k + 1) + 1)
