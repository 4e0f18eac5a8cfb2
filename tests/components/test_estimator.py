"""The dual observer (components.estimator): ESO (eq. 2) and DO (eqs. 19-21) against the plant.

The plant and the estimator are stepped together with :class:`components.stepping.BlockStepper`
(communication step h, inputs held over the step), the estimator fed the plant's ``meas`` and
``applied``: exactly the co-simulation loop. The estimator then sees the measurement held over each
step, i.e. delayed by h/2 on average; the error bounds below are stated in terms of that delay.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from components.airframe import b_constants, wrap_angle
from components.estimator import STATE_NAMES, Estimator, EstimatorParams, _cubic_roots, _rk4_radius
from components.parameters import ParameterError, with_overrides
from components.plant import Plant, PlantParams
from components.stepping import BlockStepper

HOVER_T = 117.6      # N, m g at 12 kg
MASS = 12.0          # kg
ANGLES = [0, 1, 2]   # channel indices of phi, theta, psi
TRUE_POS = [0, 2, 4, 6, 8, 10]    # plant state indices of phi, theta, psi, z, x, y
TRUE_RATE = [1, 3, 5, 7, 9, 11]   # ... of p, q, r, zdot, xdot, ydot


def estimator(**overrides) -> Estimator:
    return Estimator(with_overrides(EstimatorParams, overrides, "BiplaneEstimator"))


def fly(t_end, cmd=lambda t: (HOVER_T, 0.0, 0.0, 0.0), force=lambda t: (0.0, 0.0, 0.0),
        moment=lambda t: (0.0, 0.0, 0.0), plant=None, est=None, h=1e-3, inv_mass=1.0 / MASS,
        wrap_psi=False, on_step=None):
    """Step plant and estimator together; returns arrays t, plant state, plant d, estimator y, x.

    ``on_step(k, t, stepper)`` may modify the estimator's state before step ``k``.
    """
    plant = plant or Plant()
    est = est or Estimator()
    ps, es = BlockStepper(plant), BlockStepper(est)
    n = round(t_end / h)
    rec = {"t": [], "state": [], "d": [], "y": [], "x": []}

    def feed(t):
        ps.set_inputs(list(cmd(t)) + list(force(t)) + list(moment(t)) + [MASS])
        y = ps.outputs()
        meas = y[0:6]
        if wrap_psi:
            meas[2] = wrap_angle(meas[2])
        es.set_inputs(meas + y[18:22] + [inv_mass])
        return y

    for k in range(n + 1):
        t = k * h
        feed(t)
        if k == 0:
            ps.initialize()
            es.initialize()
        if on_step is not None:
            on_step(k, t, es)
        y = feed(t)
        rec["t"].append(t)
        rec["state"].append(y[6:18])
        rec["d"].append(y[22:28])
        rec["y"].append(es.outputs())
        rec["x"].append(list(es.x))
        if k < n:
            ps.step(t, h)
            es.step(t, h)
    return {key: np.array(v) for key, v in rec.items()}


# -- contract ------------------------------------------------------------------------------------
def test_signals_and_state_layout():
    e = Estimator()
    assert e.model_name == "BiplaneEstimator"
    assert e.n_u == 11 and e.n_y == 24
    assert len(STATE_NAMES) == 24 == len(e.initial_state())
    assert STATE_NAMES[0] == "zeta1_phi" and STATE_NAMES[8] == "zeta2_psi"
    assert STATE_NAMES[17] == "zeta3_y" and STATE_NAMES[23] == "n_y"
    assert Estimator.direct_feedthrough is False
    assert e.max_step == 0.001
    for name in ("(eq. 2)", "(eqs. 19-21)", "lf(e, chi, mu)", "(-pi, pi]", "d^_i  = n_i + L_i v_i"):
        assert name in Estimator.equations


def test_outputs_depend_on_state_only():
    e = Estimator()
    rng = np.random.default_rng(3)
    x = list(rng.normal(size=24))
    u1 = list(rng.normal(size=10)) + [0.08]
    u2 = list(rng.normal(size=10)) + [0.05]
    assert e.output(0.0, x, u1) == e.output(1.0, x, u2)
    L = [10.0] * 3 + [5.0] * 3
    y = e.output(0.0, x, u1)
    assert y[:18] == x[:18]
    assert y[18:] == pytest.approx([x[18 + i] + L[i] * x[6 + i] for i in range(6)], abs=1e-15)


def test_initialize_from_measurement():
    e = Estimator()
    meas = [0.1, -0.2, 3.0, -5.0, 1.0, 2.0]
    x = e.initialize(0.0, [1.0] * 24, meas + [HOVER_T, 0.0, 0.0, 0.0, 1.0 / MASS])
    assert x[0:6] == meas
    assert x[6:18] == [0.0] * 12
    assert e.output(0.0, x, [])[18:24] == [0.0] * 6
    x0 = estimator(init_from_measurement=False).initialize(
        0.0, [0.0] * 24, meas + [HOVER_T, 0.0, 0.0, 0.0, 1.0 / MASS])
    assert x0 == [0.0] * 24


def test_hover_equilibrium_is_a_fixed_point():
    """At hover with the ESO started at the measurement, every derivative is zero."""
    e = Estimator()
    thrust = 12.0 * 9.8 / (math.cos(0.1) * math.cos(-0.05))   # balances g when tilted
    u = [0.1, -0.05, 0.7, -3.0, 2.0, 1.0, thrust, 0.0, 0.0, 0.0, 1.0 / 12.0]
    x = e.initialize(0.0, e.initial_state(), u)
    d = e.derivatives(0.0, x, u)
    # z balances; x, y accelerate with the tilted thrust, and only B_x, B_y enter zeta2'
    ux = math.sin(0.1) * math.sin(0.7) + math.cos(0.1) * math.sin(-0.05) * math.cos(0.7)
    uy = math.cos(0.1) * math.sin(-0.05) * math.sin(0.7) - math.sin(0.1) * math.cos(0.7)
    a = u[6] / 12.0
    assert d[0:6] == [0.0] * 6 and d[12:18] == [0.0] * 6
    assert d[6:12] == pytest.approx([0.0, 0.0, 0.0, 0.0, -a * ux, -a * uy], abs=1e-12)
    # the DO sees v' = F: dhat' = L (v' - F - dhat) = 0
    L = e.L
    assert [d[18 + i] + L[i] * d[6 + i] for i in range(6)] == pytest.approx([0.0] * 6, abs=1e-12)


def test_inv_mass_must_be_positive():
    e = Estimator()
    with pytest.raises(ValueError, match="BiplaneEstimator.*inv_mass"):
        e.derivatives(0.0, [0.0] * 24, [0.0] * 6 + [HOVER_T, 0.0, 0.0, 0.0, 0.0])


# -- ESO -----------------------------------------------------------------------------------------
def excitation(t):
    """Hover thrust plus small sinusoidal thrust and moments (N, N m)."""
    return (HOVER_T + 2.0 * math.sin(3.0 * t), 0.05 * math.sin(2.0 * t),
            0.05 * math.sin(1.5 * t + 1.0), 0.05 * math.sin(t))


@pytest.mark.parametrize("h", [1e-3, 5e-4])
def test_eso_converges_to_true_state(h):
    """Started at zero while the plant is at (1, -2, -3) m and (0.1, -0.05, 0.3) rad, the ESO
    converges, in 1 s, to the true angles, rates, positions and velocities.

    What is left is the measurement held over the communication step h: the ESO tracks the true
    state delayed by h/2 on average, so |zeta1 - x| <= h max|x'| and |zeta2 - x'| <= h max|x''|
    plus the ESO's own lag for the slowly varying total disturbance (< 5e-5 rad/s or m/s). Both
    bounds shrink with h (the test runs at two steps).
    """
    plant = Plant(with_overrides(PlantParams, {"initial_position": (1.0, -2.0, -3.0),
                                               "initial_attitude": (0.1, -0.05, 0.3)}, "plant"))
    r = fly(3.0, cmd=excitation, plant=plant, est=estimator(init_from_measurement=False), h=h)
    t, s, y = r["t"], r["state"], r["y"]
    pos, rate = s[:, TRUE_POS], s[:, TRUE_RATE]
    acc = np.gradient(rate, h, axis=0)
    err1, err2 = np.abs(y[:, 0:6] - pos), np.abs(y[:, 6:12] - rate)
    assert err1[0].max() > 2.9                     # it really starts far off (z: 3 m)
    after = t >= 1.0
    bound1 = h * np.abs(rate).max(axis=0) + 1e-6
    bound2 = h * np.abs(acc).max(axis=0) + 5e-5
    assert np.all(err1[after].max(axis=0) <= bound1), (err1[after].max(axis=0), bound1)
    assert np.all(err2[after].max(axis=0) <= bound2), (err2[after].max(axis=0), bound2)
    # the motion is real (not a trivially small signal)
    assert np.abs(rate[:, ANGLES]).max() > 0.02 and np.abs(rate[:, 3:]).max() > 1.0


def total_unknown(s, d, b):
    """What zeta3 estimates: d plus, for the attitude channels, the gyroscopic terms (true
    state)."""
    p, q, r = s[:, 1], s[:, 3], s[:, 5]
    f = d.copy()
    f[:, 0] += (b.b1 * r + b.b2 * p) * q
    f[:, 1] += b.b5 * p * r - b.b6 * (p * p - r * r)
    f[:, 2] += (b.b8 * p - b.b2 * r) * q
    return f


FORCE = (3.0, -2.0, 1.5)      # N, world: d_x, d_y, d_z = 0.25, -0.167, 0.125 m/s2
MOMENT = (0.05, -0.04, 0.03)  # N m, body


def test_eso_and_do_converge_to_constant_disturbance():
    """A constant external force and moment: zeta3 converges to the total unknown acceleration
    (d for z, x, y; d plus the gyroscopic terms for the angles), the DO's dhat to d itself."""
    r = fly(2.0, force=lambda t: FORCE, moment=lambda t: MOMENT)
    t, s, d, y = r["t"], r["state"], r["d"], r["y"]
    assert np.ptp(d, axis=0).max() == 0.0           # the disturbance is constant
    dd = d[-1]
    assert dd[4] == pytest.approx(FORCE[0] / MASS) and dd[3] == pytest.approx(FORCE[2] / MASS)
    f = total_unknown(s, d, b_constants(1.86, 2.03, 3.617))
    late = t >= 1.0
    # zeta3 within 1 % of |d| of the total unknown acceleration, plus the bias of sampling it at
    # the end of a step of held measurement (about c3 w0^3 h^2 |v| / 12; here twice that)
    w0 = np.array([40.0] * 3 + [20.0] * 3)
    v_max = np.abs(s[:, TRUE_RATE]).max(axis=0)
    tol = 0.01 * np.abs(dd) + w0 ** 3 * 1e-6 * v_max / 6.0
    assert np.all(np.abs(y[late, 12:18] - f[late]).max(axis=0) <= tol)
    # dhat within 1 % of d (the residue is the held-measurement ripple, see the DO tests)
    assert np.all(np.abs(y[late, 18:24] - d[late]).max(axis=0) <= 0.01 * np.abs(dd))
    # and both started at zero
    assert np.all(y[0, 12:24] == 0.0)


