"""``BlockSlave``: a pythonfmu co-simulation slave over any ``components`` Block.

A subclass sets ``block_class`` and nothing else::

    class BiplanePlant(BlockSlave):
        block_class = Plant

The slave registers one FMI variable per signal element and per parameter element
(:func:`.variables.variable_specs`), keeps every value in one list indexed by value reference
(vectorised ``get_real`` / ``set_real``), and advances the block with
:class:`components.stepping.BlockStepper`, so the FMU and the bare component stepped the same way
give the same numbers.

Life cycle: the Block is built from the parameter values when entering and (if a parameter was
set since) when exiting initialisation mode. Outputs are computed lazily and always reflect the
current inputs (direct feedthrough); in initialisation mode they are the outputs the block will
have once initialised with the inputs set so far.

Model description (written at build time, :meth:`BlockSlave.to_xml`): inputs and parameters
carry ``min``/``max`` from the ranges declared in ``components`` (:mod:`.variables`); outputs whose
initial value depends on parameters, inputs or the start time are ``initial="calculated"`` and
listed in ``ModelStructure/InitialUnknowns`` with their dependencies, the others ``exact`` with
their start value (:mod:`.initial`); a ``DefaultExperiment`` gives the default scenario's
0..180 s at 1 ms.

Errors (measured with fmpy 0.3.32 and pythonfmu 0.7.0). A Python exception escaping any call
but instantiation becomes ``fmi2Fatal``: pythonfmu then releases the Python instance while the C
instance lives on, so any later call on it, ``fmi2FreeInstance`` included, touches freed memory.
So after instantiation no exception escapes:

* a bad parameter is logged with status ``fmi2Error`` (naming the FMU, the instance, the FMI
  variable, its value and its allowed range) when entering and exiting initialisation mode, an
  input outside its range (same message) when exiting it; the instance then refuses to run:
  every ``fmi2DoStep`` returns ``fmi2Discard`` with the message in the log, and all outputs are
  NaN. The instance stays valid for terminate and free.
* an input outside its range at a step, or any exception inside ``do_step``, is logged (with the
  traceback for an exception) and returns ``fmi2Discard``; the instance then refuses further
  steps (its state may be half-advanced) until an FMU state from before is restored;
* a failing get/set logs the traceback and returns NaN / ignores the value.

pythonfmu has no way for Python code to make a call return ``fmi2Error``, and it forwards log
messages only when the host asked for logging. The project's native loader (``fmus/native/``)
closes both gaps: it reads the instance's error state through the private status channel
:data:`STATUS_VR` and returns ``fmi2Error`` where the slave is in error.

At instantiation an exception is safe (the C instance is never created): a version-stamp
mismatch raises, so ``fmi2Instantiate`` returns NULL. The host's logger gets the message with
status ``fmi2Fatal`` only if logging is on; it is always written to stderr as well.
"""
from __future__ import annotations

import contextlib
import math
import pickle
import sys
import traceback
from pathlib import Path
from typing import Any, ClassVar, Iterator
from xml.etree.ElementTree import SubElement

from pythonfmu import Fmi2Slave
from pythonfmu.default_experiment import DefaultExperiment
from pythonfmu.enums import Fmi2Causality, Fmi2Initial, Fmi2Status, Fmi2Variability
from pythonfmu.variables import Boolean, String

import components
from components.parameters import in_range
from components.stepping import BlockStepper

from .initial import initial_analysis
from .stamp import STAMP_NAME, StampMismatch, check_stamp, read_stamp_file
from .variables import (BoundedInteger, UnitReal, VarSpec, params_from_values, unit_definitions,
                        variable_specs)

