"""Wind: turbulence, mean wind, discrete gust and the drag they cause.

See model.md, 'Disturbance: wind'.

Turbulence: the von Karman or Dryden forming filters of :mod:`components.turbulence` (``model``;
their equations there), driven by Gaussian white noise held over ``sample_period``.

Airspeed and altitude: V = max(|v - W_mean|, airspeed_min); h = max(-z, altitude_min).

Axes and mean wind. The mean wind is horizontal,
W_mean = mean_speed (cos chi, sin chi, 0) (NED), chi = ``mean_direction``, the direction the
wind blows TOWARD, from north (x) toward east (y). Turbulence u is along the mean wind
(along x when mean_speed = 0), v is the horizontal crosswind 90 deg to the right of u, w is
vertical, positive down. The turbulence field is homogeneous: the position input enters only
through the altitude.

Discrete gust (MIL-F-8785C '1-cosine', in time; off when ``gust_amplitude`` is zero), with
tau = t - gust_start, D = gust_length, A = gust_amplitude (NED)::

    gust_shape = "8785c": 0 (tau < 0), A/2 (1 - cos(pi tau/D)) (0 <= tau <= D), A (tau > D)
    gust_shape = "pulse": A/2 (1 - cos(2 pi tau/D)) for 0 <= tau <= D, else 0

Drag (model.md, P), with gust = turbulence + discrete gust (output ``gust``, excluding the
mean wind)::

    v_rel = v - (W_mean + gust)                      (NED)
    b     = Rz(psi)^T v_rel                          (yaw-rotated body axes)
    F_b,i = -0.5 rho C_D A_i |b_i| b_i               (i = x, y, z)
    force  = Rz(psi) F_b                             (N, NED)
    moment = (h_cp F_b,y, -h_cp F_b,x, 0)            (N.m, body; centre of pressure h_cp above
                                                      the centre of gravity)

Roll and pitch are not used (the areas are those of the yaw-rotated airframe). The plant turns
force and moment into the disturbances of eq. (1): d_{x,y,z} = F/m, d_phi = M_x/I_x, ...
"""
from __future__ import annotations

import math
import random
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from . import turbulence as _turbulence
from .block import Block, HeldNoise, Signal
from .parameters import param
from .turbulence import (
    EXCEEDANCE_LEVELS,
    FILTERS,
    FIRST_STATE,
    INTENSITIES,
    KT,
    LEVEL_OF_INTENSITY,
    MODELS,
    W20_KT,
    TurbulenceScales,
    dryden_coefficients,
    dryden_rhs,
    dryden_velocities,
    flat_forms,
    scale_values,
    stationary_factor,
    still_rhs,
    von_karman_coefficients,
    von_karman_rhs,
    von_karman_velocities,
)

#: The equations implemented (the turbulence model's and this module's documentation), for the
#: FMU documentation page.
EQUATIONS = f"{_turbulence.__doc__}\n{__doc__}"

