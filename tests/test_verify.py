"""Results that verify: forged files refused by the leaderboard, signatures, and re-running a
file (``pmet verify``) for the same bytes. Each forgery is one an adversarial review made on the
leaderboard before it checked anything, which then ranked it first."""

import copy
import json
import subprocess
import sys

import pytest
from pmet.errors import InvalidArgumentError
from pmet.evaluation import leaderboard as lb
from pmet.evaluation.keys import EvaluatorKey, write_key
from pmet.evaluation.results import results_document, write_document
from pmet.evaluation.runner import evaluate
from pmet.evaluation.verify import (
    check_document,
    load_signing_key,
    reevaluate,
    sign_document,
    verify_signature,
    write_signing_key,
)

ARGS = dict(trials=3, iterations=2, max_pushes=10, progress=False)


def _doc(agent, scenario="suite:test", **kw):
    r = evaluate(agent, scenario, **{**ARGS, **kw})
    return {k: v for k, v in r.items() if k not in ("wall_time", "final_map", "final_control_points")}


@pytest.fixture(scope="module")
def docs():
    return {"map": _doc("manipulation_map"), "random": _doc("random")}


def _write(tmp_path, name, doc):
    p = tmp_path / f"{name}.json"
    write_document(doc, str(p))
    return str(p)


def test_a_hand_edited_summary_is_refused_naming_the_field(docs, tmp_path):
    forged = copy.deepcopy(docs["random"])
    forged["summary"]["pushes_to_goal"] = 1.0  # it ranked first at 1.00 beside its own 0 % at 1 mm
    with pytest.raises(InvalidArgumentError, match=r"forged\.json: field `summary\.pushes_to_goal`"):
        lb.load([_write(tmp_path, "forged", forged), _write(tmp_path, "map", docs["map"])])
    forged = copy.deepcopy(docs["random"])
    forged["runs"][1]["iterations"][0]["pushes_to_goal"] = 1
    with pytest.raises(InvalidArgumentError, match=r"runs\[1\]\.iterations\[0\]\.pushes_to_goal"):
        check_document(forged, "f.json")
    forged = copy.deepcopy(docs["random"])
    forged["runs"][0]["iterations"][0]["reached_mm"]["1"] = 0  # reached 1 mm before 2 mm
    with pytest.raises(InvalidArgumentError, match=r"reached_mm"):
        check_document(forged, "f.json")


def test_a_file_without_privileged_or_sealed_is_refused(docs, tmp_path):
    for field in ("privileged", "sealed"):
        d = copy.deepcopy(docs["random"])
        del d[field]
        with pytest.raises(InvalidArgumentError, match=f"field `{field}`: missing"):
            lb.load([_write(tmp_path, field, d)])


def test_seeds_tables_and_protocol_must_be_the_protocols(docs):
    for path, value, field in (
        (("runs", 0, "seed"), 12345, r"runs\[0\]\.seed"),
        (("runs", 1, "table"), "suite:test/7", r"runs\[1\]\.table"),
        (("runs", 2, "family"), "crescent", r"runs\[2\]\.family"),
        (("trials",), 4, r"`runs`"),
    ):
        d = copy.deepcopy(docs["map"])
        target = d
        for k in path[:-1]:
            target = target[k]
        target[path[-1]] = value
        with pytest.raises(InvalidArgumentError, match=field):
            check_document(d, "f.json")


