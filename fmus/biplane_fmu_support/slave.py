"""``BlockSlave``: a pythonfmu co-simulation slave over any ``components`` Block.

A subclass sets ``block_class`` and nothing else::

    class BiplanePlant(BlockSlave):
        block_class = Plant

The slave registers one FMI variable per signal element and per parameter element
(:func:`.variables.variable_specs`), keeps every value in one list indexed by value reference
(vectorised ``get_real`` / ``set_real`` with per-call plans, :mod:`.access`, :mod:`.plans`), and
advances the block with :class:`components.stepping.BlockStepper`, so the FMU and the bare
component stepped the same way give the same numbers.

This module holds the class: its attributes, construction and instantiation checks, and the
entry points pythonfmu calls, each bound to the function of the module that does it:

===========================  =====================================================================
module                       holds
===========================  =====================================================================
:mod:`.states`               the FMI 2.0 co-simulation states and the rule texts of refusals
:mod:`.lifecycle`            the block and its stepper; setup, initialisation, ``fmi2DoStep``,
                             ``fmi2Terminate``
:mod:`.access`               the getters and setters (the hot path, over :mod:`.plans`)
:mod:`.plans`                per-call plans: readers, slices, the inputs' range check
:mod:`.errors`               refusals, the error state and the log line that reports them
:mod:`.status`               the instance's status for the binary, and the GUID check
:mod:`.binding`              what the FMU's native binary calls (instantiation, the calls)
:mod:`.fmi3`                 the FMI 3.0 binding: its messages' names, its model description
:mod:`.interrupts`           Ctrl-C inside a call
:mod:`.fmu_state`            ``fmi2GetFMUstate`` / ``SetFMUstate`` / serialisation (the bytes:
                             :mod:`.state_format`)
:mod:`.model_description`    what the model description adds to pythonfmu's
:mod:`.build_mode`           :func:`building`, the context of an FMU build
===========================  =====================================================================

Entry points are functions of those modules bound in the class body (not mixins), under
pythonfmu's names. The FMU's binary takes them once per instance (:func:`.binding.calls`) and
calls them directly; ``set_real``, ``get_real`` and ``do_step`` are those of the instance's
:class:`HotPath`, which holds the state they use (one class for every FMU: monomorphic
attribute loads).

What the FMU does with each FMI call (life cycle, the state machine and its refusals, how an
error reaches the host) is described in ``docs/fmu-calls.md``.
"""
from __future__ import annotations

import weakref
from collections.abc import Callable
from typing import TYPE_CHECKING, Any, ClassVar, Generic, TypeVar, overload
from xml.etree.ElementTree import Element

from pythonfmu import Fmi2Slave
from pythonfmu.default_experiment import DefaultExperiment
from pythonfmu.enums import Fmi2Status

import components
from components.stepping import BlockStepper

from . import (
    access,
    build_mode,
    fmi3,
    fmu_state,
    interrupts,
    lifecycle,
    model_description,
    plans,
)
from .build_mode import building
from .errors import InitializationError, first_line
from .initial import InitialAnalysis, initial_analysis
from .stamp import STAMP_NAME, StampMismatch, check_stamp, read_stamp_file
from .states import INSTANTIATED
from .status import STATUS_ERROR, STATUS_OK, resources_dir
from .variables import VarSpec, variable_specs

if TYPE_CHECKING:
    from components.block import Block, Signal

__all__ = ["BlockSlave", "InitializationError", "building", "STATUS_OK",
           "STATUS_ERROR", "DEFAULT_START_TIME", "DEFAULT_STOP_TIME", "DEFAULT_STEP_SIZE"]

#: The ``DefaultExperiment``: the default scenario (``orchestration/scenarios/default.toml``).
DEFAULT_START_TIME = 0.0
DEFAULT_STOP_TIME = 180.0
DEFAULT_STEP_SIZE = 0.001


def _signal_element(signals: tuple[Signal, ...], index: int) -> tuple[Signal, int]:
    """The signal holding element ``index`` of the flat vector of ``signals``, and its position.

    The position is the element's position in that signal.
    """
    for sig in signals:
        if index < sig.size:
            return sig, index
        index -= sig.size
    raise IndexError(index)


