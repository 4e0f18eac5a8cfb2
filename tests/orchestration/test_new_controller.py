"""Adding a controller is one module in ``components/controllers/`` and one registry entry.

In a temporary copy of the tree: a toy controller (the HC laws under the name ``BiplaneToy``)
and its entry in ``components/catalog.py``, nothing else; ``biplane-cosim run`` then builds its
FMU and flies the default loop with it, and the flight is the HC's to the bit.
"""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
pytestmark = pytest.mark.slow

TOY = '''"""A toy controller: the laws of the hybrid controller, under another model name."""
from .assembled import HC


class Toy(HC):
    """The HC's laws as ``BiplaneToy``."""

    model_name = "BiplaneToy"
'''
ENTRY = '    Model("BiplaneToy", "components.controllers.toy:Toy", "controller", "toy"),\n'


def _copy_tree(dest: Path) -> Path:
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc", "build", "results")
    for name in ("components", "fmus", "orchestration"):
        shutil.copytree(ROOT / name, dest / name, ignore=ignore)
    return dest


def _run(tree: Path, scenario: Path, out: Path) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=str(tree))
    return subprocess.run([sys.executable, "-m", "orchestration", "run", str(scenario),
                           "--out", str(out), "--no-plots", "--quiet"],
                          cwd=tree, env=env, capture_output=True, text=True, timeout=600)


def test_a_sixth_controller_is_one_module_and_one_registry_entry(tmp_path):
    tree = _copy_tree(tmp_path / "tree")
    (tree / "components" / "controllers" / "toy.py").write_text(TOY, encoding="utf-8")
    catalog = tree / "components" / "catalog.py"
    text = catalog.read_text(encoding="utf-8")
    anchor = '    Model("BiplaneAHC",'
    assert anchor in text
    line_end = text.index("\n", text.index(anchor)) + 1
    catalog.write_text(text[:line_end] + ENTRY + text[line_end:], encoding="utf-8")

    base = tree / "orchestration" / "scenarios" / "default.toml"
    runs = {}
    for model in ("BiplaneToy", "BiplaneHC"):
        scenario = tmp_path / f"{model}.toml"
        scenario.write_text(f'extends = "{base}"\n\n[simulation]\nstop = 2.0\n\n'
                            f'[instances.controller]\nfmu = "{model}"\n', encoding="utf-8")
        done = _run(tree, scenario, tmp_path / model)
        assert done.returncode == 0, done.stderr[-3000:]
        runs[model] = (tmp_path / model / "results.csv").read_bytes()
    assert (tree / "fmus" / "build" / "BiplaneToy.fmu").is_file()      # built on the way
    assert runs["BiplaneToy"] == runs["BiplaneHC"]                    # the HC's flight, bit for bit
    assert runs["BiplaneToy"].count(b"\n") > 100
