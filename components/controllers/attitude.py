"""Attitude laws (channels phi, theta, psi): BSC (25-27) and ITSMC (36-38).

Each law is one of the scalar error laws of :mod:`.common` per channel (:func:`bsc_attitude`:
backstepping with k1..k6; :func:`itsmc_attitude`: ITSMC with the ``att_*`` gains) turned into
body moments by :func:`moment_command`. With p^, q^, r^ = zeta2_phi, zeta2_theta, zeta2_psi and
the known dynamics of eq. (1)::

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

from dataclasses import dataclass

from ..airframe import solve_roll_yaw
from ..inlining import inline
from ..parameters import param
from .common import bsc_term, itsmc_integrand, itsmc_term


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


@inline
def moment_command(v_phi: float, v_theta: float, v_psi: float, p: float, q: float, r: float,
                   d_phi: float, d_theta: float, d_psi: float, phi_dd: float, theta_dd: float,
                   psi_dd: float, b: tuple, limits: tuple
                   ) -> tuple[float, float, float, bool, bool, bool]:
    """The moments ``(L, M, N, L_clipped, M_clipped, N_clipped)`` (N m) and their clip flags.

    They come from the stabilising terms ``v`` (module doc) at the rates p^, q^, r^, the disturbance
    estimates d^ and the desired accelerations; ``b`` = (b1, .., b9, b3 b9 - b4^2), ``limits`` =
    torque_max. Each moment is clipped to +-torque_max and the flags tell which clip was active.
    """
    b1, b2, b3, b4, b5, b6, b7, b8, b9, det = b
    l_max, m_max, n_max = limits
    rhs_phi = phi_dd - (b1 * r + b2 * p) * q - d_phi - v_phi
    rhs_theta = theta_dd - (b5 * p * r - b6 * (p * p - r * r)) - d_theta - v_theta
    rhs_psi = psi_dd - (b8 * p - b2 * r) * q - d_psi - v_psi
    l_raw, n_raw = solve_roll_yaw(rhs_phi, rhs_psi, b3, b4, b9, det)
    m_raw = rhs_theta / b7
    L = -l_max if l_raw < -l_max else l_max if l_raw > l_max else l_raw
    M = -m_max if m_raw < -m_max else m_max if m_raw > m_max else m_raw
    N = -n_max if n_raw < -n_max else n_max if n_raw > n_max else n_raw
    return L, M, N, L != l_raw, M != m_raw, N != n_raw


@inline
def bsc_attitude(phi_d: float, phi_fd: float, theta_d: float, theta_fd: float,
                 phi_fdd: float, theta_fdd: float, held: tuple, constants: tuple
                 ) -> tuple[float, float, float]:
    """``(L, M, N)`` of the BSC attitude law (25)-(27).

    At the command filter's state (phi_d, phi_d', theta_d, theta_d') and accelerations.

    ``held``: phi^, theta^, e_psi = wrap(psi^ - psi_d), p^, q^, r^, e_psi', d^_phi, d^_theta,
    d^_psi, psi_d''; ``constants``: k1, k3, k5, k2, k4, k6, ``b`` and ``limits`` of
    :func:`moment_command`.
    """
    phi_hat, theta_hat, e_psi, p, q, r, ed_psi, d_phi, d_theta, d_psi, psi_dd = held
    ka_phi, ka_theta, ka_psi, kb_phi, kb_theta, kb_psi, b, limits = constants
    v_phi, _ = bsc_term(phi_hat - phi_d, p - phi_fd, ka_phi, kb_phi)
    v_theta, _ = bsc_term(theta_hat - theta_d, q - theta_fd, ka_theta, kb_theta)
    v_psi, _ = bsc_term(e_psi, ed_psi, ka_psi, kb_psi)
    L, M, N, _, _, _ = moment_command(v_phi, v_theta, v_psi, p, q, r, d_phi, d_theta, d_psi,
                                      phi_fdd, theta_fdd, psi_dd, b, limits)
    return L, M, N


@inline
def itsmc_attitude(phi_d: float, phi_fd: float, theta_d: float, theta_fd: float,
                   phi_fdd: float, theta_fdd: float, i_phi: float, i_theta: float, i_psi: float,
                   held: tuple, constants: tuple) -> tuple:
    """``(L, M, N, I'_phi, I'_theta, I'_psi)`` of the ITSMC attitude law (36)-(38).

    At the command filter's state and accelerations and the integrals, each integrand frozen while
    its moment is clipped; ``held`` as :func:`bsc_attitude`, ``constants``: w, tau, a1, a2, nabla,
    eps, 1/Phi, ``b`` and ``limits`` of :func:`moment_command`.
    """
    phi_hat, theta_hat, e_psi, p, q, r, ed_psi, d_phi, d_theta, d_psi, psi_dd = held
    w, tau, a1, a2, nabla, eps, inv_phi, b, limits = constants
    e_phi, ed_phi = phi_hat - phi_d, p - phi_fd
    e_theta, ed_theta = theta_hat - theta_d, q - theta_fd
    di_phi = itsmc_integrand(e_phi, ed_phi, w, tau, a1, a2)
    di_theta = itsmc_integrand(e_theta, ed_theta, w, tau, a1, a2)
    di_psi = itsmc_integrand(e_psi, ed_psi, w, tau, a1, a2)
    v_phi, _ = itsmc_term(ed_phi, i_phi, di_phi, nabla, eps, inv_phi)
    v_theta, _ = itsmc_term(ed_theta, i_theta, di_theta, nabla, eps, inv_phi)
    v_psi, _ = itsmc_term(ed_psi, i_psi, di_psi, nabla, eps, inv_phi)
    L, M, N, l_clipped, m_clipped, n_clipped = moment_command(
        v_phi, v_theta, v_psi, p, q, r, d_phi, d_theta, d_psi, phi_fdd, theta_fdd, psi_dd, b,
        limits)
    return (L, M, N, 0.0 if l_clipped else di_phi, 0.0 if m_clipped else di_theta,
            0.0 if n_clipped else di_psi)
