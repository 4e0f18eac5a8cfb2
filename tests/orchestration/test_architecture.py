"""The imports table of docs/architecture.md is the truth, and the generic core imports nothing
of the project (``components``, ``fmus``, the build, the project's resolver)."""
from __future__ import annotations

import ast
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
PACKAGE = ROOT / "orchestration"
#: Project packages named in the table besides the modules of orchestration/.
PROJECT_PACKAGES = {"components", "fmus", "biplane_fmu_support"}
#: What the generic core must never reach.
PROJECT = PROJECT_PACKAGES | {"build", "project", "block_instance", "native_loader", "paper"}


def imports(path: Path, top_level_only: bool = False) -> set[str]:
    """orchestration modules (by short name) and project packages ``path`` imports."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    nodes = tree.body if top_level_only else ast.walk(tree)
    out: set[str] = set()
    for node in nodes:
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:            # from . import x / from .x import y
                if node.module:
                    out.add(node.module.split(".")[0])
                else:
                    out.update(a.name for a in node.names)
                continue
            names = [node.module or ""]
        else:
            continue
        for name in names:
            parts = name.split(".")
            if parts[0] == "orchestration" and len(parts) > 1:
                out.add(parts[1])
            elif parts[0] in PROJECT_PACKAGES:
                out.add(parts[0])
    return out


def table() -> dict[str, tuple[bool, set[str]]]:
    """module -> (core?, imports) from the table of docs/architecture.md."""
    text = (ROOT / "docs" / "architecture.md").read_text(encoding="utf-8")
    section = text.split("## Inside `orchestration/`", 1)[1]
    rows = {}
    for line in section.splitlines():
        m = re.match(r"^\| `(\w+)` \| (yes|no) \| (.*)\|$", line)
        if m:
            rows[m.group(1)] = (m.group(2) == "yes", set(re.findall(r"`(\w+)`", m.group(3))))
    return rows


def test_the_imports_table_of_the_architecture_doc_is_what_the_code_imports():
    rows = table()
    modules = {p.stem for p in PACKAGE.glob("*.py")}
    assert set(rows) == modules, "every module of orchestration/ has one row"
    for name in sorted(modules):
        assert imports(PACKAGE / f"{name}.py") == rows[name][1], name


def test_the_generic_core_reaches_no_project_module():
    rows = table()
    core = {name for name, (is_core, _) in rows.items() if is_core}
    assert {"interface", "ordering", "fmu_instance", "master", "scenario", "loader",
            "results"} <= core
    for name in sorted(core):
        seen, todo = set(), [name]
        while todo:                       # everything it imports, transitively
            m = todo.pop()
            if m in seen:
                continue
            seen.add(m)
            if (PACKAGE / f"{m}.py").is_file():
                todo += imports(PACKAGE / f"{m}.py")
        assert not seen & PROJECT, f"{name} reaches {sorted(seen & PROJECT)}"


def test_scenario_holds_data_and_imports_no_loader_at_import_time():
    """No import cycle: scenario is imported by the loader, never the other way round (the
    old name ``scenario.load_scenario`` is resolved lazily, on first use)."""
    assert "loader" not in imports(PACKAGE / "scenario.py", top_level_only=True)
    assert "scenario" in imports(PACKAGE / "loader.py", top_level_only=True)


def test_the_core_runs_fmus_by_path_without_the_project(test_fmus):
    """With a resolver that knows no model, FMU files still run; a model name is a problem."""
    import numpy as np
    import pytest

    from orchestration import ScenarioError, System, simulate
    from orchestration.resolver import NoResolver

    system = System(stop=0.1, base_step=0.01)
    system.add("a", test_fmus["CosimFirstOrder"], parameters={"u": 1.0, "x0": 0.0})
    system.record(["a.x"])
    r = simulate(system.build(resolver=NoResolver()))
    assert r.metadata["versions"].keys() == {"python", "fmpy", "numpy"}
    assert np.all(np.diff(r["a.x"]) > 0)
    system.add("plant", "BiplanePlant")
    with pytest.raises(ScenarioError, match="neither a path to a .fmu file nor a model"):
        system.build(resolver=NoResolver())
