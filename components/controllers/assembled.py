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

Evaluation cost (issue 11): over a communication step the inputs are held, so the terms that depend
on them only (the position errors, the ITSMC integrands w sig^a1(e') + tau sig^a2(e),
c(phi^)c(theta^), the trigonometry of psi_d, the input parts of A_z, A_x, A_y) are computed once
per step (:meth:`ControllerBlock._input_terms`, kept for the outputs read after the step with the
step's inputs; ``ITSMCChannels.prepare`` written out there); at each RK4 stage only what the states
change is evaluated: steps 1-3 (the position law reads its integrals and lambda^, the filter its
states), and step 4 only where it has states (the ITSMC attitude integrals). The held position laws
are module functions of (x, lambda^, held terms, constants) over tuples made once per step
(:func:`itsmc_position_law`, :func:`bsc_position_law`, :func:`fixed_position_law`): no closure is
made per step. The ITSMC law is written out (the same operations as the plain functions, checked to
the bit by ``tests/components/test_fast_paths.py``). A BSC position law without lambda^ has nothing
that changes within a step: its thrust and raw desired attitude are computed once per step. The
outputs evaluate steps 1-4 once, when they are read, the BSC attitude law written out as well (in
:meth:`ControllerBlock._attitude_law`).

The HC (the default scenario's controller) gives its x' as :func:`hc_rhs`
(:meth:`ControllerBlock.held_system`), the ITSMC position law and the command filter written
out in the form of :mod:`components.fusion`, so the stepper runs the RK4 step fused with it: no
call, no tuple per stage. It evaluates the law at all four stages (before, a memo reused the
evaluation of stage 2 at stage 3, whose integrals are the same while nothing saturates); the
fusion saves more than that memo did (block instructions per step 121,838 before, 105,539 with
the fusion alone). The arithmetic is that of ``held_derivatives`` (its reference), operation for
operation, so the numbers are the same.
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
    desired_attitude,
    desired_roll_pitch,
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
        # the BSC attitude law's gains, the b constants, det [b3 b4; b4 b9] and the moment
        # limits, for _attitude_law (None: the ITSMC attitude law)
        b = self.b
        self._bsc_attitude = (
            (*self.attitude.ka, *self.attitude.kb, *b, b.b3 * b.b9 - b.b4 * b.b4,
             *p.torque_max) if isinstance(self.attitude, _common.BSCChannels) else None)
        # the held position law (_held_position_terms) and what it reads besides the inputs
        pos = self.position
        self._itsmc_position = isinstance(pos, _common.ITSMCChannels)
        self._law: Callable[..., tuple] = (
            itsmc_position_law if self._itsmc_position
            else bsc_position_law if self.adaptive else fixed_position_law)
        self._itsmc_gains: tuple = ((pos.w, pos.tau, pos.a1, pos.a2) if self._itsmc_position
                                    else ())
        self._g = p.g
        self._law_constants: tuple = (
            (p.thrust_min, p.thrust_max, self.s_max, pos.nabla, pos.eps, pos.inv_phi,
             self.adaptive, math.asin, math.cos) if self._itsmc_position
            else (p.g, p.thrust_min, p.thrust_max, self.s_max))
        self._filter_w2 = p.filter_w * p.filter_w
        self._filter_c1 = 2.0 * p.filter_zeta * p.filter_w
        # the HC (ITSMC position, BSC attitude, 1/mass): x' fused with RK4 (held_system)
        self._hc_constants: tuple | None = (
            (p.thrust_min, p.thrust_max, self.s_max, pos.nabla, pos.eps, pos.inv_phi,
             self.inv_mass, self._filter_w2, self._filter_c1, math.asin, math.cos)
            if self._itsmc_position and self._bsc_attitude is not None and not self.adaptive
            else None)
        self._terms_u: tuple[float, ...] | None = None     # _input_terms of the last inputs
        self._terms: tuple = ()
        self._psi_trig: tuple[float, float, float] | None = None   # psi_d, s(psi_d), c(psi_d)

    def initial_state(self) -> list[float]:
        x = [0.0] * 4 + self.position.initial_state() + self.attitude.initial_state()
        if self.adaptive:
            x.append(self.p.lambda0)
        return x

    def initialize(self, t: float, x: list[float], u: Sequence[float]) -> list[float]:
        """Start the command filter at the desired attitude of the initial inputs, at rest."""
        x = list(x)
        lam = x[-1] if self.adaptive else self.inv_mass
        law = self._law(x, lam, self._input_terms(u)[2], self._law_constants)
        x[0], x[1], x[2], x[3] = law[3], 0.0, law[4], 0.0
        return x

    def held_system(self, u: Sequence[float]) -> tuple[Callable[..., tuple[float, ...]],
                                                       tuple[tuple, tuple]] | None:
        """x' = :func:`hc_rhs` with the inputs ``u`` held (the HC; None for the others, whose
        :meth:`held_derivatives` is integrated): the position law's held terms are computed
        once, here (:meth:`_input_terms`)."""
        constants = self._hc_constants
        if constants is None:
            return None
        return hc_rhs, (self._input_terms(u)[2], constants)

    def held_derivatives(self, u: Sequence[float]) -> Callable[[float, Sequence[float]],
                                                                  tuple[float, ...]]:
        """x' = f(t, x) with the inputs ``u`` held: the command filter's derivatives, the laws'
        integrands (zeroed while their command saturates) and lambda^' (module doc). For the
        HC, the composition that :func:`hc_rhs` writes out (its reference in the tests)."""
        p = self.p
        psi_d, cc, held = self._input_terms(u)
        law, constants = self._law, self._law_constants
        # the command filter y'' = w^2 (y_raw - y) - 2 zeta w y' (filter_accel), its
        # constants w^2 and 2 zeta w taken out (the same products, in the same order)
        w2, c1 = self._filter_w2, self._filter_c1
        adaptive, lam0 = self.adaptive, self.inv_mass
        attitude_law = self._attitude_law
        if not adaptive and not self.attitude.state_names:      # BSC, HC
            def f(t: float, x: Sequence[float]) -> tuple[float, ...]:
                # steps 1-2: thrust, thrust direction, raw desired attitude (and I')
                _, _, _, phi_raw, theta_raw, _, d_pos = law(x, lam0, held, constants)
                # step 3: the command filter on phi_d, theta_d
                phi_fd, theta_fd = x[1], x[3]
                return (phi_fd, w2 * (phi_raw - x[0]) - c1 * phi_fd,
                        theta_fd, w2 * (theta_raw - x[2]) - c1 * theta_fd) + d_pos
            return f

        with_attitude_states = bool(self.attitude.state_names)

        def f_general(t: float, x: Sequence[float]) -> tuple[float, ...]:
            lam = x[-1] if adaptive else lam0
            thrust, ux, uy, phi_raw, theta_raw, sigma, d_pos = law(x, lam, held, constants)
            phi_fd, theta_fd = x[1], x[3]
            phi_fdd = w2 * (phi_raw - x[0]) - c1 * phi_fd
            theta_fdd = w2 * (theta_raw - x[2]) - c1 * theta_fd
            dx = (phi_fd, phi_fdd, theta_fd, theta_fdd) + d_pos
            if with_attitude_states:   # step 4, for its integrals and their freezing
                dx += tuple(attitude_law(u, psi_d, x, phi_fdd, theta_fdd)[3])
            if adaptive:
                dx += (adaptive_rate(p, lam, sigma, thrust, cc, ux, uy),)
            return dx
        return f_general

    def derivatives(self, t: float, x: Sequence[float], u: Sequence[float]) -> list[float]:
        return list(self.held_derivatives(u)(t, x))

    def output(self, t: float, x: Sequence[float], u: Sequence[float]) -> list[float]:
        psi_d, _, held = self._input_terms(u)
        lam = x[-1] if self.adaptive else self.inv_mass
        thrust, _, _, phi_raw, theta_raw, _, _ = self._law(x, lam, held, self._law_constants)
        w2, c1 = self._filter_w2, self._filter_c1
        L, M, N, _ = self._attitude_law(u, psi_d, x, w2 * (phi_raw - x[0]) - c1 * x[1],
                                        w2 * (theta_raw - x[2]) - c1 * x[3])
        return [thrust, L, M, N, x[0], x[2], psi_d, lam]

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
    def _input_terms(self, u: Sequence[float]) -> tuple[float, float, tuple]:
        """The terms of the law that depend on the inputs only: ``(psi_d, c(phi^) c(theta^),
        held)``, ``held`` what the position law reads of the inputs
        (:meth:`_held_position_terms`), kept for the outputs read after a step with the step's
        inputs. (The inputs are kept as a tuple: ``tuple(u)`` and the compare cost less than
        ``list(u)`` per step; psi_d is constant but for the turns: its sine and cosine are
        kept.)"""
        key = tuple(u)
        if key == self._terms_u:
            return self._terms
        psi_d = u[27]
        trig = self._psi_trig
        if trig is None or psi_d != trig[0]:
            trig = self._psi_trig = (psi_d, math.sin(psi_d), math.cos(psi_d))
        cc = math.cos(u[0]) * math.cos(u[1])
        terms = (psi_d, cc, self._held_position_terms(u, cc, trig[1], trig[2]))
        self._terms_u, self._terms = key, terms
        return terms

    def _position_law(self, u: Sequence[float], s_pos: Sequence[float], lam: float
                      ) -> tuple[float, float, float, float, float, list[float], list[float]]:
        """Steps 1 and 2 at the inputs ``u``, the position law's integrals ``s_pos`` and
        lambda^ ``lam``: ``(T, Ux, Uy, phi_d, theta_d, sigma, I')``, the raw (unfiltered)
        desired attitude and the integrands frozen while T or the tilt is clipped, from the
        errors e = zeta1 - (z_d, x_d, y_d), e' = zeta2 - (z_d', x_d', y_d') (reference vectors
        are ordered x, y, z). The plain composition of :meth:`position.evaluate
        <components.controllers.common.ITSMCChannels.evaluate>`, :func:`thrust_command` and
        :func:`desired_roll_pitch` that :meth:`_held_position_terms` with
        :func:`itsmc_position_law` or :func:`bsc_position_law`, and :func:`hc_rhs`, write out
        (the reference the tests hold them to)."""
        p = self.p
        e = (u[3] - u[20], u[4] - u[18], u[5] - u[19])
        ed = (u[9] - u[23], u[10] - u[21], u[11] - u[22])
        cc = math.cos(u[0]) * math.cos(u[1])
        v, sigma, d_pos = self.position.evaluate(e, ed, s_pos)
        thrust, ux, uy, t_sat = thrust_command(v[0], v[1], v[2], u[15], u[16], u[17],
                                               u[26], u[24], u[25], lam, cc, p.g,
                                               p.thrust_min, p.thrust_max)
        phi_raw, theta_raw, tilt_sat = desired_attitude(ux, uy, u[27], self.s_max)
        if d_pos:
            if t_sat:
                d_pos[0] = 0.0
            if tilt_sat or thrust <= 0.0:
                d_pos[1] = d_pos[2] = 0.0
        return thrust, ux, uy, phi_raw, theta_raw, sigma, d_pos

    def _held_position_terms(self, u: Sequence[float], cc: float, sp: float, cp: float) -> tuple:
        """What the held position law ``self._law(x, lam, held, self._law_constants)``
        (:func:`itsmc_position_law`, :func:`bsc_position_law` or :func:`fixed_position_law`)
        reads of the inputs ``u``:
        the terms of A_z, A_x, A_y that depend on the inputs only, with ``cc`` = c(phi^)
        c(theta^), ``sp, cp`` = s(psi_d), c(psi_d)."""
        if not self._itsmc_position:
            # BSC: v and sigma = e_b depend on the inputs only, and without lambda^ so does
            # the law: evaluated here (fixed_position_law gives it)
            v, sigma = self.position.prepare((u[3] - u[20], u[4] - u[18], u[5] - u[19]),
                                             (u[9] - u[23], u[10] - u[21], u[11] - u[22]))
            held = (v[0], v[1], v[2], tuple(sigma), u[15], u[16], u[17], u[26], u[24], u[25],
                    cc, sp, cp)
            return (held if self.adaptive
                    else bsc_position_law((), self.inv_mass, held, self._law_constants))
        # ITSMCChannels.prepare written out: e' and I' = w sig^a1(e') + tau sig^a2(e),
        # sig(e, a) = copysign(|e|^a, e)
        w, tau, a1, a2 = self._itsmc_gains
        e_z, e_x, e_y = u[3] - u[20], u[4] - u[18], u[5] - u[19]
        ed_z, ed_x, ed_y = u[9] - u[23], u[10] - u[21], u[11] - u[22]
        copysign = math.copysign
        # eqs. (35), (39), (40): A = g + d^_z - z_d'' + v_z, d^_x - x_d'' + v_x, d^_y - y_d'' + v_y;
        # mu^-1 c(phi^) c(theta^) of the non-adaptive law
        return (self._g + u[15] - u[26], u[16] - u[24], u[17] - u[25], self.inv_mass * cc, cc,
                sp, cp, ed_z, ed_x, ed_y,
                w * copysign(abs(ed_z) ** a1, ed_z) + tau * copysign(abs(e_z) ** a2, e_z),
                w * copysign(abs(ed_x) ** a1, ed_x) + tau * copysign(abs(e_x) ** a2, e_x),
                w * copysign(abs(ed_y) ** a1, ed_y) + tau * copysign(abs(e_y) ** a2, e_y))

    def _attitude_law(self, u: Sequence[float], psi_d: float, x: Sequence[float],
                      phi_fdd: float, theta_fdd: float
                      ) -> tuple[float, float, float, Sequence[float]]:
        """Step 4 at the filter states and the attitude law's integrals in ``x``:
        ``(L, M, N, I')``, the integrands frozen while their moment is clipped. The BSC
        attitude law (25)-(27) is written out here: ``BSCChannels.evaluate`` and
        :func:`moment_command` (the plain composition below, for the ITSMC attitude law and
        with ``_bsc_attitude`` None) with the gains, b constants and limits in
        ``_bsc_attitude`` (the same operations in the same order)."""
        e_psi = u[2] - psi_d
        if e_psi > math.pi or e_psi <= -math.pi:
            e_psi = wrap_angle(e_psi)
        bsc = self._bsc_attitude
        if bsc is not None:
            (ka_phi, ka_theta, ka_psi, kb_phi, kb_theta, kb_psi, b1, b2, b3, b4, b5, b6, b7, b8,
             b9, det, l_max, m_max, n_max) = bsc
            # e = (phi^ - phi_d, theta^ - theta_d, wrap(psi^ - psi_d)) and e' (estimates -
            # filter)
            e_phi, e_theta = u[0] - x[0], u[1] - x[2]
            ed_phi, ed_theta, ed_psi = u[6] - x[1], u[7] - x[3], u[8] - u[28]
            # v = e + k_b e_b + k_a e' with e_b = e' + k_a e (the paper's e2, e4, e6)
            v_phi = e_phi + kb_phi * (ed_phi + ka_phi * e_phi) + ka_phi * ed_phi
            v_theta = e_theta + kb_theta * (ed_theta + ka_theta * e_theta) + ka_theta * ed_theta
            v_psi = e_psi + kb_psi * (ed_psi + ka_psi * e_psi) + ka_psi * ed_psi
            # moment_command: [b3 b4; b4 b9] [L; N] = phi_d'' - F_phi - d^_phi - v_phi, ...,
            # b7 M = theta_d'' - F_theta - d^_theta - v_theta, at p^, q^, r^ = zeta2
            p, q, r = u[6], u[7], u[8]
            rhs_phi = phi_fdd - (b1 * r + b2 * p) * q - u[12] - v_phi
            rhs_theta = theta_fdd - (b5 * p * r - b6 * (p * p - r * r)) - u[13] - v_theta
            rhs_psi = u[29] - (b8 * p - b2 * r) * q - u[14] - v_psi
            l_raw = (b9 * rhs_phi - b4 * rhs_psi) / det
            n_raw = (b3 * rhs_psi - b4 * rhs_phi) / det
            m_raw = rhs_theta / b7
            return (-l_max if l_raw < -l_max else l_max if l_raw > l_max else l_raw,
                    -m_max if m_raw < -m_max else m_max if m_raw > m_max else m_raw,
                    -n_max if n_raw < -n_max else n_max if n_raw > n_max else n_raw, ())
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


# -- the position laws with the inputs held, and the HC's x' ---------------------------------------
def itsmc_position_law(x: Sequence[float], lam: float, held: tuple, constants: tuple) -> tuple:
    """Steps 1 and 2 of the ITSMC position law (35), (39), (40) at the controller state ``x``
    (its integrals I_z, I_x, I_y) and lambda^ ``lam`` (1/mass for a non-adaptive law), with
    the inputs held in ``held`` (:meth:`ControllerBlock._held_position_terms`):
    ``(T, Ux, Uy, phi_d, theta_d, S, I')``, the raw desired attitude and the integrands frozen
    while T or the tilt is clipped. ``ITSMCChannels.stage``, :func:`thrust_command` and
    :func:`desired_roll_pitch` written out, with what depends on the inputs only taken out
    (the same operations in the same order as :meth:`ControllerBlock._position_law`, so the
    same numbers)."""
    a_z0, a_x0, a_y0, lam_cc0, cc, sp, cp, ed_z, ed_x, ed_y, di_z, di_x, di_y = held
    t_min, t_max, s_max, nabla, eps, inv_phi, adaptive, asin, cos = constants
    # ITSMCChannels.stage: S = e' + I, v = I' + nabla S + eps sat(S/Phi)
    s_z, s_x, s_y = ed_z + x[4], ed_x + x[5], ed_y + x[6]
    q_z, q_x, q_y = s_z * inv_phi, s_x * inv_phi, s_y * inv_phi
    q_z = -1.0 if q_z < -1.0 else 1.0 if q_z > 1.0 else q_z
    q_x = -1.0 if q_x < -1.0 else 1.0 if q_x > 1.0 else q_x
    q_y = -1.0 if q_y < -1.0 else 1.0 if q_y > 1.0 else q_y
    # thrust_command: T = A_z / (lambda c c) clipped, (Ux, Uy) = (A_x, A_y) / (lambda T)
    t_raw = ((a_z0 + (di_z + nabla * s_z + eps * q_z)) / (lam * cc if adaptive else lam_cc0)
             if cc > 0.0 else t_min)
    thrust = t_min if t_raw < t_min else t_max if t_raw > t_max else t_raw
    if thrust > 0.0:
        k = 1.0 / (lam * thrust)
        ux = k * (a_x0 + (di_x + nabla * s_x + eps * q_x))
        uy = k * (a_y0 + (di_y + nabla * s_y + eps * q_y))
    else:
        ux = uy = 0.0
    # desired_roll_pitch: phi_d = asin(Ux s(psi_d) - Uy c(psi_d)),
    # theta_d = asin((Ux c(psi_d) + Uy s(psi_d)) / c(phi_d)), arguments clipped
    tilt_sat = thrust <= 0.0
    a = ux * sp - uy * cp
    if a > s_max:
        a, tilt_sat = s_max, True
    elif a < -s_max:
        a, tilt_sat = -s_max, True
    phi_raw = asin(a)
    b = (ux * cp + uy * sp) / cos(phi_raw)
    if b > s_max:
        b, tilt_sat = s_max, True
    elif b < -s_max:
        b, tilt_sat = -s_max, True
    # I', frozen while T (I_z) or the tilt (I_x, I_y) is clipped
    d_z = 0.0 if thrust != t_raw else di_z
    d_pos = (d_z, 0.0, 0.0) if tilt_sat else (d_z, di_x, di_y)
    return thrust, ux, uy, phi_raw, asin(b), (s_z, s_x, s_y), d_pos


def bsc_position_law(x: Sequence[float], lam: float, held: tuple, constants: tuple) -> tuple:
    """Steps 1 and 2 of the BSC position law (28)-(30) (ABSC: (46)-(48)) at lambda^ ``lam``
    (1/mass for the BSC), with the inputs held in ``held``: ``(T, Ux, Uy, phi_d, theta_d,
    e_b, ())``, :meth:`ControllerBlock._position_law` without states (``x`` is not read)."""
    v_z, v_x, v_y, sigma, d_z, d_x, d_y, acc_z, acc_x, acc_y, cc, sp, cp = held
    g, t_min, t_max, s_max = constants
    thrust, ux, uy, _ = thrust_command(v_z, v_x, v_y, d_z, d_x, d_y, acc_z, acc_x, acc_y, lam,
                                       cc, g, t_min, t_max)
    phi_raw, theta_raw, _ = desired_roll_pitch(ux, uy, sp, cp, s_max)
    return thrust, ux, uy, phi_raw, theta_raw, sigma, ()


def fixed_position_law(x: Sequence[float], lam: float, held: tuple, constants: tuple
                       ) -> tuple:
    """The BSC position law (28)-(30) without lambda^: fixed over a step, ``held`` is its
    value (:func:`bsc_position_law` at 1/mass, evaluated once per step)."""
    return held


def hc_rhs(t: float, x: Sequence[float], held: tuple, constants: tuple) -> tuple[float, ...]:
    """x' of the HC with the inputs held (``ControllerBlock.held_system``): the ITSMC
    position law (35), (39), (40) of :func:`itsmc_position_law` (non-adaptive, at 1/mass)
    and the command filter on its raw desired attitude, in the form that
    :func:`components.fusion.rk4_fused` fuses with the RK4 step (the same operations in the
    same order as ``held_derivatives``, so the same numbers). ``held``: the held terms of
    :meth:`ControllerBlock._held_position_terms`; ``constants``: ``_hc_constants``."""
    a_z0, a_x0, a_y0, lam_cc0, cc, sp, cp, ed_z, ed_x, ed_y, di_z, di_x, di_y = held
    t_min, t_max, s_max, nabla, eps, inv_phi, inv_mass, w2, c1, asin, cos = constants
    phi_d, phi_fd, theta_d, theta_fd, i_z, i_x, i_y = x
    # ITSMCChannels.stage: S = e' + I, v = I' + nabla S + eps sat(S/Phi)
    s_z, s_x, s_y = ed_z + i_z, ed_x + i_x, ed_y + i_y
    q_z, q_x, q_y = s_z * inv_phi, s_x * inv_phi, s_y * inv_phi
    q_z = -1.0 if q_z < -1.0 else 1.0 if q_z > 1.0 else q_z
    q_x = -1.0 if q_x < -1.0 else 1.0 if q_x > 1.0 else q_x
    q_y = -1.0 if q_y < -1.0 else 1.0 if q_y > 1.0 else q_y
    # thrust_command: T = A_z / (mu^-1 c c) clipped, (Ux, Uy) = (A_x, A_y) / (mu^-1 T)
    t_raw = (a_z0 + (di_z + nabla * s_z + eps * q_z)) / lam_cc0 if cc > 0.0 else t_min
    thrust = t_min if t_raw < t_min else t_max if t_raw > t_max else t_raw
    if thrust > 0.0:
        k = 1.0 / (inv_mass * thrust)
        ux = k * (a_x0 + (di_x + nabla * s_x + eps * q_x))
        uy = k * (a_y0 + (di_y + nabla * s_y + eps * q_y))
    else:
        ux = uy = 0.0
    # desired_roll_pitch: phi_d = asin(Ux s(psi_d) - Uy c(psi_d)),
    # theta_d = asin((Ux c(psi_d) + Uy s(psi_d)) / c(phi_d)), arguments clipped
    tilt_sat = thrust <= 0.0
    a = ux * sp - uy * cp
    if a > s_max:
        a, tilt_sat = s_max, True
    elif a < -s_max:
        a, tilt_sat = -s_max, True
    phi_raw = asin(a)
    b = (ux * cp + uy * sp) / cos(phi_raw)
    if b > s_max:
        b, tilt_sat = s_max, True
    elif b < -s_max:
        b, tilt_sat = -s_max, True
    # I', frozen while T (I_z) or the tilt (I_x, I_y) is clipped
    d_z = 0.0 if thrust != t_raw else di_z
    if tilt_sat:
        d_x = d_y = 0.0
    else:
        d_x, d_y = di_x, di_y
    # the command filter y'' = w^2 (y_raw - y) - 2 zeta w y' on phi_d, theta_d
    return (phi_fd, w2 * (phi_raw - phi_d) - c1 * phi_fd, theta_fd,
            w2 * (asin(b) - theta_d) - c1 * theta_fd, d_z, d_x, d_y)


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
