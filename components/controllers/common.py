"""What the five controllers share.

Parameters, sig^a and sat, the two scalar error laws, the desired attitude of the position loop and
the command filter on it.

Every controller channel (phi, theta, psi, z, x, y) is a double integrator in its tracking error
``e`` (estimate minus reference, eqs. 25-40)::

    e'' = F_i + u_i + d_i - r_i''

with ``F_i`` the known dynamics, ``u_i`` the control term and ``r_i`` the reference. Both laws of
the paper choose ``u_i = r_i'' - F_i - d^_i - v_i`` so that ``e'' = -v_i`` (with d^ = d), and
differ only in the stabilising term ``v_i``:

* backstepping, BSC (eqs. 23-30), with the gains ``k_a = k_odd``, ``k_b = k_even``::

      e_b = e' + k_a e                    (the paper's e2, e4, ..., e12)
      v   = e + k_b e_b + k_a e'          so that  e_b' = -e - k_b e_b

* integral terminal sliding mode, ITSMC (eqs. 31-40; exponents corrected as in model.md)::

      S  = e' + I,   I' = w sig^a1(e') + tau sig^a2(e),   a1 = b/a,  a2 = b/(2a - b)
      v  = w sig^a1(e') + tau sig^a2(e) + nabla S + eps sat(S/Phi)
                                          so that  S' = -nabla S - eps sat(S/Phi)   (32)

  with ``sig^a(e) = |e|^a sign(e)`` and the sign of the reaching law (32) replaced by the boundary
  layer ``sat(S/Phi)``. The printed exponents b/(2a-1), b/(2a+b) and b/(2a-b) are one exponent,
  a2 = b/(2a-b) = a1/(2 - a1) (the homogeneity condition); 0 < b/a < 1.

The adaptive laws (46), (53) use ``e_b`` (BSC) or ``S`` (ITSMC) as their error signal ``sigma``.

Each law is one scalar function marked :func:`components.inlining.inline` (one channel, plain
floats): the controllers' derivatives and outputs call them, and the generated code
(:mod:`components.fusion`, :func:`components.inlining.inlined`) has their bodies in place of
the calls.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from ..airframe import AirframeParams, LimitParams
from ..inlining import inline
from ..parameters import ParameterError, param


# -- parameters ---------------------------------------------------------------------------------
@dataclass(frozen=True)
class ControllerCommonParams(LimitParams, AirframeParams):
    """Parameters every controller has.

    Inertia and g (Table 1), the command limits (the same defaults as the plant), the tilt limit and
    the command filter on phi_d, theta_d.
    """

    tilt_max: float = param(0.5235987755982988, "rad",
                            "limit of the desired roll and pitch: the asin arguments are clipped "
                            "to +-sin(tilt_max) (30 deg, P)", gt=0.0, lt=0.5 * math.pi)
    filter_w: float = param(20.0, "rad/s", "natural frequency of the second-order command filter "
                            "on phi_d, theta_d (P)", gt=0.0)
    filter_zeta: float = param(1.0, "1", "damping ratio of the command filter on phi_d, theta_d "
                               "(P)", gt=0.0)


@dataclass(frozen=True)
class NominalMassParams:
    """The mass a non-adaptive controller assumes."""

    mass: float = param(12.0, "kg", "nominal vehicle mass m used by the control law (Table 1)",
                        gt=0.0)


# -- elementary functions -----------------------------------------------------------------------
@inline
def sig(e: float, a: float) -> float:
    """``sig^a(e) = |e|^a sign(e)`` (eq. 31), with ``sig^a(0) = 0``."""
    return math.copysign(abs(e) ** a, e)


@inline
def sat(s: float) -> float:
    """``s`` limited to [-1, 1]: the boundary-layer replacement of sign(s) in (32)."""
    return -1.0 if s < -1.0 else 1.0 if s > 1.0 else s


def check_ratio(owner: str, a_name: str, a: float, b_name: str, b: float) -> None:
    """Raise :class:`ParameterError` unless 0 < b/a < 1 (eq. 32), naming both parameters."""
    if not (a > 0.0 and 0.0 < b / a < 1.0):
        raise ParameterError(f"{owner}: parameters '{a_name}' = {a!r} and '{b_name}' = {b!r} give "
                             f"{b_name}/{a_name} = {b / a if a else float('inf')!r}; expected "
                             f"0 < {b_name}/{a_name} < 1 (eq. 32)")


# -- the two scalar error laws (one channel) ------------------------------------------------------
@inline
def bsc_term(e: float, ed: float, ka: float, kb: float) -> tuple[float, float]:
    """``(v, e_b)`` of the backstepping law for one channel (module doc).

    ``e_b = e' + k_a e``, ``v = e + k_b e_b + k_a e'``, for the error ``e``, its rate ``ed`` and the
    channel's odd and even gains ``ka``, ``kb``.
    """
    eb = ed + ka * e
    return e + kb * eb + ka * ed, eb


@inline
def itsmc_integrand(e: float, ed: float, w: float, tau: float, a1: float, a2: float) -> float:
    """``I' = w sig^a1(e') + tau sig^a2(e)`` of the ITSMC law for one channel (eq. 31)."""
    s1 = sig(ed, a1)
    s2 = sig(e, a2)
    return w * s1 + tau * s2


@inline
def itsmc_term(ed: float, i: float, di: float, nabla: float, eps: float, inv_phi: float
               ) -> tuple[float, float]:
    """``(v, S)`` of the ITSMC law for one channel (eq. 32, module doc).

    ``S = e' + I`` and ``v = I' + nabla S + eps sat(S/Phi)``, for the error rate ``ed``, the
    integral ``i``, its integrand ``di`` (:func:`itsmc_integrand`) and ``inv_phi`` = 1/Phi.
    """
    s = ed + i
    q = sat(s * inv_phi)
    return di + nabla * s + eps * q, s


# -- desired attitude and the command filter -------------------------------------------------------
@inline
def desired_roll_pitch(ux: float, uy: float, sp: float, cp: float, s_max: float
                       ) -> tuple[float, float, bool]:
    """Desired roll and pitch (rad) that point the thrust along (Ux, Uy) at the heading psi_d.

    ``sp, cp`` are s(psi_d), c(psi_d).

    Inverts Ux = s(phi)s(psi) + c(phi)s(theta)c(psi), Uy = c(phi)s(theta)s(psi) - s(phi)c(psi)::

        phi_d   = asin(Ux s(psi_d) - Uy c(psi_d))
        theta_d = asin((Ux c(psi_d) + Uy s(psi_d)) / c(phi_d))

    with both asin arguments clipped to +-s_max = +-sin(tilt_max). Returns
    ``(phi_d, theta_d, clipped)``.
    """
    clipped = False
    a = ux * sp - uy * cp
    if a > s_max:
        a, clipped = s_max, True
    elif a < -s_max:
        a, clipped = -s_max, True
    phi_d = math.asin(a)
    b = (ux * cp + uy * sp) / math.cos(phi_d)
    if b > s_max:
        b, clipped = s_max, True
    elif b < -s_max:
        b, clipped = -s_max, True
    theta_d = math.asin(b)
    return phi_d, theta_d, clipped


@inline
def filter_accel(target: float, value: float, rate: float, w2: float, c1: float) -> float:
    """Second derivative of the command filter ``y'' = w^2 (target - y) - 2 zeta w y'``.

    ``w2`` is w^2 and ``c1`` is 2 zeta w.
    """
    return w2 * (target - value) - c1 * rate
