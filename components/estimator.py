"""The dual observer, as corrected in model.md.

A six-channel extended state observer (eq. 2) plus a six-channel nonlinear disturbance observer
(eqs. 19-21).

Channels i in (phi, theta, psi, z, x, y); y_i is the measured angle or position (input ``meas``).
Extended state observer, ESO (eq. 2)::

    e_i      = zeta1_i - y_i                (psi: e wrapped to (-pi, pi])
    zeta1_i' = zeta2_i - eta1 e_i
    zeta2_i' = zeta3_i - eta2 lf(e_i, chi1, mu) + B_i
    zeta3_i' = -eta3 lf(e_i, chi2, mu)
    lf(e, chi, mu) = e / mu^(1 - chi)   if |e| <= mu,   |e|^chi sign(e)   otherwise

with the known-input terms (applied T, L, M, N; angles from the estimates zeta1; lambda = 1/m,
input ``inv_mass``, the controller's lambda-hat for the adaptive controllers)::

    B_phi = b3 L + b4 N      B_theta = b7 M      B_psi = b4 L + b9 N
    B_z = g - lambda T c(phi^) c(theta^)   B_x = -lambda T Ux(^)   B_y = -lambda T Uy(^)

so that zeta3_i estimates the total unknown part of the channel's acceleration (for the attitude
channels the gyroscopic coupling plus d_i; for z, x, y the disturbance d_i itself, since g is in
B_z). Gains, bandwidth-parameterised (model.md, P)::

    eta1 = c1 w0,   eta2 = c2 w0^2 mu^(1 - chi1),   eta3 = c3 w0^3 mu^(1 - chi2)

with (c1, c2, c3) = (3, 3, 1): in the linear region |e| <= mu the error polynomial is
s^3 + c1 w0 s^2 + c2 w0^2 s + c3 w0^3 = (s + w0)^3. Its Hurwitz condition is the stability
condition eta1 eta2 mu^(chi1 - 1) > eta3 mu^(chi2 - 1), i.e. c1 c2 > c3, checked at set-up.

Nonlinear disturbance observer, DO (eqs. 19-21), with v_i = zeta2_i and F_i the known dynamics at
the estimates (p^, q^, r^ = zeta2 of phi, theta, psi)::

    F_phi = (b1 r^ + b2 p^) q^ + b3 L + b4 N     F_theta = b5 p^ r^ - b6 (p^2 - r^2) + b7 M
    F_psi = (b8 p^ - b2 r^) q^ + b4 L + b9 N     F_z, F_x, F_y = B_z, B_x, B_y
    n_i'  = -L_i n_i - L_i (L_i v_i + F_i)
    d^_i  = n_i + L_i v_i                         so that d^_i' = L_i (v_i' - F_i - d^_i)

which is d^_i' = L_i (d_i - d^_i) when v_i' is the true acceleration. With ``do_enabled`` false,
d^ = 0 and the n states are frozen.

Corrections of model.md applied here: the paper's input list "[M_t N_t N_t T]" is [L M N T];
g sits in B_z (so zeta3_z is the disturbance, not +g); the theorem's "eta1, eta2 > eta3" is the
condition above; eq. (19) is written z-up (its reference [9]), so in NED the gravity term is +g;
"m_a" is m; in (21) the term "L zeta1'" is L zeta2; (22) reads d^' = +L d~.

State layout (24 floats): zeta1[6], zeta2[6], zeta3[6], n[6], each in channel order
(phi, theta, psi, z, x, y). zeta1_psi is not wrapped: it follows the heading continuously (the
error is wrapped, so a measured psi jumping across +-pi does not upset it).

Integration: RK4 with step ``max_step``. In the linear region the ESO has its poles at -w0 (triple,
default 40 rad/s) and the DO at -L; RK4 is stable for h |lambda| < 2.785 on the real axis, so the
default 1 ms (h w0 = 0.04) has a margin of about 70; outside the linear region the slope of lf is
smaller (chi |e|^(chi-1) < mu^(chi-1)). Set-up rejects a ``max_step`` whose RK4 step matrix of the
linear ESO or DO has spectral radius >= 1.

Held measurement (co-simulation): stepped with its inputs held over a communication step h, the
ESO tracks the measurement delayed by h/2 on average (zeta1 lags by about h |x'| / 2), and its
outputs, read at the step ends, carry the phase of the intra-step ripple: a bias of about
-c3 w0^3 h^2 v / 12 in zeta3 and -L c2 w0^2 h^2 v / 12 in d^ (v the channel's rate). At the
defaults and h = 1 ms that is 5e-3 v (attitude) and 7e-4 v (position) in zeta3, 4e-3 v and
5e-4 v in d^; it grows with h^2 and w0^3 (at w0 = 400 rad/s and 1 ms, zeta3 is unusable).

Code: :func:`eso_do_rhs` is x', written once with its equation numbers and the per-channel
law :func:`eso_lf`; the stepper runs it fused with the RK4 step (:mod:`components.fusion`), so
the constants it reads (-mu, pi, -pi, -k3, -L) are plain values computed at set-up.
"""
from __future__ import annotations