STATUS_VR = 2147483647
"""Value reference of the private status channel (INT32_MAX; not in the model description).

``fmi2GetInteger`` of this single value reference returns the instance's error state as an
``fmi2Status`` number: 0 (``fmi2OK``) while the instance is fine, 3 (``fmi2Error``) once it is in
error: a bad parameter, an initial input outside its range, a failed initialisation, or a failed
step. Answering logs nothing. The native loader (``fmus/native/biplane_fmu_loader.c``,
``BIPLANE_STATUS_VR``) asks after ``fmi2EnterInitializationMode``, ``fmi2ExitInitializationMode``
and any ``fmi2DoStep`` / ``fmi2SetReal`` that did not return OK, and returns ``fmi2Error`` to the
host when the answer is 3: pythonfmu itself gives Python no way to return ``fmi2Error``.
"""
STATUS_OK = 0
STATUS_ERROR = 3

#: The FMUs' ``DefaultExperiment``: the default scenario (``orchestration/scenarios/default.toml``).
DEFAULT_START_TIME = 0.0
DEFAULT_STOP_TIME = 180.0
DEFAULT_STEP_SIZE = 0.001

_BUILDING = False


@contextlib.contextmanager
def building() -> Iterator[None]:
    """Context of an FMU build.

    The builder instantiates the slave to write the model description, from a staging folder
    whose stamp may name other code than the one loaded; inside this context the stamp is not
    checked and errors raise (so a broken FMU is never written).
    """
    global _BUILDING
    previous, _BUILDING = _BUILDING, True
    try:
        yield
    finally:
        _BUILDING = previous


class InitializationError(RuntimeError):
    """The block could not be built or initialised (bad parameter, bad initial input)."""


def _first_line(text: str | None) -> str:
    for line in (text or "").strip().splitlines():
        if line.strip():
            return line.strip()
    return ""


def _signal_element(signals: Any, index: int) -> tuple[Any, int]:
    """The signal holding element ``index`` of the flat vector made of ``signals``, and the
    element's position in it."""
    for sig in signals:
        if index < sig.size:
            return sig, index
        index -= sig.size
    raise IndexError(index)


def resources_dir(resources: str | None) -> Path | None:
    """The resources folder from what pythonfmu passes (a path or a ``file:`` URI)."""
    if not resources:
        return None
    if resources.startswith("file:"):
        from urllib.parse import unquote, urlparse
        return Path(unquote(urlparse(resources).path))
    return Path(resources)


#: Extra references to the FMU scripts' module dicts (see ``BlockSlave.__init_subclass__``).
_HELD_MODULE_DICTS: list[dict] = []

_TYPES = {"Boolean": Boolean, "String": String}
_PLACEHOLDER = {"Real": math.nan, "Integer": 0, "Boolean": False, "String": ""}


