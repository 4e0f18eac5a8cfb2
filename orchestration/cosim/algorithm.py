"""The co-simulation algorithm: data layout, the multi-rate plan, base steps, propagation.

Python and numpy, plus the native stepping loop in C (:mod:`orchestration.cosim.native_steps`,
below): it knows the scenario's structure and drives :class:`Simulator` objects (an FMU instance
through FMI, :class:`orchestration.cosim.fmu_instance.FmuInstance`, or a block in-process), and
nothing of the results files, signals, error messages or the project; the master
(:mod:`orchestration.cosim.master`) owns the lifecycle around it, and recorders are observers called
at every recording instant.

Data layout (set up once): every output read by a connection or the recorder has one slot of a
float64 array ``Y`` (each instance's slots contiguous, so its ``fmi2GetReal`` writes directly into
them); time-table values and constants have slots after them. Every instance's driven inputs are
one contiguous block of a second array ``U``, gathered from ``Y`` by a precomputed index array
(``numpy.take(..., out=...)``) and set with one ``fmi2SetReal``; the recorder reads outputs from
``Y`` and inputs, as the instances hold them, from ``U``. Nothing is looked up by name and nothing
is allocated per step.

Time is ``t_n = start + n * base_step`` from the integer step count ``n``, never accumulated. An
instance with communication step ``k * base_step`` is stepped at every ``n`` with ``n % k == 0``
(its last step shortened to end at the stop time); Jacobi sets every due instance's inputs from
the outputs at ``t_n`` before stepping any, Gauss-Seidel steps them one after the other in order.

The hot loop (:meth:`Algorithm.advance`) works on a :class:`Plan` made once before the first
step: for each base step of the multi-rate cycle, the due instances as tuples of bound callables
(the gather of their inputs, the simulator's :meth:`Simulator.hot_calls`, the NaN check of their
outputs) and their step, so that a base step is a few calls per instance with nothing looked up,
converted or allocated. With ``timed=True`` it also adds the nanoseconds spent in each
instance's calls to :attr:`Entry.acc` (:func:`statistics` turns them into the run statistics).

When every hot call is a bound C function (FMUs), the base steps before the shortened tail go
through the native stepping loop instead (``orchestration/cosim/native/steps.c``; its ctypes side,
compiled on first use, is :mod:`orchestration.cosim.native_steps`): the same calls with the same
doubles in the same order, made from C in chunks of :data:`NATIVE_CHUNK` base steps, so that
the ~15 ctypes calls per base step become one per chunk. This module keeps the decision
(:meth:`Algorithm._native_plan`), the chunks (:meth:`Algorithm._native_steps`), the recording,
the tail, the per-step time tables, timed stepping and the errors, raised as the Python loop
raises them (docs/performance.md, "The native stepping loop"). ``BIPLANE_NO_NATIVE_STEPS=1`` or
:attr:`Algorithm.native` False turns it off.

Speed (issue 11), recording: when the master gives ``record_rows`` (:meth:`Algorithm.advance`),
the C loop copies the recorded row after each recording step (the time ``t0 + (n + 1) * h``
computed as Python computes it, then each column from the slot of Y or U that :meth:`row`
reads, at the same moment) into a buffer, and the rows of a chunk are recorded after it (those
before a failure or a stop before it is raised or returned): a chunk no longer ends every
recording instant (10 base steps by default) to call back into Python for one row. The rows
are the doubles :meth:`row` would have given; the writer writes them from C as ``repr`` does
(:meth:`row_formatter`, :class:`orchestration.cosim.results_writer.ResultsWriter`).
"""
from __future__ import annotations

import bisect
import ctypes
import functools
import math
import os
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from . import native_steps
from .ordering import gauss_seidel_order
from .scenario import Scenario

#: Largest number of base steps in the multi-rate cycle that is precomputed.
MAX_PLAN = 10000
#: Most base steps per call of the native stepping loop (it records the rows of its chunk
#: itself): the Python side looks at the stop flag between calls at least this often.
NATIVE_CHUNK = 100