def test_zeta3_absorbs_a_wrong_inverse_mass():
    """inv_mass enters B_z: with lambda = 1/10 at a true 12 kg, zeta3_z -> T (1/10 - 1/12)."""
    r = fly(1.5, inv_mass=0.1)
    assert r["y"][-1, 15] == pytest.approx(HOVER_T * (0.1 - 1.0 / MASS), rel=1e-3)
    assert r["y"][-1, 21] == pytest.approx(HOVER_T * (0.1 - 1.0 / MASS), rel=1e-3)   # dhat_z


# -- DO ------------------------------------------------------------------------------------------
def linear_cascade_step(tau, w0, L, c=(3.0, 3.0, 1.0), h=1e-4):
    """Unit-step response of d -> dhat for the linear ESO (|e| <= mu) plus DO, continuous
    measurement: dhat/d = L/(s+L) (c2 w0^2 s + c3 w0^3) / (s^3 + c1 w0 s^2 + c2 w0^2 s + c3 w0^3).

    Integrated from the double integrator y'' = d and the observers' linear equations (RK4, h).
    """
    l1, l2, l3 = c[0] * w0, c[1] * w0 ** 2, c[2] * w0 ** 3

    def f(s):
        x1, x2, z1, z2, z3, dh = s
        e = z1 - x1
        z2d = z3 - l2 * e
        return [x2, 1.0, z2 - l1 * e, z2d, -l3 * e, L * (z2d - dh)]

    s, out = [0.0] * 6, [0.0]
    n = math.ceil(tau[-1] / h)
    for _ in range(n):
        k1 = f(s)
        k2 = f([a + 0.5 * h * b for a, b in zip(s, k1)])
        k3 = f([a + 0.5 * h * b for a, b in zip(s, k2)])
        k4 = f([a + h * b for a, b in zip(s, k3)])
        s = [a + h / 6.0 * (b1 + 2.0 * (b2 + b3) + b4)
             for a, b1, b2, b3, b4 in zip(s, k1, k2, k3, k4)]
        out.append(s[5])
    return np.interp(tau, np.arange(n + 1) * h, out)