import cmath
import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass

from .airframe import AirframeParams, b_constants, thrust_direction, wrap_angle
from .block import Block, Signal
from .inlining import inline
from .parameters import ParameterError, param
from .plant import CHANNELS

#: The equations implemented (the module docstring), for the FMU documentation page.
EQUATIONS = __doc__

#: Names of the 24 states: zeta1, zeta2, zeta3 and the DO's n, each per channel.
STATE_NAMES = tuple(f"{group}_{c}" for group in ("zeta1", "zeta2", "zeta3", "n") for c in CHANNELS)

_ANGLE = ("rad", "rad", "rad", "m", "m", "m")
_RATE = ("rad/s", "rad/s", "rad/s", "m/s", "m/s", "m/s")
_ACCEL = ("rad/s2", "rad/s2", "rad/s2", "m/s2", "m/s2", "m/s2")
_PI = math.pi


@dataclass(frozen=True)
class EstimatorParams(AirframeParams):
    """Parameters of the dual observer (defaults: model.md, P = proposed; the paper gives none)."""

    w0_attitude: float = param(40.0, "rad/s", "ESO bandwidth w0 of the phi, theta, psi channels "
                               "(P; 15 with sensor noise)", gt=0.0)
    w0_position: float = param(20.0, "rad/s", "ESO bandwidth w0 of the z, x, y channels (P; 5 with "
                               "sensor noise)", gt=0.0)
    chi1: float = param(0.5, "1", "ESO exponent chi1 of lf in the zeta2 equation (eq. 2)",
                        gt=0.0, lt=1.0)
    chi2: float = param(0.25, "1", "ESO exponent chi2 of lf in the zeta3 equation (eq. 2)",
                        gt=0.0, lt=1.0)
    mu: float = param(0.01, "rad or m", "ESO linear-region half width mu of lf (eq. 2)", gt=0.0)
    eso_c1: float = param(3.0, "1", "ESO gain coefficient: eta1 = eso_c1 w0", gt=0.0)
    eso_c2: float = param(3.0, "1", "ESO gain coefficient: eta2 = eso_c2 w0^2 mu^(1-chi1)", gt=0.0)
    eso_c3: float = param(1.0, "1", "ESO gain coefficient: eta3 = eso_c3 w0^3 mu^(1-chi2)", gt=0.0)
    L_attitude: float = param(10.0, "1/s", "DO gain L of the phi, theta, psi channels (eq. 21, P)",
                              gt=0.0)
    L_position: float = param(5.0, "1/s", "DO gain L of the z, x, y channels (eq. 21, P)", gt=0.0)
    do_enabled: bool = param(True, "-", "disturbance observer on; off gives dhat = 0")
    init_from_measurement: bool = param(True, "-", "start zeta1 at the first measurement "
                                        "(else at 0); zeta2 = zeta3 = 0 and dhat = 0")
    max_step: float = param(0.001, "s", "internal RK4 integration step", gt=0.0)


