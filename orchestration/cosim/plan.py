"""The stepping plan: which instances are due at each base step, as calls bound once.

A plan is made once before the first step (after the instances' initialisation: it binds their
:meth:`~orchestration.cosim.simulator.Simulator.hot_calls`). For each base step of the
multi-rate cycle (the lcm of the instances' ratios) it holds the due instances in stepping order
as :class:`Call` objects: the gather of their inputs, the simulator's hot calls, the NaN check
of their outputs, their step; so that a base step is a few calls per instance with nothing
looked up, converted or allocated. Both strategies
(:mod:`orchestration.cosim.coupling`) and the native loop step the same plan. The steps where
an instance's last step is shortened to end at the stop time are apart (:attr:`Plan.tail`),
so that the common step passes each instance's own step.

A held time table (the paper's mass changes) is written into ``Y`` only at the base steps
where its value changes, found when the plan is made by evaluating the table around each of
its times (:func:`table_changes`); linear tables are evaluated at every step.
"""
from __future__ import annotations

import ctypes
import functools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from .layout import Entry, Layout
from .scenario import Scenario

if TYPE_CHECKING:
    from .native_steps import NativeSteps

#: Largest number of base steps in the multi-rate cycle that is precomputed.
MAX_PLAN = 10000


@dataclass(frozen=True, slots=True)
class Call:
    """One due instance in the hot loop: each thing its step calls, bound.

    The loops read its fields into local names (a slot is one specialised load; a method
    call on one is not); Gauss-Seidel's, which reads six of them per instance, unpacks
    :attr:`hot`.
    """

    #: gather its inputs from Y into its input buffer (None: no inputs)
    take: Callable[[], Any] | None
    #: ``fmi2SetReal`` of its inputs (None: no inputs), returns the status
    set_in: Callable[[], int] | None
    #: ``fmi2DoStep`` over :attr:`step`, returns the status
    do: Callable[[], int]
    #: ``fmi2GetReal`` of its outputs (None: no outputs), returns the status
    get: Callable[[], int] | None
    #: its outputs' dot product with :attr:`zeros` (NaN if one is not finite)
    check: Callable[[np.ndarray], float]
    zeros: np.ndarray
    #: its step, s
    step: float
    entry: Entry
    #: ``(take, set_in, do, get, check, zeros)``, what Gauss-Seidel's loop unpacks at once: one
    #: specialised unpack of a tuple instead of six attribute loads (docs/performance.md)
    hot: tuple[Any, ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "hot", (self.take, self.set_in, self.do, self.get, self.check,
                                         self.zeros))

    def shortened(self, h: float) -> Call:
        """The same call, stepping over ``h`` s instead of its step."""
        e = self.entry
        return Call(self.take, self.set_in, e.step_over(h), self.get, self.check, self.zeros,
                    h, e)


class _Due(Sequence[list[Call]]):
    """The due instances of base step ``n`` computed at each step (``due[n]``).

    For a cycle longer than :data:`MAX_PLAN` and for the last steps, where a step is shortened to
    end at the stop time.
    """

    def __init__(self, calls: list[Call], total: int, h: float):
        self.calls, self.total, self.h = calls, total, h

    def __len__(self) -> int:
        return self.total

    def __getitem__(self, n: int) -> list[Call]:  # type: ignore[override]  # no slices
        total = self.total
        return [c if n + c.entry.ratio <= total else c.shortened((total - n) * self.h)
                for c in self.calls if n % c.entry.ratio == 0]


@dataclass
class Plan:
    """What the algorithm steps.

    ``cycle[n % period]`` are the instances due at base step ``n`` < ``safe`` in stepping order (a
    list per step of the cycle, or :class:`_Due`); from ``safe`` on (the last steps, where some step
    ends at the stop time) ``tail[n]``.
    """

    #: every instance's call, in stepping order
    calls: list[Call]
    cycle: Sequence[list[Call]]
    period: int
    safe: int
    tail: _Due
    #: the time tables evaluated at every base step: (slot of Y, value at t)
    tables: list[tuple[int, Callable[[float], float]]] = field(default_factory=list)
    #: the held tables' changes: (base step, slot of Y, value from then on), by step
    changes: list[tuple[int, int, float]] = field(default_factory=list)
    #: the native stepping loop over ``cycle`` (None: the Python loop steps)
    native: NativeSteps | None = None


def make_plan(scenario: Scenario, layout: Layout, entries: Sequence[Entry],
              clock: ctypes.c_double) -> Plan:
    """The plan of ``entries`` (in stepping order, bound and initialised).

    Every entry's :class:`Call` (its hot calls bound to ``clock``, the time the loop sets before
    each base step), the due ones at each step of the multi-rate cycle, precomputed when the cycle
    is at most :data:`MAX_PLAN` steps, and the time tables' changes.
    """
    calls: list[Call] = []
    Y = layout.Y
    for e in entries:
        e.acc[:] = [0, 0, 0, 0]
        set_in, e.step_over, get = e.sim.hot_calls(clock)
        take = (functools.partial(Y.take, e.take, None, e.in_buf, "clip")
                if e.take is not None else None)
        calls.append(Call(take, set_in if take is not None else None, e.step_over(e.step), get,
                          e.out.dot, e.zeros, e.step, e))
    ratios = [e.ratio for e in entries]
    cycle = math.lcm(*ratios)
    sim = scenario.simulation
    total = sim.n_steps
    tail = _Due(calls, total, sim.base_step)
    safe = max(0, total - max(ratios) + 1)     # from here on some step may be shortened
    tables, changes = table_changes(scenario, layout)
    if cycle > MAX_PLAN:
        return Plan(calls, tail, total + 1, safe, tail, tables, changes)
    return Plan(calls, [[c for c in calls if p % c.entry.ratio == 0] for p in range(cycle)],
                cycle, safe, tail, tables, changes)


def table_changes(scenario: Scenario, layout: Layout) -> tuple[
        list[tuple[int, Callable[[float], float]]], list[tuple[int, int, float]]]:
    """The time tables to evaluate at every base step, and the steps a held table changes at.

    Linear tables are evaluated at every step. A held table's changes are found by evaluating it at
    the steps around each of its times: a held value is constant between them. A table whose change
    is not found within a few steps of its time is evaluated at every step.
    """
    per_step: list[tuple[int, Callable[[float], float]]] = []
    changes: list[tuple[int, int, float]] = []
    sim = scenario.simulation
    t0, h, total = sim.start, sim.base_step, sim.n_steps
    for (slot, value), tt in zip(layout.tables, scenario.timetables):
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
