"""Nothing outside a results folder is written, and nothing waits on a pipe in it: every file
the tool writes there (the lock, ``results.csv``, ``metadata.json``, the figures, a study's
tables) is created anew and renamed into place, and a symbolic link, a hard-linked lock, a named
pipe in its place is refused with a message naming it; the file a link points to is left as it
was. Also the final metadata of a run on a disk that fills up, whatever the size of the scenario
it embeds. Real runs of ``biplane-cosim`` in subprocesses, real links and pipes, a real tmpfs."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import mounted_tmpfs
from orchestration.cosim.results import read_results
from orchestration.cosim.results_folder import LOCK_NAME, OutputError
from orchestration.study.table import RunTable

ROOT = Path(__file__).resolve().parents[2]

SMALL = """
[simulation]
stop = 0.3
base_step = 0.1
[instances.a]
fmu = "{CosimFirstOrder}"
parameters = { u = 1.0 }
"""

PRECIOUS = "precious data, not the tool's\n"


def _cli(args: list[str], cwd: Path, timeout: float = 120) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.run([sys.executable, "-m", "orchestration", *args], capture_output=True,
                          text=True, env=env, cwd=cwd, timeout=timeout)


def strict_json(path: Path) -> dict:
    def refuse(name: str) -> None:
        raise AssertionError(f"{path} contains the non-JSON literal {name}")
    return json.loads(path.read_text(encoding="utf-8"), parse_constant=refuse)


@pytest.fixture
def precious(tmp_path) -> Path:
    """A file outside the results folder that links in it point to."""
    p = tmp_path / "precious.txt"
    p.write_text(PRECIOUS)
    return p


@pytest.mark.parametrize("link", ["symlink", "hardlink"])
def test_a_lock_file_that_is_a_link_is_refused_and_its_target_kept(write_scenario, tmp_path,
                                                                   precious, link):
    """Before: the target was overwritten with the lock's JSON and 128 KiB of spaces, exit 0."""
    out = tmp_path / "out"
    out.mkdir()
    lock = out / LOCK_NAME
    lock.symlink_to(precious) if link == "symlink" else os.link(precious, lock)
    proc = _cli(["run", str(write_scenario(SMALL)), "--out", str(out), "--quiet", "--no-plots"],
                tmp_path)
    assert proc.returncode == 1, proc.stderr
    assert f"refusing to use the lock file {lock}" in proc.stderr
    assert ("symbolic link" if link == "symlink" else "hard link") in proc.stderr
    assert "Traceback" not in proc.stderr
    assert precious.read_text() == PRECIOUS
    assert not (out / "results.csv").exists()


def test_run_overwrite_does_not_truncate_what_results_csv_links_to(write_scenario, tmp_path,
                                                                    precious):
    """Before: ``run --overwrite`` truncated the target and wrote the rows into it."""
    out = tmp_path / "out"
    out.mkdir()
    (out / "results.csv").symlink_to(precious)
    proc = _cli(["run", str(write_scenario(SMALL)), "--out", str(out), "--quiet", "--no-plots",
                 "--overwrite"], tmp_path)
    assert proc.returncode == 1, proc.stderr
    assert f"refusing to write {out / 'results.csv'}: it is a symbolic link" in proc.stderr
    assert precious.read_text() == PRECIOUS
    assert (out / "results.csv").is_symlink()
    assert not (out / LOCK_NAME).exists()


def test_plot_does_not_write_through_a_figure_link(tmp_path, precious):
    """Before: ``plot`` wrote the PNG into the file ``tracking.png`` linked to."""
    out = tmp_path / "out"
    proc = _cli(["run", "default", "--out", str(out), "--stop", "0.05", "--quiet", "--no-plots"],
                tmp_path)
    assert proc.returncode == 0, proc.stderr
    (out / "tracking.png").symlink_to(precious)
    proc = _cli(["plot", str(out)], tmp_path)
    assert proc.returncode == 1, proc.stderr
    assert f"refusing to write {out / 'tracking.png'}: it is a symbolic link" in proc.stderr
    assert precious.read_text() == PRECIOUS
    assert not [p for p in out.iterdir() if p.name.endswith(".tmp")]   # no temporary left


@pytest.mark.parametrize("name", ["results.csv", "metadata.json"])
def test_a_named_pipe_in_the_results_folder_is_refused_not_waited_on(write_scenario, tmp_path,
                                                                     name):
    """Before: ``run --overwrite`` blocked forever in ``open()`` of the pipe (a SIGINT or
    SIGTERM only set a flag and the call was retried), here until the timeout."""
    out = tmp_path / "out"
    out.mkdir()
    os.mkfifo(out / name)
    proc = _cli(["run", str(write_scenario(SMALL)), "--out", str(out), "--quiet", "--no-plots",
                 "--overwrite"], tmp_path, timeout=60)
    assert proc.returncode == 1, proc.stderr
    assert f"refusing to write {out / name}: it is a named pipe" in proc.stderr
    assert not (out / LOCK_NAME).exists()


