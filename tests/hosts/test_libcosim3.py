"""THE FMI 3.0 FMUs IN libcosim (libcosimpy 0.0.6): refused, and the refusal crashes the process.

libcosim reads FMUs with FMI Library and knows FMI 1.0 and 2.0 only (its FMI 3.0 support is
open work: open-simulation-platform/libcosim#741). ``cosim_local_slave_create`` fails with
``Unsupported feature: Unsupported FMI version for FMU '<path>'`` and returns NULL;
libcosimpy's ``CosimLocalSlave`` does not check it, and ``CosimExecution.add_local_slave``
hands the NULL to ``cosim_execution_add_slave``, which dies with SIGSEGV (gdb:
``cosim_execution_add_slave`` in ``libcosimc.so``). The same for the Reference FMU BouncingBall
3.0; its FMI 2.0 twin loads and steps. So use the FMI 2.0 FMUs in libcosim; each script runs in
a process of its own.
"""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

import shared_tools
from orchestration.build import fmu_path

pytest.importorskip("libcosimpy", reason="libcosimpy is not installed (pip install "
                                         "libcosimpy==0.0.6)")

CREATE = """\
import sys
from libcosimpy._internal import get_last_error_message
from libcosimpy.CosimSlave import CosimLocalSlave
slave = CosimLocalSlave(fmu_path=sys.argv[1], instance_name="m")
print("slave pointer:", bool(slave._CosimLocalSlave__ptr))
print("last error:", get_last_error_message())
sys.stdout.flush()
if sys.argv[2] == "add":
    from libcosimpy.CosimExecution import CosimExecution
    ex = CosimExecution.from_step_size(1_000_000)
    index = ex.add_local_slave(slave)
    print("index:", index, "step:", ex.step(10))
"""


def _run(fmu: Path, what: str, tmp: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", CREATE, str(fmu), what], cwd=tmp,
                          capture_output=True, text=True, timeout=120,
                          env=shared_tools.tool_env(tmp))


@pytest.mark.parametrize("which", ["ours", "BouncingBall"])
def test_libcosim_refuses_an_fmi3_fmu_and_libcosimpy_then_crashes(which, host_fmu3_dir,
                                                                  tmp_path):
    fmu = (fmu_path("BiplaneTrajectory", host_fmu3_dir, fmi=3) if which == "ours"
           else shared_tools.TOOLS / "reference-fmus" / "3.0" / "BouncingBall.fmu")
    if not fmu.is_file():
        pytest.skip(f"no {fmu}")
    created = _run(fmu, "create", tmp_path)
    assert created.returncode == 0, created.stderr
    assert "slave pointer: False" in created.stdout, created.stdout
    assert (f"last error: Unsupported feature: Unsupported FMI version for FMU '{fmu}'"
            in created.stdout), created.stdout
    added = _run(fmu, "add", tmp_path)
    assert added.returncode == -11, (added.returncode, added.stdout, added.stderr)   # SIGSEGV
    assert "index:" not in added.stdout


def test_libcosim_runs_the_fmi2_control(tmp_path):
    fmu = shared_tools.reference_fmu("BouncingBall")
    added = _run(fmu, "add", tmp_path)
    assert added.returncode == 0, added.stderr
    assert "slave pointer: True" in added.stdout and "index: 0 step: True" in added.stdout
