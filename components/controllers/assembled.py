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

Each controller's x' is a module-level function (:func:`hc_rhs`, :func:`bsc_rhs`, ...) composing
the laws of :mod:`.position`, :mod:`.attitude` and :mod:`.common`, integrated with the RK4 step
fused with it (:mod:`components.fusion`, the laws written in), and its commands another
(:func:`hc_commands`, ...), evaluated with the laws written in
(:func:`components.inlining.inlined`) once per output. What depends on the inputs only (the
position errors, the ITSMC integrands of the position law or the BSC terms, c(phi^)c(theta^), the
trigonometry of psi_d, the input parts of A_z, A_x, A_y, the wrapped psi error) is computed once
per step (:meth:`ControllerBlock._input_terms`, kept for the outputs read after the step with the
step's inputs). The BSC position law without lambda^ depends on the inputs only: the BSC's
thrust and raw desired attitude are computed once per step.
"""
from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import ClassVar

from ..airframe import b_constants, wrap_angle
from ..block import Block, Signal
from ..inlining import inlined
from ..parameters import ParameterError
from ..plant import CHANNELS
from ..trajectory import REFERENCE_SIGNALS
from . import attitude as _attitude
from . import common as _common
from . import position as _position
from .attitude import BSCAttitudeGains, ITSMCAttitudeGains, bsc_attitude, itsmc_attitude
from .common import (
    ControllerCommonParams,
    NominalMassParams,
    bsc_term,
    check_ratio,
    filter_accel,
    itsmc_integrand,
)
from .position import (
    AdaptiveParams,
    BSCPositionGains,
    ITSMCPositionGains,
    adaptive_rate,
    bsc_position,
    itsmc_position,
)

FILTER_STATES = ("phi_d", "phi_d_dot", "theta_d", "theta_d_dot")
ITSMC_POSITION_STATES = ("I_z", "I_x", "I_y")
ITSMC_ATTITUDE_STATES = ("I_phi", "I_theta", "I_psi")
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

    Subclasses set ``laws`` (their x' and commands: :func:`hc_rhs` and :func:`hc_commands`, ...),
    ``itsmc_position`` and ``itsmc_attitude`` (which error law each loop uses), ``adaptive``,
    ``model_name``, ``Params``, ``state_names`` (from :func:`controller_states`) and
    ``equations``.
    """

    laws: ClassVar[tuple[Callable[..., tuple], Callable[..., tuple]]]
    itsmc_position: ClassVar[bool] = False
    itsmc_attitude: ClassVar[bool] = False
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
        """Check the parameters and derive the constants and the generated functions of the laws."""
        p = self.p
        self._check_parameters()
        self.inv_mass = p.lambda0 if self.adaptive else 1.0 / p.mass
        self.s_max = math.sin(p.tilt_max)
        b = self.b
        moments = ((*b, b.b3 * b.b9 - b.b4 * b.b4), tuple(p.torque_max))
        limits = (p.thrust_min, p.thrust_max, self.s_max)
        if self.itsmc_position:
            # the integrands' gains (a1 = b/a, a2 = b/(2a - b)), read by _input_terms; then
            # nabla, eps, 1/Phi of the law
            self._position_gains: tuple = (p.pos_w, p.pos_tau, p.pos_b / p.pos_a,
                                           p.pos_b / (2.0 * p.pos_a - p.pos_b))
            position: tuple = (*limits, p.pos_nabla, p.pos_eps, 1.0 / p.pos_Phi)
        else:
            self._position_gains = (p.k7, p.k9, p.k11, p.k8, p.k10, p.k12)
            position = limits
        if self.itsmc_attitude:
            attitude: tuple = (p.att_w, p.att_tau, p.att_b / p.att_a,
                               p.att_b / (2.0 * p.att_a - p.att_b), p.att_nabla, p.att_eps,
                               1.0 / p.att_Phi, *moments)
        else:
            attitude = (p.k1, p.k3, p.k5, p.k2, p.k4, p.k6, *moments)
        adaptation = (-p.delta, p.lambda_min, p.lambda_max) if self.adaptive else ()
        # what the laws read besides the held terms: the position and attitude laws'
        # constants, 1/mass, the adaptation's, and w^2 and 2 zeta w of the command filter
        self._constants = (position, attitude, self.inv_mass, adaptation,
                           p.filter_w * p.filter_w, 2.0 * p.filter_zeta * p.filter_w)
        self._g = p.g
        self._terms_u: tuple[float, ...] | None = None     # _input_terms of the last inputs
        self._terms: tuple = ()
        self._psi_trig: tuple[float, float, float] | None = None   # psi_d, s(psi_d), c(psi_d)
        self._bind()

    def _check_parameters(self) -> None:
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

    def _bind(self) -> None:
        """The generated functions, with the laws written in (made again after unpickling).

        They are the commands and the position law's held terms.
        """
        self._commands = inlined(self.laws[1])
        self._position_terms = inlined(itsmc_position_terms if self.itsmc_position
                                       else bsc_position_terms)

    def __getstate__(self) -> dict:
        state = dict(self.__dict__)
        del state["_commands"], state["_position_terms"]
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._bind()

    def initial_state(self) -> list[float]:
        """The zero state, but lambda^ at lambda0 for the adaptive controllers."""
        x = [0.0] * len(self.state_names)
        if self.adaptive:
            x[-1] = self.p.lambda0
        return x

    def initialize(self, t: float, x: list[float], u: Sequence[float]) -> list[float]:
        """Start the command filter at the desired attitude of the initial inputs, at rest."""
        x = list(x)
        commands = self._commands
        *_, phi_raw, theta_raw = commands(x, self._input_terms(u)[1], self._constants)
        x[0], x[1], x[2], x[3] = phi_raw, 0.0, theta_raw, 0.0
        return x

    def held_system(self, u: Sequence[float]) -> tuple[Callable[..., tuple[float, ...]],
                                                       tuple[tuple, tuple]]:
        """The derivative x' with the inputs ``u`` held: the controller's rhs and its terms.

        The rhs is :func:`hc_rhs`, ...; what depends on the inputs only is computed once, here
        (:meth:`_input_terms`).
        """
        return self.laws[0], (self._input_terms(u)[1], self._constants)

    def output(self, t: float, x: Sequence[float], u: Sequence[float]) -> list[float]:
        """The commands T, L, M, N, the filtered desired attitude, psi_d and the 1/mass in use."""
        psi_d, held = self._input_terms(u)
        commands = self._commands
        thrust, L, M, N, _, _ = commands(x, held, self._constants)
        return [thrust, L, M, N, x[0], x[2], psi_d, x[-1] if self.adaptive else self.inv_mass]

    def post_step(self, x: list[float]) -> list[float]:
        """Projection of lambda^ onto [lambda_min, lambda_max] (adaptive controllers)."""
        if self.adaptive:
            lam = x[-1]
            lo, hi = self.p.lambda_min, self.p.lambda_max
            if lam < lo or lam > hi:
                x = list(x)
                x[-1] = lo if lam < lo else hi
        return x

    def _input_terms(self, u: Sequence[float]) -> tuple[float, tuple]:
        """The terms of the laws that depend on the inputs only: ``(psi_d, held)``.

        ``held`` = (the position law's, :func:`itsmc_position_terms` or :func:`bsc_position_terms`;
        the attitude law's: phi^, theta^, e_psi = wrap(psi^ - psi_d), p^, q^, r^, e_psi', d^_phi,
        d^_theta, d^_psi, psi_d''), kept for the outputs read after a step with the step's inputs.
        (The inputs are kept as a tuple: ``tuple(u)`` and the compare cost less than ``list(u)`` per
        step; psi_d is constant but for the turns: its sine and cosine are kept.)
        """
        key = tuple(u)
        if key == self._terms_u:
            return self._terms
        psi_d = u[27]
        trig = self._psi_trig
        if trig is None or psi_d != trig[0]:
            trig = self._psi_trig = (psi_d, math.sin(psi_d), math.cos(psi_d))
        cc = math.cos(u[0]) * math.cos(u[1])
        position_terms = self._position_terms
        position = position_terms(u, cc, trig[1], trig[2], self._g, self._position_gains)
        if not self.itsmc_position and not self.adaptive:
            # the BSC: without lambda^ its position law depends on the inputs only
            thrust, _, _, phi_raw, theta_raw, _, _, _ = bsc_position(
                self.inv_mass, position, self._constants[0])
            position = (thrust, phi_raw, theta_raw)
        e_psi = u[2] - psi_d
        if e_psi > math.pi or e_psi <= -math.pi:
            e_psi = wrap_angle(e_psi)
        terms = (psi_d, (position, (u[0], u[1], e_psi, u[6], u[7], u[8], u[8] - u[28], u[12],
                                    u[13], u[14], u[29])))
        self._terms_u, self._terms = key, terms
        return terms


# -- what the position laws read of the inputs -----------------------------------------------------
def itsmc_position_terms(u: Sequence[float], cc: float, sp: float, cp: float, g: float,
                         gains: tuple) -> tuple:
    """The held terms of :func:`.position.itsmc_position` from the controller inputs ``u``.

    They are the input parts of A_z, A_x, A_y (eqs. 35, 39, 40), ``cc`` = c(phi^)c(theta^), ``sp,
    cp`` = s(psi_d), c(psi_d), the error rates e' and the integrands I' = w sig^a1(e') + tau
    sig^a2(e) of z, x, y (errors e = zeta1 - (z_d, x_d, y_d), e' = zeta2 - (z_d', x_d', y_d');
    ``gains`` = w, tau, a1, a2).
    """
    w, tau, a1, a2 = gains
    e_z, e_x, e_y = u[3] - u[20], u[4] - u[18], u[5] - u[19]
    ed_z, ed_x, ed_y = u[9] - u[23], u[10] - u[21], u[11] - u[22]
    di_z = itsmc_integrand(e_z, ed_z, w, tau, a1, a2)
    di_x = itsmc_integrand(e_x, ed_x, w, tau, a1, a2)
    di_y = itsmc_integrand(e_y, ed_y, w, tau, a1, a2)
    return (g + u[15] - u[26], u[16] - u[24], u[17] - u[25], cc, sp, cp, ed_z, ed_x, ed_y,
            di_z, di_x, di_y)


def bsc_position_terms(u: Sequence[float], cc: float, sp: float, cp: float, g: float,
                       gains: tuple) -> tuple:
    """The held terms of :func:`.position.bsc_position` from the controller inputs ``u``.

    As :func:`itsmc_position_terms`, with v and e_b of z, x, y (:func:`.common.bsc_term`; ``gains``
    = k7, k9, k11, k8, k10, k12) in place of e' and I'.
    """
    ka_z, ka_x, ka_y, kb_z, kb_x, kb_y = gains
    v_z, eb_z = bsc_term(u[3] - u[20], u[9] - u[23], ka_z, kb_z)
    v_x, eb_x = bsc_term(u[4] - u[18], u[10] - u[21], ka_x, kb_x)
    v_y, eb_y = bsc_term(u[5] - u[19], u[11] - u[22], ka_y, kb_y)
    return (g + u[15] - u[26], u[16] - u[24], u[17] - u[25], cc, sp, cp, v_z, v_x, v_y,
            eb_z, eb_x, eb_y)


# -- the five controllers' x' and commands ---------------------------------------------------------
# Each x' is rhs(t, x, held, constants), in the form components.fusion fuses with the RK4 step,
# and each commands(x, held, constants) gives (T, L, M, N, phi_d, theta_d): the commands and the
# raw desired attitude. held = (the position law's terms, the attitude law's) and constants =
# (position, attitude, 1/mass, adaptation, w^2, 2 zeta w) of ControllerBlock._input_terms and
# setup. The command filter y'' = w^2 (y_raw - y) - 2 zeta w y' acts on phi_d, theta_d.

def hc_rhs(t: float, x: Sequence[float], held: tuple, constants: tuple) -> tuple[float, ...]:
    """The derivative x' of the HC.

    The command filter on the raw desired attitude of the ITSMC position law at 1/mass, and the
    law's integrands.
    """
    position_held, _ = held
    position, _, lam, _, w2, c1 = constants
    phi_d, phi_fd, theta_d, theta_fd, i_z, i_x, i_y = x
    _, _, _, phi_raw, theta_raw, _, _, _, d_z, d_x, d_y = itsmc_position(
        i_z, i_x, i_y, lam, position_held, position)
    phi_fdd = filter_accel(phi_raw, phi_d, phi_fd, w2, c1)
    theta_fdd = filter_accel(theta_raw, theta_d, theta_fd, w2, c1)
    return (phi_fd, phi_fdd, theta_fd, theta_fdd, d_z, d_x, d_y)


def hc_commands(x: Sequence[float], held: tuple, constants: tuple) -> tuple[float, ...]:
    """The HC's commands: ITSMC position law, BSC attitude law."""
    position_held, attitude_held = held
    position, attitude, lam, _, w2, c1 = constants
    phi_d, phi_fd, theta_d, theta_fd, i_z, i_x, i_y = x
    thrust, _, _, phi_raw, theta_raw, _, _, _, _, _, _ = itsmc_position(
        i_z, i_x, i_y, lam, position_held, position)
    phi_fdd = filter_accel(phi_raw, phi_d, phi_fd, w2, c1)
    theta_fdd = filter_accel(theta_raw, theta_d, theta_fd, w2, c1)
    L, M, N = bsc_attitude(phi_d, phi_fd, theta_d, theta_fd, phi_fdd, theta_fdd, attitude_held,
                           attitude)
    return thrust, L, M, N, phi_raw, theta_raw


def ahc_rhs(t: float, x: Sequence[float], held: tuple, constants: tuple) -> tuple[float, ...]:
    """The derivative x' of the AHC: as :func:`hc_rhs` at lambda^, and lambda^' of (53) with S."""
    position_held, _ = held
    position, _, _, adaptation, w2, c1 = constants
    cc = position_held[3]
    phi_d, phi_fd, theta_d, theta_fd, i_z, i_x, i_y, lam = x
    thrust, ux, uy, phi_raw, theta_raw, s_z, s_x, s_y, d_z, d_x, d_y = itsmc_position(
        i_z, i_x, i_y, lam, position_held, position)
    phi_fdd = filter_accel(phi_raw, phi_d, phi_fd, w2, c1)
    theta_fdd = filter_accel(theta_raw, theta_d, theta_fd, w2, c1)
    d_lam = adaptive_rate(lam, s_z, s_x, s_y, thrust, cc, ux, uy, adaptation)
    return (phi_fd, phi_fdd, theta_fd, theta_fdd, d_z, d_x, d_y, d_lam)


def ahc_commands(x: Sequence[float], held: tuple, constants: tuple) -> tuple[float, ...]:
    """The AHC's commands: ITSMC position law at lambda^, BSC attitude law."""
    position_held, attitude_held = held
    position, attitude, _, _, w2, c1 = constants
    phi_d, phi_fd, theta_d, theta_fd, i_z, i_x, i_y, lam = x
    thrust, _, _, phi_raw, theta_raw, _, _, _, _, _, _ = itsmc_position(
        i_z, i_x, i_y, lam, position_held, position)
    phi_fdd = filter_accel(phi_raw, phi_d, phi_fd, w2, c1)
    theta_fdd = filter_accel(theta_raw, theta_d, theta_fd, w2, c1)
    L, M, N = bsc_attitude(phi_d, phi_fd, theta_d, theta_fd, phi_fdd, theta_fdd, attitude_held,
                           attitude)
    return thrust, L, M, N, phi_raw, theta_raw


def itsmc_rhs(t: float, x: Sequence[float], held: tuple, constants: tuple
              ) -> tuple[float, ...]:
    """The derivative x' of the ITSMC: as :func:`hc_rhs`, and the attitude law's integrands.

    The integrands are frozen while their moment is clipped.
    """
    position_held, attitude_held = held
    position, attitude, lam, _, w2, c1 = constants
    phi_d, phi_fd, theta_d, theta_fd, i_z, i_x, i_y, i_phi, i_theta, i_psi = x
    _, _, _, phi_raw, theta_raw, _, _, _, d_z, d_x, d_y = itsmc_position(
        i_z, i_x, i_y, lam, position_held, position)
    phi_fdd = filter_accel(phi_raw, phi_d, phi_fd, w2, c1)
    theta_fdd = filter_accel(theta_raw, theta_d, theta_fd, w2, c1)
    _, _, _, d_phi, d_theta, d_psi = itsmc_attitude(
        phi_d, phi_fd, theta_d, theta_fd, phi_fdd, theta_fdd, i_phi, i_theta, i_psi,
        attitude_held, attitude)
    return (phi_fd, phi_fdd, theta_fd, theta_fdd, d_z, d_x, d_y, d_phi, d_theta, d_psi)


def itsmc_commands(x: Sequence[float], held: tuple, constants: tuple) -> tuple[float, ...]:
    """The ITSMC's commands: ITSMC position and attitude laws."""
    position_held, attitude_held = held
    position, attitude, lam, _, w2, c1 = constants
    phi_d, phi_fd, theta_d, theta_fd, i_z, i_x, i_y, i_phi, i_theta, i_psi = x
    thrust, _, _, phi_raw, theta_raw, _, _, _, _, _, _ = itsmc_position(
        i_z, i_x, i_y, lam, position_held, position)
    phi_fdd = filter_accel(phi_raw, phi_d, phi_fd, w2, c1)
    theta_fdd = filter_accel(theta_raw, theta_d, theta_fd, w2, c1)
    L, M, N, _, _, _ = itsmc_attitude(phi_d, phi_fd, theta_d, theta_fd, phi_fdd, theta_fdd,
                                      i_phi, i_theta, i_psi, attitude_held, attitude)
    return thrust, L, M, N, phi_raw, theta_raw


def bsc_rhs(t: float, x: Sequence[float], held: tuple, constants: tuple) -> tuple[float, ...]:
    """The derivative x' of the BSC: the command filter on the raw desired attitude, held."""
    fixed, _ = held
    _, _, _, _, w2, c1 = constants
    _, phi_raw, theta_raw = fixed
    phi_d, phi_fd, theta_d, theta_fd = x
    phi_fdd = filter_accel(phi_raw, phi_d, phi_fd, w2, c1)
    theta_fdd = filter_accel(theta_raw, theta_d, theta_fd, w2, c1)
    return (phi_fd, phi_fdd, theta_fd, theta_fdd)


def bsc_commands(x: Sequence[float], held: tuple, constants: tuple) -> tuple[float, ...]:
    """The BSC's commands: the BSC position law (held over the step), BSC attitude law."""
    fixed, attitude_held = held
    _, attitude, _, _, w2, c1 = constants
    thrust, phi_raw, theta_raw = fixed
    phi_d, phi_fd, theta_d, theta_fd = x
    phi_fdd = filter_accel(phi_raw, phi_d, phi_fd, w2, c1)
    theta_fdd = filter_accel(theta_raw, theta_d, theta_fd, w2, c1)
    L, M, N = bsc_attitude(phi_d, phi_fd, theta_d, theta_fd, phi_fdd, theta_fdd, attitude_held,
                           attitude)
    return thrust, L, M, N, phi_raw, theta_raw


def absc_rhs(t: float, x: Sequence[float], held: tuple, constants: tuple) -> tuple[float, ...]:
    """The derivative x' of the ABSC.

    The command filter on the raw desired attitude of the BSC position law at lambda^, and lambda^'
    of (46) with e_b.
    """
    position_held, _ = held
    position, _, _, adaptation, w2, c1 = constants
    cc = position_held[3]
    phi_d, phi_fd, theta_d, theta_fd, lam = x
    thrust, ux, uy, phi_raw, theta_raw, eb_z, eb_x, eb_y = bsc_position(lam, position_held,
                                                                         position)
    phi_fdd = filter_accel(phi_raw, phi_d, phi_fd, w2, c1)
    theta_fdd = filter_accel(theta_raw, theta_d, theta_fd, w2, c1)
    d_lam = adaptive_rate(lam, eb_z, eb_x, eb_y, thrust, cc, ux, uy, adaptation)
    return (phi_fd, phi_fdd, theta_fd, theta_fdd, d_lam)


def absc_commands(x: Sequence[float], held: tuple, constants: tuple) -> tuple[float, ...]:
    """The ABSC's commands: BSC position law at lambda^, BSC attitude law."""
    position_held, attitude_held = held
    position, attitude, _, _, w2, c1 = constants
    phi_d, phi_fd, theta_d, theta_fd, lam = x
    thrust, _, _, phi_raw, theta_raw, _, _, _ = bsc_position(lam, position_held, position)
    phi_fdd = filter_accel(phi_raw, phi_d, phi_fd, w2, c1)
    theta_fdd = filter_accel(theta_raw, theta_d, theta_fd, w2, c1)
    L, M, N = bsc_attitude(phi_d, phi_fd, theta_d, theta_fd, phi_fdd, theta_fdd, attitude_held,
                           attitude)
    return thrust, L, M, N, phi_raw, theta_raw


def controller_states(itsmc_position: bool, itsmc_attitude: bool, adaptive: bool
                      ) -> tuple[str, ...]:
    """State names of a controller: the command filter, the laws' integrals, lambda^."""
    return (FILTER_STATES + (ITSMC_POSITION_STATES if itsmc_position else ())
            + (ITSMC_ATTITUDE_STATES if itsmc_attitude else ())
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
    laws = (bsc_rhs, bsc_commands)
    state_names = controller_states(False, False, False)
    equations = _equations("BSC: backstepping position law (28)-(30) and attitude law (25)-(27).")


class ITSMC(ControllerBlock):
    """Integral terminal sliding-mode controller (eqs. 31-40): ITSMC position and attitude."""

    model_name = "BiplaneITSMC"
    Params = ITSMCParams
    laws = (itsmc_rhs, itsmc_commands)
    itsmc_position = True
    itsmc_attitude = True
    state_names = controller_states(True, True, False)
    equations = _equations("ITSMC: sliding-mode position law (35), (39), (40) and attitude law "
                           "(36)-(38).")


class HC(ControllerBlock):
    """Hybrid controller: ITSMC position law (35, 39, 40) and BSC attitude law (25-27)."""

    model_name = "BiplaneHC"
    Params = HCParams
    laws = (hc_rhs, hc_commands)
    itsmc_position = True
    state_names = controller_states(True, False, False)
    equations = _equations("HC: ITSMC position law (35), (39), (40) and BSC attitude law "
                           "(25)-(27).")


class ABSC(ControllerBlock):
    """Adaptive backstepping controller: adaptive BSC position law (46-48), BSC attitude."""

    model_name = "BiplaneABSC"
    Params = ABSCParams
    laws = (absc_rhs, absc_commands)
    adaptive = True
    state_names = controller_states(False, False, True)
    equations = _equations("ABSC: adaptive backstepping position law (46)-(48) with lambda^ = "
                           "1/m, BSC attitude law (25)-(27).")


class AHC(ControllerBlock):
    """Adaptive hybrid controller: adaptive ITSMC position law (53-56), BSC attitude."""

    model_name = "BiplaneAHC"
    Params = AHCParams
    laws = (ahc_rhs, ahc_commands)
    itsmc_position = True
    adaptive = True
    state_names = controller_states(True, False, True)
    equations = _equations("AHC: adaptive ITSMC position law (53)-(56) with lambda^ = 1/m, BSC "
                           "attitude law (25)-(27).")