def test_a_consistent_forgery_passes_the_checks_but_not_the_trust(docs, tmp_path):
    """Rebuilt with pmet's own results_document from made-up records, a file is consistent:
    only a signature by a trusted key tells it apart."""
    runs = copy.deepcopy(docs["map"]["runs"])
    for r in runs:
        for it in r["iterations"]:
            it.update(pushes=1, pushes_to_goal=1, success=True, outcome="success", failure=None)
            it["reached_mm"] = {k: 1 for k in it["reached_mm"]}
    forged = results_document("random", "suite:test", 3, 2, 0, 10, "continuous", runs, sealed=True)
    check_document(forged, "forged.json")
    assert forged["summary"]["pushes_to_goal"] == 1.0
    key, pub = tmp_path / "sign", None
    pub = write_signing_key(str(key))
    honest = sign_document(docs["map"], load_signing_key(str(key)))
    paths = [_write(tmp_path, "forged", forged), _write(tmp_path, "honest", honest)]
    with pytest.raises(InvalidArgumentError, match=r"forged\.json: field `signature`: it is not signed"):
        lb.load(paths, trust=[str(key) + ".pub"])
    # signed by the forger's own key: still not a trusted one
    other = tmp_path / "other"
    write_signing_key(str(other))
    resigned = sign_document(forged, load_signing_key(str(other)))
    with pytest.raises(InvalidArgumentError, match="signed by .*not by a trusted key"):
        lb.load([_write(tmp_path, "resigned", resigned)], trust=[pub])
    (row,) = lb.rows(lb.load([paths[1]], trust=[pub]))
    assert row["verified"] == pub


def test_a_signed_file_changed_afterwards_does_not_verify(docs, tmp_path):
    write_signing_key(str(tmp_path / "k"))
    signed = sign_document(docs["map"], load_signing_key(str(tmp_path / "k")))
    assert verify_signature(signed)[0]
    p = _write(tmp_path, "signed", signed)
    text = open(p).read().replace('"agent": "manipulation_map"', '"agent": "manipulation_map_lookahead"')
    open(p, "w").write(text)
    with pytest.raises(InvalidArgumentError, match="does not verify"):
        lb.load([p])
    assert not verify_signature(json.loads(text))[0]


def test_rows_are_paired_only_on_the_same_key(docs, tmp_path):
    key = EvaluatorKey(bytes(range(32)))
    private_map = _doc("manipulation_map", key=key)
    paths = [_write(tmp_path, n, d) for n, d in (("map", docs["map"]), ("random", docs["random"]))]
    paths.append(_write(tmp_path, "pmap", private_map))
    # the public and the private map are two evaluations: both are rows, each its key's baseline
    rows = {(r["agent"], r["key"] or ""): r for r in lb.rows(lb.load(paths))}
    assert len(rows) == 3 and rows[("random", "")]["vs_map"] is not None
    rows = lb.rows(lb.load(paths[1:]))  # random (public) and the private map: not paired
    assert all(r["vs_map"] is None for r in rows)
    rows = lb.rows(lb.load(paths[:2]))
    assert [r["vs_map"] is None for r in rows] == [True, False]
    assert "sealed" in rows[0]["ran"] or rows[0]["ran"] == "sealed"


def test_pmet_verify_reruns_a_public_and_a_private_file(tmp_path):
    run = lambda *a: subprocess.run(  # noqa: E731
        [sys.executable, "-m", "pmet", *a], capture_output=True, text=True, cwd=tmp_path, timeout=900
    )
    pub = tmp_path / "public.json"
    args = ["--trials", "2", "--iterations", "2", "--max-pushes", "8", "--quiet"]
    assert run("eval", "--agent", "manipulation_map", *args, "--output", str(pub)).returncode == 0
    r = run("verify", str(pub), "--quiet")
    assert r.returncode == 0 and "the same bytes" in r.stdout, r.stdout + r.stderr
    key = tmp_path / "k.json"
    write_key(str(key))
    priv = tmp_path / "private.json"
    assert run("eval", "--agent", "random", *args, "--secret", str(key), "--output", str(priv)).returncode == 0
    r = run("verify", str(priv), "--quiet")
    assert r.returncode == 2 and "give its key" in r.stderr, r.stderr
    r = run("verify", str(priv), "--secret", str(key), "--quiet")
    assert r.returncode == 0 and "the same bytes" in r.stdout, r.stdout + r.stderr
    # a file whose records were changed consistently re-runs to other bytes
    doc = json.loads(pub.read_text())
    doc["runs"][0]["iterations"][0]["final_error_mm"] += 1.0
    assert reevaluate(doc)["difference"] == "runs[0].iterations[0].final_error_mm"
