"""The nearest known names, for messages about a name that is not known."""
from __future__ import annotations

import difflib
import re
from collections.abc import Iterable

#: An instance name: letters, digits and _, not starting with a digit; the whole string (``\Z``:
#: ``$`` would also match before a trailing newline).
_IDENTIFIER = re.compile(r"[A-Za-z_]\w*\Z")


def is_identifier(name: object) -> bool:
    r"""Whether ``name`` is an identifier as instance names must be, the whole of it.

    Letters, digits and ``_``, starting with an ASCII letter or ``_``; nothing before or after
    (no trailing newline).

    Examples
    --------
    >>> is_identifier("plant"), is_identifier("plant\n"), is_identifier("2nd"), is_identifier(3)
    (True, False, False, False)
    """
    return isinstance(name, str) and _IDENTIFIER.match(name) is not None


def suggest(name: str, known: Iterable[str], *, list_known: bool = True) -> str:
    """A hint naming the nearest of ``known`` to ``name``: ``"; did you mean 'a', 'b'?"``.

    If none is near and ``list_known``, ``"; known: a, b"`` when there are at most 8; else ``""``.

    Examples
    --------
    >>> suggest("jacoby", ["jacobi", "gauss-seidel"])
    "; did you mean 'jacobi'?"
    >>> suggest("rk4", ["jacobi", "gauss-seidel"])
    '; known: jacobi, gauss-seidel'
    """
    known = list(known)
    close = near(name, known)
    if close:
        return "; did you mean " + ", ".join(f"'{n}'" for n in close) + "?"
    if list_known and known and len(known) <= 8:
        return "; known: " + ", ".join(known)
    return ""


def near(name: str, known: Iterable[str]) -> list[str]:
    """The names of ``known`` near ``name``: those :func:`suggest` offers.

    At most three, the nearest first.

    Parameters
    ----------
    name : str
        A name that is not known.
    known : iterable of str
        The known names.

    Returns
    -------
    list of str
        The near ones; empty if none is near.

    Examples
    --------
    >>> near("controller", ["plant", "controler"])
    ['controler']
    """
    return difflib.get_close_matches(name, list(known), n=3, cutoff=0.6)
