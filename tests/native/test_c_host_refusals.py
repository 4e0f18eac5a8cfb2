"""Refusals reach a non-Python host too: the C host of ``fmi_host.c`` (no Python of
its own, logging off) gets NULL from ``fmi2Instantiate`` for a GUID that is not the FMU's, and
``fmi2Error`` with the slave's log line for a refused call (the native loader turns a call
during which the slave logged an error into fmi2Error, and passes Error lines on whatever the
host's logging)."""
from __future__ import annotations

from dataclasses import replace

from test_c_host import run_host


def test_a_wrong_guid_gives_null_and_says_why_in_a_c_host(c_host, unzipped, host_env):
    plant = unzipped["BiplanePlant"]
    wrong = replace(plant, guid="{11111111-2222-3333-4444-555555555555}")
    done = run_host(c_host, [wrong], host_env, stop=0.01)
    assert done.returncode == 2, done.stderr[-3000:]
    assert "BiplanePlant: fmi2Instantiate returned NULL" in done.stderr
    assert ("[BiplanePlant status 3] BiplanePlant (instance 'BiplanePlant'): fmi2Instantiate "
            "refused: the GUID '{11111111-2222-3333-4444-555555555555}' given by the host is not "
            f"this FMU's GUID '{plant.guid}'") in done.stderr


def test_a_refused_call_is_fmi2error_with_the_reason_in_a_c_host(c_host, unzipped, host_env):
    """The host reads value references 0 .. NVR-1 after the run: one too many is refused."""
    plant = unzipped["BiplanePlant"]
    n_variables = 60
    too_many = replace(plant, n_signals=n_variables + 1)
    done = run_host(c_host, [too_many], host_env, stop=0.01)
    assert done.returncode == 1, done.stderr[-3000:]     # a call did not return fmi2OK
    assert ("fmi2GetReal refused: no variable has the valueReference 60 (BiplanePlant has "
            "0 .. 59)") in done.stderr
    # the calls before it were fine, and the instance was terminated and freed cleanly
    assert done.stdout.startswith("t=0.010000 BiplanePlant ")
