"""Physics of the plant (eq. 1 corrected, model.md): equilibria, free fall, rotation, inertia."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

from components.airframe import b_constants, solve_roll_yaw, thrust_direction
from components.parameters import ParameterError, with_overrides
from components.plant import Plant, PlantParams
from components.stepping import BlockStepper

MEAS, STATE, APPLIED, DIST = (Plant.output_index(n) for n in ("meas", "state", "applied",
                                                              "disturbance"))
#: state indices of the measured outputs phi, theta, psi, z, x, y
MEASURED = [0, 2, 4, 6, 8, 10]
RATES = [1, 3, 5]          # p, q, r
ACCELS = [7, 9, 11]        # z'', x'', y'' (in the derivative vector)


def make(**overrides) -> Plant:
    return Plant(with_overrides(PlantParams, overrides, Plant.model_name))


def inputs(T=0.0, L=0.0, M=0.0, N=0.0, force=(0.0, 0.0, 0.0), moment=(0.0, 0.0, 0.0),
           mass=12.0) -> list[float]:
    return [T, L, M, N, *force, *moment, mass]


def state(phi=0.0, p=0.0, theta=0.0, q=0.0, psi=0.0, r=0.0, z=0.0, zd=0.0, x=0.0, xd=0.0,
          y=0.0, yd=0.0) -> list[float]:
    return [phi, p, theta, q, psi, r, z, zd, x, xd, y, yd]


def inertia_matrix(Ixx, Iyy, Izz, Ixz) -> np.ndarray:
    """Body inertia tensor of an xz-symmetric airframe (Ixz = integral of x z dm)."""
    return np.array([[Ixx, 0.0, -Ixz], [0.0, Iyy, 0.0], [-Ixz, 0.0, Izz]])


def rot_zyx(phi, theta, psi) -> np.ndarray:
    """Rz(psi) Ry(theta) Rx(phi), built from the elementary rotations."""
    c, s = math.cos, math.sin
    rx = np.array([[1, 0, 0], [0, c(phi), -s(phi)], [0, s(phi), c(phi)]])
    ry = np.array([[c(theta), 0, s(theta)], [0, 1, 0], [-s(theta), 0, c(theta)]])
    rz = np.array([[c(psi), -s(psi), 0], [s(psi), c(psi), 0], [0, 0, 1]])
    return rz @ ry @ rx


def stepped(plant: Plant, u, t_end: float, h: float, x0=None) -> BlockStepper:
    st = BlockStepper(plant)
    if x0 is not None:
        st.x = list(x0)
    st.set_inputs(u)
    st.initialize()
    n = round(t_end / h)
    for k in range(n):
        st.step(k * h, h)
    return st


# -- equilibria and free fall ----------------------------------------------------------------------
@pytest.mark.parametrize("mass, psi, pos", [(12.0, 0.0, (0.0, 0.0, 0.0)),
                                            (18.0, 1.3, (5.0, -2.0, -10.0)),
                                            (7.3, -2.9, (-1.0, 4.0, -0.5))])
def test_hover_equilibrium_is_exact(mass, psi, pos):
    plant = make()
    u = inputs(T=mass * plant.p.g, mass=mass)
    x = state(psi=psi, x=pos[0], y=pos[1], z=pos[2])
    assert plant.derivatives(0.0, x, u) == [0.0] * 12
    st = stepped(plant, u, 5.0, 0.05, x0=x)
    assert st.x == x
    assert st.outputs()[MEAS] == [x[i] for i in MEASURED]
    assert st.outputs()[APPLIED] == [mass * plant.p.g, 0.0, 0.0, 0.0]


def test_free_fall_matches_half_g_t_squared():
    plant = make(initial_position=(1.0, 2.0, -50.0), initial_attitude=(0.3, -0.2, 1.0))
    g = plant.p.g
    st = BlockStepper(plant)
    st.set_inputs(inputs(T=0.0, mass=12.0))
    st.initialize()
    h = 0.1
    for k in range(1, 31):
        st.step((k - 1) * h, h)
        t = k * h
        x = st.x
        assert x[6] == pytest.approx(-50.0 + 0.5 * g * t * t, abs=1e-9)
        assert x[7] == pytest.approx(g * t, abs=1e-9)
        assert (x[8], x[9], x[10], x[11]) == pytest.approx((1.0, 0.0, 2.0, 0.0), abs=1e-12)
        # no thrust, no moment: the attitude stays where it was
        assert [x[0], x[2], x[4]] == [0.3, -0.2, 1.0]


def test_constant_tilted_thrust_gives_the_closed_form_parabola():
    phi, theta, psi = 0.1, -0.15, 0.7
    plant = make(initial_attitude=(phi, theta, psi))
    m, T = 15.0, 160.0
    acc = np.array([0.0, 0.0, plant.p.g]) - T / m * rot_zyx(phi, theta, psi)[:, 2]
    st = stepped(plant, inputs(T=T, mass=m), 4.0, 0.2)
    t = 4.0
    x = st.x
    assert [x[8], x[10], x[6]] == pytest.approx(list(0.5 * acc * t * t), abs=1e-9)
    assert [x[9], x[11], x[7]] == pytest.approx(list(acc * t), abs=1e-9)


# -- the rotation identity behind Ux, Uy -----------------------------------------------------------
def test_thrust_direction_is_the_third_column_of_rz_ry_rx():
    rng = np.random.default_rng(1)
    for phi, theta, psi in rng.uniform(-math.pi, math.pi, (300, 3)):
        col = rot_zyx(phi, theta, psi)[:, 2]
        ux, uy, c_phi, c_theta = thrust_direction(phi, theta, psi)
        assert [ux, uy, c_phi * c_theta] == pytest.approx(list(col), abs=1e-15)


def test_translational_dynamics_are_gravity_minus_rotated_thrust_plus_force():
    plant = make()
    rng = np.random.default_rng(2)
    for _ in range(100):
        phi, theta, psi = rng.uniform(-1.2, 1.2, 3)
        T, m = rng.uniform(0.0, 250.0), rng.uniform(6.0, 25.0)
        F = rng.normal(0.0, 20.0, 3)
        dx = plant.derivatives(0.0, state(phi=phi, theta=theta, psi=psi),
                               inputs(T=T, force=tuple(F), mass=m))
        a_world = (np.array([0.0, 0.0, plant.p.g]) - T / m * rot_zyx(phi, theta, psi)[:, 2]
                   + F / m)
        assert [dx[9], dx[11], dx[7]] == pytest.approx(list(a_world), abs=1e-12)


# -- the b constants -------------------------------------------------------------------------------
def test_b_constants_table1_values():
    b = make().b
    assert (round(b.b1, 4), round(b.b3, 4), round(b.b5, 4), round(b.b7, 4), round(b.b8, 4),
            round(b.b9, 4)) == (-0.8532, 0.5376, 0.8655, 0.4926, -0.0470, 0.2765)
    assert b.b2 == b.b4 == b.b6 == 0.0


def test_b_constants_without_ixz_reduce_to_the_principal_axis_forms():
    rng = np.random.default_rng(3)
    for Ix, Iy, Iz in rng.uniform(0.5, 5.0, (50, 3)):
        b = b_constants(Ix, Iy, Iz)
        assert b == pytest.approx(((Iy - Iz) / Ix, 0.0, 1.0 / Ix, 0.0, (Iz - Ix) / Iy, 0.0,
                                   1.0 / Iy, (Ix - Iy) / Iz, 1.0 / Iz), rel=1e-13, abs=1e-15)


@pytest.mark.parametrize("Ixz", [0.0, 0.25, -0.6])
def test_rotational_dynamics_are_euler_equations(Ixz):
    """p', q', r' from the b constants equal J^-1 (M - w x J w) for the full inertia tensor."""
    rng = np.random.default_rng(4)
    for _ in range(100):
        Ix, Iy, Iz = rng.uniform(1.0, 4.0, 3)
        plant = make(Ixx=Ix, Iyy=Iy, Izz=Iz, Ixz=Ixz)
        J = inertia_matrix(Ix, Iy, Iz, Ixz)
        w = rng.normal(0.0, 1.0, 3)
        Mc = rng.uniform(-9.0, 9.0, 3)                      # within the torque limits
        Me = rng.normal(0.0, 2.0, 3)                        # external (wind) moment
        dx = plant.derivatives(0.0, state(p=w[0], q=w[1], r=w[2]),
                               inputs(T=100.0, L=Mc[0], M=Mc[1], N=Mc[2], moment=tuple(Me)))
        expected = np.linalg.solve(J, Mc + Me - np.cross(w, J @ w))
        assert [dx[i] for i in RATES] == pytest.approx(list(expected), rel=1e-12, abs=1e-12)
        # body rates are Euler rates (model.md)
        assert [dx[0], dx[2], dx[4]] == list(w)


