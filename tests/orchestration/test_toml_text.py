"""TOML text: the line of every key and array element (for the loader's messages), and tables
written back as text that reads to the same tables."""
from __future__ import annotations

import sys
from pathlib import Path

import pytest

if sys.version_info >= (3, 11):
    import tomllib
else:
    import tomli as tomllib

from orchestration.cosim.toml_text import dumps, key_lines, value_text

ROOT = Path(__file__).resolve().parents[2]
SHIPPED = sorted((ROOT / "orchestration" / "scenarios").rglob("*.toml"))

#: Every kind of key, string and table TOML has, with the line each path starts on.
TRICKY = '''\
# a comment with = and [brackets]
"a.b" = 1   # a quoted key holding a dot
c.'d e'.f = "s # not a comment"
m = """line 2
line 3 \\""" still "" inside ""\"""
lit = \'\'\'x [
y\'\'\'
arr = [ [1, 2], [ {x = 1}, {y = "]"} ], ]   # nested
dt = 1979-05-27 07:32:00Z
[[t]]
a = 1
[t.sub]
b = 2
[[t]]
a = [
  "first",

  # between
  "second",
]
[[t.list]]
z = 1
'''
TRICKY_LINES = {("a.b",): 2, ("c",): 3, ("c", "d e", "f"): 3, ("m",): 4, ("lit",): 6,
                ("arr",): 8, ("arr", 1, 1, "y"): 8, ("dt",): 9, ("t",): 10, ("t", 0): 10,
                ("t", 0, "a"): 11, ("t", 0, "sub"): 12, ("t", 0, "sub", "b"): 13,
                ("t", 1): 14, ("t", 1, "a"): 15, ("t", 1, "a", 0): 16, ("t", 1, "a", 1): 19,
                ("t", 1, "list", 0, "z"): 22}


def paths(value, prefix=()):
    """Every path into ``value`` (tables and arrays), as tomllib reads it."""
    if isinstance(value, dict):
        for k, v in value.items():
            yield prefix + (k,)
            yield from paths(v, prefix + (k,))
    elif isinstance(value, list):
        for i, v in enumerate(value):
            yield prefix + (i,)
            yield from paths(v, prefix + (i,))


def test_the_lines_of_every_kind_of_key_and_value():
    lines = key_lines(TRICKY)
    assert set(lines) == set(paths(tomllib.loads(TRICKY)))
    assert {p: lines[p] for p in TRICKY_LINES} == TRICKY_LINES


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: f"{p.parent.name}/{p.stem}")
def test_every_value_of_a_shipped_file_has_a_line_and_its_text_reads_back(path):
    text = path.read_text(encoding="utf-8")
    tables = tomllib.loads(text)
    lines = key_lines(text)
    assert set(lines) == set(paths(tables))
    for p, n in lines.items():                 # a key's line names it (quoted or bare)
        if isinstance(p[-1], str) and p[-1] != "":
            assert p[-1] in text.splitlines()[n - 1], (p, n)
    assert tomllib.loads(dumps(tables)) == tables


def test_dumps_keeps_types_and_odd_keys_and_refuses_what_toml_cannot_hold():
    tables = {"title": 'quote " and \\ and \x7f', "n": [1, 1.0, -0.0, float("inf"), True],
              "t": {"a b": {"gain.k[1]": 2, "deep": {"x": [{"y": 1}]}}},
              "arr": [{"k": 1}, {"k": 2, "s": {"v": "w"}}]}
    back = tomllib.loads(dumps(tables, ("a comment",)))
    assert back == tables
    assert [type(v) for v in back["n"]] == [int, float, float, float, bool]
    with pytest.raises(ValueError, match="None"):
        value_text(None)
