"""The nearest known names, for messages about a name that is not known."""
from __future__ import annotations

import difflib
from collections.abc import Iterable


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
    near = difflib.get_close_matches(name, known, n=3, cutoff=0.6)
    if near:
        return "; did you mean " + ", ".join(f"'{n}'" for n in near) + "?"
    if list_known and known and len(known) <= 8:
        return "; known: " + ", ".join(known)
    return ""
