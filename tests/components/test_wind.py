"""Wind block: scale lengths and intensities, the realised forming filters, turbulence statistics
and spectra, reproducibility and state save/restore, drag, discrete gust, parameter checks.

The closed forms below are transcribed from model.md ('Disturbance: wind') independently of
components/wind.py and components/turbulence.py, so that a typo in either shows up as a failure.
"""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

from components.parameters import ParameterError, with_overrides
from components.stepping import BlockStepper
from components.turbulence import FILTERS, _cholesky, _solve, stationary_factor
from components.wind import Wind, WindParams

FT = 0.3048
KT = 1852.0 / 3600.0
RHO, CD, AREA, HCP = 1.225, 1.1, (0.2, 0.9, 0.4), 0.05


def inputs(pos=(0.0, 0.0, -10.0), vel=(0.0, 0.0, 0.0), att=(0.0, 0.0, 0.0)) -> list[float]:
    return [*pos, *vel, *att]


# -- scale lengths and intensities ---------------------------------------------------------------
def low_altitude(h_m: float, w20: float):
    """MIL-F-8785C low altitude (h in ft inside): L_u, L_v, L_w (m), s_u, s_v, s_w."""
    h = h_m / FT
    L_u = h / (0.177 + 0.000823 * h) ** 1.2
    s_w = 0.1 * w20
    s_u = s_w / (0.177 + 0.000823 * h) ** 0.4
    return L_u * FT, L_u * FT, h * FT, s_u, s_u, s_w


def test_model_md_example_h10_light():
    sc = Wind().scales(10.0)
    assert sc.L_u == pytest.approx(67.4, abs=0.05)
    assert sc.L_v == pytest.approx(67.4, abs=0.05)
    assert sc.L_w == pytest.approx(10.0, abs=1e-12)
    assert sc.sigma_u == pytest.approx(1.46, abs=0.005)
    assert sc.sigma_v == pytest.approx(1.46, abs=0.005)
    assert sc.sigma_w == pytest.approx(0.77, abs=0.005)


@pytest.mark.parametrize("intensity,w20_kt", [("light", 15.0), ("moderate", 30.0),
                                              ("severe", 45.0)])
@pytest.mark.parametrize("h", [3.0, 10.0, 50.0, 150.0, 300.0])
def test_low_altitude_closed_forms(intensity, w20_kt, h):
    sc = Wind(WindParams(intensity=intensity)).scales(h)
    np.testing.assert_allclose(sc, low_altitude(h, w20_kt * KT), rtol=1e-12)


def test_custom_w20_and_altitude_clamp():
    w = Wind(WindParams(intensity="custom", w20=11.0))
    np.testing.assert_allclose(w.scales(20.0), low_altitude(20.0, 11.0), rtol=1e-12)
    assert w.scales(0.5) == w.scales(3.0) == w.scales(-4.0)      # h >= h_min = 3 m
    w5 = Wind(WindParams(altitude_min=5.0))
    assert w5.scales(1.0) == w5.scales(5.0)


def test_mil_hdbk_1797_halves_lateral_and_vertical_scale_lengths():
    a = Wind(WindParams(model="von_karman_8785c")).scales(10.0)
    b = Wind(WindParams(model="von_karman_1797")).scales(10.0)
    assert (b.L_u, 2.0 * b.L_v, 2.0 * b.L_w) == (a.L_u, a.L_v, a.L_w)
    assert b[3:] == a[3:]


@pytest.mark.parametrize("intensity,level_sigma_ftps", [("light", 6.7), ("moderate", 10.1),
                                                        ("severe", 23.6)])
def test_high_altitude_table(intensity, level_sigma_ftps):
    """At 7500 ft (a table altitude) s = MIL-F-8785C Fig. 7 at 1e-2 / 1e-3 / 1e-5, isotropic;
    L = 2500 ft (von Karman) or 1750 ft (Dryden)."""
    h = 7500.0 * FT
    for model, L_ft in [("von_karman_8785c", 2500.0), ("dryden", 1750.0)]:
        sc = Wind(WindParams(model=model, intensity=intensity)).scales(h)
        np.testing.assert_allclose(sc, [L_ft * FT] * 3 + [level_sigma_ftps * FT] * 3, rtol=1e-12)


