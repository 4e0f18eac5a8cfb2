"""One FMI 3.0 co-simulation instance: the FMI 3.0 adapter of :class:`FmuInstance`.

Everything the two versions share stays :class:`~orchestration.cosim.fmu_instance.FmuInstance`'s
(the status rules, the log lines kept verbatim, Error then only free, never a call after Fatal,
terminate and free once); this adapter gives the calls that differ, through fmpy's
``FMU3Slave``:

- ``fmi3InstantiateCoSimulation`` (logging on, no event mode, no early return, the resources
  folder as a path) and the start and stop time given to ``fmi3EnterInitializationMode``;
- values set by ``fmi3Set<Type>`` for each FMI 3.0 type (``Variable.fmi_type``; an Enumeration
  as ``Int64``); an array's elements (:mod:`orchestration.cosim.interface_fmi3`) are set whole,
  the elements not given keeping their start values;
- per step ``fmi3SetFloat64``, ``fmi3DoStep`` (``noSetFMUStatePriorToCurrentPoint`` true) and
  ``fmi3GetFloat64``, bound once on preallocated buffers as for FMI 2.0. Where the native
  library is there (:func:`orchestration.cosim.native_steps.fmi3_shims`) they are its three
  FMI 3.0 shims (``steps.c``: FMI 2.0's arguments in, the FMI 3.0 call out), so that the native
  stepping loop steps an FMI 3.0 instance as it steps an FMI 2.0 one; else (and where the bound
  values include array elements: one numpy gather or scatter over the arrays' whole values per
  call) ctypes calls bound in Python. An ``fmi3DoStep`` that sets ``terminateSimulation`` stops
  the run as Discard does, with the reason (docs/performance.md, "FMI 3.0").
"""
from __future__ import annotations

import ctypes
import functools
import os
from collections.abc import Callable
from typing import Any

import numpy as np
from fmpy.fmi3 import (
    FMU3Slave,
    fmi3False,
    fmi3IntermediateUpdateCallback,
    fmi3LogMessageCallback,
    fmi3True,
    fmi3ValueReference,
)

from .fmu_instance import FmuInstance, InstanceError

_OK_MAX = 1
#: The FMI 2.0 name the stepping loop reports a failed call by, and its FMI 3.0 name.
_NAMES = {"fmi2SetReal": "fmi3SetFloat64", "fmi2DoStep": "fmi3DoStep",
          "fmi2GetReal": "fmi3GetFloat64"}


