"""Variable access: the FMI getters and setters of a slave, over one value list.

Every value is kept in ``slave._values``, indexed by value reference (inputs, outputs, then
parameters: :func:`.variables.variable_specs`); the inputs are also in the stepper's ``u``.

The hot path, ``fmi2SetReal`` of the inputs and ``fmi2GetReal`` of the outputs a master passes at
every step, runs a plan made when a list of value references is first seen (:mod:`.plans`): the
first call takes the checked path (state, types, causality, every refusal message), later calls
with the same references only check the state, the count and that the values are finite (one
``sum``), then copy slices. The plans are kept by the tuple of the references; the last list
seen by each getter and setter is also kept as it is, and a list equal to it (compared in C,
faster than making and hashing a tuple) finds its plan at once.

Speed: the hot-path functions take the slave's :class:`.slave.HotPath` (``hot``), not
the slave: every FMU's slave is of its own class, so an attribute load on the slave would see five
types at one bytecode (not specialised by Python 3.11); ``hot`` is of one class for all, and the
slave's own attributes of those names are the same objects (:class:`.slave.HotPath`). The slave
(held weakly) is fetched only to refuse or report (:func:`.lifecycle.slave_of`). Same checks,
same messages, same values.

pythonfmu calls ``get_real(vrs)`` / ``set_real(vrs, values)`` with new Python lists of ints and
floats (``PySlaveInstance.cpp``), and reads the result of a getter with ``PyList_GetItem``:
getters return a real ``list``.
"""
from __future__ import annotations

import math
import weakref
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any

from pythonfmu.enums import Fmi2Causality, Fmi2Initial, Fmi2Variability
from pythonfmu.variables import Boolean, ScalarVariable, String

from . import build_mode, errors, interrupts, lifecycle, plans
from .errors import Refused
from .lifecycle import slave_of
from .states import INSTANTIATED, SETTABLE, STEP_COMPLETE
from .variables import BoundedInteger, UnitReal, VarSpec

if TYPE_CHECKING:
    from .slave import BlockSlave, HotPath

#: What a refused getter gives for each value, by type.
PLACEHOLDER: dict[str, Any] = {"Real": math.nan, "Integer": 0, "Boolean": False, "String": ""}


# -- Real: the hot path ---------------------------------------------------------------------------
def get_real(hot: HotPath, vrs: list[int]) -> list[float]:
    """fmi2GetReal (:meth:`.slave.HotPath.get_real`; ``slave.get_real`` calls it)."""
    try:
        if hot.mode is INSTANTIATED and not build_mode.ACTIVE:
            raise Refused(errors.not_now(slave_of(hot), "fmi2GetReal"))
        last_vrs, read = hot.last_get
        if vrs != last_vrs:
            key = tuple(vrs)
            read = hot.get_plans.get(key) or _real_reader(slave_of(hot), key)
            hot.last_get = (list(vrs), read)
        if hot.stale:
            if hot.needs_build or hot.error is not None:
                lifecycle.refresh_outputs(slave_of(hot))
            else:               # lifecycle.refresh_outputs without its rare cases, in line
                st = hot.stepper
                try:
                    if st.initialized:
                        output = st.block_output
                        y = output(st.t, st.x, st.u)
                    else:
                        y = st.current_outputs()
                    sum(y)      # numbers only
                    hot.values[hot.outputs] = y
                except Exception:
                    lifecycle.outputs_failed(slave_of(hot))
                hot.stale = False
        values = read(hot.values)
    except Refused as e:
        errors.refuse(slave_of(hot), "fmi2GetReal", e)
        values = [math.nan] * len(vrs)
    except KeyboardInterrupt:
        values = (interrupts.again(slave_of(hot), "fmi2GetReal", hot.get_real, vrs)
                  or [math.nan] * len(vrs))
    except Exception:
        errors.failed(slave_of(hot), f"fmi2GetReal{list(vrs)}")
        values = [math.nan] * len(vrs)
    if interrupts.PENDING:
        interrupts.pass_on(slave_of(hot), "fmi2GetReal")
    return values


def _real_reader(slave: BlockSlave, key: tuple[int, ...]) -> plans.Reader:
    """The plan reading the Real variables ``key`` (value references); raises Refused.

    ``key`` is checked once per distinct list.
    """
    check_vrs(slave, key, "Real")
    if len(slave._get_plans) >= plans.MAX_PLANS:
        slave._get_plans.clear()
    read = slave._get_plans[key] = plans.reader(key)
    return read


