"""The results document: per-iteration ladder records, the summary, the schema.

**The tolerance ladder.** Besides the paper's criterion (every control point within 1 mm of its
goal: the headline ``success``), every iteration records, from the ground truth of
``info["true_max_error"]`` after every push, when it first came within 1, 2, 5 and 10 mm
(``reached_mm``: the push count, 0 for already at the start, null for never), its smallest and
its final largest control-point error, and how it ended (``outcome``: ``success``, ``failure``
or ``truncation``). An iteration *succeeds at* a tolerance if it reached it: had that been the
env's ``success_tolerance``, the iteration would have ended there with success. The summary
gives each rung's success rate with a bootstrap CI over trials (iterations within a trial share
a table and a learning map, so trials are the independent units) and the fraction of
iterations within each tolerance after n pushes.

Schema: ``schema_version`` 4 on a suite split, 3 on one scenario (:data:`SCHEMA_VERSION`;
``CHANGELOG.md`` says what earlier versions held). :func:`upgrade` turns a version-2 document
into version 3 from its per-iteration records; :func:`paired_difference` refuses to pair
documents it cannot bring to one version, that differ in push budget, or that come from
different suite versions or splits.

**On a suite split** the document has a ``suite`` block (``version``, ``split``, ``tables``),
each trial (one per table) its ``table`` and ``family``, and the summary ``families``: per
family, its tables, pushes to goal with a bootstrap CI over its tables, and each rung's
success rate. The overall figures are a bootstrap over tables, as trials are tables.
"""

from __future__ import annotations

import json
import os
from typing import Any, Dict, List, Optional, Sequence

import numpy as np

from pmet._core import DEFAULT_MAX_PUSHES
from pmet._core import __version__ as pmet_version
from pmet.errors import InvalidArgumentError
from pmet.evaluation.protocol import LADDER_MM, SCENARIO_SCHEMA_VERSION, SCHEMA_VERSION
from pmet.evaluation.stats import bootstrap_ci, per_trial, rung_cis
from pmet.suite import split_of, version_of

PROVENANCE_FIELDS = ("sealed", "sandbox", "provenance", "signature")
"""The top-level fields of a results document that say how it was made, not what it scored:
``sealed`` (the agent ran in a process of its own), ``sandbox`` (under bubblewrap),
``provenance`` (the agent's artifact hash, the command, the versions) and ``signature``. The
golden checks and ``pmet verify`` compare documents without them (:func:`scored_bytes`), so that
the same evaluation run sealed or in process, signed or not, is the same result."""


def scored_bytes(doc: Dict[str, Any]) -> bytes:
    """The bytes :func:`write_document` writes for ``doc`` without its
    :data:`PROVENANCE_FIELDS`: what the golden hashes are taken over, and what ``pmet verify``
    compares."""
    return dumps({k: v for k, v in doc.items() if k not in PROVENANCE_FIELDS})


def dumps(doc: Dict[str, Any]) -> bytes:
    """A results document as its file's bytes: one-space indent, sorted keys, a final newline."""
    return (json.dumps(doc, indent=1, sort_keys=True) + "\n").encode()


def ladder_record(errors_m: Sequence[float]) -> Dict[str, Any]:
    """The ladder fields of one iteration from its true largest control-point errors (m): at
    the start and after each push."""
    e = np.asarray(errors_m, dtype=float)
    reached = {}
    for tol in LADDER_MM:
        hit = np.flatnonzero(e <= tol * 1e-3)
        reached[str(tol)] = int(hit[0]) if hit.size else None
    return {"reached_mm": reached, "min_error_mm": round(float(e.min()) * 1e3, 6)}


def pushes_to_goal(iteration: Dict[str, Any], max_pushes: int, tolerance_mm: int = 1) -> int:
    """An iteration's pushes to goal at ``tolerance_mm`` (a rung of :data:`LADDER_MM`; 1 mm,
    the paper's criterion, is the headline): the push at which it first came within the
    tolerance, or the whole budget ``max_pushes`` if it never did, however it ended (a
    failure after 3 pushes scores the budget, as a truncation does)."""
    hit = iteration["reached_mm"][str(tolerance_mm)]
    return int(max_pushes) if hit is None else int(hit)


