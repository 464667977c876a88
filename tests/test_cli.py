"""The ``pmet`` command line as a user meets it: their own agent from the current directory or
a file, one-line errors with exit status 2 for bad values, nothing written on an error, and a
help line for every option."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pmet as pmet_package
import pytest
from pmet import cli

ROOT = Path(__file__).resolve().parents[1]
PMET = [sys.executable, "-c", "import sys; from pmet.cli import main; sys.exit(main())"]


def pmet(*args, cwd):
    """Run the CLI in a fresh interpreter started in ``cwd`` (as the ``pmet`` script runs: the
    current directory is not on the path unless pmet puts it there)."""
    # the pmet this test process imported (an installed copy, or a tree on PYTHONPATH)
    site = os.path.dirname(os.path.dirname(os.path.abspath(pmet_package.__file__)))
    env = {**os.environ, "PYTHONPATH": site}
    return subprocess.run(PMET + list(args), cwd=cwd, capture_output=True, text=True, env=env, timeout=300)


def test_the_example_agent_runs_from_its_folder_and_by_path(tmp_path):
    out = tmp_path / "a.json"
    r = pmet(
        "eval",
        "--agent",
        "my_agent:make",
        "--trials",
        "2",
        "--iterations",
        "2",
        "--output",
        str(out),
        "--quiet",
        cwd=ROOT / "examples",
    )
    assert r.returncode == 0, r.stderr
    doc = json.loads(out.read_text())
    assert doc["agent"] == "my_agent:make" and len(doc["runs"]) == 2
    assert "tolerance ladder" in r.stdout
    # the same agent by file path, from elsewhere: the same results
    r = pmet(
        "eval",
        "--agent",
        str(ROOT / "examples" / "my_agent.py") + ":make",
        "--trials",
        "2",
        "--iterations",
        "2",
        "--output",
        str(tmp_path / "b.json"),
        "--quiet",
        cwd=tmp_path,
    )
    assert r.returncode == 0, r.stderr
    assert json.loads((tmp_path / "b.json").read_text())["runs"] == doc["runs"]


def test_default_results_file_names_keep_protocols_apart(tmp_path):
    for trials in ("1", "2"):
        r = pmet(
            "eval",
            "--agent",
            "random",
            "--trials",
            trials,
            "--iterations",
            "1",
            "--max-pushes",
            "2",
            "--quiet",
            cwd=tmp_path,
        )
        assert r.returncode == 0, r.stderr
    assert sorted(p.name for p in (tmp_path / "results").iterdir()) == [
        "eval-random-peanut-1x1-max2-seed0.json",
        "eval-random-peanut-2x1-max2-seed0.json",
    ]


@pytest.mark.parametrize(
    "spec, says",
    [
        ("no_such_agent_module:make", "no module named 'no_such_agent_module'"),
        ("my_agent:nothing", "has no attribute 'nothing'"),
        ("missing/agent.py:make", "no file"),
        ("my_agent", "module:factory"),
    ],
)
def test_an_agent_that_cannot_be_loaded_is_one_line_and_exit_2(spec, says, tmp_path):
    (tmp_path / "my_agent.py").write_text("def make(ctx):\n    raise AssertionError('never called')\n")
    r = pmet("eval", "--agent", spec, "--trials", "1", "--iterations", "1", cwd=tmp_path)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and says in lines[0] and "Traceback" not in r.stderr, r.stderr
    assert not (tmp_path / "results").exists()


@pytest.mark.parametrize(
    "args, says",
    [
        (["eval", "--agent", "sb3:/no/such/model"], "argument --agent: invalid argument"),
        (["compare", "random", "map_prior:/no/such/prior.json"], "argument b: invalid argument"),
        (["sweep", "--agents", "random,no_such_agent", "--out", "o"], "argument --agents: invalid argument"),
        (["collect", "--dataset", "pmet/x-v0", "--agent", "sb3:"], "argument --agent: invalid argument"),
        (["bench-sweep", "--agents", "random,map_prior:"], "argument --agents: invalid argument"),
    ],
)
def test_a_bad_agent_string_is_one_argparse_line_before_any_work(args, says, tmp_path):
    r = pmet(*args, cwd=tmp_path)
    assert r.returncode == 2 and "Traceback" not in r.stderr, r.stderr
    (line,) = r.stderr.strip().splitlines()
    assert line.startswith(f"pmet {args[0]}: error: ") and says in line, line
    assert not r.stdout and not (tmp_path / "results").exists() and not (tmp_path / "o").exists()


def test_a_missing_model_path_names_the_path(tmp_path):
    r = pmet("eval", "--agent", "sb3:/no/such/model", cwd=tmp_path)
    assert r.returncode == 2 and "Traceback" not in r.stderr, r.stderr
    assert r.stderr.strip().splitlines() == [
        "pmet eval: error: argument --agent: invalid argument `agent` = 'sb3:/no/such/model': "
        "no file or directory /no/such/model"
    ]


def test_an_sb3_directory_without_a_model_is_one_line_at_loading(tmp_path):
    """The same one-line error with or without the ``rl`` extra, each saying what is wrong in
    that case: without Stable-Baselines3, how to install it; with it, that the directory holds
    no model."""
    (tmp_path / "empty").mkdir()
    r = pmet("eval", "--agent", "sb3:empty", "--trials", "1", cwd=tmp_path)
    assert r.returncode == 2 and "Traceback" not in r.stderr, r.stderr
    (line,) = r.stderr.strip().splitlines()
    assert line.startswith("pmet eval: error: invalid argument `agent` = 'sb3:"), line
    if cli.installed("stable_baselines3") and cli.installed("torch"):
        assert f"no model at {tmp_path / 'empty' / 'model.zip'}" in line, line
    else:
        assert "needs Stable-Baselines3 and torch" in line and 'pip install "pmet[rl]"' in line, line
    assert not (tmp_path / "results").exists()


def test_the_agents_are_loaded_once_and_passed_on(monkeypatch, tmp_path):
    import importlib

    from pmet.evaluation.runner import LoadedAgent

    # the modules (pmet.evaluation's names `sweep` and `evaluate` are the functions)
    runner = importlib.import_module("pmet.evaluation.runner")
    sweep = importlib.import_module("pmet.evaluation.sweep")

    seen = []

    def fake_evaluate(agent, *args, **kw):
        seen.append(agent)
        raise SystemExit(0)

    def fake_sweep(agents, *args, **kw):
        seen.extend(agents)
        raise SystemExit(0)

    monkeypatch.setattr(runner, "evaluate", fake_evaluate)
    monkeypatch.setattr(sweep, "sweep", fake_sweep)
    monkeypatch.chdir(tmp_path)
    for argv in (["eval", "--agent", "random"], ["compare", "random", "manipulation_map"]):
        with pytest.raises(SystemExit):
            cli.main(argv)
    with pytest.raises(SystemExit):
        cli.main(["sweep", "--agents", "random,manipulation_map"])
    assert [type(a) for a in seen] == [LoadedAgent] * 4
    assert [a.label for a in seen] == ["random", "random", "random", "manipulation_map"]
    # loaded sealed, each in a process of its own (closed by the evaluation they were given to)
    assert all(a.sealed and a.host is not None for a in seen)
    for a in seen:
        a.close()


def test_the_command_table_and_no_default_output_in_docs():
    import importlib

    ap, modules = cli.build_parser()
    assert list(modules) == list(cli.COMMANDS)
    for name, path in cli.COMMANDS.items():
        mod = importlib.import_module(path)
        assert mod.__doc__ and mod.HELP and "\n" not in mod.HELP and callable(mod.run), name
    sub = next(a for a in ap._actions if a.dest == "cmd")
    defaults = {
        (name, a.dest): a.default for name, p in sub.choices.items() for a in p._actions if a.dest in ("out", "docs")
    }
    assert defaults[("benchmark-agents", "out")] == "results/agents"
    assert defaults[("benchmark-learners", "docs")] is None
    assert not [k for k, v in defaults.items() if isinstance(v, str) and v.split("/")[0] == "docs"], defaults


def test_a_missing_import_inside_the_agent_module_is_named(tmp_path):
    (tmp_path / "needs_torch9.py").write_text("import torch9000\ndef make(ctx):\n    pass\n")
    r = pmet("eval", "--agent", "needs_torch9:make", cwd=tmp_path)
    assert r.returncode == 2 and "importing 'needs_torch9' failed" in r.stderr and "torch9000" in r.stderr


@pytest.mark.parametrize(
    "args, says",
    [
        (["--trials", "0"], "--trials"),
        (["--trials", "-1"], "--trials"),
        (["--iterations", "0"], "--iterations"),
        (["--seed", "-1"], "--seed"),
        (["--max-pushes", "0"], "--max-pushes"),
        (["--scenario", "banana"], "banana"),
        (["--trials", "two"], "--trials"),
        (["--action-mode", "joystick"], "--action-mode"),
    ],
)
def test_bad_values_are_usage_errors_that_write_nothing(args, says, tmp_path):
    r = pmet("eval", *args, cwd=tmp_path)
    assert r.returncode == 2 and says in r.stderr and "Traceback" not in r.stderr, r.stderr
    assert "error:" in r.stderr.strip().splitlines()[-1]
    assert not (tmp_path / "results").exists()


def test_compare_checks_both_agents_first(tmp_path):
    r = pmet("compare", "random", "nowhere_module:make", "--trials", "1", "--iterations", "1", cwd=tmp_path)
    assert r.returncode == 2 and "nowhere_module" in r.stderr and "random on" not in r.stdout


def test_every_option_has_a_help_line_with_its_default():
    import argparse

    from pmet import cli

    captured = {}
    real = argparse.ArgumentParser.parse_args

    def grab(self, args=None, namespace=None):
        captured["parser"] = self
        raise SystemExit(0)

    argparse.ArgumentParser.parse_args = grab
    try:
        with pytest.raises(SystemExit):
            cli.main([])
    finally:
        argparse.ArgumentParser.parse_args = real
    sub = next(a for a in captured["parser"]._actions if isinstance(a, argparse._SubParsersAction))
    missing = []
    for name, p in sub.choices.items():
        for a in p._actions:
            if isinstance(a, argparse._HelpAction):
                continue
            if not a.help:
                missing.append(f"{name} {a.dest}")
            elif (
                a.option_strings
                and a.default is not None
                and not isinstance(a.default, bool)
                and "default" not in p.formatter_class(p.prog)._get_help_string(a)
            ):
                missing.append(f"{name} {a.dest} (default)")
    assert not missing, missing


def test_compare_prints_the_paired_ladder(tmp_path):
    r = pmet(
        "compare",
        "manipulation_map",
        "random",
        "--trials",
        "2",
        "--iterations",
        "1",
        "--max-pushes",
        "5",
        "--quiet",
        cwd=tmp_path,
    )
    assert r.returncode == 0, r.stderr
    assert "paired difference of mean pushes to goal" in r.stdout
    assert "the share of iterations reaching it, and the pushes to reach it" in r.stdout
    tail = r.stdout.split("the pushes to reach it:")[1]
    assert [line.split(":")[0].strip() for line in tail.strip().splitlines()] == ["1 mm", "2 mm", "5 mm", "10 mm"]


def test_a_sweep_writes_the_files_eval_writes_and_a_summary(tmp_path):
    common = ["--trials", "1", "--iterations", "1", "--max-pushes", "3", "--quiet"]
    r = pmet("sweep", "--agents", "random,manipulation_map", "--seeds", "0,2", "--out", "sw", *common, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    names = sorted(p.name for p in (tmp_path / "sw").iterdir())
    assert len(names) == 5 and "summary.md" in names
    r = pmet("eval", "--agent", "manipulation_map", "--seed", "2", *common, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    (made,) = (tmp_path / "results").iterdir()
    from pmet.evaluation.results import scored_bytes

    # the same scored bytes; only the provenance (the command that ran) differs
    swept = json.loads((tmp_path / "sw" / made.name).read_text())
    assert scored_bytes(json.loads(made.read_text())) == scored_bytes(swept)
    assert swept["provenance"]["command"][:3] == ["pmet", "sweep", "--agents"]
    rows = (tmp_path / "sw" / "summary.md").read_text().splitlines()
    assert len(rows) == 2 + 4 and rows[2].startswith("| random | peanut | 0 | 1 × 1 |")


@pytest.mark.parametrize(
    "args, says",
    [
        (["sweep", "--agents", "random,random", "--out", "o"], "the same results file"),
        (["sweep", "--seeds", ",", "--out", "o"], "need at least one seed"),
        (["sweep", "--seeds", "0,-1", "--out", "o"], "--seeds"),
        (["sweep", "--agents", "nowhere_module:make", "--out", "o"], "nowhere_module"),
        (["eval", "--workers", "2"], "--workers"),
        (["sweep", "--ray", "auto", "--workers", "2", "--out", "o"], "--workers"),
    ],
)
def test_sweep_and_backend_errors_exit_2_and_write_nothing(args, says, tmp_path):
    r = pmet(*args, "--trials", "1", "--iterations", "1", cwd=tmp_path)
    assert r.returncode == 2 and says in r.stderr and "Traceback" not in r.stderr, r.stderr
    assert not (tmp_path / "o").exists() and not (tmp_path / "results").exists()


@pytest.mark.skipif(cli._installed("ray"), reason="Ray is installed")
def test_ray_without_the_extra_says_how_to_install_it(tmp_path):
    r = pmet("eval", "--ray", "--trials", "1", cwd=tmp_path)
    assert r.returncode == 2 and 'pip install "pmet[ray]"' in r.stderr and not (tmp_path / "results").exists()


@pytest.mark.skipif(cli._installed("minari"), reason="Minari is installed")
def test_collect_without_the_extra_says_how_to_install_it(tmp_path):
    r = pmet("collect", "--dataset", "pmet/x-v0", cwd=tmp_path)
    assert r.returncode == 2 and 'pip install "pmet[minari]"' in r.stderr


def test_pmet_evaluate_is_the_function():
    import pmet
    from pmet.evaluation import evaluate

    assert pmet.evaluate is evaluate
    a = pmet.evaluate("random", trials=1, iterations=1, max_pushes=2, progress=False)
    b = evaluate("random", trials=1, iterations=1, max_pushes=2, progress=False)
    assert a["runs"] == b["runs"]


@pytest.mark.parametrize("old", ["evaluate", "rl", "prior", "distributed", "dataset", "remote", "rllib", "rl_her"])
def test_the_old_module_paths_are_gone(old):
    import importlib

    from pmet.envs.push import make_env  # noqa: F401  (the Gymnasium entry point Minari records)

    with pytest.raises(ModuleNotFoundError):
        importlib.import_module(f"pmet.{old}")


def test_settings_are_chosen_on_the_validation_split_and_saved_for_the_eval(tmp_path, capsys):
    # a shape prior fitted on train tables with its settings chosen on validation tables, then
    # the lookahead chosen on validation started from it: the map configuration names both
    prior = tmp_path / "prior.json"
    args = ["train-prior", "--kind", "shape", "--scenarios", "suite:train/0..1", "--trials", "1"]
    args += ["--iterations", "2", "--validation-scenarios", "suite:validation", "--validation-trials", "2"]
    args += ["--weights", "1,2", "--bandwidths", "0.5", "--output", str(prior), "--quiet"]
    assert cli.main(args) == 0
    meta = json.loads(prior.read_text())["meta"]
    assert meta["scenarios"] == ["suite:train/0", "suite:train/1"]
    assert meta["validation_scenarios"] == ["suite:validation"]
    assert [v["weight"] for v in meta["validation"]] == [1.0, 2.0]
    cfg = tmp_path / "cfg.json"
    args = ["choose-lookahead", "--trials", "1", "--iterations", "1", "--seed", "1002"]
    assert cli.main(args + ["--prior", str(prior), "--output", str(cfg)]) == 0
    d = json.loads(cfg.read_text())
    assert d["prior"] == "prior.json" and len(d["chosen_on"]["variants"]) == 4
    best = min(d["chosen_on"]["variants"], key=lambda v: v["mean"])
    assert d["lookahead"] == best["config"]
    assert "chose" in capsys.readouterr().out
    r = pmet_package.evaluate(f"map_config:{cfg}", "suite:test", trials=1, iterations=1, progress=False)
    assert r["runs"][0]["table"] == "suite:test/0"
