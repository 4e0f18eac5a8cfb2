"""What the stepping drives: a running instance (:class:`Simulator`) and the stop flag.

An FMU instance through FMI (:class:`orchestration.cosim.fmu_instance.FmuInstance`) or a block
in-process (the resolver's) is a :class:`Simulator`: the FMI 2.0 co-simulation life cycle over
buffers the layout binds once (:meth:`orchestration.cosim.layout.Layout.bind`), and the calls of
the stepping loop bound once more (:meth:`Simulator.hot_calls`).
"""
from __future__ import annotations

import ctypes
from collections.abc import Callable
from typing import Any, Protocol

import numpy as np


class Simulator(Protocol):
    """A running instance as the algorithm and the master drive it.

    An FMU through FMI, or a block in-process: the FMI 2.0 co-simulation life cycle over bound
    buffers.
    """

    name: str
    log: Any

    def instantiate(self, start: float, stop: float) -> None:
        """Instantiate the instance for a run from ``start`` to ``stop`` (s)."""
        ...

    def set_values(self, values: dict[str, Any]) -> None:
        """Set parameters and input start values by name."""
        ...

    def enter_initialization(self) -> None:
        """Enter initialisation mode (fmi2EnterInitializationMode)."""
        ...

    def exit_initialization(self) -> None:
        """Leave initialisation mode (fmi2ExitInitializationMode)."""
        ...

    def bind(self, in_vrs: list[int], in_buf: np.ndarray, out_vrs: list[int],
             out_buf: np.ndarray) -> None:
        """Fix the buffers :meth:`set_inputs` writes from and :meth:`get_outputs` reads into."""
        ...

    def set_inputs(self) -> None:
        """Set the bound inputs from the input buffer."""
        ...

    def do_step(self, t: float, h: float) -> None:
        """Step from ``t`` over ``h`` (s)."""
        ...

    def get_outputs(self) -> None:
        """Get the bound outputs into the output buffer."""
        ...

    def hot_calls(self, clock: ctypes.c_double) -> tuple[
            Callable[[], int] | None, Callable[[float], Callable[[], int]],
            Callable[[], int] | None]:
        """``(set_inputs, step_over, get_outputs)`` of the stepping loop.

        After :meth:`bind` and initialisation: ``set_inputs()`` (None: no inputs bound) and
        ``get_outputs()`` (None: no outputs bound) make the call and return its FMI status;
        ``step_over(h)`` gives ``do_step()``, a step from ``clock.value`` (the time, set by the loop
        before each base step) over ``h`` s returning the status.
        """
        ...

    def call_failed(self, function: str, status: int, t: float | None = None,
                    h: float | None = None) -> None:
        """Raise the error of a hot call that returned ``status`` > 1 (Discard or worse)."""
        ...

    def terminate(self) -> None:
        """End the simulation of the instance (fmi2Terminate)."""
        ...

    def free(self) -> None:
        """Free the instance and what it holds."""
        ...


class StopFlag(Protocol):
    """The master's stop flag: ``flag[0]`` is nonzero once the run is to stop.

    A list, or a ctypes array of one C int, which the native loop also reads before every base step.
    """

    def __getitem__(self, index: int, /) -> int: ...
