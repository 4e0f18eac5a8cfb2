"""Observers of a run: what the master says while it runs, and the three that record it.

The master (:class:`~orchestration.cosim.master.Master`) steps; it knows no file format. Its
caller attaches observers (``Master(scenario, observers=[...])``, libcosim's shape) and the master
calls each, in the order given, at the moments of the :class:`Observer` protocol: the run started
(:class:`RunStart`: the scenario, the recorded columns, the metadata), rows recorded (one at a
time from the Python loop, a chunk's at once from the native loop), a chunk of base steps done,
and the run ended, however it ended (:class:`RunEnd`: "ok", "failed" or "interrupted").

The three observers this package has:

- :class:`CsvRecorder`: ``results.csv`` and ``metadata.json`` in a results folder
  (:class:`~orchestration.cosim.results_writer.ResultsWriter`: the lock, ``overwrite``, the
  failure and interruption paths);
- :class:`MemoryRecorder`: the rows in memory, as :class:`~orchestration.cosim.results.Results`;
- :class:`RunMetadata`: the metadata in memory (what ``metadata.json`` holds, without the
  folder's own keys).
"""
from __future__ import annotations

import datetime
import functools
import platform
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any, Protocol

import fmpy
import numpy as np

from .results import Results
from .results_writer import ResultsWriter
from .scenario import Scenario


@dataclass(frozen=True)
class RunStart:
    """What the master tells its observers when a run starts (before anything is instantiated).

    Attributes
    ----------
    scenario : Scenario
    order : list of str
        The stepping order.
    notes : list of str
        The master's notes (the list itself: it grows while the run goes).
    stamps : dict
        The resolver's check of each FMU file (:meth:`Resolver.check_fmus
        <orchestration.cosim.resolver.Resolver.check_fmus>`).
    formatter : (format_row, format_rows) or None
        The native library's writers of a row's text, each number as ``repr`` writes it
        (:func:`orchestration.cosim.native_steps.row_formatter`); None: not available here.
    """

    scenario: Scenario
    order: list[str]
    notes: list[str]
    stamps: dict[str, Any]
    formatter: tuple[Any, Any] | None = None

    @property
    def columns(self) -> list[str]:
        """The recorded columns, without ``time``, in recording order."""
        return list(self.scenario.recording.columns)

    @property
    def rows(self) -> int:
        """The rows a whole run records (the start time, then every recording interval)."""
        sc = self.scenario
        return 1 + sc.simulation.n_steps // max(1, sc.recording.ratio)

    @functools.cached_property
    def metadata(self) -> dict[str, Any]:
        """The run described as ``metadata.json`` starts.

        One dict for every observer: copy it before changing it.
        """
        return describe_run(self)


def describe_run(run: RunStart) -> dict[str, Any]:
    """The metadata of a run as it starts.

    The scenario (file, content), the simulation settings, the order, each instance's FMU (GUID,
    version, tool, stamp), the connections, time tables, warnings and notes, the start time and the
    versions.
    """
    sc, sim = run.scenario, run.scenario.simulation
    instances = {}
    for name, inst in sc.instances.items():
        iface = inst.interface
        instances[name] = {
            "model": iface.model_name, "fmu": str(inst.path) if inst.path else None,
            "guid": iface.guid, "version": iface.version,
            "generation_tool": iface.generation_tool, "step": inst.step,
            "ratio": inst.ratio, "parameters": inst.parameters,
            "stamp": run.stamps.get(str(inst.path)) if inst.path else None}
    return {
        "scenario": {"file": str(sc.path) if sc.path else None, "title": sc.title,
                     "content": sc.text, **({"changes": sc.changes} if sc.changes else {})},
        "backend": sc.backend, "start": sim.start, "stop": sim.stop,
        "base_step": sim.base_step, "n_steps": sim.n_steps, "algorithm": sim.algorithm,
        "order": run.order, "record_interval": sc.recording.interval,
        "instances": instances, "connections": [c.text for c in sc.connections],
        "timetables": [{"target": f"{t.target}.{t.variable}", "times": t.times,
                        "values": t.values, "interpolation": t.interpolation}
                       for t in sc.timetables],
        "warnings": sc.warnings, "notes": run.notes,
        "started": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "versions": {"python": platform.python_version(), "fmpy": fmpy.__version__,
                     "numpy": np.__version__,
                     **(sc.resolver.versions() if sc.resolver is not None else {})},
    }


