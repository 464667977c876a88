"""Results that verify: a results file checked against its own records, signed, and re-run.

- :func:`check_document`: the summary, every CI and the ladder recomputed from the
  per-iteration records and compared with the file's; its trial seeds, tables and families
  against the protocol (a public file's seeds are ``seed · 10007 + t`` and its tables ``t``); the
  fields every file must have (``privileged``, ``sealed``). A file edited by hand fails here,
  naming the file and the field.
- :func:`sign_document` / :func:`verify_signature` (from :mod:`pmet.evaluation.signing`, re-exported
  here): an Ed25519 signature over the file's
  canonical bytes (the file as pmet writes it, without its ``signature``), with the
  ``cryptography`` package (pyca's, the maintained binding of OpenSSL's Ed25519). A consistent
  forgery (a file rebuilt with pmet's own code from made-up records) passes
  :func:`check_document`; only a signature by a key the reader trusts tells it apart.
- :func:`reevaluate`: run a file's evaluation again (``pmet verify FILE [--secret KEY]``) and
  compare the bytes, apart from the provenance fields.
"""

from __future__ import annotations

import json
from typing import Any, Dict, List, Optional, Sequence

from pmet.errors import InvalidArgumentError
from pmet.evaluation.protocol import SCENARIO_SCHEMA_VERSION, SCHEMA_VERSION, trial_seed
from pmet.evaluation.results import PROVENANCE_FIELDS, family_summary, pushes_to_goal, scored_bytes, summarize
from pmet.evaluation.signing import (  # noqa: F401  (re-exported: the verification's API)
    SIGNATURE_ALGORITHM,
    canonical_bytes,
    load_public_key,
    load_signing_key,
    public_hex,
    sign_document,
    verify_signature,
    write_signing_key,
)
from pmet.suite import family, split_of, table_name, version_of

REQUIRED = (
    "schema_version",
    "agent",
    "privileged",
    "sealed",
    "scenario",
    "trials",
    "iterations",
    "seed",
    "max_pushes",
    "action_mode",
    "runs",
    "summary",
)
"""The fields every checked results file has (a file of before the sealed evaluation, which has
no ``sealed``, is refused: re-evaluate it)."""


def _bad(path: str, field: str, why: str) -> InvalidArgumentError:
    return InvalidArgumentError(f"results file {path}: field `{field}`: {why}")


def _canon(x: Any) -> str:
    return json.dumps(x, sort_keys=True)


def _check_fields(doc: Dict[str, Any], path: str) -> None:
    for f in REQUIRED:
        if f not in doc:
            raise _bad(path, f, "missing (re-evaluate the agent with this pmet: every file says how it ran)")
    for f in ("privileged", "sealed"):
        if not isinstance(doc[f], bool):
            raise _bad(path, f, f"must be true or false, not {doc[f]!r}")
    want = SCHEMA_VERSION if split_of(doc["scenario"]) is not None else SCENARIO_SCHEMA_VERSION
    if doc["schema_version"] != want:
        raise _bad(path, "schema_version", f"is {doc['schema_version']!r}, a file of {doc['scenario']} has {want}")
    for f in ("trials", "iterations", "seed", "max_pushes"):
        if not isinstance(doc[f], int) or isinstance(doc[f], bool) or doc[f] < (0 if f == "seed" else 1):
            raise _bad(path, f, f"is {doc[f]!r}, not a protocol value")


def _check_iteration(it: Dict[str, Any], where: str, i: int, max_pushes: int, path: str) -> None:
    if it.get("iteration") != i + 1:
        raise _bad(path, f"{where}.iteration", f"is {it.get('iteration')!r}, expected {i + 1}")
    reached = it.get("reached_mm", {})
    n = it.get("pushes")
    hits = [reached.get(str(t)) for t in (1, 2, 5, 10)]
    if not isinstance(n, int) or any(h is not None and not (isinstance(h, int) and 0 <= h <= n) for h in hits):
        raise _bad(path, f"{where}.reached_mm", "a rung reached at a push the iteration did not make")
    for a, b in zip(hits, hits[1:]):  # a looser rung is reached no later than a tighter one
        if a is not None and (b is None or b > a):
            raise _bad(path, f"{where}.reached_mm", "a tighter tolerance reached before a looser one")
    if it.get("pushes_to_goal") != pushes_to_goal(it, max_pushes):
        raise _bad(path, f"{where}.pushes_to_goal", "disagrees with the iteration's own ladder record")
    if it.get("success") and it.get("outcome") != "success":
        raise _bad(path, f"{where}.outcome", "a success that did not end in success")


def _check_runs(doc: Dict[str, Any], path: str) -> None:
    runs, split, v = doc["runs"], split_of(doc["scenario"]), version_of(doc["scenario"])
    private = "key_commitment" in doc
    if not isinstance(runs, list) or len(runs) != doc["trials"]:
        raise _bad(
            path,
            "runs",
            f"holds {len(runs) if isinstance(runs, list) else runs!r} trials, `trials` says {doc['trials']}",
        )
    for t, r in enumerate(runs):
        where = f"runs[{t}]"
        if r.get("trial") != t + 1:
            raise _bad(path, f"{where}.trial", f"is {r.get('trial')!r}, expected {t + 1}")
        want_seed = None if private else trial_seed(doc["seed"], t)
        if r.get("seed") != want_seed:
            raise _bad(path, f"{where}.seed", f"is {r.get('seed')!r}, the protocol's is {want_seed!r}")
        if split is not None:
            table = "private" if private else table_name(split, t, v)
            if r.get("table") != table:
                raise _bad(path, f"{where}.table", f"is {r.get('table')!r}, the protocol's is {table!r}")
            if not private and r.get("family") != family(split, t, v):
                raise _bad(path, f"{where}.family", f"is {r.get('family')!r}, table {table} is a {family(split, t, v)}")
        its = r.get("iterations")
        if not isinstance(its, list) or len(its) != doc["iterations"]:
            raise _bad(path, f"{where}.iterations", f"does not hold the protocol's {doc['iterations']} iterations")
        for i, it in enumerate(its):
            _check_iteration(it, f"{where}.iterations[{i}]", i, doc["max_pushes"], path)