def test_b_constants_reject_an_impossible_inertia():
    with pytest.raises(ValueError, match=r"Ixx\*Izz - Ixz\^2"):
        b_constants(1.0, 2.0, 1.0, Ixz=1.0)


def test_plant_rejects_an_impossible_inertia_as_a_parameter_error():
    """Ixz^2 >= Ixx Izz should be a ParameterError naming the component, like the other bad
    parameters (bad parameters give a clear error naming the parameter and range)."""
    with pytest.raises(ValueError) as err:
        make(Ixz=3.0)
    assert isinstance(err.value, ParameterError) and "BiplanePlant" in str(err.value), (
        "BUG (components/plant.py setup / airframe.b_constants): Ixz = 3 with Ixx Izz = 6.7 "
        f"raises a bare ValueError without the component name: {err.value!r}")


# -- the Ixz coupling of L and N -------------------------------------------------------------------
@pytest.mark.parametrize("Ixz", [0.0, 0.3, -0.8])
def test_solve_roll_yaw_inverts_the_coupling(Ixz):
    plant = make(Ixz=Ixz, torque_max=(100.0, 100.0, 100.0))      # no saturation here
    b = plant.b
    rng = np.random.default_rng(5)
    for rhs_phi, rhs_psi in rng.normal(0.0, 2.0, (50, 2)):
        L, N = solve_roll_yaw(rhs_phi, rhs_psi, b.b3, b.b4, b.b9, b.b3 * b.b9 - b.b4 * b.b4)
        assert b.b3 * L + b.b4 * N == pytest.approx(rhs_phi, abs=1e-12)
        assert b.b4 * L + b.b9 * N == pytest.approx(rhs_psi, abs=1e-12)
        # the plant at rest turns those moments into exactly the requested accelerations
        dx = plant.derivatives(0.0, state(), inputs(T=100.0, L=L, N=N))
        assert (dx[1], dx[5]) == pytest.approx((rhs_phi, rhs_psi), abs=1e-12)


