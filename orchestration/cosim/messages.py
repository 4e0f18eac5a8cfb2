"""How the engine's messages are written: numbers in short form, problems under their cause.

:func:`short` prints a number as a person reads it (``117.6``, not ``117.60000000000001``);
:func:`fold` lists problems and warnings with those that only follow from one cause (an unknown
instance named by twelve connections) folded into one line after the first, the cause.
"""
from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from typing import Any

#: Significant digits of the longest exact form :func:`short` prints; a float that needs more
#: is printed to six.
_EXACT_DIGITS = 10


def short(value: Any) -> str:
    """A number in a message, in short form.

    The shortest of up to ten significant digits that is the value to 1e-12 relative
    (``117.6``, ``0.001``, ``1.23456789``), else six (``0.0833333``); Python's ``repr``
    style, so ``18.0`` and ``1e-07`` read as they do in a TOML file. Tuples and lists of
    numbers element by element; anything else is ``repr``.

    Parameters
    ----------
    value : Any
        A float (or int, tuple, list, or anything else).

    Returns
    -------
    str
        The text to print.

    Examples
    --------
    >>> short(12 * 9.8), short(1 / 12), short(0.001), short(1e9), short((0.1 + 0.2, 0.0))
    ('117.6', '0.0833333', '0.001', '1000000000.0', '(0.3, 0.0)')
    """
    if isinstance(value, tuple):
        inner = ", ".join(short(v) for v in value)
        return f"({inner},)" if len(value) == 1 else f"({inner})"
    if isinstance(value, list):
        return "[" + ", ".join(short(v) for v in value) + "]"
    if isinstance(value, int) and not isinstance(value, bool) and abs(value) >= 10**20:
        text = str(abs(value))
        return f"{'-' if value < 0 else ''}{text[:6]}...({len(text)} digits)"
    if not isinstance(value, float) or not math.isfinite(value) or value == 0.0:
        return repr(value)
    for digits in range(1, _EXACT_DIGITS + 1):
        rounded = float(f"{value:.{digits}g}")
        if abs(rounded - value) <= 1e-12 * abs(value):
            return repr(rounded)
    return repr(float(f"{value:.6g}"))


def _counted(n: int, what: str) -> str:
    return f"{n} {what}{'s' if n != 1 else ''}"


def _follow(n: int) -> str:
    return "follows" if n == 1 else "follow"


def fold(problems: Sequence[str], warnings: Sequence[str],
         causes: Mapping[str, str]) -> tuple[list[str], list[str]]:
    """The problems and warnings to print, those that follow from one cause folded.

    Of the messages that follow from one cause (``causes[message]``, a phrase such as ``"the
    unknown instance 'controler'"``), the first problem is kept, the cause, and the rest are
    counted in one line after it: ``"and 11 more that follow from the unknown instance
    'controler'"`` (the warnings that follow from it are counted there too). A cause with
    warnings only keeps its first warning and counts the others after it.

    Parameters
    ----------
    problems, warnings : sequence of str
        Every message, in the order found.
    causes : mapping
        Message -> the cause it follows from, for the messages that follow from one.

    Returns
    -------
    tuple of (list of str, list of str)
        The problem lines and the warning lines; a folded count is a line of its own, starting
        with ``"and "``, right after the message it follows.
    """
    def grouped(messages: Sequence[str]) -> dict[str, int]:
        out: dict[str, int] = {}
        for m in messages:
            if m in causes:
                out[causes[m]] = out.get(causes[m], 0) + 1
        return out

    n_problems, n_warnings = grouped(problems), grouped(warnings)
    shown_problems: list[str] = []
    seen: set[str] = set()
    for m in problems:
        cause = causes.get(m)
        if cause in seen:
            continue
        shown_problems.append(m)
        if cause is None:
            continue
        seen.add(cause)
        more, n_warn = n_problems[cause] - 1, n_warnings.pop(cause, 0)
        if more and n_warn:
            shown_problems.append(f"and {_counted(more, 'more problem')} and "
                                  f"{_counted(n_warn, 'warning')} that follow from {cause}")
        elif more or n_warn:
            counted = f"{more} more" if more else _counted(n_warn, "warning")
            shown_problems.append(f"and {counted} that {_follow(more + n_warn)} from {cause}")
    shown_warnings: list[str] = []
    for m in warnings:
        cause = causes.get(m)
        if cause in seen:
            continue
        shown_warnings.append(m)
        if cause is None:
            continue
        seen.add(cause)
        more = n_warnings[cause] - 1
        if more:
            shown_warnings.append(f"and {_counted(more, 'more warning')} that {_follow(more)} "
                                  f"from {cause}")
    return shown_problems, shown_warnings


#: Control characters (C0 but tab and newline, DEL, C1) and the Unicode marks that reorder or hide
#: text on a terminal: escaped by :func:`printable`.
_CONTROL = re.compile("[\x00-\x08\x0b-\x1f\x7f-\x9f\u200b-\u200f\u2028-\u202e\u2066-\u2069\ufeff]")
_CONTROL_ALL = re.compile("[\x00-\x1f\x7f-\x9f\u200b-\u200f\u2028-\u202e\u2066-\u2069\ufeff]")


def printable(text: str, *, lines: bool = True) -> str:
    r"""``text`` with its control characters escaped, so that printing it moves no cursor.

    A terminal obeys an escape sequence in a title, a name or a path (``\x1b[2J`` clears the
    screen, ``\r`` overwrites the line); each such character becomes its Python escape
    (``\x1b``, ``\r``, ``\u202e``).

    Parameters
    ----------
    text : str
        Text to print (a message, a title, a path).
    lines : bool
        Keep newlines and tabs (a message of several lines); False escapes them too (a title or
        a name, which is one line).

    Returns
    -------
    str

    Examples
    --------
    >>> printable("\x1b[31mred\x07 title\nsecond line")
    '\\x1b[31mred\\x07 title\nsecond line'
    >>> printable("plant\n", lines=False)
    'plant\\n'
    """
    pattern = _CONTROL if lines else _CONTROL_ALL
    return pattern.sub(lambda m: repr(m.group())[1:-1], text)
