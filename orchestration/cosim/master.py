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
freeing the simulators, signals, the temporary folder), turns failures into messages, and tells
the observers its caller attached (:mod:`orchestration.cosim.observers`: the run started, every
recorded row, or the native loop's rows after each of its chunks, every :data:`CHUNK_STEPS` base
steps, the run ended); it writes no file itself.

Parameters and bound inputs are set before entering initialisation mode (allowed for every
non-constant parameter, whatever its ``initial``), so the FMUs see them when they set up.

Failures (an FMU returning Discard, Error or Fatal, or an output that is NaN or infinite) stop
the run with a :class:`SimulationError` naming the instance, the FMI function, the simulation
time and the FMU's log lines; the rows recorded so far stay with the observers (in the CSV), and
every instance is terminated and freed (but an instance is never called again after Fatal). A
results file that cannot be written (a full disk) stops the run the same way, blamed on the file,
not an FMU.

Interruptions: while :meth:`Master.run` goes it holds its own handlers of SIGINT, SIGTERM and
the other :data:`~orchestration.cosim.interruption.STOP_SIGNALS` (SIGHUP, SIGQUIT, SIGUSR1/2,
SIGALRM; one the process ignores, as ``nohup`` makes SIGHUP, stays ignored), in the main
thread; the previous ones are restored afterwards. They only set a flag, checked once
per base step, so no KeyboardInterrupt is ever raised inside an FMU call (pythonfmu would turn it
into fmi2Fatal); the run stops at the next step boundary, every instance is terminated and freed,
the temporary folder is removed, the observers are told (status "interrupted", ``steps_done``
exact: the rows so far and the metadata are written), and :class:`RunInterrupted` (a
``KeyboardInterrupt``) is raised. A signal during the clean-up after the last step is not
lost: the status is "interrupted" (or, if it came after the observers were told, the metadata
says "ok" and :class:`RunInterrupted` is raised all the same).
"""
from __future__ import annotations

import ctypes
import gc
import math
import os
import re
import shutil
import signal
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from . import interruption
from .algorithm import Algorithm
from .archives import extract_fmu
from .fmu_instance import InstanceError
from .fmu_open import open_instance
from .interface import check_archive
from .layout import NonFinite
from .observers import Observer, RunEnd, RunStart
from .resolver import VersionMismatch  # noqa: F401 - raised by the resolver's check; cli, tests
from .results_folder import OutputError, describe_os_error
from .run_outcome import (
    SIGNAL_EXIT_STATUS,
    RunInterrupted,
    RunSummary,
    SimulationError,
    instance_error,
    non_finite_error,
    signal_name,
)
from .scenario import Scenario
from .simulator import Simulator

#: How many base steps run between two progress reports and flushes.
CHUNK_STEPS = 1000

class Master:
    """Runs one validated :class:`~orchestration.cosim.scenario.Scenario`; tells its observers.

    Parameters
    ----------
    scenario : Scenario
    observers : sequence of Observer
        Told of the run as it goes (:mod:`orchestration.cosim.observers`): a
        :class:`~orchestration.cosim.observers.CsvRecorder` for a results folder, a
        :class:`~orchestration.cosim.observers.MemoryRecorder` for the rows in memory, a
        :class:`~orchestration.cosim.observers.RunMetadata` for the metadata; none: nothing is
        recorded.
    progress : callable, optional
        ``progress(steps_done, steps_total)``, called every :data:`CHUNK_STEPS` base steps.
    init_sweeps : int
        Most propagation sweeps during initialisation.
    handle_signals : bool
        Stop at a step boundary on SIGINT, SIGTERM, SIGHUP, ... (see the module docstring).
    time_calls : bool
        Time every instance's ``fmi2SetReal``, ``fmi2DoStep`` and ``fmi2GetReal`` in the
        stepping loop (the run statistics then give each instance's time and share of the loop
        and the master's own; without it only the loop time and the call counts). Its cost is
        measured in ``docs/performance.md`` ('Run statistics').

    Examples
    --------
    A run kept in memory, its rows and its metadata (``CsvRecorder(out_dir)`` would write them
    into a folder):

    >>> from orchestration import System
    >>> from orchestration.cosim.observers import MemoryRecorder, RunMetadata
    >>> s = System(stop=0.02, base_step=0.01)
    >>> s.add("trajectory", "BiplaneTrajectory")
    >>> s.record(["trajectory.pos[3]"])
    >>> memory, metadata = MemoryRecorder(), RunMetadata()
    >>> summary = Master(s.build(backend="inprocess"), [memory, metadata]).run()
    >>> memory.results().time.tolist(), metadata.metadata["status"], summary.steps
    ([0.0, 0.01, 0.02], 'ok', 2)
    """

    def __init__(self, scenario: Scenario, observers: Sequence[Observer] = (), *,
                 progress: Callable[[int, int], None] | None = None, init_sweeps: int = 10,
                 handle_signals: bool = True, time_calls: bool = False):
        if isinstance(observers, (str, os.PathLike)):
            raise TypeError("Master(scenario, observers): a results folder is an observer's, "
                            "Master(scenario, [CsvRecorder(out_dir)]) "
                            "(orchestration.cosim.observers)")
        self.sc = scenario
        self.observers: list[Observer] = list(observers)
        self.time_calls = time_calls
        self.progress = progress
        self.init_sweeps = init_sweeps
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

    # -- the observers ---------------------------------------------------------------------------
    def _recorders(self) -> tuple[Callable[[float], None] | None,
                                  Callable[[np.ndarray], None] | None]:
        """``(record(t), record_rows(rows))`` for the stepping loop; (None, None) if none records.

        They give the recorded row at time ``t`` (s), or a chunk's rows (``rows[i]``: the time, then
        the row), to every observer that records.
        """
        recording = [o for o in self.observers if o.records]
        if not recording:
            return None, None
        row = self.algorithm.row
        if len(recording) == 1:
            one = recording[0].record

            def record(t: float) -> None:
                one(t, row())
            return record, recording[0].record_rows
        each = tuple(o.record for o in recording)
        each_rows = tuple(o.record_rows for o in recording)

        def record_all(t: float) -> None:
            values = row()
            for rec in each:
                rec(t, values)

        def record_rows_all(rows: np.ndarray) -> None:
            for rec in each_rows:
                rec(rows)
        return record_all, record_rows_all

    def _start_observers(self, start: RunStart) -> None:
        """Tell every observer the run starts.

        If one raises, the ones before it are ended ("failed") and the exception goes on.
        """
        for i, o in enumerate(self.observers):
            try:
                o.run_started(start)
            except BaseException as e:
                end = RunEnd(0.0, 0.0, 0, self.t0, math.nan, self.notes, None, None, None, {},
                             "failed", f"{type(e).__name__}: {e}")
                self._end_observers(end, self.observers[:i])
                raise

    @staticmethod
    def _end_observers(end: RunEnd, observers: Sequence[Observer]) -> list[str]:
        """Tell ``observers`` the run ended; the problems they met (never raises)."""
        problems = []
        for o in observers:
            try:
                problems += o.run_ended(end)
            except Exception as e:     # an observer that broke its promise: said, not raised
                problems.append(f"{type(o).__name__}.run_ended raised {type(e).__name__}: {e}")
        return problems

    # -- simulators ------------------------------------------------------------------------------
    def _check_fmus(self) -> dict[str, Any]:
        """The resolver's check of the run's FMUs before anything is instantiated.

        This project's checks their build stamps. Returns per FMU file what the metadata says about
        it.
        """
        paths = list(dict.fromkeys(inst.path for inst in self.sc.instances.values()
                                   if inst.path is not None))
        if self.sc.resolver is None:
            return {}
        return self.sc.resolver.check_fmus(paths)

    def _make_simulators(self, tmp: Path, sims: dict[str, Simulator]) -> None:
        """Create every instance's simulator into ``sims``.

        ``sims`` is filled as it goes, so that the ones loaded before a failure are still freed.
        """
        if self.sc.backend == "inprocess":
            for name, inst in self.sc.instances.items():
                sims[name] = self.sc.resolver.block_instance(name, inst.interface)
            return
        resolver = self.sc.resolver
        if resolver is not None:
            resolver.prepare_process()
        unzipped: dict[Path, Path] = {}
        for name, inst in self.sc.instances.items():
            assert inst.path is not None     # the fmu backend: the loader resolved every FMU
            if inst.path not in unzipped:
                safe = re.sub(r"[^A-Za-z0-9_.-]", "_", inst.path.stem)   # any FMU file name
                try:
                    # no entry may land outside its folder; within the extraction limits
                    check_archive(inst.path)
                    unzipped[inst.path] = extract_fmu(inst.path, tmp / f"{len(unzipped)}_{safe}")
                except Exception as e:   # zipfile raises its own
                    raise InstanceError(name, "extracting the FMU", None, [], str(e)) from None
            try:
                folder = unzipped[inst.path]
                sims[name] = open_instance(name, inst.interface, folder,
                                           gil_safe=bool(resolver and resolver.gil_safe(folder)))
            except Exception as e:  # fmpy raises plain Exceptions when a library does not load
                raise InstanceError(name, "loading the FMU's shared library", None, [],
                                str(e)) from None

    # -- the run ---------------------------------------------------------------------------------
    def run(self) -> RunSummary:
        """Initialise, step to the stop time and tell the observers; see the module docstring.

        Raises
        ------
        SimulationError
            An instance failed (results so far kept; ``summary`` attached).
        VersionMismatch
            The project's FMUs were built from different sources (nothing was run).
        RunInterrupted
            A signal stopped the run (results so far kept; ``summary`` attached).
        OutputError
            An observer cannot claim or create its results folder, or no temporary folder can
            be made (nothing was run).
        """
        # a signal the command line noted while a library swallowed its KeyboardInterrupt
        # (orchestration.cosim.interruption): the run stops at its first step
        self._stop[0] = interruption.take() if self.handle_signals else 0
        previous = self._install_signal_handlers()
        try:
            summary = self._run()
        finally:
            self._restore_signal_handlers(previous)
        if self._stop[0]:    # a signal after the observers were told: said, not lost
            raise RunInterrupted(self._stop[0], self.t0 + summary.steps * self.h, summary)
        return summary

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
                if sig in (signal.SIGINT, signal.SIGTERM) or \
                        signal.getsignal(sig) is not signal.SIG_IGN:   # nohup's SIGHUP stays
                    previous[sig] = signal.signal(sig, on_signal)
            except (ValueError, OSError):
                pass
        return previous

    @staticmethod
    def _restore_signal_handlers(previous: dict[int, Any]) -> None:
        for sig, handler in previous.items():
            signal.signal(sig, handler if handler is not None else signal.SIG_DFL)

    def _run(self) -> RunSummary:
        """The run in its stages: the start, the simulation, the end, the outcome.

        The start: the FMUs checked, a temporary folder, the observers told; the end: clean-up, the
        observers told.
        """
        wall0 = time.perf_counter()
        stamps = self._check_fmus() if self.sc.backend == "fmu" else {}
        scratch = self._scratch()       # removes the folder when it goes, whatever happens
        tmp = Path(scratch.name)
        try:
            self._start_observers(RunStart(self.sc, self.order, self.notes, stamps,
                                           self.algorithm.row_formatter()))
        except BaseException:
            scratch.cleanup()
            raise
        run = _Run()
        try:
            self._simulate(run, tmp)
        except (InstanceError, NonFinite, OutputError) as e:
            run.fail(self._error(e, run))
        except KeyboardInterrupt:       # signals not handled here (not the main thread)
            run.status = "interrupted"
            raise
        except BaseException as e:
            run.fail(SimulationError(f"{type(e).__name__}: {e}"))
            raise
        finally:
            try:
                summary = self._finish(run, tmp, wall0)
            finally:
                scratch.cleanup()   # _finish removed the folder; this ends the object's finalizer
        if run.error is not None:
            run.error.summary = summary
            raise run.error
        if run.status == "interrupted":
            raise RunInterrupted(self._stop[0], self.t0 + summary.steps * self.h, summary)
        return summary

    @staticmethod
    def _scratch() -> tempfile.TemporaryDirectory[str]:
        """A new temporary folder for the FMUs' files.

        :meth:`_cleanup` removes it; the object does too, if a signal comes before the run's ``try``
        is entered.
        """
        try:
            return interruption.temporary_directory(prefix="biplane-cosim-")
        except OSError as e:
            raise OutputError(e.errno, f"cannot create a temporary folder in "
                                       f"{tempfile.gettempdir()}: {describe_os_error(e)} (set "
                                       f"TMPDIR to a writable folder)") from None

    def _simulate(self, run: _Run, tmp: Path) -> None:
        """Instantiate, initialise and step; ``run`` says how far it got."""
        record, record_rows = self._recorders()
        self._make_simulators(tmp, run.sims)
        self._initialise(run, record)
        loop0, cpu0 = time.perf_counter(), time.process_time()
        try:
            run.steps_done = self._loop(run, record, record_rows)
        finally:
            run.loop_time = time.perf_counter() - loop0
            run.loop_cpu = time.process_time() - cpu0
        if self._stop[0]:
            run.status = "interrupted"

    def _error(self, e: InstanceError | NonFinite | OutputError, run: _Run) -> SimulationError:
        """The :class:`SimulationError` of a failure that stops the run."""
        if isinstance(e, InstanceError):
            return instance_error(e, run.phase, self.sc)
        if isinstance(e, NonFinite):
            return non_finite_error(e, run.phase, self.sc)
        t = self.t0 + run.n_done * self.h
        return SimulationError(f"{e} (at t = {t:.9g} s)", function="writing the results",
                               time=t)

    def _finish(self, run: _Run, tmp: Path, wall0: float) -> RunSummary:
        """Clean up and tell the observers how the run ended; return what it did.

        A problem an observer met (a full disk) fails a run that was ok.
        """
        self.notes += self._cleanup(run.sims, tmp)
        if run.status == "ok" and self._stop[0]:   # a signal during the clean-up
            run.status = "interrupted"
        steps_done = run.steps_done if run.status == "ok" else run.n_done
        statistics = (dict(self.algorithm.statistics(steps_done, run.loop_time,
                                                     self.time_calls), loop_cpu_s=run.loop_cpu)
                      if run.phase == "stepping" else None)
        error = run.error
        summary = RunSummary(run.status, self._results_dir(), steps_done,
                             time.perf_counter() - wall0, run.loop_time, self.order,
                             str(error) if error else None, list(self.notes), statistics)
        t_reached = self.t0 + steps_done * self.h
        failure = interrupted = None
        if error is not None:
            failure = {"instance": error.instance or None, "function": error.function or None,
                       "time": error.time, "status": error.status, "log": error.log}
        if run.status == "interrupted":
            interrupted = {"signal": signal_name(self._stop[0]), "time": t_reached}
        end = RunEnd(summary.wall_time, run.loop_time, steps_done, t_reached,
                     summary.steps_per_second, self.notes, failure, interrupted, statistics,
                     {n: list(u.log)[-50:] for n, u in run.sims.items() if u.log}, run.status,
                     str(error) if error else None)
        problems = self._end_observers(end, self.observers)
        if problems and error is None and run.status == "ok":
            run.fail(SimulationError("; ".join(problems), function="writing the results",
                                     time=t_reached))
            summary.status, summary.error = run.status, str(run.error)
        elif problems and error is not None:      # a second failure, told with the first
            error.args = (f"{error}; then: {'; '.join(problems)}",)
            summary.error = str(error)
        summary.notes += problems
        return summary

    def _results_dir(self) -> Path | None:
        """The results folder of the first observer that writes one (``results_dir``)."""
        for o in self.observers:
            folder = getattr(o, "results_dir", None)
            if folder is not None:
                return Path(folder)
        return None

    def _initialise(self, run: _Run, record: Callable[[float], None] | None) -> None:
        """Instantiate, set the values, initialise, propagate; the first row recorded."""
        sc, sims = self.sc, run.sims
        self.algorithm.bind(sims)
        for u in sims.values():
            u.instantiate(sc.simulation.start, sc.simulation.stop)
        run.phase = "initialisation"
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
        run.phase = "stepping"
        if record is not None:
            record(self.t0)

    def _propagate(self, when: str) -> None:
        """Outputs to connected inputs until nothing changes; a note if they never settle."""
        if not self.algorithm.propagate(self.init_sweeps):
            self.notes.append(f"initialisation ({when}) did not reach a fixed point in "
                              f"{self.init_sweeps} sweeps (an algebraic loop?)")

    def _loop(self, run: _Run, record: Callable[[float], None] | None,
              record_rows: Callable[[np.ndarray], None] | None) -> int:
        """Step to the stop time or to the first step boundary after a signal.

        Returns the number of base steps done (``run.n_done`` follows it).
        """
        n, total = 0, self.n_total
        algorithm = self.algorithm
        plan = algorithm.plan()
        stop = self._stop
        observers = self.observers
        while n < total and not stop[0]:
            end = min(total, n + CHUNK_STEPS)
            try:
                n = algorithm.advance(n, end, plan, stop, record, self.time_calls, record_rows)
            except Exception:
                run.n_done = algorithm.n_done
                raise
            run.n_done = n
            for o in observers:
                o.stepped(n, total)
            if self.progress is not None:
                self.progress(n, total)
        return n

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
        _forget_folder(tmp)
        # fmpy's FMU2Slave leaves reference cycles per loaded library; collect them now rather
        # than at the collector's next full pass (1000 runs in one process: +14.5 % RSS
        # without, +8.3 % with; benchmarks/soak_fmus.py)
        gc.collect()
        return notes


def _forget_folder(folder: Path) -> None:
    """Drop what the process imported from a removed folder.

    An FMU may put its resources on ``sys.path`` and import packages from there (pythonfmu's do),
    which would otherwise stay the process's copy of that package, pointing into a folder that no
    longer exists.
    """
    inside = str(folder)
    sys.path[:] = [p for p in sys.path if not str(p).startswith(inside)]
    for key in [k for k in sys.path_importer_cache if str(k).startswith(inside)]:
        del sys.path_importer_cache[key]
    for name, module in list(sys.modules.items()):
        if str(getattr(module, "__file__", None) or "").startswith(inside):
            del sys.modules[name]


@dataclass
class _Run:
    """How far one run got, filled as it goes.

    Its simulators, its phase, the base steps done (``n_done``, kept up to date while stepping;
    ``steps_done`` when the loop returned), the loop's wall and CPU time, its status and error.
    """

    sims: dict[str, Simulator] = field(default_factory=dict)
    phase: str = "instantiation"
    n_done: int = 0
    steps_done: int = 0
    loop_time: float = 0.0
    loop_cpu: float = 0.0
    status: str = "ok"
    error: SimulationError | None = None

    def fail(self, error: SimulationError) -> None:
        self.status, self.error = "failed", error