STEP_AT = 0.1  # s


def step_disturbance(t):
    return (6.0, 0.0, 3.0) if t >= STEP_AT - 1e-12 else (0.0, 0.0, 0.0)


def step_moment(t):
    return (0.05, 0.0, 0.0) if t >= STEP_AT - 1e-12 else (0.0, 0.0, 0.0)


def test_do_step_response_follows_the_linear_prediction():
    """A disturbance step at default gains: dhat follows L/(s+L) driven by the ESO's estimate of
    the acceleration, within 1 % of d, and reaches about 63 % at t = 1/L.

    (With w0/L = 4 the ESO is not much faster than the DO, so the response is not exactly first
    order; the ESO's zero at -c3 w0/c2 speeds it up early and slows the tail.)
    """
    r = fly(STEP_AT + 0.8, force=step_disturbance, moment=step_moment)
    t, d, y = r["t"], r["d"], r["y"]
    on = t >= STEP_AT
    tau = t[on] - STEP_AT
    for ch, L, w0 in ((0, 10.0, 40.0), (3, 5.0, 20.0), (4, 5.0, 20.0)):
        ratio = y[on, 18 + ch] / d[on, ch]
        pred = linear_cascade_step(tau, w0, L)
        assert np.abs(ratio - pred).max() < 0.01, ch
        assert np.interp(1.0 / L, tau, ratio) == pytest.approx(1.0 - math.exp(-1.0), abs=0.02)


