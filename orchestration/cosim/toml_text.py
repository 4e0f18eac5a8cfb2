"""TOML text: where each key and array element is (its line), and tables written back as text.

``tomllib`` reads a TOML text into tables but keeps no positions. :func:`key_lines` scans the same
text once more and gives the line (1-based) of every key, table header, array-of-tables element
and array element, by its path as the tables hold it: ``("simulation", "stop")``,
``("instances", "plant", "parameters", "mass")``, ``("connections", 3)`` (the fourth element),
``("timetable", 0, "times")`` (the first ``[[timetable]]``). A table known only from a header or a
dotted key (``[instances.plant]`` makes ``("instances",)``) has the line where it is first named.

The scanner is no TOML parser: it runs after ``tomllib`` has accepted the text, so it skips what
it does not need (values' contents, escapes) and checks nothing.

:func:`dumps` writes tables (as ``tomllib`` reads them) as a TOML text that reads back to the same
tables, in the shape of the shipped scenarios: ``[table]`` headers for the top-level tables and
the tables in them (``[instances.plant]``), deeper tables inline (``parameters = { ... }``), long
arrays one element per line. :func:`string_text`, :func:`key_text` and :func:`value_text` write
one string, key or value (the TOML exporter writes its values with them).
"""
from __future__ import annotations

import datetime
import json
import re
import sys
from typing import Any

if sys.version_info >= (3, 11):
    import tomllib
else:                        # Python 3.10 (pyproject installs tomli there)
    import tomli as tomllib

#: A value's place in the tables: keys, and indices (0-based) into arrays.
KeyPath = tuple[str | int, ...]

_BARE = re.compile(r"[A-Za-z0-9_-]+")
_SPACE = " \t"
_SCALAR = re.compile(r"[^,\]}#\r\n]*")


class _Scanner:
    def __init__(self, text: str):
        self.text = text
        self.i = 0
        self.line = 1
        self.lines: dict[KeyPath, int] = {}
        #: path of an array of tables -> how many elements it has so far
        self.arrays: dict[KeyPath, int] = {}

    # -- characters ------------------------------------------------------------------------------
    def peek(self, n: int = 1) -> str:
        return self.text[self.i:self.i + n]

    def advance(self, n: int = 1) -> None:
        self.line += self.text.count("\n", self.i, self.i + n)
        self.i += n

    def skip_space(self, newlines: bool = False) -> None:
        """Skip blanks (and, with ``newlines``, line ends and comments)."""
        while self.i < len(self.text):
            c = self.text[self.i]
            if c in _SPACE or (newlines and c in "\r\n"):
                self.advance()
            elif newlines and c == "#":
                self.skip_comment()
            else:
                return

    def skip_comment(self) -> None:
        end = self.text.find("\n", self.i)
        self.advance((len(self.text) if end < 0 else end) - self.i)

    def skip_string(self) -> None:
        """Skip a string of any of TOML's four kinds, starting at its opening quote."""
        q = self.text[self.i]
        if self.peek(3) == q * 3:
            end = self.text.find(q * 3, self.i + 3)
            while q == '"' and self._escaped(end):
                end = self.text.find(q * 3, end + 1)
            while self.text[end + 3:end + 4] == q:     # up to two quotes just before the end
                end += 1
            self.advance(end + 3 - self.i)
            return
        end = self.text.find(q, self.i + 1)
        while q == '"' and self._escaped(end):
            end = self.text.find(q, end + 1)
        self.advance(end + 1 - self.i)

    def _escaped(self, j: int) -> bool:
        """Whether the character at ``j`` follows an odd number of backslashes."""
        k = j
        while k > 0 and self.text[k - 1] == "\\":
            k -= 1
        return (j - k) % 2 == 1

    # -- keys ------------------------------------------------------------------------------------
    def key(self) -> list[str]:
        """A dotted key's parts, decoded."""
        parts = []
        while True:
            self.skip_space()
            start = self.i
            if self.peek() in "\"'":
                self.skip_string()
                parts.append(next(iter(tomllib.loads(f"{self.text[start:self.i]} = 0"))))
            else:
                m = _BARE.match(self.text, self.i)
                assert m is not None, f"no key at line {self.line}"   # tomllib accepted it
                self.advance(m.end() - self.i)
                parts.append(m.group())
            self.skip_space()
            if self.peek() != ".":
                return parts
            self.advance()

    def note(self, path: KeyPath, line: int) -> None:
        self.lines.setdefault(path, line)

    def note_parents(self, path: KeyPath, line: int) -> None:
        for n in range(1, len(path)):
            self.note(path[:n], line)

    # -- the document ----------------------------------------------------------------------------
    def document(self) -> dict[KeyPath, int]:
        table: KeyPath = ()
        while True:
            self.skip_space(newlines=True)
            if self.i >= len(self.text):
                return self.lines
            if self.peek() == "[":
                table = self.header()
            else:
                self.key_value(table)

    def header(self) -> KeyPath:
        """A ``[table]`` or ``[[array]]`` header: the path of the table it opens."""
        line = self.line
        array = self.peek(2) == "[["
        self.advance(2 if array else 1)
        parts = self.key()
        self.advance(2 if array else 1)
        path: KeyPath = ()
        for n, part in enumerate(parts):
            path += (part,)
            if path in self.arrays and (n < len(parts) - 1 or not array):
                path += (self.arrays[path] - 1,)      # the last element of an array of tables
        if array:
            self.arrays[path] = self.arrays.get(path, 0) + 1
            self.note(path, line)
            path += (self.arrays[path] - 1,)
        self.note_parents(path, line)
        self.note(path, line)
        return path

    def key_value(self, table: KeyPath) -> None:
        line = self.line
        path = table + tuple(self.key())
        self.note_parents(path, line)
        self.note(path, line)
        self.advance()            # '='
        self.skip_space()
        self.value(path)

    def value(self, path: KeyPath) -> None:
        c = self.peek()
        if c in "\"'":
            self.skip_string()
        elif c == "[":
            self.array(path)
        elif c == "{":
            self.inline_table(path)
        else:                     # a number, boolean or date: up to the next delimiter
            m = _SCALAR.match(self.text, self.i)
            assert m is not None
            self.advance(m.end() - self.i)

    def array(self, path: KeyPath) -> None:
        self.advance()            # '['
        n = 0
        while True:
            self.skip_space(newlines=True)
            if self.peek() == "]":
                self.advance()
                return
            if self.peek() == ",":
                self.advance()
                continue
            self.note(path + (n,), self.line)
            self.value(path + (n,))
            n += 1

    def inline_table(self, path: KeyPath) -> None:
        self.advance()            # '{'
        while True:
            self.skip_space()
            if self.peek() == "}":
                self.advance()
                return
            if self.peek() == ",":
                self.advance()
                continue
            self.key_value(path)


