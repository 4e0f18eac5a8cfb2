"""Runs that fail part-way: the message names the instance, the FMI function, the time and the
FMU's log lines; the rows recorded before the failure stay in the CSV; every other instance is
terminated; the command line exits non-zero."""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

from orchestration import load_scenario
from orchestration.cli import main
from orchestration.cosim.master import Master, SimulationError, VersionMismatch
from orchestration.cosim.observers import CsvRecorder
from orchestration.cosim.results import read_results

ROOT = Path(__file__).resolve().parents[2]

FAULTY = """
connections = ["f.y -> g.u"]
[simulation]
stop = 1.0
base_step = 0.1
[instances.f]
fmu = "{{CosimFaulty}}"
parameters = {{ mode = {mode}, fail_time = 0.5, u = 0.0 }}
[instances.g]
fmu = "{{CosimGain}}"
parameters = {{ select = 0, terminate_marker = "{marker}" }}
[recording]
signals = ["f.y", "g.y"]
"""


def faulty(write_scenario, tmp_path, mode):
    marker = tmp_path / "g_terminated.txt"
    path = write_scenario(FAULTY.format(mode=mode, marker=marker.as_posix()))
    return path, marker


def run_failing(path, out):
    with pytest.raises(SimulationError) as info:
        Master(load_scenario(path), [CsvRecorder(out)]).run()
    return info.value


def assert_rows_kept(out, last_time):
    r = read_results(out)
    np.testing.assert_allclose(r.time, np.arange(0.0, last_time + 1e-9, 0.1), atol=1e-12)
    np.testing.assert_allclose(r["f.y"], r.time, atol=1e-12)     # y = t until the failure
    meta = json.loads((out / "metadata.json").read_text())
    assert meta["status"] == "failed" and meta["rows"] == len(r.time)
    return meta


def test_discard_stops_the_run_with_instance_function_time_and_log(write_scenario, tmp_path):
    path, marker = faulty(write_scenario, tmp_path, mode=1)
    err = run_failing(path, tmp_path / "out")
    assert (err.instance, err.function, err.status) == ("f", "fmi2DoStep", "Discard")
    assert err.time == pytest.approx(0.4)
    msg = str(err)
    assert "instance 'f' (model CosimFaulty): fmi2DoStep returned Discard at t = 0.4 s" in msg
    # the FMU's own log line, verbatim (a '%' must not be taken as a printf format)
    assert "CosimFaulty: step to t = 0.500 s refused (100% broken)" in msg
    meta = assert_rows_kept(tmp_path / "out", 0.4)
    assert meta["error"] == msg and meta["failure"]["function"] == "fmi2DoStep"
    assert marker.read_text() == "terminated"      # the healthy instance was terminated


def test_a_nan_output_stops_the_run(write_scenario, tmp_path):
    path, marker = faulty(write_scenario, tmp_path, mode=3)
    err = run_failing(path, tmp_path / "out")
    assert (err.instance, err.function) == ("f", "fmi2GetReal")
    assert err.time == pytest.approx(0.5)
    assert "output 'y' is NaN at t = 0.5 s (read by fmi2GetReal after fmi2DoStep from t = 0.4 s)" \
        in str(err)
    assert_rows_kept(tmp_path / "out", 0.4)
    assert marker.read_text() == "terminated"


@pytest.mark.parametrize("time_calls", [False, True])
def test_a_nan_output_stops_a_jacobi_run_the_same_way(write_scenario, tmp_path, time_calls):
    """Jacobi checks every output with one product after the gets: the same instance, function,
    time and message as a check per instance."""
    path, marker = faulty(write_scenario, tmp_path, mode=3)
    path.write_text(path.read_text().replace("[simulation]", '[simulation]\nalgorithm = "jacobi"'))
    with pytest.raises(SimulationError) as info:
        Master(load_scenario(path), [CsvRecorder(tmp_path / "out")], time_calls=time_calls).run()
    err = info.value
    assert (err.instance, err.function, err.time) == ("f", "fmi2GetReal", pytest.approx(0.5))
    assert "instance 'f' (model CosimFaulty): output 'y' is NaN at t = 0.5 s (read by " \
           "fmi2GetReal after fmi2DoStep from t = 0.4 s)" in str(err)
    assert_rows_kept(tmp_path / "out", 0.4)
    assert marker.read_text() == "terminated"