def test_a_named_pipe_as_metadata_does_not_block_reading_the_results(write_scenario, tmp_path):
    """``read_results`` never opens a pipe for reading (it would wait for a writer)."""
    out = tmp_path / "out"
    assert _cli(["run", str(write_scenario(SMALL)), "--out", str(out), "--quiet"],
                tmp_path).returncode == 0
    (out / "metadata.json").unlink()
    os.mkfifo(out / "metadata.json")
    r = read_results(out)
    assert len(r.time) == 4 and r.metadata == {}
    assert "named pipe" in r.problems[0] and str(out / "metadata.json") in r.problems[0]


def test_a_study_table_that_is_a_link_is_refused_and_its_target_kept(tmp_path, precious):
    """A study's ``runs.csv`` (and its other tables) are written like a run's files."""
    out = tmp_path / "study"
    table = RunTable(out)
    (out / "runs.csv").symlink_to(precious)
    with pytest.raises(OutputError, match="runs.csv: it is a symbolic link"):
        table.write_csv(None, [])
    assert precious.read_text() == PRECIOUS
    (out / "runs.csv").unlink()
    assert table.write_csv(None, []).read_text().startswith("key,scenario,seed,status")


@pytest.fixture
def small_disk(tmp_path):
    """A 1 MiB tmpfs (root only; skipped where it cannot be mounted)."""
    yield from mounted_tmpfs(tmp_path / "disk", "1m")


def test_a_full_disk_leaves_a_true_status_whatever_the_size_of_the_scenario(small_disk,
                                                                            tmp_path):
    """A scenario of 300 kB (a long comment) is embedded in the metadata. Before: the final
    metadata did not fit in the fixed 128 KiB reserve, "status": "running" was left."""
    text = (ROOT / "orchestration" / "scenarios" / "default.toml").read_text(encoding="utf-8")
    scenario = tmp_path / "long.toml"
    scenario.write_text(text + "\n# " + "x" * 300_000 + "\n", encoding="utf-8")
    out = small_disk / "res"
    proc = _cli(["run", str(scenario), "--out", str(out), "--stop", "10", "--quiet",
                 "--no-plots"], tmp_path)
    assert proc.returncode == 1, proc.stderr
    assert "No space left on device" in proc.stderr and "Traceback" not in proc.stderr
    meta = strict_json(out / "metadata.json")
    assert meta["status"] == "failed" and "No space left on device" in meta["error"]
    assert len(meta["scenario"]["content"]) > 300_000
    r = read_results(out)
    assert meta["rows"] == len(r.time) > 10
    assert not (out / LOCK_NAME).exists()


def test_metadata_too_large_for_the_full_disk_is_written_short_and_both_failures_kept(
        small_disk):
    """The outcome (here 1.2 MB of FMU log lines) does not fit even in the reserve: the
    metadata is written without the scenario's text and the logs, with a true status and both
    failures. Before: "status": "running" was left and the second failure only returned."""
    import numpy as np

    from orchestration.cosim.results_writer import ResultsWriter

    out = small_disk / "res"
    w = ResultsWriter(out, ["x"], {"scenario": {"file": "s.toml", "content": "y" * 1000}})
    w.write(0.0, np.array([1.0]))
    with open(small_disk / "filler", "wb") as f:        # the disk fills up
        with pytest.raises(OSError, match="No space left"):
            while True:
                f.write(b"\0" * 65536)
                f.flush()
    problems = w.close("failed", "cannot write results.csv: No space left on device",
                       fmu_log={"a": ["z" * 1000] * 1200})
    meta = strict_json(out / "metadata.json")
    assert meta["status"] == "failed" and meta["error"].startswith("cannot write results.csv")
    assert meta["fmu_log"] == {} and "content" not in meta["scenario"]
    assert meta["scenario"]["file"] == "s.toml" and "disk is full" in meta["shortened"]
    assert any(f"cannot write {out / 'metadata.json'}: No space left" in p
               for p in meta["problems"])
    assert any("No space left" in p for p in problems)
    assert any("written without the scenario's content" in p for p in problems)
    assert not (out / LOCK_NAME).exists()
    assert not [p for p in out.iterdir() if p.name.endswith(".tmp")]
