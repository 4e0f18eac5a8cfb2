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

The FMI 2.0 state machine
-------------------------

The instance is in one of the co-simulation states of FMI 2.0 (section 4.2.4): *instantiated*,
*initializationMode*, *stepComplete*, *stepFailed*, *terminated* or *error*. A call the state
machine does not allow, or with a bad argument, is refused: it has no effect, returns
``fmi2Error`` with one log line (status Error) ``"<Model> (instance '<name>'): <function>
refused: <why>"``, and the instance enters the *error* state (FMI 2.0, section 2.1.3: after
fmi2Error the simulation cannot go on). The first cause is kept and named by every later refusal.

====================================  =========================================================
call or fault                         what the FMU does
====================================  =========================================================
fmi2Instantiate, GUID not this FMU's  NULL; log and stderr: the GUID given and the FMU's own
                                      (``resources/fmu_guid.txt``, written by the build, else
                                      ``modelDescription.xml``; neither: a warning, unchecked)
fmi2Instantiate, other build loaded   NULL; log and stderr: both versions (:mod:`.stamp`)
fmi2SetupExperiment                   only when *instantiated*; a start time that is not finite,
                                      a stop time before it or not finite, a tolerance that is
                                      negative or not finite: Error
fmi2EnterInitializationMode           only when *instantiated*; an invalid parameter: Error,
                                      naming the variable, its value and its range
fmi2ExitInitializationMode            only in *initializationMode*; an invalid parameter, an
                                      input outside its range or a failing initialisation: Error
fmi2DoStep                            only in *stepComplete*. Error: a step size that is not
                                      positive and finite; a currentCommunicationPoint that is
                                      not where the last step ended (the start time first, or
                                      the time of a restored state; tolerance 1e-9 relative to
                                      the time or the step), an input outside its declared
                                      range, an exception in the component (with the traceback)
fmi2SetReal                           when *instantiated* or in *initializationMode*: inputs and
                                      parameters; in *stepComplete*: inputs. Error: another state,
                                      an unknown value reference, a variable of another type, an
                                      output, a parameter after initialisation, NaN or infinity
fmi2SetInteger/Boolean/String         parameters, when *instantiated* or in
                                      *initializationMode*; the same refusals
fmi2GetReal/Integer/Boolean/String    from *initializationMode* on, also in *error* (values for
                                      diagnosis). Error: when *instantiated*, an unknown value
                                      reference, a variable of another type (the values are NaN,
                                      0, false, "")
fmi2GetInteger of :data:`STATUS_VR`   in every state: 0, or 3 while the instance is in error
fmi2Terminate                         after initialisation, also in *stepFailed* and *error*
                                      (the error stays), and before it (teardown after a failed
                                      set-up). Error: a second fmi2Terminate
fmi2Reset                             in every state: a new Python instance, *instantiated*
fmi2GetFMUstate, fmi2FreeFMUstate     in every state
fmi2SetFMUstate                       in every state; it restores the state's life-cycle state
                                      too (a state saved before an error leaves the error).
                                      Error: not a state of this FMU and build
fmi2SerializeFMUstate                 JSON, data only (:mod:`.state_format`); Error: a state
                                      holding data that is not plain
fmi2DeSerializeFMUstate               Error and no state: bytes that are not a state of this
                                      model and build (not JSON, e.g. a pickle: never executed;
                                      other format, version, model or build; malformed)
any call in *error*                   Error: "the instance is in error since: <first cause>",
                                      except the getters, the FMU state functions, fmi2Reset,
                                      fmi2Terminate and fmi2FreeInstance
KeyboardInterrupt inside a call       never fmi2Fatal; the call completes, and the host's Python
                                      gets the KeyboardInterrupt right after it (below)
====================================  =========================================================

A parameter value outside its range is accepted by the setter and refused when the block is
built (entering or exiting initialisation), with the variable, its value and its range; until
then :data:`STATUS_VR` reports it (3).

How fmi2Error reaches the host. pythonfmu 0.7 gives Python no way to return fmi2Error, and a
Python exception escaping any call but instantiation becomes fmi2Fatal (pythonfmu then releases
the Python instance while the C instance lives on, so any later call on it touches freed memory),
so no exception escapes a call. The project's native loader (``fmus/native/``) returns
``fmi2Error`` for every call during which the slave logged a message with status Error (it sees
every message: pythonfmu always logs to it), and asks :data:`STATUS_VR` after
``fmi2EnterInitializationMode``, ``fmi2ExitInitializationMode``, ``fmi2DeSerializeFMUstate``
(the class method that reads the bytes has no instance to report through: the instance reports
the rejection when asked) and a ``fmi2DoStep`` / ``fmi2SetReal`` that did not return OK. So a
refused call costs nothing on the path that succeeds. Through pythonfmu's library alone (no C
compiler at build time) the refusals are the same, but the calls return OK (``fmi2DoStep``:
Discard) with the log line.

Instantiation. The loader passes the host's GUID to the new instance with ``fmi2SetString`` of
:data:`STATUS_VR` (its first call, and again after ``fmi2Reset``); a GUID that is not the FMU's
own is logged and makes ``fmi2Instantiate`` return NULL. At
instantiation an exception is safe (the C instance is never created): a version-stamp mismatch
raises, so ``fmi2Instantiate`` returns NULL. The host's logger gets the message with status
``fmi2Fatal`` only if logging is on; it is always written to stderr as well.

Ctrl-C. In a Python host SIGINT runs the host's Python-level handler (by default: raise
KeyboardInterrupt) in the main thread at the next bytecode, which is inside the slave whenever
the host is in an FMU call (often the very first bytecode of the slave's method, before any
``try``); pythonfmu turns the exception into fmi2Fatal. Two layers prevent that:

* when the loader announces itself (in the main thread), the host's Python-level SIGINT
  handler, whatever it is, is wrapped (:func:`_deferring`): while a call into a slave runs (a
  frame of this module on the stack) the signal is only noted and the call completes normally;
  otherwise the host's handler runs as before. C-level dispositions (``SIG_DFL``, ``SIG_IGN``:
  a C host, or Python started by the loader) are left alone;