class Fmu3Instance(FmuInstance):
    """An instance of an extracted FMI 3.0 co-simulation FMU.

    Parameters
    ----------
    name : str
        Instance name.
    interface : Interface
        Its model description (``fmi_version`` 3.0).
    unzip_dir : path
        Where the FMU was extracted.
    log_size : int
        How many of its last log lines are kept.
    gil_safe : bool
        Unused by the Python loop (kept for the simulator's interface).
    """

    TERMINATE, FREE = "fmi3Terminate", "fmi3FreeInstance"
    FUNCTIONS = ("fmi3SetFloat64", "fmi3DoStep", "fmi3GetFloat64")

    def _load(self) -> None:
        self._fmu = FMU3Slave(guid=self.interface.guid, unzipDirectory=str(self.unzip_dir),
                              modelIdentifier=self.interface.model_identifier,
                              instanceName=self.name)
        self._logger = fmi3LogMessageCallback(self._on_log3)
        self._intermediate = fmi3IntermediateUpdateCallback()
        self._times = (0.0, 0.0)
        self._terminate_asked = False
        #: the values of the arrays set so far, by their value reference (start values first)
        self._arrays: dict[int, list[Any]] = {}
        self._set_call: Callable[[], int] | None = None
        self._get_call: Callable[[], int] | None = None
        self._binding: tuple[list[int], list[int]] = ([], [])
        #: the native shims' instance and the shims (None: the calls are made from Python)
        self._shim: Any = None
        self._shims: Any = None
        self._bound_to: Any = None

    def _on_log3(self, env: Any, status: int, category: bytes, message: bytes) -> None:
        self._on_log(env, b"", status, category, message)

    def _fail(self, function: str, status: int, detail: str = "") -> None:
        super()._fail(_NAMES.get(function, function), status, detail)

    # -- life cycle ------------------------------------------------------------------------------
    def instantiate(self, start: float, stop: float) -> None:
        """fmi3InstantiateCoSimulation (logging on); the times go to initialisation mode."""
        resources = str(self.unzip_dir / "resources") + os.sep
        c = self._fmu.fmi3InstantiateCoSimulation(
            self.name.encode("utf-8"), self.interface.guid.encode("utf-8"),
            resources.encode("utf-8"), fmi3False, fmi3True, fmi3False, fmi3False,
            (fmi3ValueReference * 0)(), 0, None, self._logger, self._intermediate)
        if not c:
            self.fatal = True   # nothing to free
            raise InstanceError(self.name, "fmi3InstantiateCoSimulation", None, list(self.log),
                                "the FMU returned no instance")
        self._fmu.component = c
        self._c = c
        self.instantiated = True
        self._times = (start, stop)

    def enter_initialization(self) -> None:
        """fmi3EnterInitializationMode with the run's start and stop time (no tolerance)."""
        start, stop = self._times
        self._once("fmi3EnterInitializationMode", self._fmu.enterInitializationMode, None,
                   start, stop)

    def exit_initialization(self) -> None:
        """fmi3ExitInitializationMode."""
        self._once("fmi3ExitInitializationMode", self._fmu.exitInitializationMode)

    def _array_values(self, vr: int, size: int) -> list[Any]:
        """The values of the array ``vr`` as last set (its elements' start values at first)."""
        if vr not in self._arrays:
            values: list[Any] = [0.0] * size
            for key, (avr, pos, _) in self.interface.elements.items():
                if avr == vr:
                    start = next(v.start for v in self.interface.variables.values()
                                 if v.vr == key)
                    values[pos] = start if start is not None else values[pos]
            self._arrays[vr] = values
        return self._arrays[vr]

    def set_values(self, values: dict[str, Any]) -> None:
        """Set parameters and input start values by name, each with its FMI 3.0 type's call."""
        by_type: dict[str, tuple[list[int], list[Any]]] = {}
        arrays: dict[int, str] = {}
        for name, value in values.items():
            v = self.interface.variables[name]
            fmi_type = "Int64" if v.fmi_type == "Enumeration" else v.fmi_type
            if v.vr in self.interface.elements:
                vr, pos, size = self.interface.elements[v.vr]
                self._array_values(vr, size)[pos] = value
                arrays[vr] = fmi_type
                continue
            vrs, vals = by_type.setdefault(fmi_type, ([], []))
            vrs.append(v.vr)
            vals.append(value)
        for vr, fmi_type in arrays.items():
            vrs, vals = by_type.setdefault(fmi_type, ([], []))
            vrs.append(vr)
            vals.extend(self._arrays[vr])
        for fmi_type, (vrs, vals) in by_type.items():
            self._once(f"fmi3Set{fmi_type}", getattr(self._fmu, f"set{fmi_type}"), vrs, vals)

    # -- the per-step calls ----------------------------------------------------------------------
    def _whole(self, keys: list[int]) -> tuple[list[int], np.ndarray, np.ndarray] | None:
        """The arrays' whole values behind bound keys with array elements (None: all scalars).

        Returns the value references, a buffer of their values and each key's place in it.
        """
        elements = self.interface.elements
        if not any(k in elements for k in keys):
            return None
        vrs: list[int] = []
        offset: dict[int, int] = {}
        whole: list[float] = []
        for k in keys:
            vr, _, size = elements.get(k, (k, 0, 1))
            if vr not in offset:
                offset[vr] = len(whole)
                vrs.append(vr)
                whole.extend(self._array_values(vr, size) if k in elements else [0.0])
        where = [offset[elements.get(k, (k, 0, 1))[0]] + elements.get(k, (k, 0, 1))[1]
                 for k in keys]
        return vrs, np.array(whole, dtype=np.float64), np.array(where, dtype=np.intp)

    def bind(self, in_vrs: list[int], in_buf: np.ndarray, out_vrs: list[int],
             out_buf: np.ndarray) -> None:
        """Fix what :meth:`set_inputs` writes and :meth:`get_outputs` reads (as for FMI 2.0)."""
        self._n_in, self._n_out = len(in_vrs), len(out_vrs)
        self._in_buf, self._out_buf = in_buf, out_buf     # keep the memory alive
        self._binding = (list(in_vrs), list(out_vrs))
        self._bound_to = None

    def _calls(self) -> tuple[Callable[[], int] | None, Callable[[], int] | None]:
        """The bound set and get calls, made once the instance exists (and the binding)."""
        if self._bound_to != self._c:
            in_vrs, out_vrs = self._binding
            self._shim = self._shim_instance(in_vrs + out_vrs)
            self._set_call = self._bound("fmi3SetFloat64", in_vrs, self._in_buf, True)
            self._get_call = self._bound("fmi3GetFloat64", out_vrs, self._out_buf, False)
            self._bound_to = self._c
        return self._set_call, self._get_call

    def _shim_instance(self, keys: list[int]) -> Any:
        """The ``bp3_instance`` of the native shims for this instance, or None.

        None when the shims are unavailable (:func:`orchestration.cosim.native_steps.fmi3_shims`)
        or a bound key is an array element (those go through the arrays' whole values).
        """
        from . import native_steps  # deferred: numpy and the C loop, for a native plan only

        shims = native_steps.fmi3_shims()
        if shims is None or any(k in self.interface.elements for k in keys):
            self._shims = None
            return None
        self._shims = shims
        dll = self._fmu.dll

        def address(name: str) -> int:
            return int(ctypes.cast(dll[name], ctypes.c_void_p).value or 0)
        return native_steps.Bp3Instance(self._c, address("fmi3SetFloat64"),
                                        address("fmi3DoStep"), address("fmi3GetFloat64"), 0)

    def _bound(self, name: str, keys: list[int], buf: np.ndarray,
               setting: bool) -> Callable[[], int] | None:
        """The bound ``fmi3SetFloat64`` / ``fmi3GetFloat64`` of ``keys`` over ``buf``."""
        if not keys:
            return None
        if self._shim is not None:       # the native shim, as the native loop can call it
            vr_array = (ctypes.c_uint * len(keys))(*keys)
            setattr(self, f"_keep_{name}", vr_array)
            shim = self._shims[0 if setting else 2]
            return functools.partial(shim, ctypes.c_void_p(ctypes.addressof(self._shim)),
                                     ctypes.c_void_p(ctypes.addressof(vr_array)),
                                     ctypes.c_size_t(len(keys)), ctypes.c_void_p(buf.ctypes.data))
        fn = self._fmu.dll[name]
        fn.restype = ctypes.c_int
        c = ctypes.c_void_p(self._c)
        whole = self._whole(keys)
        vrs = keys if whole is None else whole[0]
        values = buf if whole is None else whole[1]
        vr_array = (ctypes.c_uint * len(vrs))(*vrs)
        call = functools.partial(fn, c, vr_array, ctypes.c_size_t(len(vrs)),
                                 ctypes.c_void_p(values.ctypes.data),
                                 ctypes.c_size_t(len(values)))
        setattr(self, f"_keep_{name}", (vr_array, values))
        if whole is None:
            return call
        where = whole[2]
        if setting:
            def set_whole() -> int:
                values[where] = buf
                return call()
            return set_whole

        def get_whole() -> int:
            s = call()
            np.take(values, where, out=buf)
            return s
        return get_whole

    def set_inputs(self) -> None:
        """fmi3SetFloat64 of the bound inputs from the input buffer."""
        set_call = self._calls()[0]
        if set_call is not None:
            s = set_call()
            if s > _OK_MAX:
                self._fail("fmi3SetFloat64", s)

    def do_step(self, t: float, h: float) -> None:
        """fmi3DoStep from ``t`` over ``h`` (s)."""
        s = self.hot_calls(ctypes.c_double(t))[1](h)()
        if s > _OK_MAX:
            self.call_failed("fmi3DoStep", s, t, h)

    def get_outputs(self) -> None:
        """fmi3GetFloat64 of the bound outputs into the output buffer."""
        get_call = self._calls()[1]
        if get_call is not None:
            s = get_call()
            if s > _OK_MAX:
                self._fail("fmi3GetFloat64", s)

    def hot_calls(self, clock: ctypes.c_double) -> tuple[
            Callable[[], int] | None, Callable[[float], Callable[[], int]],
            Callable[[], int] | None]:
        """``(set_inputs, step_over, get_outputs)`` for the stepping loop, as for FMI 2.0.

        ``step_over(h)()`` is ``fmi3DoStep`` from ``clock.value`` over ``h``; it returns Discard
        (2) when the FMU sets ``terminateSimulation`` with a lesser status.
        """
        set_call, get_call = self._calls()
        if self._shim is not None:
            shim_do = self._shims[1]
            component = ctypes.c_void_p(ctypes.addressof(self._shim))

            def step_natively(h: float) -> Callable[[], int]:
                return functools.partial(shim_do, component, clock, ctypes.c_double(h),
                                         ctypes.c_int(1))
            return set_call, step_natively, get_call
        do = self._fmu.dll["fmi3DoStep"]
        do.restype = ctypes.c_int
        c = ctypes.c_void_p(self._c)
        flags = (ctypes.c_bool(), ctypes.c_bool(), ctypes.c_bool(), ctypes.c_double())
        event, terminate, early, last = (ctypes.byref(f) for f in flags)

        def step_over(h: float) -> Callable[[], int]:
            call = functools.partial(do, c, clock, ctypes.c_double(h), ctypes.c_bool(True),
                                     event, terminate, early, last)

            def do_step() -> int:
                s = call()
                if flags[1].value and s <= _OK_MAX:
                    self._terminate_asked = True
                    return 2
                return s
            return do_step

        return set_call, step_over, get_call

    def call_failed(self, function: str, status: int, t: float | None = None,
                    h: float | None = None) -> None:
        """Raise the :class:`InstanceError` of a per-step call that returned ``status``.

        For ``fmi3DoStep``: from ``t`` over ``h``, and whether the FMU asked to terminate.
        """
        detail = f"step from t = {t:.9g} s over h = {h:.9g} s" if t is not None else ""
        if self._terminate_asked or (self._shim is not None and self._shim.terminate):
            detail += (" (the FMU set terminateSimulation: it asks the simulation to end)"
                       if detail else "the FMU set terminateSimulation")
        self._fail(function, status, detail)