def _cubic_roots(a: float, b: float, c: float) -> list[complex]:
    """The three roots of ``s^3 + a s^2 + b s + c`` (Cardano's formula in complex arithmetic).

    With s = t - a/3 the cubic is t^3 + p t + q = 0; t = u - p/(3u) where u^3 is a root of
    w^2 + q w - p^3/27 = 0, the one of larger modulus (no cancellation), and u runs over its three
    cube roots. p = q = 0 is the triple root t = 0 (the ESO's default (s + w0)^3 comes close).
    """
    p = b - a * a / 3.0
    q = 2.0 * a ** 3 / 27.0 - a * b / 3.0 + c
    disc = cmath.sqrt(q * q / 4.0 + p ** 3 / 27.0)
    w = max(-q / 2.0 + disc, -q / 2.0 - disc, key=abs)
    if w == 0.0:
        return [complex(-a / 3.0)] * 3
    u0 = w ** (1.0 / 3.0)
    roots = []
    for k in range(3):
        u = u0 * cmath.exp(2j * math.pi * k / 3.0)
        roots.append(u - p / (3.0 * u) - a / 3.0)
    return roots


def _rk4_radius(eigenvalues: Iterable[complex], h: float) -> float:
    """Spectral radius of the RK4 step matrix of ``x' = A x`` with step ``h``.

    It is computed from the eigenvalues of A.

    One classical RK4 step of a linear system is x <- R x with R = p(h A),
    p(z) = 1 + z + z^2/2 + z^3/6 + z^4/24 (the stability polynomial of RK4); a polynomial of A
    has the eigenvalues p(h lambda) for the eigenvalues lambda of A, so the radius is
    max |p(h lambda)| (module documentation, 'Integration').
    """
    def p(z: complex) -> complex:
        return 1.0 + z * (1.0 + z * (0.5 + z * (1.0 / 6.0 + z / 24.0)))
    return max(abs(p(h * lam)) for lam in eigenvalues)


@inline
def eso_lf(e: float, k2: float, nk3: float, eta2: float, eta3: float, chi1: float, chi2: float,
           mu: float, nmu: float) -> tuple[float, float]:
    """The nonlinear gains of eq. (2) for one channel.

    ``(eta2 lf(e, chi1, mu), -eta3 lf(e, chi2, mu))``, where::

        lf(e, chi, mu) = e / mu^(1 - chi)   if |e| <= mu,   |e|^chi sign(e)   otherwise

    so ``(k2 e, -k3 e)`` in the linear region, with ``k2`` = eta2 mu^(chi1-1), ``nk3`` =
    -eta3 mu^(chi2-1) and ``nmu`` = -mu (two comparisons: cheaper than a chained one).
    """
    if nmu <= e and e <= mu:
        f2, f3 = k2 * e, nk3 * e
    elif e > 0.0:
        f2, f3 = eta2 * e ** chi1, -eta3 * e ** chi2
    else:
        f2, f3 = -eta2 * (-e) ** chi1, eta3 * (-e) ** chi2
    return f2, f3


