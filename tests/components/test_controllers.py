"""The five controllers (components.controllers): the laws against their closed forms, saturation
and anti-windup, the adaptive law's projection and parameter checks.

Their closed loops around the component plant are in ``test_controller_flights.py``.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from components.airframe import b_constants, thrust_direction, wrap_angle
from components.catalog import of_role
from components.controllers.common import desired_roll_pitch, sat, sig
from components.parameters import ParameterError, describe, with_overrides
from components.plant import Plant, PlantParams
from components.stepping import BlockStepper

G = 9.8
#: The five controllers by their short name (the registry's label).
CONTROLLERS = {m.label: m.block_class() for m in of_role("controller")}
ALL = list(CONTROLLERS)
ADAPTIVE = ["ABSC", "AHC"]
ITSMC_POSITION = ["ITSMC", "HC", "AHC"]
BSC_POSITION = ["BSC", "ABSC"]


# -- helpers ---------------------------------------------------------------------------------------
def make(name: str, **overrides):
    cls = CONTROLLERS[name]
    return cls(with_overrides(cls.Params, overrides, cls.model_name))


def inputs(zeta1=(0.0,) * 6, zeta2=(0.0,) * 6, dhat=(0.0,) * 6, pos=(0.0, 0.0, 0.0),
           vel=(0.0, 0.0, 0.0), acc=(0.0, 0.0, 0.0), yaw=(0.0, 0.0, 0.0)) -> list[float]:
    """The flat controller input: zeta1, zeta2, dhat (phi, theta, psi, z, x, y), reference."""
    u = [float(v) for v in (*zeta1, *zeta2, *dhat, *pos, *vel, *acc, *yaw)]
    assert len(u) == 30
    return u


def at(ctrl, u, x=None, **states):
    """(cmd, att_des, lambda_hat, derivatives, x) at ``u``; ``x`` from initialize unless given,
    named states overridden."""
    if x is None:
        x = ctrl.initialize(0.0, ctrl.initial_state(), u)
    x = list(x)
    for name, value in states.items():
        x[ctrl.state_names.index(name)] = value
    y = ctrl.output(0.0, x, u)
    return y[0:4], y[4:7], y[7], ctrl.derivatives(0.0, x, u), x


def assumed_mass(ctrl) -> float:
    return 1.0 / ctrl.p.lambda0 if ctrl.adaptive else ctrl.p.mass



# -- contract --------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", ALL)
def test_contract(name):
    ctrl = make(name)
    assert ctrl.model_name == "Biplane" + name
    assert ctrl.n_u == 30 and ctrl.n_y == 8
    assert [s.name for s in ctrl.inputs] == ["zeta1", "zeta2", "dhat", "pos", "vel", "acc", "yaw"]
    assert [s.name for s in ctrl.outputs] == ["cmd", "att_des", "lambda_hat"]
    x0 = ctrl.initial_state()
    assert len(x0) == len(ctrl.state_names) == len(set(ctrl.state_names))
    u = inputs(pos=(1.0, 2.0, -3.0), zeta1=(0.1, -0.1, 0.2, -2.0, 0.5, 1.0))
    assert len(ctrl.derivatives(0.0, x0, u)) == len(x0)
    assert len(ctrl.output(0.0, x0, u)) == 8
    assert ctrl.direct_feedthrough and ctrl.feedthrough_signals() == {"cmd", "att_des"}
    for info in describe(ctrl.Params):
        assert info.unit and info.doc, info.name
    assert "(25)" in ctrl.equations and "sig^a" in ctrl.equations
    assert ("lambda_hat" in ctrl.state_names) == (name in ADAPTIVE)
    assert ("I_z" in ctrl.state_names) == (name in ITSMC_POSITION)
    assert ("I_phi" in ctrl.state_names) == (name == "ITSMC")


def test_only_the_used_gains_are_parameters():
    fields = {n: {i.name for i in describe(c.Params)} for n, c in CONTROLLERS.items()}
    assert {"k1", "k6", "k7", "k12", "mass"} <= fields["BSC"]
    assert not {"k7", "k12"} & fields["HC"] and {"k1", "k6", "pos_a", "pos_Phi"} <= fields["HC"]
    assert not {"k1", "k7"} & fields["ITSMC"] and {"att_tau", "pos_tau"} <= fields["ITSMC"]
    assert {"delta", "lambda0", "lambda_min", "lambda_max"} <= fields["ABSC"] & fields["AHC"]
    assert "mass" not in fields["ABSC"] | fields["AHC"]


# -- elementary functions --------------------------------------------------------------------------
def test_sig_and_sat():
    assert sig(-8.0, 1.0 / 3.0) == pytest.approx(-2.0)
    assert sig(0.25, 0.5) == pytest.approx(0.5)
    assert sig(0.0, 0.8) == 0.0
    assert sig(-0.3, 1.0) == pytest.approx(-0.3)
    for e in (0.01, 0.7, 3.0):
        assert sig(-e, 2.0 / 3.0) == -sig(e, 2.0 / 3.0)
    assert [sat(s) for s in (-5.0, -1.0, -0.2, 0.0, 0.4, 1.0, 7.0)] == \
        [-1.0, -1.0, -0.2, 0.0, 0.4, 1.0, 1.0]


def test_desired_attitude_reproduces_ux_uy():
    rng = np.random.default_rng(3)
    s_max = math.sin(math.radians(30.0))
    for _ in range(200):
        ux, uy = rng.uniform(-0.33, 0.33, 2)
        psi = rng.uniform(-math.pi, math.pi)
        phi, theta, clipped = desired_roll_pitch(ux, uy, math.sin(psi), math.cos(psi), s_max)
        assert not clipped
        vx, vy, _, _ = thrust_direction(phi, theta, psi)
        assert (vx, vy) == (pytest.approx(ux, abs=1e-12), pytest.approx(uy, abs=1e-12))


def test_desired_attitude_clips_the_tilt():
    s_max = math.sin(math.radians(30.0))
    phi, theta, clipped = desired_roll_pitch(0.9, 0.0, 0.0, 1.0, s_max)
    assert clipped and phi == 0.0 and theta == pytest.approx(math.radians(30.0))
    phi, theta, clipped = desired_roll_pitch(0.0, 0.9, 0.0, 1.0, s_max)  # Uy > 0: roll < 0
    assert clipped and phi == pytest.approx(-math.radians(30.0)) and theta == 0.0


# -- the laws at and near hover --------------------------------------------------------------------
@pytest.mark.parametrize("name", ALL)
@pytest.mark.parametrize("psi", [0.0, 0.7, -3.0])
def test_hover_equilibrium(name, psi):
    """Zero error at a hover point: T = m g, zero moments, att_des = (0, 0, psi_d), x' = 0."""
    ctrl = make(name)
    u = inputs(zeta1=(0.0, 0.0, psi, -10.0, 3.0, -2.0), pos=(3.0, -2.0, -10.0), yaw=(psi, 0, 0))
    cmd, att, lam, dx, _ = at(ctrl, u)
    m = assumed_mass(ctrl)
    assert cmd == pytest.approx([m * G, 0.0, 0.0, 0.0], abs=1e-12)
    assert att == pytest.approx([0.0, 0.0, psi], abs=1e-12)
    assert lam == pytest.approx(1.0 / m)
    assert dx == pytest.approx([0.0] * len(dx), abs=1e-12)