def test_transition_1000_to_2000_ft_is_linear_and_continuous():
    w = Wind(WindParams(intensity="moderate"))
    lo, hi = w.scales(1000.0 * FT), w.scales(2000.0 * FT)
    # the low-altitude model is isotropic at 1000 ft: L = 1000 ft, s = 0.1 W20 on every axis
    np.testing.assert_allclose(lo, [1000.0 * FT] * 3 + [3.0 * KT] * 3, rtol=1e-9)
    np.testing.assert_allclose(w.scales(999.999 * FT), lo, rtol=1e-5)
    np.testing.assert_allclose(w.scales(2000.001 * FT), hi, rtol=1e-5)
    np.testing.assert_allclose(hi[:3], [2500.0 * FT] * 3, rtol=1e-12)
    mid = w.scales(1500.0 * FT)
    np.testing.assert_allclose(mid, 0.5 * (np.array(lo) + np.array(hi)), rtol=1e-12)


# -- the realised forming filters ----------------------------------------------------------------
def state_space(w: Wind, u: list[float]):
    """(A, B, C) of the block's turbulence filters at inputs u, extracted through its own
    derivatives (x' = A x + B xi with xi the held standard normals) and its turbulence output."""
    n = len(w.state_names)
    zero = [0.0] * n
    w.set_discrete_state({**w.get_discrete_state(), "noise": [0.0, 0.0, 0.0]})
    A = np.array([w.derivatives(0.0, list(np.eye(n)[j]), u) for j in range(n)]).T
    C = np.array([w.turbulence(list(np.eye(n)[j]), u) for j in range(n)]).T
    B = np.zeros((n, 3))
    for i in range(3):
        w.noise = [1.0 if k == i else 0.0 for k in range(3)]
        B[:, i] = w.derivatives(0.0, zero, u)
    w.noise = [0.0, 0.0, 0.0]
    return A, B, C


def model_md_filters(model: str, sc, V: float, s: np.ndarray):
    """H_u, H_v, H_w of model.md at Laplace variable(s) s."""
    if model == "dryden":
        Tu, Tv, Tw = sc.L_u / V, sc.L_v / V, sc.L_w / V
        Hu = sc.sigma_u * np.sqrt(2 * sc.L_u / (np.pi * V)) / (1 + Tu * s)
        Hv = (sc.sigma_v * np.sqrt(sc.L_v / (np.pi * V)) * (1 + np.sqrt(3) * Tv * s)
              / (1 + Tv * s) ** 2)
        Hw = (sc.sigma_w * np.sqrt(sc.L_w / (np.pi * V)) * (1 + np.sqrt(3) * Tw * s)
              / (1 + Tw * s) ** 2)
        return Hu, Hv, Hw
    m = 2.0 if model == "von_karman_1797" else 1.0
    Tu = sc.L_u / V
    Hu = (sc.sigma_u * np.sqrt(2 * sc.L_u / (np.pi * V)) * (1 + 0.25 * Tu * s)
          / (1 + 1.357 * Tu * s + 0.1987 * Tu ** 2 * s ** 2))

    def lateral(sigma, L):
        T = m * L / V
        return (sigma * np.sqrt(m * L / (np.pi * V))
                * (1 + 2.7478 * T * s + 0.3398 * T ** 2 * s ** 2)
                / (1 + 2.9958 * T * s + 1.9754 * T ** 2 * s ** 2 + 0.1539 * T ** 3 * s ** 3))
    return Hu, lateral(sc.sigma_v, sc.L_v), lateral(sc.sigma_w, sc.L_w)


def von_karman_psd(omega, sigma, L, V, axis):
    """One-sided PSD per rad/s of the von Karman spectra (8785C form), temporal frequency."""
    a = (1.339 * L * omega / V) ** 2
    if axis == 0:
        return sigma ** 2 * 2 * L / (np.pi * V) / (1 + a) ** (5 / 6)
    return sigma ** 2 * L / (np.pi * V) * (1 + 8 / 3 * a) / (1 + a) ** (11 / 6)


def dryden_psd(omega, sigma, L, V, axis):
    a = (L * omega / V) ** 2
    if axis == 0:
        return sigma ** 2 * 2 * L / (np.pi * V) / (1 + a)
    return sigma ** 2 * L / (np.pi * V) * (1 + 3 * a) / (1 + a) ** 2