# -- actuator saturation ---------------------------------------------------------------------------
def test_commands_are_saturated_to_the_limits():
    plant = make(thrust_min=10.0, thrust_max=200.0, torque_max=(3.0, 5.0, 7.0))
    cases = [((500.0, 10.0, -10.0, 8.0), (200.0, 3.0, -5.0, 7.0)),
             ((-5.0, -4.0, 6.0, -100.0), (10.0, -3.0, 5.0, -7.0)),
             ((150.0, 1.0, -2.0, 3.0), (150.0, 1.0, -2.0, 3.0))]
    x = state(phi=0.2, theta=-0.1, psi=0.5, p=0.3, q=-0.2, r=0.1)
    for cmd, applied in cases:
        u = inputs(*cmd, mass=14.0)
        assert plant.output(0.0, x, u)[APPLIED] == list(applied)
        # the dynamics see the applied commands, not the commanded ones
        assert plant.derivatives(0.0, x, u) == plant.derivatives(0.0, x, inputs(*applied,
                                                                                 mass=14.0))


def test_external_moment_is_not_saturated():
    plant = make()
    dx = plant.derivatives(0.0, state(), inputs(T=100.0, moment=(50.0, -40.0, 30.0)))
    assert (dx[1], dx[3], dx[5]) == pytest.approx((50.0 / 1.86, -40.0 / 2.03, 30.0 / 3.617))


# -- the disturbance mapping -----------------------------------------------------------------------
@pytest.mark.parametrize("Ixz", [0.0, 0.4])
def test_disturbance_is_force_over_mass_and_inertia_inverse_moment(Ixz):
    plant = make(Ixz=Ixz)
    p = plant.p
    J = inertia_matrix(p.Ixx, p.Iyy, p.Izz, Ixz)
    rng = np.random.default_rng(6)
    for _ in range(30):
        F, Mo, m = rng.normal(0.0, 30.0, 3), rng.normal(0.0, 3.0, 3), rng.uniform(5.0, 20.0)
        u = inputs(T=m * p.g, force=tuple(F), moment=tuple(Mo), mass=m)
        d = plant.output(0.0, state(), u)[DIST]
        # channel order (phi, theta, psi, z, x, y); the force is (x, y, z) in NED
        assert d[3:] == pytest.approx([F[2] / m, F[0] / m, F[1] / m], rel=1e-14)
        assert d[:3] == pytest.approx(list(np.linalg.solve(J, Mo)), rel=1e-12, abs=1e-14)
        if Ixz == 0.0:
            assert d[:3] == pytest.approx([Mo[0] / p.Ixx, Mo[1] / p.Iyy, Mo[2] / p.Izz])
        # and they enter eq. (1) additively, at hover
        dx = plant.derivatives(0.0, state(), u)
        assert [dx[1], dx[3], dx[5], dx[7], dx[9], dx[11]] == pytest.approx(d, abs=1e-13)


