"""How a project plugs its models into the generic core: the :class:`Resolver` protocol.

The generic core (:mod:`~orchestration.cosim.interface`, :mod:`~orchestration.cosim.ordering`,
:mod:`~orchestration.cosim.fmu_instance`, :mod:`~orchestration.cosim.master`,
:mod:`~orchestration.cosim.scenario`, :mod:`~orchestration.cosim.loader`,
:mod:`~orchestration.cosim.results`) runs any FMI 2.0 or 3.0 CS FMU given by its path, and
knows nothing of this project's ``components``, ``fmus`` or build. A scenario may also name a
*model* (``fmu = "BiplanePlant"``): a resolver turns model names into FMU files (building them on
demand, or reporting them missing), gives the in-process backend its interfaces and instances,
checks values by the models' own rules, and checks the FMUs of a run before the master instantiates
them (build stamps). :class:`NoResolver` knows no model: FMU paths only, nothing in-process.

The loader keeps the resolver on the scenario (``Scenario.resolver``), so the master calls the
same one. :func:`default_resolver` gives the one the package registered with
:func:`set_default_resolver` (nothing registers one at import: this project's API passes
:class:`orchestration.project.ProjectResolver` itself), else :class:`NoResolver`.
"""
from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any, Protocol

from .interface import Interface
from .scenario import Instance, TimeTable


class VersionMismatch(RuntimeError):
    """The FMUs of one run cannot run together (e.g. built from different sources)."""


class Resolver(Protocol):
    """What the core asks a project about the models it names.

    Problem and warning texts name the instance (``"instance 'plant': ..."``); the loader adds
    the file.
    """

    def models(self) -> Sequence[str]:
        """The model names this resolver knows (for ``fmu = "Name"`` and its hints)."""
        ...

    def fmus(self, models: Sequence[str], build: bool) -> tuple[dict[str, Path], list[str]]:
        """The FMU file of each of ``models``, and the problems.

        Built first if missing or stale when ``build``; a problem is a missing FMU when not
        building.
        """
        ...

    def find_fmu(self, name: str) -> Path | None:
        """An FMU file called ``name`` that is not one of :meth:`models` (None if none)."""
        ...

    def block_interface(self, model: str) -> Interface:
        """The in-process interface of ``model`` (the variables its FMU declares)."""
        ...

    def block_instance(self, name: str, interface: Interface) -> Any:
        """An in-process instance (an :class:`orchestration.cosim.simulator.Simulator`)."""
        ...

    def input_range_problem(self, owner: str, model: str, variable: str,
                            value: float) -> str | None:
        """The problem with ``value`` for input ``variable`` of one of :meth:`models`, or None.

        By the model's own rule; None if it is fine.
        """
        ...

    def parameter_problems(self, owner: str, model: str, values: Mapping[str, Any]) -> list[str]:
        """The problems with the parameter ``values`` of one of :meth:`models`, by its rules."""
        ...

    def warnings(self, instances: Mapping[str, Instance], timetables: Sequence[TimeTable],
                 driven: Mapping[tuple[str, str], str]) -> list[str]:
        """The project's own warnings about the validated ``instances`` and ``timetables``.

        ``driven``: the inputs given a value or a source.
        """
        ...

    def check_fmus(self, paths: Sequence[Path]) -> dict[str, Any]:
        """Per FMU file (``str(path)``) what goes into the metadata about it.

        Called by the master before instantiation: its build stamp, or None.

        Raises
        ------
        VersionMismatch
            When these FMUs cannot run together in this process.
        """
        ...

    def versions(self) -> dict[str, str]:
        """Versions of the project's packages, for the metadata."""
        ...

    def prepare_process(self) -> None:
        """Called by the master before it loads any FMU in this process.

        The project's imports the installed pythonfmu first, so that no FMU's bundled copy becomes
        the process's.
        """
        ...

    def gil_safe(self, unzip_dir: Path) -> bool:
        """Whether the native loop may call the FMU extracted at ``unzip_dir`` with the GIL held.

        Only for an FMU known to call back (its logger) from the calling thread alone; any other may
        wait inside a call for a thread of its own that needs the GIL.
        """
        ...


class NoResolver:
    """A resolver that knows no model: scenarios name FMU files, nothing runs in-process."""

    def models(self) -> Sequence[str]:
        """No model names."""
        return ()

    def fmus(self, models: Sequence[str], build: bool) -> tuple[dict[str, Path], list[str]]:
        """No FMU files: every model is a problem."""
        return {}, [f"model '{m}' is not known (no resolver)" for m in models]

    def find_fmu(self, name: str) -> Path | None:
        """No FMU of any name."""
        return None

    def block_interface(self, model: str) -> Interface:
        """No block interfaces: raises KeyError."""
        raise KeyError(model)

    def block_instance(self, name: str, interface: Interface) -> Any:
        """No in-process blocks: raises KeyError."""
        raise KeyError(interface.model_name)

    def input_range_problem(self, owner: str, model: str, variable: str,
                            value: float) -> str | None:
        """No rule of its own: None."""
        return None

    def parameter_problems(self, owner: str, model: str, values: Mapping[str, Any]) -> list[str]:
        """No rule of its own: no problems."""
        return []

    def warnings(self, instances: Mapping[str, Instance], timetables: Sequence[TimeTable],
                 driven: Mapping[tuple[str, str], str]) -> list[str]:
        """No warnings of its own."""
        return []

    def check_fmus(self, paths: Sequence[Path]) -> dict[str, Any]:
        """Nothing to say about any FMU file."""
        return {str(p): None for p in paths}

    def versions(self) -> dict[str, str]:
        """No versions of its own."""
        return {}

    def prepare_process(self) -> None:
        """Nothing to prepare."""
        return None

    def gil_safe(self, unzip_dir: Path) -> bool:
        """No FMU is known to be safe with the GIL held."""
        return False


_default: Callable[[Path | None], Resolver] | None = None


def set_default_resolver(factory: Callable[[Path | None], Resolver] | None) -> None:
    """Register ``factory(fmu_dir)``, the resolver used when none is passed."""
    global _default
    _default = factory


def default_resolver(fmu_dir: str | Path | None = None) -> Resolver:
    """The registered default resolver for ``fmu_dir`` (:class:`NoResolver` if none)."""
    if _default is None:
        return NoResolver()
    return _default(Path(fmu_dir) if fmu_dir is not None else None)