class BlockSlave(Fmi2Slave):
    """FMI 2.0 co-simulation slave over the Block class ``block_class``."""

    #: The components Block this FMU wraps (set by each FMU script).
    block_class: ClassVar[type | None] = None

    def __init_subclass__(cls, **kwargs: Any):
        """Work around a reference-count bug of pythonfmu 0.7.0.

        For every instantiation, pythonfmu's C layer re-executes the FMU script in the module's
        namespace (so this hook runs once per instantiation) and then releases one reference to
        the module's ``__dict__`` it never owned. A script that defines no function holds no
        other reference, so the second instantiation in a process crashed (measured: "Failed to
        instantiate model", then a segmentation fault). One extra reference per execution of
        the script compensates (and leaks one reference per instance, which is harmless).
        """
        super().__init_subclass__(**kwargs)
        module = sys.modules.get(cls.__module__)
        if module is not None:
            _HELD_MODULE_DICTS.append(vars(module))

    def __init__(self, **kwargs: Any):
        super().__init__(**kwargs)
        cls = type(self).block_class
        if cls is None:
            raise TypeError(f"{type(self).__name__}: set block_class to a components Block")
        self.modelName = cls.model_name
        self.description = _first_line(cls.__doc__)
        self.version = components.__version__
        self.author = "biplane-cosim"
        self.default_experiment = DefaultExperiment(start_time=DEFAULT_START_TIME,
                                                    stop_time=DEFAULT_STOP_TIME,
                                                    step_size=DEFAULT_STEP_SIZE)
        if not _BUILDING:
            try:
                self._check_stamp()
            except Exception as e:
                self._fail_instantiation(e if isinstance(e, StampMismatch) else StampMismatch(
                    f"{self.modelName}: cannot check the build stamp: {e!r}"))
        self._error: str | None = None     # building / initialising the block failed
        self._step_error: str | None = None  # a step failed (the state may be half-advanced)
        self._logged: set[str] = set()
        self._mode = "instantiated"        # -> "initialization" -> "step"
        self._t0 = 0.0
        self._stepper: BlockStepper | None = None
        self._built_with: tuple | None = None
        self._needs_build = True
        self._stale = True

        self._specs: list[VarSpec] = variable_specs(cls)
        self._kinds = [s.kind for s in self._specs]
        self._values: list[Any] = [s.start for s in self._specs]
        self._n_u = sum(s.size for s in cls.inputs)
        self._n_y = sum(s.size for s in cls.outputs)
        self._y0 = self._n_u                      # first output value reference
        self._p0 = self._n_u + self._n_y          # first parameter value reference
        #: inputs with a declared range: (value reference, signal, element)
        self._bounded = [(s.vr, sig, i) for s in self._specs[:self._n_u]
                         for sig, i in [_signal_element(cls.inputs, s.index)] if sig.bounded()]
        self._bounds = [(vr, sig.bounds()) for vr, sig, _ in self._bounded]
        #: at build time, which outputs are calculated and what they depend on (.initial)
        self._initial = initial_analysis(cls) if _BUILDING else None
        for spec in self._specs:
            self.register_variable(self._make_variable(spec))

        self._ensure_block()
        if self._error is not None:           # the defaults must build
            self._fail_instantiation(InitializationError(self._error))
        self._refresh_outputs()

    def _fail_instantiation(self, error: Exception) -> None:
        """Raise ``error`` from ``__init__`` (fmi2Instantiate returns NULL); the FMI logger sees
        it only if logging is on, so it goes to stderr too."""
        print(f"[{self.modelName} '{self.instance_name}'] ERROR: {error}", file=sys.stderr,
              flush=True)
        raise error

    # -- errors ----------------------------------------------------------------------------------
    @property
    def _owner(self) -> str:
        """``BiplanePlant (instance 'plant')``: how every error message names this instance."""
        return f"{self.modelName} (instance '{self.instance_name}')"

    def _status(self) -> int:
        """The answer of the status channel :data:`STATUS_VR` (never logs, never raises)."""
        try:
            self._ensure_block()        # a parameter set since: its error counts now
            failed = self._error is not None or self._step_error is not None
        except Exception:
            failed = True
        return STATUS_ERROR if failed else STATUS_OK

    def _input_problems(self) -> str | None:
        """The inputs outside their declared ranges, as one message (None if all are inside)."""
        v = self._values
        problems = [sig.check(self._owner, i, v[vr]) for vr, sig, i in self._bounded
                    if not in_range(v[vr], sig.bounds())]
        return "; ".join(problems) if problems else None

    def _report(self, message: str, once: bool = False) -> None:
        """Log ``message`` with status error (``once``: only the first time)."""
        if once and message in self._logged:
            return
        self._logged.add(message)
        self.log(message, Fmi2Status.error)

    # -- variables -------------------------------------------------------------------------------
    def _make_variable(self, spec: VarSpec):
        vr = spec.vr

        def getter(vr: int = vr) -> Any:
            if self._stale and self._y0 <= vr < self._p0:
                self._refresh_outputs()
            return self._values[vr]

        def setter(value: Any, vr: int = vr) -> None:
            self._set_value(vr, value)

        common = dict(description=spec.description, getter=getter, setter=setter)
        if spec.causality == "input":
            return UnitReal(spec.name, unit=spec.unit, start=spec.start, minimum=spec.minimum,
                            maximum=spec.maximum, causality=Fmi2Causality.input,
                            variability=Fmi2Variability.continuous, **common)
        if spec.causality == "output":
            common["setter"] = None
            # exact (with the start value pythonfmu reads through get_real) only if the build's
            # analysis found no dependency; at run time the model description is not written
            exact = self._initial is not None and not self._initial.calculated(spec.index)
            return UnitReal(spec.name, unit=spec.unit, causality=Fmi2Causality.output,
                            variability=Fmi2Variability.continuous,
                            initial=Fmi2Initial.exact if exact else Fmi2Initial.calculated,
                            **common)
        if spec.kind == "Real":
            return UnitReal(spec.name, unit=spec.unit, minimum=spec.minimum,
                            maximum=spec.maximum, causality=Fmi2Causality.parameter,
                            variability=Fmi2Variability.fixed, **common)
        if spec.kind == "Integer":
            return BoundedInteger(spec.name, minimum=spec.minimum, maximum=spec.maximum,
                                  causality=Fmi2Causality.parameter,
                                  variability=Fmi2Variability.fixed, **common)
        return _TYPES[spec.kind](spec.name, causality=Fmi2Causality.parameter,
                                 variability=Fmi2Variability.fixed, **common)

    def get_real(self, vrs: list[int]) -> list[float]:
        try:
            if self._stale:
                self._refresh_outputs()
            v = self._values
            return [v[r] for r in vrs]
        except Exception:
            self._report(f"{self.modelName}: getReal{list(vrs)} failed:\n"
                         f"{traceback.format_exc()}")
            return [math.nan] * len(vrs)

    def set_real(self, vrs: list[int], values: list[float]) -> None:
        try:
            n_u, v, u = self._n_u, self._values, self._stepper.u
            for r, x in zip(vrs, values):
                if 0 <= r < n_u:
                    v[r] = x
                    u[r] = x
                else:
                    self._set_value(r, x, "Real")
            self._stale = True
        except Exception:
            self._report(f"{self.modelName}: setReal{list(vrs)} failed:\n"
                         f"{traceback.format_exc()}")

    def _get_typed(self, vrs: list[int], kind: str, conv: type) -> list[Any]:
        try:
            out = []
            for r in vrs:
                if self._kinds[r] != kind:
                    raise TypeError(f"variable {self._specs[r].name!r} (valueReference {r}) "
                                    f"is of type {self._kinds[r]}, not {kind}")
                out.append(conv(self._values[r]))
            return out
        except Exception as e:
            self._report(f"{self.modelName}: get{kind}{list(vrs)} failed: {e}")
            return [_PLACEHOLDER[kind]] * len(vrs)

    def _set_typed(self, vrs: list[int], values: list[Any], kind: str) -> None:
        try:
            for r, x in zip(vrs, values):
                self._set_value(r, x, kind)
        except Exception as e:
            self._report(f"{self.modelName}: set{kind}{list(vrs)} failed: {e}")

    def get_integer(self, vrs: list[int]) -> list[int]:
        if STATUS_VR in vrs:        # the private status channel (STATUS_VR)
            if len(vrs) == 1:
                return [self._status()]
            others = [r for r in vrs if r != STATUS_VR]
            values = iter(self._get_typed(others, "Integer", int))
            return [self._status() if r == STATUS_VR else next(values) for r in vrs]
        return self._get_typed(vrs, "Integer", int)

    def get_boolean(self, vrs: list[int]) -> list[bool]:
        return self._get_typed(vrs, "Boolean", bool)

    def get_string(self, vrs: list[int]) -> list[str]:
        return self._get_typed(vrs, "String", str)

    def set_integer(self, vrs: list[int], values: list[int]) -> None:
        self._set_typed(vrs, values, "Integer")

    def set_boolean(self, vrs: list[int], values: list[bool]) -> None:
        self._set_typed(vrs, values, "Boolean")

    def set_string(self, vrs: list[int], values: list[str]) -> None:
        self._set_typed(vrs, values, "String")

    def _set_value(self, vr: int, value: Any, kind: str | None = None) -> None:
        """Set one variable through the checked path (parameters, type checks)."""
        if not 0 <= vr < len(self._specs):
            raise IndexError(f"no variable with valueReference {vr}")
        spec = self._specs[vr]
        if kind is not None and spec.kind != kind:
            raise TypeError(f"variable {spec.name!r} (valueReference {vr}) is of type {spec.kind}, "
                            f"not {kind}")
        if spec.causality == "input":
            self._values[vr] = value
            self._stepper.u[vr] = value
            self._stale = True
        elif spec.causality == "output":
            raise TypeError(f"output {spec.name!r} cannot be set")
        elif self._mode == "step":
            raise TypeError(f"parameter {spec.name!r} is fixed after initialisation; the value "
                            f"{value!r} is ignored")
        else:
            self._values[vr] = value
            self._needs_build = True
            self._stale = True

    # -- building the block ----------------------------------------------------------------------
    def _param_values(self) -> tuple:
        return tuple(self._values[self._p0:])

    def _params(self) -> Any:
        """The Params dataclass from the parameter values set by the host."""
        return params_from_values(self.block_class, self._specs, self._values)

    def _ensure_block(self) -> None:
        """(Re)build the Block and its stepper if a parameter or the start time changed."""
        if not self._needs_build:
            return
        self._needs_build = False
        try:
            block = self.block_class(self._params())
        except Exception as e:  # ParameterError names the parameter, its value and its range
            self._error = f"{self._owner}: invalid parameters: {e}"
            self._stale = True
            return
        self._error = None
        stepper = BlockStepper(block, self._t0)
        stepper.u = [float(x) for x in self._values[:self._n_u]]
        self._stepper = stepper
        self._built_with = self._param_values()
        self._stale = True

    def _refresh_outputs(self) -> None:
        """Recompute all outputs from the stepper with the current inputs."""
        self._ensure_block()        # a parameter set since: outputs reflect it
        self._stale = False
        if self._error is not None:
            self._values[self._y0:self._p0] = [math.nan] * self._n_y
            return
        st = self._stepper
        try:
            y = st.current_outputs()
            self._values[self._y0:self._p0] = [float(a) for a in y]
        except Exception:
            if _BUILDING:       # the defaults must give finite start values
                raise
            self._report(f"{self.modelName}: cannot compute the outputs at t = {st.t!r} s; "
                         f"they are NaN:\n{traceback.format_exc()}")
            self._values[self._y0:self._p0] = [math.nan] * self._n_y

    # -- FMI life cycle --------------------------------------------------------------------------
    def setup_experiment(self, start_time: float, stop_time: float | None = None,
                         tolerance: float | None = None) -> None:
        if float(start_time) != self._t0:
            self._t0 = float(start_time)
            self._needs_build = True

    def enter_initialization_mode(self) -> None:
        self._mode = "initialization"
        self._ensure_block()
        if self._error is not None:
            self._report(self._error, once=True)

    def exit_initialization_mode(self) -> None:
        self._ensure_block()
        if self._error is None:
            self._error = self._input_problems()
        if self._error is None:
            try:
                self._stepper.initialize()
            except Exception:
                self._error = (f"{self._owner}: initialisation failed:\n"
                               f"{traceback.format_exc()}")
        if self._error is not None:
            self._report(self._error)
        self._mode = "step"
        self._stale = True

    def do_step(self, current_time: float, step_size: float) -> bool:
        try:
            if self._error is not None:
                self._report(f"{self._error}\n(the instance cannot step; fmi2Discard)")
                return False
            if self._step_error is not None:
                self._report(f"{self._step_error}\n(an earlier step failed: the instance cannot "
                             f"step until an FMU state from before is restored; fmi2Discard)")
                return False
            u = self._stepper.u
            for vr, bounds in self._bounds:
                if not in_range(u[vr], bounds):
                    self._step_error = (f"{self._input_problems()} (step from t = "
                                        f"{current_time!r} s)")
                    self._report(self._step_error)
                    return False
            self._stepper.step(current_time, step_size)
            self._stale = True
            return True
        except Exception:
            self._step_error = (f"{self._owner}: step at t = {current_time!r} s, h = "
                                f"{step_size!r} s failed:\n{traceback.format_exc()}")
            self._report(self._step_error)
            return False

    # -- FMU state -------------------------------------------------------------------------------
    def _get_fmu_state(self) -> dict[str, Any]:
        try:
            return {"model": self.modelName, "values": list(self._values), "t0": self._t0,
                    "mode": self._mode, "error": self._error, "step_error": self._step_error,
                    "stepper": self._stepper.get_state() if self._stepper else None}
        except Exception:
            self._report(f"{self.modelName}: getFMUstate failed:\n{traceback.format_exc()}")
            return {}

    def _set_fmu_state(self, state: dict[str, Any]) -> None:
        try:
            if state.get("model") != self.modelName:
                raise ValueError(f"the state is not a {self.modelName} state")
            self._values = list(state["values"])
            self._mode = state["mode"]
            if state["t0"] != self._t0 or self._param_values() != self._built_with:
                self._t0 = state["t0"]
                self._needs_build = True
                self._ensure_block()
            if state["stepper"] is not None and self._stepper is not None:
                self._stepper.set_state(state["stepper"])
                self._stepper.t0 = self._t0
            self._error = state["error"]
            self._step_error = state.get("step_error")
            self._stale = True
        except Exception:
            self._report(f"{self.modelName}: setFMUstate failed:\n{traceback.format_exc()}")

    @staticmethod
    def _fmu_state_to_bytes(state: dict[str, Any]) -> bytes:
        return pickle.dumps(state, protocol=4)

    @staticmethod
    def _fmu_state_from_bytes(state: bytes) -> dict[str, Any]:
        try:
            return pickle.loads(state)
        except Exception:
            return {}

    # -- version stamp ---------------------------------------------------------------------------
    def _check_stamp(self) -> None:
        res = resources_dir(self.resources)
        if res is None:
            raise StampMismatch(f"{self.modelName}: no resources folder given; cannot read "
                                f"the build stamp")
        check_stamp(read_stamp_file(res / STAMP_NAME), self.modelName)

    # -- model description -----------------------------------------------------------------------
    def to_xml(self, model_options: dict[str, str] = dict()):  # noqa: B006 (pythonfmu's signature)
        """pythonfmu's model description plus UnitDefinitions, output dependencies and
        ``InitialUnknowns``: the calculated outputs (found by perturbation at build time) with
        the inputs they depend on and every parameter, or no ``dependencies`` attribute for the
        direct-feedthrough ones (every known); :mod:`.initial` says how and why."""
        root = super().to_xml(model_options)
        units = {s.unit for s in self._specs if s.kind == "Real" and s.unit and s.unit != "-"}
        if units:
            pos = next(i for i, c in enumerate(root) if c.tag == "CoSimulation") + 1
            root.insert(pos, unit_definitions(units))
        feed = self.block_class.feedthrough_signals()
        names = [s.name for s in self.block_class.outputs for _ in range(s.size)]
        outputs = root.find("ModelStructure/Outputs")
        if outputs is not None:
            for unknown in outputs.findall("Unknown"):
                vr = int(unknown.get("index")) - 1
                if names[vr - self._y0] not in feed:
                    unknown.set("dependencies", "")
        initial = self._initial or initial_analysis(self.block_class)
        calculated = [i for i in range(self._n_y)       # as registered (all, outside a build)
                      if self.vars[self._y0 + i].initial == Fmi2Initial.calculated]
        if calculated:
            structure = root.find("ModelStructure")
            unknowns = SubElement(structure, "InitialUnknowns")   # after Outputs (no Derivatives)
            for i in calculated:           # ScalarVariable indices = value reference + 1
                attrib = {"index": str(self._y0 + i + 1)}
                deps = initial.dependencies(i)
                if deps is not None:           # None: every input and parameter
                    attrib["dependencies"] = " ".join(str(vr + 1) for vr in sorted(deps))
                SubElement(unknowns, "Unknown", attrib)
        return root
