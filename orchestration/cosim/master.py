"""The co-simulation master: fixed base step, multi-rate instances, Jacobi or Gauss-Seidel.

Time is ``t_n = start + n * base_step`` from the integer step count ``n``, never accumulated. An
instance with communication step ``k * base_step`` is stepped at every ``n`` with ``n % k == 0``
over ``k * base_step`` (its last step is shortened to end at the stop time); its inputs are set
only then, so they are held between its steps.

- **Jacobi**: all instances due at ``n`` get their inputs from the outputs as they were at
  ``t_n``, then all step, then all outputs are read.
- **Gauss-Seidel**: the instances due at ``n`` are stepped one after the other in the order of
  :func:`orchestration.cosim.ordering.gauss_seidel_order` (or the scenario's ``order``), each
  reading the latest outputs of the instances stepped before it.

Initialisation: parameters and bound inputs are set after instantiation; then in initialisation
mode the outputs are propagated to the connected inputs in Gauss-Seidel order, sweeping until
nothing changes (at most ``init_sweeps`` sweeps); after exiting initialisation mode one more
propagation (also to a fixed point) gives consistent values at the start time.

Responsibilities: :mod:`orchestration.cosim.algorithm` lays the data out and steps (numpy only, the
hot loop); this module owns the life cycle around it (creating, initialising, terminating and
freeing the simulators, signals, the temporary folder), turns failures into messages, and calls
the observers: the recorders (:class:`~orchestration.cosim.results_writer.ResultsWriter`,
:class:`~orchestration.cosim.results.MemoryRecorder`) at every recording instant (the native loop's
rows after each of its chunks, :meth:`Master._record_rows`), ``progress`` every
:data:`CHUNK_STEPS` base steps, and the metadata (:attr:`Master.metadata`, written by the writer
when the run starts and ends).

Parameters and bound inputs are set before entering initialisation mode (allowed for every
non-constant parameter, whatever its ``initial``), so the FMUs see them when they set up.

Failures (an FMU returning Discard, Error or Fatal, or an output that is NaN or infinite) stop
the run with a :class:`SimulationError` naming the instance, the FMI function, the simulation
time and the FMU's log lines; the rows recorded so far stay in the CSV, and every instance is
terminated and freed (but an instance is never called again after Fatal). A results file
that cannot be written (a full disk) stops the run the same way, blamed on the file, not an FMU.

Interruptions: while :meth:`Master.run` goes it holds its own SIGINT and SIGTERM handlers (in
the main thread; the previous ones are restored afterwards). They only set a flag, checked once
per base step, so no KeyboardInterrupt is ever raised inside an FMU call (pythonfmu would turn it
into fmi2Fatal); the run stops at the next step boundary, every instance is terminated and freed,
the temporary folder is removed, the rows so far and the metadata (status "interrupted",
``steps_done`` exact) are written, and :class:`RunInterrupted` (a ``KeyboardInterrupt``) is
raised.
"""
from __future__ import annotations

import ctypes
import datetime
import gc
import math
import platform
import re
import shutil
import signal
import sys
import tempfile
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from . import interruption
from .algorithm import Algorithm, NonFinite, Simulator
from .fmu_instance import STATUS, InstanceError
from .resolver import VersionMismatch  # noqa: F401 - raised by the resolver's check; cli, tests
from .results import MemoryRecorder
from .results_folder import OutputError, describe_os_error
from .results_writer import ResultsWriter
from .scenario import Scenario

#: How many base steps run between two progress reports and flushes.
CHUNK_STEPS = 1000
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
        Filled in by :meth:`Master.run`.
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


#: Exit status of a command stopped by a signal (128 + its number, as shells report it).
SIGNAL_EXIT_STATUS: dict[int, int] = {signal.SIGINT: 130, signal.SIGTERM: 143}


