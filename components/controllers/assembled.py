"""The five controller Blocks, each one position law plus one attitude law.

::

    Block   model name     position law                     attitude law
    BSC     BiplaneBSC     BSC (28-30)                      BSC (25-27)
    ITSMC   BiplaneITSMC   ITSMC (35, 39, 40)               ITSMC (36-38)
    HC      BiplaneHC      ITSMC (35, 39, 40)               BSC (25-27)
    ABSC    BiplaneABSC    adaptive BSC (46-48)             BSC (25-27)
    AHC     BiplaneAHC     adaptive ITSMC (53-56)           BSC (25-27)

One evaluation, from the estimates zeta1, zeta2, the disturbance estimates d^ and the reference:

1. position errors e = zeta1 - (z_d, x_d, y_d), e' = zeta2 - (z_d', x_d', y_d'); the position law
   gives T (clipped to [thrust_min, thrust_max]) and the thrust direction Ux, Uy;
2. desired attitude phi_d, theta_d from Ux, Uy and psi_d (asin arguments clipped to
   +-sin(tilt_max));
3. the command filter ``y'' = w^2 (y_raw - y) - 2 zeta w y'`` on phi_d and theta_d gives the
   filtered phi_d, theta_d (its states), phi_d', theta_d' (its states) and phi_d'', theta_d''
   (algebraic); psi_d, psi_d', psi_d'' come from the trajectory unfiltered;
4. the attitude law gives L, M, N (clipped to +-torque_max).

States: the command filter (phi_d, phi_d', theta_d, theta_d'), initialised at the desired attitude
of the initial inputs with zero rates; the ITSMC integrals (initially 0), frozen (zero
derivative) while the command they drive saturates: I_z while T is clipped, I_x and I_y while the
tilt is clipped (or T <= 0), I_phi, I_theta, I_psi while L, M, N are clipped; and for ABSC / AHC
the inverse-mass estimate lambda^ (initially lambda0, projected onto [lambda_min, lambda_max]).
Output ``lambda_hat`` is lambda^ (adaptive) or 1/mass.

Evaluation cost (issue 11): over a communication step the inputs are held, so the terms that
depend on them only (the position errors, the ITSMC integrands w sig^a1(e') + tau sig^a2(e),
c(phi^)c(theta^), the trigonometry of psi_d) are computed once per step
(:meth:`ControllerBlock.held_derivatives`); at each RK4 stage only what the states change is
evaluated: steps 1-3 (the position law reads its integrals and lambda^, the filter its states),
and step 4 only where it has states (the ITSMC attitude integrals). A BSC position law without
lambda^ has nothing that changes within a step: its thrust and raw desired attitude are computed
once. The outputs evaluate steps 1-4 once, when they are read.
"""
from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import ClassVar

from ..airframe import b_constants, wrap_angle
from ..block import Block, Signal
from ..parameters import ParameterError
from ..plant import CHANNELS
from ..trajectory import REFERENCE_SIGNALS
from . import attitude as _attitude
from . import common as _common
from . import position as _position
from .attitude import (
    BSCAttitude,
    BSCAttitudeGains,
    ITSMCAttitude,
    ITSMCAttitudeGains,
    moment_command,
)
from .common import (
    ControllerCommonParams,
    NominalMassParams,
    check_ratio,
    desired_roll_pitch,
    filter_accel,
)
from .position import (
    AdaptiveParams,
    BSCPosition,
    BSCPositionGains,
    ITSMCPosition,
    ITSMCPositionGains,
    adaptive_rate,
    thrust_command,
)

FILTER_STATES = ("phi_d", "phi_d_dot", "theta_d", "theta_d_dot")
ANGLE_UNITS = ("rad", "rad", "rad", "m", "m", "m")


# -- parameter sets of the five controllers --------------------------------------------------------
@dataclass(frozen=True)
class BSCParams(BSCAttitudeGains, BSCPositionGains, NominalMassParams, ControllerCommonParams):
    """Parameters of the BSC (eqs. 25-30)."""


