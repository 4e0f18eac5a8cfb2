"""The FMUs in a C host (tests/native/fmi_host.c): no libpython preloaded, no numpy needed, a
clean exit every time (also under valgrind), reload into the same folder, and the same numbers as
in a Python host."""
from __future__ import annotations

import re
import shutil
import subprocess
import sys
from collections import Counter

import numpy as np
import pytest
from fmpy.fmi2 import FMU2Slave

from conftest import parse_host_output, unzip

STOP, STEP = 1.0, 0.001


def run_host(c_host, fmus, env, *extra, stop=STOP, timeout=120):
    args = [str(c_host), *extra, str(stop), str(STEP)]
    for f in fmus:
        args += f.host_args()
    return subprocess.run(args, capture_output=True, text=True, env=env, timeout=timeout)


def fmpy_values(f, stop=STOP):
    """The same run as the C host's, in this process through fmpy."""
    slave = FMU2Slave(guid=f.guid, unzipDirectory=str(f.folder), modelIdentifier=f.model,
                      instanceName=f.model)
    slave.instantiate()
    try:
        slave.setupExperiment(startTime=0.0, stopTime=stop)
        slave.enterInitializationMode()
        slave.exitInitializationMode()
        for k in range(round(stop / STEP)):
            slave.doStep(k * STEP, STEP)
        values = slave.getReal(list(range(f.n_signals)))
        slave.terminate()
    finally:
        slave.freeInstance()
    return values


def test_every_fmu_runs_in_a_c_host_without_preloading_and_equals_fmpy(c_host, unzipped,
                                                                         host_env):
    fmus = list(unzipped.values())
    done = run_host(c_host, fmus, host_env)
    assert done.returncode == 0, done.stderr[-3000:]
    values = parse_host_output(done.stdout)
    assert set(values) == set(unzipped)
    for f in fmus:
        assert np.all(np.isfinite(values[f.model])), f.model
        assert values[f.model] == fmpy_values(f), f.model      # same code, same arithmetic
    # the plant hovers at its trim thrust: a real number came back, not a placeholder
    assert values["BiplanePlant"][0] > 0


@pytest.mark.slow
def test_a_c_host_exits_cleanly_100_times_in_a_row(c_host, unzipped, host_env):
    fmus = list(unzipped.values())
    codes = Counter(run_host(c_host, fmus, host_env).returncode for _ in range(100))
    assert codes == Counter({0: 100}), f"exit statuses of 100 runs: {dict(codes)}"


@pytest.mark.skipif(shutil.which("valgrind") is None,
                    reason="valgrind is not installed (Debian package valgrind)")
@pytest.mark.slow
def test_no_invalid_memory_access_in_a_c_host_under_valgrind(c_host, unzipped, host_env):
    fmus = list(unzipped.values())
    args = ["valgrind", "--error-exitcode=99", str(c_host), "0.01", str(STEP)]
    for f in fmus:
        args += f.host_args()
    done = subprocess.run(args, capture_output=True, text=True, env=host_env, timeout=600)
    invalid = re.findall(r"Invalid (?:read|write|free)[^\n]*", done.stderr)
    assert not invalid, "\n".join(invalid) + "\n" + done.stderr[-4000:]
    assert done.returncode == 0, done.stderr[-4000:]
    assert re.search(r"ERROR SUMMARY: 0 errors", done.stderr), done.stderr[-2000:]


def test_extracting_again_into_the_same_folder_and_rerunning_works(c_host, host_fmus,
                                                                  tmp_path, host_env):
    """The host frees and unloads the FMUs, extracts them again over the same files, and
    loads them again in the same process (pythonfmu's own library stays mapped: the loader maps
    a copy, so nothing mapped is overwritten)."""
    models = ("BiplanePlant", "BiplaneHC")
    fmus = [unzip(host_fmus[m], tmp_path / m) for m in models]
    again = "; ".join(f"zipfile.ZipFile({str(host_fmus[m])!r}).extractall({str(tmp_path / m)!r})"
                      for m in models)
    cmd = f'"{sys.executable}" -c "import zipfile; {again}"'
    done = run_host(c_host, fmus, host_env, "--reload", cmd)
    assert done.returncode == 0, done.stderr[-3000:]
    assert done.stdout.count("t=1.000000 BiplanePlant") == 2


def test_a_missing_libpython_is_a_clear_message_not_a_crash(c_host, unzipped, host_env):
    """BIPLANE_FMU_LIBPYTHON is the user's explicit choice: when it cannot be loaded, nothing
    else is taken, and the error lists what was tried and what to install."""
    env = dict(host_env, BIPLANE_FMU_LIBPYTHON="/nonexistent/libpython3.11.so")
    done = run_host(c_host, [unzipped["BiplaneWind"]], env)
    assert done.returncode == 2, done.stderr
    assert "no usable CPython 3.10 or newer with a shared libpython was found" in done.stderr
    assert "the host process: no libpython loaded" in done.stderr
    assert "BIPLANE_FMU_LIBPYTHON: cannot load '/nonexistent/libpython3.11.so'" in done.stderr
    assert "apt install libpython3-dev" in done.stderr
    assert "fmi2Instantiate returned NULL" in done.stderr


