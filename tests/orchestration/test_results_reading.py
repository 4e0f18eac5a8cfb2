"""Results read back exactly or refuse: a results folder written by the real writer, then
damaged the ways files get damaged (a header one name short, a short row, a byte order mark, a
name twice, a file cut short, rows that are not the metadata's, metadata of the wrong types or
not JSON), and column names that need quoting. Also the time column: a start time whose doubles
are too far apart for the base step is refused at load."""
from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from orchestration.cosim.results import read_results
from orchestration.cosim.results_folder import OutputError
from orchestration.cosim.results_writer import ResultsWriter

ROOT = Path(__file__).resolve().parents[2]
ROWS = 201


def _cli(args: list[str], cwd: Path) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.run([sys.executable, "-m", "orchestration", *args], capture_output=True,
                          text=True, env=env, cwd=cwd, timeout=300)


@pytest.fixture
def folder(tmp_path) -> Path:
    """A results folder of 201 rows (time, a.x, a.y), closed with status "ok"."""
    out = tmp_path / "res"
    w = ResultsWriter(out, ["a.x", "a.y"], {"instances": {"a": {"model": "M"}}})
    for i in range(ROWS):
        w.write(i * 0.01, np.array([float(i), -0.5 * i]))
    assert w.close("ok") == []
    return out


def _lines(folder: Path) -> list[str]:
    return (folder / "results.csv").read_text(encoding="utf-8").split("\n")


def _put(folder: Path, lines: list[str]) -> None:
    (folder / "results.csv").write_text("\n".join(lines), encoding="utf-8")


def _edit_metadata(folder: Path, **changes) -> None:
    meta = json.loads((folder / "metadata.json").read_text(encoding="utf-8"))
    meta.update(changes)
    for key in [k for k, v in changes.items() if v is None]:
        del meta[key]
    (folder / "metadata.json").write_text(json.dumps(meta), encoding="utf-8")


def header_one_name_short(folder):         # before: 0 rows, no error
    lines = _lines(folder)
    _put(folder, ["time,a.x", *lines[1:]])


def header_one_name_short_no_metadata(folder):
    header_one_name_short(folder)
    (folder / "metadata.json").unlink()


def short_row_in_the_middle(folder):       # before: 200 rows, no error
    lines = _lines(folder)
    lines[100] = lines[100].rsplit(",", 1)[0]
    _put(folder, lines)


def byte_order_mark(folder):               # before: "its first column is not 'time'"
    p = folder / "results.csv"
    p.write_bytes(b"\xef\xbb\xbf" + p.read_bytes())


def name_twice(folder):                    # before: a column silently lost
    lines = _lines(folder)
    _put(folder, ["time,a.x,a.x", *lines[1:]])
    _edit_metadata(folder, columns=None)