@dataclass(frozen=True)
class RunEnd:
    """How a run ended, as the master tells its observers.

    The fields are in the order ``metadata.json`` gives them (:meth:`fields`).

    Attributes
    ----------
    wall_time_s, loop_time_s : float
        The whole run and its stepping loop, wall clock, s.
    steps_done : int
        Base steps done.
    time_reached : float
        Simulation time reached, s.
    steps_per_second : float
    notes : list of str
    failure : dict or None
        The failing instance, function, time, FMI status and log lines.
    interrupted : dict or None
        The signal and the time it stopped the run at.
    statistics : dict or None
        The stepping loop's statistics (:mod:`orchestration.cosim.run_statistics`); None when
        the run never reached the loop.
    fmu_log : dict of str to list of str
        The last log lines of each instance that logged.
    status : {"ok", "failed", "interrupted"}
    error : str or None
        The error's message.
    """

    wall_time_s: float
    loop_time_s: float
    steps_done: int
    time_reached: float
    steps_per_second: float
    notes: list[str]
    failure: dict[str, Any] | None
    interrupted: dict[str, Any] | None
    statistics: dict[str, Any] | None
    fmu_log: dict[str, list[str]]
    status: str
    error: str | None

    def fields(self) -> dict[str, Any]:
        """Every field by name, in order (what the metadata is updated with)."""
        return {f.name: getattr(self, f.name) for f in fields(self)}


class Observer(Protocol):
    """What the master calls on each observer of a run, in this order.

    Subclass it to inherit the defaults (nothing done; ``record_rows`` as one ``record`` per
    row). An exception from ``run_started`` stops the run before anything is instantiated (the
    observers started before it are ended with status "failed"); from ``record`` or
    ``record_rows``, an :class:`~orchestration.cosim.results_folder.OutputError` fails the run
    like a failing instance. ``run_ended`` is always called once a run has started, and never
    raises.
    """

    #: Whether it wants the recorded rows (False: ``record`` and ``record_rows`` are never
    #: called, and a run whose observers all say False computes no rows).
    records: bool = True

    def run_started(self, run: RunStart) -> None:
        """The run starts (nothing instantiated yet)."""
        return None

    def record(self, t: float, row: np.ndarray) -> None:
        """One recorded row: the time ``t`` (s) and the recorded columns' values.

        The values are an array overwritten by the next row: copy what is kept.
        """
        return None

    def record_rows(self, rows: np.ndarray) -> None:
        """Recorded rows at once (the native loop's chunk).

        ``rows[i]`` is the time (s), then the values, as :meth:`record` gets them (a view valid
        during the call only).
        """
        for r in rows:
            self.record(float(r[0]), r[1:])

    def stepped(self, n: int, total: int) -> None:
        """``n`` of ``total`` base steps are done.

        Told every :data:`~orchestration.cosim.master.CHUNK_STEPS`, and at the end.
        """
        return None

    def run_ended(self, end: RunEnd) -> list[str]:
        """The run ended, however it did; return the problems met, one text each. Never raises.

        A problem is, for example, a file that could not be written.
        """
        return []


