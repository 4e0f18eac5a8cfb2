"""A bad parameter reaches the user of every host as an error naming the FMU, the variable, the
value and the range (the native loader makes the call return fmi2Error and passes the message to
the host's logger whatever loggingOn says). Each host runs in its own process: libcosim aborts
the process when a slave fails (libcosimpy 0.0.6 lets the cosim::error escape its worker thread).
"""
from __future__ import annotations

import subprocess
import sys

import pytest

MESSAGE = ("BiplanePlant (instance 'plant'): invalid parameters: BiplanePlant: parameter 'Ixx' = "
           "-1.0 kg.m2 is out of range; expected a finite value in (0.0, inf)")

_LIBCOSIM = r"""
import sys
from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
from libcosimpy.CosimSlave import CosimLocalSlave
log_output_level(CosimLogLevel.WARNING)
ex = CosimExecution.from_step_size(1_000_000)
i = ex.add_local_slave(CosimLocalSlave(fmu_path=sys.argv[1], instance_name="plant"))
vr = {v.name.decode(): v.reference for v in ex.slave_variables(i)}
ex.real_initial_value(i, vr["Ixx"], -1.0)
print("stepped:", ex.step(10), flush=True)
"""

_ECOS = r"""
import math, sys
from ecospy import EcosLib, EcosSimulation, EcosSimulationStructure
EcosLib.set_log_level("debug")
s = EcosSimulationStructure()
s.add_model("plant", sys.argv[1])
sim = EcosSimulation(structure=s, step_size=0.001)
sim.set_real("plant::Ixx", -1.0)
print("initialised:", sim.init(0.0), flush=True)
sim.step(10)
print("thrust finite:", math.isfinite(sim.get_real("plant::applied[1]")), flush=True)
"""


def _run(code, fmu):
    return subprocess.run([sys.executable, "-c", code, str(fmu)], capture_output=True,
                          text=True, timeout=120)


def test_libcosim_shows_the_error_and_stops(host_fmu_dir):
    pytest.importorskip("libcosimpy")
    done = _run(_LIBCOSIM, host_fmu_dir / "BiplanePlant.fmu")
    out = done.stdout + done.stderr
    assert "FMI status=error" in out and MESSAGE in out, out[-3000:]
    assert "stepped: True" not in out          # the run does not go on as if nothing happened


def test_ecos_logs_the_error_and_the_fmu_outputs_nan(host_fmu_dir):
    """ecos 0.7.2 logs the fmi2Error with our message but does not stop on it (its init returns
    True): the plant's outputs are NaN, never plausible numbers from a bad parameter."""
    try:
        import ecospy  # noqa: F401
    except (ImportError, OSError) as e:
        pytest.skip(f"ecospy not usable here: {e}")
    fmu = host_fmu_dir / "BiplanePlant.fmu"
    done = _run(_ECOS, fmu)
    out = done.stdout + done.stderr
    assert f"fmi2Error {MESSAGE.replace('plant', str(fmu), 1)}" in out, out[-3000:]
    assert "thrust finite: False" in out, out[-3000:]
