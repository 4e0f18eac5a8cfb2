"""Ctrl-C and SIGTERM stop a run at a step boundary, for real: ``biplane-cosim run`` of the
default scenario (its five FMUs) in a subprocess, signalled while it steps. Nothing is blamed on
an FMU; the rows so far, an exact ``steps_done`` and status "interrupted" are on disk; the
instances are terminated and freed, the temporary folder is gone, the exit status is 130 or 143,
and one line says where the partial results are. Also: one run per results folder (a lock
naming the pid, a dead run's lock taken over) and earlier results replaced only with
``--overwrite``."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from conftest import wait_stepping
from orchestration import load_scenario
from orchestration.cosim.master import Master, RunInterrupted
from orchestration.cosim.observers import CsvRecorder
from orchestration.cosim.results import read_results
from orchestration.cosim.results_folder import LOCK_NAME

ROOT = Path(__file__).resolve().parents[2]


def strict_json(path: Path) -> dict:
    """metadata.json parsed as strict JSON (no NaN or Infinity literals)."""
    def refuse(name: str) -> None:
        raise AssertionError(f"{path} contains the non-JSON literal {name}")
    return json.loads(path.read_text(encoding="utf-8"), parse_constant=refuse)


def start_run(tmp_path: Path, out: Path, *extra: str, stop: float = 120.0) -> subprocess.Popen:
    """``biplane-cosim run default`` in a subprocess with TMPDIR in ``tmp_path/tmp``."""
    tmpdir = tmp_path / "tmp"
    tmpdir.mkdir(exist_ok=True)
    env = dict(os.environ, PYTHONPATH=str(ROOT), TMPDIR=str(tmpdir))
    return subprocess.Popen(
        [sys.executable, "-m", "orchestration", "run", "default", "--out", str(out), "--stop",
         str(stop), "--no-plots", *extra],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env, cwd=tmp_path)


@pytest.mark.parametrize("sig, status", [(signal.SIGINT, 130), (signal.SIGTERM, 143)],
                         ids=["SIGINT", "SIGTERM"])
def test_a_signal_stops_the_run_cleanly_with_the_rows_so_far(tmp_path, sig, status):
    out = tmp_path / "out"
    proc = start_run(tmp_path, out)
    wait_stepping(proc, out)
    time.sleep(1.0)                       # well inside the loop, likely inside an FMU's Python
    proc.send_signal(sig)
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == status, stderr
    name = signal.Signals(sig).name
    assert "Traceback" not in stderr and "Fatal" not in stderr and "fmi2" not in stderr
    lines = [ln for ln in stderr.splitlines() if "partial results" in ln]
    assert len(lines) == 1 and f"interrupted by {name}" in lines[0] and str(out) in lines[0]
    meta = strict_json(out / "metadata.json")
    assert meta["status"] == "interrupted" and meta["interrupted"]["signal"] == name
    assert meta["failure"] is None and meta["error"] is None
    r = read_results(out)
    assert meta["rows"] == len(r.time) > 200
    # steps_done is exact: the last row (every 10 base steps) is at most 10 steps before it
    steps = meta["steps_done"]
    assert 0 <= steps * 0.001 - r.time[-1] < 0.01 + 1e-9
    assert meta["time_reached"] == pytest.approx(steps * 0.001)
    assert not list((tmp_path / "tmp").iterdir())     # the extraction folders are gone
    assert not (out / LOCK_NAME).exists()


@pytest.mark.parametrize("sig, status", [(signal.SIGINT, 130), (signal.SIGTERM, 143)],
                         ids=["SIGINT", "SIGTERM"])
def test_a_signal_while_the_fmus_are_built_removes_the_temporary_folders(tmp_path, sig, status):
    """Outside the stepping loop (here: building the FMUs into a fresh --fmu-dir) a signal
    unwinds the command, so the build's temporary folder goes too."""
    tmpdir = tmp_path / "tmp"
    proc = start_run(tmp_path, tmp_path / "out", "--fmu-dir", str(tmp_path / "fmus"))
    t_end = time.monotonic() + 60
    while not list(tmpdir.iterdir()):
        assert proc.poll() is None and time.monotonic() < t_end, proc.communicate()
        time.sleep(0.01)
    proc.send_signal(sig)
    _, stderr = proc.communicate(timeout=60)
    assert proc.returncode == status, stderr
    assert f"interrupted by {signal.Signals(sig).name}" in stderr and "Traceback" not in stderr
    assert not list(tmpdir.iterdir())


def test_a_second_run_into_a_running_folder_is_refused_and_earlier_results_kept(tmp_path):
    out = tmp_path / "out"
    first = start_run(tmp_path, out)
    wait_stepping(first, out, rows=50)
    for extra in ((), ("--overwrite",)):
        second = start_run(tmp_path, out, *extra, stop=1.0)
        _, err = second.communicate(timeout=120)
        assert second.returncode == 1, err
        assert f"is in use by another run (pid {first.pid}" in err and "Traceback" not in err
    # through the API (no early check in the CLI): the writer's own lock refuses it
    from orchestration.cosim.results_folder import FolderInUse
    from orchestration.cosim.results_writer import ResultsWriter
    with pytest.raises(FolderInUse, match=f"pid {first.pid}"):
        ResultsWriter(out, ["x"], {})
    first.send_signal(signal.SIGINT)
    first.communicate(timeout=60)
    assert first.returncode == 130
    meta = strict_json(out / "metadata.json")
    assert meta["status"] == "interrupted" and meta["rows"] > 50       # the first run's
    # a finished folder: refused without --overwrite (before loading), replaced with it
    (out / "adaptation.png").write_bytes(b"figure of the earlier run")
    third = start_run(tmp_path, out, stop=0.05)
    _, err = third.communicate(timeout=120)
    assert third.returncode == 2 and "--overwrite" in err and "earlier run" in err
    fourth = start_run(tmp_path, out, "--overwrite", stop=0.05)
    _, err = fourth.communicate(timeout=120)
    assert fourth.returncode == 0, err
    meta = strict_json(out / "metadata.json")
    assert meta["status"] == "ok" and meta["rows"] == 6 and meta["replaced_earlier_results"]
    assert not (out / "adaptation.png").exists()        # no figure of the earlier run is left


