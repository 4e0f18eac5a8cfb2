"""Why a Jacobi host differs from our default: the size of the difference (docs/interop.md).

Every host here that steps the loop itself (libcosim, ecos, the toolbox's default container) is
a Jacobi master; our default is Gauss-Seidel. Over the 20 s the hosts fly, the two algorithms
differ by about 1e-4 m in position (1.4e-4 m at fc96ec5; 6.3e-5 m with the earlier numpy wind
noise: it depends on the wind realisation): an O(h) co-simulation difference, five orders of
magnitude above the 1e-9 m the hosts are held to against our Jacobi run.
"""
from __future__ import annotations

import pytest

import host_common as hc


@pytest.mark.slow
def test_jacobi_and_gauss_seidel_differ_by_tens_of_micrometres(host_fmu_dir, jacobi_reference,
                                                               tmp_path):
    sc = hc.load(hc.DEFAULT_SCENARIO, host_fmu_dir, stop=hc.LOOP_STOP)
    assert sc.simulation.algorithm == "gauss-seidel"
    gs = hc.positions(hc.our_run(sc, tmp_path))
    diff = hc.largest_difference(gs, hc.positions(jacobi_reference("default")))
    hc.report("our Jacobi vs our Gauss-Seidel run, default loop, 20 s, largest position "
              "difference", diff)
    assert 1e-5 < diff < 3e-4
