"""Position laws (channels z, x, y): BSC (28-30), ITSMC (35, 39, 40), ABSC (46-48), AHC (53-56).

Each law is one of the scalar error laws of :mod:`.common` per channel (:func:`bsc_position`:
backstepping with k7..k12; :func:`itsmc_position`: ITSMC with the ``pos_*`` gains) turned into
a thrust and a thrust direction by :func:`thrust_command`, with ``mu`` the mass the law
assumes::

    A_z = g + d^_z - z_d'' + v_z       T  = mu A_z / (c(phi^) c(theta^))   clipped to the limits
    A_x =     d^_x - x_d'' + v_x       Ux = mu A_x / T
    A_y =     d^_y - y_d'' + v_y       Uy = mu A_y / T

For BSC, ``v = e + k_even e_even + k_odd e'`` gives (28)-(30), corrected: (28) prints d^_x for
d^_z and a spurious "- k7 e7'" that cancels the real term. For ITSMC, ``v = V`` gives (35), (39),
(40), corrected: (35) drops the "c" of c(phi); (39)-(40) print T/m for m/T.

Non-adaptive (BSC, ITSMC, HC): mu = the parameter ``mass``. Adaptive (ABSC, AHC), lambda^ = 1/mu::

    lambda^' = -delta (sigma_z T c(phi^)c(theta^) + sigma_x T Ux + sigma_y T Uy)

with sigma = (e8, e10, e12) for ABSC (46) and sigma = (S_z, S_x, S_y) for AHC (53; the paper
prints c(theta)c(theta)), i.e. T = A_z / (lambda^ c c) and Ux = A_x / (lambda^ T) (47-48 and
54-56, whose printed forms are duplicated or garbled). lambda^ is projected onto
[lambda_min, lambda_max]: the derivative is zeroed where it pushes outward at a bound and the
state is clipped after each integration step.

Where c(phi^)c(theta^) <= 0 (inverted) the thrust command is the lower limit; where T <= 0 the
thrust direction is undefined and Ux = Uy = 0 (level) is demanded.
"""
from __future__ import annotations

from dataclasses import dataclass

from ..inlining import inline
from ..parameters import param
from .common import desired_roll_pitch, itsmc_term


@dataclass(frozen=True)
class BSCPositionGains:
    """Backstepping gains of the position loop (eqs. 28-30)."""

    k7: float = param(2.0, "1/s", "BSC altitude gain k7 (e8 = e7' + k7 e7, eq. 28) (P)", gt=0.0)
    k8: float = param(2.0, "1/s", "BSC altitude gain k8 (eq. 28) (P)", gt=0.0)
    k9: float = param(1.5, "1/s", "BSC x gain k9 (e10 = e9' + k9 e9, eq. 29) (P)", gt=0.0)
    k10: float = param(1.5, "1/s", "BSC x gain k10 (eq. 29) (P)", gt=0.0)
    k11: float = param(1.5, "1/s", "BSC y gain k11 (e12 = e11' + k11 e11, eq. 30) (P)", gt=0.0)
    k12: float = param(1.5, "1/s", "BSC y gain k12 (eq. 30) (P)", gt=0.0)


@dataclass(frozen=True)
class ITSMCPositionGains:
    """ITSMC gains of the position loop, one set for z, x, y (eqs. 31-35, 39, 40).

    For the AHC, a, b are the paper's c, d of eq. 49.
    """

    pos_a: float = param(5.0, "1", "ITSMC position exponent constant a (a1 = b/a, "
                         "a2 = b/(2a - b), eq. 31) (P)", gt=0.0)
    pos_b: float = param(4.0, "1", "ITSMC position exponent constant b, 0 < b/a < 1 (eq. 31) (P)",
                         gt=0.0)
    pos_w: float = param(3.0, "1", "ITSMC position integral gain omega on sig^a1(e') (eq. 31) "
                         "(P)", gt=0.0)
    pos_tau: float = param(2.0, "1", "ITSMC position integral gain tau on sig^a2(e) (eq. 31) (P)",
                           gt=0.0)
    pos_nabla: float = param(1.5, "1/s", "ITSMC position reaching-law gain nabla (eq. 32) (P)",
                             gt=0.0)
    pos_eps: float = param(0.05, "m/s2", "ITSMC position reaching-law gain eps (eq. 32) (P)",
                           ge=0.0)
    pos_Phi: float = param(0.05, "m/s", "ITSMC position boundary layer Phi of sat(S/Phi) (P)",
                           gt=0.0)


@dataclass(frozen=True)
class AdaptiveParams:
    """Adaptive law of the inverse mass lambda = 1/m (eqs. 46, 53)."""

    delta: float = param(1e-3, "s2/(kg2.m2)", "adaptation gain delta_b (ABSC, eq. 46) or delta_h "
                         "(AHC, eq. 53) (P)", gt=0.0)
    lambda0: float = param(1.0 / 12.0, "1/kg", "initial estimate lambda^(0) of 1/m (P)", gt=0.0)
    lambda_min: float = param(1.0 / 40.0, "1/kg", "lower projection bound of lambda^ (P)", gt=0.0)
    lambda_max: float = param(1.0 / 5.0, "1/kg", "upper projection bound of lambda^ (P)", gt=0.0)


