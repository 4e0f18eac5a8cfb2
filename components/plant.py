"""The 12-state biplane quadrotor in quadrotor mode (eq. 1, corrected as in model.md).

State x1..x12 = phi, p, theta, q, psi, r, z, zdot, x, xdot, y, ydot (NED, z down, rad and m).
Body rates are taken equal to Euler rates, as in the paper::

    p' = (b1 r + b2 p) q + b3 L + b4 N + d_phi       q' = b5 p r - b6 (p^2 - r^2) + b7 M + d_theta
    r' = (b8 p - b2 r) q + b4 L + b9 N + d_psi
    z'' = g - (T/m) c(phi) c(theta) + d_z     x'' = -(T/m) Ux + d_x     y'' = -(T/m) Uy + d_y

with (Ux, Uy, c(phi)c(theta)) the third column of Rz Ry Rx. The commands are saturated inside the
plant (actuator limits). The external force (world frame, N) and moment (body, N m) enter as
d_{x,y,z} = F / m and [d_phi, d_theta, d_psi] = the moment through the same inertia coupling as
L, M, N (at Ixz = 0: Mx/Ix, My/Iy, Mz/Iz). The mass is an input, so the in-flight mass change is
applied by whoever drives it.

Code: x' is :func:`plant_rhs`, run fused with the RK4 step (:mod:`components.fusion`); the
actuator saturation and the disturbance terms, which depend on the inputs only, are
:meth:`Plant._input_terms`, computed once per step and kept for the outputs read after it.
"""
from __future__ import annotations

import random
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from .airframe import AirframeParams, LimitParams, b_constants, thrust_direction
from .block import Block, HeldNoise, Signal
from .parameters import param

EQUATIONS = __doc__

CHANNELS = ("phi", "theta", "psi", "z", "x", "y")
STATE_NAMES = ("phi", "p", "theta", "q", "psi", "r", "z", "zdot", "x", "xdot", "y", "ydot")
STATE_UNITS = ("rad", "rad/s", "rad", "rad/s", "rad", "rad/s", "m", "m/s", "m", "m/s", "m", "m/s")


@dataclass(frozen=True)
class PlantParams(LimitParams, AirframeParams):
    """Parameters of the plant (Table 1 defaults, limits from model.md)."""

    initial_position: tuple = param((0.0, 0.0, 0.0), "m", "initial position x, y, z (NED)")
    initial_attitude: tuple = param((0.0, 0.0, 0.0), "rad", "initial phi, theta, psi")
    noise_angle: float = param(0.0, "rad", "std of the sensor noise on phi, theta, psi", ge=0.0)
    noise_position: float = param(0.0, "m", "std of the sensor noise on z, x, y", ge=0.0)
    noise_period: float = param(0.001, "s", "sample period of the held sensor noise", gt=0.0)
    noise_seed: int = param(1, "-", "seed of the sensor-noise generator (Python's "
                            "random.Random, Mersenne Twister)", ge=0)
    max_step: float = param(0.001, "s", "internal RK4 integration step", gt=0.0)


def plant_rhs(t: float, x: Sequence[float], held: tuple, constants: tuple) -> tuple[float, ...]:
    """The derivative x' of eq. (1) at the state ``x`` with the inputs held.

    ``held`` = (T/m, the moment and disturbance terms of p', q', r', g + d_z, d_x, d_y) from
    :meth:`Plant.held_system`, ``constants`` = ``Plant._f_constants``. Written in the form
    :func:`components.fusion.rk4_fused` fuses with the RK4 step.
    """
    a, p_in, q_in, r_in, z_in, d_x, d_y = held
    b1, b2, b5, b6, b8 = constants
    phi, p, theta, q, psi, r, _, zd, _, xd, _, yd = x
    ux, uy, cf, ct = thrust_direction(phi, theta, psi)
    p_dot = (b1 * r + b2 * p) * q + p_in
    q_dot = b5 * p * r - b6 * (p * p - r * r) + q_in
    r_dot = (b8 * p - b2 * r) * q + r_in
    return (p, p_dot, q, q_dot, r, r_dot,             # phi' = p, p', theta' = q, ...
            zd, z_in - a * (cf * ct),                          # z''
            xd, d_x - a * ux,                                  # x'' = -(T/m) Ux + d_x
            yd, d_y - a * uy)                                  # y'' = -(T/m) Uy + d_y


