"""What the five controllers share: parameters, sig^a and sat, the two scalar error laws, the
desired attitude of the position loop and the command filter on it.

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
"""
from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from ..airframe import AirframeParams, LimitParams
from ..parameters import ParameterError, param


# -- parameters ---------------------------------------------------------------------------------
@dataclass(frozen=True)
class ControllerCommonParams(LimitParams, AirframeParams):
    """Parameters every controller has: inertia and g (Table 1), the command limits (the same
    defaults as the plant), the tilt limit and the command filter on phi_d, theta_d."""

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
def sig(e: float, a: float) -> float:
    """``sig^a(e) = |e|^a sign(e)`` (eq. 31), with ``sig^a(0) = 0``."""
    return math.copysign(abs(e) ** a, e)


def sat(s: float) -> float:
    """``s`` limited to [-1, 1]: the boundary-layer replacement of sign(s) in (32)."""
    return -1.0 if s < -1.0 else 1.0 if s > 1.0 else s


def check_ratio(owner: str, a_name: str, a: float, b_name: str, b: float) -> None:
    """Raise :class:`ParameterError` unless 0 < b/a < 1 (eq. 32), naming both parameters."""
    if not (a > 0.0 and 0.0 < b / a < 1.0):
        raise ParameterError(f"{owner}: parameters '{a_name}' = {a!r} and '{b_name}' = {b!r} give "
                             f"{b_name}/{a_name} = {b / a if a else float('inf')!r}; expected "
                             f"0 < {b_name}/{a_name} < 1 (eq. 32)")


# -- the two scalar error laws, each applied to three channels -----------------------------------
class BSCChannels:
    """Backstepping term ``v`` for three channels (eqs. 23-30, see module doc); no states.

    Parameters
    ----------
    ka, kb : sequence of 3 float
        The odd gains (k1, k3, k5 or k7, k9, k11) and even gains (k2, k4, k6 or k8, k10, k12).
    """

    state_names: tuple[str, ...] = ()

    def __init__(self, ka: Sequence[float], kb: Sequence[float]):
        self.ka = tuple(float(k) for k in ka)
        self.kb = tuple(float(k) for k in kb)

    def initial_state(self) -> list[float]:
        return []

    def prepare(self, e: Sequence[float], ed: Sequence[float]
                ) -> tuple[list[float], list[float]]:
        """The part of :meth:`evaluate` that depends on ``e`` and ``ed`` only: here all of it,
        ``(v, sigma)``."""
        (ka0, ka1, ka2), (kb0, kb1, kb2) = self.ka, self.kb
        e0, e1, e2 = e[0], e[1], e[2]
        ed0, ed1, ed2 = ed[0], ed[1], ed[2]
        eb0, eb1, eb2 = ed0 + ka0 * e0, ed1 + ka1 * e1, ed2 + ka2 * e2     # e_b = e' + k_a e
        return ([e0 + kb0 * eb0 + ka0 * ed0, e1 + kb1 * eb1 + ka1 * ed1,
                 e2 + kb2 * eb2 + ka2 * ed2], [eb0, eb1, eb2])

    def stage(self, prepared: tuple[list[float], list[float]], s: Sequence[float]
              ) -> tuple[list[float], list[float], list[float]]:
        """:meth:`evaluate` from :meth:`prepare`'s result and the (no) states ``s``."""
        return prepared[0], prepared[1], []

    def evaluate(self, e: Sequence[float], ed: Sequence[float], s: Sequence[float]
                 ) -> tuple[list[float], list[float], list[float]]:
        """``(v, sigma, s')`` for errors ``e``, their rates ``ed`` and (no) states ``s``;
        ``sigma`` is ``e_b = e' + k_a e``."""
        return self.stage(self.prepare(e, ed), s)


