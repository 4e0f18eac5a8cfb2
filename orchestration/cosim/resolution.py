"""Stage 2 of the loader, the resolution: every instance's ``fmu`` to an interface.

A path is read (its model description; nothing is instantiated), a model name goes to the
:class:`~orchestration.cosim.resolver.Resolver` (its FMU, built if allowed, or in-process its
block's interface); each FMU file is read once.
"""
from __future__ import annotations

import stat
from pathlib import Path

from .interface import Interface, InterfaceError, fmu_interface
from .names import suggest
from .problems import Problems
from .resolver import Resolver
from .scenario import is_fmu_path
from .toml_text import KeyPath


def fmu_key(name: str) -> KeyPath:
    """Where instance ``name``'s ``fmu`` is written in the tables."""
    return ("instances", name, "fmu")


class Resolution:
    """Resolves the instances of one scenario, reporting into ``report``.

    Parameters
    ----------
    report : Problems
    path : Path
        The scenario file (relative FMU paths are relative to its folder).
    resolver : Resolver
    backend : {"fmu", "inprocess"}
    build : bool
        Let the resolver build missing or stale FMUs of its models.
    """

    def __init__(self, report: Problems, path: Path, resolver: Resolver, backend: str,
                 build: bool):
        self.report = report
        self.problem = report.problem
        self.path = path
        self.resolver = resolver
        #: the resolver's model names
        self.models = tuple(resolver.models())
        self.backend = backend
        self.build = build
        #: FMU file -> its interface, each read once
        self._read: dict[Path, Interface] = {}

    def interfaces(self, entries: dict[str, str]) -> dict[str, tuple[Interface, Path | None]]:
        """Resolve every instance's ``fmu`` to an interface (and FMU path).

        A path is read, a model name goes to the resolver (its FMU, built if allowed, or in-process
        its block).
        """
        model_names = sorted({f for f in entries.values()
                              if not is_fmu_path(f) and f in self.models})
        built: dict[str, Path] = {}
        if self.backend == "fmu" and model_names:
            built, problems = self.resolver.fmus(model_names, self.build)
            for p in problems:
                # placed at the first instance of the model it names (the resolver's problems
                # name their model, 'Model'), else at the file
                users = [n for n, f in entries.items() if f in model_names and f"'{f}'" in p]
                self.problem(p, fmu_key(users[0]) if users else ())
        out: dict[str, tuple[Interface, Path | None]] = {}
        for name, fmu in entries.items():
            got = self.by_path(name, fmu) if is_fmu_path(fmu) else self.by_model(name, fmu, built)
            if got is not None:
                out[name] = got
        return out

    def read_fmu(self, p: Path, name: str) -> Interface | None:
        """The interface of FMU file ``p`` (read once), or None after reporting why not."""
        if p in self._read:
            return self._read[p]
        if not p.is_file():
            what = _not_a_file(p)
            self.problem(f"instance '{name}': FMU file {p} " + (f"is {what}, not an FMU file"
                                                                 if what else "not found"),
                         fmu_key(name))
            return None
        try:
            self._read[p] = fmu_interface(p)
        except InterfaceError as e:
            self.problem(f"instance '{name}': {e}", fmu_key(name))
            return None
        return self._read[p]

    def by_path(self, name: str, fmu: str) -> tuple[Interface, Path | None] | None:
        """``fmu = "path/to/X.fmu"``: the file (relative to the scenario's folder)."""
        p = (self.path.parent / fmu).resolve()
        iface = self.read_fmu(p, name)
        if iface is None:
            return None
        if self.backend != "inprocess":
            return iface, p
        if iface.model_name not in self.models:
            self.problem(f"instance '{name}': model '{iface.model_name}' of {p} is not a model of "
                         f"this project; the in-process backend runs only "
                         f"{', '.join(self.models) or 'the models of a resolver'}",
                         fmu_key(name))
            return None
        return self.resolver.block_interface(iface.model_name), None

    def by_model(self, name: str, fmu: str,
                 built: dict[str, Path]) -> tuple[Interface, Path | None] | None:
        """``fmu = "ModelName"``: the resolver's FMU (``built``) or block, or an FMU of that name.

        The FMU of that name is one the resolver finds.
        """
        if fmu in self.models:
            if self.backend == "inprocess":
                return self.resolver.block_interface(fmu), None
            iface = self.read_fmu(built[fmu], name) if fmu in built else None
            return (iface, built[fmu]) if iface is not None else None
        found = self.resolver.find_fmu(fmu) if self.backend == "fmu" else None
        if found is not None:
            iface = self.read_fmu(found, name)
            return (iface, found) if iface is not None else None
        self.problem(f"instance '{name}': fmu = '{fmu}' is neither a path to a .fmu file nor a "
                     f"model of this project{suggest(fmu, self.models)}", fmu_key(name))
        return None


def _not_a_file(p: Path) -> str:
    """What ``p`` is when it exists but is not a regular file ("a folder", ...); "" if missing."""
    try:
        mode = p.stat().st_mode
    except OSError:
        return ""
    kinds = ((stat.S_ISDIR, "a folder"), (stat.S_ISCHR, "a character device"),
             (stat.S_ISBLK, "a block device"), (stat.S_ISFIFO, "a named pipe"),
             (stat.S_ISSOCK, "a socket"))
    return next((text for test, text in kinds if test(mode)), "not a regular file")