def test_do_time_constant_with_converged_eso():
    """With the ESO already converged to a constant disturbance, restart the DO at dhat = 0:
    then v' = F + d and dhat follows d (1 - exp(-L t)) (eq. 22 corrected: dhat' = L (d - dhat))."""
    t_restart = 1.0
    L = Estimator().L

    def restart(k, t, stepper):
        if abs(t - t_restart) < 1e-9:
            x = stepper.x
            for i in range(6):
                x[18 + i] = -L[i] * x[6 + i]       # n = -L zeta2, i.e. dhat = 0

    r = fly(t_restart + 1.0, force=lambda t: FORCE, moment=lambda t: MOMENT, on_step=restart)
    t, d, y = r["t"], r["d"], r["y"]
    after = t >= t_restart - 1e-9
    tau = t[after] - t_restart
    assert np.all(y[after][0, 18:24] == pytest.approx(0.0, abs=1e-15))
    for ch in range(6):
        ratio = y[after, 18 + ch] / d[after, ch]
        first_order = 1.0 - np.exp(-L[ch] * tau)
        assert np.abs(ratio - first_order).max() < 0.01, ch
        assert np.interp(1.0 / L[ch], tau, ratio) == pytest.approx(1.0 - math.exp(-1.0), abs=0.01)
        # the time constant itself, from the slope of log(1 - dhat/d) over 0.3/L .. 2.5/L
        w = (tau >= 0.3 / L[ch]) & (tau <= 2.5 / L[ch])
        slope = np.polyfit(tau[w], np.log(1.0 - ratio[w]), 1)[0]
        assert slope == pytest.approx(-L[ch], rel=0.03), ch


def test_do_disabled_gives_zero_dhat_and_the_same_eso():
    kw = dict(force=lambda t: FORCE, moment=lambda t: MOMENT)
    on = fly(1.0, est=estimator(), **kw)
    off = fly(1.0, est=estimator(do_enabled=False), **kw)
    assert np.all(off["y"][:, 18:24] == 0.0)
    assert np.all(off["x"][:, 18:24] == off["x"][0, 18:24])      # n frozen
    assert np.abs(on["y"][-1, 18:24]).min() > 0.0                 # the DO does something when on
    np.testing.assert_array_equal(on["y"][:, 0:18], off["y"][:, 0:18])   # ESO unaffected


