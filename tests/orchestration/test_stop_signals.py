"""Every signal that ends a process by default stops a run cleanly, as SIGINT and SIGTERM do:
SIGHUP (the terminal closed), SIGQUIT, SIGUSR1, SIGUSR2, SIGALRM. ``biplane-cosim run`` of the
default scenario in a subprocess, signalled once it has flushed rows: status "interrupted"
naming the signal, the rows kept, the lock and the extraction folder gone, exit 128 + N. A
signal the process was started ignoring (``nohup``) stays ignored. A signal during the clean-up
after the last step (sent by an FMU's own fmi2Terminate, so exactly then) is not lost."""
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
from orchestration.cosim.results import read_results
from orchestration.cosim.results_folder import LOCK_NAME

ROOT = Path(__file__).resolve().parents[2]

SIGNALS = [signal.SIGHUP, signal.SIGQUIT, signal.SIGUSR1, signal.SIGUSR2, signal.SIGALRM]


def strict_json(path: Path) -> dict:
    def refuse(name: str) -> None:
        raise AssertionError(f"{path} contains the non-JSON literal {name}")
    return json.loads(path.read_text(encoding="utf-8"), parse_constant=refuse)


def start_run(tmp_path: Path, out: Path, *extra: str, ignore: int = 0) -> subprocess.Popen:
    """``biplane-cosim run default`` in a subprocess with TMPDIR in ``tmp_path/tmp`` (and the
    signal ``ignore`` ignored from its start, as ``nohup`` does with SIGHUP)."""
    tmpdir = tmp_path / "tmp"
    tmpdir.mkdir(exist_ok=True)
    env = dict(os.environ, PYTHONPATH=str(ROOT), TMPDIR=str(tmpdir))

    def ignoring() -> None:
        if ignore:
            signal.signal(ignore, signal.SIG_IGN)
    return subprocess.Popen(
        [sys.executable, "-m", "orchestration", "run", "default", "--out", str(out), "--stop",
         "120", "--no-plots", *extra],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env, cwd=tmp_path,
        preexec_fn=ignoring)


def assert_stopped_cleanly(proc: subprocess.Popen, out: Path, tmp_path: Path, sig: int) -> None:
    _, stderr = proc.communicate(timeout=60)
    name = signal.Signals(sig).name
    assert proc.returncode == 128 + sig, stderr
    lines = [ln for ln in stderr.splitlines() if "partial results" in ln]
    assert len(lines) == 1 and f"interrupted by {name}" in lines[0], stderr
    assert "Traceback" not in stderr and "fmi2" not in stderr
    meta = strict_json(out / "metadata.json")
    assert meta["status"] == "interrupted" and meta["interrupted"]["signal"] == name
    assert meta["rows"] == len(read_results(out).time) > 200
    assert not (out / LOCK_NAME).exists()
    assert not list((tmp_path / "tmp").iterdir())     # the extraction folder is gone


@pytest.mark.parametrize("sig", SIGNALS, ids=[s.name for s in SIGNALS])
def test_every_terminating_signal_stops_the_run_cleanly(tmp_path, sig):
    """Before: the process died of the signal (exit 128 + N from the shell), status "running",
    the lock and a 6 MB extraction folder left."""
    out = tmp_path / "out"
    proc = start_run(tmp_path, out)
    wait_stepping(proc, out)
    proc.send_signal(sig)
    assert_stopped_cleanly(proc, out, tmp_path, sig)


def test_a_sighup_ignored_from_the_start_stays_ignored(tmp_path):
    """``nohup biplane-cosim run ...``: the terminal closing does not stop the run; a SIGTERM
    afterwards does, and is the signal named."""
    out = tmp_path / "out"
    proc = start_run(tmp_path, out, ignore=signal.SIGHUP)
    wait_stepping(proc, out)
    proc.send_signal(signal.SIGHUP)
    wait_stepping(proc, out, rows=400)     # still stepping after it
    proc.send_signal(signal.SIGTERM)
    assert_stopped_cleanly(proc, out, tmp_path, signal.SIGTERM)


def test_a_sighup_while_the_fmus_are_built_removes_the_temporary_folders(tmp_path):
    """Outside the stepping loop a SIGHUP unwinds the command as SIGTERM does. Before: the
    ``biplane_build_*`` folders were left."""
    tmpdir = tmp_path / "tmp"
    proc = start_run(tmp_path, tmp_path / "out", "--fmu-dir", str(tmp_path / "fmus"))
    t_end = time.monotonic() + 60
    while not list(tmpdir.iterdir()):
        assert proc.poll() is None and time.monotonic() < t_end, proc.communicate()
        time.sleep(0.01)
    proc.send_signal(signal.SIGHUP)
    _, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 129, stderr
    assert "interrupted by SIGHUP" in stderr and "Traceback" not in stderr
    assert not list(tmpdir.iterdir())


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM, signal.SIGHUP],
                         ids=["SIGINT", "SIGTERM", "SIGHUP"])
def test_a_signal_during_the_clean_up_after_the_last_step_is_not_lost(write_scenario, tmp_path,
                                                                       sig):
    """The FMU sends the signal from its fmi2Terminate, after the last step. Before: exit 0,
    "ok", the figures drawn (4 of 14 timed SIGINTs on a 3 s run were lost so)."""
    scenario = write_scenario(f"""
        [simulation]
        stop = 0.3
        base_step = 0.1
        [instances.a]
        fmu = "{{CosimFaulty}}"
        parameters = {{ terminate_signal = {int(sig)} }}
        """)
    out = tmp_path / "out"
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.run([sys.executable, "-m", "orchestration", "run", str(scenario), "--out",
                           str(out), "--quiet"], capture_output=True, text=True, env=env,
                          cwd=tmp_path, timeout=120)
    name = signal.Signals(sig).name
    assert proc.returncode == 128 + sig, proc.stderr
    assert f"interrupted by {name}" in proc.stderr and "3 of 3 base steps, in the clean-up" \
        in proc.stderr and "no figures drawn" in proc.stderr
    assert "Results:" not in proc.stdout and "Plots:" not in proc.stdout
    meta = strict_json(out / "metadata.json")
    assert meta["status"] == "interrupted" and meta["interrupted"]["signal"] == name
    assert meta["steps_done"] == 3 and meta["rows"] == len(read_results(out).time) == 4
    assert not (out / LOCK_NAME).exists()
