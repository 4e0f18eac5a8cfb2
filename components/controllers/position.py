"""Position laws (channels z, x, y): BSC (28-30), ITSMC (35, 39, 40), ABSC (46-48), AHC (53-56).

Each law is one of the scalar error laws of :mod:`.common` (``BSCPosition``: backstepping with
k7..k12; ``ITSMCPosition``: ITSMC with the ``pos_*`` gains) turned into a thrust and a thrust
direction by :func:`thrust_command`, with ``mu`` the mass the law assumes::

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

from ..parameters import param
from .common import BSCChannels, ITSMCChannels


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
    """ITSMC gains of the position loop, one set for z, x, y (eqs. 31-35, 39, 40; for the AHC,
    a, b are the paper's c, d of eq. 49)."""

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


class BSCPosition(BSCChannels):
    """Backstepping position law (28)-(30): channels z, x, y with (k7, k8), (k9, k10),
    (k11, k12)."""

    def __init__(self, p):
        super().__init__((p.k7, p.k9, p.k11), (p.k8, p.k10, p.k12))


class ITSMCPosition(ITSMCChannels):
    """ITSMC position law (35), (39), (40): integrals I_z, I_x, I_y with the ``pos_*`` gains."""

    state_names = ("I_z", "I_x", "I_y")

    def __init__(self, p):
        super().__init__(p.pos_a, p.pos_b, p.pos_w, p.pos_tau, p.pos_nabla, p.pos_eps, p.pos_Phi,
                         self.state_names)


def thrust_command(v_z: float, v_x: float, v_y: float, d_z: float, d_x: float, d_y: float,
                   acc_z: float, acc_x: float, acc_y: float, inv_mass: float, cc: float, g: float,
                   thrust_min: float, thrust_max: float
                   ) -> tuple[float, float, float, bool]:
    """``(T, Ux, Uy, saturated)`` from the stabilising terms ``v`` (module doc).

    ``inv_mass`` is 1/mu (1/kg), ``cc`` = c(phi^)c(theta^); T is clipped to
    [thrust_min, thrust_max] and ``saturated`` tells whether the clip was active.
    """
    a_z = g + d_z - acc_z + v_z
    t_raw = a_z / (inv_mass * cc) if cc > 0.0 else thrust_min
    thrust = thrust_min if t_raw < thrust_min else thrust_max if t_raw > thrust_max else t_raw
    if thrust > 0.0:
        k = 1.0 / (inv_mass * thrust)
        return thrust, k * (d_x - acc_x + v_x), k * (d_y - acc_y + v_y), thrust != t_raw
    return thrust, 0.0, 0.0, thrust != t_raw


def adaptive_rate(p, lam: float, sigma, thrust: float, cc: float, ux: float, uy: float) -> float:
    """lambda^' of (46) / (53) with the projection onto [lambda_min, lambda_max] (module doc)."""
    rate = -p.delta * thrust * (sigma[0] * cc + sigma[1] * ux + sigma[2] * uy)
    if (rate > 0.0 and lam >= p.lambda_max) or (rate < 0.0 and lam <= p.lambda_min):
        return 0.0
    return rate