def eso_do_rhs(t: float, x: Sequence[float], held: tuple, constants: tuple
               ) -> tuple[float, ...]:
    """The derivative x' of eqs. (2) and (19)-(21) at the state ``x`` with the inputs held.

    ``held`` (the measurement, lambda T, -lambda T, B_phi, B_theta, B_psi) comes from
    :meth:`Estimator.held_system`, ``constants`` from ``Estimator._held_constants``. Written in the
    form :func:`components.fusion.rk4_fused` fuses with the RK4 step (one return, at the end).
    """
    y_phi, y_theta, y_psi, y_z, y_x, y_y, a, na, B_phi, B_theta, B_psi = held
    (g, b1, b2, b5, b6, b8, attitude, position, mu, nmu, chi1, chi2, pi, npi, nL_att, L_att,
     nL_pos, L_pos, do) = constants
    eta1_a, k2_a, nk3_a, eta2_a, eta3_a = attitude
    eta1_p, k2_p, nk3_p, eta2_p, eta3_p = position
    (z1_phi, z1_theta, z1_psi, z1_z, z1_x, z1_y,
     z2_phi, z2_theta, z2_psi, z2_z, z2_x, z2_y,
     z3_phi, z3_theta, z3_psi, z3_z, z3_x, z3_y,
     n_phi, n_theta, n_psi, n_z, n_x, n_y) = x
    # known-input terms B_z, B_x, B_y at the estimated angles zeta1 (eq. 2)
    ux, uy, cf, ct = thrust_direction(z1_phi, z1_theta, z1_psi)
    B_z = g - a * cf * ct
    B_x = na * ux
    B_y = na * uy
    # ESO errors e = zeta1 - y (psi: wrapped to (-pi, pi])
    e_phi, e_theta, e_psi = z1_phi - y_phi, z1_theta - y_theta, z1_psi - y_psi
    e_z, e_x, e_y = z1_z - y_z, z1_x - y_x, z1_y - y_y
    if e_psi > pi or e_psi <= npi:
        e_psi = wrap_angle(e_psi)
    # f2 = eta2 lf(e, chi1, mu) and d3 = -eta3 lf(e, chi2, mu)
    f2_phi, d3_phi = eso_lf(e_phi, k2_a, nk3_a, eta2_a, eta3_a, chi1, chi2, mu, nmu)
    f2_theta, d3_theta = eso_lf(e_theta, k2_a, nk3_a, eta2_a, eta3_a, chi1, chi2, mu, nmu)
    f2_psi, d3_psi = eso_lf(e_psi, k2_a, nk3_a, eta2_a, eta3_a, chi1, chi2, mu, nmu)
    f2_z, d3_z = eso_lf(e_z, k2_p, nk3_p, eta2_p, eta3_p, chi1, chi2, mu, nmu)
    f2_x, d3_x = eso_lf(e_x, k2_p, nk3_p, eta2_p, eta3_p, chi1, chi2, mu, nmu)
    f2_y, d3_y = eso_lf(e_y, k2_p, nk3_p, eta2_p, eta3_p, chi1, chi2, mu, nmu)
    # ESO (eq. 2): zeta1' = zeta2 - eta1 e, zeta2' = zeta3 - eta2 lf + B,
    # zeta3' = -eta3 lf
    d1_phi, d2_phi = z2_phi - eta1_a * e_phi, z3_phi - f2_phi + B_phi
    d1_theta, d2_theta = z2_theta - eta1_a * e_theta, z3_theta - f2_theta + B_theta
    d1_psi, d2_psi = z2_psi - eta1_a * e_psi, z3_psi - f2_psi + B_psi
    d1_z, d2_z = z2_z - eta1_p * e_z, z3_z - f2_z + B_z
    d1_x, d2_x = z2_x - eta1_p * e_x, z3_x - f2_x + B_x
    d1_y, d2_y = z2_y - eta1_p * e_y, z3_y - f2_y + B_y
    if do:
        # DO (eqs. 19-21): n' = -L (n + L v + F), v = zeta2, F = B plus the gyroscopic
        # terms at p^, q^, r^ = zeta2 of phi, theta, psi
        F_phi = B_phi + (b1 * z2_psi + b2 * z2_phi) * z2_theta
        F_theta = B_theta + b5 * z2_phi * z2_psi - b6 * (z2_phi * z2_phi - z2_psi * z2_psi)
        F_psi = B_psi + (b8 * z2_phi - b2 * z2_psi) * z2_theta
        dn_phi = nL_att * (n_phi + L_att * z2_phi + F_phi)
        dn_theta = nL_att * (n_theta + L_att * z2_theta + F_theta)
        dn_psi = nL_att * (n_psi + L_att * z2_psi + F_psi)
        dn_z = nL_pos * (n_z + L_pos * z2_z + B_z)
        dn_x = nL_pos * (n_x + L_pos * z2_x + B_x)
        dn_y = nL_pos * (n_y + L_pos * z2_y + B_y)
    else:                    # the DO off: n stays
        dn_phi = dn_theta = dn_psi = dn_z = dn_x = dn_y = 0.0
    return (d1_phi, d1_theta, d1_psi, d1_z, d1_x, d1_y,
            d2_phi, d2_theta, d2_psi, d2_z, d2_x, d2_y,
            d3_phi, d3_theta, d3_psi, d3_z, d3_x, d3_y,
            dn_phi, dn_theta, dn_psi, dn_z, dn_x, dn_y)