@dataclass(frozen=True)
class ITSMCParams(ITSMCAttitudeGains, ITSMCPositionGains, NominalMassParams,
                  ControllerCommonParams):
    """Parameters of the ITSMC (eqs. 31-40)."""


@dataclass(frozen=True)
class HCParams(BSCAttitudeGains, ITSMCPositionGains, NominalMassParams, ControllerCommonParams):
    """Parameters of the hybrid controller (ITSMC position, BSC attitude)."""


@dataclass(frozen=True)
class ABSCParams(BSCAttitudeGains, BSCPositionGains, AdaptiveParams, ControllerCommonParams):
    """Parameters of the adaptive BSC (eqs. 41-48, attitude 25-27)."""


@dataclass(frozen=True)
class AHCParams(BSCAttitudeGains, ITSMCPositionGains, AdaptiveParams, ControllerCommonParams):
    """Parameters of the adaptive hybrid controller (eqs. 49-56, attitude 25-27)."""


# -- the common Block ------------------------------------------------------------------------------
class ControllerBlock(Block):
    """A controller made of one position law and one attitude law (module doc).

    Subclasses set ``position_law``, ``attitude_law`` (classes taking the Params), ``adaptive``,
    ``model_name``, ``Params``, ``state_names`` (from :func:`controller_states`) and
    ``equations``.
    """

    position_law: ClassVar[type]
    attitude_law: ClassVar[type]
    adaptive: ClassVar[bool] = False

    inputs = (
        Signal("zeta1", 6, "", "estimated phi, theta, psi (rad), z, x, y (m): ESO zeta1",
               labels=CHANNELS, units=ANGLE_UNITS),
        Signal("zeta2", 6, "", "estimated rates of phi, theta, psi (rad/s), z, x, y (m/s): ESO "
               "zeta2", labels=CHANNELS,
               units=("rad/s", "rad/s", "rad/s", "m/s", "m/s", "m/s")),
        Signal("dhat", 6, "", "disturbance estimates d^ of phi, theta, psi (rad/s2), z, x, y "
               "(m/s2): DO output", labels=CHANNELS,
               units=("rad/s2", "rad/s2", "rad/s2", "m/s2", "m/s2", "m/s2")),
        *REFERENCE_SIGNALS,
    )
    outputs = (
        Signal("cmd", 4, "", "commanded thrust T (N) and body moments L, M, N (N.m), clipped to "
               "the limits", start=(117.6, 0.0, 0.0, 0.0), labels=("T", "L", "M", "N"),
               units=("N", "N.m", "N.m", "N.m")),
        Signal("att_des", 3, "rad", "desired attitude: filtered phi_d, theta_d, and psi_d",
               labels=("phi", "theta", "psi")),
        Signal("lambda_hat", 1, "1/kg", "inverse-mass estimate lambda^ (1/mass for a "
               "non-adaptive controller)", start=1.0 / 12.0),
    )
    direct_feedthrough = True   # the commands are algebraic in the estimates and the reference
    #: lambda_hat is a state (adaptive) or a constant: only cmd and att_des (psi_d) read ``u``.
    feedthrough_outputs = ("cmd", "att_des")

    def setup(self) -> None:
        p = self.p
        owner = self.model_name
        try:
            self.b = b_constants(p.Ixx, p.Iyy, p.Izz, p.Ixz)
        except ValueError as exc:
            raise ParameterError(f"{owner}: parameters 'Ixx', 'Izz', 'Ixz': {exc}") from None
        if not p.thrust_min < p.thrust_max:
            raise ParameterError(f"{owner}: parameters 'thrust_min' = {p.thrust_min!r} and "
                                 f"'thrust_max' = {p.thrust_max!r} N; expected "
                                 f"thrust_min < thrust_max")
        if hasattr(p, "pos_a"):
            check_ratio(owner, "pos_a", p.pos_a, "pos_b", p.pos_b)
        if hasattr(p, "att_a"):
            check_ratio(owner, "att_a", p.att_a, "att_b", p.att_b)
        if self.adaptive:
            if not p.lambda_min < p.lambda_max:
                raise ParameterError(f"{owner}: parameters 'lambda_min' = {p.lambda_min!r} and "
                                     f"'lambda_max' = {p.lambda_max!r} 1/kg; expected "
                                     f"lambda_min < lambda_max")
            if not p.lambda_min <= p.lambda0 <= p.lambda_max:
                raise ParameterError(f"{owner}: parameter 'lambda0' = {p.lambda0!r} 1/kg is "
                                     f"outside [lambda_min, lambda_max] = [{p.lambda_min!r}, "
                                     f"{p.lambda_max!r}]")
            self.inv_mass = p.lambda0
        else:
            self.inv_mass = 1.0 / p.mass
        self.position = self.position_law(p)
        self.attitude = self.attitude_law(p)
        n_pos = len(self.position.state_names)
        n_att = len(self.attitude.state_names)
        self._pos = slice(4, 4 + n_pos)
        self._att = slice(4 + n_pos, 4 + n_pos + n_att)
        self.s_max = math.sin(p.tilt_max)
        self._terms_u: list[float] | None = None     # _input_terms of the last inputs
        self._terms: tuple = ()

    def initial_state(self) -> list[float]:
        x = [0.0] * 4 + self.position.initial_state() + self.attitude.initial_state()
        if self.adaptive:
            x.append(self.p.lambda0)
        return x

    def initialize(self, t: float, x: list[float], u: Sequence[float]) -> list[float]:
        """Start the command filter at the desired attitude of the initial inputs, at rest."""
        x = list(x)
        lam = x[-1] if self.adaptive else self.inv_mass
        law = self._position_law(u, self._input_terms(u), x[self._pos], lam)
        x[0], x[1], x[2], x[3] = law[3], 0.0, law[4], 0.0
        return x

    def held_derivatives(self, u: Sequence[float]) -> Callable[[float, Sequence[float]],
                                                                  list[float]]:
        """x' = f(t, x) with the inputs ``u`` held: the command filter's derivatives, the laws'
        integrands (zeroed while their command saturates) and lambda^' (module doc)."""
        p = self.p
        terms = self._input_terms(u)
        cc = terms[1]
        # the command filter y'' = w^2 (y_raw - y) - 2 zeta w y' (filter_accel), its
        # constants w^2 and 2 zeta w taken out (the same products, in the same order)
        w2, c1 = p.filter_w * p.filter_w, 2.0 * p.filter_zeta * p.filter_w
        pos, adaptive, lam0 = self._pos, self.adaptive, self.inv_mass
        position_law, attitude_law = self._position_law, self._attitude_law
        with_attitude_states = bool(self.attitude.state_names)
        # nothing of the position law changes within the step: evaluate it once
        fixed = (None if self.position.state_names or adaptive
                 else position_law(u, terms, (), lam0))

        def f(t: float, x: Sequence[float]) -> list[float]:
            lam = x[-1] if adaptive else lam0
            # steps 1-2: thrust, thrust direction, raw desired attitude
            thrust, ux, uy, phi_raw, theta_raw, sigma, d_pos = (
                fixed if fixed is not None else position_law(u, terms, x[pos], lam))
            # step 3: the command filter on phi_d, theta_d
            phi_fd, theta_fd = x[1], x[3]
            phi_fdd = w2 * (phi_raw - x[0]) - c1 * phi_fd
            theta_fdd = w2 * (theta_raw - x[2]) - c1 * theta_fd
            dx = [phi_fd, phi_fdd, theta_fd, theta_fdd] + d_pos
            if with_attitude_states:   # step 4, for its integrals and their freezing
                dx += attitude_law(u, terms, x, phi_fdd, theta_fdd)[3]
            if adaptive:
                dx.append(adaptive_rate(p, lam, sigma, thrust, cc, ux, uy))
            return dx
        return f

    def derivatives(self, t: float, x: Sequence[float], u: Sequence[float]) -> list[float]:
        return list(self.held_derivatives(u)(t, x))

    def output(self, t: float, x: Sequence[float], u: Sequence[float]) -> list[float]:
        terms = self._input_terms(u)
        lam = x[-1] if self.adaptive else self.inv_mass
        thrust, _, _, phi_raw, theta_raw, _, _ = self._position_law(u, terms, x[self._pos], lam)
        w, zeta = self.p.filter_w, self.p.filter_zeta
        phi_fdd = filter_accel(phi_raw, x[0], x[1], w, zeta)
        theta_fdd = filter_accel(theta_raw, x[2], x[3], w, zeta)
        L, M, N, _ = self._attitude_law(u, terms, x, phi_fdd, theta_fdd)
        return [thrust, L, M, N, x[0], x[2], terms[2], lam]

    def post_step(self, x: list[float]) -> list[float]:
        """Projection of lambda^ onto [lambda_min, lambda_max] (adaptive controllers)."""
        if self.adaptive:
            lam = x[-1]
            lo, hi = self.p.lambda_min, self.p.lambda_max
            if lam < lo or lam > hi:
                x = list(x)
                x[-1] = lo if lam < lo else hi
        return x

    # -- the law -----------------------------------------------------------------------------------
    def _input_terms(self, u: Sequence[float]) -> tuple:
        """The terms of the law that depend on the inputs only: the position law's prepared
        terms of e = zeta1 - (z_d, x_d, y_d), e' = zeta2 - (z_d', x_d', y_d') (reference vectors
        are ordered x, y, z), c(phi^) c(theta^), psi_d, s(psi_d), c(psi_d)."""
        if u == self._terms_u:     # the outputs after a step read the step's inputs
            return self._terms
        e = (u[3] - u[20], u[4] - u[18], u[5] - u[19])
        ed = (u[9] - u[23], u[10] - u[21], u[11] - u[22])
        psi_d = u[27]
        terms = (self.position.prepare(e, ed), math.cos(u[0]) * math.cos(u[1]), psi_d,
                 math.sin(psi_d), math.cos(psi_d))
        self._terms_u, self._terms = list(u), terms
        return terms

    def _position_law(self, u: Sequence[float], terms: tuple, s_pos: Sequence[float],
                      lam: float) -> tuple[float, float, float, float, float, list[float],
                                           list[float]]:
        """Steps 1 and 2 at the position law's integrals ``s_pos`` and lambda^ ``lam``:
        ``(T, Ux, Uy, phi_d, theta_d, sigma, I')``, the raw (unfiltered) desired attitude and
        the integrands frozen while T or the tilt is clipped."""
        p = self.p
        prepared, cc, _, sp, cp = terms
        v, sigma, d_pos = self.position.stage(prepared, s_pos)
        thrust, ux, uy, t_sat = thrust_command(v[0], v[1], v[2], u[15], u[16], u[17],
                                               u[26], u[24], u[25], lam, cc, p.g,
                                               p.thrust_min, p.thrust_max)
        phi_raw, theta_raw, tilt_sat = desired_roll_pitch(ux, uy, sp, cp, self.s_max)
        if d_pos:
            if t_sat:
                d_pos[0] = 0.0
            if tilt_sat or thrust <= 0.0:
                d_pos[1] = d_pos[2] = 0.0
        return thrust, ux, uy, phi_raw, theta_raw, sigma, d_pos

    def _attitude_law(self, u: Sequence[float], terms: tuple, x: Sequence[float],
                      phi_fdd: float, theta_fdd: float
                      ) -> tuple[float, float, float, list[float]]:
        """Step 4 at the filter states and the attitude law's integrals in ``x``:
        ``(L, M, N, I')``, the integrands frozen while their moment is clipped."""
        e_psi = u[2] - terms[2]
        if e_psi > math.pi or e_psi <= -math.pi:
            e_psi = wrap_angle(e_psi)
        e_a = (u[0] - x[0], u[1] - x[2], e_psi)
        ed_a = (u[6] - x[1], u[7] - x[3], u[8] - u[28])
        v_a, _, d_att = self.attitude.evaluate(e_a, ed_a, x[self._att])
        L, M, N, l_sat, m_sat, n_sat = moment_command(self.b, v_a, u[6:9], u[12:15],
                                                      (phi_fdd, theta_fdd, u[29]),
                                                      self.p.torque_max)
        if d_att:
            if l_sat:
                d_att[0] = 0.0
            if m_sat:
                d_att[1] = 0.0
            if n_sat:
                d_att[2] = 0.0
        return L, M, N, d_att