@pytest.mark.parametrize("name", ALL)
def test_constant_disturbance_estimate_is_cancelled(name):
    """At zero error the commands cancel d^: T = m (g + d_z) and the moments cancel d_phi,
    d_theta, d_psi; with d_x, d_y as well, the desired tilt makes -(T/m) Ux + d_x = 0 and
    -(T/m) Uy + d_y = 0 (the estimated attitude is still level, so the moments then start
    turning the vehicle toward it)."""
    ctrl = make(name)
    b, m = b_constants(1.86, 2.03, 3.617), assumed_mass(ctrl)
    d = (0.4, -0.3, 0.2, -0.5, 0.0, 0.0)
    psi = 0.5
    level = dict(zeta1=(0.0, 0.0, psi, -5.0, 0.0, 0.0), pos=(0.0, 0.0, -5.0), yaw=(psi, 0, 0))
    cmd, att, _, dx, _ = at(ctrl, inputs(dhat=d, **level))
    assert cmd[1:] == pytest.approx([-d[0] / b.b3, -d[1] / b.b7, -d[2] / b.b9], rel=1e-12)
    assert cmd[0] == pytest.approx(m * (G + d[3]), rel=1e-12)   # level estimate: c c = 1
    assert att == pytest.approx([0.0, 0.0, psi], abs=1e-15)
    assert dx == pytest.approx([0.0] * len(dx), abs=1e-12)
    d = (0.0, 0.0, 0.0, -0.5, 0.6, -0.8)
    cmd, att, _, dx, _ = at(ctrl, inputs(dhat=d, **level))
    ux, uy, _, _ = thrust_direction(att[0], att[1], att[2])
    assert abs(att[0]) > 0.01 and abs(att[1]) > 0.01
    assert -cmd[0] / m * ux + d[4] == pytest.approx(0.0, abs=1e-12)
    assert -cmd[0] / m * uy + d[5] == pytest.approx(0.0, abs=1e-12)
    assert dx[:4] == pytest.approx([0.0] * 4, abs=1e-12)   # filter starts at rest on target


