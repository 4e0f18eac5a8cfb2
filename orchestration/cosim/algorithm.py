"""The co-simulation algorithm: the stepping of a plan, base step by base step.

It knows the scenario's structure and drives :class:`~orchestration.cosim.simulator.Simulator`
objects (an FMU instance through FMI, :class:`orchestration.cosim.fmu_instance.FmuInstance`, or
a block in-process), and nothing of the results files, signals, error messages or the project;
the master (:mod:`orchestration.cosim.master`) owns the life cycle around it, and observers are
called at every recording instant. Its stages, each a module: the data layout
(:mod:`orchestration.cosim.layout`), the plan of the due instances at each base step
(:mod:`orchestration.cosim.plan`), and the strategy that steps them, Jacobi or Gauss-Seidel
(:mod:`orchestration.cosim.coupling`); this module keeps the order, the propagation at
initialisation, and the loop over base steps (:meth:`Algorithm.advance`).

Time is ``t_n = start + n * base_step`` from the integer step count ``n``, never accumulated. An
instance with communication step ``k * base_step`` is stepped at every ``n`` with ``n % k == 0``
(its last step shortened to end at the stop time); Jacobi sets every due instance's inputs from
the outputs at ``t_n`` before stepping any, Gauss-Seidel steps them one after the other in order.
With ``timed=True`` the loop also adds the nanoseconds spent in each instance's calls to
:attr:`Entry.acc <orchestration.cosim.layout.Entry.acc>` (the run statistics,
:func:`orchestration.cosim.run_statistics.loop_statistics`).

When every hot call is a bound C function (FMUs), the base steps before the shortened tail go
through the native stepping loop instead (``orchestration/cosim/native/steps.c``; its ctypes side,
compiled on first use, is :mod:`orchestration.cosim.native_steps`): the same calls with the same
doubles in the same order, made from C in chunks of :data:`NATIVE_CHUNK` base steps, so that
the ~15 ctypes calls per base step become one per chunk. This module keeps the decision
(:meth:`Algorithm._native_plan`), the chunks (:meth:`Algorithm._native_steps`), the recording,
the tail, the per-step time tables, timed stepping and the errors, raised as the Python loop
raises them (docs/performance.md, "The native stepping loop"). ``BIPLANE_NO_NATIVE_STEPS=1`` or
:attr:`Algorithm.native` False turns it off.

Recording: when the master gives ``record_rows`` (:meth:`Algorithm.advance`), the C loop copies
the recorded row after each recording step (the time ``t0 + (n + 1) * h`` computed as Python
computes it, then each column from the slot of Y or U that :meth:`Layout.row
<orchestration.cosim.layout.Layout.row>` reads, at the same moment) into a buffer, and the rows
of a chunk are recorded after it (those before a failure or a stop before it is raised or
returned): a chunk does not end every recording instant to call back into Python for one row.
The rows are the doubles ``row()`` would have given; the CSV writer writes them from C as
``repr`` does (:meth:`row_formatter`,
:class:`orchestration.cosim.results_writer.ResultsWriter`).
"""
from __future__ import annotations

import bisect
import ctypes
import math
import os
import time
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from . import native_steps
from .coupling import coupling
from .layout import Entry, Layout, NonFinite
from .ordering import gauss_seidel_order
from .plan import Call, Plan, make_plan
from .run_statistics import loop_statistics
from .scenario import Scenario
from .simulator import Simulator, StopFlag

#: Most base steps per call of the native stepping loop (it records the rows of its chunk
#: itself): the Python side looks at the stop flag between calls at least this often.
NATIVE_CHUNK = 100


