"""Signals that asked the command line to stop, kept even where a library swallowed them.

Outside a run's stepping loop, SIGINT and SIGTERM unwind the command as a KeyboardInterrupt
(:func:`orchestration.cli.main`). A KeyboardInterrupt can be lost on the way: CPython's
``PyCapsule_Import`` turns any failure of the import it makes into an ImportError, so a SIGINT
during the first ``import xml.etree.ElementTree`` (``_elementtree`` imports ``pyexpat`` that
way) is caught by ElementTree's own ``except ImportError`` and the command goes on. So the
command line's handlers also note each signal here: a run started afterwards
(:meth:`orchestration.master.Master.run`) takes the note and stops at its first step, and a
command that returns with a note left exits as interrupted. API users, who install no such
handler, never have a note.
"""
from __future__ import annotations

import signal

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
