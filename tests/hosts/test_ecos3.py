"""THE FMI 3.0 FMUs IN ANOTHER MASTER: ecos (ecospy 0.7.2), as its FMI 2.0 tests run them.

ecos loads FMI 3.0 co-simulation FMUs (through fmi4c: ``Loading FMI version 3...``) with the
same API as FMI 2.0 ones (``test_ecos.py``: :class:`test_ecos.Ecos`); ``get_real`` /
``set_real`` reach ``Float64`` variables. Measured here, with this tree's ``<Model>_fmi3.fmu``:

- each of the nine alone, 1 s at 1 ms with its inputs held: outputs equal our fmpy host's run
  of the FMI 2.0 FMU to 1e-12 (what the FMI 2.0 test allows; ecos accumulates time);
- the default loop with all five instances' FMI 3.0 FMUs, wired from the scenario's connection
  list and flown 20 s: positions equal our Jacobi run of the FMI 2.0 loop to 1e-9 m (ecos is
  a Jacobi master; our FMI 3.0 loop equals our FMI 2.0 loop to the bit).
"""
from __future__ import annotations

import numpy as np
import pytest

import host_common as hc
from components.catalog import MODELS
from orchestration.build import fmu_path

test_ecos = pytest.importorskip("test_ecos")        # skips as it does without ecospy / libtbb12
Ecos, STEP, STEPS, alone = test_ecos.Ecos, test_ecos.STEP, test_ecos.STEPS, test_ecos._alone


@pytest.mark.parametrize("model", list(MODELS))
def test_each_fmi3_fmu_alone_matches_our_fmpy_host(model, host_fmu3_dir, fmpy_reference):
    inputs, expected = fmpy_reference(model, STEP, STEPS)
    outputs = list(expected)
    got = alone(model, str(fmu_path(model, host_fmu3_dir, fmi=3)), inputs, outputs)
    want = np.array([expected[n] for n in outputs])
    assert np.isfinite(got).all(), dict(zip(outputs, got))
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12, err_msg=model)
    hc.report(f"ecos {model} FMI 3.0 alone, largest output difference vs our FMI 2.0 run",
              hc.largest_difference(got, want), "")


@pytest.mark.slow
def test_the_fmi3_default_loop_matches_our_jacobi_run(host_fmu3_dir, jacobi_reference):
    sc = hc.load(hc.DEFAULT_SCENARIO, host_fmu3_dir, stop=hc.LOOP_STOP, algorithm="jacobi",
                 use=hc.fmi3_use(host_fmu3_dir))
    assert {i.interface.fmi_version for i in sc.instances.values()} == {"3.0"}
    assert len(hc.links(sc)) > 50
    host = Ecos(sc.simulation.base_step, {n: str(i.path) for n, i in sc.instances.items()},
                sc.simulation.start, hc.links(sc))
    try:
        theirs = hc.drive(host, sc)
    finally:
        host.close()
    ours = jacobi_reference("default")
    np.testing.assert_allclose(theirs["time"], ours["time"], rtol=0, atol=1e-9)
    diff = hc.largest_difference(hc.positions(theirs), hc.positions(ours))
    hc.report("ecos FMI 3.0 default loop, 20 s, largest position difference vs our FMI 2.0 "
              "Jacobi run", diff)
    assert diff < 1e-9
