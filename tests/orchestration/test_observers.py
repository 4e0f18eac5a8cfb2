"""The master's observers: what it tells them, in which order, and the three it has."""
from __future__ import annotations

import json

import numpy as np
import pytest

from orchestration.cosim import native_steps
from orchestration.cosim.files import load_scenario
from orchestration.cosim.master import Master
from orchestration.cosim.observers import (
    CsvRecorder,
    MemoryRecorder,
    Observer,
    RunEnd,
    RunMetadata,
    RunStart,
)
from orchestration.cosim.results import read_results
from orchestration.cosim.results_folder import ResultsExist

RUN = """
[simulation]
stop = 0.35
base_step = 0.001
[instances.a]
fmu = "{CosimFirstOrder}"
parameters = { u = 1.0 }
[recording]
interval = 0.01
"""


class Journal(Observer):
    """Writes down every call; records through ``record`` only (the protocol's record_rows)."""

    def __init__(self) -> None:
        self.calls: list[str] = []
        self.rows: list[list[float]] = []
        self.start: RunStart | None = None
        self.end: RunEnd | None = None

    def run_started(self, run: RunStart) -> None:
        self.calls.append("started")
        self.start = run

    def record(self, t: float, row: np.ndarray) -> None:
        self.rows.append([t, *row.tolist()])

    def stepped(self, n: int, total: int) -> None:
        self.calls.append(f"stepped {n}/{total}")

    def run_ended(self, end: RunEnd) -> list[str]:
        self.calls.append(f"ended {end.status}")
        self.end = end
        return []


@pytest.mark.parametrize("native", [True, False], ids=["native loop", "python loop"])
def test_every_observer_gets_the_same_rows_and_the_calls_in_order(write_scenario, tmp_path,
                                                                  monkeypatch, native):
    if not native:
        monkeypatch.setenv(native_steps.NO_NATIVE_ENV, "1")
    journal, memory, meta = Journal(), MemoryRecorder(), RunMetadata()
    csv = CsvRecorder(tmp_path / "out")
    summary = Master(load_scenario(write_scenario(RUN)), [journal, csv, memory, meta]).run()
    assert summary.results_dir == tmp_path / "out"
    assert journal.calls == ["started", "stepped 350/350", "ended ok"]
    disk, kept = read_results(tmp_path / "out"), memory.results()
    assert len(journal.rows) == len(disk.time) == len(kept.time) == 36
    rows = np.array(journal.rows)
    assert (rows[:, 0] == disk.time).all() and (kept.time == disk.time).all()
    for j, name in enumerate(disk.columns, start=1):
        assert (rows[:, j] == disk[name]).all() and (kept[name] == disk[name]).all()
    assert journal.start is not None and journal.start.columns == disk.columns
    assert journal.end is not None and journal.end.steps_done == 350


def test_the_metadata_observer_holds_what_the_file_holds_but_the_folder_s_keys(write_scenario,
                                                                                tmp_path):
    meta = RunMetadata()
    Master(load_scenario(write_scenario(RUN)), [CsvRecorder(tmp_path / "out"), meta]).run()
    on_disk = json.loads((tmp_path / "out" / "metadata.json").read_text())
    folder_keys = ["columns", "replaced_earlier_results", "rows"]
    assert sorted(k for k in on_disk if k not in folder_keys) == sorted(meta.metadata)
    assert meta.metadata["status"] == "ok" and meta.metadata["steps_done"] == 350
    for key in ("scenario", "instances", "versions", "order", "statistics"):
        assert json.loads(json.dumps(meta.metadata[key])) == on_disk[key]


def test_an_observer_that_refuses_the_start_stops_the_run_and_ends_the_ones_before(
        write_scenario, tmp_path):
    sc = load_scenario(write_scenario(RUN))
    Master(sc, [CsvRecorder(tmp_path / "out")]).run()
    journal = Journal()
    with pytest.raises(ResultsExist):
        Master(sc, [journal, CsvRecorder(tmp_path / "out", overwrite=False)]).run()
    assert journal.calls == ["started", "ended failed"]
    assert journal.end is not None and "ResultsExist" in (journal.end.error or "")


def test_a_run_without_observers_records_nothing_and_runs(write_scenario):
    summary = Master(load_scenario(write_scenario(RUN))).run()
    assert summary.status == "ok" and summary.steps == 350 and summary.results_dir is None


def test_a_results_folder_is_an_observer_s_not_the_master_s(write_scenario, tmp_path):
    with pytest.raises(TypeError, match="CsvRecorder"):
        Master(load_scenario(write_scenario(RUN)), tmp_path / "out")  # type: ignore[arg-type]