@inline
def thrust_command(a_z: float, a_x: float, a_y: float, lam: float, cc: float, t_min: float,
                   t_max: float) -> tuple[float, float, float, bool]:
    """``(T, Ux, Uy, clipped)`` from ``A_z, A_x, A_y`` (module doc).

    ``lam`` is 1/mu (1/kg), ``cc`` = c(phi^)c(theta^); T is clipped to [t_min, t_max] and
    ``clipped`` tells whether the clip was active.
    """
    t_raw = a_z / (lam * cc) if cc > 0.0 else t_min
    thrust = t_min if t_raw < t_min else t_max if t_raw > t_max else t_raw
    if thrust > 0.0:
        k = 1.0 / (lam * thrust)
        ux = k * a_x
        uy = k * a_y
    else:
        ux = uy = 0.0
    return thrust, ux, uy, thrust != t_raw


@inline
def itsmc_position(i_z: float, i_x: float, i_y: float, lam: float, held: tuple,
                   constants: tuple) -> tuple:
    """The ITSMC position law (35), (39), (40) at the integrals ``i_z, i_x, i_y`` and lambda^.

    It returns ``(T, Ux, Uy, phi_d, theta_d, S_z, S_x, S_y, I'_z, I'_x, I'_y)`` at lambda^ ``lam``:
    the raw desired attitude and the integrands frozen while T (I_z) or the tilt (I_x, I_y) is
    clipped.

    ``held``: the input parts of A_z, A_x, A_y (g + d^_z - z_d'', d^_x - x_d'', d^_y - y_d''),
    c(phi^)c(theta^), s(psi_d), c(psi_d), the error rates e' and the integrands I' of z, x, y;
    ``constants``: t_min, t_max, sin(tilt_max), nabla, eps, 1/Phi.
    """
    a_z0, a_x0, a_y0, cc, sp, cp, ed_z, ed_x, ed_y, di_z, di_x, di_y = held
    t_min, t_max, s_max, nabla, eps, inv_phi = constants
    v_z, s_z = itsmc_term(ed_z, i_z, di_z, nabla, eps, inv_phi)
    v_x, s_x = itsmc_term(ed_x, i_x, di_x, nabla, eps, inv_phi)
    v_y, s_y = itsmc_term(ed_y, i_y, di_y, nabla, eps, inv_phi)
    thrust, ux, uy, t_clipped = thrust_command(a_z0 + v_z, a_x0 + v_x, a_y0 + v_y, lam, cc,
                                               t_min, t_max)
    phi_d, theta_d, tilt_clipped = desired_roll_pitch(ux, uy, sp, cp, s_max)
    d_z = 0.0 if t_clipped else di_z
    if tilt_clipped or thrust <= 0.0:
        d_x = d_y = 0.0
    else:
        d_x, d_y = di_x, di_y
    return thrust, ux, uy, phi_d, theta_d, s_z, s_x, s_y, d_z, d_x, d_y


@inline
def bsc_position(lam: float, held: tuple, constants: tuple) -> tuple:
    """The BSC position law (28)-(30) (ABSC: (46)-(48)) at lambda^ ``lam``.

    It returns ``(T, Ux, Uy, phi_d, theta_d, e_b_z, e_b_x, e_b_y)``.

    ``held``: the input parts of A_z, A_x, A_y (as :func:`itsmc_position`), c(phi^)c(theta^),
    s(psi_d), c(psi_d), v and e_b of z, x, y (:func:`.common.bsc_term` of the inputs);
    ``constants``: t_min, t_max, sin(tilt_max).
    """
    a_z0, a_x0, a_y0, cc, sp, cp, v_z, v_x, v_y, eb_z, eb_x, eb_y = held
    t_min, t_max, s_max = constants
    thrust, ux, uy, _ = thrust_command(a_z0 + v_z, a_x0 + v_x, a_y0 + v_y, lam, cc, t_min,
                                       t_max)
    phi_d, theta_d, _ = desired_roll_pitch(ux, uy, sp, cp, s_max)
    return thrust, ux, uy, phi_d, theta_d, eb_z, eb_x, eb_y


@inline
def adaptive_rate(lam: float, sigma_z: float, sigma_x: float, sigma_y: float, thrust: float,
                  cc: float, ux: float, uy: float, constants: tuple) -> float:
    """The rate lambda^' of (46) / (53) with the projection onto [lambda_min, lambda_max].

    The projection is in the module documentation; ``constants``: -delta, lambda_min, lambda_max.
    """
    ndelta, lam_min, lam_max = constants
    rate = ndelta * thrust * (sigma_z * cc + sigma_x * ux + sigma_y * uy)
    if (rate > 0.0 and lam >= lam_max) or (rate < 0.0 and lam <= lam_min):
        rate = 0.0
    return rate
