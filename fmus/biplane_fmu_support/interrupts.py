"""Ctrl-C inside a slave call: never ``fmi2Fatal``, always the host's KeyboardInterrupt after it.

In a Python host SIGINT runs the host's Python-level handler (by default: raise
KeyboardInterrupt) in the main thread at the next bytecode, which is inside the slave whenever
the host is in an FMU call; pythonfmu turns the exception into fmi2Fatal. Two layers prevent
that (the slave's documentation, :mod:`.slave`, has the whole story):

* :func:`install_sigint_handler` (when the loader announces itself) wraps the host's handler
  (:func:`deferring`): while a call into a slave runs, the signal is only noted (:data:`PENDING`);
* every entry point catches KeyboardInterrupt: an idempotent call is done again (:func:`again`),
  an interrupted ``fmi2DoStep`` is abandoned.

Before returning, a call with an interrupt pending logs a message of the category
:data:`INTERRUPT_CATEGORY` (:func:`pass_on`); the native loader then raises the interrupt again
in the host's Python, outside the FMU. Without a loader it is raised when the call completes.
"""
from __future__ import annotations

import signal
import threading
from collections.abc import Callable
from types import FrameType
from typing import TYPE_CHECKING, Any

from pythonfmu.enums import Fmi2Status

from . import errors

if TYPE_CHECKING:
    from .slave import BlockSlave

#: Log category of the message by which a call says "a KeyboardInterrupt arrived during me": the
#: native loader (``BIPLANE_INTERRUPT_CATEGORY``) then raises it again in the host's Python.
INTERRUPT_CATEGORY = "biplaneInterrupt"

#: A SIGINT or KeyboardInterrupt caught inside slave code, not yet passed on (module-wide: the
#: signal handler and the class methods have no instance). Read it as ``interrupts.PENDING``.
PENDING = False
#: A native loader announced itself in this process (class methods catch KeyboardInterrupt).
LOADER_SEEN = False
#: The source files of the slave's entry points (:func:`register_slave_code`): a frame of one of
#: them on the stack means a call into a slave is running.
SLAVE_FILES: set[str] = set()


def note() -> None:
    """A KeyboardInterrupt (or SIGINT) arrived inside slave code: pass it on later."""
    global PENDING
    PENDING = True


def loader_seen() -> None:
    """Note that a native loader announced itself (class methods then catch KeyboardInterrupt)."""
    global LOADER_SEEN
    LOADER_SEEN = True


def register_slave_code(cls: type) -> None:
    """Count the functions in ``cls``'s namespace as slave code for :func:`in_slave_call`.

    Their files are counted: they are the slave's entry points, which pythonfmu calls.
    """
    for attr in vars(cls).values():
        function = getattr(attr, "__func__", attr)
        code = getattr(function, "__code__", None)
        if code is not None:
            SLAVE_FILES.add(code.co_filename)


def register_slave_file(filename: str) -> None:
    """Count the functions of the source file ``filename`` as slave code."""
    SLAVE_FILES.add(filename)


def in_slave_call(frame: FrameType | None) -> bool:
    """Whether a frame of the slave's entry points is on the stack (a call into a slave running)."""
    files = SLAVE_FILES
    while frame is not None:
        if frame.f_code.co_filename in files:
            return True
        frame = frame.f_back
    return False


Handler = Callable[[int, FrameType | None], Any]


def deferring(host_handler: Handler) -> Handler:
    """A SIGINT handler that runs ``host_handler`` (the one the host had) outside slave calls.

    While a call into a slave runs, the signal is noted and passed on when the call has returned
    (the loader raises it again), so the host's handler runs outside the FMU.
    """
    def on_sigint(signum: int, frame: FrameType | None) -> Any:
        if in_slave_call(frame):
            note()
            return None
        return host_handler(signum, frame)

    on_sigint.biplane_defers = host_handler      # type: ignore[attr-defined]  # a marker
    return on_sigint


def install_sigint_handler() -> None:
    """Make the host's Python-level SIGINT handler wait while a slave call runs.

    Only from the main thread; C-level dispositions, SIG_DFL and SIG_IGN, are left alone.
    """
    if threading.current_thread() is not threading.main_thread():
        return
    try:
        current = signal.getsignal(signal.SIGINT)
        if callable(current) and not hasattr(current, "biplane_defers"):
            signal.signal(signal.SIGINT, deferring(current))
    except (ValueError, OSError, TypeError):
        pass


def pass_on(slave: BlockSlave, call: str) -> None:
    """Hand to the host a KeyboardInterrupt that arrived during ``call``, which has completed.

    The loader raises it again when the call has returned; without a loader, it is raised here.
    """
    global PENDING
    PENDING = False
    if not slave._loader:
        raise KeyboardInterrupt
    try:
        slave.log(f"{slave._owner}: {call}: a KeyboardInterrupt (Ctrl-C) arrived during the "
                  f"call; the call completed (see above if it failed) and the interrupt is "
                  f"passed on to the host", Fmi2Status.ok, INTERRUPT_CATEGORY)
    except KeyboardInterrupt:
        note()


def after_the_work(slave: BlockSlave) -> None:
    """A KeyboardInterrupt arrived when the call had done its work: note it."""
    if not slave._loader:
        raise KeyboardInterrupt
    note()


def again(slave: BlockSlave, call: str, method: Callable[..., Any], *args: Any) -> Any:
    """After a KeyboardInterrupt inside the idempotent ``method``: note it and call it again.

    At most twice; without a loader it is raised as it is.
    """
    if not slave._loader:
        raise KeyboardInterrupt
    note()
    if slave._retrying >= 2:
        slave._retrying = 0
        errors.refuse(slave, call, "interrupted three times by KeyboardInterrupt")
        return None
    slave._retrying += 1
    try:
        return method(*args)
    finally:
        slave._retrying = 0
