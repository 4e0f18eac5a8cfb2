"""Attitude laws (channels phi, theta, psi): BSC (25-27) and ITSMC (36-38).

Each law is one of the scalar error laws of :mod:`.common` (``BSCAttitude``: backstepping with
k1..k6; ``ITSMCAttitude``: ITSMC with the ``att_*`` gains) turned into body moments by
:func:`moment_command`. With p^, q^, r^ = zeta2_phi, zeta2_theta, zeta2_psi and the known
dynamics of eq. (1)::

    F_phi   = (b1 r^ + b2 p^) q^
    F_theta = b5 p^ r^ - b6 (p^2 - r^2)
    F_psi   = (b8 p^ - b2 r^) q^

    b3 L + b4 N = phi_d''   - F_phi   - d^_phi   - v_phi
    b7 M        = theta_d'' - F_theta - d^_theta - v_theta
    b4 L + b9 N = psi_d''   - F_psi   - d^_psi   - v_psi

solved for L, N with [b3 b4; b4 b9] (Ixz != 0 couples them), each moment then clipped to
+-torque_max. For BSC, ``v = e + k_even e_even + k_odd e'`` gives (25)-(27), corrected: (25)
prints x2d'' for phi_d'' and "- b2" for "+ b2". For ITSMC, ``v = V`` gives (36)-(38), whose
printed forms omit nabla S + eps sign(S). The errors are e_phi = phi^ - phi_d, e_theta =
theta^ - theta_d (phi_d, theta_d and their derivatives from the command filter) and
e_psi = wrap(psi^ - psi_d) to (-pi, pi].
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from ..airframe import BConstants, solve_roll_yaw
from ..parameters import param
from .common import BSCChannels, ITSMCChannels


@dataclass(frozen=True)
class BSCAttitudeGains:
    """Backstepping gains of the attitude loop (eqs. 25-27)."""

    k1: float = param(8.0, "1/s", "BSC roll gain k1 (e2 = e1' + k1 e1, eq. 25) (P)", gt=0.0)
    k2: float = param(8.0, "1/s", "BSC roll gain k2 (eq. 25) (P)", gt=0.0)
    k3: float = param(8.0, "1/s", "BSC pitch gain k3 (e4 = e3' + k3 e3, eq. 26) (P)", gt=0.0)
    k4: float = param(8.0, "1/s", "BSC pitch gain k4 (eq. 26) (P)", gt=0.0)
    k5: float = param(4.0, "1/s", "BSC yaw gain k5 (e6 = e5' + k5 e5, eq. 27) (P)", gt=0.0)
    k6: float = param(4.0, "1/s", "BSC yaw gain k6 (eq. 27) (P)", gt=0.0)


@dataclass(frozen=True)
class ITSMCAttitudeGains:
    """ITSMC gains of the attitude loop, one set for phi, theta, psi (eqs. 31, 32, 36-38)."""

    att_a: float = param(5.0, "1", "ITSMC attitude exponent constant a (a1 = b/a, "
                         "a2 = b/(2a - b), eq. 31) (P)", gt=0.0)
    att_b: float = param(4.0, "1", "ITSMC attitude exponent constant b, 0 < b/a < 1 (eq. 31) (P)",
                         gt=0.0)
    att_w: float = param(12.0, "1", "ITSMC attitude integral gain omega on sig^a1(e') (eq. 31) "
                         "(P)", gt=0.0)
    att_tau: float = param(36.0, "1", "ITSMC attitude integral gain tau on sig^a2(e) (eq. 31) (P)",
                           gt=0.0)
    att_nabla: float = param(4.0, "1/s", "ITSMC attitude reaching-law gain nabla (eq. 32) (P)",
                             gt=0.0)
    att_eps: float = param(0.05, "rad/s2", "ITSMC attitude reaching-law gain eps (eq. 32) (P)",
                           ge=0.0)
    att_Phi: float = param(0.05, "rad/s", "ITSMC attitude boundary layer Phi of sat(S/Phi) (P)",
                           gt=0.0)


class BSCAttitude(BSCChannels):
    """Backstepping attitude law (25)-(27): channels phi, theta, psi with (k1, k2), (k3, k4),
    (k5, k6)."""

    def __init__(self, p):
        super().__init__((p.k1, p.k3, p.k5), (p.k2, p.k4, p.k6))


class ITSMCAttitude(ITSMCChannels):
    """ITSMC attitude law (36)-(38): integrals I_phi, I_theta, I_psi with the ``att_*`` gains."""

    state_names = ("I_phi", "I_theta", "I_psi")

    def __init__(self, p):
        super().__init__(p.att_a, p.att_b, p.att_w, p.att_tau, p.att_nabla, p.att_eps, p.att_Phi,
                         self.state_names)


def moment_command(b: BConstants, v: Sequence[float], rates: Sequence[float],
                   d: Sequence[float], ref_dd: Sequence[float], torque_max: Sequence[float]
                   ) -> tuple[float, float, float, bool, bool, bool]:
    """``(L, M, N, L_sat, M_sat, N_sat)`` (N m) from the stabilising terms ``v`` (module doc).

    ``rates`` = (p^, q^, r^), ``d`` = (d^_phi, d^_theta, d^_psi), ``ref_dd`` = (phi_d'', theta_d'',
    psi_d''); each moment is clipped to +-torque_max and the flags tell which clip was active.
    """
    p, q, r = rates[0], rates[1], rates[2]
    rhs_phi = ref_dd[0] - (b.b1 * r + b.b2 * p) * q - d[0] - v[0]
    rhs_theta = ref_dd[1] - (b.b5 * p * r - b.b6 * (p * p - r * r)) - d[1] - v[1]
    rhs_psi = ref_dd[2] - (b.b8 * p - b.b2 * r) * q - d[2] - v[2]
    l_raw, n_raw = solve_roll_yaw(b, rhs_phi, rhs_psi)
    m_raw = rhs_theta / b.b7
    lm, mm, nm = torque_max[0], torque_max[1], torque_max[2]
    L = -lm if l_raw < -lm else lm if l_raw > lm else l_raw
    M = -mm if m_raw < -mm else mm if m_raw > mm else m_raw
    N = -nm if n_raw < -nm else nm if n_raw > nm else n_raw
    return L, M, N, L != l_raw, M != m_raw, N != n_raw
