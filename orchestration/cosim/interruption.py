"""Signals that asked the command line to stop, kept even where a library swallowed them.

Outside a run's stepping loop, SIGINT and SIGTERM unwind the command as a KeyboardInterrupt
(:func:`orchestration.cli.main`). A KeyboardInterrupt can be lost on the way: CPython's
``PyCapsule_Import`` turns any failure of the import it makes into an ImportError, so a SIGINT
during the first ``import xml.etree.ElementTree`` (``_elementtree`` imports ``pyexpat`` that
way) is caught by ElementTree's own ``except ImportError`` and the command goes on. So the
command line's handlers also note each signal here: a run started afterwards
(:meth:`orchestration.cosim.master.Master.run`) takes the note and stops at its first step, and a
command that returns with a note left exits as interrupted. API users, who install no such
handler, never have a note.

Also :func:`temporary_directory`: a temporary folder made with the signals held, so that no
signal falls between making the folder and the object that removes it.
"""
from __future__ import annotations

import contextlib
import signal
import tempfile
import threading
from collections.abc import Iterator
from typing import Any

#: The signals that stop a run cleanly (status "interrupted", exit status 128 + the number):
#: Ctrl-C, ``kill``, the terminal closed, Ctrl-\\, the user's two and an alarm (those this
#: platform has).
STOP_SIGNALS: tuple[int, ...] = tuple(
    getattr(signal, n) for n in ("SIGINT", "SIGTERM", "SIGHUP", "SIGQUIT", "SIGUSR1", "SIGUSR2",
                                 "SIGALRM") if hasattr(signal, n))

#: Signals noted by the command line's handlers and not yet acted upon, in order.
_NOTED: list[int] = []


def note(signum: int) -> None:
    """``signum`` arrived (called from a signal handler: only appends)."""
    _NOTED.append(signum)


def take() -> int:
    """The first signal noted and not acted upon (0: none); the notes are cleared."""
    signum = _NOTED[0] if _NOTED else 0
    _NOTED.clear()
    return signum


def clear() -> None:
    """Forget the notes (the KeyboardInterrupt they raised was seen)."""
    _NOTED.clear()


def name(signum: int) -> str:
    """``SIGINT`` for 2, ...; ``signal N`` for a number with no name."""
    try:
        return signal.Signals(signum).name
    except ValueError:
        return f"signal {signum}"


@contextlib.contextmanager
def signals_held() -> Iterator[None]:
    """The :data:`STOP_SIGNALS` held (blocked in this thread) for the length of the block.

    One that arrives meanwhile goes off when the block ends. For the statements that make something
    together with the means to remove it, which a signal must not split (only in the main thread,
    where Python runs its handlers; elsewhere, and without ``pthread_sigmask``, a plain block).
    """
    if not hasattr(signal, "pthread_sigmask") or \
            threading.current_thread() is not threading.main_thread():
        yield
        return
    held = signal.pthread_sigmask(signal.SIG_BLOCK, set(STOP_SIGNALS))
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, held)


def temporary_directory(**kwargs: Any) -> tempfile.TemporaryDirectory[str]:
    """``tempfile.TemporaryDirectory(**kwargs)`` made with the signals held.

    With ``ignore_cleanup_errors``. A KeyboardInterrupt inside its constructor, after the folder was
    made and before the object that removes it existed, left the folder behind (seen once in ~90
    runs of the signal-during-build test). Once made, the object removes the folder when it goes,
    even if a signal stops the code before its ``with`` block was entered.
    """
    with signals_held():
        return tempfile.TemporaryDirectory(ignore_cleanup_errors=True, **kwargs)
