"""The co-simulation algorithm: data layout, the multi-rate plan, base steps, propagation.

Numpy only: it knows the scenario's structure and drives :class:`Simulator` objects (an FMU
instance through FMI, :class:`orchestration.fmu_instance.FmuInstance`, or a block in-process),
and nothing of the results files, signals, error messages or the project; the master
(:mod:`orchestration.master`) owns the lifecycle around it, and recorders are observers called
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
"""
from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from .ordering import gauss_seidel_order
from .scenario import Scenario

#: Largest number of base steps in the multi-rate cycle that is precomputed.
MAX_PLAN = 10000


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

    def terminate(self) -> None: ...

    def free(self) -> None: ...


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
        self.entries: dict[str, Entry] = {}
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

    def plan(self) -> list[list[Entry]] | None:
        """The instances due at each base step of the multi-rate cycle (lcm of the ratios), in
        stepping order; None when the cycle is longer than :data:`MAX_PLAN` steps."""
        ratios = [e.ratio for e in self.entries.values()]
        cycle = math.lcm(*ratios)
        if cycle > MAX_PLAN:
            return None
        ordered = [self.entries[n] for n in self.order]
        return [[e for e in ordered if p % e.ratio == 0] for p in range(cycle)]

    def advance(self, n0: int, n1: int, plan: list[list[Entry]] | None, stop: list[int],
                record: Callable[[float], None] | None) -> int:
        """Base steps n0 .. n1-1 (the hot loop); returns the step reached (n1, or the step at
        which ``stop[0]`` was seen set). ``record(t)`` is called at every recording instant.

        An exception raised on the way gets the step it was raised at as ``.n`` (also
        :attr:`n_done`)."""
        Y, t0, h, total = self.Y, self.t0, self.h, self.n_total
        tables = self.tables
        gauss_seidel = self.gauss_seidel
        take, dot, isfinite = np.take, np.dot, math.isfinite
        rec_every = self.sc.recording.ratio if record is not None else 0
        on_record = record if record is not None else _skip
        ordered = [self.entries[name] for name in self.order]
        cycle = len(plan) if plan is not None else 0
        n = n0
        try:
            for n in range(n0, n1):
                if stop[0]:
                    return n
                t = t0 + n * h
                for slot, value in tables:
                    Y[slot] = value(t)
                due = plan[n % cycle] if plan is not None else [e for e in ordered
                                                                 if n % e.ratio == 0]
                if gauss_seidel:
                    for e in due:
                        u = e.sim
                        if e.take is not None:
                            take(Y, e.take, out=e.in_buf, mode="clip")
                            u.set_inputs()
                        u.do_step(t, e.step if n + e.ratio <= total else (total - n) * h)
                        u.get_outputs()
                        if not isfinite(dot(e.out, e.zeros)):
                            raise NonFinite(e, n)
                else:
                    for e in due:
                        if e.take is not None:
                            take(Y, e.take, out=e.in_buf, mode="clip")
                            e.sim.set_inputs()
                    for e in due:
                        e.sim.do_step(t, e.step if n + e.ratio <= total else (total - n) * h)
                    for e in due:
                        e.sim.get_outputs()
                        if not isfinite(dot(e.out, e.zeros)):
                            raise NonFinite(e, n)
                if rec_every and (n + 1) % rec_every == 0:
                    on_record(t0 + (n + 1) * h)
        except Exception as exc:    # InstanceError, NonFinite, a recorder's OutputError
            exc.n = n   # type: ignore[attr-defined]
            self.n_done = n
            raise
        return n1


def _skip(t: float) -> None:
    """No recorder: never called (the recording ratio is then 0)."""
