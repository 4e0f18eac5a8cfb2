"""Errors of a slave call: the refusal, the error state, and the log line that reports them.

pythonfmu 0.7 gives Python no way to return ``fmi2Error``, and an exception escaping a call
becomes ``fmi2Fatal``; so every call catches, and reports a problem here: one log line with
status Error (``"<Model> (instance '<name>'): <function> refused: <why>"``), which the native
loader turns into ``fmi2Error`` (it sees every message), and the instance enters the *error*
state, keeping the first cause (named by every later refusal; the status channel then says 3).
"""
from __future__ import annotations

import traceback
from typing import TYPE_CHECKING

from pythonfmu.enums import Fmi2Status

from .states import ERROR, WHEN, WHERE

if TYPE_CHECKING:
    from .slave import BlockSlave


class InitializationError(RuntimeError):
    """The block could not be built or initialised (bad parameter, bad initial input)."""


class Refused(Exception):
    """Raised inside a call to refuse it; the message says why."""


def first_line(text: str | None) -> str:
    """The first line of ``text`` that is not blank, stripped ("" if none)."""
    for line in (text or "").strip().splitlines():
        if line.strip():
            return line.strip()
    return ""


def fail(slave: BlockSlave, message: str) -> bool:
    """Log ``message`` (status Error) and enter the error state; return False.

    The first cause is kept; False is what a failed fmi2DoStep returns to pythonfmu.
    """
    if slave._mode != ERROR:
        slave._mode, slave._cause = ERROR, message
    slave.log(message, Fmi2Status.error)
    return False


def refuse(slave: BlockSlave, call: str, why: object) -> bool:
    """Refuse the current call ``call`` because of ``why``: see :func:`fail`."""
    return fail(slave, f"{slave._owner}: {call} refused: {why}")


def failed(slave: BlockSlave, what: str) -> bool:
    """An unexpected exception in ``what`` (being handled): :func:`fail` with the traceback."""
    return fail(slave, f"{slave._owner}: {what} failed:\n{traceback.format_exc()}")


def not_now(slave: BlockSlave, call: str) -> str:
    """Why ``call`` is not allowed in the instance's current state."""
    if slave._mode == ERROR:
        return (f"the instance is in error since: {first_line(slave._cause)} (after "
                f"fmi2Error only the getters, the FMU state functions, fmi2Reset, "
                f"fmi2Terminate and fmi2FreeInstance are allowed)")
    return f"called {WHERE[slave._mode]}; {call} is allowed {WHEN[call]}"
