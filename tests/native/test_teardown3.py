"""FMI 3.0 hosts that free late: the FMI 3.0 front end never calls into a finalised interpreter.

The FMI 3.0 twin of ``test_teardown.py``, with ``teardown_host3.c``: a host that embeds Python
and finalises it before freeing the instances, one that frees from an atexit handler, and both
together, over the five FMI 3.0 FMUs of the default loop; each 10 times in a row, exit 0 every
time. After ``Py_FinalizeEx``, ``fmi3DoStep`` returns ``fmi3Error`` with a message.
"""
from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import pytest

from conftest import DEFAULT_LOOP, HERE, unzip
from orchestration import native_loader
from orchestration.build import build_fmus

RUNS = 10


@pytest.fixture(scope="module")
def teardown_host3(tmp_path_factory) -> Path:
    cc = os.environ.get("CC") or "cc"
    if shutil.which(cc) is None:
        pytest.skip(f"no C compiler '{cc}'")
    exe = tmp_path_factory.mktemp("teardown_host3") / "teardown_host3"
    subprocess.run([cc, "-std=c11", "-O1", "-Wall", "-Wextra", "-o", str(exe),
                    str(HERE / "teardown_host3.c"), "-ldl"], check=True)
    return exe


@pytest.fixture(scope="module")
def unzipped3(tmp_path_factory):
    out = tmp_path_factory.mktemp("fmi3_loop")
    paths = build_fmus(out, list(DEFAULT_LOOP), fmi=3)
    return [unzip(p, out / "x" / p.stem) for p in paths]


def run(exe, mode, unzipped3, env):
    libpython = native_loader.libpython() if mode.startswith("embed") else "-"
    if mode.startswith("embed") and not libpython:
        pytest.skip("this Python has no shared libpython to embed")
    args = [str(exe), mode, libpython]
    for f in unzipped3:
        args += [str(f.folder), f.model, f.guid]
    return subprocess.run(args, capture_output=True, text=True, env=env, timeout=120)


@pytest.mark.parametrize("mode", ["embed", "atexit", "embed-atexit"])
def test_fmi3_late_frees_exit_cleanly_every_time(teardown_host3, unzipped3, host_env, mode):
    statuses = []
    for _ in range(RUNS):
        done = run(teardown_host3, mode, unzipped3, host_env)
        statuses.append(done.returncode)
        assert done.returncode == 0, (mode, statuses, done.stderr[-3000:])
        assert f"freed {len(DEFAULT_LOOP)} instances" in done.stderr
    assert statuses == [0] * RUNS


def test_fmi3_call_after_finalisation_is_an_error_with_a_reason(teardown_host3, unzipped3,
                                                                host_env):
    done = run(teardown_host3, "embed", unzipped3, host_env)
    assert done.returncode == 0, done.stderr[-3000:]
    assert "fmi3DoStep refused: the Python interpreter is finalised" in done.stderr