T = TypeVar("T")


class HotPath:
    """The state of one slave that ``fmi2SetReal`` / ``fmi2GetReal`` / ``fmi2DoStep`` use.

    They read and write it at every step; those three calls (:func:`.access.set_real`,
    :func:`.access.get_real`, :func:`.lifecycle.do_step`) are its methods.

    Speed: each FMU's slave is an instance of its own class (the FMU script's
    subclass of :class:`BlockSlave`), while the methods are shared: an attribute load such as
    ``slave._mode`` in ``get_real`` sees five types at one bytecode in a run of the five FMUs,
    which Python 3.11 cannot specialise (the generic look-up at every execution). The attributes
    the hot path uses live here instead, in one class for every FMU (slots): every attribute load
    of the three calls sees one type. The slave's attributes of the same names (``slave._mode``,
    ``slave._values``, ...) are this object's (:class:`_OnHot`), so the rest of the package reads
    and writes them as before, and the values are the same objects. The FMU's binary calls the
    bound methods of this object (``_fast_path_calls``), the slave's methods call them too. It
    holds its slave weakly (``slave()``, for the refusals and errors): no reference cycle.
    """

    __slots__ = ("slave", "mode", "error", "stepper", "needs_build", "stale", "unchecked",
                 "values", "outputs", "inputs_ok", "get_plans", "set_plans", "last_get",
                 "last_set")

    slave: weakref.ref[BlockSlave]
    mode: str
    error: str | None
    stepper: BlockStepper
    needs_build: bool
    stale: bool
    unchecked: bool
    values: list[Any]
    outputs: slice
    inputs_ok: plans.RangeCheck
    get_plans: dict[tuple[int, ...], plans.Reader]
    set_plans: dict[tuple[int, ...], tuple[slice | None, bool]]
    last_get: tuple[list[int] | None, plans.Reader]
    last_set: tuple[list[int] | None, tuple[int, ...], tuple[slice | None, bool] | None]

    def __init__(self, slave: BlockSlave):
        self.slave = weakref.ref(slave)

    set_real = access.set_real
    get_real = access.get_real
    do_step = lifecycle.do_step


class _OnHot(Generic[T]):
    """A slave attribute kept in the slave's :class:`HotPath` (``slave._hot``) as ``name``."""

    __slots__ = ("name",)

    def __init__(self, name: str):
        self.name = name

    @overload
    def __get__(self, slave: None, owner: type | None = None) -> _OnHot[T]: ...
    @overload
    def __get__(self, slave: BlockSlave, owner: type | None = None) -> T: ...

    def __get__(self, slave: BlockSlave | None, owner: type | None = None) -> T | _OnHot[T]:
        if slave is None:
            return self
        value: T = getattr(slave._hot, self.name)
        return value

    def __set__(self, slave: BlockSlave, value: T) -> None:
        setattr(slave._hot, self.name, value)