def test_the_lock_of_a_run_that_died_is_taken_over(write_scenario, tmp_path):
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    out = tmp_path / "out"
    out.mkdir()
    (out / LOCK_NAME).write_text(json.dumps({"pid": dead.pid, "started": "earlier"}))
    path = write_scenario("""
        [simulation]
        stop = 0.3
        base_step = 0.1
        [instances.a]
        fmu = "{CosimFirstOrder}"
        parameters = { u = 1.0 }
        """)
    Master(load_scenario(path), [CsvRecorder(out)]).run()
    meta = strict_json(out / "metadata.json")
    assert meta["status"] == "ok" and meta["lock_taken_over"]["pid"] == dead.pid
    assert not (out / LOCK_NAME).exists()


def test_the_master_api_raises_run_interrupted_and_restores_the_handlers(write_scenario,
                                                                         tmp_path):
    """In-process: a real SIGTERM to this process during the loop; the previous handler (here
    pytest's default) is back afterwards."""
    path = write_scenario("""
        connections = ["a.x -> b.u", "b.x -> a.u"]
        [simulation]
        stop = 100.0
        base_step = 0.001
        [instances.a]
        fmu = "{CosimFirstOrder}"
        [instances.b]
        fmu = "{CosimFirstOrder}"
        [recording]
        interval = 0.01
        signals = ["a.x", "b.x"]
        """)
    before = signal.getsignal(signal.SIGTERM), signal.getsignal(signal.SIGINT)

    def progress(done: int, total: int) -> None:
        if done == 3000:
            os.kill(os.getpid(), signal.SIGTERM)

    with pytest.raises(RunInterrupted) as info:
        Master(load_scenario(path), [CsvRecorder(tmp_path / "out")], progress=progress).run()
    e = info.value
    assert isinstance(e, KeyboardInterrupt) and e.exit_status == 143
    assert 3000 <= e.summary.steps <= 3001 and e.summary.status == "interrupted"
    assert (signal.getsignal(signal.SIGTERM), signal.getsignal(signal.SIGINT)) == before
    meta = strict_json(tmp_path / "out" / "metadata.json")
    assert meta["steps_done"] == e.summary.steps and meta["rows"] == 301


# A SIGINT at the first import of pyexpat, as one sent while the FMUs are built can be:
# ``_elementtree`` imports it through ``PyCapsule_Import``, which turns the KeyboardInterrupt
# into an ImportError, and ElementTree's ``except ImportError`` swallows it (CPython's, not ours).
_SWALLOWED = r"""
import importlib.abc, json, signal, sys

class SignalAtPyexpat(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path, target=None):
        if name == "pyexpat":
            sys.meta_path.remove(self)
            signal.raise_signal(signal.SIGINT)
        return None

from orchestration import cli
assert "xml.etree.ElementTree" not in sys.modules and "pyexpat" not in sys.modules
sys.meta_path.insert(0, SignalAtPyexpat())
status = cli.main(sys.argv[1:])
import xml.etree.ElementTree as ET
print(json.dumps({"swallowed": ET.Element is ET._Element_Py}))
sys.exit(status)
"""


def test_a_sigint_that_a_library_swallows_still_stops_the_run(tmp_path):
    """The build imports ElementTree for the first time; the SIGINT raised at that moment is
    swallowed by it (the C accelerator is then missing), and the command line's note of the
    signal stops the run at its first step: exit 130, status "interrupted", nothing blamed."""
    tmpdir = tmp_path / "tmp"
    tmpdir.mkdir()
    out = tmp_path / "out"
    env = dict(os.environ, PYTHONPATH=str(ROOT), TMPDIR=str(tmpdir))
    done = subprocess.run(
        [sys.executable, "-c", _SWALLOWED, "run", "default", "--out", str(out), "--stop", "1",
         "--no-plots", "--quiet", "--fmu-dir", str(tmp_path / "fmus")],
        capture_output=True, text=True, env=env, cwd=tmp_path, timeout=300)
    assert json.loads(done.stdout.strip().splitlines()[-1]) == {"swallowed": True}, done.stderr
    assert done.returncode == 130, done.stderr
    assert "interrupted by SIGINT at t = 0 s (0 of 1000 base steps)" in done.stderr
    assert "Traceback" not in done.stderr
    meta = strict_json(out / "metadata.json")
    assert meta["status"] == "interrupted" and meta["interrupted"]["signal"] == "SIGINT"
    assert meta["steps_done"] == 0 and meta["failure"] is None
    assert not list(tmpdir.iterdir())