@pytest.mark.parametrize("name", BSC_POSITION)
def test_bsc_position_law_closed_form(name):
    """(28)-(29): T = m (e7 + k8 e8 - z_d'' + k7 e7' + g) / (c c), Ux = (m/T)(e9 + k10 e10 - x_d''
    + k9 e9'), with e8 = e7' + k7 e7, e10 = e9' + k9 e9; at psi_d = 0, theta_d = asin(Ux)."""
    ctrl = make(name, k7=2.5, k8=1.5, k9=1.2, k10=0.8)
    e7, e7d, e9, e9d, zdd, xdd = 0.3, -0.2, 0.1, 0.05, 0.4, -0.3
    u = inputs(zeta1=(0.0, 0.0, 0.0, -10.0 + e7, 5.0 + e9, 0.0), zeta2=(0, 0, 0, 1.0 + e7d, e9d, 0),
               pos=(5.0, 0.0, -10.0), vel=(0.0, 0.0, 1.0), acc=(xdd, 0.0, zdd))
    cmd, att, _, _, _ = at(ctrl, u)
    m = assumed_mass(ctrl)
    thrust = m * (e7 + 1.5 * (e7d + 2.5 * e7) - zdd + 2.5 * e7d + G)
    ux = m / thrust * (e9 + 0.8 * (e9d + 1.2 * e9) - xdd + 1.2 * e9d)
    assert cmd[0] == pytest.approx(thrust, rel=1e-12)
    assert att[0] == pytest.approx(0.0, abs=1e-15)
    assert att[1] == pytest.approx(math.asin(ux), rel=1e-12)


@pytest.mark.parametrize("name", ITSMC_POSITION)
def test_itsmc_position_law_closed_form(name):
    """(35): T = m (g + d^_z - z_d'' + V_z) / (c(phi) c(theta)), V = w sig^a1(e') + tau sig^a2(e)
    + nabla S + eps sat(S/Phi), S = e' + I, a1 = b/a, a2 = b/(2a - b); I' = w sig^a1(e') +
    tau sig^a2(e). Estimated attitude tilted: c(phi^) c(theta^) enters T."""
    ctrl = make(name, pos_a=7.0, pos_b=3.0, pos_w=2.0, pos_tau=1.5, pos_nabla=1.2, pos_eps=0.3,
                pos_Phi=0.5)
    a1, a2 = 3.0 / 7.0, 3.0 / 11.0
    ez, ezd, i_z, dz, phi, theta = -0.2, 0.15, 0.1, 0.3, 0.05, -0.04
    u = inputs(zeta1=(phi, theta, 0.0, -3.0 + ez, 0.0, 0.0), zeta2=(0, 0, 0, ezd, 0, 0),
               dhat=(0, 0, 0, dz, 0, 0), pos=(0.0, 0.0, -3.0))
    cmd, _, _, dx, _ = at(ctrl, u, I_z=i_z)
    sig_sum = 2.0 * math.copysign(abs(ezd) ** a1, ezd) + 1.5 * math.copysign(abs(ez) ** a2, ez)
    s = ezd + i_z
    v = sig_sum + 1.2 * s + 0.3 * max(-1.0, min(1.0, s / 0.5))
    m = assumed_mass(ctrl)
    assert cmd[0] == pytest.approx(m * (G + dz + v) / (math.cos(phi) * math.cos(theta)), rel=1e-12)
    assert dx[ctrl.state_names.index("I_z")] == pytest.approx(sig_sum, rel=1e-12)


