"""FMU states: ``fmi2GetFMUstate`` / ``fmi2SetFMUstate`` and their serialisation.

A state is the slave's whole state as plain data (values, start time, life-cycle state and error,
the stepper with the block's discrete state and random generators) plus the build that made it;
its bytes are versioned, data-only JSON (:mod:`.state_format`, never pickle). A state that does
not fit is refused and changes nothing (all or nothing). ``fmi2DeSerializeFMUstate`` calls a class
method, which has no instance to report a rejection through: it hands the reason to the status
channel (:data:`.status.PENDING_REJECTIONS`), which reports it at the loader's next query.
"""
from __future__ import annotations

import threading
import weakref
from typing import TYPE_CHECKING, Any

from . import errors, interrupts, lifecycle, state_format, status
from .errors import Refused
from .stamp import loaded_versions
from .state_format import StateFormatError
from .states import STATES
from .variables import variable_specs

if TYPE_CHECKING:
    from .slave import BlockSlave

#: The Python type of a value of each FMI type in a state.
PYTHON_TYPES: dict[str, type] = {"Real": float, "Integer": int, "Boolean": bool, "String": str}


class FmuState:
    """What ``fmi2GetFMUstate`` hands out.

    The slave's state as plain data, the build that made it, its owner (weakly, to report a
    serialisation problem) and its bytes once serialised.
    """

    __slots__ = ("identity", "data", "owner", "blob")

    def __init__(self, identity: dict[str, str], data: dict[str, Any],
                 owner: weakref.ref[BlockSlave] | None = None):
        self.identity = identity
        self.data = data
        self.owner = owner
        self.blob: bytes | None = None


class RejectedState:
    """What ``fmi2DeSerializeFMUstate`` gives for bytes it rejects.

    The loader frees it and returns fmi2Error; ``fmi2SetFMUstate`` refuses it.
    """

    __slots__ = ("reason",)

    def __init__(self, reason: str):
        self.reason = reason


def class_identity(cls: type[BlockSlave]) -> dict[str, str]:
    """What a serialised state must carry to be read by this FMU (:mod:`.state_format`)."""
    loaded = loaded_versions()
    return {"model": cls.block_class.model_name,
            "components_version": loaded["components_version"],
            "components_digest": loaded["components_digest"],
            "support_digest": loaded["support_digest"]}


def state_data(slave: BlockSlave) -> dict[str, Any]:
    """The slave's state as plain data: values, start time, mode, error and the stepper's state."""
    return {"values": list(slave._values), "t0": slave._t0, "mode": slave._mode,
            "terminated": slave._terminated, "cause": slave._cause, "error": slave._error,
            "stepper": slave._stepper.get_state() if slave._stepper else None}


def get_fmu_state(slave: BlockSlave) -> FmuState | RejectedState | None:
    """fmi2GetFMUstate: a snapshot of the slave, or a :class:`RejectedState` saying why not."""
    call = "fmi2GetFMUstate"
    state: FmuState | RejectedState | None
    try:
        state = FmuState(slave._identity, state_data(slave), weakref.ref(slave))
    except KeyboardInterrupt:
        state = interrupts.again(slave, call, slave._get_fmu_state)
    except Exception:
        errors.failed(slave, call)
        state = RejectedState("fmi2GetFMUstate failed")
    if interrupts.PENDING:
        interrupts.pass_on(slave, call)
    return state


def set_fmu_state(slave: BlockSlave, state: Any) -> None:
    """fmi2SetFMUstate: restore the slave to ``state``, which this build must have made."""
    call = "fmi2SetFMUstate"
    try:
        if isinstance(state, RejectedState):
            raise Refused(f"the state was rejected when it was made: {state.reason}")
        if not isinstance(state, FmuState):
            raise Refused(f"a {type(state).__name__} is not an FMU state of this FMU")
        if state.identity != slave._identity:
            raise Refused(f"the state is one of {state.identity.get('model')!r} (build "
                          f"{state.identity}), not of this FMU (build {slave._identity})")
        restore(slave, state.data)
    except Refused as e:
        errors.refuse(slave, call, e)
    except KeyboardInterrupt:
        interrupts.again(slave, call, slave._set_fmu_state, state)
    except Exception:
        errors.failed(slave, call)
    if interrupts.PENDING:
        interrupts.pass_on(slave, call)


