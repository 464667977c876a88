"""Golden files: the sha256 of seeded outputs that a restructuring must keep, byte for byte.
Each hash was made on the code before it; a change that alters one changes results and must
say so in CHANGELOG.md (and update the hash here, with the reason in its commit).

A results file is hashed over its scored bytes (:func:`pmet.evaluation.results.scored_bytes`:
the file without its provenance fields, ``sealed``, ``sandbox``, ``provenance`` and
``signature``), which are the bytes whole files had before those fields existed: so the hashes
below are the ones made before them, and the same evaluation sealed or in process, signed or
not, holds them alike."""

import hashlib
import json
import os
import subprocess
import sys

import pytest
from pmet.evaluation.results import scored_bytes
from pmet.evaluation.runner import evaluate
from pmet.evaluation.sweep import sweep
from pmet.learn.prior import train_prior

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

EVAL = {
    ("manipulation_map", "peanut"): "aff676a4085eda11632c30ff1c086e204e4d48f152a1d188849e9400bb56ffbd",
    ("manipulation_map", "kidney"): "6571108e2943386489dba3ccbc7997fa0632735b6f8780d25d401dab53bc7204",
    ("manipulation_map_lookahead", "peanut"): "7281c51a7f33a2f5a6ca677891969e807cfbd578d7f25a43981c6e57fd6a1ea3",
    ("manipulation_map_lookahead", "kidney"): "32deb887572ead13a3423b1aa130fea7f7cc9bbe78e387235aacce31a3729fe4",
    (
        "map_prior:models/prior-peanut.json",
        "peanut",
    ): "937c50019dfea79d46718b789fb5a5805ba4cdd4e7165a123867dc0c61cc3b26",
    (
        "map_prior:models/prior-kidney.json",
        "kidney",
    ): "e6b6ae438599aa441ed7561dcff528290ff0ecab435c7d89e87cfd62388e8c17",
}
"""`pmet eval --agent A --scenario S --trials 10 --iterations 10 --seed 0` (from the repository root)."""

SWEEP = {
    "eval-manipulation_map-peanut-2x2-seed0.json": "f07e8ae6ca80dfe18c3a8824eaf57e128315b36b40ddc5b56b15e3e92eb7702d",
    "eval-manipulation_map-peanut-2x2-seed1.json": "2f76b1db44555687b4fb2893434728998f48854fdf80fa0c6b9123ccb2ca796e",
    "eval-manipulation_map-kidney-2x2-seed0.json": "7035b551e75e68c2c5a297c58f43f546dcb7c41aa22dec90566dc8fce09028dc",
    "eval-manipulation_map-kidney-2x2-seed1.json": "fe645169d3ba8a8e4ac777632b862f60ec7ce2340eff6fb60036ed0269b5da79",
    "eval-random-peanut-2x2-seed0.json": "95e6810f40bc069bab787315c6ee1be12f5020a58f07553bcbf783e44365cabe",
    "eval-random-peanut-2x2-seed1.json": "1b6f9c314296169bea3d7cf1ed95bd72f3bb716a4a399abe6c2152f13cd1aa8d",
    "eval-random-kidney-2x2-seed0.json": "7034272bd5ae2a430ff3d3b9cc131818b90642a26532eed6dc2e25a3e1710516",
    "eval-random-kidney-2x2-seed1.json": "cdc332a619c999888b9c7ebd00cafc1038fe75d64f10f0e7658d44234085b455",
    "summary.md": "74e052cb7a5fb4857590ad997916b80613bc1b623db24f37fdbe45e5b7963c83",
}
"""`pmet sweep --agents manipulation_map,random --scenarios peanut,kidney --seeds 0,1 --trials 2
--iterations 2`."""

SCENARIOS = {
    "peanut": "46695ee32cb01acbb90c8c656c2979d0ccdcc8b718a123efb80a7a719bac5fee",
    "peanut-sticky-small": "97fb125d93d856ac118352dc11a28335b60bb4b5a1eb8e3e07d755b8cd2f04b2",
    "peanut-sticky-large": "3e50d31bde94df7bdf4ad025ccb10505f20085d53d8c8678f5b05048ffac884a",
    "kidney": "6e49c373ea83fb793aa88a0831db5dc812b735915c04555e0c93d7995a5ffc74",
    "disc": "9fc1ab72516aae048c11ff3eb6e17d23f8c5b1fa82ea89105c2feea7fe811ae9",
    "ellipse": "c0f6400cdd5c28d5b04f9166accad08a37c9d049826a58780b95bf3d47692a01",
}
"""`pmet scenario NAME` of the six shipped scenarios (made before the table suite)."""