class RunInterrupted(KeyboardInterrupt):
    """A run stopped at a step boundary by SIGINT (Ctrl-C) or SIGTERM; the results so far are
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
        return interruption.name(self.signum)

    @property
    def exit_status(self) -> int:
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
        return self.steps / self.loop_time if self.loop_time > 0 else math.nan


class Master:
    """Runs one validated :class:`~orchestration.cosim.scenario.Scenario`.

    Parameters
    ----------
    scenario : Scenario
    out_dir : path, optional
        Results folder (CSV and metadata); None records nothing.
    progress : callable, optional
        ``progress(steps_done, steps_total)``, called every :data:`CHUNK_STEPS` base steps.
    init_sweeps : int
        Most propagation sweeps during initialisation.
    overwrite : bool
        Replace the results of an earlier run in ``out_dir`` (else
        :class:`~orchestration.cosim.results_folder.ResultsExist`).
    handle_signals : bool
        Stop at a step boundary on SIGINT / SIGTERM (see the module docstring).
    recorder : MemoryRecorder, optional
        Also (or instead of ``out_dir``) keep the recorded rows in memory.
    time_calls : bool
        Time every instance's ``fmi2SetReal``, ``fmi2DoStep`` and ``fmi2GetReal`` in the
        stepping loop (the run statistics then give each instance's time and share of the loop
        and the master's own; without it only the loop time and the call counts). Costs
        ``benchmarks/bench_default_scenario.py`` measures (about 2 us per base step of 5 FMUs).
    """

    def __init__(self, scenario: Scenario, out_dir: str | Path | None = None,
                 progress: Callable[[int, int], None] | None = None, init_sweeps: int = 10,
                 overwrite: bool = True, handle_signals: bool = True,
                 recorder: MemoryRecorder | None = None, time_calls: bool = False):
        self.sc = scenario
        self.recorder = recorder
        self.time_calls = time_calls
        #: What the run wrote into ``metadata.json`` (filled by :meth:`run`).
        self.metadata: dict[str, Any] = {}
        self.out_dir = Path(out_dir) if out_dir is not None else None
        self.progress = progress
        self.init_sweeps = init_sweeps
        self.overwrite = overwrite
        self.handle_signals = handle_signals
        #: the number of the signal that asked the run to stop (0: none); one C int, so that
        #: the hot loop reads it through a local name and the native stepping loop
        #: (orchestration/cosim/native/steps.c) before every base step
        self._stop = (ctypes.c_int * 1)()
        sim = scenario.simulation
        self.t0, self.h, self.n_total = sim.start, sim.base_step, sim.n_steps
        #: the stepping algorithm: data layout, plan, base steps, propagation
        self.algorithm = Algorithm(scenario)
        self.order = self.algorithm.order
        self.notes: list[str] = self.algorithm.notes

    # -- set-up ----------------------------------------------------------------------------------
    def _record(self, t: float) -> None:
        """The recorded row at time ``t`` (s) to every recorder (the CSV writer, memory)."""
        row = self.algorithm.row()
        for sink in self._sinks:
            sink.write(t, row)

    def _record_rows(self, rows: np.ndarray) -> None:
        """Recorded rows (``rows[i]``: the time in s, then the row at that time), as
        :meth:`_record` records each, to every recorder (the native loop's chunks)."""
        for sink in self._sinks:
            sink.write_rows(rows)

    # -- simulators ------------------------------------------------------------------------------
    def _check_fmus(self) -> dict[str, Any]:
        """The resolver's check of the run's FMUs before anything is instantiated (this
        project's: their build stamps); per FMU file what the metadata says about it."""
        paths = list(dict.fromkeys(inst.path for inst in self.sc.instances.values()
                                   if inst.path is not None))
        if self.sc.resolver is None:
            return {}
        return self.sc.resolver.check_fmus(paths)

    def _make_simulators(self, tmp: Path, sims: dict[str, Simulator]) -> None:
        """Create every instance's simulator into ``sims`` (filled as it goes, so that the ones
        loaded before a failure are still freed)."""
        if self.sc.backend == "inprocess":
            for name, inst in self.sc.instances.items():
                sims[name] = self.sc.resolver.block_instance(name, inst.interface)
            return
        from fmpy import extract

        from .fmu_instance import FmuInstance
        resolver = self.sc.resolver
        if resolver is not None:
            resolver.prepare_process()
        unzipped: dict[Path, Path] = {}
        from .interface import check_archive
        for name, inst in self.sc.instances.items():
            assert inst.path is not None     # the fmu backend: the loader resolved every FMU
            if inst.path not in unzipped:
                safe = re.sub(r"[^A-Za-z0-9_.-]", "_", inst.path.stem)   # any FMU file name
                try:
                    check_archive(inst.path)     # no entry may land outside its folder
                    unzipped[inst.path] = Path(extract(str(inst.path),
                                                       unzipdir=tmp / f"{len(unzipped)}_{safe}"))
                except Exception as e:   # fmpy raises plain Exceptions, zipfile its own
                    raise InstanceError(name, "extracting the FMU", None, [], str(e)) from None
            try:
                folder = unzipped[inst.path]
                sims[name] = FmuInstance(name, inst.interface, folder,
                                         gil_safe=bool(resolver and resolver.gil_safe(folder)))
            except Exception as e:  # fmpy raises plain Exceptions when a library does not load
                raise InstanceError(name, "loading the FMU's shared library", None, [],
                                str(e)) from None

    # -- the run ---------------------------------------------------------------------------------
    def run(self) -> RunSummary:
        """Initialise, step to the stop time and record; see the module docstring.

        Raises
        ------
        SimulationError
            An instance failed (results so far kept; ``summary`` attached).
        VersionMismatch
            The project's FMUs were built from different sources (nothing was run).
        RunInterrupted
            SIGINT or SIGTERM stopped the run (results so far kept; ``summary`` attached).
        OutputError
            The results folder cannot be claimed or created, or no temporary folder can be made
            (nothing was run).
        """
        # a signal the command line noted while a library swallowed its KeyboardInterrupt
        # (orchestration.cosim.interruption): the run stops at its first step
        self._stop[0] = interruption.take() if self.handle_signals else 0
        previous = self._install_signal_handlers()
        try:
            return self._run()
        finally:
            self._restore_signal_handlers(previous)

    def _install_signal_handlers(self) -> dict[int, Any]:
        if not self.handle_signals or threading.current_thread() is not threading.main_thread():
            return {}
        stop = self._stop

        def on_signal(signum: int, frame: Any) -> None:   # cheap: only a flag
            if not stop[0]:
                stop[0] = signum

        previous: dict[int, Any] = {}
        for sig in SIGNAL_EXIT_STATUS:
            try:
                previous[sig] = signal.signal(sig, on_signal)
            except (ValueError, OSError):
                pass
        return previous

    @staticmethod
    def _restore_signal_handlers(previous: dict[int, Any]) -> None:
        for sig, handler in previous.items():
            signal.signal(sig, handler if handler is not None else signal.SIG_DFL)

    # C901: the life cycle (set-up, the loop, each outcome, clean-up) reads best in the order it
    # runs; the stepping itself is apart (algorithm.py).
    def _run(self) -> RunSummary:  # noqa: C901
        sc = self.sc
        wall0 = time.perf_counter()
        stamps = self._check_fmus() if sc.backend == "fmu" else {}
        try:
            # the object removes the folder if a signal comes before the try below is entered
            scratch = interruption.temporary_directory(prefix="biplane-cosim-")
            tmp = Path(scratch.name)
        except OSError as e:
            raise OutputError(e.errno, f"cannot create a temporary folder in "
                                       f"{tempfile.gettempdir()}: {describe_os_error(e)} (set "
                                       f"TMPDIR to a writable folder)") from None
        try:
            self.metadata = self._metadata(stamps)
            writer = (ResultsWriter(self.out_dir, sc.recording.columns, self.metadata,
                                    overwrite=self.overwrite,
                                    formatter=self.algorithm.row_formatter())
                      if self.out_dir is not None else None)
        except BaseException:
            shutil.rmtree(tmp, ignore_errors=True)
            raise
        self.writer = writer
        self._sinks = [s for s in (writer, self.recorder) if s is not None]
        sims: dict[str, Simulator] = {}
        status, error, steps_done, loop_time, loop_cpu = "ok", None, 0, 0.0, 0.0
        self._n_done = 0
        self._phase = "instantiation"
        try:
            self._make_simulators(tmp, sims)
            self._initialise(sims)
            loop0, cpu0 = time.perf_counter(), time.process_time()
            try:
                steps_done = self._loop()
            finally:
                loop_time = time.perf_counter() - loop0
                loop_cpu = time.process_time() - cpu0
            if self._stop[0]:
                status = "interrupted"
        except InstanceError as e:
            status, error = "failed", self._instance_error(e)
        except NonFinite as e:
            status, error = "failed", self._non_finite_error(e)
        except OutputError as e:
            status = "failed"
            error = SimulationError(f"{e} (at t = {self.t0 + self._n_done * self.h:.9g} s)",
                                    function="writing the results",
                                    time=self.t0 + self._n_done * self.h)
        except KeyboardInterrupt:       # signals not handled here (not the main thread)
            status = "interrupted"
            raise
        except BaseException as e:
            status = "failed"
            error = SimulationError(f"{type(e).__name__}: {e}")
            raise
        finally:
            cleanup_notes = self._cleanup(sims, tmp)
            self.notes += cleanup_notes
            if status != "ok":
                steps_done = self._n_done
            statistics = (dict(self.algorithm.statistics(steps_done, loop_time,
                                                         self.time_calls), loop_cpu_s=loop_cpu)
                          if self._phase == "stepping" else None)
            summary = RunSummary(status, self.out_dir, steps_done,
                                 time.perf_counter() - wall0, loop_time, self.order,
                                 str(error) if error else None, list(self.notes), statistics)
            t_reached = self.t0 + steps_done * self.h
            failure = interrupted = None
            if error is not None:
                failure = {"instance": error.instance or None,
                           "function": error.function or None,
                           "time": error.time, "status": error.status, "log": error.log}
            if status == "interrupted":
                interrupted = {"signal": _signal_name(self._stop[0]), "time": t_reached}
            outcome = dict(
                wall_time_s=summary.wall_time, loop_time_s=loop_time, steps_done=steps_done,
                time_reached=t_reached, steps_per_second=summary.steps_per_second,
                notes=self.notes, failure=failure, interrupted=interrupted,
                statistics=statistics,
                fmu_log={n: list(u.log)[-50:] for n, u in sims.items() if u.log})
            self.metadata.update(outcome, status=status, error=str(error) if error else None)
            if writer is not None:
                problems = writer.close(status, str(error) if error else None, **outcome)
                if problems and error is None and status == "ok":
                    status = summary.status = "failed"
                    error = SimulationError("; ".join(problems), function="writing the results",
                                            time=t_reached)
                    summary.error = str(error)
                summary.notes += problems
        if error is not None:
            error.summary = summary
            raise error
        if status == "interrupted":
            raise RunInterrupted(self._stop[0], t_reached, summary)
        return summary

    def _initialise(self, sims: dict[str, Simulator]) -> None:
        sc = self.sc
        self.algorithm.bind(sims)
        for u in sims.values():
            u.instantiate(sc.simulation.start, sc.simulation.stop)
        self._phase = "initialisation"
        for name, u in sims.items():
            if sc.instances[name].parameters:
                u.set_values(sc.instances[name].parameters)
        for u in sims.values():
            u.enter_initialization()
        self.algorithm.start()
        self._propagate("in initialisation mode")
        for name in self.order:
            sims[name].exit_initialization()
        self._propagate("after initialisation")
        self._phase = "stepping"
        if self._sinks:
            self._record(self.t0)

    def _propagate(self, when: str) -> None:
        """Outputs to connected inputs until nothing changes; a note if they never settle."""
        if not self.algorithm.propagate(self.init_sweeps):
            self.notes.append(f"initialisation ({when}) did not reach a fixed point in "
                              f"{self.init_sweeps} sweeps (an algebraic loop?)")

    def _loop(self) -> int:
        """Step to the stop time or to the first step boundary after a signal; returns the
        number of base steps done."""
        n, total = 0, self.n_total
        writer = self.writer
        algorithm = self.algorithm
        plan = algorithm.plan()
        stop = self._stop
        record = self._record if self._sinks else None
        record_rows = self._record_rows if self._sinks else None
        while n < total and not stop[0]:
            end = min(total, n + CHUNK_STEPS)
            try:
                n = algorithm.advance(n, end, plan, stop, record, self.time_calls, record_rows)
            except Exception:
                self._n_done = algorithm.n_done
                raise
            self._n_done = n
            if writer is not None:
                writer.flush()
            if self.progress is not None:
                self.progress(n, total)
        return n

    # -- failures and the way out ----------------------------------------------------------------
    def _time_of(self, exc: Any) -> float:
        n = getattr(exc, "n", None)
        return self.t0 + n * self.h if n is not None else self.t0

    def _describe(self, name: str) -> str:
        return f"instance '{name}' (model {self.sc.instances[name].model_name})"

    @staticmethod
    def _quote_log(name: str, log: list[str]) -> str:
        if not log:
            return f"\nThe FMU of '{name}' logged nothing."
        tail = log[-LOG_LINES_IN_MESSAGE:]
        head = (f"\nLog of '{name}' (last {len(tail)} of {len(log)} lines):" if len(log) > len(tail)
                else f"\nLog of '{name}':")
        return head + "".join("\n  " + line.replace("\n", "\n  ") for line in tail)

    def _instance_error(self, e: InstanceError) -> SimulationError:
        t = self._time_of(e)
        status = STATUS[e.status] if e.status is not None and 0 <= e.status < 6 else None
        what = f"returned {status}" if status else "failed"
        where = f"at t = {t:.9g} s" if self._phase == "stepping" else \
            f"during {self._phase} (t = {t:.9g} s)"
        msg = f"{self._describe(e.instance)}: {e.function} {what} {where}"
        if e.detail:
            msg += f" ({e.detail})"
        if status == "Fatal":
            msg += "; the instance is not called again (FMI forbids any call after Fatal)"
        msg += self._quote_log(e.instance, e.log)
        return SimulationError(msg, e.instance, e.function, t, status, e.log)

    def _non_finite_error(self, e: NonFinite) -> SimulationError:
        entry = e.entry
        n = getattr(e, "n", None)
        bad = [i for i, v in enumerate(entry.out.tolist()) if not math.isfinite(v)]
        i = bad[0] if bad else 0
        value = entry.out[i]
        kind = "NaN" if math.isnan(value) else ("+inf" if value > 0 else "-inf")
        if self._phase == "stepping" and n is not None:
            t_out = self.t0 + (n + entry.ratio if n + entry.ratio <= self.n_total
                               else self.n_total) * self.h
            when = (f"at t = {t_out:.9g} s (read by fmi2GetReal after fmi2DoStep from "
                    f"t = {self.t0 + n * self.h:.9g} s)")
        else:
            t_out = self.t0
            when = f"at t = {t_out:.9g} s (read by fmi2GetReal during {self._phase})"
        others = f" ({len(bad)} non-finite outputs)" if len(bad) > 1 else ""
        log = list(entry.sim.log)
        msg = (f"{self._describe(entry.name)}: output '{entry.out_names[i]}' is {kind} "
               f"{when}{others}" + self._quote_log(entry.name, log))
        return SimulationError(msg, entry.name, "fmi2GetReal", t_out, None, log)

    def _cleanup(self, sims: dict[str, Simulator], tmp: Path) -> list[str]:
        """Terminate and free every instance that may still be called; never raises."""
        notes = []
        for name, u in sims.items():
            try:
                u.terminate()
            except InstanceError as e:
                notes.append(f"{name}: {e}")
            except Exception as e:
                notes.append(f"{name}: terminate raised {type(e).__name__}: {e}")
        for name, u in sims.items():
            try:
                u.free()
            except Exception as e:
                notes.append(f"{name}: free raised {type(e).__name__}: {e}")
        shutil.rmtree(tmp, ignore_errors=True)
        # an FMU may put its resources folder on sys.path (pythonfmu's do): drop the removed ones
        inside = str(tmp)
        sys.path[:] = [p for p in sys.path if not str(p).startswith(inside)]
        # fmpy's FMU2Slave leaves reference cycles per loaded library; collect them now rather
        # than at the collector's next full pass (1000 runs in one process: +14.5 % RSS
        # without, +8.3 % with; benchmarks/soak_fmus.py)
        gc.collect()
        return notes

    def _metadata(self, stamps: dict[str, Any]) -> dict[str, Any]:
        sc, sim = self.sc, self.sc.simulation
        import fmpy

        instances = {}
        for name, inst in sc.instances.items():
            iface = inst.interface
            instances[name] = {
                "model": iface.model_name, "fmu": str(inst.path) if inst.path else None,
                "guid": iface.guid, "version": iface.version,
                "generation_tool": iface.generation_tool, "step": inst.step,
                "ratio": inst.ratio, "parameters": inst.parameters,
                "stamp": stamps.get(str(inst.path)) if inst.path else None}
        return {
            "scenario": {"file": str(sc.path) if sc.path else None, "title": sc.title,
                         "content": sc.text},
            "backend": sc.backend, "start": sim.start, "stop": sim.stop,
            "base_step": sim.base_step, "n_steps": sim.n_steps, "algorithm": sim.algorithm,
            "order": self.order, "record_interval": sc.recording.interval,
            "instances": instances, "connections": [c.text for c in sc.connections],
            "timetables": [{"target": f"{t.target}.{t.variable}", "times": t.times,
                            "values": t.values, "interpolation": t.interpolation}
                           for t in sc.timetables],
            "warnings": sc.warnings, "notes": self.notes,
            "started": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
            "versions": {"python": platform.python_version(), "fmpy": fmpy.__version__,
                         "numpy": np.__version__,
                         **(sc.resolver.versions() if sc.resolver is not None else {})},
        }


def _signal_name(signum: int) -> str:
    try:
        return signal.Signals(signum).name
    except ValueError:
        return str(signum)
