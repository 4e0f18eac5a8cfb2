"""Results files: rows streamed to CSV and read back exactly; a crash part-way loses nothing
written before it."""
from __future__ import annotations

import json

import numpy as np
import pytest

from orchestration.cosim.results import read_results
from orchestration.cosim.results_writer import ResultsWriter


def test_rows_round_trip_exactly_and_metadata_records_the_outcome(tmp_path):
    rng = np.random.default_rng(1)
    data = rng.standard_normal((50, 3)) * 10.0 ** rng.integers(-300, 300, (50, 3))
    w = ResultsWriter(tmp_path, ["a.x", "b.y[1]", "b.y[2]"], {"algorithm": "jacobi"})
    assert json.loads((tmp_path / "metadata.json").read_text())["status"] == "running"
    for i, row in enumerate(data):
        w.write(i * 0.1, row)
    w.close("ok", wall_time_s=1.5)
    r = read_results(tmp_path / "results.csv")
    assert np.array_equal(r.time, np.arange(50) * 0.1)
    assert np.array_equal(np.column_stack([r["a.x"], r["b.y[1]"], r["b.y[2]"]]), data)
    assert np.array_equal(r.vector("b.y"), data[:, 1:])
    assert r.metadata["status"] == "ok" and r.metadata["rows"] == 50
    assert r.metadata["wall_time_s"] == 1.5 and r.metadata["algorithm"] == "jacobi"
    with pytest.raises(KeyError, match="did you mean"):
        r["a.xx"]


def test_flushed_rows_survive_a_crash_and_a_cut_line_is_ignored(tmp_path):
    w = ResultsWriter(tmp_path, ["s"], {})
    for i in range(5):
        w.write(float(i), np.array([2.0 * i]))
    w.flush(force=True)
    # the process dies here: no close(); simulate a half-written last line as well
    with open(tmp_path / "results.csv", "a") as f:
        f.write("5.0,1")
    r = read_results(tmp_path)
    assert np.array_equal(r.time, np.arange(5.0)) and np.array_equal(r["s"], 2.0 * np.arange(5))
    assert r.metadata["status"] == "running"


def _write_all(folder, formatter, rows, times):
    w = ResultsWriter(folder, ["a", "b", "c"], {}, formatter=formatter)
    for t, row in zip(times[:10].tolist(), rows[:10]):
        w.write(t, row)                        # a new array each time
    held = np.empty(3)
    for t, row in zip(times[10:20].tolist(), rows[10:20]):
        held[:] = row                          # the same array, refilled (the master's way)
        w.write(t, held)
    w.write(float(times[20]), np.repeat(rows, 2, axis=1)[20, ::2])   # a strided view
    w.write(float(times[21]), rows[21].astype(np.float32).astype(np.float64))  # another type
    w.write_rows(np.column_stack([times[22:], rows[22:]]))
    w.write_rows(np.empty((0, 4)))
    w.close("ok")
    return (folder / "results.csv").read_bytes(), w.rows


def test_the_native_formatter_writes_the_bytes_repr_writes(tmp_path):
    """Rows through the C formatter (one at a time, or a block) are repr's text, byte for
    byte; the default (no formatter) writes them with repr."""
    from orchestration.cosim import native_steps

    formatter = native_steps.row_formatter()
    if formatter is None:
        pytest.skip("the native library cannot be built here")
    rng = np.random.default_rng(3)
    rows = rng.standard_normal((40, 3)) * 10.0 ** rng.integers(-320, 300, (40, 3))
    rows[21] = rng.standard_normal(3)
    rows[5] = [0.0, -0.0, 1e16]
    rows[21] = rows[21].astype(np.float32)
    times = np.arange(40) * 0.001
    native, n_native = _write_all(tmp_path / "native", formatter, rows, times)
    python, n_python = _write_all(tmp_path / "python", None, rows, times)
    lines = ["time,a,b,c"] + [",".join(map(repr, [float(t), *r])) for t, r in
                              zip(times.tolist(), rows.tolist())]
    assert native == python == ("\n".join(lines) + "\n").encode()
    assert n_native == n_python == 40
