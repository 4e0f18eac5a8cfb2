"""The in-process backend: a ``components`` block stepped like an FMU, without FMI.

:class:`BlockInstance` is a :class:`orchestration.cosim.simulator.Simulator` like
:class:`~orchestration.cosim.fmu_instance.FmuInstance` (bind buffers, set inputs, do a step, get
outputs) over :class:`components.stepping.BlockStepper`, the stepper the FMU wrappers use. The
master runs either backend with the same loop, so a scenario run both ways measures the FMI
overhead, and the results of the two must agree.
"""
from __future__ import annotations

import functools
import operator
import struct
import traceback
from typing import Any

import numpy as np

from components.catalog import block_class
from components.parameters import ParameterError, with_overrides
from components.stepping import BlockStepper

from .cosim.fmu_instance import InstanceError
from .cosim.interface import Interface


class BlockInstance:
    """A block of ``components`` (by model name) with the scenario's parameters.

    Parameters
    ----------
    name : str
        Instance name.
    interface : Interface
        The block's interface (:func:`orchestration.project.block_interface`): inputs have value
        references 0..n_u-1, outputs n_u..n_u+n_y-1, in the block's flat order.
    """

    backend = "inprocess"

    def __init__(self, name: str, interface: Interface):
        self.name = name
        self.interface = interface
        self.cls = block_class(interface.model_name)
        self.log: list[str] = []
        self.fatal = self.errored = False
        self.n_u = sum(s.size for s in self.cls.inputs)
        #: made by enter_initialization, released by free (declared, not set: the per-step
        #: calls use it without a check)
        self.stepper: BlockStepper
        self._params: dict[str, Any] = {}
        self._input_values: dict[int, float] = {}
        self._start = 0.0

    def _fail(self, function: str, exc: BaseException) -> None:
        self.log.append("".join(traceback.format_exception(exc)).rstrip())
        raise InstanceError(self.name, function, None, self.log, f"{type(exc).__name__}: {exc}")

    # -- life cycle ------------------------------------------------------------------------------
    def instantiate(self, start: float, stop: float) -> None:
        """Keep the start time (the block is made when initialisation begins)."""
        self._start = start

    def set_values(self, values: dict[str, Any]) -> None:
        """Parameters (FMI names, ``area[2]`` element-wise) and input start values."""
        for name, value in values.items():
            v = self.interface.variables[name]
            if v.causality == "input":
                self._input_values[v.vr] = float(value)
            else:
                self._params[name] = value

    def enter_initialization(self) -> None:
        """Make the block and its stepper from the parameters set, with the input start values."""
        try:
            params = with_overrides(self.cls.Params, self._params,
                                    f"{self.name} ({self.interface.model_name})")
            self.stepper = BlockStepper(self.cls(params), self._start)
        except (ParameterError, ValueError) as e:
            self._fail("enter initialization (block parameters)", e)
        for i, value in self._input_values.items():
            self.stepper.u[i] = value

    def exit_initialization(self) -> None:
        """Initialise the block at the inputs set so far (:meth:`Block.initialize`)."""
        try:
            self.stepper.initialize()
        except Exception as e:  # a block's own error: reported like an FMU's
            self._fail("exit initialization (Block.initialize)", e)

    def bind(self, in_vrs: list[int], in_buf: np.ndarray, out_vrs: list[int],
             out_buf: np.ndarray) -> None:
        """Fix the inputs read from ``in_buf`` and the outputs written into ``out_buf``."""
        self._in_idx = list(in_vrs)
        self._out_idx = [vr - self.n_u for vr in out_vrs]
        self._in_buf, self._out_buf = in_buf, out_buf
        n_y = sum(s.size for s in self.cls.outputs)
        self._all_in = self._in_idx == list(range(self.n_u))
        self._all_out = self._out_idx == list(range(n_y))
        # the outputs read are packed into the output buffer as C doubles (bit for bit what
        # numpy's conversion of the list gives, in a third of the time)
        self._pack = struct.Struct(f"={len(self._out_idx)}d").pack_into
        self._out_mem = out_buf.data.cast("B")
        idx = self._out_idx
        self._pick: Any = None          # the outputs read, from the block's list
        if not self._all_out:
            self._pick = (operator.itemgetter(*idx) if len(idx) > 1 else
                          (lambda y: (y[idx[0]],)) if idx else (lambda y: ()))

    # -- per step ----------------------------------------------------------------------------------
    def set_inputs(self) -> int:
        """The bound inputs from the input buffer into the stepper; returns 0 (OK)."""
        u = self.stepper.u
        if self._all_in:
            u[:] = self._in_buf.tolist()
        else:
            for i, v in zip(self._in_idx, self._in_buf.tolist()):
                u[i] = v
        return 0

    def do_step(self, t: float, h: float) -> int:
        """Step the block from ``t`` over ``h`` (s); returns 0 (OK) or raises InstanceError."""
        try:
            self.stepper.step(t, h)
        except Exception as e:
            self._fail(f"do_step (t = {t:.9g} s, h = {h:.9g} s)", e)
        return 0

    def get_outputs(self) -> int:
        """The bound outputs into the output buffer; returns 0 (OK) or raises InstanceError."""
        st = self.stepper
        try:
            y = st.current_outputs()   # in initialisation mode: as the FMUs show them
        except Exception as e:
            self._fail("outputs", e)
        if self._pick is None:
            self._pack(self._out_mem, 0, *y)
        else:
            self._pack(self._out_mem, 0, *self._pick(y))
        return 0

    def hot_calls(self, clock: Any) -> tuple[Any, Any, Any]:
        """``(set_inputs, step_over, get_outputs)`` for the stepping loop.

        See :meth:`orchestration.cosim.fmu_instance.FmuInstance.hot_calls`: the methods, which raise
        :class:`InstanceError` themselves and otherwise return 0 (OK); ``step_over(h)()`` steps from
        ``clock.value`` over ``h``.
        """
        def step_over(h: float) -> Any:
            return functools.partial(self._step_from, clock, h)
        return (self.set_inputs if self._in_idx else None, step_over,
                self.get_outputs if self._out_idx else None)

    def _step_from(self, clock: Any, h: float) -> int:
        t = clock.value
        try:
            self.stepper.step(t, h)
        except Exception as e:
            self._fail(f"do_step (t = {t:.9g} s, h = {h:.9g} s)", e)
        return 0

    def call_failed(self, function: str, status: int, t: float | None = None,
                    h: float | None = None) -> None:
        """Never called: the per-step methods raise their own errors."""
        raise InstanceError(self.name, function, status, self.log)

    def terminate(self) -> None:
        """Nothing to do: a block holds nothing to end."""
        pass

    def free(self) -> None:
        """Drop the block and its stepper."""
        self.__dict__.pop("stepper", None)
