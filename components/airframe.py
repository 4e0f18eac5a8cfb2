"""Airframe constants shared by the plant, the observer and the controllers.

Inertia, the b constants of eq. (1), gravity, actuator limits, the thrust-direction vector and the
roll-yaw moment solve.

The b constants (eq. 1, with G = Ix Iz - Ixz^2)::

    b1 = ((Iy - Iz) Iz - Ixz^2) / G    b2 = (Ix - Iy + Iz) Ixz / G    b3 = Iz / G    b4 = Ixz / G
    b8 = ((Ix - Iy) Ix + Ixz^2) / G    b9 = Ix / G
    b5 = (Iz - Ix) / Iy                b6 = Ixz / Iy                  b7 = 1 / Iy
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

from .inlining import inline
from .parameters import ParameterError, param


@dataclass(frozen=True)
class AirframeParams:
    """Gravity and inertia (Table 1 of the paper). Inertia stays constant through a mass change."""

    g: float = param(9.8, "m/s2", "gravitational acceleration g (Table 1)", gt=0.0)
    Ixx: float = param(1.86, "kg.m2", "roll moment of inertia Ixx (Table 1)", gt=0.0)
    Iyy: float = param(2.03, "kg.m2", "pitch moment of inertia Iyy (Table 1)", gt=0.0)
    Izz: float = param(3.617, "kg.m2", "yaw moment of inertia Izz (Table 1)", gt=0.0)
    Ixz: float = param(0.0, "kg.m2", "product of inertia Ixz (not in Table 1; 0 = xz-symmetric)")


@dataclass(frozen=True)
class LimitParams:
    """Actuator limits (model.md: the paper's 18 N is a kg/N mix-up; 1.5 m_max g with 18 kg)."""

    thrust_min: float = param(0.0, "N", "lowest thrust T", ge=0.0)
    thrust_max: float = param(264.6, "N", "highest thrust T = 1.5 x 18 kg x 9.8 m/s2 (P)", gt=0.0)
    torque_max: tuple = param((9.0, 9.0, 9.0), "N.m", "limit |L|, |M|, |N| of the body moments",
                              gt=0.0)


class BConstants(NamedTuple):
    """The inertial constants b1..b9 of eq. (1) (units 1 and 1/(kg.m2), see module doc)."""

    b1: float
    b2: float
    b3: float
    b4: float
    b5: float
    b6: float
    b7: float
    b8: float
    b9: float


def b_constants(Ixx: float, Iyy: float, Izz: float, Ixz: float = 0.0,
                owner: str = "airframe") -> BConstants:
    """The b constants of eq. (1) from the inertia (kg m^2).

    ``owner`` names the component in the error raised for an inertia with Ixx Izz - Ixz^2 <= 0.
    """
    G = Ixx * Izz - Ixz * Ixz
    if G <= 0.0:
        raise ParameterError(f"{owner}: parameters 'Ixx', 'Izz', 'Ixz' give Ixx*Izz - Ixz^2 = {G} "
                             f"kg2.m4; expected > 0 (Ixx={Ixx}, Izz={Izz}, Ixz={Ixz})")
    return BConstants(
        b1=((Iyy - Izz) * Izz - Ixz * Ixz) / G,
        b2=(Ixx - Iyy + Izz) * Ixz / G,
        b3=Izz / G,
        b4=Ixz / G,
        b5=(Izz - Ixx) / Iyy,
        b6=Ixz / Iyy,
        b7=1.0 / Iyy,
        b8=((Ixx - Iyy) * Ixx + Ixz * Ixz) / G,
        b9=Ixx / G,
    )


@inline
def thrust_direction(phi: float, theta: float, psi: float) -> tuple[float, float, float, float]:
    """The thrust direction of eq. (1): ``(Ux, Uy, c(phi), c(theta))``.

    That is the third column (Ux, Uy, c(phi) c(theta)) of Rz(psi) Ry(theta) Rx(phi), its vertical
    component as its two factors (the plant and the observer multiply them into different products).

    The paper prints Uy ending in c(psi); the rotation requires s(psi) (model.md).
    """
    sf, cf = math.sin(phi), math.cos(phi)
    st, ct = math.sin(theta), math.cos(theta)
    ss, cs = math.sin(psi), math.cos(psi)
    cst = cf * st
    return sf * ss + cst * cs, cst * ss - sf * cs, cf, ct


@inline
def solve_roll_yaw(rhs_phi: float, rhs_psi: float, b3: float, b4: float, b9: float,
                   det: float) -> tuple[float, float]:
    """Solve [b3 b4; b4 b9] [L; N] = [rhs_phi; rhs_psi] for the moments L, N (N m).

    ``det`` is b3 b9 - b4^2.
    """
    return (b9 * rhs_phi - b4 * rhs_psi) / det, (b3 * rhs_psi - b4 * rhs_phi) / det


def wrap_angle(a: float) -> float:
    """Angle wrapped to (-pi, pi] (rad)."""
    a = math.fmod(a + math.pi, 2.0 * math.pi)
    if a <= 0.0:
        a += 2.0 * math.pi
    return a - math.pi
