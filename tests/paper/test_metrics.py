"""Metric functions on signals with known answers."""
import math

import numpy as np
import pytest

from orchestration.metrics import definitions as metrics


def test_rmse_of_a_sine_is_amplitude_over_sqrt2():
    t = np.linspace(0.0, 10.0, 100_001)
    assert metrics.rmse(3.0 * np.sin(2 * np.pi * t)) == pytest.approx(3.0 / math.sqrt(2), rel=1e-4)


def test_tracking_rmse_3d_combines_axes():
    n = 1000
    pos = np.zeros((n, 3))
    ref = np.zeros((n, 3))
    pos[:, 0], pos[:, 1], pos[:, 2] = 0.3, -0.4, 0.0
    out = metrics.tracking_rmse(pos, ref)
    assert out["x"] == pytest.approx(0.3) and out["y"] == pytest.approx(0.4)
    assert out["3d"] == pytest.approx(0.5)


def test_step_of_second_order_system_has_analytic_overshoot_and_settling():
    zeta, wn, a = 0.3, 2.0, 5.0
    t = np.linspace(0.0, 30.0, 300_001)
    wd = wn * math.sqrt(1 - zeta ** 2)
    phi = math.acos(zeta)
    y = a * (1 - np.exp(-zeta * wn * t) * np.sin(wd * t + phi) / math.sqrt(1 - zeta ** 2))
    ref = np.full_like(t, a)
    r = metrics.leg_response(t, y, ref, t0=0.0, t1=0.0, t_end=30.0, initial=0.0, target=a,
                             band=0.02 * a)
    expected_pct = 100 * math.exp(-zeta * math.pi / math.sqrt(1 - zeta ** 2))
    assert r["overshoot_pct"] == pytest.approx(expected_pct, rel=1e-3)
    assert r["overshoot_m"] == pytest.approx(a * expected_pct / 100, rel=1e-3)
    # the envelope bound 4 / (zeta wn) is an upper bound of the 2 % settling time
    assert 0.5 * 4 / (zeta * wn) < r["settling_time_s"] <= 4 / (zeta * wn) + 1e-3


def test_first_order_settling_time_and_lag():
    tau, a, band = 0.5, 2.0, 0.01
    t = np.linspace(0.0, 20.0, 200_001)
    ref = np.where(t >= 1.0, a, 0.0)
    y = np.where(t >= 1.0, a * (1 - np.exp(-(t - 1.0) / tau)), 0.0)
    r = metrics.leg_response(t, y, ref, t0=0.0, t1=1.0, t_end=20.0, initial=0.0, target=a,
                             band=band)
    assert r["overshoot_m"] == 0.0
    assert r["settling_time_s"] == pytest.approx(tau * math.log(a / band), abs=1e-3)
    assert r["lag_s"] == pytest.approx(tau * math.log(2.0), abs=1e-3)


def test_never_settling_gives_nan_and_negative_moves_work():
    t = np.linspace(0.0, 10.0, 1001)
    y = -5.0 + 0.5 * np.sin(t)          # never inside 0.1 of -5 for good
    ref = np.full_like(t, -5.0)
    r = metrics.leg_response(t, y, ref, 0.0, 0.0, 10.0, initial=0.0, target=-5.0, band=0.1)
    assert math.isnan(r["settling_time_s"])
    assert r["overshoot_m"] == pytest.approx(0.5, rel=1e-3)   # below -5 is beyond the target


def test_steady_state_error_and_tilt_and_saturation():
    t = np.linspace(0.0, 10.0, 1001)
    err = np.where(t > 5.0, 0.044, 1.0)
    assert metrics.steady_state_error(t, err, (6.0, 9.0)) == pytest.approx(0.044)
    with pytest.raises(ValueError, match="no samples"):
        metrics.steady_state_error(t, err, (20.0, 30.0))
    assert metrics.max_tilt_deg(np.radians([0.0, 30.0]), np.zeros(2)) == pytest.approx(30.0)
    cmd = np.array([[300.0, 0, 0, 0], [100.0, 0, 0, 0], [100.0, 10.0, 0, 0], [100.0, 0, 0, 0]])
    applied = np.array([[264.6, 0, 0, 0], [100.0, 0, 0, 0], [100.0, 9.0, 0, 0], [100.0, 0, 0, 0]])
    assert metrics.saturation_fraction(cmd, applied) == pytest.approx(0.5)
    assert metrics.control_effort(cmd)[1] == pytest.approx(5.0)


# -- legs, windows, estimates -------------------------------------------------------------------
from components.trajectory import PAPER_SEGMENTS, parse_segments  # noqa: E402

SEGS = parse_segments(PAPER_SEGMENTS)
START = {"x": 0.0, "y": 0.0, "z": 0.0, "psi": 0.0}


def test_paper_legs_are_judged_until_the_next_position_move():
    legs = metrics.trajectory_legs(SEGS, START, 180.0)
    by = {(g["axis"], g["t0"]): g for g in legs}
    assert len(legs) == 10
    # the climb ends at 10 s; the next position move (x) starts at 15 s
    assert by[("z", 0.0)]["t_end"] == 15.0 and by[("z", 0.0)]["target"] == -10.0
    # x out (15-35 s): the yaw turn at 37-43 s does not end its window, the y leg at 45 s does
    assert by[("x", 15.0)]["t_end"] == 45.0
    assert by[("x", 75.0)]["initial"] == 20.0 and by[("x", 75.0)]["target"] == 0.0
    # a heading leg ends at the next move of any axis
    assert by[("psi", 37.0)]["t_end"] == 45.0
    assert by[("psi", 37.0)]["target"] == pytest.approx(math.pi / 2)
    assert by[("z", 135.0)]["t_end"] == 180.0 and by[("z", 135.0)]["initial"] == -10.0


