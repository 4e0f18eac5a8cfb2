"""Co-simulation against the monolithic reference (``orchestration.paper.reference``).

The co-simulation holds every input over its communication step h (zero-order hold); the
reference (``orchestration.paper.closed_loop.ClosedLoop``) evaluates every output at every RK4
stage. So the co-simulated trajectory differs from the reference by O(h): halving h halves the
difference (observed order about 1).

The bound at the default step. Held over a step, the measurement the ESO sees is on average
h/2 old, so zeta1 lags the true position by about h |v| / 2 (``components.estimator``, "Held
measurement"); the position loop steers the *estimate* onto the reference, so the vehicle runs
ahead of the reference by about that lag: |p_cosim - p_ref| ~ h v_peak / 2 = 0.94 mm at
h = 1 ms and the trajectory's peak speed v_peak = 1.875 m/s (a 10 m climb in 10 s, as the 20 m
legs in 20 s). The bound asserted is twice that, h v_peak (1.875 mm at 1 ms): the factor 2
covers the closed loop's transient amplification of the delay (its error response overshoots)
and the one-step delays of the Gauss-Seidel sweep. Measured: about 1.0 mm (HC) and 1.1 mm (AHC
with two mass changes) over the climb.

Short flights (6 s: the climb, through its peak speed at 5 s) keep the tests fast.
"""
from __future__ import annotations

import re

import numpy as np
import pytest

from components.trajectory import minimum_jerk_peaks
from orchestration import load_scenario
from orchestration.cosim.master import Master
from orchestration.cosim.observers import CsvRecorder
from orchestration.cosim.overlay import read_tables
from orchestration.cosim.results import read_results
from orchestration.cosim.scenario import Overrides
from orchestration.paper.manifest import load_manifest
from orchestration.paper.reference import reference_loop, run_reference

pytestmark = pytest.mark.slow

STOP = 6.0
#: Recording interval: a whole multiple of every step compared.
INTERVAL = 0.04
#: Peak speed of the climb (10 m in 10 s, quintic), m/s.
V_PEAK = minimum_jerk_peaks(10.0, 10.0)[0]


def scenario_copy(tmp_path, run: str, mass_times: str | None = None):
    """The run's scenario (merged with its bases) with the recording interval INTERVAL (and other
    mass-change times)."""
    text = read_tables(load_manifest().runs[run].scenario).merged_text
    text = re.sub(r"interval = 0\.01", f"interval = {INTERVAL}", text)
    if mass_times is not None:
        text = text.replace("times = [0.0, 50.0, 80.0]", mass_times)
    path = tmp_path / f"{run}.toml"
    path.write_text(text)
    return path


def position(signals) -> np.ndarray:
    return np.column_stack([signals["plant.state[9]"], signals["plant.state[11]"],
                            signals["plant.state[7]"]])


def cosim(path, h, out, backend="inprocess"):
    sc = load_scenario(path, Overrides(stop=STOP, base_step=h), backend=backend)
    Master(sc, [CsvRecorder(out)]).run()
    return read_results(out)


@pytest.fixture(scope="module")
def hc(tmp_path_factory):
    """The HC+ESO+DO scenario, its reference (RK4, 1 ms) and co-simulations at 4 .. 0.5 ms."""
    tmp = tmp_path_factory.mktemp("hc")
    path = scenario_copy(tmp, "hc_do")
    sc = load_scenario(path, Overrides(stop=STOP), backend="inprocess")
    t_ref, ref = run_reference(sc, step=0.001)
    runs = {h: cosim(path, h, tmp / f"h{h}") for h in (0.004, 0.002, 0.001, 0.0005)}
    return t_ref, ref, runs


def test_reference_is_built_from_the_scenario(tmp_path):
    path = scenario_copy(tmp_path, "absc_do")
    sc = load_scenario(path, Overrides(stop=1.0), backend="inprocess")
    loop = reference_loop(sc)
    assert set(loop.names) == {"trajectory", "plant", "wind", "estimator", "controller"}
    assert type(loop.blocks[loop.names.index("controller")]).__name__ == "ABSC"
    t, sig = run_reference(sc)
    assert sig["plant.mass"][0] == 18.0                        # from the time table
    assert list(sig) == sc.recording.columns
    # the scenario's wind parameters reached the block; another seed gives another wind
    wind = loop.blocks[loop.names.index("wind")]
    assert wind.p.intensity == "light" and wind.p.mean_speed == 3.0 and wind.p.seed == 1
    sc2 = load_scenario(path, Overrides(stop=1.0, set=["wind.seed=7"]), backend="inprocess")
    _, sig2 = run_reference(sc2)
    assert not np.array_equal(sig["plant.state[12]"], sig2["plant.state[12]"])
    # the estimator's DO switch too
    sc3 = load_scenario(scenario_copy(tmp_path, "absc"), Overrides(stop=1.0), backend="inprocess")
    loop3 = reference_loop(sc3)
    est = loop3.blocks[loop3.names.index("estimator")]
    assert type(est).__name__ == "Estimator" and est.p.do_enabled is False


def test_cosimulation_converges_to_the_reference_with_order_one(hc):
    t_ref, ref, runs = hc
    p_ref = position(ref)
    errors = {}
    for h, r in runs.items():
        np.testing.assert_allclose(r.time, t_ref, atol=1e-9)
        errors[h] = float(np.max(np.linalg.norm(position(r.signals) - p_ref, axis=1)))
    hs = sorted(errors, reverse=True)
    orders = [np.log2(errors[a] / errors[b]) for a, b in zip(hs, hs[1:])]
    assert all(e1 > e2 for e1, e2 in zip([errors[h] for h in hs], [errors[h] for h in hs[1:]]))
    # first order once h is small (at 4 ms the loop is not yet in the asymptotic range)
    assert 0.85 < orders[-1] < 1.25 and 0.85 < orders[-2] < 1.35, (errors, orders)


def test_default_step_stays_below_the_stated_bound(hc):
    t_ref, ref, runs = hc
    err = np.linalg.norm(position(runs[0.001].signals) - position(ref), axis=1)
    bound = 0.001 * V_PEAK
    assert err.max() < bound, (err.max(), bound)
    # the ZOH estimate h v_peak / 2 is the right size: the measured difference is not far below
    assert err.max() > 0.25 * bound


def test_real_fmus_with_mass_changes_match_the_in_process_run_and_the_reference(tmp_path):
    """AHC+ESO+DO through the FMUs, the mass changing at 2 s and 4 s (18 -> 12 -> 18 kg)."""
    path = scenario_copy(tmp_path, "ahc_do", "times = [0.0, 2.0, 4.0]")
    fmu = cosim(path, 0.001, tmp_path / "fmu", backend="fmu")
    inproc = cosim(path, 0.001, tmp_path / "inprocess")
    for name in fmu.signals:
        np.testing.assert_array_equal(fmu[name], inproc[name], err_msg=name)
    assert fmu.metadata["backend"] == "fmu"
    sc = load_scenario(path, Overrides(stop=STOP), backend="inprocess")
    _, ref = run_reference(sc)
    # the same table; the master records a held input as held over the step that just ended,
    # so at a switch instant its row still shows the old mass
    switch = np.isin(np.round(fmu.time, 9), [2.0, 4.0])
    np.testing.assert_array_equal(ref["plant.mass"][~switch], fmu["plant.mass"][~switch])
    assert set(ref["plant.mass"]) == {18.0, 12.0}
    err = np.linalg.norm(position(fmu.signals) - position(ref), axis=1)
    assert err.max() < 0.001 * V_PEAK