def cut_in_a_line(folder):                 # before: 98 rows, no error
    p = folder / "results.csv"
    data = p.read_bytes()
    p.write_bytes(data[:len(data) // 2])
    if p.read_bytes().endswith(b"\n"):
        p.write_bytes(data[:len(data) // 2 + 1])


def cut_at_a_line_break(folder):           # before: 99 rows while inspect said 201
    _put(folder, _lines(folder)[:101] + [""])


def columns_not_the_metadatas(folder):
    _edit_metadata(folder, columns=["time", "a.x", "b.y"])


def instances_of_the_wrong_type(folder):   # before: internal error: AttributeError in plot
    _edit_metadata(folder, instances=["a"])


def rows_of_the_wrong_type(folder):
    _edit_metadata(folder, rows="201")


DAMAGES = [
    (header_one_name_short, "its header (2 columns) is not the columns metadata.json lists (3)"),
    (header_one_name_short_no_metadata, "line 2 has 3 fields, the header 2"),
    (short_row_in_the_middle, "line 101 has 2 fields, the header 3"),
    (byte_order_mark, "starts with a UTF-8 byte order mark"),
    (name_twice, "the header names 'a.x' more than once"),
    (cut_in_a_line, "its last line is cut short"),
    (cut_at_a_line_break, "it has 100 complete rows, but metadata.json says the run wrote 201"),
    (columns_not_the_metadatas, "is not the columns metadata.json lists"),
    (instances_of_the_wrong_type, "'instances' is a list, expected an object"),
    (rows_of_the_wrong_type, "'rows' is a string, expected an integer"),
]


@pytest.mark.parametrize("damage, message", DAMAGES, ids=[d.__name__ for d, _ in DAMAGES])
def test_a_damaged_results_folder_is_an_error_naming_what_is_wrong(folder, damage, message):
    assert len(read_results(folder).time) == ROWS        # intact, it reads
    damage(folder)
    with pytest.raises(OutputError, match=re.escape(message)) as e:
        read_results(folder)
    assert str(folder) in str(e.value)


def test_plot_of_metadata_with_wrong_types_is_a_clear_error(folder, tmp_path):
    instances_of_the_wrong_type(folder)
    proc = _cli(["plot", str(folder)], tmp_path)
    assert proc.returncode == 1, proc.stderr
    assert "'instances' is a list, expected an object" in proc.stderr
    assert "internal error" not in proc.stderr and "Traceback" not in proc.stderr


def test_metadata_that_is_not_json_does_not_block_reading_the_rows(folder):
    """Before: ``cannot read .../metadata.json``, no rows."""
    (folder / "metadata.json").write_text('{"status": "ok", "rows": 2', encoding="utf-8")
    r = read_results(folder)
    assert len(r.time) == ROWS and np.array_equal(r["a.x"], np.arange(ROWS, dtype=float))
    assert r.metadata == {}
    assert len(r.problems) == 1 and "is not valid JSON" in r.problems[0]
    assert str(folder / "metadata.json") in r.problems[0]


def test_column_names_with_commas_quotes_and_line_breaks_read_back_exactly(tmp_path):
    """FMI allows any flat name; before: the header was written unquoted and read back as
    other columns or none."""
    names = ["a.x,y", 'b."q"', "c.line\nbreak", "d.cr\rhere", "e.plain[1]"]
    data = np.arange(30, dtype=float).reshape(6, 5) * 0.25
    w = ResultsWriter(tmp_path / "res", names, {})
    for i, row in enumerate(data):
        w.write(i * 0.5, row)
    w.close("ok")
    r = read_results(tmp_path / "res")
    assert r.columns == names
    assert np.array_equal(np.column_stack([r[n] for n in names]), data)
    assert np.array_equal(r.time, np.arange(6) * 0.5)


def _default_with(tmp_path: Path, start: str, stop: str) -> Path:
    text = (ROOT / "orchestration" / "scenarios" / "default.toml").read_text(encoding="utf-8")
    text = re.sub(r"(?m)^start = .*$", f"start = {start}", text)
    text = re.sub(r"(?m)^stop = .*$", f"stop = {stop}", text)
    p = tmp_path / "late.toml"
    p.write_text(text, encoding="utf-8")
    return p


def test_a_start_time_too_large_for_the_base_step_is_refused_at_load(tmp_path):
    """start = 1e16 s, 1 ms steps: doubles there are 2 s apart. Before: "OK", and a run gave
    three distinct times in 401 rows, exit 0."""
    proc = _cli(["validate", str(_default_with(tmp_path, "1e16", "10000000000000004.0")),
                 "--backend", "inprocess"], tmp_path)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert ("the base step 0.001 s is too small for times as large as 10000000000000004 s: "
            "doubles there are 2 s apart") in proc.stderr
    assert "2048 s or more here" in proc.stderr


def test_a_start_time_like_a_unix_time_is_accepted(tmp_path):
    """1.7e9 s (seconds since 1970) with 1 ms steps: doubles 2.4e-7 s apart, 4194 per step."""
    # in-process: whether the FMUs are built yet in fmus/build is not what this test is about
    proc = _cli(["validate", str(_default_with(tmp_path, "1.7e9", "1700000180.0")),
                 "--backend", "inprocess"], tmp_path)
    assert proc.returncode == 0, proc.stderr
