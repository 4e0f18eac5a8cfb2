"""Reading a study's record, ``runs.jsonl``, line by line, damaged lines kept aside.

A line of the record is one JSON object, the record of a finished run (see
:mod:`orchestration.study.table`). A line that is not one (not UTF-8, not JSON, not an object,
a field of the wrong type, a line cut short by a kill) is *damaged*: :func:`read_lines` returns
it with its line number and what is wrong, and :class:`~orchestration.study.table.RunTable`
moves it, byte for byte, to ``runs.rejected.jsonl`` beside the record, says so, and does its run
again (unless an intact line records that run too). Nothing of a damaged line is used.
"""
from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Any

REJECTED_NAME = "runs.rejected.jsonl"

#: The fields a record may have and what each must hold (``key`` and ``status`` are required).
_TEXT = ("key", "status", "scenario", "scenario_hash", "message", "worker", "components",
         "finished")
_NUMBER_OR_NULL = ("stop", "wall_time_s")


@dataclass(frozen=True)
class Damaged:
    """A damaged line of a record: its number (1-based), its bytes and what is wrong."""

    line: int
    raw: bytes
    why: str


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _what(v: Any) -> str:
    text = json.dumps(v, ensure_ascii=True, default=str)
    return f"{type(v).__name__} {text[:40]}{'...' if len(text) > 40 else ''}"


def record_problem(rec: Any) -> str | None:
    """What is wrong with a parsed line ``rec`` as the record of a run, or None.

    Parameters
    ----------
    rec : object
        The line as :func:`json.loads` gives it.

    Returns
    -------
    str or None
        A phrase such as ``"its 'metrics' is a str "x", not an object"``.
    """
    if not isinstance(rec, dict):
        return f"it is a JSON {type(rec).__name__}, not an object"
    for field in ("key", "status"):
        if field not in rec:
            return f"it has no '{field}'"
    for field in _TEXT:
        if field in rec and not isinstance(rec[field], str):
            return f"its '{field}' is a {_what(rec[field])}, not a string"
    if not rec["key"]:
        return "its 'key' is empty"
    for field in _NUMBER_OR_NULL:
        if rec.get(field) is not None and not _is_number(rec[field]):
            return f"its '{field}' is a {_what(rec[field])}, not a number or null"
    seed = rec.get("seed")
    if seed is not None and (not isinstance(seed, int) or isinstance(seed, bool)):
        return f"its 'seed' is a {_what(seed)}, not an integer or null"
    sets = rec.get("set", [])
    if not isinstance(sets, list) or not all(isinstance(s, str) for s in sets):
        return f"its 'set' is a {_what(sets)}, not a list of strings"
    return _mapping_problem(rec, "point", _is_scalar, "a number, string, boolean or null") \
        or _mapping_problem(rec, "metrics", _is_metric, "a number or null")


def _is_scalar(v: Any) -> bool:
    return v is None or isinstance(v, (str, bool)) or _is_number(v)


def _is_metric(v: Any) -> bool:
    return v is None or _is_number(v)


def _mapping_problem(rec: dict[str, Any], field: str, ok: Any, expected: str) -> str | None:
    m = rec.get(field, {})
    if not isinstance(m, dict):
        return f"its '{field}' is a {_what(m)}, not an object"
    for k, v in m.items():
        if not ok(v):
            return f"its '{field}' entry {k!r} is a {_what(v)}, not {expected}"
    return None


def read_lines(data: bytes) -> tuple[list[tuple[bytes, dict[str, Any]]], list[Damaged]]:
    """The intact records of a record file's bytes ``data``, and its damaged lines.

    Parameters
    ----------
    data : bytes
        The whole ``runs.jsonl``.

    Returns
    -------
    intact : list of (bytes, dict)
        Each intact line (without its line break) and its record, in file order.
    damaged : list of Damaged
        The others; blank lines are neither.
    """
    intact: list[tuple[bytes, dict[str, Any]]] = []
    damaged: list[Damaged] = []
    lines = data.split(b"\n")
    for number, raw in enumerate(lines, 1):
        if not raw.strip():
            continue
        last_cut = number == len(lines) and not data.endswith(b"\n")
        rec, why = _parse(raw)
        if why is None:
            intact.append((raw, rec))
        else:
            if last_cut:
                why += " (the last line, without a line break: cut short by a kill?)"
            damaged.append(Damaged(number, raw, why))
    return intact, damaged


def _no_constant(name: str) -> Any:
    raise ValueError(f"the literal {name}, which a record never holds")


def _parse(raw: bytes) -> tuple[Any, str | None]:
    """(the record, None), or (None, what is wrong with the line)."""
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as e:
        return None, f"not UTF-8 text (byte 0x{raw[e.start]:02x} at column {e.start + 1})"
    try:
        rec = json.loads(text, parse_constant=_no_constant)
    except RecursionError:
        return None, "not a record: JSON nested too deeply"
    except ValueError as e:
        return None, f"not valid JSON ({e})"
    return rec, record_problem(rec)