def analytic_psd(model: str, sc, V: float, omega, axis: int):
    """The spectrum each model approximates, with that model's own scale lengths."""
    L, sigma = sc[axis], sc[3 + axis]
    if model == "dryden":
        return dryden_psd(omega, sigma, L, V, axis)
    if model == "von_karman_1797" and axis > 0:
        L = 2.0 * L                       # MIL-HDBK-1797 writes 2 L_v, 2 L_w in the spectra
    return von_karman_psd(omega, sigma, L, V, axis)


def frequency_response(A, B, C, omega, Ts):
    """Gust per unit noise n (variance pi/Ts, i.e. sqrt(pi/Ts) xi): 3 x 3 x len(omega)."""
    n = A.shape[0]
    H = np.array([C @ np.linalg.solve(1j * w * np.eye(n) - A, B) for w in omega])
    return np.moveaxis(H, 0, -1) / math.sqrt(math.pi / Ts)


MODELS = ["von_karman_8785c", "von_karman_1797", "dryden"]


@pytest.mark.parametrize("model", MODELS)
@pytest.mark.parametrize("h,V", [(10.0, 5.0), (3.0, 12.0), (120.0, 7.0), (900.0, 30.0)])
def test_realised_filters_equal_model_md_transfer_functions(model, h, V):
    w = Wind(WindParams(model=model, mean_speed=0.0, sample_period=0.02))
    u = inputs(pos=(5.0, -3.0, -h), vel=(V, 0.0, 0.0))
    A, B, C = state_space(w, u)
    omega = np.logspace(-3, 2, 41) * V / w.scales(h).L_w
    H = frequency_response(A, B, C, omega, 0.02)
    ref = model_md_filters(model, w.scales(h), V, 1j * omega)
    for i in range(3):
        np.testing.assert_allclose(H[i, i], ref[i], rtol=1e-9, atol=0.0)
        for j in range(3):
            if j != i:        # each noise channel drives only its own axis
                assert np.max(np.abs(H[i, j])) == 0.0


@pytest.mark.parametrize("model", MODELS)
def test_realised_filters_follow_the_analytic_spectra(model):
    """2 (pi/Ts)(Ts/(2 pi)) |H(j w)|^2 = |H|^2 (noise spectrum 1/2 two-sided) against the
    spectrum: the von Karman rational forms are within 5 % (log error 0.05) over
    w T in [0.01, 10]; the Dryden forms are exact spectral factors."""
    V, h, Ts = 8.0, 10.0, 0.01
    w = Wind(WindParams(model=model, mean_speed=0.0, sample_period=Ts))
    A, B, C = state_space(w, inputs(pos=(0.0, 0.0, -h), vel=(0.0, V, 0.0)))
    sc = w.scales(h)
    T = (sc.L_u / V, (2.0 if model == "von_karman_1797" else 1.0) * sc.L_v / V,
         (2.0 if model == "von_karman_1797" else 1.0) * sc.L_w / V)
    for axis in range(3):
        omega = np.logspace(-2, 1, 61) / T[axis]
        H = frequency_response(A, B, C, omega, Ts)[axis, axis]
        gain = np.abs(H) ** 2 * 2 * (math.pi / Ts) * (Ts / (2 * math.pi))
        err = np.abs(np.log(gain / analytic_psd(model, sc, V, omega, axis)))
        assert err.max() < (1e-9 if model == "dryden" else 0.05)


# -- the small linear algebra of the stationary start, against numpy ------------------------------
def test_solve_and_cholesky_against_numpy():
    rng = np.random.default_rng(5)
    for n in (1, 2, 4, 9):
        for _ in range(20):
            M, b = rng.normal(size=(n, n)), rng.normal(size=n)
            np.testing.assert_allclose(_solve(M.tolist(), b.tolist()), np.linalg.solve(M, b),
                                       rtol=1e-9, atol=1e-9 * np.abs(np.linalg.solve(M, b)).max())
            G = rng.normal(size=(n, n))
            S = G @ G.T + n * np.eye(n)
            np.testing.assert_allclose(_cholesky(S.tolist()), np.linalg.cholesky(S), rtol=1e-12,
                                       atol=1e-13)
    # a zero leading pivot needs the row exchange
    np.testing.assert_allclose(_solve([[0.0, 1.0], [2.0, 3.0]], [1.0, 8.0]), [2.5, 1.0])
    with pytest.raises(ValueError):
        _solve([[1.0, 2.0], [2.0, 4.0]], [1.0, 2.0])
    with pytest.raises(ValueError):
        _cholesky([[1.0, 2.0], [2.0, 1.0]])