# -- psi wrapping --------------------------------------------------------------------------------
def test_measured_psi_jumping_across_pi_does_not_upset_the_eso():
    """The plant yaws through +pi; fed the measurement wrapped to (-pi, pi] (a jump of -2 pi),
    the ESO gives the same estimates as fed the continuous one, and zeta1_psi stays continuous."""
    plant_p = with_overrides(PlantParams, {"initial_attitude": (0.0, 0.0, math.pi - 0.01)}, "plant")
    def yaw(t):
        return (HOVER_T, 0.0, 0.0, 0.3)   # N = 0.3 N m: r' = b9 N = 0.083 rad/s2

    plain = fly(1.0, cmd=yaw, plant=Plant(plant_p))
    wrapped = fly(1.0, cmd=yaw, plant=Plant(plant_p), wrap_psi=True)
    psi_true = wrapped["state"][:, 4]
    assert psi_true[0] < math.pi < psi_true[-1]                   # it really crosses +pi
    np.testing.assert_allclose(wrapped["y"], plain["y"], rtol=0, atol=1e-9)
    z1 = wrapped["y"][:, 2]
    assert np.abs(np.diff(z1)).max() < 1e-3                        # no jump
    assert np.abs(z1 - psi_true).max() < 1e-4
    assert np.abs(wrapped["y"][:, 8] - wrapped["state"][:, 5]).max() < 1e-3   # r^ = r


def test_measurement_wrap_at_start():
    """Started at a measured psi near +pi, a later measurement near -pi is a small error."""
    e = Estimator()
    u0 = [0.0, 0.0, math.pi - 1e-3] + [0.0] * 3 + [HOVER_T, 0.0, 0.0, 0.0, 1.0 / MASS]
    x = e.initialize(0.0, e.initial_state(), u0)
    u1 = list(u0)
    u1[2] = -math.pi + 1e-3                     # 2e-3 rad further on, wrapped
    d = e.derivatives(0.0, x, u1)
    assert d[2] == pytest.approx(-3 * 40.0 * (-2e-3))          # -eta1 e with e = -2e-3
    assert d[8] == pytest.approx(3 * 40.0 ** 2 * 2e-3)         # -eta2 lf(e) in the linear region


# -- parameters ----------------------------------------------------------------------------------
@pytest.mark.parametrize("name,value", [
    ("w0_attitude", -40.0), ("w0_position", 0.0), ("mu", 0.0), ("mu", -0.01),
    ("chi1", 0.0), ("chi1", 1.0), ("chi2", 1.5), ("chi2", -0.25), ("L_attitude", -10.0),
    ("L_position", 0.0), ("max_step", 0.0), ("eso_c1", -3.0), ("Ixx", -1.0),
])
def test_bad_parameters_raise(name, value):
    with pytest.raises(ParameterError, match=f"BiplaneEstimator.*'{name}'"):
        estimator(**{name: value})


def test_singular_inertia_is_a_parameter_error():
    with pytest.raises(ParameterError, match="BiplaneEstimator.*'Ixz'"):
        estimator(Ixz=3.0)       # Ixx Izz - Ixz^2 = 6.73 - 9 < 0


def test_stability_condition_is_checked():
    """eta1 eta2 mu^(chi1-1) > eta3 mu^(chi2-1), i.e. eso_c1 eso_c2 > eso_c3."""
    with pytest.raises(ParameterError, match="stability condition.*eso_c1.*eso_c2.*eso_c3"):
        estimator(eso_c1=1.0, eso_c2=1.0, eso_c3=1.5)
    with pytest.raises(ParameterError, match="stability condition.*attitude"):
        estimator(eso_c1=2.0, eso_c2=1.0, eso_c3=2.1)
    estimator(eso_c1=2.0, eso_c2=1.0, eso_c3=1.9)              # just inside: accepted