def _plant_rates(cmd, zeta1, zeta2, Ixz):
    """p', q', r' of the plant at the estimated state under ``cmd`` (no disturbance)."""
    plant = Plant(PlantParams(Ixz=Ixz))
    x = [v for pair in zip(zeta1, zeta2) for v in pair]
    u = list(cmd) + [0.0] * 6 + [12.0]
    f = plant.derivatives(0.0, x, u)
    return f[1], f[3], f[5]


@pytest.mark.parametrize("name", ["BSC", "ITSMC"])
@pytest.mark.parametrize("Ixz", [0.0, 0.4])
def test_attitude_law_gives_the_designed_error_dynamics(name, Ixz):
    """Applied to the plant at the estimated state, L, M, N give e'' = -v in each attitude
    channel (BSC: v = e + k_even (e' + k_odd e) + k_odd e'; ITSMC: v = V), also with Ixz != 0
    (L and N solved jointly). phi_d'', theta_d'' are the command filter's accelerations."""
    ctrl = make(name, Ixz=Ixz)
    zeta1 = (0.006, -0.004, 0.3, -5.0, 0.0, 0.0)
    zeta2 = (0.01, 0.02, 0.09, 0.0, 0.0, 0.0)
    yaw = (0.29, 0.1, -0.05)
    u = inputs(zeta1=zeta1, zeta2=zeta2, pos=(0.0, 0.0, -5.0), yaw=yaw)
    x0 = ctrl.initialize(0.0, ctrl.initial_state(), u)
    for i, offset in enumerate((0.002, 0.003, -0.001, -0.004)):   # filter off its target
        x0[i] += offset
    if name == "ITSMC":
        x0[ctrl.state_names.index("I_phi")] = 0.005
        x0[ctrl.state_names.index("I_psi")] = -0.003
    cmd, att, _, dx, x = at(ctrl, u, x=x0)
    assert 0.5 < max(abs(v) for v in cmd[1:]) < 9.0       # no torque saturation here
    e = (zeta1[0] - x[0], zeta1[1] - x[2], wrap_angle(zeta1[2] - yaw[0]))
    ed = (zeta2[0] - x[1], zeta2[1] - x[3], zeta2[2] - yaw[1])
    ref_dd = (dx[1], dx[3], yaw[2])
    if name == "BSC":
        ka, kb = (8.0, 8.0, 4.0), (8.0, 8.0, 4.0)
        v = [e[i] + kb[i] * (ed[i] + ka[i] * e[i]) + ka[i] * ed[i] for i in range(3)]
    else:
        integ = (x[ctrl.state_names.index("I_phi")], 0.0, x[ctrl.state_names.index("I_psi")])
        a1, a2 = 0.8, 4.0 / 6.0
        v = []
        for i in range(3):
            s = ed[i] + integ[i]
            v.append(12.0 * sig(ed[i], a1) + 36.0 * sig(e[i], a2) + 4.0 * s
                     + 0.05 * max(-1.0, min(1.0, s / 0.05)))
    rates = _plant_rates(cmd, zeta1, zeta2, Ixz)
    for i in range(3):
        assert rates[i] - ref_dd[i] == pytest.approx(-v[i], rel=1e-9, abs=1e-12)


@pytest.mark.parametrize("name", ALL)
def test_psi_error_is_wrapped(name):
    """psi^ = pi - 0.05 against psi_d = -pi + 0.05 is an error of -0.1 rad, not 2 pi - 0.1."""
    ctrl = make(name)
    near = at(ctrl, inputs(zeta1=(0, 0, -0.05, 0, 0, 0), yaw=(0.05, 0, 0)))[0]
    across = at(ctrl, inputs(zeta1=(0, 0, math.pi - 0.05, 0, 0, 0), yaw=(-math.pi + 0.05, 0, 0)))[0]
    assert near[3] > 0.0
    assert across[3] == pytest.approx(near[3], rel=1e-9)


