"""How the instances due at one base step exchange values: Jacobi or Gauss-Seidel.

Two strategies over one plan (:mod:`orchestration.cosim.plan`), libcosim's shape: the algorithm
steps the plan's base steps and hands each one's due :class:`~orchestration.cosim.plan.Call`
objects to its :class:`Coupling`, which makes the calls in its order; the native loop makes the
same calls in the same order from C (``bp_plan.jacobi``, :attr:`Coupling.jacobi`), and the
strategy raises for a failure it reports what its own loop raises there
(:meth:`Coupling.raise_native`).

- :class:`GaussSeidel`: each instance in turn, its inputs from the latest outputs; its outputs
  are checked finite before the next instance reads them.
- :class:`Jacobi`: every instance's inputs from the outputs at ``t``, then every step, then
  every output; nothing reads an output before the next base step, so one check over all
  outputs replaces a check per instance.

Each has its loop twice: :meth:`Coupling.step`, and :meth:`Coupling.step_timed` with the clock
read around each call (into :attr:`Entry.acc <orchestration.cosim.layout.Entry.acc>`): the
untimed loop pays nothing for the timing.
"""
from __future__ import annotations

import functools
import math
import time
from typing import Any, Protocol

import numpy as np

from .layout import Entry, NonFinite
from .native_steps import NON_FINITE
from .plan import Call


class Coupling(Protocol):
    """A strategy of stepping the due instances of one base step."""

    #: its name in a scenario (``[simulation] algorithm``)
    name: str
    #: Jacobi's order of the calls in the native loop (else Gauss-Seidel's)
    jacobi: bool

    def step(self, due: list[Call], t: float, n: int) -> None:
        """Base step ``n`` from ``t`` (s) of the calls ``due``, in stepping order.

        Raises the first failure (:meth:`Simulator.call_failed
        <orchestration.cosim.simulator.Simulator.call_failed>` or :class:`NonFinite`).
        """
        ...

    def step_timed(self, due: list[Call], t: float, n: int) -> None:
        """:meth:`step` with the time in each call added to its entry's ``acc``."""
        ...

    def raise_native(self, kind: int, function: str, status: int, call: Call | None,
                     due: list[Call], n: int, t: float) -> None:
        """Raise what :meth:`step` raises where the native loop stopped at base step ``n``.

        From ``t`` (s): a non-finite output (``kind`` ``NON_FINITE``; ``call`` None for Jacobi's
        check of all outputs), or ``function`` of ``call`` returning ``status``. Returns only when
        there is nothing to raise (Jacobi's check of all outputs).
        """
        ...


class GaussSeidel:
    """Each due instance in turn: its inputs from the latest outputs, a step, its outputs.

    The outputs are checked finite before the next instance reads them.
    """

    name = "gauss-seidel"
    jacobi = False

    @staticmethod
    def step(due: list[Call], t: float, n: int, isfinite: Any = math.isfinite) -> None:
        """Step each due instance in turn, from the latest outputs (:meth:`Coupling.step`)."""
        for c in due:
            take, set_in, do, get, check, zeros = c.hot
            if set_in is not None:
                take()
                if (s := set_in()) > 1:
                    c.entry.sim.call_failed("fmi2SetReal", s)
            if (s := do()) > 1:
                c.entry.sim.call_failed("fmi2DoStep", s, t, c.step)
            if get is not None:
                if (s := get()) > 1:
                    c.entry.sim.call_failed("fmi2GetReal", s)
                if not isfinite(check(zeros)):
                    raise NonFinite(c.entry, n)

    @staticmethod
    def step_timed(due: list[Call], t: float, n: int, isfinite: Any = math.isfinite,
                   ns: Any = time.perf_counter_ns) -> None:
        """:meth:`step` with the time in each call added to its entry's ``acc``."""
        for c in due:
            take, set_in, do, get, check, zeros = c.hot
            acc = c.entry.acc
            if set_in is not None:
                take()
                a = ns()
                s = set_in()
                b = ns()
                acc[0] += b - a
                if s > 1:
                    c.entry.sim.call_failed("fmi2SetReal", s)
            else:
                b = ns()
            s = do()
            d = ns()
            acc[1] += d - b
            acc[3] += 1
            if s > 1:
                c.entry.sim.call_failed("fmi2DoStep", s, t, c.step)
            if get is not None:
                s = get()
                acc[2] += ns() - d
                if s > 1:
                    c.entry.sim.call_failed("fmi2GetReal", s)
                if not isfinite(check(zeros)):
                    raise NonFinite(c.entry, n)

    @staticmethod
    def raise_native(kind: int, function: str, status: int, call: Call | None,
                     due: list[Call], n: int, t: float) -> None:
        """Raise the failure where the native loop stopped (:meth:`Coupling.raise_native`)."""
        assert call is not None         # Gauss-Seidel checks each instance's own outputs
        e = call.entry
        if kind == NON_FINITE:
            raise NonFinite(e, n)
        if function == "fmi2DoStep":
            e.sim.call_failed(function, status, t, call.step)
        e.sim.call_failed(function, status)