class Estimator(Block):
    """ESO (eq. 2) plus DO (eqs. 19-21), six channels each (model.md; see module doc)."""

    model_name = "BiplaneEstimator"
    Params = EstimatorParams
    inputs = (
        Signal("meas", 6, "", "measured phi, theta, psi (rad), z, x, y (m)", labels=CHANNELS,
               units=_ANGLE),
        Signal("applied", 4, "", "applied (saturated) thrust T (N) and moments L, M, N (N.m)",
               start=(117.6, 0.0, 0.0, 0.0), labels=("T", "L", "M", "N"),
               units=("N", "N.m", "N.m", "N.m")),
        Signal("inv_mass", 1, "1/kg", "inverse mass lambda = 1/m (lambda-hat of the adaptive "
               "controllers)", start=1.0 / 12.0, gt=0.0),
    )
    outputs = (
        Signal("zeta1", 6, "", "ESO estimate of phi, theta, psi (rad), z, x, y (m); psi unwrapped",
               labels=CHANNELS, units=_ANGLE),
        Signal("zeta2", 6, "", "ESO estimate of the rates p, q, r (rad/s) and zdot, xdot, ydot "
               "(m/s)", labels=CHANNELS, units=_RATE),
        Signal("zeta3", 6, "", "ESO extended state: total unknown acceleration per channel "
               "(rad/s2, m/s2)", labels=CHANNELS, units=_ACCEL),
        Signal("dhat", 6, "", "DO disturbance estimate d^ of eq. (1) (rad/s2, m/s2); 0 when the DO "
               "is off", labels=CHANNELS, units=_ACCEL),
    )
    state_names = STATE_NAMES
    direct_feedthrough = False   # outputs are the state (and n + L zeta2)
    equations = EQUATIONS

    def setup(self) -> None:
        """Derive the b constants, the observer's gains and its held constants."""
        p = self.p
        try:
            self.b = b_constants(p.Ixx, p.Iyy, p.Izz, p.Ixz)
        except ValueError as exc:
            raise ParameterError(f"{self.model_name}: parameters 'Ixx', 'Izz', 'Ixz': "
                                 f"{exc}") from None
        self.max_step = p.max_step
        mu, chi1, chi2 = p.mu, p.chi1, p.chi2
        # per channel: (eta1, eta2, eta3, eta2 mu^(chi1-1), eta3 mu^(chi2-1))
        gains = []
        for group, w0 in (("attitude", p.w0_attitude), ("position", p.w0_position)):
            eta1 = p.eso_c1 * w0
            eta2 = p.eso_c2 * w0 ** 2 * mu ** (1.0 - chi1)
            eta3 = p.eso_c3 * w0 ** 3 * mu ** (1.0 - chi2)
            k2, k3 = eta2 * mu ** (chi1 - 1.0), eta3 * mu ** (chi2 - 1.0)
            if not eta1 * k2 > k3:
                raise ParameterError(
                    f"{self.model_name}: ESO stability condition eta1 eta2 mu^(chi1-1) > "
                    f"eta3 mu^(chi2-1) violated in the {group} channels ({eta1 * k2!r} <= {k3!r}); "
                    f"with eta1 = eso_c1 w0, eta2 = eso_c2 w0^2 mu^(1-chi1), eta3 = eso_c3 w0^3 "
                    f"mu^(1-chi2) it requires eso_c1 * eso_c2 > eso_c3 (got eso_c1 = {p.eso_c1!r}, "
                    f"eso_c2 = {p.eso_c2!r}, eso_c3 = {p.eso_c3!r}; w0_{group} = {w0!r})")
            # the linear ESO's error matrix [[-eta1, 1, 0], [-k2, 0, 1], [-k3, 0, 0]] has the
            # characteristic polynomial s^3 + eta1 s^2 + k2 s + k3
            rho = _rk4_radius(_cubic_roots(eta1, k2, k3), p.max_step)
            if not rho < 1.0:
                raise ParameterError(
                    f"{self.model_name}: parameter 'max_step' = {p.max_step!r} s makes the RK4 "
                    f"integration of the {group} ESO unstable (step-matrix spectral radius "
                    f"{rho:.4g} >= 1 with w0_{group} = {w0!r} rad/s); expected a smaller step "
                    f"(about max_step * w0 < 2.7 at the default gains)")
            gains += [(eta1, eta2, eta3, k2, k3)] * 3
        for name in ("L_attitude", "L_position"):
            rho = _rk4_radius([-getattr(p, name)], p.max_step)
            if not rho < 1.0:
                raise ParameterError(
                    f"{self.model_name}: parameter 'max_step' = {p.max_step!r} s makes the RK4 "
                    f"integration of the DO unstable with {name} = {getattr(p, name)!r} 1/s; "
                    f"expected max_step * {name} < 2.78")
        self.gains = tuple(gains)
        self._b_inputs = (self.b.b3, self.b.b4, self.b.b7, self.b.b9)   # what held_system reads
        self.L = (p.L_attitude,) * 3 + (p.L_position,) * 3
        self._do = bool(p.do_enabled)
        # what eso_do_rhs reads besides the held inputs: g, b1, b2, b5, b6, b8, per group
        # (attitude, position) eta1, k2, -k3, eta2, eta3, then mu and -mu, chi1, chi2, pi and
        # -pi (the bounds of the wrapped psi error), -L and L (attitude, position), the DO
        # switch
        b = self.b
        self._held_constants = (
            p.g, b.b1, b.b2, b.b5, b.b6, b.b8,
            *((eta1, k2, -k3, eta2, eta3) for eta1, eta2, eta3, k2, k3 in (gains[0], gains[3])),
            mu, -mu, chi1, chi2, _PI, -_PI, -p.L_attitude, p.L_attitude, -p.L_position,
            p.L_position, self._do)
        # at Ixz = 0, b2 = b6 = 0: the fused step leaves their products out
        self.zero_constants = frozenset(n for n in ("b2", "b6") if getattr(b, n) == 0.0)

    def initialize(self, t: float, x: list[float], u: Sequence[float]) -> list[float]:
        """zeta1 = first measurement (``init_from_measurement``), zeta2 = zeta3 = 0, dhat = 0."""
        x = list(x)
        if self.p.init_from_measurement:
            x[0:6] = [float(v) for v in u[0:6]]
        x[6:18] = [0.0] * 12
        L = self.L
        x[18:24] = [-L[i] * x[6 + i] for i in range(6)]   # n = -L zeta2, so dhat = 0
        return x

    # -- the model -----------------------------------------------------------------------------
    def held_system(self, u: Sequence[float]) -> tuple[Callable[..., tuple[float, ...]],
                                                       tuple[tuple, tuple]]:
        """The derivative x' = :func:`eso_do_rhs` (eqs. 2 and 19-21) with the inputs ``u`` held.

        The measurement, lambda T and the known-input terms B_phi, B_theta, B_psi (moments only) are
        computed once, here.
        """
        y_phi, y_theta, y_psi, y_z, y_x, y_y, T, Lm, M, Nm, lam = u
        if not lam > 0.0:
            raise ValueError(f"{self.model_name}: input 'inv_mass' = {lam!r} 1/kg; expected a "
                             f"value > 0")
        b3, b4, b7, b9 = self._b_inputs
        a = lam * T
        # the measurement, lambda T (and its negative) and the known-input terms B_i of the
        # attitude channels (eq. 2): the held moments only
        held = (y_phi, y_theta, y_psi, y_z, y_x, y_y, a, -a,
                b3 * Lm + b4 * Nm, b7 * M, b4 * Lm + b9 * Nm)
        return eso_do_rhs, (held, self._held_constants)

    def output(self, t: float, x: Sequence[float], u: Sequence[float]) -> list[float]:
        """The estimates zeta1, zeta2, zeta3 and the disturbance estimates d^ (eq. 21)."""
        if not self._do:
            return [*x[0:18], 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        # zeta1, zeta2, zeta3 and d^ = n + L zeta2 (eq. 21)
        (z1_phi, z1_theta, z1_psi, z1_z, z1_x, z1_y, z2_phi, z2_theta, z2_psi, z2_z, z2_x, z2_y,
         z3_phi, z3_theta, z3_psi, z3_z, z3_x, z3_y, n_phi, n_theta, n_psi, n_z, n_x, n_y) = x
        L_att, L_pos = self.L[0], self.L[3]
        return [z1_phi, z1_theta, z1_psi, z1_z, z1_x, z1_y, z2_phi, z2_theta, z2_psi, z2_z, z2_x,
                z2_y, z3_phi, z3_theta, z3_psi, z3_z, z3_x, z3_y,
                n_phi + L_att * z2_phi, n_theta + L_att * z2_theta, n_psi + L_att * z2_psi,
                n_z + L_pos * z2_z, n_x + L_pos * z2_x, n_y + L_pos * z2_y]
