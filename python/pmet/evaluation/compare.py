"""Paired comparisons of two results documents over the same trial seeds."""

from __future__ import annotations

from typing import Any, Dict, List, Tuple

from pmet.errors import InvalidArgumentError
from pmet.evaluation.protocol import LADDER_MM
from pmet.evaluation.results import pushes_to_goal, upgrade
from pmet.evaluation.stats import bootstrap_ci, per_trial, rung_cis


def _pair(a: Dict[str, Any], b: Dict[str, Any]) -> Tuple[Dict[str, Any], Dict[str, Any]]:
    """Two results documents brought to the current schema, checked to be pairable: the same
    trial seeds (the same tables, start poses and goals), the same push budget, and the same
    suite version, split and tables (paired table by table) or none."""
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
