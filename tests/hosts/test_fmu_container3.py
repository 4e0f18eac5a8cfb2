"""THE FMI 3.0 FMUs IN ANOTHER MASTER: a container FMU of the FMU Manipulation Toolbox 2.0.

The toolbox embeds FMI 3.0 co-simulation FMUs as it embeds FMI 2.0 ones, and gives the
container an FMI 2.0 or an FMI 3.0 interface (``make_fmu(fmi_version=...)``). The default loop
with every instance's ``<Model>_fmi3.fmu``, wired from the scenario's connection list
(``test_fmu_container.build_container``, Jacobi, the order the container can initialise), run
by fmpy's ``simulate_fmu`` 20 s: positions against our Jacobi run of the FMI 2.0 loop.

The container runs in a process of its own: in a process that has run a container of our FMI
2.0 FMUs before (``test_fmu_container.py``), instantiating this one crashes with SIGSEGV inside
the toolbox's container library (``pytest -n 0 tests/hosts/test_fmu_container.py
tests/hosts/test_fmu_container3.py`` reproduces it; docs/interop.md). Not found yet whose bug it is.
"""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description

import host_common as hc

HERE = Path(__file__).resolve().parent

FLY = """
import sys
import numpy as np
import host_common as hc
import test_fmu_container
sc = hc.load(hc.DEFAULT_SCENARIO, sys.argv[2], stop=hc.LOOP_STOP, algorithm="jacobi",
             use=hc.fmi3_use(sys.argv[2]))
np.save(sys.argv[3], test_fmu_container._fly(sys.argv[1], sc))
"""


def _fly_apart(container: Path, fmu3_dir: Path, out: Path) -> np.ndarray:
    """``test_fmu_container._fly`` of ``container`` in a fresh Python process."""
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        [str(HERE), str(HERE.parent.parent), os.environ.get("PYTHONPATH", "")]))
    done = subprocess.run([sys.executable, "-c", FLY, str(container), str(fmu3_dir), str(out)],
                          env=env, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    return np.load(out)

test_fmu_container = pytest.importorskip("test_fmu_container")   # skips without the toolbox


@pytest.mark.slow
@pytest.mark.parametrize("interface", [2, 3])
def test_a_container_of_the_fmi3_fmus_matches_our_jacobi_run(interface, host_fmu3_dir,
                                                             jacobi_reference, tmp_path):
    sc = hc.load(hc.DEFAULT_SCENARIO, host_fmu3_dir, stop=hc.LOOP_STOP, algorithm="jacobi",
                 use=hc.fmi3_use(host_fmu3_dir))
    assert {i.interface.fmi_version for i in sc.instances.values()} == {"3.0"}
    container = test_fmu_container.build_container(
        sc, test_fmu_container.CONTAINER_ORDER, tmp_path, sequential=False,
        name=f"jacobi3_fmi{interface}", fmi_version=interface)
    assert read_model_description(str(container)).fmiVersion == f"{interface}.0"
    flown = _fly_apart(container, host_fmu3_dir, tmp_path / "positions.npy")
    diff = hc.largest_difference(flown, hc.positions(jacobi_reference("default")))
    hc.report(f"fmu container (Jacobi, FMI {interface}.0 interface) of the FMI 3.0 FMUs, default "
              f"loop 20 s, largest position difference vs our Jacobi run", diff)
    assert diff < 1e-9