class BlockSlave(Fmi2Slave):
    """FMI 2.0 co-simulation slave over the Block class ``block_class``."""

    #: The components Block this FMU wraps (set by each FMU script).
    block_class: ClassVar[type[Block]]

    # -- the instance's state (what the functions of the modules above read and write) -----------
    _hot: HotPath               #: the state the hot path reads, below (shared by the fields on it)
    _owner: str                 #: ``BiplanePlant (instance 'plant')``: how messages name it
    _loader: bool               #: made by the FMU's binary (GUID checked), not in-process
    _identity: dict[str, str]   #: the build a state of this FMU carries (:mod:`.fmu_state`)
    _error = _OnHot[str | None]("error")    #: the block cannot be built (invalid parameters)
    _cause: str | None          #: why the instance is in the error state
    _mode = _OnHot[str]("mode")             #: the FMI state, one of :mod:`.states`
    _fmi3: bool = False         #: made for FMI 3.0: messages name its functions (:mod:`.fmi3`)
    _terminated: bool
    _retrying: int              #: repetitions of an interrupted call (:func:`.interrupts.again`)
    _t0: float                  #: the start time
    _stepper = _OnHot[BlockStepper]("stepper")
    _built_with: tuple[Any, ...] | None     #: the parameter values the block was built from
    _needs_build = _OnHot[bool]("needs_build")
    _stale = _OnHot[bool]("stale")          #: the outputs in ``_values`` are not those of now
    #: a bounded input was written since the last range check
    _unchecked = _OnHot[bool]("unchecked")
    _specs: list[VarSpec]
    _kinds: list[str]
    _values = _OnHot[list[Any]]("values")   #: every variable's value, by value reference
    _n_u: int
    _n_y: int
    _y0: int                    #: the first output's value reference
    _p0: int                    #: the first parameter's value reference
    _outputs = _OnHot[slice]("outputs")     #: the outputs' slice of ``_values``
    _bounded: list[tuple[int, Signal, int]]     #: inputs with a range: vr, signal, element
    _bounded_vrs: frozenset[int]
    _inputs_ok = _OnHot[plans.RangeCheck]("inputs_ok")
    _get_plans = _OnHot[dict[tuple[int, ...], plans.Reader]]("get_plans")
    #: value references of inputs only -> (their slice if contiguous, a bounded one among them)
    _set_plans = _OnHot[dict[tuple[int, ...], tuple[slice | None, bool]]]("set_plans")
    #: the last value reference list of fmi2GetReal (a copy) and its plan; of fmi2SetReal (a
    #: copy), the tuple of it and its plan
    _last_get = _OnHot[tuple[list[int] | None, plans.Reader]]("last_get")
    _last_set = _OnHot[tuple[list[int] | None, tuple[int, ...],
                             tuple[slice | None, bool] | None]]("last_set")
    _initial: InitialAnalysis | None    #: at build time, the calculated outputs (.initial)

    def __init__(self, **kwargs: Any):
        for attempt in range(3):
            try:
                self._construct(**kwargs)
                return
            except KeyboardInterrupt:
                if build_mode.ACTIVE or attempt == 2:
                    raise
                interrupts.note()   # passed on by the first call (the loader's, or the next)

    def _construct(self, **kwargs: Any) -> None:
        self._hot = HotPath(self)
        super().__init__(**kwargs)
        cls: type[Block] | None = getattr(type(self), "block_class", None)
        if cls is None:
            raise TypeError(f"{type(self).__name__}: set block_class to a components Block")
        self.modelName = cls.model_name
        self.description = first_line(cls.__doc__)
        self.version = components.__version__
        self.author = "biplane-cosim"
        self.default_experiment = DefaultExperiment(start_time=DEFAULT_START_TIME,
                                                    stop_time=DEFAULT_STOP_TIME,
                                                    step_size=DEFAULT_STEP_SIZE)
        self._owner = f"{self.modelName} (instance '{self.instance_name}')"
        self._loader = False
        if not build_mode.ACTIVE:
            try:
                self._check_stamp()
            except Exception as e:
                self._fail_instantiation(e if isinstance(e, StampMismatch) else StampMismatch(
                    f"{self.modelName}: cannot check the build stamp: {e!r}"))
        self._identity = fmu_state.class_identity(type(self))
        self._error = self._cause = None
        self._mode = INSTANTIATED
        self._terminated = False
        self._get_plans = {}
        self._set_plans = {}
        self._last_get = (None, plans.reader(()))
        self._last_set = (None, (), None)
        self._unchecked = True
        self._t0 = 0.0
        self._built_with = None
        self._needs_build = True
        self._stale = True
        self._retrying = 0

        self._specs = variable_specs(cls)
        self._kinds = [s.kind for s in self._specs]
        self._values = [s.start for s in self._specs]
        self._n_u = sum(s.size for s in cls.inputs)
        self._n_y = sum(s.size for s in cls.outputs)
        self._y0 = self._n_u
        self._p0 = self._n_u + self._n_y
        self._outputs = slice(self._y0, self._p0)
        self._bounded = [(s.vr, sig, i) for s in self._specs[:self._n_u] if s.index is not None
                         for sig, i in [_signal_element(cls.inputs, s.index)] if sig.bounded()]
        self._bounded_vrs = frozenset(vr for vr, _, _ in self._bounded)
        self._inputs_ok = plans.range_check([(vr, sig.bounds()) for vr, sig, _ in self._bounded])
        self._initial = initial_analysis(cls) if build_mode.ACTIVE else None
        for spec in self._specs:
            self.register_variable(access.make_variable(self, spec))

        lifecycle.ensure_block(self)      # makes the stepper
        if self._error is not None:       # the defaults must build
            self._fail_instantiation(InitializationError(self._error))
        lifecycle.refresh_outputs(self)

    def _fail_instantiation(self, error: Exception) -> None:
        """Raise ``error`` from ``__init__``: ``fmi2Instantiate`` then returns NULL.

        The FMU's binary reports the message on stderr and to the host's logger.
        """
        raise error

    def _check_stamp(self) -> None:
        """Raise StampMismatch unless the FMU was built from the code loaded (:mod:`.stamp`)."""
        res = resources_dir(self.resources)
        if res is None:
            raise StampMismatch(f"{self.modelName}: no resources folder given; cannot read "
                                f"the build stamp")
        check_stamp(read_stamp_file(res / STAMP_NAME), self.modelName)

    def log(self, msg: str, status: Any = Fmi2Status.ok, category: str | None = None,
            debug: Any = None) -> None:
        """Queue a log message for the host; an FMI 3.0 instance's names FMI 3.0 functions."""
        super().log(fmi3.rename(msg) if self._fmi3 else msg, status, category, debug)

    def _get_log_queue(self) -> list[Any]:
        return self.log_queue

    def _fast_path_calls(self) -> tuple[Callable[..., Any], ...]:
        """``set_real``, ``get_real`` and ``do_step`` of this instance, for the FMU's binary.

        See :func:`.binding.calls`: those of its :class:`HotPath` (what the slave's call), except
        where the slave's class has its own (a subclass or a patch overriding one): then the slave's
        bound method.
        """
        hot, cls = self._hot, type(self)
        return tuple(getattr(hot, name) if getattr(cls, name) is _OWN_CALLS[name]
                     else getattr(self, name) for name in ("set_real", "get_real", "do_step"))

    # -- the entry points (pythonfmu's names) ---------------------------------------------
    setup_experiment = lifecycle.setup_experiment
    enter_initialization_mode = lifecycle.enter_initialization_mode
    exit_initialization_mode = lifecycle.exit_initialization_mode
    def do_step(self, current_time: float, step_size: float) -> bool:
        """fmi2DoStep: :meth:`HotPath.do_step` of this instance."""
        return self._hot.do_step(current_time, step_size)

    terminate = lifecycle.terminate

    def get_real(self, vrs: list[int]) -> list[float]:
        """fmi2GetReal: :meth:`HotPath.get_real` of this instance."""
        return self._hot.get_real(vrs)

    def set_real(self, vrs: list[int], values: list[float]) -> None:
        """fmi2SetReal: :meth:`HotPath.set_real` of this instance."""
        self._hot.set_real(vrs, values)

    get_integer = access.get_integer
    get_boolean = access.get_boolean
    get_string = access.get_string
    set_integer = access.set_integer
    set_boolean = access.set_boolean
    set_string = access.set_string

    _get_fmu_state = fmu_state.get_fmu_state
    _set_fmu_state = fmu_state.set_fmu_state
    _fmu_state_to_bytes = classmethod(fmu_state.to_bytes)
    _fmu_state_from_bytes = classmethod(fmu_state.from_bytes)

    def to_xml(self, model_options: dict[str, str] = dict(),  # noqa: B006 (pythonfmu's)
               ) -> Element:
        """The model description of pythonfmu, completed (:mod:`.model_description`)."""
        return model_description.extend(self, super().to_xml(model_options))


#: BlockSlave's own fast-path entry points (:meth:`BlockSlave._fast_path_calls`).
_OWN_CALLS = {name: vars(BlockSlave)[name] for name in ("set_real", "get_real", "do_step")}

interrupts.register_slave_code(BlockSlave)
interrupts.register_slave_code(HotPath)
