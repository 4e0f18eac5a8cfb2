"""The paper manifest: which runs exist (one scenario file each) and which figure compares which.

The manifest is ``orchestration/scenarios/paper/paper.toml``: ``[runs.NAME]`` tables (``scenario``,
a path relative to the manifest, and ``label``) and ``[[figure]]`` entries (``id``, ``title``,
``runs``, ``panels``, optional ``marks = "mass_changes"``). :func:`load_manifest` reads and checks
it; every problem is reported at once.
"""
from __future__ import annotations

import sys

if sys.version_info >= (3, 11):
    import tomllib
else:                        # Python 3.10 (pyproject installs tomli there)
    import tomli as tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

#: The manifest shipped with the project.
MANIFEST = Path(__file__).resolve().parent.parent / "scenarios" / "paper" / "paper.toml"
#: Panels a figure may show (see :mod:`orchestration.paper.figures`).
PANELS = ("x", "y", "altitude", "phi", "theta", "psi", "mass")
MARKS = ("", "mass_changes")


class ManifestError(ValueError):
    """A manifest with problems (all of them listed in the message)."""


@dataclass(frozen=True)
class RunSpec:
    """One run of the study: a scenario file and the label used in figures and tables."""

    name: str
    scenario: Path
    label: str


@dataclass(frozen=True)
class FigureSpec:
    """One figure: the runs it compares and the panels (signals) it shows."""

    id: str
    title: str
    runs: tuple[str, ...]
    panels: tuple[str, ...]
    marks: str = ""


@dataclass(frozen=True)
class Manifest:
    """Runs by name (file order) and figures (file order)."""

    title: str
    runs: dict[str, RunSpec]
    figures: tuple[FigureSpec, ...]
    path: Path


def _figure(i: int, entry: dict[str, Any], runs: dict[str, RunSpec],
            problems: list[str]) -> FigureSpec:
    """The ``[[figure]]`` table number ``i``; its problems are appended to ``problems``."""
    where = f"[[figure]] #{i}"
    fid = entry.get("id", f"figure{i}")
    unknown = set(entry) - {"id", "title", "runs", "panels", "marks"}
    if unknown:
        problems.append(f"{where} ('{fid}'): unknown key(s) {', '.join(sorted(unknown))}")
    fruns = tuple(entry.get("runs") or ())
    panels = tuple(entry.get("panels") or ())
    marks = entry.get("marks", "")
    for r in fruns:
        if r not in runs:
            problems.append(f"{where} ('{fid}'): unknown run '{r}'; runs: {', '.join(runs)}")
    for p in panels:
        if p not in PANELS:
            problems.append(f"{where} ('{fid}'): unknown panel '{p}'; expected one of "
                            f"{', '.join(PANELS)}")
    if not fruns or not panels:
        problems.append(f"{where} ('{fid}'): needs non-empty 'runs' and 'panels'")
    if marks not in MARKS:
        problems.append(f"{where} ('{fid}'): marks = {marks!r}; expected one of "
                        f"{', '.join(repr(m) for m in MARKS)}")
    return FigureSpec(str(fid), str(entry.get("title", fid)), fruns, panels, marks)


def load_manifest(path: str | Path | None = None) -> Manifest:
    """Read the manifest (default :data:`MANIFEST`).

    Raises
    ------
    ManifestError
        Naming the file and every problem: unknown keys, missing scenario files, figures naming
        unknown runs or panels.
    """
    path = Path(path) if path is not None else MANIFEST
    try:
        raw = tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, tomllib.TOMLDecodeError) as e:
        raise ManifestError(f"{path}: cannot read the paper manifest: {e}") from None
    problems: list[str] = []
    runs: dict[str, RunSpec] = {}
    for name, entry in (raw.get("runs") or {}).items():
        if not isinstance(entry, dict) or "scenario" not in entry:
            problems.append(f"[runs.{name}]: needs 'scenario' (a scenario file)")
            continue
        unknown = set(entry) - {"scenario", "label"}
        if unknown:
            problems.append(f"[runs.{name}]: unknown key(s) {', '.join(sorted(unknown))}; "
                            f"expected scenario, label")
        scen = (path.parent / entry["scenario"]).resolve()
        if not scen.is_file():
            problems.append(f"[runs.{name}]: scenario file {scen} not found")
        runs[name] = RunSpec(name, scen, str(entry.get("label", name)))
    if not runs:
        problems.append("no [runs.NAME] tables")
    figures = [_figure(i, entry, runs, problems)
               for i, entry in enumerate(raw.get("figure") or [], start=1)]
    if problems:
        raise ManifestError(f"{path}: {len(problems)} problem(s) in the paper manifest:\n"
                            + "\n".join(f"  - {p}" for p in problems))
    return Manifest(str(raw.get("title", "")), runs, tuple(figures), path)