# -- saturation and anti-windup --------------------------------------------------------------------
@pytest.mark.parametrize("name", ITSMC_POSITION)
def test_thrust_saturation_freezes_the_z_integral(name):
    ctrl = make(name)
    i_z = ctrl.state_names.index("I_z")
    small = at(ctrl, inputs(zeta1=(0, 0, 0, 0.2, 0, 0), zeta2=(0, 0, 0, 0.1, 0, 0)))
    assert ctrl.p.thrust_min < small[0][0] < ctrl.p.thrust_max and small[3][i_z] > 0.0
    big = at(ctrl, inputs(zeta1=(0, 0, 0, 60.0, 0, 0), zeta2=(0, 0, 0, 5.0, 0, 0)))
    assert big[0][0] == ctrl.p.thrust_max and big[3][i_z] == 0.0
    low = at(ctrl, inputs(zeta1=(0, 0, 0, -60.0, 0, 0), zeta2=(0, 0, 0, -5.0, 0, 0)))
    assert low[0][0] == ctrl.p.thrust_min and low[3][i_z] == 0.0


@pytest.mark.parametrize("name", ITSMC_POSITION)
def test_tilt_clip_freezes_the_horizontal_integrals(name):
    ctrl = make(name)
    i_z, i_x, i_y = (ctrl.state_names.index(s) for s in ("I_z", "I_x", "I_y"))
    small = at(ctrl, inputs(zeta1=(0, 0, 0, 0.1, 0.5, -0.5), zeta2=(0, 0, 0, 0.1, 0.1, 0.1)))
    assert abs(small[1][1]) < ctrl.p.tilt_max and small[3][i_x] != 0.0 and small[3][i_y] != 0.0
    big = at(ctrl, inputs(zeta1=(0, 0, 0, 0.1, 40.0, -0.5), zeta2=(0, 0, 0, 0.1, 3.0, 0.1)))
    assert big[1][1] == pytest.approx(ctrl.p.tilt_max)   # pitch up: thrust toward -x, limited
    assert big[3][i_x] == 0.0 and big[3][i_y] == 0.0 and big[3][i_z] != 0.0


def test_torque_saturation_freezes_the_attitude_integrals():
    ctrl = make("ITSMC")
    idx = [ctrl.state_names.index(s) for s in ("I_phi", "I_theta", "I_psi")]
    cmd, _, _, dx, _ = at(ctrl, inputs(zeta1=(1.0, 0.01, -0.01, 0, 0, 0),
                                       zeta2=(0.5, 0.01, 0.01, 0, 0, 0)))
    assert cmd[1] == -ctrl.p.torque_max[0] and abs(cmd[2]) < 9.0 and abs(cmd[3]) < 9.0
    assert dx[idx[0]] == 0.0 and dx[idx[1]] != 0.0 and dx[idx[2]] != 0.0


@pytest.mark.parametrize("name", ALL)
def test_commands_are_clipped_to_the_limits(name):
    ctrl = make(name, thrust_max=150.0, torque_max=(2.0, 3.0, 1.0))
    cmd = at(ctrl, inputs(zeta1=(0.8, -0.9, 1.0, 30.0, 0, 0), zeta2=(2.0, -2.0, 2.0, 3.0, 0, 0)))[0]
    assert cmd == [150.0, -2.0, 3.0, -1.0]