class ITSMCChannels:
    """Integral terminal sliding-mode term ``v`` for three channels with one gain set
    (eqs. 31-40, see module doc); the states are the three integrals ``I``.

    Parameters
    ----------
    a, b, w, tau, nabla, eps, Phi : float
        Exponent constants (a1 = b/a, a2 = b/(2a - b)), the integral gains w (omega) and tau,
        the reaching-law gains nabla and eps, and the boundary-layer width Phi of sat(S/Phi).
    state_names : tuple of 3 str
        Names of the integrals.
    """

    state_names: tuple[str, ...]

    def __init__(self, a: float, b: float, w: float, tau: float, nabla: float, eps: float,
                 Phi: float, state_names: tuple[str, ...]):
        self.a1 = b / a
        self.a2 = b / (2.0 * a - b)
        self.w, self.tau, self.nabla, self.eps, self.inv_phi = w, tau, nabla, eps, 1.0 / Phi
        self.state_names = state_names

    def initial_state(self) -> list[float]:
        return [0.0, 0.0, 0.0]

    def prepare(self, e: Sequence[float], ed: Sequence[float]
                ) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
        """The part of :meth:`evaluate` that depends on ``e`` and ``ed`` only: ``(e', I')``
        with ``I' = w sig^a1(e') + tau sig^a2(e)``."""
        w, tau, a1, a2 = self.w, self.tau, self.a1, self.a2
        ed0, ed1, ed2, e0, e1, e2 = ed[0], ed[1], ed[2], e[0], e[1], e[2]
        copysign = math.copysign       # sig(e, a) = copysign(|e|^a, e), written out
        return ((ed0, ed1, ed2),
                (w * copysign(abs(ed0) ** a1, ed0) + tau * copysign(abs(e0) ** a2, e0),
                 w * copysign(abs(ed1) ** a1, ed1) + tau * copysign(abs(e1) ** a2, e1),
                 w * copysign(abs(ed2) ** a1, ed2) + tau * copysign(abs(e2) ** a2, e2)))

    def stage(self, prepared: tuple[tuple[float, float, float], tuple[float, float, float]],
              s: Sequence[float]) -> tuple[list[float], list[float], list[float]]:
        """:meth:`evaluate` from :meth:`prepare`'s result and the integrals ``s``:
        ``S = e' + I`` and ``v = I' + nabla S + eps sat(S/Phi)``."""
        (ed0, ed1, ed2), (di0, di1, di2) = prepared
        nabla, eps, inv_phi = self.nabla, self.eps, self.inv_phi
        s0, s1, s2 = ed0 + s[0], ed1 + s[1], ed2 + s[2]
        q0, q1, q2 = s0 * inv_phi, s1 * inv_phi, s2 * inv_phi
        # sat(S/Phi), inline
        q0 = -1.0 if q0 < -1.0 else 1.0 if q0 > 1.0 else q0
        q1 = -1.0 if q1 < -1.0 else 1.0 if q1 > 1.0 else q1
        q2 = -1.0 if q2 < -1.0 else 1.0 if q2 > 1.0 else q2
        return ([di0 + nabla * s0 + eps * q0, di1 + nabla * s1 + eps * q1,
                 di2 + nabla * s2 + eps * q2], [s0, s1, s2], [di0, di1, di2])

    def evaluate(self, e: Sequence[float], ed: Sequence[float], s: Sequence[float]
                 ) -> tuple[list[float], list[float], list[float]]:
        """``(v, S, I')`` for errors ``e``, their rates ``ed`` and integrals ``s``."""
        return self.stage(self.prepare(e, ed), s)


# -- desired attitude and the command filter -------------------------------------------------------
def desired_attitude(ux: float, uy: float, psi_d: float, s_max: float
                     ) -> tuple[float, float, bool]:
    """Desired roll and pitch (rad) that point the thrust along (Ux, Uy) at heading psi_d.

    Inverts Ux = s(phi)s(psi) + c(phi)s(theta)c(psi), Uy = c(phi)s(theta)s(psi) - s(phi)c(psi)::

        phi_d   = asin(Ux s(psi_d) - Uy c(psi_d))
        theta_d = asin((Ux c(psi_d) + Uy s(psi_d)) / c(phi_d))

    with both asin arguments clipped to +-s_max = +-sin(tilt_max). Returns
    ``(phi_d, theta_d, clipped)``.
    """
    return desired_roll_pitch(ux, uy, math.sin(psi_d), math.cos(psi_d), s_max)


def desired_roll_pitch(ux: float, uy: float, sp: float, cp: float, s_max: float
                       ) -> tuple[float, float, bool]:
    """:func:`desired_attitude` from ``sp, cp`` = s(psi_d), c(psi_d)."""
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
    return phi_d, math.asin(b), clipped


def filter_accel(target: float, value: float, rate: float, w: float, zeta: float) -> float:
    """Second derivative of the command filter ``y'' = w^2 (target - y) - 2 zeta w y'``."""
    return w * w * (target - value) - 2.0 * zeta * w * rate
