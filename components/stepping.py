"""Advancing blocks in time: the RK4 step and the zero-order-hold stepper of a co-simulation unit.

:class:`BlockStepper` gives a block the semantics of an FMI 2.0 co-simulation slave: inputs are
set, ``step(t, h)`` integrates from ``t`` to ``t + h`` with the inputs held constant (zero-order
hold) using RK4 sub-steps no longer than the block's ``max_step``, stopping exactly at the block's
sample instants, and the outputs are ``g(t + h, x, u)`` evaluated with the inputs as they are when
read. The FMU wrappers and the master's in-process backend both use it, so an FMU and the bare
component stepped the same way give the same numbers.

Over a communication step the inputs are held, so the stepper asks the block once per step for
its derivative as a module-level function of (t, x, held terms) (:meth:`Block.held_system`,
where a block computes what depends on the inputs only) and integrates it with the RK4 step
fused with that function (:func:`components.fusion.rk4_fused`: no call and no tuple per stage,
the held terms unpacked once per step); a block without one is integrated by :func:`rk4_step`
over its :meth:`Block.derivatives`, the same operations. The stepper keeps the sub-step count of
the last span (every step of a fixed-step master has the same span) and the fused step of the
block's last ``rhs``. The block's ``output`` is bound once, as its ``held_system`` and
``post_step``: a method looked up on the five block classes of a run at one place of this code
is a look-up Python 3.11 cannot specialise, and so is a call of a bound method straight from an
attribute (``self.f(...)``), which is why such methods are read into a local first.
"""
from __future__ import annotations

import copy
import math
from collections.abc import Sequence
from typing import Any

from .block import Block
from .fusion import rk4_fused
from .rk4 import rk4_step

#: A sample instant within this fraction of the sample period of a step's end is taken at the end
#: of that step (masters that accumulate time drift by ~1e-10 s over a long run).
_SAMPLE_TOL = 1e-6