class Simulator(Protocol):
    """A running instance as the algorithm and the master drive it (an FMU through FMI, or a
    block in-process): the FMI 2.0 co-simulation life cycle over bound buffers."""

    name: str
    log: Any

    def instantiate(self, start: float, stop: float) -> None: ...

    def set_values(self, values: dict[str, Any]) -> None: ...

    def enter_initialization(self) -> None: ...

    def exit_initialization(self) -> None: ...

    def bind(self, in_vrs: list[int], in_buf: np.ndarray, out_vrs: list[int],
             out_buf: np.ndarray) -> None: ...

    def set_inputs(self) -> None: ...

    def do_step(self, t: float, h: float) -> None: ...

    def get_outputs(self) -> None: ...

    def hot_calls(self, clock: ctypes.c_double) -> tuple[
            Callable[[], int] | None, Callable[[float], Callable[[], int]],
            Callable[[], int] | None]:
        """``(set_inputs, step_over, get_outputs)`` of the stepping loop, after :meth:`bind`
        and initialisation: ``set_inputs()`` (None: no inputs bound) and ``get_outputs()``
        (None: no outputs bound) make the call and return its FMI status; ``step_over(h)``
        gives ``do_step()``, a step from ``clock.value`` (the time, set by the loop before
        each base step) over ``h`` s returning the status."""
        ...

    def call_failed(self, function: str, status: int, t: float | None = None,
                    h: float | None = None) -> None:
        """Raise the error of a hot call that returned ``status`` > 1 (Discard or worse)."""
        ...

    def terminate(self) -> None: ...

    def free(self) -> None: ...


class StopFlag(Protocol):
    """The master's stop flag: ``flag[0]`` is nonzero once the run is to stop (a list, or a
    ctypes array of one C int, which the native loop also reads before every base step)."""

    def __getitem__(self, index: int, /) -> int: ...


class NonFinite(Exception):
    """An instance's output read as NaN or infinite (``index``: the base step, -1 during
    initialisation)."""

    def __init__(self, entry: Entry, index: int):
        super().__init__(entry.name)
        self.entry = entry
        self.index = index


@dataclass
class Entry:
    """One instance in the stepping loop."""

    sim: Simulator
    name: str
    ratio: int
    step: float
    take: np.ndarray | None        # slots of Y feeding the inputs (None: no inputs set)
    in_buf: np.ndarray
    out: np.ndarray                # view of Y the outputs are read into
    zeros: np.ndarray
    out_names: list[str]
    #: with timed stepping: nanoseconds in set_inputs, do_step and get_outputs, and the number
    #: of steps, summed over the stepping loop
    acc: list[int] = field(default_factory=lambda: [0, 0, 0, 0])
    #: ``step_over(h)`` of its :meth:`Simulator.hot_calls` (set by :meth:`Algorithm.plan`)
    step_over: Any = None


#: One due instance in the hot loop: (gather its inputs into its input buffer, set_inputs,
#: do_step over its step, get_outputs, its outputs' dot product (NaN if one is not finite),
#: zeros, its step in s, the entry); the callables None when it has no inputs / no outputs.
Call = tuple[Any, Any, Any, Any, Any, np.ndarray, float, Entry]


class _Due(Sequence[list["Call"]]):
    """The due instances of base step ``n`` computed at each step (``due[n]``): for a cycle
    longer than :data:`MAX_PLAN` and for the last steps, where a step is shortened to end at
    the stop time."""

    def __init__(self, calls: list[Call], total: int, h: float):
        self.calls, self.total, self.h = calls, total, h

    def __len__(self) -> int:
        return self.total

    def __getitem__(self, n: int) -> list[Call]:  # type: ignore[override]  # no slices
        total = self.total
        return [c if n + c[7].ratio <= total else _shortened(c, (total - n) * self.h)
                for c in self.calls if n % c[7].ratio == 0]


def _shortened(c: Call, h: float) -> Call:
    """``c`` stepping over ``h`` s instead of its step."""
    take, set_in, _, get, check, zeros, _, e = c
    return (take, set_in, e.step_over(h), get, check, zeros, h, e)