def test_the_command_line_exits_non_zero_and_says_where_the_results_are(write_scenario,
                                                                        tmp_path, capsys):
    path, _ = faulty(write_scenario, tmp_path, mode=1)
    out = tmp_path / "cli"
    status = main(["run", str(path), "--out", str(out), "--quiet", "--no-plots"])
    captured = capsys.readouterr()
    assert status == 1
    assert "fmi2DoStep returned Discard at t = 0.4 s" in captured.err
    assert f"Results: {out / 'results.csv'} (rows up to the failure)" in captured.out
    assert_rows_kept(out, 0.4)


def test_fatal_in_a_subprocess_exits_1_without_crashing(write_scenario, tmp_path):
    """A Python exception in a pythonfmu slave is fmi2Fatal: the instance is never called again
    (not even freed), the others are terminated, and the process exits cleanly with status 1."""
    path, marker = faulty(write_scenario, tmp_path, mode=2)
    out = tmp_path / "fatal"
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.run([sys.executable, "-m", "orchestration", "run", str(path), "--out",
                           str(out), "--quiet", "--no-plots"], capture_output=True, text=True,
                          env=env, timeout=120)
    assert proc.returncode == 1, proc.stderr
    assert "instance 'f' (model CosimFaulty): fmi2DoStep returned Fatal at t = 0.4 s" in proc.stderr
    assert "not called again" in proc.stderr
    assert_rows_kept(out, 0.4)
    assert marker.read_text() == "terminated"


def test_a_failing_block_in_process_is_reported_like_an_fmu(write_scenario, tmp_path):
    path = write_scenario("""
        [simulation]
        stop = 0.1
        base_step = 0.01
        [instances.plant]
        fmu = "BiplanePlant"
        parameters = { mass = 12.0, force = [0.0, 0.0, 0.0], moment = [0.0, 0.0, 0.0] }
        [recording]
        signals = ["plant.state[7]"]
        """)
    sc = load_scenario(path, backend="inprocess")
    # the loader rejects mass = 0 (its input range, test_loader.py); one that gets past it
    sc.instances["plant"].parameters["mass"] = 0.0
    with pytest.raises(SimulationError) as info:
        Master(sc, [CsvRecorder(tmp_path / "ip")]).run()
    msg = str(info.value)
    assert "instance 'plant' (model BiplanePlant)" in msg and "during initialisation" in msg
    assert "input 'mass' = 0.0 kg" in msg        # the block's own message, from its traceback


def _stamped_copy(src: Path, dest: Path, digest: str) -> Path:
    shutil.copy(src, dest)
    stamp = {"components_version": "0.0.test", "components_digest": digest,
             "support_digest": "s", "model_name": dest.stem}
    with zipfile.ZipFile(dest, "a") as zf:
        zf.writestr("resources/build_stamp.json", json.dumps(stamp))
    return dest


def test_fmus_built_from_different_components_are_refused_before_instantiation(
        write_scenario, test_fmus, tmp_path):
    a = _stamped_copy(test_fmus["CosimGain"], tmp_path / "GainA.fmu", "aaaa")
    b = _stamped_copy(test_fmus["CosimGain"], tmp_path / "GainB.fmu", "bbbb")
    path = write_scenario(f"""
        [simulation]
        stop = 0.2
        base_step = 0.1
        [instances.a]
        fmu = "{a.name}"
        parameters = {{ u = 1.0, select = 0 }}
        [instances.b]
        fmu = "{b.name}"
        parameters = {{ u = 1.0, select = 0 }}
        """)
    with pytest.raises(VersionMismatch) as info:
        Master(load_scenario(path), [CsvRecorder(tmp_path / "out")]).run()
    msg = str(info.value)
    assert "GainA.fmu" in msg and "aaaa" in msg and "GainB.fmu" in msg and "bbbb" in msg
    assert not (tmp_path / "out").exists()          # nothing ran
    status = main(["run", str(path), "--out", str(tmp_path / "cli"), "--quiet"])
    assert status == 1


def test_an_fmu_from_other_components_than_the_loaded_ones_is_refused(write_scenario, test_fmus,
                                                                      tmp_path):
    a = _stamped_copy(test_fmus["CosimGain"], tmp_path / "GainA.fmu", "0123456789abcdef")
    path = write_scenario(f"""
        [simulation]
        stop = 0.2
        base_step = 0.1
        [instances.a]
        fmu = "{a.name}"
        parameters = {{ u = 1.0, select = 0 }}
        """)
    with pytest.raises(VersionMismatch, match="this process runs components"):
        Master(load_scenario(path)).run()