def test_max_step_beyond_rk4_stability_is_rejected():
    """RK4 on the linear ESO (triple pole at -w0) is stable for max_step w0 < 2.785."""
    limit = 2.785 / 40.0
    estimator(max_step=0.98 * limit)
    with pytest.raises(ParameterError, match="'max_step'.*attitude"):
        estimator(max_step=1.02 * limit)
    with pytest.raises(ParameterError, match="'max_step'.*position"):
        estimator(max_step=1.02 * 2.785 / 60.0, w0_attitude=10.0, w0_position=60.0)
    with pytest.raises(ParameterError, match="'max_step'.*L_position"):
        estimator(max_step=0.1, w0_attitude=1.0, w0_position=1.0, L_position=30.0)


# -- the small linear algebra of the RK4 check, against numpy -------------------------------------
def rk4_matrix(a: np.ndarray, h: float) -> np.ndarray:
    """I + Z + Z^2/2 + Z^3/6 + Z^4/24 with Z = h A: one RK4 step of x' = A x."""
    z, r, term = h * a, np.eye(len(a)), np.eye(len(a))
    for k in range(1, 5):
        term = term @ z / k
        r = r + term
    return r


def match_roots(got, expected):
    """Largest distance from a root in ``got`` to the nearest unused one in ``expected``."""
    rest, worst = list(expected), 0.0
    for g in got:
        j = min(range(len(rest)), key=lambda i: abs(rest[i] - g))
        worst = max(worst, abs(rest.pop(j) - g))
    return worst


def test_cubic_roots_against_numpy():
    """Random real cubics (real and complex-pair roots) and ones with repeated roots."""
    rng = np.random.default_rng(11)
    cases = [tuple(c) for c in rng.normal(0.0, 10.0, (500, 3))]
    # (s + 2)^2 (s - 1), (s + 3)^3, s^3, (s^2 + 4)(s + 1), the default ESO (s + 40)^3
    cases += [(3.0, 0.0, -4.0), (9.0, 27.0, 27.0), (0.0, 0.0, 0.0), (1.0, 4.0, 4.0),
              (120.0, 4800.0, 64000.0)]
    for a, b, c in cases:
        got = _cubic_roots(a, b, c)
        assert len(got) == 3
        ref = np.roots([1.0, a, b, c])
        scale = max(1.0, float(np.max(np.abs(ref))))
        # a double root is only determined to ~sqrt(eps), a triple one to ~eps^(1/3)
        assert match_roots(got, list(ref)) < 1e-5 * scale, (a, b, c, got, ref)
        for s in got:                                   # and they are roots
            assert abs(((s + a) * s + b) * s + c) < 1e-9 * scale ** 3
    # well-separated roots: to rounding
    assert match_roots(_cubic_roots(-6.0, 11.0, -6.0), [1.0, 2.0, 3.0]) < 1e-13
    assert match_roots(_cubic_roots(1.0, 1.0, 1.0), [-1.0, 1j, -1j]) < 1e-14
    assert _cubic_roots(9.0, 27.0, 27.0) == [-3.0, -3.0, -3.0]


@pytest.mark.parametrize("w0,h", [(40.0, 1e-3), (20.0, 0.05), (300.0, 9e-3), (40.0, 0.07)])
def test_rk4_radius_against_numpy(w0, h):
    """The radius of the RK4 step matrix from the eigenvalues of A (max |p(h lambda)|) equals
    the largest modulus of numpy's eigenvalues of the matrix itself, to rounding, for the ESO at
    non-default gains (distinct eigenvalues). At the default gains, (s + w0)^3, the matrix is
    defective: its computed eigenvalues carry an error of order (eps max|R_ij|)^(1/3), up to
    6e-4 here (entries up to 1e6; measured deviation up to 6e-5), so numpy is only a rough check
    and the exact value is the closed form |p(-h w0)|."""
    for c1, c2, c3 in ((3.0, 3.0, 1.0), (2.0, 1.5, 0.5), (4.0, 2.0, 7.0)):
        eta1, k2, k3 = c1 * w0, c2 * w0 ** 2, c3 * w0 ** 3
        a = np.array([[-eta1, 1.0, 0.0], [-k2, 0.0, 1.0], [-k3, 0.0, 0.0]])
        rho = _rk4_radius(_cubic_roots(eta1, k2, k3), h)
        ref = float(np.max(np.abs(np.linalg.eigvals(rk4_matrix(a, h)))))
        if (c1, c2, c3) == (3.0, 3.0, 1.0):
            z = -h * w0
            assert rho == pytest.approx(abs(1 + z + z ** 2 / 2 + z ** 3 / 6 + z ** 4 / 24),
                                        rel=1e-12)
            assert rho == pytest.approx(ref, rel=1e-3)
        else:
            assert rho == pytest.approx(ref, rel=1e-10)
    for L in (5.0, 10.0, 30.0):
        ref = abs(rk4_matrix(np.array([[-L]]), h)[0, 0])
        assert _rk4_radius([-L], h) == pytest.approx(ref, rel=1e-14)