* every entry point also catches KeyboardInterrupt (a handler installed after the last
  instantiation, raising inside the slave): an idempotent call (getters, setters, set-up, FMU
  state) is done again, an interrupted ``fmi2DoStep`` is abandoned (fmi2Discard; the instance
  is in *stepFailed*: its state may be half-advanced, restore a state saved before, or
  terminate). Such a handler can still raise at the very first bytecode of a method, before its
  ``try``: that one would be fmi2Fatal (with the wrapped handler it cannot happen).

Either way, before returning, the call logs a message with the category
:data:`INTERRUPT_CATEGORY` (status OK), and the native loader, after the call has returned to
it, calls ``PyErr_SetInterrupt()``: the host's handler then runs at the host's next bytecode,
outside the FMU (with the default handler, a KeyboardInterrupt there; the project's master sets
its stop flag). In Python code calling a slave directly (no loader) the KeyboardInterrupt is
raised when the call has completed.
"""
from __future__ import annotations

import contextlib
import ctypes
import math
import operator
import signal
import sys
import threading
import traceback
import weakref
from abc import ABCMeta
from collections.abc import Iterator
from pathlib import Path
from typing import Any, ClassVar
from urllib.parse import unquote, urlparse
from xml.etree import ElementTree
from xml.etree.ElementTree import SubElement

from pythonfmu import Fmi2Slave
from pythonfmu.default_experiment import DefaultExperiment
from pythonfmu.enums import Fmi2Causality, Fmi2Initial, Fmi2Status, Fmi2Variability
from pythonfmu.variables import Boolean, String

import components
from components.parameters import in_range
from components.stepping import BlockStepper

from . import state_format
from .initial import initial_analysis
from .stamp import STAMP_NAME, StampMismatch, check_stamp, loaded_versions, read_stamp_file
from .state_format import StateFormatError
from .variables import (
    BoundedInteger,
    UnitReal,
    VarSpec,
    params_from_values,
    unit_definitions,
    variable_specs,
)

STATUS_VR = 2147483647
"""Value reference of the private status channel (INT32_MAX; not in the model description).

``fmi2GetInteger`` of this single value reference returns the instance's error state as an
``fmi2Status`` number: 0 (``fmi2OK``) while the instance is fine, 3 (``fmi2Error``) once it is in
error (a refused call, a failed initialisation or step) or while a parameter is invalid. It is
answered in every state and logs nothing (except a rejected ``fmi2DeSerializeFMUstate`` of this
thread not yet reported: see :meth:`BlockSlave._fmu_state_from_bytes`). The native loader
(``fmus/native/biplane_fmu_loader.c``, ``BIPLANE_STATUS_VR``) asks after
``fmi2EnterInitializationMode``, ``fmi2ExitInitializationMode``, ``fmi2DeSerializeFMUstate`` and
any ``fmi2DoStep`` / ``fmi2SetReal`` that did not return OK. ``fmi2SetString`` of it is how the
loader passes the host's GUID (once, right after instantiation).
"""
STATUS_OK = 0
STATUS_ERROR = 3

#: Log category of the message by which a call says "a KeyboardInterrupt arrived during me": the
#: native loader (``BIPLANE_INTERRUPT_CATEGORY``) then raises it again in the host's Python.
INTERRUPT_CATEGORY = "biplaneInterrupt"

#: The ``DefaultExperiment``: the default scenario (``orchestration/scenarios/default.toml``).
DEFAULT_START_TIME = 0.0
DEFAULT_STOP_TIME = 180.0
DEFAULT_STEP_SIZE = 0.001

# -- the FMI 2.0 co-simulation states --------------------------------------------------------------
INSTANTIATED = "instantiated"
INITIALIZATION = "initializationMode"
STEP_COMPLETE = "stepComplete"
STEP_FAILED = "stepFailed"
TERMINATED = "terminated"
ERROR = "error"
STATES = (INSTANTIATED, INITIALIZATION, STEP_COMPLETE, STEP_FAILED, TERMINATED, ERROR)
_SETTABLE = frozenset((INSTANTIATED, INITIALIZATION, STEP_COMPLETE))
#: How a refusal says where the instance is.
_WHERE = {INSTANTIATED: "before fmi2EnterInitializationMode",
          INITIALIZATION: "in initialisation mode",
          STEP_COMPLETE: "after initialisation",
          STEP_FAILED: "after an interrupted fmi2DoStep (the state may be half-advanced)",
          TERMINATED: "after fmi2Terminate"}
#: ... and when the call would have been allowed.
_WHEN = {"fmi2SetupExperiment": "only between fmi2Instantiate and fmi2EnterInitializationMode",
         "fmi2EnterInitializationMode": "only once, after fmi2Instantiate or fmi2Reset",
         "fmi2ExitInitializationMode": "only after fmi2EnterInitializationMode",
         "fmi2DoStep": "only after fmi2ExitInitializationMode and while the steps succeed",
         "fmi2SetReal": "before fmi2ExitInitializationMode, and for inputs while stepping",
         "fmi2SetInteger": "before fmi2ExitInitializationMode",
         "fmi2SetBoolean": "before fmi2ExitInitializationMode",
         "fmi2SetString": "before fmi2ExitInitializationMode",
         "fmi2GetReal": "from fmi2EnterInitializationMode on",
         "fmi2GetInteger": "from fmi2EnterInitializationMode on",
         "fmi2GetBoolean": "from fmi2EnterInitializationMode on",
         "fmi2GetString": "from fmi2EnterInitializationMode on",
         "fmi2Terminate": "once"}
#: Relative tolerance on a step's currentCommunicationPoint (masters that accumulate t += h
#: drift by ~1e-12 s per 1000 s at 1 ms; a time jump is at least a step).
TIME_TOLERANCE = 1e-9

_BUILDING = False
#: A SIGINT or KeyboardInterrupt caught inside slave code, not yet passed on (module-wide: the
#: signal handler and the class methods have no instance).
_PENDING_INTERRUPT = False
#: A native loader announced itself in this process (class methods catch KeyboardInterrupt).
_LOADER_SEEN = False
#: Rejections by ``_fmu_state_from_bytes`` (a class method) not yet reported, by thread.
_PENDING_REJECTIONS: dict[int, str] = {}


@contextlib.contextmanager
def building() -> Iterator[None]:
    """Context of an FMU build.

    The builder instantiates the slave to write the model description, from a staging folder
    whose stamp may name other code than the one loaded; inside this context the stamp is not
    checked, the life-cycle rules are off and errors raise (so a broken FMU is never written).
    """
    global _BUILDING
    previous, _BUILDING = _BUILDING, True
    try:
        yield
    finally:
        _BUILDING = previous


class InitializationError(RuntimeError):
    """The block could not be built or initialised (bad parameter, bad initial input)."""


class _Refused(Exception):
    """Raised inside a call to refuse it; the message says why."""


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
        return Path(unquote(urlparse(resources).path))
    return Path(resources)


#: The FMU's GUID, written into its ``resources/`` when the build writes the model description
#: (hosts such as fmpy's ``simulate_fmu`` extract only ``resources/`` and ``binaries/``).
GUID_NAME = "fmu_guid.txt"


def fmu_guid(resources: Path) -> tuple[str, Path]:
    """The FMU's own GUID and where it was read: ``resources/fmu_guid.txt``, else the
    ``modelDescription.xml`` beside ``resources`` (read at every instantiation: no cache that
    grows with the folders FMUs are extracted to); raises OSError or ValueError."""
    path = resources / GUID_NAME
    if path.is_file():
        guid = path.read_text(encoding="utf-8").strip()
    else:
        path = resources.parent / "modelDescription.xml"
        with open(path, "rb") as f:
            _event, element = next(iter(ElementTree.iterparse(f, events=("start",))))
        guid = element.get("guid") if element.tag == "fmiModelDescription" else None
    if not guid:
        raise ValueError(f"{path} holds no GUID")
    return guid, path


# -- Ctrl-C ---------------------------------------------------------------------------------------
def _note_interrupt() -> None:
    global _PENDING_INTERRUPT
    _PENDING_INTERRUPT = True


def _in_slave_call(frame: Any) -> bool:
    """Is a frame of this module on the stack (a call into a slave running)?"""
    while frame is not None:
        if frame.f_code.co_filename == _THIS_FILE:
            return True
        frame = frame.f_back
    return False


_THIS_FILE = _in_slave_call.__code__.co_filename


def _deferring(host_handler: Any) -> Any:
    """A SIGINT handler that runs ``host_handler`` (the one the host had), except while a call
    into a slave runs: then the signal is noted and passed on when the call has returned (the
    loader raises it again), so the host's handler runs outside the FMU."""
    def on_sigint(signum: int, frame: Any) -> Any:
        if _in_slave_call(frame):
            _note_interrupt()
            return None
        return host_handler(signum, frame)

    on_sigint.biplane_defers = host_handler      # type: ignore[attr-defined]
    return on_sigint