# -- adaptive law and projection -------------------------------------------------------------------
@pytest.mark.parametrize("name", ADAPTIVE)
def test_adaptive_law_direction_and_projection(name):
    """Sinking (e_z, e_z' > 0: the thrust is too low, the assumed mass too small) makes
    lambda^' < 0 (46, 53); at a bound the derivative never pushes outward; post_step clips."""
    ctrl = make(name)
    p = ctrl.p
    k = ctrl.state_names.index("lambda_hat")
    sinking = inputs(zeta1=(0, 0, 0, 0.05, 0, 0), zeta2=(0, 0, 0, 0.2, 0, 0))
    rising = inputs(zeta1=(0, 0, 0, -0.05, 0, 0), zeta2=(0, 0, 0, -0.2, 0, 0))
    assert at(ctrl, sinking)[3][k] < 0.0 and at(ctrl, rising)[3][k] > 0.0
    assert at(ctrl, rising, lambda_hat=p.lambda_max)[3][k] == 0.0
    assert at(ctrl, sinking, lambda_hat=p.lambda_max)[3][k] < 0.0
    assert at(ctrl, sinking, lambda_hat=p.lambda_min)[3][k] == 0.0
    assert at(ctrl, rising, lambda_hat=p.lambda_min)[3][k] > 0.0
    # the thrust uses 1/lambda^ as the mass, and lambda_hat is an output
    cmd, _, lam, _, _ = at(ctrl, inputs(), lambda_hat=1.0 / 15.0)
    assert lam == pytest.approx(1.0 / 15.0) and cmd[0] == pytest.approx(15.0 * G, rel=1e-12)
    x = ctrl.initial_state()
    for value, expected in ((0.5, p.lambda_max), (0.001, p.lambda_min), (0.07, 0.07)):
        x[k] = value
        y = ctrl.post_step(list(x))
        assert y[k] == expected and y[:k] == x[:k]


def test_non_adaptive_post_step_is_identity():
    ctrl = make("HC")
    x = [0.1 * i for i in range(len(ctrl.state_names))]
    assert ctrl.post_step(list(x)) == x


# -- evaluation cache ------------------------------------------------------------------------------
@pytest.mark.parametrize("name", ALL)
def test_cached_evaluation_follows_in_place_changes(name):
    """The stepper overwrites its input list in place: the cache must notice."""
    ctrl = make(name)
    u = inputs(zeta1=(0, 0, 0, 0.1, 0.2, 0.3))
    x = ctrl.initialize(0.0, ctrl.initial_state(), u)
    y1 = ctrl.output(0.0, x, u)
    u[3] = -0.4
    x[0] = 0.01
    y2, d2 = ctrl.output(0.0, x, u), ctrl.derivatives(0.0, x, u)
    fresh = make(name)
    assert y2 == fresh.output(0.0, x, u) and d2 == fresh.derivatives(0.0, x, u)
    assert y2 != y1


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


# -- the laws against model.md, written out here -------------------------------------------------
def clamp(v, lo, hi):
    return lo if v < lo else hi if v > hi else v


def reference_position(ctrl, s, u, lam):
    """(T, Ux, Uy, sigma, I', tilt clipped) of the position law (eqs. 28-30, 35, 39, 40)."""
    p = ctrl.p
    zeta1, zeta2, dhat, pos, vel, acc = u[0:6], u[6:12], u[12:18], u[18:21], u[21:24], u[24:27]
    e = [zeta1[3] - pos[2], zeta1[4] - pos[0], zeta1[5] - pos[1]]      # channels z, x, y
    ed = [zeta2[3] - vel[2], zeta2[4] - vel[0], zeta2[5] - vel[1]]
    if "I_z" in s:                                                     # ITSMC
        a1, a2 = p.pos_b / p.pos_a, p.pos_b / (2.0 * p.pos_a - p.pos_b)
        di = [p.pos_w * sig(ed[i], a1) + p.pos_tau * sig(e[i], a2) for i in range(3)]
        sigma = [ed[0] + s["I_z"], ed[1] + s["I_x"], ed[2] + s["I_y"]]
        v = [di[i] + p.pos_nabla * sigma[i] + p.pos_eps * sat(sigma[i] / p.pos_Phi)
             for i in range(3)]
    else:                                                              # BSC
        ka, kb = (p.k7, p.k9, p.k11), (p.k8, p.k10, p.k12)
        sigma = [ed[i] + ka[i] * e[i] for i in range(3)]
        v = [e[i] + kb[i] * sigma[i] + ka[i] * ed[i] for i in range(3)]
        di = []
    a = [G + dhat[3] - acc[2] + v[0], dhat[4] - acc[0] + v[1], dhat[5] - acc[1] + v[2]]
    cc = math.cos(zeta1[0]) * math.cos(zeta1[1])
    t_raw = a[0] / (lam * cc) if cc > 0.0 else p.thrust_min
    thrust = clamp(t_raw, p.thrust_min, p.thrust_max)
    ux, uy = (a[1] / (lam * thrust), a[2] / (lam * thrust)) if thrust > 0.0 else (0.0, 0.0)
    d_pos = [0.0 if thrust != t_raw else v for v in di[:1]] + di[1:]
    return thrust, ux, uy, sigma, cc, d_pos