def _ladder_summary(runs: List[Dict[str, Any]], max_pushes: int, seed: int) -> Dict[str, Any]:
    its = [i for r in runs for i in r["iterations"]]
    rungs = []
    for k, tol in enumerate(LADDER_MM):
        key = str(tol)
        rate = per_trial(runs, lambda i: i["reached_mm"][key] is not None)
        to_reach = per_trial(runs, lambda i: pushes_to_goal(i, max_pushes, tol))
        within = [
            float(np.mean([h is not None and h <= n for h in (i["reached_mm"][key] for i in its)]))
            for n in range(max_pushes + 1)
        ]
        ci_rate, ci_pushes = rung_cis(rate, to_reach, seed, k)
        rungs.append(
            {"tolerance_mm": tol, "success_rate": float(rate.mean()), "ci95": ci_rate}
            | {"pushes_to_reach": float(to_reach.mean()), "pushes_to_reach_ci95": ci_pushes}
            | {"within_after_pushes": [round(w, 6) for w in within]}
        )
    e_min = np.array([i["min_error_mm"] for i in its])
    e_fin = np.array([i["final_error_mm"] for i in its])

    def q(a):
        return {
            "median": round(float(np.median(a)), 3),
            "q25": round(float(np.percentile(a, 25)), 3),
            "q75": round(float(np.percentile(a, 75)), 3),
        }

    return {
        "rungs": rungs,
        "min_error_mm": q(e_min),
        "final_error_mm": q(e_fin),
        "outcomes": _outcomes(its),
    }


def _outcomes(its: List[Dict[str, Any]]) -> Dict[str, int]:
    """How many iterations ended each way; ``agent_error`` (a sealed agent's fault) only where
    there was one, so that a clean document keeps its bytes."""
    out = {o: sum(i["outcome"] == o for i in its) for o in ("success", "failure", "truncation")}
    errors = sum(i["outcome"] == "agent_error" for i in its)
    if errors:
        out["agent_error"] = errors
    return out


def summarize(
    runs: List[Dict[str, Any]], iterations: int, seed: int, max_pushes: int = DEFAULT_MAX_PUSHES
) -> Dict[str, Any]:
    """The summary of a results document from its trials' records: the headline pushes to goal
    (:func:`pushes_to_goal` at 1 mm) with a bootstrap CI over trials, the same per iteration,
    the success rate, the pushes actually made, and the whole ladder."""
    goal = np.array([[pushes_to_goal(it, max_pushes) for it in r["iterations"]] for r in runs], dtype=float)
    made = np.array([[it["pushes"] for it in r["iterations"]] for r in runs], dtype=float)
    success = np.array([[it["success"] for it in r["iterations"]] for r in runs], dtype=float)
    per_iter = []
    for i in range(iterations):
        per_iter.append(
            {
                "iteration": i + 1,
                "pushes_to_goal": float(goal[:, i].mean()),
                "ci95": bootstrap_ci(goal[:, i], seed + i),
                "success_rate": float(success[:, i].mean()),
            }
        )
    return {
        "pushes_to_goal": float(goal.mean()),
        "pushes_to_goal_ci95": bootstrap_ci(goal.mean(axis=1), seed),
        "pushes_made": float(made.mean()),
        "success_rate": float(success.mean()),
        "per_iteration": per_iter,
        "ladder": _ladder_summary(runs, max_pushes, seed),
    }