class Algorithm:
    """The layout and stepping of one validated scenario.

    Parameters
    ----------
    scenario : Scenario
    """

    def __init__(self, scenario: Scenario):
        self.sc = scenario
        sim = scenario.simulation
        self.t0, self.h, self.n_total = sim.start, sim.base_step, sim.n_steps
        #: what the set-up noticed (an algebraic loop broken, ...)
        self.notes: list[str] = []
        #: base steps done when an exception stopped :meth:`advance`
        self.n_done = 0
        #: with timed stepping: nanoseconds spent in the recorders
        self.recording_ns = 0
        #: the time of the base step being done, s (what the instances' do_step reads)
        self.clock = ctypes.c_double(self.t0)
        self.entries: dict[str, Entry] = {}
        #: False: never step natively (None: unless
        #: :data:`~orchestration.cosim.native_steps.NO_NATIVE_ENV` says so)
        self.native: bool | None = None
        #: how :meth:`plan` steps: "python", "native, GIL held" or "native, GIL released"
        self.stepping = "python"
        self.order = self._order()
        #: where every value lives (:class:`~orchestration.cosim.layout.Layout`)
        self.layout = Layout(scenario)
        self.Y = self.layout.Y
        #: the recorded columns now, in recording order (an array overwritten by the next call)
        self.row: Callable[[], np.ndarray] = self.layout.row
        #: how the due instances of a base step exchange values (Jacobi or Gauss-Seidel)
        self.coupling = coupling(sim.algorithm, self.Y[:self.layout.n_outputs])

    def _order(self) -> list[str]:
        """The scenario's Gauss-Seidel order, or the one from the connection graph."""
        sc = self.sc
        if sc.simulation.order is not None:
            return list(sc.simulation.order)
        links = [(c.src, s, c.dst, d) for c in sc.connections
                 for s, d in zip(c.src_vars, c.dst_vars, strict=False)]
        order, notes = gauss_seidel_order(
            list(sc.instances), links,
            lambda inst, out: sc.instances[inst].interface.depends_on(out))
        self.notes += notes
        return order

    def row_formatter(self) -> tuple[Any, Any] | None:
        """The native library's writers of the results file's lines, or None.

        They are :func:`~orchestration.cosim.native_steps.row_formatter`: each number as ``repr``
        writes it, from C. None (``repr`` then writes them) when the native code is switched off
        (:attr:`native` False, :data:`~orchestration.cosim.native_steps.NO_NATIVE_ENV`) or cannot be
        built here.
        """
        if not self._native_allowed():
            return None
        return native_steps.row_formatter()

    def _native_allowed(self) -> bool:
        return self.native is not False and \
            os.environ.get(native_steps.NO_NATIVE_ENV, "") in ("", "0")

    def bind(self, simulators: Mapping[str, Simulator]) -> None:
        """Bind every instance's simulator to its slots of Y and U (:attr:`entries`)."""
        self.entries = self.layout.bind(simulators)

    def start(self) -> None:
        """Time-table values and constants at the start time, into their slots of Y."""
        self.layout.start(self.t0)

    def propagate(self, sweeps: int) -> bool:
        """Outputs to connected inputs in Gauss-Seidel order, until nothing changes.

        At most ``sweeps`` sweeps; False if it did not reach a fixed point.
        """
        Y = self.Y
        ordered = [self.entries[n] for n in self.order]
        for _ in range(sweeps):
            before = Y.copy()
            for e in ordered:
                if e.take is not None:
                    np.take(Y, e.take, out=e.in_buf, mode="clip")
                    e.sim.set_inputs()
                e.sim.get_outputs()
                if not math.isfinite(float(np.dot(e.out, e.zeros))):
                    raise NonFinite(e, -1)
            if np.array_equal(Y, before):
                return True
        return False

    def plan(self) -> Plan:
        """The stepping plan, with the native loop over it when it can step it.

        Made after :meth:`bind` and the instances' initialisation: it binds their
        :meth:`~orchestration.cosim.simulator.Simulator.hot_calls`
        (:func:`orchestration.cosim.plan.make_plan`).
        """
        self.recording_ns = 0
        plan = make_plan(self.sc, self.layout, [self.entries[n] for n in self.order],
                         self.clock)
        plan.native = self._native_plan(plan)
        return plan

    def _native_plan(self, plan: Plan) -> native_steps.NativeSteps | None:
        """The native stepping loop over the plan's calls, or None (the Python loop).

        It is made when every hot call is a bound C function
        (:func:`~orchestration.cosim.native_steps.c_call`: an FMU's; not an in-process block's, nor
        an instrumented one), it is not switched off (:attr:`native` False, or
        :data:`~orchestration.cosim.native_steps.NO_NATIVE_ENV`) and its library is there. It holds
        the GIL only if every simulator says it may (``gil_safe``).
        """
        self.stepping = "python"
        calls = plan.calls
        if not self._native_allowed():
            return None
        entries = [e for e in (native_steps.bp_entry(c, self.clock) for c in calls)
                   if e is not None]
        if not calls or len(entries) < len(calls):
            return None
        run = native_steps.library()
        if run is None:
            return None
        held = all(getattr(c.entry.sim, "gil_safe", False) for c in calls)
        steps = native_steps.NativeSteps(
            run[0] if held else run[1], calls, entries, plan.changes,
            jacobi=self.coupling.jacobi, t0=self.t0, h=self.h, Y=self.Y,
            n_outputs=self.layout.n_outputs)
        self.stepping = "native, GIL held" if held else "native, GIL released"
        return steps

    def advance(self, n0: int, n1: int, plan: Plan, stop: StopFlag,
                record: Callable[[float], None] | None, timed: bool = False,
                record_rows: Callable[[np.ndarray], None] | None = None) -> int:
        """Base steps n0 .. n1-1 (the hot loop); return the step reached.

        The step reached is n1, or the step at which ``stop[0]`` was seen set. ``record(t)`` is
        called at every recording instant; ``timed``: add the time spent in each instance's calls to
        its :attr:`Entry.acc` and in ``record`` to :attr:`recording_ns`. ``record_rows(rows)``, if
        given, is what ``record`` does for several instants at once (``rows[i]``: the time, then
        :meth:`row` at that time; a view of the native loop's buffer, valid during the call): the
        native loop then records its chunk's rows itself and calls it after the chunk (a failure
        inside a chunk: after the rows before it).

        An exception raised on the way gets the step it was raised at as ``.n`` (also
        :attr:`n_done`).
        """
        body = self.coupling.step_timed if timed else self.coupling.step
        if timed and record is not None:
            record = self._timed_record(record)
        try:
            mid = min(n1, max(n0, plan.safe))
            if n0 >= mid:
                n = n0
            elif plan.native is not None and not timed:
                n = self._native_steps(n0, mid, plan, plan.native, stop, record, record_rows)
            else:
                n = self._steps(n0, mid, plan, plan.cycle, plan.period, body, stop, record)
            if n == mid < n1:
                n = self._steps(mid, n1, plan, plan.tail, self.n_total + 1, body, stop, record)
        except Exception as exc:    # InstanceError, NonFinite, a recorder's OutputError
            self.n_done = getattr(exc, "n", n0)
            raise
        return n

    def statistics(self, steps: int, loop_time: float, timed: bool) -> dict[str, Any]:
        """The run statistics of the stepping loop after ``steps`` base steps in ``loop_time`` s.

        See :func:`orchestration.cosim.run_statistics.loop_statistics`.
        """
        return loop_statistics([self.entries[n] for n in self.order], steps, loop_time, timed,
                               self.stepping, self.recording_ns)

    def _timed_record(self, record: Callable[[float], None]) -> Callable[[float], None]:
        ns = time.perf_counter_ns

        def timed_record(t: float) -> None:
            a = ns()
            try:
                record(t)
            finally:
                self.recording_ns += ns() - a
        return timed_record

    def _steps(self, n0: int, n1: int, plan: Plan, due_at: Sequence[list[Call]], period: int,
               body: Callable[[list[Call], float, int], None], stop: StopFlag,
               record: Callable[[float], None] | None) -> int:
        """Base steps n0 .. n1-1, each ``body(due_at[n % period], t_n, n)``.

        Each step runs after the time tables' values at t_n are set.
        """
        Y, t0, h = self.Y, self.t0, self.h
        tables, changes = plan.tables, plan.changes
        k = bisect.bisect_left(changes, n0, key=lambda c: c[0])
        next_change = changes[k][0] if k < len(changes) else -1
        rec_every = self.sc.recording.ratio if record is not None else 0
        on_record = record if record is not None else _skip
        clock = self.clock
        n = n0
        try:
            for n in range(n0, n1):
                if stop[0]:
                    return n
                t = t0 + n * h
                clock.value = t
                for slot, value in tables:
                    Y[slot] = value(t)
                if n == next_change:
                    while k < len(changes) and changes[k][0] == n:
                        Y[changes[k][1]] = changes[k][2]
                        k += 1
                    next_change = changes[k][0] if k < len(changes) else -1
                body(due_at[n % period], t, n)
                if rec_every and (n + 1) % rec_every == 0:
                    on_record(t0 + (n + 1) * h)
        except Exception as exc:
            exc.n = n   # type: ignore[attr-defined]
            raise
        return n1

    def _native_steps(self, n0: int, n1: int, plan: Plan, native: native_steps.NativeSteps,
                      stop: StopFlag, record: Callable[[float], None] | None,
                      record_rows: Callable[[np.ndarray], None] | None = None) -> int:
        """:meth:`_steps` over ``plan.cycle`` (n1 <= ``plan.safe``) by the native loop.

        In chunks of at most :data:`NATIVE_CHUNK` steps (one step each when a time table is
        evaluated at every step: its value, a Python callable, is written into Y before the step).
        With ``record_rows`` the C loop copies the recorded rows of a chunk
        (:meth:`_native_recording`) and they are recorded after it (the rows before a failure too,
        before it is raised); else the chunks also end at every recording instant, each recorded by
        ``record``.
        """
        Y, t0, h, tables = self.Y, self.t0, self.h, plan.tables
        rec_every = self.sc.recording.ratio if record is not None else 0
        native.watch(stop)
        batch = rec_every and record_rows is not None
        native.record(*self._native_recording(rec_every if batch else 0))
        run, failure, rows, cplan = native.run, native.failure, native.rows, native.plan
        n = at = n0
        try:
            while n < n1:
                at = n
                if stop[0]:
                    return n
                end = min(n1, n + NATIVE_CHUNK)
                if tables:
                    end, t = n + 1, t0 + n * h
                    for slot, value in tables:
                        Y[slot] = value(t)
                elif rec_every and not batch:
                    end = min(end, (n // rec_every + 1) * rec_every)
                m = run(n, end)
                if batch and cplan.rows_done:
                    # as in _steps: the step before the (first) record
                    at = (n // rec_every + 1) * rec_every - 1
                    record_rows(rows[:cplan.rows_done])   # type: ignore[misc]  # batch
                if m < end:
                    at = m
                    kind = failure.kind
                    if kind == native_steps.STOPPED:
                        return m
                    if kind != native_steps.FULL:
                        # raises, or, if it finds nothing to report (Jacobi's all-outputs
                        # check), step m was done
                        self._raise_native_failure(plan, native)
                        m += 1
                    n = at = m
                    if rec_every and m % rec_every == 0:
                        at = m - 1
                        record(t0 + m * h)        # type: ignore[misc]  # rec_every: not None
                    continue
                n = at = m
                if rec_every and not batch and m % rec_every == 0:
                    at = m - 1                    # as in _steps: the step before the record
                    record(t0 + m * h)            # type: ignore[misc]  # rec_every: not None
        except Exception as exc:
            exc.n = at   # type: ignore[attr-defined]
            raise
        return n1

    def _native_recording(self, every: int) -> tuple[int, list[int], int]:
        """What :meth:`NativeSteps.record` needs to record every ``every`` steps (0: not).

        The addresses of the recorded columns' slots (in Y or U, as :meth:`row` reads them) and room
        for the rows of a chunk of :data:`NATIVE_CHUNK` steps.
        """
        if not every:
            return 0, [], 0
        return every, self.layout.row_sources(), NATIVE_CHUNK // every + 1

    def _raise_native_failure(self, plan: Plan, native: native_steps.NativeSteps) -> None:
        """Raise what the Python loop raises at the failure the C loop reported.

        The failure is ``native.failure``, raised by the strategy's
        :meth:`~orchestration.cosim.coupling.Coupling.raise_native`; only Jacobi's check of all
        outputs may find nothing to raise (then it returns).
        """
        f = native.failure
        n = f.n
        call = native.calls[f.entry] if f.entry >= 0 else None
        function = native_steps.FUNCTIONS[f.call] if 0 <= f.call < 3 else ""
        self.coupling.raise_native(f.kind, function, f.status, call,
                                   plan.cycle[n % plan.period], n, self.t0 + n * self.h)
        if call is not None:        # call_failed and NonFinite always raise
            raise AssertionError(f"{call.entry.name}: call_failed returned")


def _skip(t: float) -> None:
    """No recorder: never called (the recording ratio is then 0)."""