def reference_law(ctrl, x, u):
    """The commands (T, L, M, N) and x' of a controller from model.md's equations: position
    law, desired attitude, command filter, attitude law (25-27, 36-38), the integrals' freezing
    and the adaptive law (46, 53) with its projection."""
    p, b = ctrl.p, ctrl.b
    s = dict(zip(ctrl.state_names, x))
    lam = s["lambda_hat"] if ctrl.adaptive else 1.0 / p.mass
    thrust, ux, uy, sigma, cc, d_pos = reference_position(ctrl, s, u, lam)
    psi_d, psi_dd = u[27], u[29]
    s_max = math.sin(p.tilt_max)
    arg = ux * math.sin(psi_d) - uy * math.cos(psi_d)
    phi_raw = math.asin(clamp(arg, -s_max, s_max))
    arg2 = (ux * math.cos(psi_d) + uy * math.sin(psi_d)) / math.cos(phi_raw)
    theta_raw = math.asin(clamp(arg2, -s_max, s_max))
    if d_pos and (abs(arg) > s_max or abs(arg2) > s_max or thrust <= 0.0):
        d_pos[1] = d_pos[2] = 0.0
    w, zeta = p.filter_w, p.filter_zeta
    phi_dd = w * w * (phi_raw - s["phi_d"]) - 2.0 * zeta * w * s["phi_d_dot"]
    theta_dd = w * w * (theta_raw - s["theta_d"]) - 2.0 * zeta * w * s["theta_d_dot"]
    e = [u[0] - s["phi_d"], u[1] - s["theta_d"], wrap_angle(u[2] - psi_d)]
    ed = [u[6] - s["phi_d_dot"], u[7] - s["theta_d_dot"], u[8] - u[28]]
    if "I_phi" in s:
        a1, a2 = p.att_b / p.att_a, p.att_b / (2.0 * p.att_a - p.att_b)
        d_att = [p.att_w * sig(ed[i], a1) + p.att_tau * sig(e[i], a2) for i in range(3)]
        big_s = [ed[0] + s["I_phi"], ed[1] + s["I_theta"], ed[2] + s["I_psi"]]
        v = [d_att[i] + p.att_nabla * big_s[i] + p.att_eps * sat(big_s[i] / p.att_Phi)
             for i in range(3)]
    else:
        ka, kb = (p.k1, p.k3, p.k5), (p.k2, p.k4, p.k6)
        v = [e[i] + kb[i] * (ed[i] + ka[i] * e[i]) + ka[i] * ed[i] for i in range(3)]
        d_att = []
    P, Q, R = u[6], u[7], u[8]
    F = [(b.b1 * R + b.b2 * P) * Q, b.b5 * P * R - b.b6 * (P * P - R * R),
         (b.b8 * P - b.b2 * R) * Q]
    rhs = [ref - f - d - vi for ref, f, d, vi in zip((phi_dd, theta_dd, psi_dd), F, u[12:15], v)]
    l_raw, n_raw = np.linalg.solve([[b.b3, b.b4], [b.b4, b.b9]], [rhs[0], rhs[2]])
    raw = [l_raw, rhs[1] / b.b7, n_raw]
    moments = [clamp(m, -lim, lim) for m, lim in zip(raw, p.torque_max)]
    d_att = [0.0 if abs(r) > lim else d for d, r, lim in zip(d_att, raw, p.torque_max)]
    dx = [s["phi_d_dot"], phi_dd, s["theta_d_dot"], theta_dd, *d_pos, *d_att]
    if ctrl.adaptive:
        rate = -p.delta * thrust * (sigma[0] * cc + sigma[1] * ux + sigma[2] * uy)
        blocked = (rate > 0.0 and lam >= p.lambda_max) or (rate < 0.0 and lam <= p.lambda_min)
        dx.append(0.0 if blocked else rate)
    return [thrust, *moments], dx