def test_steady_windows_after_the_mass_changes_skip_moves_in_progress():
    events = (50.0, 80.0)
    # y moves 45-65 s and 105-125 s: after 50 s it is moving until 65 s
    assert metrics.steady_windows(SEGS, "y", events, 180.0) == [(50.0, 70.0, 80.0),
                                                                (80.0, 85.0, 105.0)]
    assert metrics.steady_windows(SEGS, "z", events, 180.0) == [(50.0, 55.0, 80.0),
                                                                (80.0, 85.0, 135.0)]
    # x holds at 20 m until 75 s, then moves 75-95 s (in progress at 80 s)
    assert metrics.steady_windows(SEGS, "x", events, 180.0) == [(50.0, 55.0, 75.0),
                                                                (80.0, 100.0, 180.0)]
    # a change while the axis moves to the end of the run leaves no window
    assert metrics.steady_windows(SEGS, "z", (150.0,), 158.0) == []


def test_wrapped_limit_fraction_and_peak():
    e = metrics.wrapped(np.array([0.1, 2 * math.pi + 0.1, -math.pi - 0.1, math.pi]))
    np.testing.assert_allclose(e, [0.1, 0.1, math.pi - 0.1, math.pi], atol=1e-12)
    applied = np.array([[264.6, 0.0], [100.0, -9.0], [100.0, 3.0], [0.0, 0.0]])
    assert metrics.limit_fraction(applied, [0.0, -9.0], [264.6, 9.0]) == pytest.approx(0.75)
    t = np.linspace(0.0, 10.0, 1001)
    err = np.where((t > 5.0) & (t < 5.5), -0.3, 0.01)
    assert metrics.peak_deviation(t, err, 4.0, 2.0) == pytest.approx(0.3)
    assert metrics.peak_deviation(t, err, 6.0, 2.0) == pytest.approx(0.01)


def test_estimate_error_ratio_is_zero_for_a_perfect_estimate_and_one_for_none():
    t = np.linspace(0.0, 100 * math.pi, 50_001)        # 50 periods
    d = 0.2 * np.sin(t)
    assert metrics.estimate_error(t, d, d)["ratio"] == 0.0
    r = metrics.estimate_error(t, np.zeros_like(d), d)
    assert r["ratio"] == pytest.approx(1.0) and r["rms_true"] == pytest.approx(0.2 / math.sqrt(2),
                                                                                 rel=1e-3)
    # a first-order estimate with time constant 1/L of a sine of frequency w lags: the error
    # ratio is |1 - L / (L + jw)| = w / sqrt(L^2 + w^2)
    L, w = 5.0, 1.0
    est = 0.2 * (L / math.hypot(L, w)) * np.sin(t - math.atan2(w, L))
    assert metrics.estimate_error(t, est, d)["ratio"] == pytest.approx(w / math.hypot(L, w),
                                                                        rel=1e-3)


def test_mass_estimate_of_a_first_order_convergence():
    phases = metrics.constant_phases([0.0, 50.0, 80.0], [18.0, 12.0, 18.0], 0.0, 180.0)
    assert phases == [(0.0, 50.0, 18.0), (50.0, 80.0, 12.0), (80.0, 180.0, 18.0)]
    assert metrics.constant_phases([0.0, 50.0], [18.0, 12.0], 0.0, 30.0) == [(0.0, 30.0, 18.0)]
    t = np.linspace(0.0, 180.0, 18001)
    tau = 2.0
    m_hat = np.empty_like(t)
    start = 12.0
    for a, b, m in phases:
        w = (t >= a) & (t < b) if b < 180.0 else (t >= a)
        m_hat[w] = m + (start - m) * np.exp(-(t[w] - a) / tau)
        start = m_hat[w][-1]
    out = metrics.mass_estimate(t, m_hat, phases, window=5.0, tol=0.05)
    assert [o["mass"] for o in out] == [18.0, 12.0, 18.0]
    for o in out:
        assert abs(o["error_kg"]) < 1e-4      # exp(-25 s / tau) * 6 kg at the end of phase 2
    # from 12 to 18 kg: within 5 % (0.9 kg) after tau ln(6 / 0.9)
    assert out[0]["settling_time_s"] == pytest.approx(tau * math.log(6.0 / 0.9), abs=0.02)
    # from 18 to 12 kg: within 0.6 kg after tau ln(6 / 0.6)
    assert out[1]["settling_time_s"] == pytest.approx(tau * math.log(6.0 / 0.6), abs=0.02)
    biased = metrics.mass_estimate(t, m_hat + 1.0, phases)
    assert biased[1]["error_pct"] == pytest.approx(100.0 / 12.0, rel=1e-4)
    assert math.isnan(biased[1]["settling_time_s"])     # 1 kg > 5 % of 12 kg: never settles


def test_a_leg_the_run_stopped_in_has_no_overshoot_or_settling_time():
    # a move 0 -> 20 m over 45-65 s judged until 60 s (the run's stop): the reference has not
    # arrived; the response has not reached the target, which would read as 0 and 0
    t = np.linspace(45.0, 60.0, 1501)
    ref = 20.0 * (t - 45.0) / 20.0
    y = ref - 0.01
    r = metrics.leg_response(t, y, ref, 45.0, 65.0, 60.0, initial=0.0, target=20.0, band=0.01)
    assert math.isnan(r["overshoot_m"]) and math.isnan(r["overshoot_pct"])
    assert math.isnan(r["settling_time_s"])
    assert r["lag_s"] == pytest.approx(0.01, abs=1e-6)      # both crossed the midpoint at 55 s
    assert not metrics.leg_finished({"t1": 65.0, "t_end": 60.0})
    assert metrics.leg_finished({"t1": 60.0, "t_end": 60.0})