def _install_sigint_handler() -> None:
    """Make the host's Python-level SIGINT handler wait while a slave call runs (only from the
    main thread; C-level dispositions, SIG_DFL and SIG_IGN, are left alone)."""
    if threading.current_thread() is not threading.main_thread():
        return
    try:
        current = signal.getsignal(signal.SIGINT)
        if callable(current) and not hasattr(current, "biplane_defers"):
            signal.signal(signal.SIGINT, _deferring(current))
    except (ValueError, OSError, TypeError):
        pass


# -- pythonfmu's per-instantiation re-execution of the FMU script -------------------------------
try:
    _py_incref = ctypes.pythonapi.Py_IncRef
    _py_incref.argtypes = [ctypes.py_object]
    _py_incref.restype = None
except (AttributeError, OSError):      # no ctypes.pythonapi: hold references in a list
    _py_incref = None
#: Fallback holder of the compensating references (only without ``ctypes.pythonapi``).
_HELD_MODULE_DICTS: list[dict] = []


def _compensate_module_dict_release(namespace: dict) -> None:
    """One reference to a script's module dict that is never given back (see _SlaveMeta)."""
    if _py_incref is not None:
        _py_incref(namespace)
    else:
        _HELD_MODULE_DICTS.append(namespace)


def _same_class_body(existing: type, namespace: dict) -> bool:
    """Does ``namespace`` (a class body just executed) define exactly what ``existing`` holds?"""
    mine = vars(existing)
    try:
        return all(k in mine and (mine[k] is v or mine[k] == v)
                   for k, v in namespace.items() if k != "__qualname__")
    except Exception:
        return False


class _StandInMeta(type):
    """Metaclass of the stand-ins of :class:`_SlaveMeta`: a two-entry ``__mro__`` and a repr
    made once (pythonfmu keeps a copy of both per instantiation)."""

    @property
    def __mro__(cls) -> tuple:             # type: ignore[override]
        return cls.short_mro

    def __repr__(cls) -> str:
        return cls.repr_text


_STAND_INS: dict[type, type] = {}
#: What stands for ``Fmi2Slave`` in the stand-ins' ``__mro__`` (the same repr, made once).
_FMI2SLAVE_ENTRY = _StandInMeta("Fmi2Slave", (), {"__module__": Fmi2Slave.__module__})
_FMI2SLAVE_ENTRY.short_mro = (_FMI2SLAVE_ENTRY,)
_FMI2SLAVE_ENTRY.repr_text = type.__repr__(Fmi2Slave)


def _stand_in(real: type) -> type:
    """The class pythonfmu's ``findClass`` sees for ``real`` when it executes the script again
    (made once per FMU class): its ``__mro__`` is (itself, an entry whose repr is Fmi2Slave's),
    just what ``findClass`` looks for, and its name is the real class's, which ``findClass`` then
    takes from the module."""
    if real not in _STAND_INS:
        stand_in = _StandInMeta(real.__name__, (), {"__module__": real.__module__,
                                                    "__qualname__": real.__qualname__})
        stand_in.short_mro = (stand_in, _FMI2SLAVE_ENTRY)
        stand_in.repr_text = type.__repr__(real)
        _STAND_INS[real] = stand_in
    return _STAND_INS[real]


