"""Hosts that free late: the FMU never calls into a finalised (or finalising) interpreter.

A host that embeds Python and finalises it before freeing the instances (as OMSimulator's
Python API does from a C++ static destructor), a host that frees from an atexit handler, and
both together; each 20 times in a row, exit 0 every time. After ``Py_FinalizeEx`` a call other
than ``fmi2FreeInstance`` returns ``fmi2Error`` with a message, never touching Python.
"""
from __future__ import annotations

import subprocess

import pytest

from conftest import DEFAULT_LOOP
from orchestration import native_loader

RUNS = 20


def run(teardown_host, mode, unzipped, env):
    libpython = native_loader.libpython() if mode.startswith("embed") else "-"
    if mode.startswith("embed") and not libpython:
        pytest.skip("this Python has no shared libpython to embed")
    args = [str(teardown_host), mode, libpython]
    for m in DEFAULT_LOOP:
        f = unzipped[m]
        args += [str(f.folder), f.model, f.guid]
    return subprocess.run(args, capture_output=True, text=True, env=env, timeout=120)


@pytest.mark.parametrize("mode", ["embed", "atexit", "embed-atexit"])
def test_late_frees_exit_cleanly_every_time(teardown_host, unzipped, host_env, mode):
    statuses = []
    for _ in range(RUNS):
        done = run(teardown_host, mode, unzipped, host_env)
        statuses.append(done.returncode)
        assert done.returncode == 0, (mode, statuses, done.stderr[-3000:])
        assert f"freed {len(DEFAULT_LOOP)} instances" in done.stderr
    assert statuses == [0] * RUNS


def test_a_call_after_finalisation_is_an_error_with_a_reason(teardown_host, unzipped, host_env):
    done = run(teardown_host, "embed", unzipped, host_env)
    assert done.returncode == 0, done.stderr[-3000:]
    assert "fmi2DoStep refused: the Python interpreter is finalised" in done.stderr