class BlockStepper:
    """One block advanced over communication steps with its inputs held (FMI CS semantics).

    Parameters
    ----------
    block : Block
        The component.
    start_time : float
        Time of the first sample instant and of :meth:`initialize`, in s.
    """

    def __init__(self, block: Block, start_time: float = 0.0):
        self.block = block
        self.t0 = float(start_time)
        self.t = self.t0
        self.x = list(block.initial_state())
        self.u = block.input_starts()
        self.k_next = 0           # index of the next sample instant
        self.initialized = False
        #: the block's output function g(t, x, u), bound once (as post_step, held_system below)
        self.block_output = block.output
        # initialised and without sample instants: step() takes its short way
        self._continuous = False
        # the projection after each RK4 step, None where the block keeps Block's identity
        self._post_step = (None if type(block).post_step is Block.post_step
                           else block.post_step)
        # the last span and its sub-step count
        self._span, self._n_sub = 0.0, 0
        # the block's held_system, None where it keeps Block's (then derivatives)
        self._held_system: Any = (None if type(block).held_system is Block.held_system
                                  else block.held_system)
        self._rhs: Any = None                 # the last rhs of held_system and its fused step
        self._fused: Any = None
        self._n_fused = 0

    def __getstate__(self) -> dict[str, Any]:
        # the generated RK4 step is looked up again (by rhs and state size) after unpickling
        state = dict(self.__dict__)
        state["_rhs"] = state["_fused"] = None
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self.block_output = self.block.output
        self._set_continuous()

    def _set_continuous(self) -> None:
        """Derive ``_continuous`` from the state; called wherever ``initialized`` changes.

        ``_continuous`` is step()'s short way: initialised, no sample instants.
        """
        self._continuous = self.initialized and self.block.sample_period is None

    # -- FMI-like interface --------------------------------------------------------------------
    def set_inputs(self, values: Sequence[float]) -> None:
        """Set the whole flat input vector."""
        if len(values) != len(self.u):
            raise ValueError(f"{self.block.model_name}: {len(values)} input values given; "
                             f"expected {len(self.u)}")
        self.u[:] = values

    def initialize(self) -> None:
        """Apply the initial inputs: :meth:`Block.initialize` and the sample at ``t0``."""
        b = self.block
        self.x = list(b.initialize(self.t0, self.x, self.u))
        if b.sample_period is not None:
            self.x = list(b.sample(0, self.t0, self.x))
            self.k_next = 1
        self.initialized = True
        self._set_continuous()

    def outputs(self) -> list[float]:
        """Outputs at the current time with the current inputs."""
        output = self.block_output
        return output(self.t, self.x, self.u)

    def current_outputs(self) -> list[float]:
        """The outputs now, and before :meth:`initialize` those it will give once initialised.

        As :meth:`outputs` once initialised; before, the outputs with the inputs set so far (what an
        FMU shows in initialisation mode), the state untouched.
        """
        if self.initialized:
            output = self.block_output   # (a call of the attribute itself: a slower look-up)
            return output(self.t, self.x, self.u)
        saved = self.get_state()
        try:
            self.initialize()
            return self.outputs()
        finally:
            self.set_state(saved)

    def step(self, t: float, h: float) -> None:
        """Advance from ``t`` to ``t + h`` with the inputs held."""
        t_end = t + h
        if self._continuous:      # the usual case: initialised, no sample instants
            x = self.x
            if x:
                self.x = self._integrate(t, x, t_end - t)
            self.t = t_end
            return
        if not self.initialized:
            self.initialize()
        b = self.block
        ts = b.sample_period
        if ts is None:            # no sample instants: one segment
            self.x = self._integrate(t, self.x, t_end - t)
            self.t = t_end
            return
        x = self.x
        while True:
            seg_end = t_end
            t_sample = self.t0 + self.k_next * ts
            # a sample instant inside (t, t_end) splits the step; one at t_end is taken after
            inside = t_sample < t_end - _SAMPLE_TOL * ts
            if inside:
                seg_end = t_sample
            x = self._integrate(t, x, seg_end - t)
            t = seg_end
            if not inside:
                break
            x = list(b.sample(self.k_next, t, x))
            self.k_next += 1
        if abs(self.t0 + self.k_next * ts - t_end) <= _SAMPLE_TOL * ts:
            x = list(b.sample(self.k_next, t_end, x))
            self.k_next += 1
        self.x = x
        self.t = t_end

    def _integrate(self, t: float, x: list[float], span: float) -> list[float]:
        """``x`` advanced from ``t`` over ``span`` with the inputs held.

        RK4 steps of at most ``max_step``, fused with the block's ``rhs`` (or over its
        ``derivatives``), each followed by its projection.
        """
        if not x or span <= 0.0:
            return x
        if span == self._span:               # the usual case: every step spans the same
            n = self._n_sub
        else:
            n = math.ceil(span / self.block.max_step - 1e-9)
            self._span, self._n_sub = span, n
        held_system = self._held_system      # the inputs are held over the whole span
        system = None if held_system is None else held_system(self.u)
        if system is None:
            return self._integrate_derivatives(t, x, span, n)
        rhs, args = system
        if rhs is not self._rhs or len(x) != self._n_fused:
            self._rhs, self._n_fused = rhs, len(x)
            self._fused = rk4_fused(rhs, len(x), self.block.zero_constants)
        fused, post_step = self._fused, self._post_step
        if n <= 1:                           # the usual case: one RK4 step over the span
            x = fused(t, x, span, *args)
            return x if post_step is None else post_step(x)
        h = span / n
        for i in range(n):
            x = fused(t + i * h, x, h, *args)
            if post_step is not None:
                x = post_step(x)
        return x

    def _integrate_derivatives(self, t: float, x: list[float], span: float, n: int
                               ) -> list[float]:
        """:meth:`_integrate` of a block without a ``held_system``.

        ``n`` RK4 steps (:func:`rk4_step`) of its ``derivatives``.
        """
        derivatives, u, post_step = self.block.derivatives, self.u, self._post_step

        def f(t: float, x: Sequence[float]) -> Sequence[float]:
            return derivatives(t, x, u)
        if n <= 1:
            x = rk4_step(f, t, x, span)
            return x if post_step is None else post_step(x)
        h = span / n
        for i in range(n):
            x = rk4_step(f, t + i * h, x, h)
            if post_step is not None:
                x = post_step(x)
        return x

    # -- state save/restore --------------------------------------------------------------------
    def get_state(self) -> dict[str, Any]:
        """A deep copy of everything that determines the future: x, u, t, sampling, block."""
        return {"t": self.t, "x": list(self.x), "u": list(self.u), "k_next": self.k_next,
                "initialized": self.initialized,
                "discrete": copy.deepcopy(self.block.get_discrete_state())}

    def set_state(self, state: dict[str, Any]) -> None:
        """Restore a state from :meth:`get_state` (it can be restored any number of times)."""
        self.t = state["t"]
        self.x = list(state["x"])
        self.u = list(state["u"])
        self.k_next = state["k_next"]
        self.initialized = state["initialized"]
        self._set_continuous()
        self.block.set_discrete_state(copy.deepcopy(state["discrete"]))
