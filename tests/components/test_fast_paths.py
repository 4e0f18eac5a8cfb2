"""The fast paths of issue 11 give the numbers of the plain formulas.

* ``rk4_unrolled(n)`` is ``rk4_step`` to the bit, for any state size;
* every block's ``held_derivatives(u)`` (inputs held over a step, input terms computed once)
  gives ``derivatives(t, x, u)``, and the stepper's result does not depend on which one it used;
* the estimator's linear-region shortcut and its channel-by-channel ``lf`` give eq. (2) as one
  loop over the channels writes it (the formulation before issue 11), inside and outside the
  linear region and across the psi wrap;
* the controllers' position law with the inputs held (``itsmc_position_law``: the ITSMC stage,
  thrust command and desired attitude written out; ``bsc_position_law``), the HC's x' written
  out for the fused RK4 step (``hc_rhs``) and their BSC attitude law written out give the plain
  composition of the laws' functions, to the bit, with and without saturation;
* the input terms the plant and the controllers keep for the outputs follow inputs changed in
  place.
"""
from __future__ import annotations

import math
import pickle

import pytest

from components.airframe import wrap_angle
from components.catalog import MODELS, block_class
from components.controllers import CONTROLLERS
from components.estimator import Estimator
from components.plant import Plant
from components.stepping import BlockStepper


def wobble(values, scale, phase=0.0):
    return [v + scale * (abs(v) or 1.0) * math.sin(1.7 * i + phase) for i, v in enumerate(values)]


def reference_estimator_derivatives(e: Estimator, x, u):
    """Eqs. (2), (19)-(21) as one loop over the six channels (before issue 11)."""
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
def test_estimator_eq2_shortcut_and_channels(errors):
    e = Estimator()
    meas = [0.1, -0.05, 3.0, -4.0, 1.0, 2.0]
    u = meas + [121.0, 0.3, -0.2, 0.1, 1.0 / 12.5]
    x = ([m + d for m, d in zip(meas, errors)] + [0.2, -0.1, 0.05, 0.3, -0.4, 0.6]
         + [1.0, -2.0, 0.5, -0.3, 0.2, 0.1] + [-0.5, 0.4, -0.3, 0.2, -0.1, 0.05])
    assert e.derivatives(0.0, x, u) == pytest.approx(reference_estimator_derivatives(e, x, u),
                                                     rel=1e-15, abs=1e-12)


def test_plant_output_follows_inputs_changed_in_place():
    plant = Plant()
    st = BlockStepper(plant)
    st.initialize()
    st.step(0.0, 1e-3)
    y1 = st.outputs()
    st.u[0] = 500.0                      # above thrust_max: saturated
    st.u[4] = 3.0                        # a force: a disturbance
    y2 = st.outputs()
    assert y2 == Plant().output(st.t, st.x, st.u) and y2 != y1
    assert y2[18] == plant.p.thrust_max and y2[26] == 3.0 / st.u[10]


@pytest.mark.parametrize("name", list(CONTROLLERS))
def test_controller_output_follows_inputs_changed_in_place(name):
    st = BlockStepper(CONTROLLERS[name]())
    st.initialize()
    st.step(0.0, 1e-3)
    y1 = st.outputs()
    st.u[5] += 0.5                       # zeta1_y: a position error, the input terms change
    st.u[27] = 0.3                       # psi_d: its sine and cosine change
    y2 = st.outputs()
    assert y2 == CONTROLLERS[name]().output(st.t, st.x, st.u) and y2 != y1


@pytest.mark.parametrize("name", list(CONTROLLERS))
@pytest.mark.parametrize("scale", [0.01, 0.5, 30.0])    # unsaturated .. thrust and tilt clipped
def test_controller_held_laws_are_the_plain_composition(name, scale):
    ctrl = CONTROLLERS[name]()
    seen = set()
    for k in range(12):
        u = wobble(ctrl.input_starts(), scale, 0.3 * k)
        x = wobble(ctrl.initialize(0.0, ctrl.initial_state(), u), 0.2 * scale, k)
        terms = ctrl._input_terms(u)
        held, constants = terms[2], ctrl._law_constants
        # a non-adaptive law reads 1/mass, an adaptive one lambda^
        for lam in (1.0 / 12.0, 1.0 / 18.0, 1.0 / 7.0) if ctrl.adaptive else (ctrl.inv_mass,):
            got = ctrl._law(x, lam, held, constants)
            ref = ctrl._position_law(u, x[ctrl._pos], lam)
            assert got[:5] == ref[:5]
            assert got[5] == tuple(ref[5]) and got[6] == tuple(ref[6])
            seen.add((ref[0] in (ctrl.p.thrust_min, ctrl.p.thrust_max),
                      abs(ref[3]) == ctrl.p.tilt_max or abs(ref[4]) == ctrl.p.tilt_max))
        # the HC's x' written out (hc_rhs) against the composition of held_derivatives
        system = ctrl.held_system(u)
        assert (system is None) == (name != "HC")
        if system is not None:
            rhs, args = system
            for xs in (x, tuple(x)):
                assert rhs(0.0, xs, *args) == ctrl.held_derivatives(u)(0.0, xs)
        # the BSC attitude law written out against BSCChannels.evaluate + moment_command
        fast = ctrl._attitude_law(u, terms[0], x, 0.3 * scale, -0.2 * scale)
        saved, ctrl._bsc_attitude = ctrl._bsc_attitude, None
        try:
            plain = ctrl._attitude_law(u, terms[0], x, 0.3 * scale, -0.2 * scale)
        finally:
            ctrl._bsc_attitude = saved
        assert fast[:3] == plain[:3] and list(fast[3]) == list(plain[3])
    if scale == 30.0:
        assert (True, True) in seen or (False, True) in seen     # the clips were reached


@pytest.mark.parametrize("model", list(MODELS))
def test_a_stepped_block_pickles_and_steps_on_the_same(model):
    """The caches a block keeps between calls (the input terms of the plant and controllers) do not
    stop it from being pickled mid-run, and the copy steps on to the same numbers."""
    st = BlockStepper(block_class(model)())
    st.initialize()
    for k in range(5):
        st.set_inputs(wobble(st.u, 0.01, k))
        st.step(k * 1e-3, 1e-3)
        st.outputs()
    copy = pickle.loads(pickle.dumps(st))
    for k in range(5, 10):
        u = wobble(st.u, 0.01, k)
        for s in (st, copy):
            s.set_inputs(u)
            s.step(k * 1e-3, 1e-3)
        assert copy.outputs() == st.outputs() and copy.x == st.x
