"""The layers at run time: the generic core runs without the project. (The static layers and
the absence of import cycles are ``lint-imports``' contracts in ``pyproject.toml``, run by
``.ci/run``.)"""
from __future__ import annotations

import ast
import io
import subprocess
import sys
import tokenize
from pathlib import Path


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
    import orchestration.cosim as core

    sizes = {p.name: len(p.read_text(encoding="utf-8").splitlines())
             for p in Path(core.__file__).parent.glob("*.py")}
    assert {name: n for name, n in sizes.items() if n > 600} == {}



def _reason_lines(source: str) -> set[int]:
    """The lines that carry a comment saying something (a bare ``noqa`` or ``type: ignore``
    pragma says no reason)."""
    lines = set()
    for tok in tokenize.generate_tokens(io.StringIO(source).readline):
        if tok.type == tokenize.COMMENT:
            parts = [p.strip() for p in tok.string.split("#")]
            if any(p and not p.startswith(("noqa", "type:", "pragma")) for p in parts):
                lines.add(tok.start[0])
    return lines


def _unexplained_imports(path: Path, root: Path) -> list[str]:
    """``file:line: import`` of every import inside a function of ``path`` without a comment
    on its line or on a comment line right before it."""
    source = path.read_text(encoding="utf-8")
    reasons = _reason_lines(source)
    comment_only = {n for n, line in enumerate(source.splitlines(), 1)
                    if line.lstrip().startswith("#")}
    said = reasons | {n + 1 for n in reasons & comment_only}
    found = []

    def visit(node: ast.AST, in_function: bool) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, (ast.Import, ast.ImportFrom)) and in_function:
                lines = range(child.lineno, (child.end_lineno or child.lineno) + 1)
                if not any(n in said for n in lines):
                    found.append(f"{path.relative_to(root)}:{child.lineno}: {ast.unparse(child)}")
            visit(child, in_function or isinstance(
                child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)))

    visit(ast.parse(source, str(path)), False)
    return found


def test_every_import_inside_a_function_says_why():
    """An import inside a function is there for a reason (a heavy or optional dependency
    deferred, an import cycle avoided, a module importable only once ``sys.path`` is set), and
    a comment on its line or the line before says which; every other import is at the top of
    its module."""
    root = Path(__file__).resolve().parents[2]
    found = [line for package in ("components", "fmus", "orchestration")
             for path in sorted((root / package).rglob("*.py"))
             for line in _unexplained_imports(path, root)]
    assert found == [], ("imports inside a function without a comment saying why (move them "
                         "to the top of the module, or say why not):\n" + "\n".join(found))