class _SlaveMeta(ABCMeta):
    """Metaclass of :class:`BlockSlave`: works around three defects of pythonfmu 0.7.0.

    For every instantiation pythonfmu's C layer executes the FMU script again in its module's
    namespace with fresh locals (``findClass``), walks the ``__mro__`` of every class it finds
    in those locals for ``Fmi2Slave``, takes the class of that name from the module (so always
    the class made at import), and

    * releases one reference to the module's ``__dict__`` it never owned: a script that defines
      no function holds no other reference, so the second instantiation in a process crashed
      (measured: "Failed to instantiate model", then a segmentation fault). Each execution of the
      class statement compensates with one reference that is never given back (``Py_IncRef``:
      nothing grows; the dict's reference count stays constant, measured by the tests);
    * never frees the list it makes of each ``__mro__``, nor the ``repr`` of each entry and its
      UTF-8 bytes: with a new class per execution, one class object and about 1 kB per
      instantiation stayed (measured);
    * so when the class statement runs again like that and defines exactly what the module's
      class holds, it gives a stand-in (:func:`_stand_in`, made once) instead of a new class:
      what pythonfmu keeps per instantiation is then a two-entry list and three small bytes
      objects (with the resources path it inserts into ``sys.path``: about 0.4 kB, measured by
      ``benchmarks/soak_fmus.py``).
    """

    def __new__(mcls, name: str, bases: tuple, namespace: dict, **kwargs: Any):
        module = sys.modules.get(namespace.get("__module__", ""))
        frame = sys._getframe(1)
        # executed in the namespace of the module imported under that name (pythonfmu's case)
        in_module = module is not None and frame.f_globals is vars(module)
        script_class = in_module and any(isinstance(b, _SlaveMeta) for b in bases)
        if script_class:
            _compensate_module_dict_release(vars(module))
            existing = getattr(module, name, None)
            if (isinstance(existing, mcls) and existing.__bases__ == bases
                    and existing.__qualname__ == namespace.get("__qualname__")
                    and _same_class_body(existing, namespace)
                    and frame.f_locals is not frame.f_globals):     # fresh locals: findClass
                return _stand_in(existing)
        return super().__new__(mcls, name, bases, namespace, **kwargs)


_TYPES = {"Boolean": Boolean, "String": String}
_PLACEHOLDER = {"Real": math.nan, "Integer": 0, "Boolean": False, "String": ""}
_PYTHON_TYPES = {"Real": float, "Integer": int, "Boolean": bool, "String": str}


class FmuState:
    """What ``fmi2GetFMUstate`` hands out: the slave's state as plain data, the build that made
    it, its owner (weakly, to report a serialisation problem) and its bytes once serialised."""

    __slots__ = ("identity", "data", "owner", "blob")

    def __init__(self, identity: dict[str, str], data: dict[str, Any], owner: Any = None):
        self.identity = identity
        self.data = data
        self.owner = owner
        self.blob: bytes | None = None


class RejectedState:
    """What ``fmi2DeSerializeFMUstate`` gives for bytes it rejects (the loader frees it and
    returns fmi2Error; ``fmi2SetFMUstate`` refuses it)."""

    __slots__ = ("reason",)

    def __init__(self, reason: str):
        self.reason = reason


