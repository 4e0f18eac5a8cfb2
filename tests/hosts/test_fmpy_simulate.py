"""fmpy's own driver as a host: ``simulate_fmu`` runs each FMU alone (docs/interop.md).

``simulate_fmu`` validates the model description, sets ``start_values`` (parameters and inputs:
held, as nothing else sets them) before initialisation, and steps a co-simulation FMU every
``output_interval``. Without ``output_interval`` it doubles the FMU's default step until at
most 1000 steps remain.
"""
from __future__ import annotations

import numpy as np
import pytest
from fmpy import simulate_fmu

import host_common as hc
from components.catalog import MODELS

STEP = 1e-3
STEPS = 1000


@pytest.mark.parametrize("model", list(MODELS))
def test_simulate_fmu_with_output_interval_matches_our_host(model, host_fmu_dir, fmpy_reference):
    """1 s at 1 ms, inputs held through ``start_values``: outputs as our host's to 1e-12."""
    inputs, expected = fmpy_reference(model, STEP, STEPS)
    r = simulate_fmu(str(host_fmu_dir / f"{model}.fmu"), stop_time=STEPS * STEP,
                     output_interval=STEP, start_values=inputs, output=list(expected))
    assert len(r) == STEPS + 1 and r["time"][-1] == pytest.approx(1.0, abs=1e-12)
    got = np.array([r[n][-1] for n in expected])
    want = np.array(list(expected.values()))
    assert np.isfinite(got).all()
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12, err_msg=model)
    hc.report(f"fmpy simulate_fmu {model}, largest output difference",
              hc.largest_difference(got, want), "")


def test_simulate_fmu_without_output_interval_coarsens_the_step(host_fmu_dir):
    """The documented trap: 20 s with the FMU's default step of 1 ms becomes 625 steps of
    32 ms (the step is doubled until there are at most 1000)."""
    r = simulate_fmu(str(host_fmu_dir / "BiplaneTrajectory.fmu"), stop_time=20.0)
    assert np.allclose(np.diff(r["time"]), 0.032) and len(r) == 626