EVAL_SHIPPED = {
    "peanut": "f07e8ae6ca80dfe18c3a8824eaf57e128315b36b40ddc5b56b15e3e92eb7702d",
    "peanut-sticky-small": "b77470d04f2c7e31c62458379e2f6e61f357ef5df61a0411ea7b1ef0731333fe",
    "peanut-sticky-large": "3b7d572c48a93cc5eaa47f2de01102db0cbf63c1612288b2a01f93e1a82339e5",
    "kidney": "7035b551e75e68c2c5a297c58f43f546dcb7c41aa22dec90566dc8fce09028dc",
    "disc": "d286223ebefe4e530a41df6446996e6e84964050fb1520ff3e3f8e26420f7005",
    "ellipse": "d7c3f579382ea58a36266d28407c11793106d99305d2f3c62cbb53c32740844e",
}
"""`pmet eval --scenario NAME --trials 2 --iterations 2 --seed 0` of the six shipped scenarios
(made before the table suite)."""

TRAIN_PRIOR_PEANUT = "ad0958f6aba3ab893880b5ea274d4b19ecd7e564808246d5cdf4792b5445b708"
"""`pmet train-prior --scenario peanut`: the shipped `models/prior-peanut.json`."""


def _sha(path) -> str:
    """The sha256 of a file, of a results file's scored bytes."""
    with open(path, "rb") as f:
        data = f.read()
    if str(path).endswith(".json") and data.startswith(b"{") and b'"schema_version"' in data:
        data = scored_bytes(json.loads(data))
    return hashlib.sha256(data).hexdigest()


@pytest.mark.parametrize("agent, scenario", sorted(EVAL))
def test_eval_files_are_the_golden_bytes(agent, scenario, tmp_path, monkeypatch):
    monkeypatch.chdir(ROOT)  # the prior's path is written into the file as given
    out = tmp_path / "r.json"
    evaluate(agent, scenario, 10, 10, 0, output=str(out), progress=False)
    assert _sha(out) == EVAL[(agent, scenario)]


def test_a_sweep_writes_the_golden_files(tmp_path):
    out = tmp_path / "sw"
    sweep(
        ["manipulation_map", "random"],
        ["peanut", "kidney"],
        [0, 1],
        2,
        2,
        out=str(out),
        backend="local",
        progress=False,
    )
    assert {p.name: _sha(p) for p in out.iterdir()} == SWEEP


def test_train_prior_gives_the_shipped_prior(tmp_path):
    train_prior("peanut", progress=False).save(str(tmp_path / "p.json"))
    assert _sha(tmp_path / "p.json") == TRAIN_PRIOR_PEANUT == _sha(os.path.join(ROOT, "models", "prior-peanut.json"))


@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_the_shipped_scenarios_print_the_golden_bytes(name):
    out = subprocess.run([sys.executable, "-m", "pmet", "scenario", name], capture_output=True, check=True).stdout
    assert hashlib.sha256(out).hexdigest() == SCENARIOS[name]


@pytest.mark.parametrize("name", sorted(EVAL_SHIPPED))
def test_short_evaluations_of_every_shipped_scenario_are_the_golden_bytes(name, tmp_path):
    out = tmp_path / "r.json"
    evaluate("manipulation_map", name, 2, 2, 0, output=str(out), progress=False)
    assert _sha(out) == EVAL_SHIPPED[name]


SUITE_V1_TABLES = {
    "train": "930dbd1d363d78769def8c4f4f457d3d4c6d783e6c923d12c76383a70968486e",
    "validation": "eb0f3c046db15b0b712efb0367114170fbe899f2765151b547193231b5a5f0d8",
    "test": "871d1056fb41d4f0ed89e4905deab8db770df87ec449efb5f40cf79dd7010bb2",
    "test-novel": "d335641baae08ab06af4fd0711a49f5bc7c40d93aba2da13922305d1cabfd019",
}
"""Suite version 1: the sha256 of tables 0–49 of each split, each ``pmet.suite.table(split, i)``
as JSON with sorted keys, one after the other (made before any change to the generator)."""

SUITE_V1_EVAL = "3636bf5ec037e18a58279c1e0dfdc922f05aac35b383365328eba5d08baf6731"
"""Suite version 1: `pmet eval --agent manipulation_map --scenario suite:test --tables 5
--iterations 2 --seed 0`."""


@pytest.mark.parametrize("split", sorted(SUITE_V1_TABLES))
def test_suite_version_1_tables_are_the_golden_bytes(split):
    from pmet import suite

    h = hashlib.sha256()
    for i in range(50):
        h.update(json.dumps(suite.table(split, i), sort_keys=True).encode())
    assert h.hexdigest() == SUITE_V1_TABLES[split]


def test_a_suite_version_1_evaluation_is_the_golden_bytes(tmp_path):
    out = tmp_path / "r.json"
    evaluate("manipulation_map", "suite:test", 5, 2, 0, output=str(out), progress=False)
    assert json.loads(out.read_text())["suite"]["version"] == 1
    assert _sha(out) == SUITE_V1_EVAL
