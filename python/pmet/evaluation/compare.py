"""Paired comparisons of two results documents over the same trial seeds."""

from __future__ import annotations

from typing import Any, Dict, List, Optional, Sequence, Tuple

import numpy as np

from pmet.errors import InvalidArgumentError
from pmet.evaluation.protocol import LADDER_MM
from pmet.evaluation.results import pushes_to_goal, upgrade
from pmet.evaluation.stats import bootstrap_ci, per_trial, rung_cis


def _pair(a: Dict[str, Any], b: Dict[str, Any]) -> Tuple[Dict[str, Any], Dict[str, Any]]:
    """Two results documents brought to the current schema, checked to be pairable: the same
    trial seeds (the same tables, start poses and goals), the same push budget and iterations a
    trial, and the same suite version, split and tables (paired table by table) or none."""
    a, b = upgrade(a), upgrade(b)
    if a.get("suite") != b.get("suite"):
        raise InvalidArgumentError(
            f"the two evaluations are on different tables: suite {a.get('suite')} against {b.get('suite')} "
            "(figures of different suite versions, splits or table counts are never compared)"
        )
    sa, sb = [r["seed"] for r in a["runs"]], [r["seed"] for r in b["runs"]]
    if sa != sb:
        raise InvalidArgumentError(
            f"the two evaluations did not use the same trial seeds: {sa[:3]}... against {sb[:3]}... "
            f"({len(sa)} and {len(sb)} trials)"
        )
    if a["max_pushes"] != b["max_pushes"]:
        raise InvalidArgumentError(
            f"the two evaluations have different push budgets (max_pushes {a['max_pushes']} and {b['max_pushes']}): "
            "their pushes to goal count a miss differently"
        )
    na, nb = ([len(r["iterations"]) for r in d["runs"]] for d in (a, b))
    if na != nb:
        raise InvalidArgumentError(
            f"the results of {a.get('agent')!r} and {b.get('agent')!r} have {max(na)} and {max(nb)} iterations a "
            "trial: their iterations cannot be paired"
        )
    return a, b


def paired_difference(a: Dict[str, Any], b: Dict[str, Any], seed: int = 0) -> Dict[str, Any]:
    """Paired difference of the mean pushes to goal per trial (a − b) over the same trial
    seeds, with a bootstrap 95% CI over trials. Schema-2 documents are upgraded first
    (:func:`upgrade`)."""
    a, b = _pair(a, b)
    pa = per_trial(a["runs"], lambda i: pushes_to_goal(i, a["max_pushes"]))
    pb = per_trial(b["runs"], lambda i: pushes_to_goal(i, b["max_pushes"]))
    d = pa - pb
    return {"mean_difference": float(d.mean()), "ci95": bootstrap_ci(d, seed), "per_trial": d.tolist()}


def ladder_difference(a: Dict[str, Any], b: Dict[str, Any], seed: int = 0) -> List[Dict[str, Any]]:
    """For each rung of the ladder, the paired difference (a − b) of the per-trial success
    rate and of the pushes to reach it, over the same trial seeds, with bootstrap 95% CIs over
    trials."""
    a, b = _pair(a, b)
    out = []
    for k, tol in enumerate(LADDER_MM):
        key = str(tol)
        rate = per_trial(a["runs"], lambda i: i["reached_mm"][key] is not None) - per_trial(
            b["runs"], lambda i: i["reached_mm"][key] is not None
        )
        to_reach = per_trial(a["runs"], lambda i: pushes_to_goal(i, a["max_pushes"], tol)) - per_trial(
            b["runs"], lambda i: pushes_to_goal(i, b["max_pushes"], tol)
        )
        ci_rate, ci_pushes = rung_cis(rate, to_reach, seed, k)
        out.append(
            {"tolerance_mm": tol, "mean_difference": float(rate.mean()), "ci95": ci_rate}
            | {"pushes_difference": float(to_reach.mean()), "pushes_ci95": ci_pushes}
        )
    return out


