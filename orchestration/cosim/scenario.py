"""The scenario: a co-simulated system as data, read from a TOML file.

The model follows SSP (System Structure and Parameterization): components (:class:`Instance`: an
FMU, its communication step and parameter bindings), connections between their connectors
(:class:`Connection`), plus what the master itself drives and records (:class:`TimeTable`,
:class:`Recording`) and how it runs (:class:`Simulation`). A file looks like::

    title = "two coupled first-order systems"
    connections = ["a.x -> b.u", "b.x -> a.u"]   # top-level keys come before any [table]

    [simulation]
    start = 0.0            # s
    stop = 10.0            # s
    base_step = 0.001      # s; every instance step is a whole multiple of it
    algorithm = "gauss-seidel"   # or "jacobi"
    # order = ["b", "a"]   # Gauss-Seidel order override (default: from the connection graph)

    [instances.a]
    fmu = "CosimFirstOrder.fmu"   # a path (relative to this file) or a model name (built FMUs)
    step = 0.002                  # s, default: the base step
    parameters = { a = 1.0, "gain[2]" = 0.5, v = [1.0, 2.0, 3.0] }

    [[timetable]]
    target = "a.u_ext"            # one scalar input
    times = [0.0, 5.0]            # s
    values = [1.0, 2.0]
    interpolation = "hold"        # or "linear"

    [recording]
    interval = 0.01               # s, a whole multiple of the base step
    signals = ["a.x", "b"]        # variables, vectors, slices, or a whole instance's outputs

Connections are ``"src.var -> dst.var"``, with 1-based inclusive slices (``plant.meas[1:6]``, a
single element ``plant.state[9]``) or whole vectors (``plant.meas``); see
:mod:`orchestration.cosim.endpoints`. Parameters may also bind an input to a fixed value (its start
value), which marks it as deliberately unconnected.

:func:`orchestration.cosim.files.load_scenario` reads the file, applies command-line
:class:`Overrides`, and validates everything against the FMUs' model descriptions before anything
is instantiated; every problem is reported at once in one :class:`ScenarioError`. This module
holds only the data: it imports nothing of the loader, the master or the project.
"""
from __future__ import annotations

import bisect
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .interface import Interface
from .messages import fold

ALGORITHMS = ("jacobi", "gauss-seidel")
INTERPOLATIONS = ("hold", "linear")
BACKENDS = ("fmu", "inprocess")
#: Most base steps of a run without ``--force`` (Overrides.force): 1e9 steps are about two days at
#: the default scenario's 5,300 steps/s.
MAX_STEPS = 10 ** 9


@dataclass(frozen=True)
class Origin:
    """Where something of a scenario was written: a file and a line, or a command-line option.

    The line is None for the file as a whole; for an option ``file`` names the option
    (``"--set 'a.k=1'"``). ``str()`` gives ``file:line``, the prefix of a problem.
    """

    file: str
    line: int | None = None

    def __str__(self) -> str:
        return self.file if self.line is None else f"{self.file}:{self.line}"


def is_fmu_path(fmu: str) -> bool:
    """Whether an instance's ``fmu`` names a file rather than a model.

    A file is a ``.fmu``, or anything with a path separator.
    """
    return fmu.lower().endswith(".fmu") or "/" in fmu or "\\" in fmu


class ScenarioError(ValueError):
    """A scenario with problems; ``problems`` lists every one (file, instance, variable).

    Parameters
    ----------
    problems : list of str
        Every problem, as ``"file:line: text"`` (or ``"--option: text"``).
    warnings : list of str, optional
        Every warning, in the same form.
    causes : mapping, optional
        Message -> the cause it only follows from (``"the unknown instance 'controler'"``):
        ``str()`` shows the first problem of a cause and counts the others in one line after it
        (:func:`orchestration.cosim.messages.fold`), as does :meth:`shown_warnings`.
    """

    def __init__(self, problems: list[str], warnings: list[str] | None = None,
                 causes: Mapping[str, str] | None = None):
        self.problems = list(problems)
        self.warnings = list(warnings or [])
        self.causes = dict(causes or {})
        n = len(self.problems)
        head = f"{n} problem{'s' if n != 1 else ''} in the scenario:"
        shown, _ = fold(self.problems, self.warnings, self.causes)
        super().__init__("\n".join([head] + [f"    {p}" if p.startswith("and ") else f"  - {p}"
                                             for p in shown]))

    def __reduce__(self) -> tuple[Any, ...]:
        return ScenarioError, (self.problems, self.warnings, self.causes)

    def shown_warnings(self) -> list[str]:
        """The warnings to print after the problems.

        Those that follow from the cause of a problem are counted in that problem's line, not
        repeated.

        Returns
        -------
        list of str
            The warnings, a folded count a line of its own (starting with ``"and "``).
        """
        return fold(self.problems, self.warnings, self.causes)[1]


class UnreadableScenario(ScenarioError):
    """A scenario file that cannot be read at all: one message, the file and why.

    Parameters
    ----------
    path : str or Path
        The file.
    why : str
        Why it cannot be read (``"No such file or directory"``).
    what : str
        What the file is, in the message.
    """

    def __init__(self, path: str | Path, why: str, what: str = "the scenario"):
        message = f"{path}: cannot read {what}: {why}"
        super().__init__([message])
        self.args = (message,)
        self._given = (path, why, what)

    def __reduce__(self) -> tuple[Any, ...]:
        return UnreadableScenario, self._given

    def __str__(self) -> str:
        return str(self.args[0])