def numpy_stationary_factor(k, num, den):
    """The Lyapunov solve with numpy: (A kron I + I kron A) vec(P) = -vec(Q), row-major."""
    n = len(den) - 1
    A = np.zeros((n, n))
    A[np.arange(n - 1), np.arange(1, n)] = 1.0
    A[n - 1, :] = -np.asarray(den[:n]) / den[n]
    b = np.zeros(n)
    b[-1] = 1.0 / den[n]
    Q = k * np.outer(b, b)
    P = np.linalg.solve(np.kron(A, np.eye(n)) + np.kron(np.eye(n), A), -Q.ravel()).reshape(n, n)
    return A, Q, P


@pytest.mark.parametrize("model", MODELS)
def test_stationary_factor_solves_the_lyapunov_equation(model):
    """The plain-Python factor: lower triangular, L L^T = P with A P + P A^T + Q = 0 (the
    stationary covariance of the companion states at T = 1), equal to numpy's Kronecker solve."""
    for k, num, den in FILTERS[model]:
        L = np.array(stationary_factor(k, num, den))
        assert np.array_equal(L, np.tril(L))
        A, Q, P_np = numpy_stationary_factor(k, num, den)
        P = L @ L.T
        np.testing.assert_allclose(P, P_np, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(A @ P + P @ A.T + Q, 0.0, atol=1e-14)
# -- statistics of long runs ---------------------------------------------------------------------
def welch(x: np.ndarray, Ts: float, nseg: int):
    """Welch's PSD (Hann window, 50 % overlap), one-sided per rad/s: (omega, Phi, segments)."""
    win = np.hanning(nseg)
    starts = range(0, len(x) - nseg + 1, nseg // 2)
    P = np.zeros(nseg // 2 + 1)
    for i in starts:
        seg = x[i:i + nseg]
        P += np.abs(np.fft.rfft((seg - seg.mean()) * win)) ** 2
    P *= Ts / (win @ win) / len(starts)       # per Hz, two-sided
    P[1:-1] *= 2.0                            # one-sided
    omega = 2 * np.pi * np.fft.rfftfreq(nseg, Ts)
    return omega, P / (2 * np.pi), len(starts)


def band_log_errors(x, Ts, T, psd, nseg, lo=0.2, hi=10.0, bands=8):
    """ln(mean(estimate / theory)) in log-spaced bands of omega T in [lo, hi]; the theory includes
    the hold's sinc^2 (the noise is held over Ts)."""
    omega, P, _ = welch(x, Ts, nseg)
    theory = psd(omega) * np.sinc(omega * Ts / (2 * np.pi)) ** 2
    edges = np.logspace(math.log10(lo), math.log10(hi), bands + 1) / T
    out = []
    for a, b in zip(edges[:-1], edges[1:]):
        m = (omega >= a) & (omega < b)
        assert m.sum() >= 2
        out.append(math.log(np.mean(P[m] / theory[m])))
    return np.array(out)


H_RUN, V_RUN = 10.0, 10.0     # m, m/s: T_u = T_v = 6.7 s, T_w = 1.0 s


def long_run(model: str, Ts: float, max_step: float, n: int, seed: int = 3) -> np.ndarray:
    """Turbulence at constant altitude and airspeed, stepped one noise sample per step."""
    w = Wind(WindParams(model=model, mean_speed=0.0, seed=seed, sample_period=Ts,
                        max_step=max_step))
    st = BlockStepper(w)
    st.set_inputs(inputs(pos=(0.0, 0.0, -H_RUN), vel=(V_RUN, 0.0, 0.0)))
    st.initialize()
    out = np.empty((n, 3))
    for k in range(n):
        st.step(k * Ts, Ts)
        out[k] = st.outputs()[0:3]
    return out


@pytest.fixture(scope="module")
def runs():
    """Per model: u, v from a run with Ts = 0.25 s (0.04 T_u; 2 RK4 steps per sample keep the
    faster w filter stable), 20,000 s long; w from a run with Ts = 0.05 s (0.05 T_w), 2,500 s."""
    cache = {}

    def get(model):
        if model not in cache:
            cache[model] = (long_run(model, 0.25, 0.125, 80_000), long_run(model, 0.05, 0.05,
                                                                           50_000))
        return cache[model]
    return get


def axis_record(runs, model, axis):
    uv, w = runs(model)
    return (uv[:, axis], 0.25, 8192) if axis < 2 else (w[:, axis], 0.05, 4096)


@pytest.mark.parametrize("model", MODELS)
def test_turbulence_std_is_sigma_within_10_percent(runs, model):
    sc = Wind(WindParams(model=model)).scales(H_RUN)
    for axis in range(3):
        x, _, _ = axis_record(runs, model, axis)
        assert abs(x.mean()) < 0.15 * sc[3 + axis]
        assert x.std() == pytest.approx(sc[3 + axis], rel=0.10)


@pytest.mark.parametrize("model", MODELS)
def test_turbulence_spectrum_follows_the_analytic_spectrum(runs, model):
    """Welch estimate vs the analytic spectrum in 8 log bands of omega T in [0.2, 10]: mean
    |ln ratio| < 0.1 and every band < 0.3; and the data fit their own spectrum better than the
    other family's (von Karman vs Dryden), so the test can tell them apart."""
    sc = Wind(WindParams(model=model)).scales(H_RUN)
    other = "dryden" if model != "dryden" else "von_karman_8785c"
    sc_other = Wind(WindParams(model=other)).scales(H_RUN)
    m = 2.0 if model == "von_karman_1797" else 1.0
    own_err, other_err = [], []
    for axis in range(3):
        x, Ts, nseg = axis_record(runs, model, axis)
        T = (m if axis else 1.0) * sc[axis] / V_RUN
        e = band_log_errors(x, Ts, T,
                            lambda om, axis=axis: analytic_psd(model, sc, V_RUN, om, axis), nseg)
        assert np.abs(e).mean() < 0.10, (axis, e)
        assert np.abs(e).max() < 0.30, (axis, e)
        own_err.append(np.abs(e).mean())
        o = band_log_errors(x, Ts, T,
                            lambda om, axis=axis: analytic_psd(other, sc_other, V_RUN, om, axis),
                            nseg)
        other_err.append(np.abs(o).mean())
    assert np.mean(own_err) < np.mean(other_err)


def test_stationary_start():
    """With start_stationary the initial turbulence already has std ~ sigma (over seeds)."""
    u = inputs(vel=(10.0, 0.0, 0.0))
    sc = Wind(WindParams(mean_speed=0.0)).scales(10.0)
    first = []
    for seed in range(400):
        w = Wind(WindParams(mean_speed=0.0, seed=seed))
        first.append(w.turbulence(w.initialize(0.0, w.initial_state(), u), u))
    np.testing.assert_allclose(np.std(first, axis=0), sc[3:], rtol=0.12)
    w = Wind(WindParams(start_stationary=False))
    assert w.initialize(0.0, w.initial_state(), u) == [0.0] * 8


# -- reproducibility and state -------------------------------------------------------------------
def flight_inputs(k: int) -> list[float]:
    """Slowly varying position, velocity, yaw (so the filter coefficients vary too)."""
    t = 0.001 * k
    return inputs(pos=(t, 0.5 * t, -2.0 - 3.0 * t), vel=(1.0 + math.sin(t), 0.5, -3.0),
                  att=(0.01, -0.02, 0.3 * t))


def fly(st: BlockStepper, k0: int, k1: int) -> list[list[float]]:
    out = []
    for k in range(k0, k1):
        st.set_inputs(flight_inputs(k))
        st.step(0.001 * k, 0.001)
        out.append(st.outputs())
    return out


def new_stepper(**kw) -> BlockStepper:
    st = BlockStepper(Wind(WindParams(**kw)))
    st.set_inputs(flight_inputs(0))
    st.initialize()
    return st


@pytest.mark.parametrize("model", MODELS)
def test_same_seed_same_wind_bit_for_bit(model):
    a = fly(new_stepper(model=model, seed=7), 0, 1500)
    b = fly(new_stepper(model=model, seed=7), 0, 1500)
    c = fly(new_stepper(model=model, seed=8), 0, 1500)
    assert a == b
    assert all(x[0:3] != y[0:3] for x, y in zip(a[1:], c[1:]))


def test_1797_equals_8785c_at_every_altitude():
    """MIL-HDBK-1797's halved L_v, L_w inside its 2 L_v, 2 L_w spectra: the same wind."""
    for z in (-10.0, -450.0, -3000.0):
        out = []
        for model in ("von_karman_8785c", "von_karman_1797"):
            st = new_stepper(model=model, seed=2)
            st.set_inputs(inputs(pos=(0.0, 0.0, z), vel=(12.0, 0.0, 0.0)))
            out.append([st.step(0.01 * k, 0.01) or st.outputs() for k in range(300)])
        assert out[0] == out[1]


@pytest.mark.parametrize("model", MODELS + ["none"])
def test_state_save_restore_is_exact(model):
    st = new_stepper(model=model, seed=11, gust_amplitude=(0.5, 0.0, 0.0), gust_start=0.9)
    fly(st, 0, 700)
    saved = st.get_state()
    ref = fly(st, 700, 1400)
    st.set_state(saved)
    assert fly(st, 700, 1400) == ref
    st.set_state(saved)                       # a state can be restored twice
    assert fly(st, 700, 1400) == ref
    other = new_stepper(model=model, seed=99, gust_amplitude=(0.5, 0.0, 0.0), gust_start=0.9)
    other.set_state(saved)                    # and into another instance (same parameters)
    assert fly(other, 700, 1400) == ref


def test_state_is_plain_data_that_survives_json():
    """The saved state (random.Random's, with its cached second Gaussian) goes through JSON
    and restores bit-identically into another instance; saved after an odd and an even number
    of draws (3 per sample), so both values of the cached Gaussian are exercised."""
    st = new_stepper(seed=5)
    cached = set()
    for k0 in (0, 10):                          # one more noise sample in between
        fly(st, k0, k0 + 10)
        saved = st.get_state()
        text = json.dumps(saved)
        assert json.loads(text) == saved           # lists, ints, floats, None: nothing lost
        cached.add(saved["discrete"]["rng"]["gauss_next"] is None)
        ref = fly(st, k0 + 10, k0 + 400)
        other = new_stepper(seed=99)
        other.set_state(json.loads(text))
        assert fly(other, k0 + 10, k0 + 400) == ref
        st.set_state(json.loads(text))
        assert fly(st, k0 + 10, k0 + 400) == ref
        st.set_state(json.loads(text))
    assert cached == {True, False}


def test_noise_is_held_between_samples():
    st = new_stepper(sample_period=0.01)
    held = []
    for k in range(40):
        st.step(0.001 * k, 0.001)
        held.append(tuple(st.block.noise))
    # drawn at t = 0 (initialize), then at the end of every 10th step (t = 0.01, 0.02, ...)
    assert len(set(held)) == 5
    for i in range(1, 40):
        assert (held[i] != held[i - 1]) == ((i + 1) % 10 == 0)


# -- mean wind, axes, airspeed ------------------------------------------------------------------
def test_turbulence_axes_follow_the_mean_wind_direction():
    u = inputs(vel=(0.0, 0.0, 0.0))
    w = Wind(WindParams(mean_direction=math.pi / 2))      # blowing toward east (+y)
    tu, tv, tw = w.turbulence([1.0, 0, 0, 0, 0, 0, 0, 0], u)
    gust = w.output(0.0, [1.0, 0, 0, 0, 0, 0, 0, 0], u)[0:3]
    np.testing.assert_allclose(gust, [0.0, tu, 0.0], atol=1e-15)
    gust = w.output(0.0, [0, 0, 1.0, 0, 0, 0, 0, 0], u)[0:3]   # v: 90 deg right of u = -x
    np.testing.assert_allclose(gust, [-w.turbulence([0, 0, 1.0, 0, 0, 0, 0, 0], u)[1], 0, 0],
                               atol=1e-15)
    gust = w.output(0.0, [0, 0, 0, 0, 0, 1.0, 0, 0], u)[0:3]   # w: down
    np.testing.assert_allclose(gust, [0, 0, w.turbulence([0, 0, 0, 0, 0, 1.0, 0, 0], u)[2]],
                               atol=1e-15)
    calm = Wind(WindParams(mean_speed=0.0, mean_direction=math.pi / 2))   # no mean wind: u = x
    tu = calm.turbulence([1.0, 0, 0, 0, 0, 0, 0, 0], u)[0]
    np.testing.assert_allclose(calm.output(0.0, [1.0, 0, 0, 0, 0, 0, 0, 0], u)[0:3],
                               [tu, 0, 0], atol=1e-15)


def test_airspeed_is_relative_to_the_mean_wind_and_clamped():
    w = Wind(WindParams(mean_speed=3.0))
    x = w.initial_state()
    assert w.output(0.0, x, inputs(vel=(10.0, 0.0, 0.0)))[9] == pytest.approx(7.0)
    assert w.output(0.0, x, inputs(vel=(3.0, 6.0, -8.0)))[9] == pytest.approx(10.0)
    assert w.output(0.0, x, inputs(vel=(1.0, 2.0, 2.0)))[9] == 5.0        # |(-2,2,2)| < V_min


# -- drag ------------------------------------------------------------------------------------------
def calm_block(**kw) -> Wind:
    return Wind(WindParams(model="none", **kw))


def drag_out(w: Wind, vel=(0.0, 0.0, 0.0), psi=0.0, t=0.0):
    y = w.output(t, w.initial_state(), inputs(vel=vel, att=(0.0, 0.0, psi)))
    return np.array(y[3:6]), np.array(y[6:9])


def test_drag_mean_wind_pushes_a_hovering_vehicle_downwind():
    F, M = drag_out(calm_block(mean_speed=3.0, mean_direction=0.0))
    fx = 0.5 * RHO * CD * AREA[0] * 9.0
    np.testing.assert_allclose(F, [fx, 0.0, 0.0], atol=1e-14)
    np.testing.assert_allclose(M, [0.0, -HCP * fx, 0.0], atol=1e-14)
    F, M = drag_out(calm_block(mean_speed=3.0, mean_direction=math.pi / 2))   # toward east
    fy = 0.5 * RHO * CD * AREA[1] * 9.0
    np.testing.assert_allclose(F, [0.0, fy, 0.0], atol=1e-14)
    np.testing.assert_allclose(M, [HCP * fy, 0.0, 0.0], atol=1e-14)


def test_drag_in_yaw_rotated_axes():
    w = calm_block(mean_speed=3.0, mean_direction=0.0)
    # yawed 90 deg (nose east, body y south): the wind toward north hits the side (wing) area
    # and pushes toward body -y, i.e. still toward north
    F, M = drag_out(w, psi=math.pi / 2)
    fy_body = -0.5 * RHO * CD * AREA[1] * 9.0
    np.testing.assert_allclose(F, [-fy_body, 0.0, 0.0], atol=1e-13)
    np.testing.assert_allclose(M, [HCP * fy_body, 0.0, 0.0], atol=1e-13)
    # yawed 45 deg (nose north-east): the wind blows toward body +x and -y (from behind-right),
    # 3/sqrt(2) m/s on each, each with its own area; rotated back to NED
    F, M = drag_out(w, psi=math.pi / 4)
    b = 3.0 / math.sqrt(2.0)
    fbx, fby = 0.5 * RHO * CD * AREA[0] * b * b, -0.5 * RHO * CD * AREA[1] * b * b
    c = s = math.sqrt(0.5)
    np.testing.assert_allclose(F, [c * fbx - s * fby, s * fbx + c * fby, 0.0], atol=1e-13)
    np.testing.assert_allclose(M, [HCP * fby, -HCP * fbx, 0.0], atol=1e-13)


def test_drag_opposes_motion_in_still_air_and_scales_with_parameters():
    F, _ = drag_out(calm_block(mean_speed=0.0), vel=(2.0, -1.0, 0.5))
    k = 0.5 * RHO * CD
    np.testing.assert_allclose(F, [-k * AREA[0] * 4.0, k * AREA[1] * 1.0, -k * AREA[2] * 0.25],
                               atol=1e-14)
    F2, _ = drag_out(calm_block(mean_speed=0.0, rho=2 * RHO, drag_coefficient=0.5 * CD,
                                area=(0.4, 0.9, 0.1)), vel=(2.0, -1.0, 0.5))
    np.testing.assert_allclose(F2, [-k * 0.4 * 4.0, k * 0.9, -k * 0.1 * 0.25], atol=1e-14)
    assert np.all(drag_out(calm_block(mean_speed=0.0, drag_coefficient=0.0),
                           vel=(2.0, -1.0, 0.5))[0] == 0.0)


# -- discrete gust -------------------------------------------------------------------------------
def test_discrete_gust_1_cosine_shapes_and_drag():
    A = (1.0, -2.0, 0.5)
    ramp = calm_block(mean_speed=0.0, gust_start=2.0, gust_length=4.0, gust_amplitude=A)
    pulse = calm_block(mean_speed=0.0, gust_start=2.0, gust_length=4.0, gust_amplitude=A,
                       gust_shape="pulse")
    x, u = ramp.initial_state(), inputs()
    for t, f_ramp, f_pulse in [(1.0, 0.0, 0.0), (2.0, 0.0, 0.0), (3.0, 0.5 - 0.5 * math.sqrt(0.5),
                                                                   0.5), (4.0, 0.5, 1.0),
                               (6.0, 1.0, 0.0), (10.0, 1.0, 0.0)]:
        np.testing.assert_allclose(ramp.output(t, x, u)[0:3], np.array(A) * f_ramp, atol=1e-15)
        np.testing.assert_allclose(pulse.output(t, x, u)[0:3], np.array(A) * f_pulse, atol=1e-15)
    F = np.array(ramp.output(10.0, x, u)[3:6])            # at rest: the gust pushes along A
    k = 0.5 * RHO * CD
    np.testing.assert_allclose(F, [k * AREA[0] * 1.0, -k * AREA[1] * 4.0, k * AREA[2] * 0.25],
                               atol=1e-14)
    assert calm_block(mean_speed=0.0).output(4.0, x, u)[0:3] == [0.0, 0.0, 0.0]   # default off


# -- parameters and the block contract ------------------------------------------------------------
@pytest.mark.parametrize("overrides,name,expected", [
    ({"rho": -1.0}, "rho", "(0.0, inf)"),
    ({"sample_period": 0.0}, "sample_period", "(0.0, inf)"),
    ({"model": "kolmogorov"}, "model", "'von_karman_8785c'"),
    ({"intensity": "extreme"}, "intensity", "'severe'"),
    ({"area": (0.2, -0.9, 0.4)}, "area[2]", "[0.0, inf)"),
    ({"mean_speed": -1.0}, "mean_speed", "[0.0, inf)"),
    ({"airspeed_min": 0.0}, "airspeed_min", "(0.0, inf)"),
    ({"max_step": -0.01}, "max_step", "(0.0, inf)"),
    ({"gust_length": 0.0}, "gust_length", "(0.0, inf)"),
    ({"exceedance": "1e-7"}, "exceedance", "'1e-6'"),
])
def test_bad_parameters_name_the_parameter_and_range(overrides, name, expected):
    with pytest.raises(ParameterError) as err:
        Wind(WindParams(**overrides))
    msg = str(err.value)
    assert "BiplaneWind" in msg and f"'{name}'" in msg and expected in msg
    with pytest.raises(ParameterError, match=name.replace("[", r"\[").replace("]", r"\]")):
        with_overrides(WindParams, overrides, Wind.model_name)


def test_block_contract():
    w = Wind()
    assert w.model_name == "BiplaneWind"
    assert [s.name for s in w.inputs] == ["position", "velocity", "attitude"]
    assert [(s.name, s.size) for s in w.outputs] == [("gust", 3), ("force", 3), ("moment", 3),
                                                      ("airspeed", 1)]
    assert w.n_u == 9 and w.n_y == 10 and len(w.initial_state()) == 8
    assert w.sample_period == 0.01 and w.max_step == 0.01
    assert Wind(WindParams(model="none")).sample_period is None
    assert "H_u(s)" in w.equations and "F_b,i" in w.equations