def iteration_range(text: str, what: str, iterations: int) -> Tuple[int, int]:
    """``"FIRST-LAST"`` (1-based, inclusive, as the docs number a trial's iterations) as the
    0-based slice ``(FIRST - 1, LAST)``, checked against the trials' ``iterations``."""
    try:
        first, last = (int(v) for v in str(text).split("-"))
    except ValueError:
        raise InvalidArgumentError(f"invalid argument `{what}` = {text!r}: not FIRST-LAST (e.g. 1-3)") from None
    if not 1 <= first <= last <= iterations:
        raise InvalidArgumentError(
            f"invalid argument `{what}` = {text!r}: needs 1 <= FIRST <= LAST <= {iterations}, the trials' iterations"
        )
    return first - 1, last


def pooled(docs: Sequence[Dict[str, Any]], reference: Optional[Dict[str, Any]] = None) -> np.ndarray:
    """Pushes to goal, trials × iterations, averaged over the results documents ``docs`` (the
    training seeds of one learner, say), each of which must pair (:func:`_pair`: the same trial
    seeds, budget, iterations and tables) with ``reference`` (default the first of them)."""
    if not docs:
        raise InvalidArgumentError("invalid argument `results` = []: give at least one results file")
    first = upgrade(docs[0] if reference is None else reference)
    mats = []
    for doc in docs:
        d = _pair(first, doc)[1]
        mats.append([[pushes_to_goal(i, d["max_pushes"]) for i in r["iterations"]] for r in d["runs"]])
        if len({len(row) for row in mats[-1]}) != 1:
            counts = sorted({len(row) for row in mats[-1]})
            raise InvalidArgumentError(f"the trials of {d.get('agent')!r} have different iteration counts: {counts}")
    return np.mean(np.asarray(mats, dtype=float), axis=0)


def _stat(values: np.ndarray, seed: int) -> Dict[str, Any]:
    """The mean of per-trial ``values`` with its bootstrap 95% CI over trials."""
    return {"mean": float(values.mean()), "ci95": bootstrap_ci(values, seed)}


def _per_trial(m: np.ndarray, early, late) -> Dict[str, np.ndarray]:
    """A pooled matrix's per-trial values: the whole trial's mean, and the ranges' and their change."""
    out = {"pushes_to_goal": m.mean(axis=1)}
    if early is not None:
        out["early"], out["late"] = m[:, slice(*early)].mean(axis=1), m[:, slice(*late)].mean(axis=1)
        out["late_minus_early"] = out["late"] - out["early"]
    return out


def _summary(ma: np.ndarray, early, late, seed: int, mb=None) -> Dict[str, Any]:
    """The per-trial values of ``ma`` (minus those of ``mb``: each trial's mean minus the other's,
    as :func:`paired_difference` takes them) with their CIs, and the iterations' means."""
    va, by = _per_trial(ma, early, late), ma.mean(axis=0)
    if mb is not None:
        vb, by = _per_trial(mb, early, late), by - mb.mean(axis=0)
        va = {k: v - vb[k] for k, v in va.items()}
    return {k: _stat(v, seed) for k, v in va.items()} | {"by_iteration": by.round(4).tolist()}


def results_comparison(
    a: Sequence[Dict[str, Any]],
    b: Sequence[Dict[str, Any]] = (),
    early: str = "",
    late: str = "",
    seed: int = 0,
) -> Dict[str, Any]:
    """What existing results documents say, without running anything: group ``a`` (one agent's
    results over its training seeds, or one result) pooled per trial (each trial's pushes to
    goal averaged over the group's documents), its bootstrap 95% CI over trials (``seed``), by
    iteration, and with ``early`` and ``late`` (``"1-3"``, ``"8-10"``) the change within a trial
    (late − early, per trial). With a group ``b`` on the same trial seeds, the same figures of
    the paired difference a − b. Every CI is over trials, the independent units."""
    ma = pooled(a)
    if bool(early) != bool(late):
        raise InvalidArgumentError(f"invalid arguments `early` = {early!r}, `late` = {late!r}: give both or neither")
    ranges = (None, None)
    if early:
        ranges = (iteration_range(early, "early", ma.shape[1]), iteration_range(late, "late", ma.shape[1]))
    out = {"trials": int(ma.shape[0]), "a": {"results": len(a)} | _summary(ma, *ranges, seed)}
    if b:
        mb = pooled(b, reference=a[0])  # the two groups are on the same trials
        out["b"] = {"results": len(b)} | _summary(mb, *ranges, seed)
        out["a_minus_b"] = _summary(ma, *ranges, seed, mb)
    return out
