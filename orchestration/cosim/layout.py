"""The data layout of a run: where every value the master moves lives, set up once.

Every output read by a connection or the recorder has one slot of a float64 array ``Y`` (each
instance's slots contiguous, so its ``fmi2GetReal`` writes directly into them); time-table
values and constants have slots after them. Every instance's driven inputs are one contiguous
block of a second array ``U``, gathered from ``Y`` by a precomputed index array
(``numpy.take(..., out=...)``) and set with one ``fmi2SetReal``; the recorder reads outputs from
``Y`` and inputs, as the instances hold them, from ``U``. Nothing is looked up by name and
nothing is allocated per step. :meth:`Layout.bind` gives each instance's :class:`Entry`: its
simulator bound to its slots.
"""
from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .scenario import Scenario
from .simulator import Simulator


@dataclass
class Entry:
    """One instance in the stepping loop: its simulator bound to its slots of Y and U."""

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
    #: ``step_over(h)`` of its :meth:`Simulator.hot_calls` (set when the plan is made)
    step_over: Any = None


class NonFinite(Exception):
    """An instance's output read as NaN or infinite.

    ``index`` is the base step, -1 during initialisation.
    """

    def __init__(self, entry: Entry, index: int):
        super().__init__(entry.name)
        self.entry = entry
        self.index = index


class Layout:
    """Everything the loop needs of one validated scenario.

    Slots of Y, input gathers, recording indices.

    Parameters
    ----------
    scenario : Scenario

    Attributes
    ----------
    Y, U : ndarray
        The outputs (then the time tables' and the constants' slots) and the driven inputs.
    n_outputs : int
        The slots of Y before this are the instances' outputs.
    tables : list of (int, callable)
        (slot of Y, value at t) of every time table.
    constants : list of (int, float)
        (slot of Y, value) of every recorded input with no source.
    """

    def __init__(self, scenario: Scenario):
        self.sc = scenario
        reads: dict[str, list[str]] = {n: [] for n in scenario.instances}

        def need(inst: str, var: str) -> None:
            if var not in reads[inst]:
                reads[inst].append(var)

        for c in scenario.connections:
            for s in c.src_vars:
                need(c.src, s)
        for iname, var in scenario.recording.signals:
            if scenario.instances[iname].interface.variables[var].causality == "output":
                need(iname, var)
        # keep each instance's outputs in model order (one contiguous block of Y each)
        for n, inst in scenario.instances.items():
            pos = {name: i for i, name in enumerate(inst.interface.variables)}
            reads[n].sort(key=pos.__getitem__)
        slot: dict[tuple[str, str], int] = {}
        blocks: dict[str, tuple[int, int]] = {}
        off = 0
        for n in scenario.instances:
            blocks[n] = (off, off + len(reads[n]))
            for var in reads[n]:
                slot[(n, var)] = off
                off += 1
        self.n_outputs = off
        source_slot: dict[tuple[str, str], int] = {}
        for (dst, dvar), src in scenario.sources().items():
            source_slot[(dst, dvar)] = slot[src]
        self.tables: list[tuple[int, Callable[[float], float]]] = []
        for tt in scenario.timetables:
            source_slot[(tt.target, tt.variable)] = off
            self.tables.append((off, tt.value))
            off += 1
        # every instance's driven inputs: one contiguous block of U (its input buffer)
        u_off = 0
        self._in_blocks: dict[str, tuple[int, int, list[Any]]] = {}
        u_slot: dict[tuple[str, str], int] = {}
        for n, inst in scenario.instances.items():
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
        """Where each recorded column comes from; return the size of Y.

        An output's slot of Y, a driven input's slot of U, or (an input with no source) a constant
        slot of Y from ``off`` on.
        """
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
        """The recorded columns now, in recording order: one array, overwritten by the next call.

        Outputs from Y, held inputs from U.
        """
        ry, py, by, ru, pu, bu = self._rec
        if self._rec_simple:
            np.take(self.Y, ry, out=self.rec_row)
        else:
            np.take(self.Y, ry, out=by)
            np.take(self.U, ru, out=bu)
            self.rec_row[py] = by
            self.rec_row[pu] = bu
        return self.rec_row

    def row_sources(self) -> list[int]:
        """The addresses of the recorded columns' slots, in recording order.

        In Y or U, as :meth:`row` reads them: what the native loop copies a row from.
        """
        ry, py, _, ru, pu, _ = self._rec
        sources = [0] * len(self.rec_row)
        y, u = self.Y.ctypes.data, self.U.ctypes.data
        for slot, col in zip(ry.tolist(), py.tolist()):
            sources[col] = y + 8 * slot
        for slot, col in zip(ru.tolist(), pu.tolist()):
            sources[col] = u + 8 * slot
        return sources

    def bind(self, simulators: Mapping[str, Simulator]) -> dict[str, Entry]:
        """Bind every instance's simulator to its slots of Y and U; its :class:`Entry` by name."""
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
        return out

    def start(self, t0: float) -> None:
        """Time-table values at ``t0`` (s) and the constants, into their slots of Y."""
        for slot, value in self.tables:
            self.Y[slot] = value(t0)
        for slot, constant in self.constants:
            self.Y[slot] = constant