def key_lines(text: str) -> dict[KeyPath, int]:
    r"""The line (1-based) of every key, table, array element of the TOML ``text``, by path.

    Parameters
    ----------
    text : str
        A TOML document ``tomllib`` reads without error.

    Returns
    -------
    dict
        ``path -> line``, a path being the keys and array indices (0-based) leading to the value
        in the tables ``tomllib.loads(text)`` gives.

    Examples
    --------
    >>> lines = key_lines('a = [\n  "x",\n  "y",\n]\n[t]\nk = { "b.c" = 1 }\n')
    >>> lines[("a", 1)], lines[("t",)], lines[("t", "k", "b.c")]
    (3, 5, 6)
    """
    return _Scanner(text).document()


# -- writing -------------------------------------------------------------------------------------
#: Longest line :func:`dumps` writes an array or an inline table on (else one element per line,
#: or a [table]).
WIDTH = 99


def string_text(s: str) -> str:
    """``s`` as a TOML basic string."""
    return json.dumps(s, ensure_ascii=False).replace("\x7f", "\\u007f")


def key_text(k: str) -> str:
    """``k`` as a TOML key: bare if it can be, else quoted."""
    return k if _BARE.fullmatch(k) else string_text(k)


def value_text(v: Any) -> str:
    """``v`` (a value as ``tomllib`` reads it) as TOML text on one line.

    Raises
    ------
    ValueError
        For a value TOML has no form for (None, an object).
    """
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, str):
        return string_text(v)
    if isinstance(v, (datetime.date, datetime.time)):
        return v.isoformat()
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(value_text(x) for x in v) + "]"
    if isinstance(v, dict):
        items = ", ".join(f"{key_text(k)} = {value_text(x)}" for k, x in v.items())
        return "{ " + items + " }" if items else "{}"
    raise ValueError(f"cannot write {v!r} as a TOML value")


def dumps(tables: dict[str, Any], comments: tuple[str, ...] = ()) -> str:
    """The TOML text of ``tables``, headed by ``comments`` (one ``#`` line each).

    Examples
    --------
    >>> print(dumps({"title": "t", "simulation": {"stop": 1.0},
    ...              "instances": {"a": {"fmu": "A", "parameters": {"k": 2}}}}), end="")
    title = "t"
    <BLANKLINE>
    [simulation]
    stop = 1.0
    <BLANKLINE>
    [instances.a]
    fmu = "A"
    parameters = { k = 2 }
    """
    lines = [f"# {c}" for c in comments]
    _table(lines, (), tables)
    return "\n".join(lines).strip("\n") + "\n"


def _is_table_array(v: Any) -> bool:
    return isinstance(v, list) and bool(v) and all(isinstance(x, dict) for x in v)


def _section(path: KeyPath, v: Any) -> bool:
    """Whether the value at ``path`` is written under a header of its own.

    The top-level tables and arrays of tables, the tables in the top-level tables, and deeper tables
    too long for a line.
    """
    if isinstance(v, dict):
        return len(path) <= 2 or len(value_text(v)) > WIDTH
    return len(path) == 1 and _is_table_array(v)


def _table(lines: list[str], path: KeyPath, table: dict[str, Any]) -> None:
    inline = {k: v for k, v in table.items() if not _section(path + (k,), v)}
    sections = {k: v for k, v in table.items() if k not in inline}
    header = ".".join(key_text(str(k)) for k in path)
    if path and (inline or not sections):
        lines += ["", f"[{header}]"]
    for k, v in inline.items():
        lines += _key_value(k, v)
    for k, v in sections.items():
        if isinstance(v, dict):
            _table(lines, path + (k,), v)
            continue
        for element in v:
            lines += ["", f"[[{'.'.join(key_text(str(p)) for p in path + (k,))}]]"]
            for kk, vv in element.items():
                lines += _key_value(kk, vv)


def _key_value(k: str, v: Any) -> list[str]:
    one = f"{key_text(k)} = {value_text(v)}"
    if not isinstance(v, list) or len(one) <= WIDTH:
        return [one]
    return [f"{key_text(k)} = ["] + [f"    {value_text(x)}," for x in v] + ["]"]