def test_disturbance_uses_the_current_mass():
    plant = make()
    F = (6.0, -12.0, 18.0)
    d12 = plant.output(0.0, state(), inputs(force=F, mass=12.0))[DIST]
    d18 = plant.output(0.0, state(), inputs(force=F, mass=18.0))[DIST]
    assert d18[3:] == pytest.approx([v * 12.0 / 18.0 for v in d12[3:]])


def test_declared_feedthrough_is_truthful():
    plant = make()
    x = state(phi=0.1, p=0.2, z=-3.0, xd=1.0)
    a = plant.output(0.0, x, inputs(T=90.0, L=1.0, force=(1.0, 2.0, 3.0), mass=12.0))
    b = plant.output(0.0, x, inputs(T=150.0, M=-2.0, moment=(1.0, 0.0, 0.0), mass=17.0))
    assert a[MEAS] == b[MEAS] and a[STATE] == b[STATE] and a[STATE] == x
    assert a[APPLIED] != b[APPLIED] and a[DIST] != b[DIST]
    assert Plant.feedthrough_signals() == {"applied", "disturbance"}


# -- sensor noise ----------------------------------------------------------------------------------
def noisy_run(n_steps: int, h: float = 1e-3, **overrides) -> np.ndarray:
    """Measurement noise (meas - true measured state) after each step of a plant at hover."""
    plant = make(initial_position=(0.0, 0.0, -10.0), **overrides)
    st = BlockStepper(plant)
    st.set_inputs(inputs(T=12.0 * plant.p.g, mass=12.0))
    st.initialize()
    out = np.empty((n_steps, 6))
    for k in range(n_steps):
        st.step(k * h, h)
        y = st.outputs()
        out[k] = np.array(y[MEAS]) - np.array([y[STATE][i] for i in MEASURED])
    return out


def test_no_noise_by_default():
    plant = make()
    assert plant.sample_period is None
    noise = noisy_run(200)
    assert np.all(noise == 0.0)


def test_noise_is_seeded():
    a = noisy_run(300, noise_angle=0.01, noise_position=0.05, noise_seed=11)
    b = noisy_run(300, noise_angle=0.01, noise_position=0.05, noise_seed=11)
    c = noisy_run(300, noise_angle=0.01, noise_position=0.05, noise_seed=12)
    assert np.array_equal(a, b)
    assert not np.any(a == c)


def test_noise_statistics():
    n = 20000
    sa, sp = 0.002, 0.03
    noise = noisy_run(n, noise_angle=sa, noise_position=sp, noise_seed=3)
    sigma = np.array([sa] * 3 + [sp] * 3)
    # the sample std of n Gaussian draws has a relative spread 1/sqrt(2 n) = 0.5 %
    assert noise.std(axis=0) == pytest.approx(sigma, rel=0.03)
    assert np.all(np.abs(noise.mean(axis=0)) < 4.0 * sigma / math.sqrt(n))
    corr = np.corrcoef(noise.T)
    assert np.abs(corr - np.eye(6)).max() < 0.05
    # white: neighbouring samples uncorrelated
    lag1 = [np.corrcoef(noise[1:, i], noise[:-1, i])[0, 1] for i in range(6)]
    assert np.abs(lag1).max() < 0.05


def test_noise_generator_state_survives_json():
    """The saved state (random.Random's state as lists) goes through JSON and continues the
    same noise bit for bit in another plant."""
    def stepper(seed):
        st = BlockStepper(make(noise_angle=0.01, noise_position=0.05, noise_seed=seed))
        st.set_inputs(inputs(T=12.0 * st.block.p.g, mass=12.0))
        st.initialize()
        return st

    def steps(st, k0, n):
        out = []
        for k in range(k0, k0 + n):
            st.step(1e-3 * k, 1e-3)
            out.append(st.outputs())
        return out

    st = stepper(11)
    steps(st, 0, 25)
    text = json.dumps(st.get_state())
    ref = steps(st, 25, 200)
    other = stepper(12)
    other.set_state(json.loads(text))
    assert steps(other, 25, 200) == ref
    assert len({tuple(o[MEAS]) for o in ref}) == 200          # the noise is in play


