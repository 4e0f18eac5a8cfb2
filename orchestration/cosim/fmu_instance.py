"""One FMI 2.0 co-simulation instance, driven through fmpy's low-level calls.

FMI 3.0 is its adapter :class:`orchestration.cosim.fmu_instance3.Fmu3Instance`;
:func:`orchestration.cosim.fmu_open.open_instance` picks the one for an FMU's version.

:class:`FmuInstance` is the master's view of an FMU instance (an
:class:`orchestration.cosim.simulator.Simulator`). Per step it makes exactly three C calls,
``fmi2SetReal`` (the connected inputs), ``fmi2DoStep`` and ``fmi2GetReal`` (the outputs read by
connections or the recorder), on value-reference arrays resolved once and on preallocated buffers
(numpy arrays shared with the master, passed as C pointers): no per-step allocation or lookup.
The stepping loop calls them through :meth:`FmuInstance.hot_calls`: the three C functions with
every argument but the time and step bound once as ctypes objects (no ``argtypes`` conversion
per call for ``fmi2SetReal`` / ``fmi2GetReal``), returning the FMI status; the native stepping
loop (``orchestration/cosim/native/steps.c``) makes the same bound calls from C, with the GIL held
only when :attr:`FmuInstance.gil_safe` (the resolver says the FMU allows it).

Status handling: Warning is accepted; Discard, Error and Fatal raise :class:`InstanceError` naming
the instance, the FMI function and carrying the FMU's own log lines, captured by a logger
callback installed per instance (messages are kept verbatim: fmpy's default logger treats them
as printf formats). After Error the instance is only freed; after Fatal it is never called again
(FMI 2.0 forbids it, and a pythonfmu instance is gone after a Python exception).
"""
from __future__ import annotations

import ctypes
import functools
import pathlib
from collections import deque
from collections.abc import Callable
from typing import Any

import numpy as np
from fmpy import calloc, free
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
    fmi2CoSimulation,
    fmi2False,
    fmi2True,
)

from .interface import Interface

STATUS = ("OK", "Warning", "Discard", "Error", "Fatal", "Pending")
_OK_MAX = 1   # OK and Warning let the run go on
_DOUBLE_P = ctypes.POINTER(ctypes.c_double)


class InstanceError(RuntimeError):
    """An FMI call (or a component step) failed.

    Attributes
    ----------
    instance, function : str
    status : int or None
        The FMI status returned (None when the call raised instead).
    log : list of str
        The instance's own log lines, oldest first.
    """

    def __init__(self, instance: str, function: str, status: int | None, log: list[str],
                 detail: str = ""):
        self.instance = instance
        self.function = function
        self.status = status
        self.log = list(log)
        self.detail = detail
        what = f"returned {STATUS[status]}" if status is not None and 0 <= status < 6 else "failed"
        super().__init__(f"instance '{instance}': {function} {what}"
                         + (f": {detail}" if detail else ""))