@dataclass(frozen=True)
class WindParams:
    """Parameters of the wind block (model.md 'Disturbance: wind'; P = proposal)."""

    model: str = param("von_karman_8785c", "-", "turbulence forming filters", choices=MODELS)
    intensity: str = param("light", "-", "turbulence level: W20 = 15 / 30 / 45 kt for light / "
                           "moderate / severe, or 'custom' to use w20", choices=INTENSITIES)
    w20: float = param(15.0 * KT, "m/s", "wind speed at 20 ft (6 m), W20; used only when "
                       "intensity = 'custom'", ge=0.0)
    exceedance: str = param("auto", "-", "probability of exceedance of the high-altitude "
                            "(> 1000 ft) intensity table; 'auto': 1e-2 / 1e-3 / 1e-5 for light / "
                            "moderate / severe (custom: the nearest of these by W20)",
                            choices=("auto",) + EXCEEDANCE_LEVELS)
    altitude_min: float = param(3.0, "m", "lowest altitude h_min used for the scale lengths (P)",
                                gt=0.0)
    airspeed_min: float = param(5.0, "m/s", "lowest airspeed V_min used by the filters (they "
                                "are singular at V = 0) (P)", gt=0.0)
    sample_period: float = param(0.01, "s", "noise sample time Ts: the white noise (variance "
                                 "pi/Ts) is held over Ts (P)", gt=0.0)
    seed: int = param(1, "-", "seed of the turbulence random generator (Python's "
                      "random.Random, Mersenne Twister)", ge=0)
    start_stationary: bool = param(True, "-", "start the filter states from their stationary "
                                   "distribution (else at zero)")
    mean_speed: float = param(3.0, "m/s", "mean (horizontal) wind speed (P)", ge=0.0)
    mean_direction: float = param(0.0, "rad", "direction the mean wind blows TOWARD, from north "
                                  "(x) toward east (y)")
    gust_start: float = param(0.0, "s", "start time of the discrete gust", ge=0.0)
    gust_length: float = param(1.0, "s", "duration of the discrete gust's 1-cosine ramp "
                               "('8785c') or pulse ('pulse')", gt=0.0)
    gust_amplitude: tuple = param((0.0, 0.0, 0.0), "m/s", "discrete gust amplitude, NED "
                                  "(all zero: no discrete gust)")
    gust_shape: str = param("8785c", "-", "discrete gust shape: '8785c' ramps to the amplitude "
                            "and holds it (MIL-F-8785C), 'pulse' returns to zero",
                            choices=("8785c", "pulse"))
    rho: float = param(1.225, "kg/m3", "air density rho", gt=0.0)
    drag_coefficient: float = param(1.1, "1", "drag coefficient C_D (P)", ge=0.0)
    area: tuple = param((0.2, 0.9, 0.4), "m2", "reference areas A_x, A_y, A_z in yaw-rotated "
                        "body axes (A_y large: the wings) (P)", ge=0.0)
    cp_height: float = param(0.05, "m", "height h_cp of the centre of pressure above the centre "
                             "of gravity (P)")
    max_step: float = param(0.01, "s", "internal RK4 integration step", gt=0.0)