def upgrade(doc: Dict[str, Any]) -> Dict[str, Any]:
    """A results document in the current schema: a version-3 one as it is, a version-2 one
    rebuilt from its per-iteration records (pushes to goal and every rung counted against
    the budget; ``upgraded_from`` says so). Version 1 has no ladder records to count from and
    is refused."""
    v = doc.get("schema_version", 1)
    if v in (SCENARIO_SCHEMA_VERSION, SCHEMA_VERSION):
        return doc
    if v != 2:
        raise InvalidArgumentError(
            f"a results file of schema_version {v} cannot be compared with schema {SCHEMA_VERSION}: it has no "
            "per-iteration ladder records to count pushes to goal from; evaluate the agent again"
        )
    out = dict(doc)
    out["schema_version"] = SCENARIO_SCHEMA_VERSION
    out["upgraded_from"] = v
    out.setdefault("privileged", False)
    out["runs"] = [
        {**r, "iterations": [{**i, "pushes_to_goal": pushes_to_goal(i, doc["max_pushes"])} for i in r["iterations"]]}
        for r in doc["runs"]
    ]
    out["summary"] = summarize(doc["runs"], doc["iterations"], doc["seed"], doc["max_pushes"])
    return out


def results_document(
    agent: str,
    scenario: str,
    trials: int,
    iterations: int,
    seed: int,
    max_pushes: int,
    action_mode: str,
    runs: List[Dict[str, Any]],
    privileged: bool = False,
    sealed: bool = False,
    sandbox: bool = False,
    key_commitment: Optional[str] = None,
) -> Dict[str, Any]:
    """The results document from the trials' records (in trial order); on a suite split
    (``scenario="suite:SPLIT"``, one trial per table) schema 4 with the suite block and the
    families. ``sealed`` / ``sandbox``: where the agent ran (:data:`PROVENANCE_FIELDS`);
    ``key_commitment``: the SHA-256 of the evaluator's key of a private evaluation (whose
    records list no trial seed or table)."""
    split = split_of(scenario)
    doc = {
        "schema_version": SCENARIO_SCHEMA_VERSION if split is None else SCHEMA_VERSION,
        "agent": agent,
        "privileged": bool(privileged),
        "sealed": bool(sealed),
        "sandbox": bool(sandbox),
        "scenario": scenario,
        "trials": trials,
        "iterations": iterations,
        "seed": seed,
        "max_pushes": max_pushes,
        "action_mode": action_mode,
        "pmet_version": pmet_version,
        "runs": runs,
        "summary": summarize(runs, iterations, seed, max_pushes),
    }
    if key_commitment is not None:
        doc["key_commitment"] = key_commitment
    if split is not None:
        doc["suite"] = {"version": version_of(scenario), "split": split, "tables": trials}
        doc["summary"]["families"] = family_summary(runs, seed, max_pushes)
    return doc


def family_summary(runs: List[Dict[str, Any]], seed: int, max_pushes: int) -> Dict[str, Any]:
    """Per family of a suite evaluation's trials (one per table, each naming its ``family``):
    the tables, the mean pushes to goal with a bootstrap CI over the family's tables, and each
    rung's success rate."""
    out: Dict[str, Any] = {}
    for k, family in enumerate(sorted({r["family"] for r in runs})):
        fr = [r for r in runs if r["family"] == family]
        goal = per_trial(fr, lambda i: pushes_to_goal(i, max_pushes))
        out[family] = {
            "tables": len(fr),
            "pushes_to_goal": float(goal.mean()),
            "pushes_to_goal_ci95": bootstrap_ci(goal, seed + 104729 * (k + 1)),
            "success_rate": {
                str(tol): float(per_trial(fr, lambda i: i["reached_mm"][str(tol)] is not None).mean())
                for tol in LADDER_MM
            },
        }
    return out


def write_document(doc: Dict[str, Any], path: str) -> None:
    """Write a results document as the JSON file that is a pure function of its arguments
    (one-space indent, sorted keys, a final newline; nothing that is not in ``doc``)."""
    os.makedirs(os.path.dirname(path) or ".", exist_ok=True)
    with open(path, "wb") as f:
        f.write(dumps(doc))


document = results_document
"""The old name of :func:`results_document`, kept for one release."""
