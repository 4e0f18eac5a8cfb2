"""The layers at run time: the generic core runs without the project. (The static layers and
the absence of import cycles are ``lint-imports``' contracts in ``pyproject.toml``, run by
``.ci/run``.)"""
from __future__ import annotations

import subprocess
import sys


def test_importing_the_core_loads_no_project_module():
    """``import orchestration.cosim.master`` (and every other core module) loads nothing of the
    application or of ``components``/``fmus``, and installs no resolver."""
    code = "\n".join([
        "import importlib, pkgutil, sys",
        "import orchestration.cosim as core",
        "for m in pkgutil.iter_modules(core.__path__):",
        "    importlib.import_module(f'{core.__name__}.{m.name}')",
        "from orchestration.cosim import resolver",
        "app = ('components', 'fmus', 'orchestration.')",
        "print(sorted(n for n in sys.modules",
        "             if n.startswith(app) and not n.startswith('orchestration.cosim')))",
        "print(type(resolver.default_resolver()).__name__)"])
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    loaded, default = done.stdout.splitlines()
    assert loaded == "[]" and default == "NoResolver"


def test_the_core_runs_fmus_by_path_without_the_project(test_fmus):
    """With a resolver that knows no model, FMU files still run; a model name is a problem."""
    import numpy as np
    import pytest

    from orchestration import ScenarioError, System, simulate
    from orchestration.cosim.resolver import NoResolver

    system = System(stop=0.1, base_step=0.01)
    system.add("a", test_fmus["CosimFirstOrder"], parameters={"u": 1.0, "x0": 0.0})
    system.record(["a.x"])
    r = simulate(system.build(resolver=NoResolver()))
    assert r.metadata["versions"].keys() == {"python", "fmpy", "numpy"}
    assert np.all(np.diff(r["a.x"]) > 0)
    system.add("plant", "BiplanePlant")
    with pytest.raises(ScenarioError, match="neither a path to a .fmu file nor a model"):
        system.build(resolver=NoResolver())


def test_no_core_module_is_above_600_lines():
    """The engine is split by stage (docs/architecture.md): a module that grows past 600 lines
    holds more than one."""
    from pathlib import Path

    import orchestration.cosim as core

    sizes = {p.name: len(p.read_text(encoding="utf-8").splitlines())
             for p in Path(core.__file__).parent.glob("*.py")}
    assert {name: n for name, n in sizes.items() if n > 600} == {}