def controller_states(position_law: type[_common.BSCChannels | _common.ITSMCChannels],
                      attitude_law: type[_common.BSCChannels | _common.ITSMCChannels],
                      adaptive: bool) -> tuple[str, ...]:
    """State names of a controller: the command filter, the laws' integrals, lambda^."""
    return (FILTER_STATES + tuple(position_law.state_names) + tuple(attitude_law.state_names)
            + (("lambda_hat",) if adaptive else ()))


def _equations(title: str) -> str:
    return "\n\n".join([title, __doc__, "Scalar error laws\n\n" + _common.__doc__,
                        "Position laws\n\n" + _position.__doc__,
                        "Attitude laws\n\n" + _attitude.__doc__])


# -- the five controllers --------------------------------------------------------------------------
class BSC(ControllerBlock):
    """Backstepping controller (eqs. 25-30): BSC position and BSC attitude laws."""

    model_name = "BiplaneBSC"
    Params = BSCParams
    position_law = BSCPosition
    attitude_law = BSCAttitude
    state_names = controller_states(BSCPosition, BSCAttitude, False)
    equations = _equations("BSC: backstepping position law (28)-(30) and attitude law (25)-(27).")


class ITSMC(ControllerBlock):
    """Integral terminal sliding-mode controller (eqs. 31-40): ITSMC position and attitude."""

    model_name = "BiplaneITSMC"
    Params = ITSMCParams
    position_law = ITSMCPosition
    attitude_law = ITSMCAttitude
    state_names = controller_states(ITSMCPosition, ITSMCAttitude, False)
    equations = _equations("ITSMC: sliding-mode position law (35), (39), (40) and attitude law "
                           "(36)-(38).")