def test_noise_is_held_over_its_period_and_only_where_asked():
    noise = noisy_run(100, h=1e-3, noise_angle=0.01, noise_period=0.01, noise_seed=5)
    assert np.all(noise[:, 3:] == 0.0)                # position noise off
    # samples at t = 0, 0.01, 0.02, ...: the output after step k (t = (k + 1) ms) holds sample
    # number (k + 1) // 10, and changes exactly when a sample instant is reached
    idx = (np.arange(100) + 1) // 10
    firsts = []
    for j in np.unique(idx):
        group = noise[idx == j, :3]
        assert np.all(group == group[0])
        firsts.append(group[0])
    assert len(firsts) == 11 and np.unique(np.array(firsts)[:, 0]).size == 11


# -- torque-free rotation invariants ---------------------------------------------------------------
@pytest.mark.parametrize("Ixz", [0.0, 0.35])
def test_torque_free_rotation_conserves_energy_and_angular_momentum(Ixz):
    plant = make(Ixz=Ixz)
    p = plant.p
    J = inertia_matrix(p.Ixx, p.Iyy, p.Izz, Ixz)
    w0 = np.array([0.6, -0.4, 0.8])
    st = stepped(plant, inputs(T=0.0), 8.0, 0.1, x0=state(p=w0[0], q=w0[1], r=w0[2]))
    w = np.array([st.x[i] for i in RATES])
    assert np.abs(w - w0).max() > 0.05               # it does precess (not a trivial test)
    assert 0.5 * w @ J @ w == pytest.approx(0.5 * w0 @ J @ w0, rel=1e-10)
    assert np.linalg.norm(J @ w) == pytest.approx(np.linalg.norm(J @ w0), rel=1e-10)


def test_spin_about_a_principal_axis_stays_constant():
    # y is principal for any Ixz; x and z are principal only at Ixz = 0
    for Ixz, w0 in ((0.35, (0.0, 1.5, 0.0)), (0.0, (2.0, 0.0, 0.0)), (0.0, (0.0, 0.0, -1.0))):
        st = stepped(make(Ixz=Ixz), inputs(T=0.0), 3.0, 0.1,
                     x0=state(p=w0[0], q=w0[1], r=w0[2]))
        assert tuple(st.x[i] for i in RATES) == w0
    # and at Ixz != 0 a spin about x is not an equilibrium
    dx = make(Ixz=0.35).derivatives(0.0, state(p=2.0), inputs())
    assert dx[5] != 0.0 or dx[3] != 0.0 or dx[1] != 0.0


# -- bad inputs and parameters ---------------------------------------------------------------------
@pytest.mark.parametrize("mass", [0.0, -3.0, float("nan")])
def test_non_positive_mass_raises_a_clear_error(mass):
    plant = make()
    msg = r"BiplanePlant: input 'mass' = .* kg; expected a value > 0"
    with pytest.raises(ValueError, match=msg):
        plant.derivatives(0.0, state(), inputs(T=100.0, mass=mass))
    with pytest.raises(ValueError, match=msg):
        plant.output(0.0, state(), inputs(T=100.0, mass=mass))
    st = BlockStepper(plant)
    st.set_inputs(inputs(T=100.0, mass=mass))
    with pytest.raises(ValueError, match=msg):
        st.step(0.0, 0.01)


@pytest.mark.parametrize("name, value, expected", [
    ("Ixx", -1.0, "'Ixx' = -1.0 kg.m2 is out of range; expected a finite value in (0.0, inf)"),
    ("g", 0.0, "'g' = 0.0 m/s2 is out of range"),
    ("max_step", 0.0, "'max_step' = 0.0 s is out of range; expected a finite value in (0.0, inf)"),
    ("noise_angle", -0.1, "'noise_angle' = -0.1 rad is out of range"),
    ("torque_max", (9.0, -1.0, 9.0), "'torque_max[2]' = -1.0 N.m is out of range"),
])
def test_bad_parameters_name_the_component_parameter_and_range(name, value, expected):
    with pytest.raises(ParameterError) as err:
        make(**{name: value})
    assert str(err.value).startswith("BiplanePlant: parameter ") and expected in str(err.value)


def test_initial_state_layout():
    plant = make(initial_position=(1.0, 2.0, -3.0), initial_attitude=(0.1, 0.2, 0.3))
    x = plant.initial_state()
    assert x == state(phi=0.1, theta=0.2, psi=0.3, x=1.0, y=2.0, z=-3.0)
    assert plant.output(0.0, x, inputs(mass=12.0))[MEAS] == [0.1, 0.2, 0.3, -3.0, 1.0, 2.0]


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