@dataclass(frozen=True)
class Instance:
    """One component of the system: an FMU (or a block, in-process) and how it is stepped.

    Attributes
    ----------
    name : str
        Instance name, unique in the scenario.
    fmu : str
        As written in the file: a model name or a path to a ``.fmu``.
    step : float
        Communication step, s (a whole multiple ``ratio`` of the base step).
    ratio : int
        ``step / base_step``.
    parameters : dict
        FMI variable name -> value (typed for the variable), vectors expanded element-wise.
        Inputs bound here keep that value (they are not connected).
    interface : Interface
        Its variables, read from the FMU (or the block class).
    path : Path or None
        The FMU file (None in-process).
    """

    name: str
    fmu: str
    step: float
    ratio: int
    parameters: dict[str, Any]
    interface: Interface
    path: Path | None = None

    @property
    def model_name(self) -> str:
        """The model name of the instance's interface."""
        return self.interface.model_name


@dataclass(frozen=True)
class Connection:
    """Output elements of one instance feeding input elements of another, pairwise."""

    src: str
    src_vars: tuple[str, ...]
    dst: str
    dst_vars: tuple[str, ...]
    text: str = ""


@dataclass(frozen=True)
class TimeTable:
    """A master-driven input: ``values`` over ``times`` (s), held or linearly interpolated.

    Hold: ``values[i]`` for ``times[i] <= t < times[i+1]`` (the first value before ``times[0]``);
    linear: interpolated, constant beyond the ends.
    """

    target: str
    variable: str
    times: tuple[float, ...]
    values: tuple[float, ...]
    interpolation: str = "hold"

    def value(self, t: float) -> float:
        """The table's value at time ``t`` (s)."""
        ts, vs = self.times, self.values
        i = bisect.bisect_right(ts, t + 1e-12) - 1
        if i < 0:
            return vs[0]
        if self.interpolation == "hold" or i >= len(ts) - 1:
            return vs[i]
        t0, t1 = ts[i], ts[i + 1]
        if t1 <= t0:
            return vs[i + 1]
        w = (t - t0) / (t1 - t0)
        return vs[i] + w * (vs[i + 1] - vs[i])


@dataclass(frozen=True)
class Recording:
    """Signals recorded every ``interval`` s: (instance, variable) pairs, expanded."""

    signals: tuple[tuple[str, str], ...]
    interval: float
    ratio: int = 1

    @property
    def columns(self) -> list[str]:
        """The recorded columns' names, ``instance.variable``."""
        return [f"{i}.{v}" for i, v in self.signals]


@dataclass(frozen=True)
class Simulation:
    """Start and stop time (s), base step (s), algorithm and an optional Gauss-Seidel order."""

    start: float
    stop: float
    base_step: float
    algorithm: str = "gauss-seidel"
    order: tuple[str, ...] | None = None
    n_steps: int = 0


@dataclass
class Scenario:
    """A validated system, ready for :class:`orchestration.cosim.master.Master`."""

    simulation: Simulation
    instances: dict[str, Instance]
    connections: list[Connection]
    timetables: list[TimeTable]
    recording: Recording
    path: Path | None = None
    text: str = ""
    title: str = ""
    description: str = ""
    backend: str = "fmu"
    warnings: list[str] = field(default_factory=list)
    #: The temporary folder an SSP archive was extracted into (its FMUs are there): removed when
    #: the scenario is released (``workdir.cleanup()`` removes it at once). None for a TOML file.
    workdir: Any = field(default=None, repr=False, compare=False)
    #: The :class:`orchestration.cosim.resolver.Resolver` the loader resolved model names with; the
    #: master asks it to check the FMUs and for in-process instances (None: FMU paths only).
    resolver: Any = field(default=None, repr=False, compare=False)
    #: What the command line changed in the instances (``Overrides.use`` and ``steps``), one
    #: line each (``"controller: BiplaneBSC instead of BiplaneHC"``); also at the end of the
    #: title and in the run's metadata.
    changes: list[str] = field(default_factory=list)

    def sources(self) -> dict[tuple[str, str], tuple[str, str]]:
        """(dst instance, input) -> (src instance, output), for every connected input element."""
        out = {}
        for c in self.connections:
            for s, d in zip(c.src_vars, c.dst_vars, strict=False):
                out[(c.dst, d)] = (c.src, s)
        return out


@dataclass
class Overrides:
    """Command-line changes applied to the file's contents before validation.

    ``set`` holds ``"instance.parameter=value"`` strings (the value in TOML syntax, or a bare
    string); ``order`` replaces the Gauss-Seidel order; ``force`` allows a run of more than
    :data:`MAX_STEPS` base steps. ``use`` gives instances another model (``"controller=Model"``
    strings, or a mapping instance -> model name or ``.fmu`` path): its connections are kept and
    checked against the new model, its parameters are the new model's defaults (``set`` applies
    after it); ``steps`` gives instances another communication step (``"controller=0.005"``, or a
    mapping instance -> s). See :mod:`orchestration.cosim.swaps`.
    """

    stop: float | None = None
    base_step: float | None = None
    algorithm: str | None = None
    start: float | None = None
    set: list[str] = field(default_factory=list)
    order: list[str] | None = None
    force: bool = False
    use: list[str] | dict[str, str] = field(default_factory=list)
    steps: list[str] | dict[str, float] = field(default_factory=list)