def check_document(doc: Dict[str, Any], path: str = "<document>") -> None:
    """Refuse a results document whose summary, trial seeds, tables or protocol disagree with
    its per-iteration records, or that lacks ``privileged`` or ``sealed``: an
    :class:`~pmet.errors.InvalidArgumentError` naming ``path`` and the field. It recomputes the
    summary, every CI, the ladder and (on a split) the families from the records."""
    if not isinstance(doc, dict):
        raise InvalidArgumentError(f"results file {path}: not a JSON object")
    _check_fields(doc, path)
    _check_runs(doc, path)
    split = split_of(doc["scenario"])
    if split is not None:
        want = {"version": version_of(doc["scenario"]), "split": split, "tables": doc["trials"]}
        if doc.get("suite") != want:
            raise _bad(path, "suite", f"is {doc.get('suite')!r}, the protocol's is {want!r}")
    summary = summarize(doc["runs"], doc["iterations"], doc["seed"], doc["max_pushes"])
    if split is not None:
        summary["families"] = family_summary(doc["runs"], doc["seed"], doc["max_pushes"])
    stored = doc["summary"]
    for k in sorted(set(summary) | set(stored)):
        if _canon(summary.get(k)) != _canon(stored.get(k)):
            raise _bad(path, f"summary.{k}", "disagrees with the per-iteration records it summarizes")


# -- re-running a file ----------------------------------------------------------------------------


def first_difference(a: Any, b: Any, at: str = "") -> Optional[str]:
    """The path of the first value where ``a`` and ``b`` differ (None if equal)."""
    if isinstance(a, dict) and isinstance(b, dict):
        for k in sorted(set(a) | set(b)):
            if k not in a or k not in b:
                return f"{at}.{k}".lstrip(".")
            d = first_difference(a[k], b[k], f"{at}.{k}")
            if d:
                return d
        return None
    if isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            return f"{at} (length {len(a)} vs {len(b)})"
        for k, (x, y) in enumerate(zip(a, b)):
            d = first_difference(x, y, f"{at}[{k}]")
            if d:
                return d
        return None
    return None if _canon(a) == _canon(b) else at.lstrip(".") or "<document>"


def reevaluate(doc: Dict[str, Any], key: Any = None, progress: bool = False) -> Dict[str, Any]:
    """Run ``doc``'s evaluation again as it ran (the agent sealed or in process, in the sandbox if
    it was; a private one under ``key``, whose commitment must be the file's) and return
    ``{"same", "difference", "document"}``: whether its bytes, apart from the provenance fields
    (:data:`~pmet.evaluation.results.PROVENANCE_FIELDS`), are the file's."""
    from pmet.evaluation.runner import Sealing, evaluate

    private = doc.get("key_commitment")
    if private and key is None:
        raise InvalidArgumentError(
            "invalid argument `secret`: the file is a private evaluation (key_commitment "
            f"{private[:12]}…); give its key (--secret KEY), once it has been revealed"
        )
    if key is not None and key.commitment != private:
        raise InvalidArgumentError(
            f"invalid argument `secret` = {key.path!r}: its commitment {key.commitment[:12]}… is not the file's "
            f"{str(private)[:12]}…"
        )
    mode = "auto" if doc.get("sealed") else "in-process"
    r = evaluate(
        doc["agent"],
        doc["scenario"],
        doc["trials"],
        doc["iterations"],
        doc["seed"],
        doc["max_pushes"],
        doc["action_mode"],
        progress=progress,
        sealing=Sealing(mode, sandbox=bool(doc.get("sandbox"))),
        key=key,
        push_angles=bool(doc.get("push_angles", False)),
    )
    new = {k: v for k, v in r.items() if k not in ("wall_time", "final_map", "final_control_points")}
    same = scored_bytes(new) == scored_bytes(doc)
    drop = set(PROVENANCE_FIELDS)
    diff = (
        None
        if same
        else first_difference(
            {k: v for k, v in doc.items() if k not in drop}, {k: v for k, v in new.items() if k not in drop}
        )
    )
    return {"same": same, "difference": diff, "document": new}


def load_checked(paths: Sequence[str], trust: Sequence[str] = ()) -> List[Dict[str, Any]]:
    """The results files at ``paths``, each checked (:func:`check_document`) and its signature
    verified (``_verified``: the public key, or None); with ``trust`` (public keys), a file not
    signed by one of them is refused."""
    trusted = {load_public_key(t) for t in trust}
    docs = []
    for p in paths:
        try:
            with open(p) as f:
                doc = json.load(f)
        except (OSError, ValueError) as e:
            raise InvalidArgumentError(f"results file {p}: {e}") from None
        check_document(doc, p)
        ok, pub = verify_signature(doc)
        if trusted and not (ok and pub in trusted):
            why = "is not signed" if pub is None else ("has a bad signature" if not ok else f"is signed by {pub[:12]}…")
            raise InvalidArgumentError(f"results file {p}: field `signature`: it {why}, not by a trusted key (--trust)")
        if pub is not None and not ok:
            raise InvalidArgumentError(
                f"results file {p}: field `signature`: it does not verify (the file was changed)"
            )
        doc["_verified"] = pub if ok else None
        docs.append(doc)
    return docs