class FmuInstance:
    """An instance of an extracted FMI 2.0 co-simulation FMU.

    Parameters
    ----------
    name : str
        Instance name.
    interface : Interface
        Its model description.
    unzip_dir : path
        Where the FMU was extracted.
    log_size : int
        How many of its last log lines are kept.
    """

    backend = "fmu"
    #: The version's FMI functions that end an instance.
    TERMINATE, FREE = "fmi2Terminate", "fmi2FreeInstance"
    #: The version's names of the per-step calls (set, step, get), for the messages.
    FUNCTIONS = ("fmi2SetReal", "fmi2DoStep", "fmi2GetReal")

    def __init__(self, name: str, interface: Interface, unzip_dir: Any, log_size: int = 200,
                 gil_safe: bool = False):
        self.name = name
        #: May the native stepping loop make this instance's hot calls with the GIL held (the
        #: resolver knows: :meth:`orchestration.cosim.resolver.Resolver.gil_safe`)? Otherwise
        #: it calls with the GIL released, as ctypes does.
        self.gil_safe = gil_safe
        self.interface = interface
        self.unzip_dir = pathlib.Path(unzip_dir)
        self.log: deque[str] = deque(maxlen=log_size)
        self.fatal = False       # never call again
        self.errored = False     # only freeInstance is allowed
        self.instantiated = False
        self.terminated = False
        self._c: Any = None
        self._n_in = self._n_out = 0
        self._load()

    def _load(self) -> None:
        """Load the FMU's library (fmpy) and make the callbacks: the version's part of init."""
        self._fmu = FMU2Slave(guid=self.interface.guid, unzipDirectory=str(self.unzip_dir),
                              modelIdentifier=self.interface.model_identifier,
                              instanceName=self.name)
        self._callbacks = fmi2CallbackFunctions()
        self._callbacks.logger = fmi2CallbackLoggerTYPE(self._on_log)
        self._callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self._callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        dll = self._fmu.dll        # fmpy set the ctypes signatures of these on load
        self._set_real = dll.fmi2SetReal
        self._get_real = dll.fmi2GetReal
        self._do_step = dll.fmi2DoStep

    # -- logging ---------------------------------------------------------------------------------
    def _on_log(self, env: Any, instance: bytes, status: int, category: bytes,
                message: bytes) -> None:
        label = STATUS[status] if 0 <= status < 6 else str(status)
        text = (message or b"").decode("utf-8", "replace").rstrip()
        cat = (category or b"").decode("utf-8", "replace")
        self.log.append(f"[{label}] {cat}: {text}" if cat else f"[{label}] {text}")

    def _fail(self, function: str, status: int, detail: str = "") -> None:
        if status == 4:
            self.fatal = True
        elif status == 3:
            self.errored = True
        raise InstanceError(self.name, function, status, list(self.log), detail)

    def _once(self, function: str, call: Any, *args: Any) -> Any:
        """A one-time fmpy call, its FMICallException turned into a InstanceError."""
        try:
            return call(*args)
        except FMICallException as e:
            self._fail(function, e.status)

    # -- life cycle ------------------------------------------------------------------------------
    def instantiate(self, start: float, stop: float) -> None:
        """fmi2Instantiate (logging on) and fmi2SetupExperiment."""
        resources = pathlib.Path(self.unzip_dir, "resources").as_uri()
        self._fmu.callbacks = self._callbacks
        c = self._fmu.fmi2Instantiate(self.name.encode("utf-8"), fmi2CoSimulation,
                                      self.interface.guid.encode("utf-8"),
                                      resources.encode("utf-8"), ctypes.byref(self._callbacks),
                                      fmi2False, fmi2True)
        if not c:
            self.fatal = True   # nothing to free
            raise InstanceError(self.name, "fmi2Instantiate", None, list(self.log),
                            "the FMU returned no instance")
        self._fmu.component = c
        self._c = c
        self.instantiated = True
        self._once("fmi2SetupExperiment", self._fmu.setupExperiment, None, start, stop)

    def set_values(self, values: dict[str, Any]) -> None:
        """Set parameters and input start values by name (any FMI type)."""
        by_type: dict[str, tuple[list[int], list[Any]]] = {}
        for name, value in values.items():
            v = self.interface.variables[name]
            vrs, vals = by_type.setdefault(v.type, ([], []))
            vrs.append(v.vr)
            vals.append(value)
        setters = {"Real": self._fmu.setReal, "Integer": self._fmu.setInteger,
                   "Enumeration": self._fmu.setInteger, "Boolean": self._fmu.setBoolean,
                   "String": self._fmu.setString}
        for type_, (vrs, vals) in by_type.items():
            fn = "fmi2SetInteger" if type_ == "Enumeration" else f"fmi2Set{type_}"
            self._once(fn, setters[type_], vrs, vals)

    def enter_initialization(self) -> None:
        """fmi2EnterInitializationMode."""
        self._once("fmi2EnterInitializationMode", self._fmu.enterInitializationMode)

    def exit_initialization(self) -> None:
        """fmi2ExitInitializationMode."""
        self._once("fmi2ExitInitializationMode", self._fmu.exitInitializationMode)

    def bind(self, in_vrs: list[int], in_buf: np.ndarray, out_vrs: list[int],
             out_buf: np.ndarray) -> None:
        """Fix what :meth:`set_inputs` writes and :meth:`get_outputs` reads.

        They write from ``in_buf`` and read into ``out_buf``, both float64 arrays the caller keeps
        alive.
        """
        self._n_in, self._n_out = len(in_vrs), len(out_vrs)
        self._in_vr = (ctypes.c_uint * max(1, self._n_in))(*in_vrs)
        self._out_vr = (ctypes.c_uint * max(1, self._n_out))(*out_vrs)
        self._in_buf, self._out_buf = in_buf, out_buf     # keep the memory alive
        self._in_p = in_buf.ctypes.data_as(_DOUBLE_P)
        self._out_p = out_buf.ctypes.data_as(_DOUBLE_P)

    # -- per step (hot path) ---------------------------------------------------------------------
    def set_inputs(self) -> None:
        """fmi2SetReal of the bound inputs from the input buffer."""
        if self._n_in:
            s = self._set_real(self._c, self._in_vr, self._n_in, self._in_p)
            if s > _OK_MAX:
                self._fail("fmi2SetReal", s)

    def do_step(self, t: float, h: float) -> None:
        """fmi2DoStep from ``t`` over ``h`` (s)."""
        s = self._do_step(self._c, t, h, fmi2True)
        if s > _OK_MAX:
            self.call_failed("fmi2DoStep", s, t, h)

    def get_outputs(self) -> None:
        """fmi2GetReal of the bound outputs into the output buffer."""
        if self._n_out:
            s = self._get_real(self._c, self._out_vr, self._n_out, self._out_p)
            if s > _OK_MAX:
                self._fail("fmi2GetReal", s)

    def hot_calls(self, clock: ctypes.c_double) -> tuple[
            Callable[[], int] | None, Callable[[float], Callable[[], int]],
            Callable[[], int] | None]:
        """``(set_inputs, step_over, get_outputs)`` for the stepping loop.

        After instantiation and :meth:`bind`: ``set_inputs()`` (None without bound inputs) and
        ``get_outputs()`` (None without bound outputs) make the C call and return its FMI status (>
        1: the caller reports it with :meth:`call_failed`); ``step_over(h)`` gives ``do_step()``,
        the ``fmi2DoStep`` from ``clock.value`` over ``h`` s.

        The functions are fresh ctypes function objects without ``argtypes`` (``dll[name]`` is
        not fmpy's cached one), called with every argument prebuilt as a ctypes object (the
        time as ``clock``, which the loop updates), which ctypes passes without converting.
        The native stepping loop reads the C calls it makes from these same partials (function
        address, component, value references, count, buffer; see
        ``orchestration.cosim.native_steps.bp_entry``).
        """
        dll = self._fmu.dll
        c = ctypes.c_void_p(self._c)

        def function(name: str) -> Any:
            fn = dll[name]
            fn.restype = ctypes.c_int
            return fn

        def untyped(name: str, vr: Any, n: int, buf: np.ndarray) -> Callable[[], int] | None:
            if not n:
                return None
            return functools.partial(function(name), c, ctypes.c_void_p(ctypes.addressof(vr)),
                                     ctypes.c_size_t(n), ctypes.c_void_p(buf.ctypes.data))

        do = function("fmi2DoStep")

        def step_over(h: float) -> Callable[[], int]:
            return functools.partial(do, c, clock, ctypes.c_double(h), ctypes.c_int(fmi2True))

        return (untyped("fmi2SetReal", self._in_vr, self._n_in, self._in_buf), step_over,
                untyped("fmi2GetReal", self._out_vr, self._n_out, self._out_buf))

    def call_failed(self, function: str, status: int, t: float | None = None,
                    h: float | None = None) -> None:
        """Raise the :class:`InstanceError` of a per-step call that returned ``status``.

        For ``fmi2DoStep``: from ``t`` over ``h``.
        """
        detail = f"step from t = {t:.9g} s over h = {h:.9g} s" if t is not None else ""
        self._fail(function, status, detail)

    # -- the way out -----------------------------------------------------------------------------
    def terminate(self) -> None:
        """fmi2Terminate, unless the instance is gone (Fatal), in error or not instantiated."""
        if self.terminated or self.fatal or self.errored or not self.instantiated:
            return
        self.terminated = True
        s = getattr(self._fmu.dll, self.TERMINATE)(self._c)
        if s > _OK_MAX:
            self._fail(self.TERMINATE, s)

    def free(self) -> None:
        """fmi2FreeInstance and unload the library (never after Fatal)."""
        if self.fatal:
            return
        if self.instantiated:
            self.instantiated = False
            getattr(self._fmu.dll, self.FREE)(self._c)
        self._fmu.freeLibrary()
        self.fatal = True   # nothing may be called any more