@dataclass
class Plan:
    """What :meth:`Algorithm.advance` steps: ``cycle[n % period]`` are the instances due at base
    step ``n`` < ``safe`` in stepping order (a list per step of the cycle, or :class:`_Due`);
    from ``safe`` on (the last steps, where some step ends at the stop time) ``tail[n]``."""

    cycle: Sequence[list[Call]]
    period: int
    safe: int
    tail: _Due
    #: the time tables evaluated at every base step: (slot of Y, value at t)
    tables: list[tuple[int, Callable[[float], float]]] = field(default_factory=list)
    #: the held tables' changes: (base step, slot of Y, value from then on), by step
    changes: list[tuple[int, int, float]] = field(default_factory=list)
    #: the native stepping loop over ``cycle`` (None: the Python loop steps)
    native: native_steps.NativeSteps | None = None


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
        self.gauss_seidel = sim.algorithm == "gauss-seidel"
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
        self._layout()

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

    def _layout(self) -> None:
        """Slots of Y, input gathers, recording indices: everything the loop needs."""
        sc = self.sc
        reads: dict[str, list[str]] = {n: [] for n in sc.instances}

        def need(inst: str, var: str) -> None:
            if var not in reads[inst]:
                reads[inst].append(var)

        for c in sc.connections:
            for s in c.src_vars:
                need(c.src, s)
        for iname, var in sc.recording.signals:
            if sc.instances[iname].interface.variables[var].causality == "output":
                need(iname, var)
        # keep each instance's outputs in model order (one contiguous block of Y each)
        for n, inst in sc.instances.items():
            pos = {name: i for i, name in enumerate(inst.interface.variables)}
            reads[n].sort(key=pos.__getitem__)
        slot: dict[tuple[str, str], int] = {}
        blocks: dict[str, tuple[int, int]] = {}
        off = 0
        for n in sc.instances:
            blocks[n] = (off, off + len(reads[n]))
            for var in reads[n]:
                slot[(n, var)] = off
                off += 1
        #: the slots of Y before this are the instances' outputs
        self._n_outputs = off
        source_slot: dict[tuple[str, str], int] = {}
        for (dst, dvar), src in sc.sources().items():
            source_slot[(dst, dvar)] = slot[src]
        #: (slot of Y, value at t) of every time table
        self.tables: list[tuple[int, Callable[[float], float]]] = []
        for tt in sc.timetables:
            source_slot[(tt.target, tt.variable)] = off
            self.tables.append((off, tt.value))
            off += 1
        # every instance's driven inputs: one contiguous block of U (its input buffer)
        u_off = 0
        self._in_blocks: dict[str, tuple[int, int, list[Any]]] = {}
        u_slot: dict[tuple[str, str], int] = {}
        for n, inst in sc.instances.items():
            inputs = [v for v in inst.interface.of_causality("input")
                      if (n, v.name) in source_slot]
            self._in_blocks[n] = (u_off, u_off + len(inputs), inputs)
            for v in inputs:
                u_slot[(n, v.name)] = u_off
                u_off += 1
        off = self._layout_recording(slot, u_slot, off)
        self.Y = np.zeros(off)
        self.U = np.zeros(u_off)
        self._reads, self._blocks, self._source_slot = reads, blocks, source_slot

    def _layout_recording(self, slot: dict[tuple[str, str], int],
                          u_slot: dict[tuple[str, str], int], off: int) -> int:
        """Where each recorded column comes from: an output's slot of Y, a driven input's slot
        of U, or (an input with no source) a constant slot of Y from ``off`` on; returns the size
        of Y."""
        sc = self.sc
        self.constants: list[tuple[int, float]] = []
        rec_y, rec_u, pos_y, pos_u = [], [], [], []
        for col, (iname, var) in enumerate(sc.recording.signals):
            v = sc.instances[iname].interface.variables[var]
            if v.causality == "output":
                rec_y.append(slot[(iname, var)])
                pos_y.append(col)
            elif (iname, var) in u_slot:     # the value the instance holds
                rec_u.append(u_slot[(iname, var)])
                pos_u.append(col)
            else:   # an input with no source: its bound or start value
                value = sc.instances[iname].parameters.get(var, v.start)
                self.constants.append((off, float(value) if value is not None else 0.0))
                rec_y.append(off)
                pos_y.append(col)
                off += 1
        n_rec = len(sc.recording.signals)
        self.rec_row = np.zeros(n_rec)
        self._rec = (np.array(rec_y, dtype=np.intp), np.array(pos_y, dtype=np.intp),
                     np.zeros(len(rec_y)), np.array(rec_u, dtype=np.intp),
                     np.array(pos_u, dtype=np.intp), np.zeros(len(rec_u)))
        self._rec_simple = not rec_u and pos_y == list(range(n_rec))
        return off

    def row(self) -> np.ndarray:
        """The recorded columns now (outputs from Y, held inputs from U), in recording order:
        one array, overwritten by the next call."""
        ry, py, by, ru, pu, bu = self._rec
        if self._rec_simple:
            np.take(self.Y, ry, out=self.rec_row)
        else:
            np.take(self.Y, ry, out=by)
            np.take(self.U, ru, out=bu)
            self.rec_row[py] = by
            self.rec_row[pu] = bu
        return self.rec_row

    def row_formatter(self) -> tuple[Any, Any] | None:
        """The native library's writers of the results file's lines
        (:func:`~orchestration.cosim.native_steps.row_formatter`: each number as ``repr`` writes it,
        from C), or None (``repr`` then writes them) when the native code is switched off
        (:attr:`native` False, :data:`~orchestration.cosim.native_steps.NO_NATIVE_ENV`) or cannot
        be built here."""
        if self.native is False or \
                os.environ.get(native_steps.NO_NATIVE_ENV, "") not in ("", "0"):
            return None
        return native_steps.row_formatter()

    def bind(self, simulators: Mapping[str, Simulator]) -> None:
        """Bind every instance's simulator to its slots of Y and U (:attr:`entries`)."""
        out = {}
        for name, inst in self.sc.instances.items():
            iface = inst.interface
            ua, ub, inputs = self._in_blocks[name]
            take = np.array([self._source_slot[(name, v.name)] for v in inputs], dtype=np.intp)
            in_buf = self.U[ua:ub]
            a, b = self._blocks[name]
            view = self.Y[a:b]
            simulators[name].bind([v.vr for v in inputs], in_buf,
                             [iface.variables[n].vr for n in self._reads[name]], view)
            out[name] = Entry(simulators[name], name, inst.ratio, inst.step,
                               take if len(inputs) else None, in_buf, view, np.zeros(b - a),
                               list(self._reads[name]))
        self.entries = out

    def start(self) -> None:
        """Time-table values and constants at the start time, into their slots of Y."""
        for slot, value in self.tables:
            self.Y[slot] = value(self.t0)
        for slot, constant in self.constants:
            self.Y[slot] = constant

    def propagate(self, sweeps: int) -> bool:
        """Outputs to connected inputs in Gauss-Seidel order, until nothing changes (at most
        ``sweeps`` sweeps); False if it did not reach a fixed point."""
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
        """The stepping plan (after :meth:`bind` and the instances' initialisation: it binds
        their :meth:`Simulator.hot_calls`): the instances due at each base step of the
        multi-rate cycle (lcm of the ratios) in stepping order, precomputed when the cycle is at
        most :data:`MAX_PLAN` steps."""
        calls: list[Call] = []
        Y = self.Y
        self.recording_ns = 0
        for name in self.order:
            e = self.entries[name]
            e.acc[:] = [0, 0, 0, 0]
            set_in, e.step_over, get = e.sim.hot_calls(self.clock)
            do = e.step_over(e.step)
            take = (functools.partial(Y.take, e.take, None, e.in_buf, "clip")
                    if e.take is not None else None)
            if take is None:
                set_in = None
            calls.append((take, set_in, do, get, e.out.dot, e.zeros, e.step, e))
        ratios = [e.ratio for e in self.entries.values()]
        cycle = math.lcm(*ratios)
        total = self.n_total
        tail = _Due(calls, total, self.h)
        safe = max(0, total - max(ratios) + 1)     # from here on some step may be shortened
        tables, changes = self._table_changes()
        if cycle > MAX_PLAN:
            plan = Plan(tail, total + 1, safe, tail, tables, changes)
        else:
            plan = Plan([[c for c in calls if p % c[7].ratio == 0] for p in range(cycle)], cycle,
                        safe, tail, tables, changes)
        plan.native = self._native_plan(calls, changes)
        return plan

    def _native_plan(self, calls: list[Call], changes: list[tuple[int, int, float]]
                     ) -> native_steps.NativeSteps | None:
        """The native stepping loop over ``calls`` when every hot call is a bound C function
        (:func:`~orchestration.cosim.native_steps.c_call`: an FMU's; not an in-process block's, nor
        an instrumented one), it is not switched off (:attr:`native` False, or
        :data:`~orchestration.cosim.native_steps.NO_NATIVE_ENV`) and its library is there; else None
        (the Python loop). It holds the GIL only if every simulator says it may
        (``gil_safe``)."""
        self.stepping = "python"
        if self.native is False or \
                os.environ.get(native_steps.NO_NATIVE_ENV, "") not in ("", "0"):
            return None
        entries = [e for e in (native_steps.bp_entry(c, self.clock) for c in calls)
                   if e is not None]
        if not calls or len(entries) < len(calls):
            return None
        run = native_steps.library()
        if run is None:
            return None
        held = all(getattr(c[7].sim, "gil_safe", False) for c in calls)
        steps = native_steps.NativeSteps(
            run[0] if held else run[1], calls, entries, changes, jacobi=not self.gauss_seidel,
            t0=self.t0, h=self.h, Y=self.Y, n_outputs=self._n_outputs)
        self.stepping = "native, GIL held" if held else "native, GIL released"
        return steps

    def _table_changes(self) -> tuple[list[tuple[int, Callable[[float], float]]],
                                      list[tuple[int, int, float]]]:
        """The time tables to evaluate at every base step (linear ones), and the base steps
        at which a held table's value changes, found by evaluating it at the steps around each
        of its times: a held value is constant between them. A table whose change is not
        found within a few steps of its time is evaluated at every step."""
        per_step: list[tuple[int, Callable[[float], float]]] = []
        changes: list[tuple[int, int, float]] = []
        t0, h, total = self.t0, self.h, self.n_total
        for (slot, value), tt in zip(self.tables, self.sc.timetables):
            if tt.interpolation != "hold":
                per_step.append((slot, value))
                continue
            found = [(0, slot, value(t0))]
            for when in tt.times[1:]:
                guess = round((when - t0) / h)
                lo, hi = max(1, guess - 3), min(total - 1, guess + 3)   # steps, inclusive
                if lo > hi:
                    continue                              # after the last step
                v = [value(t0 + n * h) for n in range(lo - 1, hi + 1)]   # v[i]: step lo-1+i
                if (lo >= 2 and value(t0 + (lo - 2) * h) != v[0]) or \
                        (hi + 1 < total and value(t0 + (hi + 1) * h) != v[-1]):
                    break       # a change outside the window: evaluate at every step
                found += [(lo - 1 + i, slot, v[i]) for i in range(1, len(v)) if v[i] != v[i - 1]]
            else:
                changes += found
                continue
            per_step.append((slot, value))
        changes.sort(key=lambda c: c[0])
        return per_step, changes

    def advance(self, n0: int, n1: int, plan: Plan, stop: StopFlag,
                record: Callable[[float], None] | None, timed: bool = False,
                record_rows: Callable[[np.ndarray], None] | None = None) -> int:
        """Base steps n0 .. n1-1 (the hot loop); returns the step reached (n1, or the step at
        which ``stop[0]`` was seen set). ``record(t)`` is called at every recording instant;
        ``timed``: add the time spent in each instance's calls to its :attr:`Entry.acc` and in
        ``record`` to :attr:`recording_ns`. ``record_rows(rows)``, if given, is what ``record``
        does for several instants at once (``rows[i]``: the time, then :meth:`row` at that
        time; a view of the native loop's buffer, valid during the call): the native loop then
        records its chunk's rows itself and calls it after the chunk (a failure inside a chunk:
        after the rows before it).

        An exception raised on the way gets the step it was raised at as ``.n`` (also
        :attr:`n_done`)."""
        body: Callable[[list[Call], float, int], None]
        if self.gauss_seidel:
            body = _gauss_seidel_timed if timed else _gauss_seidel
        else:   # one check of every output after the due instances' gets
            outputs = self.Y[:self._n_outputs]
            body = functools.partial(_jacobi_timed if timed else _jacobi,
                                     check_all=functools.partial(outputs.dot,
                                                                 np.zeros(len(outputs))))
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
        """The run statistics of the stepping loop after ``steps`` base steps in ``loop_time``
        s (see :func:`orchestration.cosim.run_statistics.format_statistics`): per instance its
        steps and calls (with ``timed``: the time in each kind of call, their sum and its share
        of the loop), and the master's own time (the loop minus the instances' calls, the
        recorders included) and share. Without ``timed`` only the counts and the loop time."""
        instances: dict[str, Any] = {}
        spent = 0
        for name in self.order:
            e = self.entries[name]
            n = e.acc[3] if timed else -(-steps // e.ratio)
            has_in, has_out = e.take is not None, len(e.out) > 0
            row: dict[str, Any] = {"ratio": e.ratio, "steps": n, "calls": {
                "set_inputs": n if has_in else 0, "do_step": n,
                "get_outputs": n if has_out else 0}}
            if timed:
                set_ns, do_ns, get_ns = e.acc[:3]
                total = set_ns + do_ns + get_ns
                spent += total
                row["time_s"] = {"set_inputs": set_ns * 1e-9, "do_step": do_ns * 1e-9,
                                 "get_outputs": get_ns * 1e-9, "total": total * 1e-9}
                row["share"] = total * 1e-9 / loop_time if loop_time > 0 else None
            instances[name] = row
        out: dict[str, Any] = {"timed_calls": timed, "steps": steps, "loop_time_s": loop_time,
                               "stepping": "python" if timed else self.stepping,
                               "instances": instances}
        if timed:
            own = loop_time - spent * 1e-9
            out["master"] = {"time_s": own, "share": own / loop_time if loop_time > 0 else None,
                             "recording_time_s": self.recording_ns * 1e-9}
        return out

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
        """Base steps n0 .. n1-1, each ``body(due_at[n % period], t_n, n)`` after the time
        tables' values at t_n."""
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
        """:meth:`_steps` over ``plan.cycle`` (n1 <= ``plan.safe``) by the native loop, in
        chunks of at most :data:`NATIVE_CHUNK` steps (one step each when a time table is
        evaluated at every step: its value, a Python callable, is written into Y before the
        step). With ``record_rows`` the C loop copies the recorded rows of a chunk
        (:meth:`_native_recording`) and they are recorded after it (the rows before a failure
        too, before it is raised); else the chunks also end at every recording instant, each
        recorded by ``record``."""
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
        """What :meth:`NativeSteps.record` needs to record every ``every`` steps (0: not):
        the addresses of the recorded columns' slots (in Y or U, as :meth:`row` reads them)
        and room for the rows of a chunk of :data:`NATIVE_CHUNK` steps."""
        if not every:
            return 0, [], 0
        ry, py, _, ru, pu, _ = self._rec
        sources = [0] * len(self.rec_row)
        y, u = self.Y.ctypes.data, self.U.ctypes.data
        for slot, col in zip(ry.tolist(), py.tolist()):
            sources[col] = y + 8 * slot
        for slot, col in zip(ru.tolist(), pu.tolist()):
            sources[col] = u + 8 * slot
        return every, sources, NATIVE_CHUNK // every + 1

    def _raise_native_failure(self, plan: Plan, native: native_steps.NativeSteps) -> None:
        """Raise what the Python loop raises at the failure the C loop reported
        (``native.failure``: the same :meth:`Simulator.call_failed` or :class:`NonFinite`,
        checked in the same order); only Jacobi's check of all outputs may find nothing to
        raise (then it returns)."""
        f = native.failure
        n, status = f.n, f.status
        if f.kind == native_steps.NON_FINITE and f.entry < 0:   # Jacobi: the all-outputs check
            _raise_non_finite(plan.cycle[n % plan.period], None, n)
            return
        c = native.calls[f.entry]
        e = c[7]
        if f.kind == native_steps.NON_FINITE:                # Gauss-Seidel: its own outputs
            raise NonFinite(e, n)
        if f.call == 1:
            e.sim.call_failed("fmi2DoStep", status, self.t0 + n * self.h, c[6])
        else:
            if f.call == 2 and not self.gauss_seidel:
                _raise_non_finite(plan.cycle[n % plan.period], e, n)
            e.sim.call_failed(native_steps.FUNCTIONS[f.call], status)
        raise AssertionError(f"{e.name}: call_failed returned")   # it always raises


# -- one base step: the due instances (Call tuples) at time t of base step n -------------------
def _gauss_seidel(due: list[Call], t: float, n: int, isfinite: Any = math.isfinite) -> None:
    """Each instance in turn: its inputs from the latest outputs, a step, its outputs."""
    for take, set_in, do, get, check, zeros, step, e in due:
        if set_in is not None:
            take()
            if (s := set_in()) > 1:
                e.sim.call_failed("fmi2SetReal", s)
        if (s := do()) > 1:
            e.sim.call_failed("fmi2DoStep", s, t, step)
        if get is not None:
            if (s := get()) > 1:
                e.sim.call_failed("fmi2GetReal", s)
            if not isfinite(check(zeros)):
                raise NonFinite(e, n)


def _jacobi(due: list[Call], t: float, n: int, check_all: Callable[[], Any],
            isfinite: Any = math.isfinite) -> None:
    """Every instance's inputs from the outputs at t, then every step, then every output.

    Nothing reads an output before the next base step, so one product over all outputs
    (``check_all()``: those not read now are as checked before) replaces a check per instance;
    a failure is still the first, in stepping order, of a non-finite output and a failed get."""
    for take, set_in, _, _, _, _, _, e in due:
        if set_in is not None:
            take()
            if (s := set_in()) > 1:
                e.sim.call_failed("fmi2SetReal", s)
    for _, _, do, _, _, _, step, e in due:
        if (s := do()) > 1:
            e.sim.call_failed("fmi2DoStep", s, t, step)
    for _, _, _, get, _, _, _, e in due:
        if get is not None and (s := get()) > 1:
            _raise_non_finite(due, e, n)
            e.sim.call_failed("fmi2GetReal", s)
    if not isfinite(check_all()):
        _raise_non_finite(due, None, n)


def _raise_non_finite(due: list[Call], before: Entry | None, n: int) -> None:
    """Raise :class:`NonFinite` for the first of ``due`` (up to ``before``) whose outputs are
    not all finite, if there is one."""
    for _, _, _, get, check, zeros, _, e in due:
        if e is before:
            return
        if get is not None and not math.isfinite(check(zeros)):
            raise NonFinite(e, n)


def _gauss_seidel_timed(due: list[Call], t: float, n: int, isfinite: Any = math.isfinite,
                        ns: Any = time.perf_counter_ns) -> None:
    """:func:`_gauss_seidel` with the clock read around each call (into :attr:`Entry.acc`)."""
    for take, set_in, do, get, check, zeros, step, e in due:
        acc = e.acc
        if set_in is not None:
            take()
            a = ns()
            s = set_in()
            b = ns()
            acc[0] += b - a
            if s > 1:
                e.sim.call_failed("fmi2SetReal", s)
        else:
            b = ns()
        s = do()
        c = ns()
        acc[1] += c - b
        acc[3] += 1
        if s > 1:
            e.sim.call_failed("fmi2DoStep", s, t, step)
        if get is not None:
            s = get()
            acc[2] += ns() - c
            if s > 1:
                e.sim.call_failed("fmi2GetReal", s)
            if not isfinite(check(zeros)):
                raise NonFinite(e, n)


def _jacobi_timed(due: list[Call], t: float, n: int, check_all: Callable[[], Any],
                  isfinite: Any = math.isfinite, ns: Any = time.perf_counter_ns) -> None:
    """:func:`_jacobi` with the clock read around each call (into :attr:`Entry.acc`)."""
    for take, set_in, _, _, _, _, _, e in due:
        if set_in is not None:
            take()
            a = ns()
            s = set_in()
            e.acc[0] += ns() - a
            if s > 1:
                e.sim.call_failed("fmi2SetReal", s)
    for _, _, do, _, _, _, step, e in due:
        a = ns()
        s = do()
        e.acc[1] += ns() - a
        e.acc[3] += 1
        if s > 1:
            e.sim.call_failed("fmi2DoStep", s, t, step)
    for _, _, _, get, _, _, _, e in due:
        if get is not None:
            a = ns()
            s = get()
            e.acc[2] += ns() - a
            if s > 1:
                _raise_non_finite(due, e, n)
                e.sim.call_failed("fmi2GetReal", s)
    if not isfinite(check_all()):
        _raise_non_finite(due, None, n)


def _skip(t: float) -> None:
    """No recorder: never called (the recording ratio is then 0)."""