class Wind(HeldNoise, Block):
    """Turbulence (von Karman / Dryden), mean wind, discrete gust and quadratic drag.

    See model.md, 'Disturbance: wind'; the equations are in the module documentation.

    ``max_step`` = 0.01 s: the fastest filter pole is -11.14 V/L_w (von Karman v, w; -V/L_w
    for Dryden). Hovering (V = V_min = 5 m/s) at h >= 3 m it is at most 18.6 rad/s, so RK4 runs
    at |lambda h| <= 0.19 (relative error per step ~ (lambda h)^5/120 < 3e-6); it stays accurate
    (|lambda h| < 0.6) up to V/L_w = 5 1/s and becomes unstable above V/L_w = 25 1/s
    (|lambda h| = 2.78): fast flight close to the ground needs a smaller ``max_step``.
    """

    model_name = "BiplaneWind"
    Params = WindParams
    inputs = (
        Signal("position", 3, "m", "vehicle position x, y, z (NED; altitude h = -z)",
               labels=("x", "y", "z")),
        Signal("velocity", 3, "m/s", "vehicle velocity (NED)", labels=("x", "y", "z")),
        Signal("attitude", 3, "rad", "vehicle attitude phi, theta, psi (only psi is used)",
               labels=("phi", "theta", "psi")),
    )
    outputs = (
        Signal("gust", 3, "m/s", "gust velocity: turbulence + discrete gust, without the mean "
               "wind (NED)", labels=("x", "y", "z")),
        Signal("force", 3, "N", "aerodynamic drag force on the vehicle (NED)",
               labels=("x", "y", "z")),
        Signal("moment", 3, "N.m", "aerodynamic moment on the vehicle (body axes)",
               labels=("x", "y", "z")),
        Signal("airspeed", 1, "m/s", "airspeed V = max(|v - W_mean|, airspeed_min) used by the "
               "turbulence filters", start=5.0),
    )
    state_names = ("z_u1", "z_u2", "z_v1", "z_v2", "z_v3", "z_w1", "z_w2", "z_w3")
    direct_feedthrough = True   # the drag force depends on the velocity input
    equations = EQUATIONS       # the module documentation (``__doc__`` here is the class's)

    def setup(self) -> None:
        """Derive the turbulence model's switches, the noise set-up and the constant wind terms."""
        p = self.p
        self.max_step = p.max_step
        self.turbulent = p.model != "none"
        self.dryden = p.model == "dryden"
        self.sample_period = p.sample_period if self.turbulent else None
        self.rng = random.Random(int(p.seed))
        self.noise = [0.0, 0.0, 0.0]
        # turbulence level
        self.w20 = p.w20 if p.intensity == "custom" else W20_KT[p.intensity] * KT
        if p.exceedance != "auto":
            self.level = p.exceedance
        elif p.intensity == "custom":
            kt = self.w20 / KT
            self.level = "1e-2" if kt < 22.5 else "1e-3" if kt < 37.5 else "1e-5"
        else:
            self.level = LEVEL_OF_INTENSITY[p.intensity]
        # axes and mean wind (constant)
        chi = p.mean_direction
        c, s = (math.cos(chi), math.sin(chi)) if p.mean_speed > 0.0 else (1.0, 0.0)
        self.e_u = (c, s)              # u axis (horizontal), v axis = (-s, c)
        self.w_mean = (p.mean_speed * math.cos(chi), p.mean_speed * math.sin(chi))
        ax, ay, az = p.area
        q = 0.5 * p.rho * p.drag_coefficient
        self.drag = (q * ax, q * ay, q * az)
        self.gust_on = any(v != 0.0 for v in p.gust_amplitude)
        # filter structure and stationary covariance factors
        self.filters = FILTERS.get(p.model)
        self.chol = ([stationary_factor(*f) for f in self.filters or ()] if self.turbulent
                     else [])
        # the filters as coefficients() reads them, their x' and output velocities
        self._forms = flat_forms(self.filters) if self.filters is not None else ()
        self._axes = dryden_coefficients if self.dryden else von_karman_coefficients
        self._rhs = (dryden_rhs if self.dryden else von_karman_rhs) if self.turbulent \
            else still_rhs
        self._velocities = dryden_velocities if self.dryden else von_karman_velocities
        self._key: tuple | None = None
        self._coef: tuple = ()
        # the scale lengths' model of the filters: MIL-HDBK-1797's T_v = 2 L_v / V with its
        # halved L_v is 8785c's L_v / V, the same number (the factors 0.5 and 2 are exact), so
        # 8785c's L serve both
        self._scale_model = "dryden" if self.dryden else "von_karman_8785c"
        # what coefficients() reads: the mean wind, V_min, Ts; and h_min
        self._coef_params = (*self.w_mean, p.airspeed_min, p.sample_period)
        self._h_min = p.altitude_min
        # drag: -k_i (kx, ky, kz negated once), the moment arm and its negative
        self._drag = (-self.drag[0], -self.drag[1], -self.drag[2], p.cp_height, -p.cp_height)

    # -- turbulence parameters from the inputs -------------------------------------------------
    def scales(self, h: float) -> TurbulenceScales:
        """Scale lengths (m) and intensities (m/s) of this block at altitude ``h`` (m).

        With ``altitude_min`` applied, as its standard defines them (MIL-HDBK-1797's halved L_v, L_w
        for ``von_karman_1797``).
        """
        return TurbulenceScales(*self._scales(h, self.p.model if self.turbulent
                                              else "von_karman_8785c"))

    def _scales(self, h: float, model: str) -> tuple[float, ...]:
        """:func:`components.turbulence.scale_values` at h = max(h, altitude_min)."""
        h_min = self._h_min
        return scale_values(h_min if h_min > h else h, self.w20, self.level, model)

    def airspeed(self, u: Sequence[float]) -> float:
        """V = max(|v - W_mean|, airspeed_min) (m/s) from the flat input ``u``."""
        return self.coefficients(u)[5]

    def coefficients(self, u: Sequence[float]) -> tuple:
        """Filter coefficients ``(c, g_u, g_v, g_w, weights, V)`` for the inputs ``u``.

        They are cached while z and v are unchanged.

        ``c``: per axis 1/T and the companion coefficients d_j/(d_n T) (what
        :func:`von_karman_rhs` or :func:`dryden_rhs` reads); ``g``: the noise gains
        sqrt(k T/Ts)/(d_n T) (noise of variance pi/Ts = sqrt(pi/Ts) x standard normal);
        ``weights``: the output weights s c_j; then the airspeed V. Without turbulence
        ``((), 0.0, 0.0, 0.0, (), V)``.
        """
        key = (u[2], u[3], u[4], u[5])
        if key == self._key:
            return self._coef
        # V = max(|v - W_mean|, airspeed_min)
        wx, wy, v_min, Ts = self._coef_params
        dx, dy, dz = u[3] - wx, u[4] - wy, u[5]
        V = math.sqrt(dx * dx + dy * dy + dz * dz)
        if v_min > V:
            V = v_min
        if self.turbulent:
            L_u, L_v, L_w, s_u, s_v, s_w = self._scales(-u[2], self._scale_model)
            coef = self._axes(self._forms, Ts, V, L_u, L_v, L_w, s_u, s_v, s_w)
        else:
            coef = ((), 0.0, 0.0, 0.0, (), V)
        self._key, self._coef = key, coef
        return coef

    # -- the block -----------------------------------------------------------------------------
    def initialize(self, t: float, x: list[float], u: Sequence[float]) -> list[float]:
        """Draw the filter states from their stationary distribution (``start_stationary``)."""
        if not (self.turbulent and self.p.start_stationary):
            return x
        x = list(x)
        gauss = self.rng.gauss
        for first, chol in zip(FIRST_STATE, self.chol):
            xi = [gauss(0.0, 1.0) for _ in chol]
            x[first:first + len(chol)] = [sum(c * e for c, e in zip(row, xi)) for row in chol]
        return x

    def held_system(self, u: Sequence[float]) -> tuple[Callable[..., tuple[float, ...]],
                                                       tuple]:
        """The derivative x' of the forming filters with the inputs and the held noise fixed.

        See the module doc, 'Realisation', :func:`von_karman_rhs` and :func:`dryden_rhs`; the
        coefficients and the noise terms are computed once, here.
        """
        if not self.turbulent:
            return still_rhs, ()
        c, g_u, g_v, g_w, _, _ = self.coefficients(u)
        n0, n1, n2 = self.noise
        return self._rhs, (c, g_u * n0, g_v * n1, g_w * n2)

    def turbulence(self, x: Sequence[float], u: Sequence[float]) -> tuple[float, float, float]:
        """Turbulence velocities (u along the mean wind, v crosswind, w down), m/s."""
        if not self.turbulent:
            return 0.0, 0.0, 0.0
        velocities = self._velocities
        return velocities(x, self.coefficients(u)[4])

    def discrete_gust(self, t: float) -> tuple[float, float, float]:
        """The 1-cosine discrete gust at time ``t`` (m/s, NED)."""
        if not self.gust_on:
            return 0.0, 0.0, 0.0
        p = self.p
        tau = t - p.gust_start
        D = p.gust_length
        if tau < 0.0:
            f = 0.0
        elif p.gust_shape == "pulse":
            f = 0.5 * (1.0 - math.cos(2.0 * math.pi * tau / D)) if tau <= D else 0.0
        else:
            f = 0.5 * (1.0 - math.cos(math.pi * tau / D)) if tau <= D else 1.0
        a = p.gust_amplitude
        return f * a[0], f * a[1], f * a[2]

    def output(self, t: float, x: Sequence[float], u: Sequence[float]) -> list[float]:
        """The gust velocity (turbulence and gust), the drag force and moment, the airspeed."""
        _, _, _, _, w, V = self.coefficients(u)
        if self.turbulent:                    # turbulence(x, u), the weights read once
            velocities = self._velocities
            tu, tv, tw = velocities(x, w)
        else:
            tu = tv = tw = 0.0
        cu, su = self.e_u
        gx, gy, gz = cu * tu - su * tv, su * tu + cu * tv, tw
        if self.gust_on:
            dx, dy, dz = self.discrete_gust(t)
            gx, gy, gz = gx + dx, gy + dy, gz + dz
        wx, wy = self.w_mean
        rx, ry, rz = u[3] - wx - gx, u[4] - wy - gy, u[5] - gz
        psi = u[8]
        c_psi, s_psi = math.cos(psi), math.sin(psi)
        # b = Rz(psi)^T v_rel (b_y = -s rx + c ry, written c ry - s rx: the same number)
        bx, by = c_psi * rx + s_psi * ry, c_psi * ry - s_psi * rx
        nkx, nky, nkz, h, nh = self._drag          # -k_i = -0.5 rho C_D A_i; h_cp, -h_cp
        fx, fy, fz = nkx * abs(bx) * bx, nky * abs(by) * by, nkz * abs(rz) * rz
        return [gx, gy, gz, c_psi * fx - s_psi * fy, s_psi * fx + c_psi * fy, fz, h * fy, nh * fx,
                0.0, V]

    # -- held white noise ----------------------------------------------------------------------
    def sample(self, k: int, t: float, x: list[float]) -> list[float]:
        """Draw new white noise for the three filters at sample instant ``k``; ``x`` stays."""
        gauss = self.rng.gauss
        self.noise = [gauss(0.0, 1.0), gauss(0.0, 1.0), gauss(0.0, 1.0)]
        return x