class BlockSlave(Fmi2Slave, metaclass=_SlaveMeta):
    """FMI 2.0 co-simulation slave over the Block class ``block_class``."""

    #: The components Block this FMU wraps (set by each FMU script).
    block_class: ClassVar[type | None] = None

    def __init__(self, **kwargs: Any):
        for attempt in range(3):
            try:
                self._construct(**kwargs)
                return
            except KeyboardInterrupt:
                if _BUILDING or attempt == 2:
                    raise
                _note_interrupt()      # passed on by the first call (the loader's, or the next)

    def _construct(self, **kwargs: Any) -> None:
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
        self._loader = False               # a native loader announced itself (GUID passed)
        if not _BUILDING:
            try:
                self._check_stamp()
            except Exception as e:
                self._fail_instantiation(e if isinstance(e, StampMismatch) else StampMismatch(
                    f"{self.modelName}: cannot check the build stamp: {e!r}"))
            self._forget_sys_path_entry()
        self._identity = self._build_identity()
        self._error: str | None = None     # the block cannot be built (invalid parameters)
        self._cause: str | None = None     # why the instance is in the error state
        self._mode = INSTANTIATED
        self._terminated = False
        self._getters: dict[tuple, Any] = {}         # value references -> their getter
        self._input_keys: set[tuple] = set()         # value reference lists of inputs only
        self._t0 = 0.0
        self._stepper: BlockStepper | None = None
        self._built_with: tuple | None = None
        self._needs_build = True
        self._stale = True
        self._retrying = 0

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
        it only if logging is on, so it goes to stderr too. The resources folder pythonfmu put
        on ``sys.path`` goes too: left there, a later ``import components`` of this process or of
        a process it spawns (which inherits ``sys.path``) finds this FMU's copy first."""
        if not _BUILDING:
            self._forget_sys_path_entry()
        print(f"[{self.modelName} '{self.instance_name}'] ERROR: {error}", file=sys.stderr,
              flush=True)
        raise error

    def _forget_sys_path_entry(self) -> None:
        """Undo pythonfmu's ``sys.path.insert(0, resources)`` of every instantiation (one entry
        more per instantiation otherwise). Everything the FMU needs is imported by now (the stamp
        check imports all of ``components``); the next instantiation inserts it again first."""
        res = self.resources
        if res and res in sys.path:
            sys.path[:] = [p for p in sys.path if p != res]
            sys.path_importer_cache.pop(res, None)

    def _get_log_queue(self) -> list:
        return self.log_queue

    # -- errors ----------------------------------------------------------------------------------
    @property
    def _owner(self) -> str:
        """``BiplanePlant (instance 'plant')``: how every error message names this instance."""
        return f"{self.modelName} (instance '{self.instance_name}')"

    def _fail(self, message: str) -> bool:
        """Log ``message`` (status Error) and enter the error state (keeping the first cause);
        returns False (what a failed fmi2DoStep returns to pythonfmu)."""
        if self._mode != ERROR:
            self._mode, self._cause = ERROR, message
        self.log(message, Fmi2Status.error)
        return False

    def _refuse(self, call: str, why: Any) -> bool:
        """Refuse the current call ``call``: see :meth:`_fail`."""
        return self._fail(f"{self._owner}: {call} refused: {why}")

    def _not_now(self, call: str) -> str:
        """Why ``call`` is not allowed in the current state."""
        if self._mode == ERROR:
            return (f"the instance is in error since: {_first_line(self._cause)} (after "
                    f"fmi2Error only the getters, the FMU state functions, fmi2Reset, "
                    f"fmi2Terminate and fmi2FreeInstance are allowed)")
        return f"called {_WHERE[self._mode]}; {call} is allowed {_WHEN[call]}"

    def _status(self) -> int:
        """The answer of the status channel :data:`STATUS_VR` (never raises)."""
        try:
            rejected = _PENDING_REJECTIONS.pop(threading.get_ident(), None)
            if rejected is not None:
                self._refuse("fmi2DeSerializeFMUstate", rejected)
            self._ensure_block()        # a parameter set since: its error counts now
            failed = self._error is not None or self._mode == ERROR
        except Exception:
            failed = True
        return STATUS_ERROR if failed else STATUS_OK

    def _input_problems(self) -> str | None:
        """The inputs outside their declared ranges, as one message (None if all are inside)."""
        v = self._values
        problems = [sig.check(self._owner, i, v[vr]) for vr, sig, i in self._bounded
                    if not in_range(v[vr], sig.bounds())]
        return "; ".join(problems) if problems else None

    # -- interrupts ------------------------------------------------------------------------------
    def _pass_on_interrupt(self, call: str) -> None:
        """A KeyboardInterrupt arrived during ``call``, which has completed: hand it to the host
        (the loader raises it again when the call has returned; without a loader, here)."""
        global _PENDING_INTERRUPT
        _PENDING_INTERRUPT = False
        if not self._loader:
            raise KeyboardInterrupt
        try:
            self.log(f"{self._owner}: {call}: a KeyboardInterrupt (Ctrl-C) arrived during the "
                     f"call; the call completed (see above if it failed) and the interrupt is "
                     f"passed on to the host", Fmi2Status.ok, INTERRUPT_CATEGORY)
        except KeyboardInterrupt:
            _note_interrupt()

    def _interrupted_after_the_work(self) -> None:
        """A KeyboardInterrupt arrived when the call had done its work: note it."""
        if not self._loader:
            raise KeyboardInterrupt
        _note_interrupt()

    def _again(self, call: str, method: Any, *args: Any) -> Any:
        """After a KeyboardInterrupt inside the idempotent ``method``: note it and call it again
        (at most twice); without a loader it is raised as it is."""
        if not self._loader:
            raise KeyboardInterrupt
        _note_interrupt()
        if self._retrying >= 2:
            self._retrying = 0
            self._refuse(call, "interrupted three times by KeyboardInterrupt")
            return None
        self._retrying += 1
        try:
            return method(*args)
        finally:
            self._retrying = 0

    # -- variables -------------------------------------------------------------------------------
    def _make_variable(self, spec: VarSpec):
        # pythonfmu wants a getter and a setter per variable (get_real etc. are overridden, so
        # only Fmi2Slave's defaults would call them); they hold the slave weakly, so that no
        # reference cycle keeps a freed instance alive until the cyclic collector comes by
        vr, slave = spec.vr, weakref.ref(self)

        def getter(vr: int = vr) -> Any:
            return slave().get_real([vr])[0] if spec.kind == "Real" else slave()._values[vr]

        def setter(value: Any, vr: int = vr) -> None:
            slave()._set_value(vr, value, spec.kind)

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

    def _check_vrs(self, vrs: list[int], kind: str) -> None:
        """Refuse value references that are unknown or of another type than ``kind``."""
        n = len(self._specs)
        for r in vrs:
            if not 0 <= r < n:
                raise _Refused(f"no variable has the valueReference {r & 0xFFFFFFFF} "
                               f"({self.modelName} has 0 .. {n - 1})")
            if self._kinds[r] != kind:
                raise _Refused(f"variable {self._specs[r].name!r} (valueReference {r}) is of "
                               f"type {self._kinds[r]}, not {kind}")

    def _real_getter(self, key: tuple) -> Any:
        """A function of the value list giving the values of the Real variables ``key`` (value
        references, checked once per distinct list; raises _Refused)."""
        self._check_vrs(key, "Real")
        if len(self._getters) >= 64:
            self._getters.clear()
        if len(key) == 1:
            r = key[0]
            getter = lambda v: (v[r],)                 # noqa: E731
        else:
            getter = operator.itemgetter(*key) if key else (lambda v: ())
        self._getters[key] = getter
        return getter

    def get_real(self, vrs: list[int]) -> list[float]:
        try:
            if self._mode is INSTANTIATED and not _BUILDING:
                raise _Refused(self._not_now("fmi2GetReal"))
            key = tuple(vrs)
            getter = self._getters.get(key) or self._real_getter(key)
            if self._stale:
                self._refresh_outputs()
            values = list(getter(self._values))
        except _Refused as e:
            self._refuse("fmi2GetReal", e)
            values = [math.nan] * len(vrs)
        except KeyboardInterrupt:
            values = self._again("fmi2GetReal", self.get_real, vrs) or [math.nan] * len(vrs)
        except Exception:
            self._fail(f"{self._owner}: fmi2GetReal{list(vrs)} failed:\n"
                       f"{traceback.format_exc()}")
            values = [math.nan] * len(vrs)
        if _PENDING_INTERRUPT:
            self._pass_on_interrupt("fmi2GetReal")
        return values

    def set_real(self, vrs: list[int], values: list[float]) -> None:
        try:
            mode = self._mode
            if mode not in _SETTABLE:
                raise _Refused(self._not_now("fmi2SetReal"))
            total = sum(values)
            if total - total != 0.0:                 # NaN or infinity somewhere (or overflow)
                self._refuse_non_finite(vrs, values)
            key = tuple(vrs)
            if key in self._input_keys:              # only inputs (checked before): fast path
                v, u = self._values, self._stepper.u
                for r, x in zip(key, values):
                    v[r] = x
                    u[r] = x
            else:
                self._check_vrs(key, "Real")
                for r, x in zip(key, values):
                    self._set_value(r, x, "Real")
                if all(r < self._n_u for r in key):
                    if len(self._input_keys) >= 64:
                        self._input_keys.clear()
                    self._input_keys.add(key)
            self._stale = True
        except _Refused as e:
            self._refuse("fmi2SetReal", e)
        except KeyboardInterrupt:
            self._again("fmi2SetReal", self.set_real, vrs, values)
        except Exception:
            self._fail(f"{self._owner}: fmi2SetReal{list(vrs)} failed:\n"
                       f"{traceback.format_exc()}")
        if _PENDING_INTERRUPT:
            self._pass_on_interrupt("fmi2SetReal")

    def _refuse_non_finite(self, vrs: list[int], values: list[float]) -> None:
        bad = []
        for r, x in zip(vrs, values):
            if not math.isfinite(x):
                spec = self._specs[r] if 0 <= r < len(self._specs) else None
                what = (f"{spec.causality} {spec.name!r} (valueReference {r})" if spec
                        else f"valueReference {r & 0xFFFFFFFF}")
                bad.append(f"{what} = {x!r}" + (f" {spec.unit}" if spec and spec.unit else ""))
        if bad:
            raise _Refused(f"{', '.join(bad)}: not a finite number")

    def _get_typed(self, call: str, vrs: list[int], kind: str, conv: type) -> list[Any]:
        try:
            if self._mode is INSTANTIATED and not _BUILDING:
                raise _Refused(self._not_now(call))
            self._check_vrs(vrs, kind)
            out = [conv(self._values[r]) for r in vrs]
        except _Refused as e:
            self._refuse(call, e)
            out = [_PLACEHOLDER[kind]] * len(vrs)
        except KeyboardInterrupt:
            out = self._again(call, self._get_typed, call, vrs, kind, conv)
            out = out if out is not None else [_PLACEHOLDER[kind]] * len(vrs)
        except Exception:
            self._fail(f"{self._owner}: {call}{list(vrs)} failed:\n{traceback.format_exc()}")
            out = [_PLACEHOLDER[kind]] * len(vrs)
        if _PENDING_INTERRUPT:
            self._pass_on_interrupt(call)
        return out

    def _set_typed(self, call: str, vrs: list[int], values: list[Any], kind: str) -> None:
        try:
            if self._mode not in _SETTABLE:
                raise _Refused(self._not_now(call))
            self._check_vrs(vrs, kind)
            for r, x in zip(vrs, values):
                self._set_value(r, x, kind)
        except _Refused as e:
            self._refuse(call, e)
        except KeyboardInterrupt:
            self._again(call, self._set_typed, call, vrs, values, kind)
        except Exception:
            self._fail(f"{self._owner}: {call}{list(vrs)} failed:\n{traceback.format_exc()}")
        if _PENDING_INTERRUPT:
            self._pass_on_interrupt(call)

    def get_integer(self, vrs: list[int]) -> list[int]:
        if STATUS_VR in vrs:        # the private status channel: every state, never refused
            try:
                status = self._status()
                others = [r for r in vrs if r != STATUS_VR]
                values = iter(self._get_typed("fmi2GetInteger", others, "Integer", int)
                              if others else [])
                out = [status if r == STATUS_VR else next(values) for r in vrs]
            except KeyboardInterrupt:
                out = self._again("fmi2GetInteger", self.get_integer, vrs) or [STATUS_ERROR]
            if _PENDING_INTERRUPT:
                self._pass_on_interrupt("fmi2GetInteger")
            return out
        return self._get_typed("fmi2GetInteger", vrs, "Integer", int)

    def get_boolean(self, vrs: list[int]) -> list[bool]:
        return self._get_typed("fmi2GetBoolean", vrs, "Boolean", bool)

    def get_string(self, vrs: list[int]) -> list[str]:
        return self._get_typed("fmi2GetString", vrs, "String", str)

    def set_integer(self, vrs: list[int], values: list[int]) -> None:
        self._set_typed("fmi2SetInteger", vrs, values, "Integer")

    def set_boolean(self, vrs: list[int], values: list[bool]) -> None:
        self._set_typed("fmi2SetBoolean", vrs, values, "Boolean")

    def set_string(self, vrs: list[int], values: list[str]) -> None:
        if len(vrs) == 1 and vrs[0] == STATUS_VR and not self._loader:
            self._loader_announces(values[0])
            return
        self._set_typed("fmi2SetString", vrs, values, "String")

    def _set_value(self, vr: int, value: Any, kind: str) -> None:
        """Set one variable through the checked path; raises _Refused saying why not."""
        if not 0 <= vr < len(self._specs):
            raise _Refused(f"no variable has the valueReference {vr & 0xFFFFFFFF} "
                           f"({self.modelName} has 0 .. {len(self._specs) - 1})")
        spec = self._specs[vr]
        if spec.kind != kind:
            raise _Refused(f"variable {spec.name!r} (valueReference {vr}) is of type "
                           f"{spec.kind}, not {kind}")
        if spec.causality == "input":
            self._values[vr] = value
            self._stepper.u[vr] = value
            self._stale = True
        elif spec.causality == "output":
            raise _Refused(f"output {spec.name!r} (valueReference {vr}) cannot be set")
        elif self._mode == STEP_COMPLETE:
            raise _Refused(f"parameter {spec.name!r} is fixed after initialisation; the value "
                           f"{value!r} is ignored")
        else:
            self._values[vr] = value
            self._needs_build = True
            self._stale = True

    # -- the loader's announcement ---------------------------------------------------------------
    def _loader_announces(self, guid: str) -> None:
        """The native loader's first call: the host's GUID (checked against the FMU's own)."""
        global _LOADER_SEEN
        try:
            self._loader = _LOADER_SEEN = True
            _install_sigint_handler()
            res = resources_dir(self.resources)
            try:
                own, source = fmu_guid(res) if res is not None else (None, None)
            except (OSError, ValueError) as e:
                own = source = None
                self.log(f"{self._owner}: cannot read the FMU's own GUID to check the host's "
                         f"({e})", Fmi2Status.warning)
            if own is not None and guid != own:
                message = (f"{self._owner}: fmi2Instantiate refused: the GUID {guid!r} given by "
                           f"the host is not this FMU's GUID {own!r} ({source}); the host read "
                           f"the model description of another FMU or of another build of this "
                           f"one")
                print(f"[{self.modelName} '{self.instance_name}'] ERROR: {message}",
                      file=sys.stderr, flush=True)
                self._fail(message)
        except KeyboardInterrupt:
            _note_interrupt()
        except Exception:
            self._fail(f"{self._owner}: fmi2Instantiate failed:\n{traceback.format_exc()}")
        if _PENDING_INTERRUPT:
            self._pass_on_interrupt("fmi2Instantiate")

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
        try:
            block = self.block_class(self._params())
        except Exception as e:  # ParameterError names the parameter, its value and its range
            self._needs_build = False
            self._error = f"{self._owner}: invalid parameters: {e}"
            self._stale = True
            return
        stepper = BlockStepper(block, self._t0)
        stepper.u = [float(x) for x in self._values[:self._n_u]]
        self._stepper = stepper
        self._built_with = self._param_values()
        self._error = None
        self._needs_build = False
        self._stale = True

    def _refresh_outputs(self) -> None:
        """Recompute all outputs from the stepper with the current inputs."""
        self._ensure_block()        # a parameter set since: outputs reflect it
        if self._error is not None:
            self._values[self._y0:self._p0] = [math.nan] * self._n_y
            self._stale = False
            return
        st = self._stepper
        try:
            y = st.current_outputs()
            self._values[self._y0:self._p0] = [float(a) for a in y]
        except Exception:
            if _BUILDING:       # the defaults must give finite start values
                raise
            self._fail(f"{self._owner}: cannot compute the outputs at t = {st.t!r} s; they are "
                       f"NaN:\n{traceback.format_exc()}")
            self._values[self._y0:self._p0] = [math.nan] * self._n_y
        self._stale = False

    # -- FMI life cycle --------------------------------------------------------------------------
    def setup_experiment(self, start_time: float, stop_time: float | None = None,
                         tolerance: float | None = None) -> None:
        call = "fmi2SetupExperiment"
        try:
            if self._mode is not INSTANTIATED:
                raise _Refused(self._not_now(call))
            start = float(start_time)
            if not math.isfinite(start):
                raise _Refused(f"the start time {start_time!r} s is not finite")
            if stop_time is not None and not (math.isfinite(stop_time) and stop_time >= start):
                raise _Refused(f"the stop time {stop_time!r} s is not a finite time at or after "
                               f"the start time {start!r} s")
            if tolerance is not None and not (math.isfinite(tolerance) and tolerance >= 0.0):
                raise _Refused(f"the tolerance {tolerance!r} is not a finite number >= 0")
            if start != self._t0:
                self._t0 = start
                self._needs_build = True
        except _Refused as e:
            self._refuse(call, e)
        except KeyboardInterrupt:
            self._again(call, self.setup_experiment, start_time, stop_time, tolerance)
        except Exception:
            self._fail(f"{self._owner}: {call} failed:\n{traceback.format_exc()}")
        if _PENDING_INTERRUPT:
            self._pass_on_interrupt(call)

    def enter_initialization_mode(self) -> None:
        call = "fmi2EnterInitializationMode"
        try:
            if self._mode is not INSTANTIATED:
                raise _Refused(self._not_now(call))
            self._ensure_block()
            if self._error is not None:
                self._fail(self._error)
            else:
                self._mode = INITIALIZATION
        except _Refused as e:
            self._refuse(call, e)
        except KeyboardInterrupt:
            if self._mode is INSTANTIATED:
                self._again(call, self.enter_initialization_mode)
            else:
                self._interrupted_after_the_work()
        except Exception:
            self._fail(f"{self._owner}: {call} failed:\n{traceback.format_exc()}")
        if _PENDING_INTERRUPT:
            self._pass_on_interrupt(call)

    def exit_initialization_mode(self) -> None:
        call = "fmi2ExitInitializationMode"
        try:
            if self._mode is not INITIALIZATION:
                raise _Refused(self._not_now(call))
            self._ensure_block()
            problem = self._error or self._input_problems()
            if problem is None:
                try:
                    self._stepper.initialize()
                except Exception:
                    problem = (f"{self._owner}: initialisation failed:\n"
                               f"{traceback.format_exc()}")
            if problem is not None:
                self._fail(problem)
            else:
                self._mode = STEP_COMPLETE
            self._stale = True
        except _Refused as e:
            self._refuse(call, e)
        except KeyboardInterrupt:
            if self._mode is INITIALIZATION:
                self._needs_build = True        # start again from a fresh block
                self._again(call, self.exit_initialization_mode)
            else:
                self._interrupted_after_the_work()
        except Exception:
            self._fail(f"{self._owner}: {call} failed:\n{traceback.format_exc()}")
        if _PENDING_INTERRUPT:
            self._pass_on_interrupt(call)

    def do_step(self, current_time: float, step_size: float) -> bool:
        try:
            if self._mode is not STEP_COMPLETE:
                raise _Refused(self._not_now("fmi2DoStep"))
            st = self._stepper
            if not 0.0 < step_size < math.inf:
                raise _Refused(f"the step size {step_size!r} s is not positive and finite")
            if current_time != st.t and not (abs(current_time - st.t)
                                             <= TIME_TOLERANCE * max(abs(st.t), step_size)):
                raise _Refused(f"the step starts at t = {current_time!r} s, but the instance "
                               f"is at t = {st.t!r} s (the end of the last step, the start "
                               f"time, or the time of the restored FMU state); this FMU "
                               f"steps on from where it is, it cannot jump in time")
            u = st.u
            for vr, bounds in self._bounds:
                if not in_range(u[vr], bounds):
                    return self._step_refused(current_time)
            st.step(current_time, step_size)
            self._stale = True
            ok = True
        except _Refused as e:
            ok = self._refuse("fmi2DoStep", e)
        except KeyboardInterrupt:
            if not self._loader:
                raise
            _note_interrupt()
            self._mode = STEP_FAILED
            self._cause = (f"{self._owner}: the step from t = {current_time!r} s was "
                           f"interrupted by KeyboardInterrupt")
            self._stale = True
            ok = False
        except Exception:
            ok = self._fail(f"{self._owner}: step at t = {current_time!r} s, h = "
                            f"{step_size!r} s failed:\n{traceback.format_exc()}")
        if _PENDING_INTERRUPT:
            self._pass_on_interrupt("fmi2DoStep")
        return ok

    def _step_refused(self, current_time: float) -> bool:
        ok = self._fail(f"{self._input_problems()} (step from t = {current_time!r} s)")
        if _PENDING_INTERRUPT:
            self._pass_on_interrupt("fmi2DoStep")
        return ok

    def terminate(self) -> None:
        call = "fmi2Terminate"
        try:
            if self._terminated:
                raise _Refused("the instance is already terminated; fmi2Terminate is allowed "
                               "once")
            self._terminated = True
            if self._mode != ERROR:
                self._mode = TERMINATED
        except _Refused as e:
            self._refuse(call, e)
        except KeyboardInterrupt:
            if self._terminated:
                self._interrupted_after_the_work()
            else:
                self._again(call, self.terminate)
        if _PENDING_INTERRUPT:
            self._pass_on_interrupt(call)

    # -- FMU state -------------------------------------------------------------------------------
    def _build_identity(self) -> dict[str, str]:
        return self._class_identity()

    @classmethod
    def _class_identity(cls) -> dict[str, str]:
        """What a serialised state must carry to be read by this FMU (:mod:`.state_format`)."""
        loaded = loaded_versions()
        return {"model": cls.block_class.model_name,
                "components_version": loaded["components_version"],
                "components_digest": loaded["components_digest"],
                "support_digest": loaded["support_digest"]}

    def _state_data(self) -> dict[str, Any]:
        return {"values": list(self._values), "t0": self._t0, "mode": self._mode,
                "terminated": self._terminated, "cause": self._cause, "error": self._error,
                "stepper": self._stepper.get_state() if self._stepper else None}

    def _get_fmu_state(self) -> Any:
        call = "fmi2GetFMUstate"
        try:
            state = FmuState(self._identity, self._state_data(), weakref.ref(self))
        except KeyboardInterrupt:
            state = self._again(call, self._get_fmu_state)
        except Exception:
            self._fail(f"{self._owner}: {call} failed:\n{traceback.format_exc()}")
            state = RejectedState("fmi2GetFMUstate failed")
        if _PENDING_INTERRUPT:
            self._pass_on_interrupt(call)
        return state

    def _set_fmu_state(self, state: Any) -> None:
        call = "fmi2SetFMUstate"
        try:
            if isinstance(state, RejectedState):
                raise _Refused(f"the state was rejected when it was made: {state.reason}")
            if not isinstance(state, FmuState):
                raise _Refused(f"a {type(state).__name__} is not an FMU state of this FMU")
            if state.identity != self._identity:
                raise _Refused(f"the state is one of {state.identity.get('model')!r} (build "
                               f"{state.identity}), not of this FMU (build {self._identity})")
            self._restore(state.data)
        except _Refused as e:
            self._refuse(call, e)
        except KeyboardInterrupt:
            self._again(call, self._set_fmu_state, state)
        except Exception:
            self._fail(f"{self._owner}: {call} failed:\n{traceback.format_exc()}")
        if _PENDING_INTERRUPT:
            self._pass_on_interrupt(call)

    def _restore(self, data: dict[str, Any]) -> None:
        """Take the state ``data``, all or nothing (raises _Refused if it does not fit)."""
        saved = (self._state_data(), self._stepper, self._built_with, self._needs_build)
        try:
            self._values = list(data["values"])
            if data["t0"] != self._t0 or self._param_values() != self._built_with:
                self._t0 = data["t0"]
                self._needs_build = True
                self._ensure_block()
            if data["stepper"] is not None and self._stepper is not None:
                self._stepper.set_state(data["stepper"])
                self._stepper.t0 = self._t0
            self._error, self._cause = data["error"], data["cause"]
            self._mode = STATES[STATES.index(data["mode"])]      # the module's own string
            self._terminated = data["terminated"]
            self._stale = True
        except BaseException as e:
            old, self._stepper, self._built_with, self._needs_build = saved
            self._values, self._t0 = old["values"], old["t0"]
            self._error, self._cause = old["error"], old["cause"]
            self._mode, self._terminated = old["mode"], old["terminated"]
            if old["stepper"] is not None and self._stepper is not None:
                self._stepper.set_state(old["stepper"])
            self._stale = True
            if isinstance(e, Exception):
                raise _Refused(f"the state does not fit this instance: {e!r}") from None
            raise

    @classmethod
    def _check_state_data(cls, data: Any) -> None:
        """Raise _Refused unless ``data`` has the shape of this FMU's state."""
        specs = variable_specs(cls.block_class)
        expect = {"values": list, "t0": float, "mode": str, "terminated": bool,
                  "cause": (str, type(None)), "error": (str, type(None)),
                  "stepper": (dict, type(None))}
        if not isinstance(data, dict) or set(data) != set(expect):
            keys = sorted(data) if isinstance(data, dict) else type(data).__name__
            raise _Refused(f"the state holds {keys}, not the fields {sorted(expect)}")
        for key, kind in expect.items():
            if not isinstance(data[key], kind) or (kind is float and type(data[key]) is bool):
                raise _Refused(f"the state's {key!r} is {data[key]!r}")
        if data["mode"] not in STATES:
            raise _Refused(f"the state's life-cycle state {data['mode']!r} is not one of "
                           f"{list(STATES)}")
        values = data["values"]
        if len(values) != len(specs):
            raise _Refused(f"the state has {len(values)} variable values; "
                           f"{cls.block_class.model_name} has {len(specs)}")
        for spec, value in zip(specs, values):
            want = _PYTHON_TYPES[spec.kind]
            if type(value) is not want and not (want is float and type(value) is int):
                raise _Refused(f"the state's value of {spec.name!r} is {value!r}, not of type "
                               f"{spec.kind}")

    @classmethod
    def _fmu_state_to_bytes(cls, state: Any) -> bytes:
        try:
            if not isinstance(state, FmuState):
                return b""
            if state.blob is None:
                state.blob = state_format.dumps(state.identity, state.data)
            return state.blob
        except KeyboardInterrupt:
            if not _LOADER_SEEN:
                raise
            _note_interrupt()
            return cls._fmu_state_to_bytes(state)
        except Exception as e:
            owner = state.owner() if isinstance(state, FmuState) and state.owner else None
            if owner is not None:
                owner._refuse("fmi2SerializeFMUstate", f"the state cannot be serialised: {e}")
            return b""

    @classmethod
    def _fmu_state_from_bytes(cls, blob: bytes) -> Any:
        """The state in ``blob`` (:mod:`.state_format`), or a :class:`RejectedState` whose
        reason the instance reports at the loader's next :data:`STATUS_VR` query."""
        identity = cls._class_identity()
        try:
            data = state_format.loads(blob, identity)
            cls._check_state_data(data)
            return FmuState(identity, data)
        except KeyboardInterrupt:
            if not _LOADER_SEEN:
                raise
            _note_interrupt()
            return cls._fmu_state_from_bytes(blob)
        except Exception as e:
            reason = (str(e) if isinstance(e, (StateFormatError, _Refused)) else
                      f"cannot read the state: {e!r}")
            _PENDING_REJECTIONS[threading.get_ident()] = reason
            return RejectedState(reason)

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
        res = resources_dir(self.resources)
        if _BUILDING and res is not None and res.is_dir():   # the builder's resources folder
            (res / GUID_NAME).write_text(root.get("guid") + "\n", encoding="utf-8")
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