def set_real(hot: HotPath, vrs: list[int], values: list[float]) -> None:
    """fmi2SetReal (:meth:`.slave.HotPath.set_real`; ``slave.set_real`` calls it)."""
    plan: tuple[slice | None, bool] | None
    try:
        last_vrs, key, plan = hot.last_set
        if vrs != last_vrs:
            key = tuple(vrs)
            plan = hot.set_plans.get(key)
            if plan is not None:
                hot.last_set = (list(vrs), key, plan)
        mode = hot.mode
        if (plan is None or (mode is not STEP_COMPLETE and mode not in SETTABLE)
                or len(values) != len(key)):
            _set_real_checked(slave_of(hot), key, values)
        else:                                    # only inputs, checked before
            total = sum(values)
            if total - total != 0.0:             # NaN or infinity somewhere (or overflow)
                _refuse_non_finite(slave_of(hot), key, values)
            where, bounded = plan
            u = hot.stepper.u
            if where is not None:
                hot.values[where] = values
                u[where] = values
            else:
                v = hot.values
                for r, x in zip(key, values):
                    v[r] = x
                    u[r] = x
            if bounded:
                hot.unchecked = True
        hot.stale = True
    except Refused as e:
        errors.refuse(slave_of(hot), "fmi2SetReal", e)
    except KeyboardInterrupt:
        interrupts.again(slave_of(hot), "fmi2SetReal", hot.set_real, vrs, values)
    except Exception:
        errors.failed(slave_of(hot), f"fmi2SetReal{list(vrs)}")
    if interrupts.PENDING:
        interrupts.pass_on(slave_of(hot), "fmi2SetReal")


def _set_real_checked(slave: BlockSlave, key: tuple[int, ...], values: Sequence[float]) -> None:
    """fmi2SetReal with every check (raises Refused); a list of inputs only gets a plan."""
    if slave._mode not in SETTABLE:
        raise Refused(errors.not_now(slave, "fmi2SetReal"))
    total = sum(values)
    if total - total != 0.0:                 # NaN or infinity somewhere (or overflow)
        _refuse_non_finite(slave, key, values)
    check_vrs(slave, key, "Real")
    for r, x in zip(key, values):
        set_value(slave, r, x, "Real")
    if key and all(r < slave._n_u for r in key):
        if len(slave._set_plans) >= plans.MAX_PLANS:
            slave._set_plans.clear()
        slave._set_plans[key] = (plans.contiguous(key), not slave._bounded_vrs.isdisjoint(key))


def _refuse_non_finite(slave: BlockSlave, vrs: Sequence[int], values: Sequence[float]) -> None:
    """Raise Refused naming every value that is NaN or infinite (none: an overflowed sum)."""
    bad = []
    specs = slave._specs
    for r, x in zip(vrs, values):
        if not math.isfinite(x):
            spec = specs[r] if 0 <= r < len(specs) else None
            what = (f"{spec.causality} {spec.name!r} (valueReference {r})" if spec
                    else f"valueReference {r & 0xFFFFFFFF}")
            bad.append(f"{what} = {x!r}" + (f" {spec.unit}" if spec and spec.unit else ""))
    if bad:
        raise Refused(f"{', '.join(bad)}: not a finite number")


# -- checks and the checked setter ----------------------------------------------------------------
def check_vrs(slave: BlockSlave, vrs: Sequence[int], kind: str) -> None:
    """Refuse value references that are unknown or of another type than ``kind``."""
    n = len(slave._specs)
    kinds = slave._kinds
    for r in vrs:
        if not 0 <= r < n:
            raise Refused(f"no variable has the valueReference {r & 0xFFFFFFFF} "
                          f"({slave.modelName} has 0 .. {n - 1})")
        if kinds[r] != kind:
            raise Refused(f"variable {slave._specs[r].name!r} (valueReference {r}) is of "
                          f"type {kinds[r]}, not {kind}")


def set_value(slave: BlockSlave, vr: int, value: Any, kind: str) -> None:
    """Set one variable through the checked path; raises Refused saying why not."""
    specs = slave._specs
    if not 0 <= vr < len(specs):
        raise Refused(f"no variable has the valueReference {vr & 0xFFFFFFFF} "
                      f"({slave.modelName} has 0 .. {len(specs) - 1})")
    spec = specs[vr]
    if spec.kind != kind:
        raise Refused(f"variable {spec.name!r} (valueReference {vr}) is of type "
                      f"{spec.kind}, not {kind}")
    if spec.causality == "input":
        slave._values[vr] = value
        slave._stepper.u[vr] = value
        slave._stale = True
        slave._unchecked = True
    elif spec.causality == "output":
        raise Refused(f"output {spec.name!r} (valueReference {vr}) cannot be set")
    elif slave._mode == STEP_COMPLETE:
        raise Refused(f"parameter {spec.name!r} is fixed after initialisation; the value "
                      f"{value!r} is ignored")
    else:
        slave._values[vr] = value
        slave._needs_build = True
        slave._stale = True


# -- the other types ------------------------------------------------------------------------------
def _get_typed(slave: BlockSlave, call: str, vrs: list[int], kind: str,
               conv: Callable[[Any], Any]) -> list[Any]:
    try:
        if slave._mode is INSTANTIATED and not build_mode.ACTIVE:
            raise Refused(errors.not_now(slave, call))
        check_vrs(slave, vrs, kind)
        values = slave._values
        out = [conv(values[r]) for r in vrs]
    except Refused as e:
        errors.refuse(slave, call, e)
        out = [PLACEHOLDER[kind]] * len(vrs)
    except KeyboardInterrupt:
        again = interrupts.again(slave, call, _get_typed, slave, call, vrs, kind, conv)
        out = again if again is not None else [PLACEHOLDER[kind]] * len(vrs)
    except Exception:
        errors.failed(slave, f"{call}{list(vrs)}")
        out = [PLACEHOLDER[kind]] * len(vrs)
    if interrupts.PENDING:
        interrupts.pass_on(slave, call)
    return out