def restore(slave: BlockSlave, data: dict[str, Any]) -> None:
    """Take the state ``data``, all or nothing (raises Refused if it does not fit)."""
    saved = (state_data(slave), slave._stepper, slave._built_with, slave._needs_build)
    try:
        slave._values = list(data["values"])
        if data["t0"] != slave._t0 or lifecycle.param_values(slave) != slave._built_with:
            slave._t0 = data["t0"]
            slave._needs_build = True
            lifecycle.ensure_block(slave)
        if data["stepper"] is not None and slave._stepper is not None:
            slave._stepper.set_state(data["stepper"])
            slave._stepper.t0 = slave._t0
        slave._error, slave._cause = data["error"], data["cause"]
        slave._mode = STATES[STATES.index(data["mode"])]      # the module's own string
        slave._terminated = data["terminated"]
        slave._stale = True
        slave._unchecked = True
    except BaseException as e:
        old, slave._stepper, slave._built_with, slave._needs_build = saved
        slave._values, slave._t0 = old["values"], old["t0"]
        slave._error, slave._cause = old["error"], old["cause"]
        slave._mode, slave._terminated = old["mode"], old["terminated"]
        if old["stepper"] is not None and slave._stepper is not None:
            slave._stepper.set_state(old["stepper"])
        slave._stale = True
        slave._unchecked = True
        if isinstance(e, Exception):
            raise Refused(f"the state does not fit this instance: {e!r}") from None
        raise


def check_state_data(cls: type[BlockSlave], data: Any) -> None:
    """Raise Refused unless ``data`` has the shape of this FMU's state."""
    specs = variable_specs(cls.block_class)
    expect: dict[str, type | tuple[type, ...]] = {
        "values": list, "t0": float, "mode": str, "terminated": bool,
        "cause": (str, type(None)), "error": (str, type(None)), "stepper": (dict, type(None))}
    if not isinstance(data, dict) or set(data) != set(expect):
        keys = sorted(data) if isinstance(data, dict) else type(data).__name__
        raise Refused(f"the state holds {keys}, not the fields {sorted(expect)}")
    for key, kind in expect.items():
        if not isinstance(data[key], kind) or (kind is float and type(data[key]) is bool):
            raise Refused(f"the state's {key!r} is {data[key]!r}")
    if data["mode"] not in STATES:
        raise Refused(f"the state's life-cycle state {data['mode']!r} is not one of "
                      f"{list(STATES)}")
    values = data["values"]
    if len(values) != len(specs):
        raise Refused(f"the state has {len(values)} variable values; "
                      f"{cls.block_class.model_name} has {len(specs)}")
    for spec, value in zip(specs, values):
        want = PYTHON_TYPES[spec.kind]
        if type(value) is not want and not (want is float and type(value) is int):
            raise Refused(f"the state's value of {spec.name!r} is {value!r}, not of type "
                          f"{spec.kind}")


def to_bytes(cls: type[BlockSlave], state: Any) -> bytes:
    """``fmi2SerializeFMUstate``: the state's bytes (made once).

    b"" and a refusal reported by the state's owner if it holds data that is not plain.
    """
    try:
        if not isinstance(state, FmuState):
            return b""
        if state.blob is None:
            state.blob = state_format.dumps(state.identity, state.data)
        return state.blob
    except KeyboardInterrupt:
        if not interrupts.LOADER_SEEN:
            raise
        interrupts.note()
        return to_bytes(cls, state)
    except Exception as e:
        owner = state.owner() if isinstance(state, FmuState) and state.owner else None
        if owner is not None:
            errors.refuse(owner, "fmi2SerializeFMUstate", f"the state cannot be serialised: {e}")
        return b""


def from_bytes(cls: type[BlockSlave], blob: bytes) -> FmuState | RejectedState:
    """The state in ``blob`` (:mod:`.state_format`), or a :class:`RejectedState`.

    The instance reports the rejected state's reason at the loader's next :data:`.status.STATUS_VR`
    query.
    """
    identity = class_identity(cls)
    try:
        data = state_format.loads(blob, identity)
        check_state_data(cls, data)
        return FmuState(identity, data)
    except KeyboardInterrupt:
        if not interrupts.LOADER_SEEN:
            raise
        interrupts.note()
        return from_bytes(cls, blob)
    except Exception as e:
        reason = (str(e) if isinstance(e, (StateFormatError, Refused)) else
                  f"cannot read the state: {e!r}")
        status.PENDING_REJECTIONS[threading.get_ident()] = reason
        return RejectedState(reason)