class HC(ControllerBlock):
    """Hybrid controller: ITSMC position law (35, 39, 40) and BSC attitude law (25-27)."""

    model_name = "BiplaneHC"
    Params = HCParams
    position_law = ITSMCPosition
    attitude_law = BSCAttitude
    state_names = controller_states(ITSMCPosition, BSCAttitude, False)
    equations = _equations("HC: ITSMC position law (35), (39), (40) and BSC attitude law "
                           "(25)-(27).")


class ABSC(ControllerBlock):
    """Adaptive backstepping controller: adaptive BSC position law (46-48), BSC attitude."""

    model_name = "BiplaneABSC"
    Params = ABSCParams
    position_law = BSCPosition
    attitude_law = BSCAttitude
    adaptive = True
    state_names = controller_states(BSCPosition, BSCAttitude, True)
    equations = _equations("ABSC: adaptive backstepping position law (46)-(48) with lambda^ = "
                           "1/m, BSC attitude law (25)-(27).")


class AHC(ControllerBlock):
    """Adaptive hybrid controller: adaptive ITSMC position law (53-56), BSC attitude."""

    model_name = "BiplaneAHC"
    Params = AHCParams
    position_law = ITSMCPosition
    attitude_law = BSCAttitude
    adaptive = True
    state_names = controller_states(ITSMCPosition, BSCAttitude, True)
    equations = _equations("AHC: adaptive ITSMC position law (53)-(56) with lambda^ = 1/m, BSC "
                           "attitude law (25)-(27).")


#: The five controllers by short name.
CONTROLLERS: dict[str, type[ControllerBlock]] = {
    "BSC": BSC, "ITSMC": ITSMC, "HC": HC, "ABSC": ABSC, "AHC": AHC,
}