def _set_typed(slave: BlockSlave, call: str, vrs: list[int], values: list[Any],
               kind: str) -> None:
    try:
        if slave._mode not in SETTABLE:
            raise Refused(errors.not_now(slave, call))
        check_vrs(slave, vrs, kind)
        for r, x in zip(vrs, values):
            set_value(slave, r, x, kind)
    except Refused as e:
        errors.refuse(slave, call, e)
    except KeyboardInterrupt:
        interrupts.again(slave, call, _set_typed, slave, call, vrs, values, kind)
    except Exception:
        errors.failed(slave, f"{call}{list(vrs)}")
    if interrupts.PENDING:
        interrupts.pass_on(slave, call)


def get_integer(slave: BlockSlave, vrs: list[int]) -> list[int]:
    """fmi2GetInteger: the Integer variables ``vrs``."""
    return _get_typed(slave, "fmi2GetInteger", vrs, "Integer", int)


def get_boolean(slave: BlockSlave, vrs: list[int]) -> list[bool]:
    """fmi2GetBoolean: the Boolean variables ``vrs``."""
    return _get_typed(slave, "fmi2GetBoolean", vrs, "Boolean", bool)


def get_string(slave: BlockSlave, vrs: list[int]) -> list[str]:
    """fmi2GetString: the String variables ``vrs``."""
    return _get_typed(slave, "fmi2GetString", vrs, "String", str)


def set_integer(slave: BlockSlave, vrs: list[int], values: list[int]) -> None:
    """fmi2SetInteger: set the Integer variables ``vrs`` to ``values``."""
    _set_typed(slave, "fmi2SetInteger", vrs, values, "Integer")


def set_boolean(slave: BlockSlave, vrs: list[int], values: list[bool]) -> None:
    """fmi2SetBoolean: set the Boolean variables ``vrs`` to ``values``."""
    _set_typed(slave, "fmi2SetBoolean", vrs, values, "Boolean")


def set_string(slave: BlockSlave, vrs: list[int], values: list[str]) -> None:
    """fmi2SetString: set the String variables ``vrs`` to ``values``."""
    _set_typed(slave, "fmi2SetString", vrs, values, "String")


# -- registration ---------------------------------------------------------------------------------
def make_variable(slave: BlockSlave, spec: VarSpec) -> ScalarVariable:
    """The pythonfmu variable of ``spec`` (what the model description lists)."""
    # pythonfmu wants a getter and a setter per variable (get_real etc. are overridden, so
    # only Fmi2Slave's defaults would call them); they hold the slave weakly, so that no
    # reference cycle keeps a freed instance alive until the cyclic collector comes by
    vr, ref = spec.vr, weakref.ref(slave)

    def owner() -> BlockSlave:
        s = ref()
        assert s is not None, "the variable's slave is gone"
        return s

    def getter(vr: int = vr) -> Any:
        return owner().get_real([vr])[0] if spec.kind == "Real" else owner()._values[vr]

    def setter(value: Any, vr: int = vr) -> None:
        set_value(owner(), vr, value, spec.kind)

    common: dict[str, Any] = dict(description=spec.description, getter=getter, setter=setter)
    if spec.causality == "input":
        return UnitReal(spec.name, unit=spec.unit, start=spec.start, minimum=spec.minimum,
                        maximum=spec.maximum, causality=Fmi2Causality.input,
                        variability=Fmi2Variability.continuous, **common)
    if spec.causality == "output":
        common["setter"] = None
        # exact (with the start value pythonfmu reads through get_real) only if the build's
        # analysis found no dependency; at run time the model description is not written
        exact = (slave._initial is not None and spec.index is not None
                 and not slave._initial.calculated(spec.index))
        return UnitReal(spec.name, unit=spec.unit, causality=Fmi2Causality.output,
                        variability=Fmi2Variability.continuous,
                        initial=Fmi2Initial.exact if exact else Fmi2Initial.calculated,
                        **common)
    if spec.kind == "Real":
        return UnitReal(spec.name, unit=spec.unit, minimum=spec.minimum,
                        maximum=spec.maximum, causality=Fmi2Causality.parameter,
                        variability=Fmi2Variability.fixed, **common)
    if spec.kind == "Integer":
        return BoundedInteger(spec.name, minimum=_int_or_none(spec.minimum),
                              maximum=_int_or_none(spec.maximum),
                              causality=Fmi2Causality.parameter,
                              variability=Fmi2Variability.fixed, **common)
    kind = Boolean if spec.kind == "Boolean" else String
    return kind(spec.name, causality=Fmi2Causality.parameter,
                variability=Fmi2Variability.fixed, **common)


def _int_or_none(bound: float | None) -> int | None:
    """An Integer parameter's bound (``fmi_bounds(..., integer=True)`` gives ints already)."""
    return None if bound is None else int(bound)
