"""Reading scenario files: a TOML scenario (with its bases) or an SSP, validated.

:func:`load_scenario` picks the front end by the file: TOML (:mod:`.overlay` reads it with the
bases it ``extends``) or SSP (:mod:`.ssp_import` turns the SSD into the same tables); both then go
through :func:`.loader.from_tables`, so every file gets the same checks and messages.
"""
from __future__ import annotations

from pathlib import Path

from . import ssp_import
from .loader import from_tables
from .overlay import read_tables
from .resolver import Resolver, default_resolver
from .scenario import Overrides, Scenario, ScenarioError
from .ssp import is_ssp
from .ssp_places import messages, placed, placed_causes
from .ssp_tables import check_against_fmus, tables


def load_scenario(path: str | Path, overrides: Overrides | None = None, *,
                  resolver: Resolver | None = None, fmu_dir: str | Path | None = None,
                  backend: str = "fmu", build: bool = True) -> Scenario:
    """Read, override and validate a scenario file.

    Parameters
    ----------
    path : str or Path
        The TOML file, or an SSP: an ``.ssp`` archive or an ``.ssd`` with its FMUs beside it
        (see :mod:`orchestration.cosim.ssp_import`).
    overrides : Overrides, optional
        Command-line changes, applied before validation.
    resolver : Resolver, optional
        Resolves model names (``fmu = "BiplanePlant"``) to FMUs or in-process blocks; default
        :func:`orchestration.cosim.resolver.default_resolver` of ``fmu_dir`` (:class:`NoResolver`
        unless one was registered).
    fmu_dir : path, optional
        Where the default resolver finds the FMUs given by model name (not with ``resolver``).
    backend : {"fmu", "inprocess"}
        "inprocess" validates against the resolver's in-process interfaces instead of FMUs.
    build : bool
        Let the resolver build missing or stale FMUs (else a missing one is a problem).

    Raises
    ------
    ScenarioError
        Listing every problem found (warnings are in ``Scenario.warnings``).
    """
    if resolver is None:
        resolver = default_resolver(fmu_dir)
    elif fmu_dir is not None:
        raise ValueError("fmu_dir is for the default resolver; give it to your resolver instead")
    overrides = overrides or Overrides()
    if is_ssp(path):     # an SSP archive or SSD: orchestration.cosim.ssp_import, the same checks
        return load_ssp(Path(path), overrides, resolver=resolver, backend=backend, build=build)
    return _load_toml(Path(path), overrides, resolver=resolver, backend=backend, build=build)


def _load_toml(path: Path, overrides: Overrides, *, resolver: Resolver,
               backend: str = "fmu", build: bool = True) -> Scenario:
    """Read the TOML file ``path``, apply ``overrides`` and validate.

    With its bases, if it ``extends`` one: see :mod:`orchestration.cosim.overlay`.
    """
    tables = read_tables(path)
    try:
        sc = from_tables(tables.raw, path, tables.merged_text, overrides, resolver=resolver,
                         backend=backend, build=build, origins=tables.origins)
    except ScenarioError as e:
        raise ScenarioError(tables.problems + e.problems, e.warnings, e.causes) from None
    if tables.problems:
        raise ScenarioError(tables.problems, sc.warnings)
    return sc


def load_ssp(path: Path, overrides: Overrides | None = None, *, resolver: Resolver | None = None,
             backend: str = "fmu", build: bool = True) -> Scenario:
    """Read, override and validate an SSP (:mod:`.ssp_import`); see :func:`load_scenario`."""
    overrides = overrides or Overrides()
    reader, ssd, text, tmp, tree = ssp_import.parse(Path(path))
    tmp_path = Path(tmp.name) if tmp is not None else None
    try:
        reader.read(tree.getroot())
        check_against_fmus(reader)
        raw = tables(reader, tree.getroot(), overrides)
        problems, warnings = list(reader.problems), list(reader.warnings)
        sc = None
        causes: dict[str, str] = {}
        try:
            sc = from_tables(raw, reader.path, text, overrides, resolver=resolver,
                             backend=backend, build=build)
            warnings += placed(reader, sc.warnings, tmp_path)
        except ScenarioError as e:
            for found, into in ((e.problems, problems), (e.warnings, warnings)):
                here = placed(reader, found, tmp_path)
                causes.update(placed_causes(found, here, e.causes))
                into += here
        if problems:
            raise ScenarioError(messages(problems), messages(warnings), causes)
        assert sc is not None       # no problems: from_tables returned a scenario
        sc.warnings = messages(warnings)
        sc.workdir = tmp
        return sc
    except BaseException:
        if tmp is not None:
            tmp.cleanup()
        raise