class CsvRecorder(Observer):
    """Records into a results folder: ``results.csv`` row by row and ``metadata.json``.

    ``metadata.json`` is written when the run starts and when it ends
    (:class:`~orchestration.cosim.results_writer.ResultsWriter`).

    Parameters
    ----------
    out_dir : path
        The results folder: created if missing, claimed for the run (its lock file).
    overwrite : bool
        Replace the results of an earlier run in the folder; if False such a folder stops the
        run before anything is instantiated
        (:class:`~orchestration.cosim.results_folder.ResultsExist`).
    flush_seconds : float
        Longest wall time between two flushes of the CSV to disk.
    """

    def __init__(self, out_dir: str | Path, overwrite: bool = True, flush_seconds: float = 1.0):
        self.results_dir = Path(out_dir)
        self.overwrite = overwrite
        self.flush_seconds = flush_seconds
        #: the writer of the run going (None before the run starts)
        self.writer: ResultsWriter | None = None

    def run_started(self, run: RunStart) -> None:
        """Open the results folder's writer with the run's columns and metadata."""
        self.writer = ResultsWriter(self.results_dir, run.columns, run.metadata,
                                    flush_seconds=self.flush_seconds, overwrite=self.overwrite,
                                    formatter=run.formatter)

    def record(self, t: float, row: np.ndarray) -> None:
        """Write one row to ``results.csv``."""
        self.writer.write(t, row)     # type: ignore[union-attr]  # only while a run goes

    def record_rows(self, rows: np.ndarray) -> None:
        """Write a chunk's rows to ``results.csv``."""
        self.writer.write_rows(rows)  # type: ignore[union-attr]

    def stepped(self, n: int, total: int) -> None:
        """Let the writer flush the rows written so far."""
        self.writer.flush()           # type: ignore[union-attr]

    def run_ended(self, end: RunEnd) -> list[str]:
        """Close the CSV, write the final metadata, release the folder; return the problems met."""
        if self.writer is None:
            return []
        outcome = end.fields()
        status, error = outcome.pop("status"), outcome.pop("error")
        return self.writer.close(status, error, **outcome)


class MemoryRecorder(Observer):
    """Keeps the recorded rows in memory.

    One float64 array, preallocated when the run starts for the rows a whole run records;
    :meth:`results` gives the rows so far (all of them, or those before a failure) as
    :class:`~orchestration.cosim.results.Results`.
    """

    def __init__(self) -> None:
        self.columns: list[str] = []
        self.time = np.empty(0)
        self.data = np.empty((0, 0))
        self.rows = 0

    def run_started(self, run: RunStart) -> None:
        """Allocate the rows the whole run records."""
        self.columns = run.columns
        self.time = np.empty(run.rows)
        self.data = np.empty((run.rows, len(self.columns)))
        self.rows = 0

    def record(self, t: float, row: np.ndarray) -> None:
        """Keep one row (copied)."""
        i = self.rows
        if i == len(self.time):         # more rows than planned (never in a run): grow
            self.time = np.resize(self.time, 2 * i + 1)
            self.data = np.resize(self.data, (2 * i + 1, len(self.columns)))
        self.time[i] = t
        self.data[i] = row
        self.rows = i + 1

    def record_rows(self, rows: np.ndarray) -> None:
        """Keep a chunk's rows (copied)."""
        i, k = self.rows, len(rows)
        while i + k > len(self.time):   # more rows than planned (never in a run): grow
            self.time = np.resize(self.time, 2 * len(self.time) + 1)
            self.data = np.resize(self.data, (len(self.time), len(self.columns)))
        self.time[i:i + k] = rows[:, 0]
        self.data[i:i + k] = rows[:, 1:]
        self.rows = i + k

    def results(self, metadata: dict[str, Any] | None = None, path: Path | None = None,
                summary: Any = None) -> Results:
        """The rows recorded so far as :class:`~orchestration.cosim.results.Results`.

        Each signal is a column view, with ``metadata``, ``path`` and ``summary``.
        """
        n = self.rows
        data = self.data[:n]
        signals = {name: data[:, j] for j, name in enumerate(self.columns)}
        return Results(time=self.time[:n], signals=signals, metadata=dict(metadata or {}),
                       path=path, summary=summary)


class RunMetadata(Observer):
    """Keeps the run's metadata in memory (:attr:`metadata`).

    The description of the run when it starts (:attr:`RunStart.metadata`), updated with its outcome
    (:meth:`RunEnd.fields`) when it ends; what ``metadata.json`` holds, without the results folder's
    own keys (columns, rows, the replaced results).
    """

    records = False

    def __init__(self) -> None:
        #: the run's metadata (empty before a run starts)
        self.metadata: dict[str, Any] = {}

    def run_started(self, run: RunStart) -> None:
        """Keep a copy of the run's description."""
        self.metadata = dict(run.metadata)

    def run_ended(self, end: RunEnd) -> list[str]:
        """Add the run's outcome to the metadata; nothing can fail here."""
        self.metadata.update(end.fields())
        return []