# -- x' against the equations ---------------------------------------------------------------------
def reference_estimator_derivatives(e: Estimator, x, u):
    """Eqs. (2), (19)-(21) as model.md writes them, one loop over the six channels."""
    b, lam = e.b, u[10]
    T, Lm, M, Nm = u[6], u[7], u[8], u[9]
    sf, cf = math.sin(x[0]), math.cos(x[0])
    st, ct = math.sin(x[1]), math.cos(x[1])
    ss, cs = math.sin(x[2]), math.cos(x[2])
    a = lam * T
    cst = cf * st
    B = (b.b3 * Lm + b.b4 * Nm, b.b7 * M, b.b4 * Lm + b.b9 * Nm,
         e.p.g - a * cf * ct, -a * (sf * ss + cst * cs), -a * (cst * ss - sf * cs))
    mu, chi1, chi2 = e.p.mu, e.p.chi1, e.p.chi2
    d1, d2, d3 = [0.0] * 6, [0.0] * 6, [0.0] * 6
    for i in range(6):
        eta1, eta2, eta3, k2, k3 = e.gains[i]
        err = x[i] - u[i]
        if i == 2 and (err > math.pi or err <= -math.pi):
            err = wrap_angle(err)
        if -mu <= err <= mu:
            f2, f3 = k2 * err, k3 * err
        elif err > 0.0:
            f2, f3 = eta2 * err ** chi1, eta3 * err ** chi2
        else:
            f2, f3 = -eta2 * (-err) ** chi1, -eta3 * (-err) ** chi2
        d1[i] = x[6 + i] - eta1 * err
        d2[i] = x[12 + i] - f2 + B[i]
        d3[i] = -f3
    pr, qr, rr = x[6], x[7], x[8]
    F = (B[0] + (b.b1 * rr + b.b2 * pr) * qr, B[1] + b.b5 * pr * rr - b.b6 * (pr * pr - rr * rr),
         B[2] + (b.b8 * pr - b.b2 * rr) * qr, B[3], B[4], B[5])
    L = e.L
    return d1 + d2 + d3 + [-L[i] * (x[18 + i] + L[i] * x[6 + i] + F[i]) for i in range(6)]


@pytest.mark.parametrize("errors", [
    (0.001, -0.002, 0.003, -0.004, 0.005, -0.006),     # all linear: the shortcut
    (0.001, -0.002, 0.003, -0.004, 0.005, 0.2),        # one channel outside
    (0.3, -0.5, 0.02, -1.0, 2.0, -0.011),              # most outside, both signs
    (0.0, 0.0, 2 * math.pi + 0.004, 0.0, 0.0, 0.0),    # psi across the wrap, linear
    (0.0, 0.0, -2 * math.pi - 0.5, 0.0, 0.0, 0.0),     # psi across the wrap, outside
])
def test_derivatives_are_eqs_2_and_19_to_21(errors):
    """x' against the equations written out here (one loop over the channels), inside and
    outside the linear region of lf and across the psi wrap, with the DO on."""
    e = Estimator()
    meas = [0.1, -0.05, 3.0, -4.0, 1.0, 2.0]
    u = meas + [121.0, 0.3, -0.2, 0.1, 1.0 / 12.5]
    x = ([m + d for m, d in zip(meas, errors)] + [0.2, -0.1, 0.05, 0.3, -0.4, 0.6]
         + [1.0, -2.0, 0.5, -0.3, 0.2, 0.1] + [-0.5, 0.4, -0.3, 0.2, -0.1, 0.05])
    assert e.derivatives(0.0, x, u) == pytest.approx(reference_estimator_derivatives(e, x, u),
                                                     rel=1e-15, abs=1e-12)