@pytest.mark.parametrize("name", ALL)
@pytest.mark.parametrize("scale", [0.01, 0.5, 30.0])    # unsaturated .. thrust, tilt, moments
@pytest.mark.parametrize("Ixz", [0.0, 0.4])
def test_commands_and_derivatives_are_the_equations(name, scale, Ixz):
    """Output and x' (the laws as the blocks compose them, with the generated commands) against
    :func:`reference_law` at varied inputs and states, in and out of saturation; the generated
    commands are the plain composition of the laws to the bit."""
    ctrl = make(name, Ixz=Ixz)
    rng = np.random.default_rng(11)
    clipped = 0
    for _ in range(12):
        u = [v + scale * rng.normal() * (abs(v) or 1.0) for v in ctrl.input_starts()]
        x = ctrl.initialize(0.0, ctrl.initial_state(), u)
        x = [v + 0.2 * scale * rng.normal() * (abs(v) or 1.0) for v in x]
        if ctrl.adaptive:
            x[-1] = float(np.clip(abs(x[-1]), 1.0 / 40.0, 1.0 / 5.0))
        cmd, dx = reference_law(ctrl, x, u)
        y = ctrl.output(0.0, x, u)
        assert y[:4] == pytest.approx(cmd, rel=1e-9, abs=1e-9)
        assert ctrl.derivatives(0.0, x, u) == pytest.approx(dx, rel=1e-9, abs=1e-9)
        held = ctrl._input_terms(u)[1]
        assert y[:4] == list(ctrl.laws[1](x, held, ctrl._constants)[:4])    # plain laws
        clipped += cmd[0] in (ctrl.p.thrust_min, ctrl.p.thrust_max) or 9.0 in map(abs, cmd[1:])
    assert clipped > 0 or scale < 30.0                  # the clips were reached


# -- bad parameters --------------------------------------------------------------------------------
@pytest.mark.parametrize("name, overrides, names", [
    ("ITSMC", {"pos_b": 6.0}, ["pos_a", "pos_b"]),
    ("HC", {"pos_b": 5.0}, ["pos_a", "pos_b"]),
    ("ITSMC", {"att_a": 3.0, "att_b": 4.0}, ["att_a", "att_b"]),
    ("AHC", {"pos_b": -1.0}, ["pos_b"]),
    ("BSC", {"k1": -1.0}, ["k1"]),
    ("ABSC", {"k12": 0.0}, ["k12"]),
    ("BSC", {"mass": 0.0}, ["mass"]),
    ("HC", {"tilt_max": 2.0}, ["tilt_max"]),
    ("HC", {"filter_w": 0.0}, ["filter_w"]),
    ("ITSMC", {"filter_zeta": -1.0}, ["filter_zeta"]),
    ("ITSMC", {"att_Phi": 0.0}, ["att_Phi"]),
    ("BSC", {"torque_max": [9.0, -1.0, 9.0]}, ["torque_max[2]"]),
    ("AHC", {"thrust_min": 300.0}, ["thrust_min", "thrust_max"]),
    ("ABSC", {"lambda0": 0.5}, ["lambda0"]),
    ("AHC", {"lambda_min": 0.3}, ["lambda_min", "lambda_max"]),
    ("AHC", {"delta": 0.0}, ["delta"]),
    ("BSC", {"Ixz": 3.0}, ["Ixx", "Ixz"]),
    ("BSC", {"Ixx": -1.86}, ["Ixx"]),
    ("HC", {"k13": 1.0}, ["k13"]),
])
def test_bad_parameters_raise(name, overrides, names):
    with pytest.raises(ParameterError) as info:
        make(name, **overrides)
    msg = str(info.value)
    assert "Biplane" + name in msg
    for n in names:
        assert f"'{n}'" in msg