class Jacobi:
    """Every due instance's inputs from the outputs at ``t``, then every step, then every output.

    Then one check of all outputs.

    Nothing reads an output before the next base step, so one product over all outputs
    (``outputs.dot(zeros)``: those not read now are as checked before) replaces a check per
    instance; a failure is still the first, in stepping order, of a non-finite output and a
    failed get.

    Parameters
    ----------
    outputs : ndarray
        Every instance's outputs (the layout's first slots of Y).
    """

    __slots__ = ("check_all",)
    name = "jacobi"
    jacobi = True

    def __init__(self, outputs: np.ndarray):
        #: ``outputs.dot(zeros)``: NaN if an output is not finite
        self.check_all = functools.partial(outputs.dot, np.zeros(len(outputs)))

    def step(self, due: list[Call], t: float, n: int, isfinite: Any = math.isfinite) -> None:
        """Set all inputs, step all, get all outputs, check them (:meth:`Coupling.step`)."""
        for c in due:
            set_in = c.set_in
            if set_in is not None:
                take = c.take
                take()              # type: ignore[misc]
                if (s := set_in()) > 1:
                    c.entry.sim.call_failed("fmi2SetReal", s)
        for c in due:
            do = c.do
            if (s := do()) > 1:
                c.entry.sim.call_failed("fmi2DoStep", s, t, c.step)
        for c in due:
            get = c.get
            if get is not None and (s := get()) > 1:
                _raise_non_finite(due, c.entry, n)
                c.entry.sim.call_failed("fmi2GetReal", s)
        check_all = self.check_all
        if not isfinite(check_all()):
            _raise_non_finite(due, None, n)

    def step_timed(self, due: list[Call], t: float, n: int, isfinite: Any = math.isfinite,
                   ns: Any = time.perf_counter_ns) -> None:
        """:meth:`step` with the time in each call added to its entry's ``acc``."""
        for c in due:
            set_in = c.set_in
            if set_in is not None:
                take = c.take
                take()              # type: ignore[misc]
                a = ns()
                s = set_in()
                c.entry.acc[0] += ns() - a
                if s > 1:
                    c.entry.sim.call_failed("fmi2SetReal", s)
        for c in due:
            acc = c.entry.acc
            do = c.do
            a = ns()
            s = do()
            acc[1] += ns() - a
            acc[3] += 1
            if s > 1:
                c.entry.sim.call_failed("fmi2DoStep", s, t, c.step)
        for c in due:
            get = c.get
            if get is not None:
                a = ns()
                s = get()
                c.entry.acc[2] += ns() - a
                if s > 1:
                    _raise_non_finite(due, c.entry, n)
                    c.entry.sim.call_failed("fmi2GetReal", s)
        check_all = self.check_all
        if not isfinite(check_all()):
            _raise_non_finite(due, None, n)

    @staticmethod
    def raise_native(kind: int, function: str, status: int, call: Call | None,
                     due: list[Call], n: int, t: float) -> None:
        """Raise the failure where the native loop stopped (:meth:`Coupling.raise_native`)."""
        if kind == NON_FINITE and call is None:     # the all-outputs check
            _raise_non_finite(due, None, n)
            return
        assert call is not None
        e = call.entry
        if kind == NON_FINITE:
            raise NonFinite(e, n)
        if function == "fmi2DoStep":
            e.sim.call_failed(function, status, t, call.step)
        if function == "fmi2GetReal":               # as in step: a NaN read before it first
            _raise_non_finite(due, e, n)
        e.sim.call_failed(function, status)


def coupling(algorithm: str, outputs: np.ndarray) -> Coupling:
    """The strategy of a scenario's ``algorithm`` over a layout's ``outputs``.

    ``algorithm`` is "gauss-seidel" or "jacobi".
    """
    if algorithm == GaussSeidel.name:
        return GaussSeidel()
    if algorithm == Jacobi.name:
        return Jacobi(outputs)
    raise ValueError(f"unknown algorithm {algorithm!r}")


def _raise_non_finite(due: list[Call], before: Entry | None, n: int) -> None:
    """Raise :class:`NonFinite` for the first of ``due`` whose outputs are not all finite.

    Up to ``before``; if there is one.
    """
    for c in due:
        e = c.entry
        if e is before:
            return
        if c.get is not None and not math.isfinite(c.check(c.zeros)):
            raise NonFinite(e, n)