class Plant(HeldNoise, Block):
    """Biplane quadrotor rigid body, eq. (1) corrected (model.md 'Plant')."""

    model_name = "BiplanePlant"
    Params = PlantParams
    inputs = (
        Signal("cmd", 4, "", "commanded thrust T (N) and body moments L, M, N (N.m)",
               start=(12.0 * 9.8, 0.0, 0.0, 0.0), labels=("T", "L", "M", "N"),
               units=("N", "N.m", "N.m", "N.m")),
        Signal("force", 3, "N", "external (wind) force, world NED frame", labels=("x", "y", "z")),
        Signal("moment", 3, "N.m", "external (wind) moment, body frame", labels=("x", "y", "z")),
        Signal("mass", 1, "kg", "vehicle mass m (the in-flight mass change enters here)",
               start=12.0, gt=0.0),
    )
    outputs = (
        Signal("meas", 6, "", "measured phi, theta, psi (rad), z, x, y (m), with sensor noise",
               labels=CHANNELS, units=("rad", "rad", "rad", "m", "m", "m")),
        Signal("state", 12, "", "true state x1..x12 (phi, p, theta, q, psi, r, z, zdot, x, xdot, "
               "y, ydot)", labels=STATE_NAMES, units=STATE_UNITS),
        Signal("applied", 4, "", "applied (saturated) T (N), L, M, N (N.m)",
               start=(12.0 * 9.8, 0.0, 0.0, 0.0), labels=("T", "L", "M", "N"),
               units=("N", "N.m", "N.m", "N.m")),
        Signal("disturbance", 6, "", "disturbance of eq. (1): d_phi, d_theta, d_psi (rad/s2), "
               "d_z, d_x, d_y (m/s2)", labels=CHANNELS,
               units=("rad/s2", "rad/s2", "rad/s2", "m/s2", "m/s2", "m/s2")),
    )
    state_names = STATE_NAMES
    direct_feedthrough = True
    feedthrough_outputs = ("applied", "disturbance")   # sat(cmd) and F/m; meas and state are not
    equations = EQUATIONS

    def setup(self) -> None:
        """Derive the b constants, the noise set-up and the constants of :func:`plant_rhs`."""
        p = self.p
        self.b = b_constants(p.Ixx, p.Iyy, p.Izz, p.Ixz, self.model_name)
        self.max_step = p.max_step
        self.noisy = p.noise_angle > 0.0 or p.noise_position > 0.0
        self.sample_period = p.noise_period if self.noisy else None
        self.rng = random.Random(int(p.noise_seed))
        self.noise = [0.0] * 6
        self._terms_u: list[float] | None = None     # _input_terms of the last inputs
        self._terms: tuple[float, ...] = ()
        b = self.b
        lm, mm, nm = p.torque_max
        # what _input_terms and held_system read: the limits (each moment's -max and max),
        # the b constants of the moments, g
        self._limits = (p.thrust_min, p.thrust_max, -lm, lm, -mm, mm, -nm, nm)
        self._b_inputs = (b.b3, b.b4, b.b7, b.b9)
        self._g = p.g
        # what plant_rhs reads besides the held inputs: b1, b2, b5, b6, b8
        self._f_constants = (b.b1, b.b2, b.b5, b.b6, b.b8)
        # at Ixz = 0, b2 = b6 = 0: the fused step leaves their products out
        self.zero_constants = frozenset(n for n in ("b2", "b6") if getattr(b, n) == 0.0)

    def initial_state(self) -> list[float]:
        """The state at rest at the initial position and attitude."""
        p = self.p
        (x, y, z), (phi, theta, psi) = p.initial_position, p.initial_attitude
        return [phi, 0.0, theta, 0.0, psi, 0.0, z, 0.0, x, 0.0, y, 0.0]

    # -- the model -----------------------------------------------------------------------------
    def _mass(self, u: Sequence[float]) -> float:
        m = u[10]
        if not m > 0.0:
            raise ValueError(f"{self.model_name}: input 'mass' = {m!r} kg; expected a value > 0")
        return m

    def held_system(self, u: Sequence[float]) -> tuple[Callable[..., tuple[float, ...]],
                                                       tuple[tuple, tuple]]:
        """The derivative x' = :func:`plant_rhs` (eq. 1) with the inputs ``u`` held.

        The saturated commands, T/m, the disturbances and the input parts of p', q', r', z'' are
        computed once, here.
        """
        T, L, M, N, d_phi, d_theta, d_psi, d_z, d_x, d_y = self._input_terms(u)
        b3, b4, b7, b9 = self._b_inputs
        # eq. (1): T/m, the moment and disturbance terms of p', q', r', gravity in z''
        held = (T / u[10],       # the mass, checked by _input_terms
                b3 * L + b4 * N + d_phi, b7 * M + d_theta, b4 * L + b9 * N + d_psi,
                self._g + d_z, d_x, d_y)
        return plant_rhs, (held, self._f_constants)

    def output(self, t: float, x: Sequence[float], u: Sequence[float]) -> list[float]:
        """The measurements (held noise added), the state, the applied inputs, the disturbances."""
        n0, n1, n2, n3, n4, n5 = self.noise
        return [x[0] + n0, x[2] + n1, x[4] + n2, x[6] + n3, x[8] + n4, x[10] + n5, *x,
                *self._input_terms(u)]

    def _input_terms(self, u: Sequence[float]) -> tuple[float, ...]:
        """The actuator saturation and the disturbances of eq. (1) (module doc).

        Applied T, L, M, N (each clipped to its limits) and d_phi, d_theta, d_psi, d_z, d_x, d_y
        from the external force and moment and the mass, kept for the outputs read after a step with
        the step's inputs.
        """
        if u == self._terms_u:
            return self._terms
        T, L, M, N, fx, fy, fz, mx, my, mz, m = u
        if not m > 0.0:
            self._mass(u)                                     # raises
        t_min, t_max, nlm, lm, nmm, mm, nnm, nm = self._limits
        b3, b4, b7, b9 = self._b_inputs
        terms = (t_min if T < t_min else t_max if T > t_max else T,
                 nlm if L < nlm else lm if L > lm else L,
                 nmm if M < nmm else mm if M > mm else M,
                 nnm if N < nnm else nm if N > nm else N,
                 b3 * mx + b4 * mz, b7 * my, b4 * mx + b9 * mz, fz / m, fx / m, fy / m)
        self._terms_u, self._terms = list(u), terms
        return terms

    # -- sensor noise (held over noise_period) -----------------------------------------------------
    def sample(self, k: int, t: float, x: list[float]) -> list[float]:
        """Draw new measurement noise at sample instant ``k``; the state is unchanged."""
        p = self.p
        gauss = self.rng.gauss
        sa, sp = p.noise_angle, p.noise_position
        self.noise = [sa * gauss(0.0, 1.0) for _ in range(3)] + [sp * gauss(0.0, 1.0)
                                                                 for _ in range(3)]
        return x
