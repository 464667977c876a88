"""The thin root: importing the low layers loads none of the high ones, and no module of the
package reaches a layer through the root (whose lazy names the import linter cannot follow)."""

import ast
import json
import os
import subprocess
import sys

import pytest

PACKAGE = os.path.join(os.path.dirname(__file__), os.pardir, "python", "pmet")
HIGH = ("pmet.evaluation", "pmet.learn", "pmet.scale", "pmet.bench", "pmet.cli")
HEAVY = ("stable_baselines3", "torch", "ray", "minari")


def _loaded_after(statement: str):
    """The modules in ``sys.modules`` after ``statement`` in a fresh interpreter."""
    code = f"import sys, json; {statement}; print(json.dumps(sorted(sys.modules)))"
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True, timeout=120)
    return json.loads(out.stdout.splitlines()[-1])


@pytest.mark.parametrize("statement", ["import pmet", "import pmet.sim", "import pmet.envs", "import pmet.suite"])
def test_the_low_layers_load_no_evaluation_learning_or_scale_module(statement):
    loaded = _loaded_after(statement)
    high = [m for m in loaded if m.startswith(tuple(p + "." for p in HIGH)) or m in HIGH]
    heavy = [m for m in loaded if m.split(".")[0] in HEAVY]
    assert high == [] and heavy == [], (statement, high, heavy)


def test_import_pmet_registers_the_envs_and_loads_only_the_core():
    loaded = _loaded_after(
        "import pmet, gymnasium; assert {'PMETPush-v0', 'PMETPushRemote-v0'} <= set(gymnasium.registry)"
    )
    assert [m for m in loaded if m.startswith("pmet")] == ["pmet", "pmet._core", "pmet.errors"]


def test_the_roots_names_load_on_first_use():
    code = (
        "import pmet, sys; assert 'pmet.sim' not in sys.modules; "
        "from pmet.sim import Sim; from pmet.evaluation import evaluate; from pmet.envs.remote import RemoteEnv; "
        "assert pmet.Sim is Sim and pmet.evaluate is evaluate and pmet.RemoteEnv is RemoteEnv; "
        "assert set(pmet.__all__) <= set(dir(pmet)); "
        "assert all(getattr(pmet, n) is not None for n in pmet.__all__)"
    )
    subprocess.run([sys.executable, "-c", code], check=True, timeout=120)
    import pmet

    with pytest.raises(AttributeError, match="no attribute 'nothing'"):
        pmet.nothing  # noqa: B018


def _modules():
    for d, _, files in os.walk(PACKAGE):
        for f in files:
            if f.endswith(".py"):
                p = os.path.join(d, f)
                yield os.path.relpath(p, PACKAGE), ast.parse(open(p).read())


ROOT_ATTRIBUTES = {"_core", "__file__", "__version__"}
"""What a module of the package may take from the root: the compiled core and the package's own
file and version, none of which loads a layer."""


def test_no_module_reaches_a_layer_through_the_root():
    bad = []
    for rel, tree in _modules():
        if rel == "__init__.py":
            continue
        binds_root, submodules = False, set()
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and node.module == "pmet" and node.level == 0:
                bad += [f"{rel}:{node.lineno} from pmet import {a.name}" for a in node.names if a.name != "_core"]
            elif isinstance(node, ast.Import):
                for a in node.names:
                    if a.asname is None and (a.name == "pmet" or a.name.startswith("pmet.")):
                        binds_root = True
                        if a.name != "pmet":
                            submodules.add(a.name.split(".")[1])
        if binds_root:
            for node in ast.walk(tree):
                if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and node.value.id == "pmet":
                    if node.attr not in ROOT_ATTRIBUTES | submodules:
                        bad.append(f"{rel}:{node.lineno} pmet.{node.attr}")
    assert bad == []
