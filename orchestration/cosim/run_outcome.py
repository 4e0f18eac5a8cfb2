"""How a run ends: what it did (:class:`RunSummary`), and the errors that stop it with a message.

A failing instance stops the run with a :class:`SimulationError` naming the instance, its model,
the FMI function, the simulation time and the FMU's last log lines (:func:`instance_error`,
:func:`non_finite_error`); a signal stops it with :class:`RunInterrupted` (a
``KeyboardInterrupt``), whose :attr:`~RunInterrupted.exit_status` is what shells report.
"""
from __future__ import annotations

import math
import signal
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from . import interruption
from .fmu_instance import STATUS, InstanceError
from .layout import NonFinite
from .scenario import Scenario, Simulation

#: FMU log lines quoted in an error message.
LOG_LINES_IN_MESSAGE = 20


class SimulationError(RuntimeError):
    """A run stopped by a failing instance; the results recorded before it are kept.

    Attributes
    ----------
    instance, function : str
    time : float
        Simulation time of the failure, s.
    status : str or None
        "Discard", "Error", "Fatal", or None (non-finite output, an exception in-process).
    log : list of str
        The instance's own log lines.
    summary : RunSummary or None
        Filled in by :meth:`orchestration.cosim.master.Master.run`.
    """

    def __init__(self, message: str, instance: str = "", function: str = "",
                 time: float = math.nan, status: str | None = None,
                 log: list[str] | None = None):
        super().__init__(message)
        self.instance = instance
        self.function = function
        self.time = time
        self.status = status
        self.log = list(log or [])
        self.summary: RunSummary | None = None
        #: The rows recorded before the failure (:func:`orchestration.api.simulate` fills it).
        self.results: Any = None


#: Exit status of a command stopped by each of the signals that stop a run cleanly (128 + its
#: number, as shells report it: SIGINT 130, SIGTERM 143, SIGHUP 129, ...).
SIGNAL_EXIT_STATUS: dict[int, int] = {int(s): 128 + int(s)
                                      for s in interruption.STOP_SIGNALS}


class RunInterrupted(KeyboardInterrupt):
    """A run stopped at a step boundary by a signal (SIGINT, SIGTERM, SIGHUP, ...).

    One of the :data:`~orchestration.cosim.interruption.STOP_SIGNALS`; the results so far are
    kept and the metadata says "interrupted".

    Attributes
    ----------
    signum : int
    time : float
        Simulation time reached, s.
    summary : RunSummary
    """

    def __init__(self, signum: int, time: float, summary: RunSummary):
        self.signum = signum
        self.time = time
        self.summary = summary
        #: The rows recorded before the signal (:func:`orchestration.api.simulate` fills it).
        self.results: Any = None
        super().__init__(f"interrupted by {self.signal_name} at t = {time:.9g} s "
                         f"({summary.steps} base steps done)")

    @property
    def signal_name(self) -> str:
        """The signal's name (``SIGINT``, ``SIGTERM``)."""
        return interruption.name(self.signum)

    @property
    def exit_status(self) -> int:
        """The exit status of a command stopped by the signal."""
        return SIGNAL_EXIT_STATUS.get(self.signum, 128 + self.signum)


@dataclass
class RunSummary:
    """What a run did: status, where the results are, timing."""

    status: str
    results_dir: Path | None
    steps: int
    wall_time: float
    loop_time: float
    order: list[str]
    error: str | None = None
    notes: list[str] = field(default_factory=list)
    #: the stepping loop's statistics (``metadata.json``'s "statistics";
    #: :func:`orchestration.cosim.run_statistics.format_statistics`)
    statistics: dict[str, Any] | None = None

    @property
    def steps_per_second(self) -> float:
        """Base steps per second of the loop's wall time (NaN without a loop time)."""
        return self.steps / self.loop_time if self.loop_time > 0 else math.nan


def _time_of(exc: Any, sim: Simulation) -> float:
    n = getattr(exc, "n", None)
    return sim.start + n * sim.base_step if n is not None else sim.start


def _describe(name: str, sc: Scenario) -> str:
    return f"instance '{name}' (model {sc.instances[name].model_name})"


def quote_log(name: str, log: list[str]) -> str:
    """The last :data:`LOG_LINES_IN_MESSAGE` lines of an instance's log, for a message."""
    if not log:
        return f"\nThe FMU of '{name}' logged nothing."
    tail = log[-LOG_LINES_IN_MESSAGE:]
    head = (f"\nLog of '{name}' (last {len(tail)} of {len(log)} lines):" if len(log) > len(tail)
            else f"\nLog of '{name}':")
    return head + "".join("\n  " + line.replace("\n", "\n  ") for line in tail)



def instance_error(e: InstanceError, phase: str, sc: Scenario) -> SimulationError:
    """The error of a failed FMI call in ``phase`` ("instantiation", ..., "stepping")."""
    t = _time_of(e, sc.simulation)
    status = STATUS[e.status] if e.status is not None and 0 <= e.status < 6 else None
    what = f"returned {status}" if status else "failed"
    where = f"at t = {t:.9g} s" if phase == "stepping" else \
        f"during {phase} (t = {t:.9g} s)"
    msg = f"{_describe(e.instance, sc)}: {e.function} {what} {where}"
    if e.detail:
        msg += f" ({e.detail})"
    if status == "Fatal":
        msg += "; the instance is not called again (FMI forbids any call after Fatal)"
    msg += quote_log(e.instance, e.log)
    return SimulationError(msg, e.instance, e.function, t, status, e.log)



def non_finite_error(e: NonFinite, phase: str, sc: Scenario) -> SimulationError:
    """The error of an output read as NaN or infinite in ``phase``."""
    sim = sc.simulation
    t0, h, n_total = sim.start, sim.base_step, sim.n_steps
    entry = e.entry
    n = getattr(e, "n", None)
    bad = [i for i, v in enumerate(entry.out.tolist()) if not math.isfinite(v)]
    i = bad[0] if bad else 0
    value = entry.out[i]
    kind = "NaN" if math.isnan(value) else ("+inf" if value > 0 else "-inf")
    # the FMU's version's names of the calls (FmuInstance.FUNCTIONS; FMI 2.0's for a block)
    _, do, get = getattr(entry.sim, "FUNCTIONS", ("fmi2SetReal", "fmi2DoStep", "fmi2GetReal"))
    if phase == "stepping" and n is not None:
        t_out = t0 + (n + entry.ratio if n + entry.ratio <= n_total else n_total) * h
        when = (f"at t = {t_out:.9g} s (read by {get} after {do} from "
                f"t = {t0 + n * h:.9g} s)")
    else:
        t_out = t0
        when = f"at t = {t_out:.9g} s (read by {get} during {phase})"
    others = f" ({len(bad)} non-finite outputs)" if len(bad) > 1 else ""
    log = list(entry.sim.log)
    msg = (f"{_describe(entry.name, sc)}: output '{entry.out_names[i]}' is {kind} "
           f"{when}{others}" + quote_log(entry.name, log))
    return SimulationError(msg, entry.name, get, t_out, None, log)


def signal_name(signum: int) -> str:
    """``SIGINT`` for 2, ...; the number as text for one with no name (the metadata's)."""
    try:
        return signal.Signals(signum).name
    except ValueError:
        return str(signum)
