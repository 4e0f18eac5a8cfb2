"""Wind: von Karman / Dryden turbulence, mean wind, discrete gust and the drag they cause
(model.md 'Disturbance: wind'; the paper, Section 5, uses von Karman gusts [41] but gives no model).

Turbulence. Three forming filters driven by Gaussian white noise, with the airspeed ``V`` and
the scale lengths ``L`` and intensities ``s`` of MIL-F-8785C / MIL-HDBK-1797 (as Simulink's
continuous von Karman and Dryden blocks). ``model`` selects the filters::

    von_karman_8785c (default), T = L/V for every axis:
      H_u(s) = s_u sqrt(2 L_u/(pi V)) (1 + 0.25 T_u s) / (1 + 1.357 T_u s + 0.1987 T_u^2 s^2)
      H_v(s) = s_v sqrt(L_v/(pi V)) (1 + 2.7478 T_v s + 0.3398 T_v^2 s^2)
               / (1 + 2.9958 T_v s + 1.9754 T_v^2 s^2 + 0.1539 T_v^3 s^3)
      H_w(s): as H_v with L_w, s_w
    von_karman_1797: the same filters with 2 L_v, 2 L_w in place of L_v, L_w
      (T_v = 2 L_v/V, gain s_v sqrt(2 L_v/(pi V))), and MIL-HDBK-1797's own scale lengths,
      which are half of 8785C's for v and w (2 L_w = h, L_u = 2 L_v): at every altitude this
      gives the same spectra, hence the same wind, as von_karman_8785c.
    dryden (MIL-F-8785C):
      H_u(s) = s_u sqrt(2 L_u/(pi V)) / (1 + T_u s)
      H_v(s) = s_v sqrt(L_v/(pi V)) (1 + sqrt(3) T_v s) / (1 + T_v s)^2,  H_w likewise
    none: no turbulence (mean wind and discrete gust only).

They approximate the spectra (spatial frequency Omega = omega / V, one-sided)::

    Phi_u(Omega) = s_u^2 (2 L_u/pi) / (1 + (1.339 L_u Omega)^2)^(5/6)
    Phi_v(Omega) = s_v^2 (L_v/pi) (1 + (8/3)(1.339 L_v Omega)^2) / (1 + (1.339 L_v Omega)^2)^(11/6)
    Dryden: Phi_u = s_u^2 (2 L_u/pi) / (1 + (L_u Omega)^2),
            Phi_v = s_v^2 (L_v/pi) (1 + 3 (L_v Omega)^2) / (1 + (L_v Omega)^2)^2

Realisation: each H = s sqrt(k T/pi) N(T s) / D(T s) (k = 2 for u, 1 for v, w) is a
controllable canonical (companion) form in the scaled variable T s, states z_1..z_n::

    z_i' = z_(i+1) / T                                    (i < n)
    z_n' = (sqrt(k T/pi) n - d_0 z_1 - ... - d_(n-1) z_n) / (d_n T)
    y    = s (c_0 z_1 + ... + c_(n-1) z_n)

with D = d_0 + d_1 (Ts) + ... + d_n (Ts)^n, N = c_0 + c_1 (Ts) + .... T and s follow the inputs
(time-varying coefficients); in these states the stationary covariance of z does not depend on V
or L, so a change of airspeed or altitude changes only the time scale and the output gain.
Eight states: u (2), v (3), w (3); the Dryden filters use z_u1, z_v1..2, z_w1..2.
The noise n is Gaussian, of variance pi/Ts, held over the noise sample time Ts
(``sample_period``): its spectrum is flat (1/2 per rad/s, two-sided) below ~1/Ts, so the output
std is the filter's sigma (0.96-0.97 s for the von Karman rational forms). Three standard normals
are drawn per sample from the standard library's ``random.Random(seed)`` (Mersenne Twister,
``gauss``: the same seed gives the same wind, bit for bit); with ``start_stationary`` the filter
states start from their stationary distribution (drawn from the same generator), else at 0.

Airspeed and altitude: V = max(|v - W_mean|, airspeed_min); h = max(-z, altitude_min).

Scale lengths and intensities (h in ft, W20 = wind at 20 ft; s_w = 0.1 W20 is a ratio, so
any speed unit works): W20 = 15 / 30 / 45 kt for light / moderate / severe (``intensity``), or
``w20`` for custom. MIL-F-8785C::

    h <= 1000 ft:  L_w = h,  L_u = L_v = h / (0.177 + 0.000823 h)^1.2
                   s_w = 0.1 W20,  s_u = s_v = s_w / (0.177 + 0.000823 h)^0.4
    h >= 2000 ft:  L_u = L_v = L_w = 2500 ft (von Karman) or 1750 ft (Dryden)
                   s_u = s_v = s_w = the exceedance-probability table of MIL-F-8785C Fig. 7
                   (MIL-HDBK-1797 repeats it), linear in altitude, at probability
                   1e-2 (light), 1e-3 (moderate), 1e-5 (severe) or ``exceedance``
    in between:    L and s linear in h between their values at 1000 ft (L = 1000 ft,
                   s = 0.1 W20 for every axis: the low-altitude model is isotropic there) and
                   at 2000 ft.

(Simulink interpolates the two models' outputs between 1000 and 2000 ft; interpolating their
parameters needs one filter set and is continuous in h.) With MIL-HDBK-1797, L_v and L_w are
halved. Example (model.md): h = 10 m, light: L_u = 67.4 m, L_w = 10 m, s_u = 1.46 m/s,
s_w = 0.77 m/s.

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

Speed (issue 11): the filter coefficients depend on V and h, which change at every step (h to
the last bit too, except while the altitude is clamped at ``altitude_min`` on the ground: a
cache by h would hit in ~2 % of the default flight), so they are computed once per step
(:meth:`Wind.coefficients`, cached for the outputs read after the step) with no operation that
does not change the number: the filters are normalised to N(0) = D(0) = 1 and k = 2, 1, 1
(checked at set-up), so the products with d_0, c_0 and k = 1 (exactly x 1.0) are left out;
MIL-HDBK-1797's T_v = 2 (L_v / 2) / V is 8785c's L_v / V to the bit (scaling by 2 is exact),
so the per-step path uses 8785c's L for both; ``max`` is a comparison; the coefficients come
as the tuple the rhs unpacks, the noise gains and the output weights apart (no placeholders,
no index arithmetic). The drag's -k_i and -h_cp are constants, and
b_y = -s rx + c ry is c ry - s rx (x + (-y) is x - y in IEEE 754, addition commutes). The same
numbers, to the bit (``tests/components/test_wind.py``, the default scenario's results).
"""
from __future__ import annotations

import math
import random
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import NamedTuple

from .block import Block, HeldNoise, Signal
from .parameters import param

#: The equations implemented (the module documentation), for the FMU documentation page.
EQUATIONS = __doc__

FT = 0.3048            # m per ft
KT = 1852.0 / 3600.0   # m/s per kt

MODELS = ("von_karman_8785c", "von_karman_1797", "dryden", "none")
INTENSITIES = ("light", "moderate", "severe", "custom")
W20_KT = {"light": 15.0, "moderate": 30.0, "severe": 45.0}          # MIL-F-8785C Fig. 9
LEVEL_OF_INTENSITY = {"light": "1e-2", "moderate": "1e-3", "severe": "1e-5"}
EXCEEDANCE_LEVELS = ("2e-1", "1e-1", "1e-2", "1e-3", "1e-4", "1e-5", "1e-6")
#: High-altitude scale length, ft (MIL-F-8785C 3.7.2.1 / 3.7.2.2).
L_HIGH_FT = {"von_karman": 2500.0, "dryden": 1750.0}

#: MIL-F-8785C Fig. 7 (repeated in MIL-HDBK-1797): RMS turbulence intensity (ft/s) at medium and
#: high altitude for the probabilities of exceedance ``EXCEEDANCE_LEVELS`` (rows), at the
#: altitudes ``POE_ALTITUDES_FT`` (columns); linear between altitudes, held beyond the ends.
POE_ALTITUDES_FT = (500.0, 1750.0, 3750.0, 7500.0, 15000.0, 25000.0, 35000.0, 45000.0, 55000.0,
                    65000.0, 75000.0, 80000.0)
POE_SIGMA_FTPS = {
    "2e-1": (3.2, 2.2, 1.5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    "1e-1": (4.2, 3.6, 3.3, 1.6, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    "1e-2": (6.6, 6.9, 7.4, 6.7, 4.6, 2.7, 0.4, 0.0, 0.0, 0.0, 0.0, 0.0),
    "1e-3": (8.6, 9.6, 10.6, 10.1, 8.0, 6.6, 5.0, 4.2, 2.7, 0.0, 0.0, 0.0),
    "1e-4": (11.8, 13.0, 16.0, 15.1, 11.6, 9.7, 8.1, 8.2, 7.9, 4.9, 3.2, 2.1),
    "1e-5": (15.6, 17.6, 23.0, 23.6, 22.1, 20.0, 16.0, 15.1, 12.1, 7.9, 6.2, 5.1),
    "1e-6": (18.7, 21.5, 28.4, 30.2, 30.7, 31.0, 25.2, 23.1, 17.5, 10.7, 8.4, 7.2),
}

# Forming filters H = s sqrt(k T / pi) N(T s) / D(T s): (k, N ascending, D ascending) per axis.
_VK_U = (2.0, (1.0, 0.25), (1.0, 1.357, 0.1987))
_VK_VW = (1.0, (1.0, 2.7478, 0.3398), (1.0, 2.9958, 1.9754, 0.1539))
_DRYDEN_U = (2.0, (1.0,), (1.0, 1.0))
_DRYDEN_VW = (1.0, (1.0, math.sqrt(3.0)), (1.0, 2.0, 1.0))
FILTERS = {"von_karman_8785c": (_VK_U, _VK_VW, _VK_VW),
           "von_karman_1797": (_VK_U, _VK_VW, _VK_VW),
           "dryden": (_DRYDEN_U, _DRYDEN_VW, _DRYDEN_VW)}
#: Index of each axis' first state in the 8-state vector (u: 2, v: 3, w: 3 states).
_FIRST_STATE = (0, 2, 5)


class TurbulenceScales(NamedTuple):
    """Scale lengths (m) and intensities (m/s) as the selected standard defines them."""

    L_u: float
    L_v: float
    L_w: float
    sigma_u: float
    sigma_v: float
    sigma_w: float


def poe_sigma(level: str, h_ft: float) -> float:
    """RMS intensity (ft/s) of the exceedance table at probability ``level`` and altitude ft."""
    row, hs = POE_SIGMA_FTPS[level], POE_ALTITUDES_FT
    if h_ft <= hs[0]:
        return row[0]
    for i in range(1, len(hs)):
        if h_ft <= hs[i]:
            f = (h_ft - hs[i - 1]) / (hs[i] - hs[i - 1])
            return row[i - 1] + f * (row[i] - row[i - 1])
    return row[-1]


def turbulence_scales(h: float, w20: float, level: str, model: str) -> TurbulenceScales:
    """Scale lengths and intensities at altitude ``h`` (m) for wind ``w20`` (m/s at 20 ft).

    Parameters
    ----------
    h : float
        Altitude above ground, m (> 0; the block clamps it to ``altitude_min`` first).
    w20 : float
        Mean wind speed at 20 ft (6 m), m/s.
    level : str
        Probability of exceedance for altitudes above 1000 ft, one of ``EXCEEDANCE_LEVELS``.
    model : str
        One of ``MODELS`` except ``"none"``: selects the high-altitude scale length (2500 ft von
        Karman, 1750 ft Dryden) and, for ``"von_karman_1797"``, the halved L_v, L_w of
        MIL-HDBK-1797.
    """
    return TurbulenceScales(*_scale_values(h, w20, level, model))


def _scale_values(h: float, w20: float, level: str, model: str
                  ) -> tuple[float, float, float, float, float, float]:
    """:func:`turbulence_scales` as a plain tuple (L_u, L_v, L_w, s_u, s_v, s_w), for the
    per-step coefficients."""
    h_ft = h / FT
    if h_ft <= 1000.0:                          # L and s in ft and ft/s (s_w = 0.1 W20)
        q = 0.177 + 0.000823 * h_ft
        s_w = 0.1 * w20
        L_u = L_v = h_ft / q ** 1.2 * FT        # (in m: L_u, L_v = L_u, L_w = h)
        L_w = h_ft * FT
        s_u = s_v = s_w / q ** 0.4
    else:
        L_hi = L_HIGH_FT["dryden" if model == "dryden" else "von_karman"]
        s_hi = poe_sigma(level, max(h_ft, 2000.0)) * FT
        if h_ft >= 2000.0:
            L1, s1 = L_hi, s_hi
        else:
            f = (h_ft - 1000.0) / 1000.0
            L1 = 1000.0 + f * (L_hi - 1000.0)
            s1 = 0.1 * w20 + f * (s_hi - 0.1 * w20)
        L_u = L_v = L_w = L1 * FT
        s_u = s_v = s_w = s1
    if model == "von_karman_1797":
        L_v, L_w = 0.5 * L_v, 0.5 * L_w
    return L_u, L_v, L_w, s_u, s_v, s_w


def _solve(M: list[list[float]], b: list[float]) -> list[float]:
    """Solve the small dense system ``M x = b``: Gaussian elimination with partial pivoting."""
    n = len(b)
    a = [list(row) + [rhs] for row, rhs in zip(M, b)]          # augmented matrix, copied
    for col in range(n):
        piv = max(range(col, n), key=lambda r: abs(a[r][col]))
        if a[piv][col] == 0.0:
            raise ValueError("singular system")
        a[col], a[piv] = a[piv], a[col]
        for r in range(col + 1, n):
            f = a[r][col] / a[col][col]
            if f != 0.0:
                a[r] = [v - f * w for v, w in zip(a[r], a[col])]
    x = [0.0] * n
    for r in range(n - 1, -1, -1):
        x[r] = (a[r][n] - sum(a[r][c] * x[c] for c in range(r + 1, n))) / a[r][r]
    return x


def _cholesky(S: list[list[float]]) -> list[list[float]]:
    """Lower-triangular ``L`` with ``L L^T = S`` (``S`` symmetric positive definite)."""
    n = len(S)
    L = [[0.0] * n for _ in range(n)]
    for i in range(n):
        for j in range(i + 1):
            r = S[i][j] - sum(L[i][k] * L[j][k] for k in range(j))
            if i == j:
                if not r > 0.0:
                    raise ValueError("matrix is not positive definite")
                L[i][i] = math.sqrt(r)
            else:
                L[i][j] = r / L[j][j]
    return L


def _stationary_factor(k: float, num: Sequence[float], den: Sequence[float]) -> list[list[float]]:
    """Cholesky factor (lower triangular, list of rows) of the stationary covariance P of the
    companion states z of one forming filter at T = 1 (module documentation, 'Realisation';
    model.md 'Disturbance: wind'; used by ``start_stationary``).

    The filter input is sqrt(k T/pi) n with n white of two-sided spectrum 1/2 per rad/s, i.e. of
    intensity 2 pi * 1/2 = pi: at T = 1 the input has intensity k, so z' = A z + b sqrt(k/pi) n
    with the companion matrix A (A[i][i+1] = 1, last row -d_j/d_n), b = e_n / d_n and the input
    covariance Q = k b b^T.
    P solves the Lyapunov equation A P + P A^T + Q = 0; element (i, j) of it reads
    sum_m A[i][m] P[m][j] + sum_m P[i][m] A[j][m] = -Q[i][j], one linear equation in the n^2
    unknowns P (row-major), solved by :func:`_solve` (n <= 3 here: at most 9 unknowns).
    """
    n = len(den) - 1
    A = [[1.0 if c == r + 1 else 0.0 for c in range(n)] for r in range(n - 1)]
    A.append([-d / den[n] for d in den[:n]])
    b = [0.0] * (n - 1) + [1.0 / den[n]]
    M = [[0.0] * (n * n) for _ in range(n * n)]
    rhs = [0.0] * (n * n)
    for i in range(n):
        for j in range(n):
            row = M[i * n + j]
            for m in range(n):
                row[m * n + j] += A[i][m]          # (A P)[i][j]
                row[i * n + m] += A[j][m]          # (P A^T)[i][j]
            rhs[i * n + j] = -k * b[i] * b[j]
    p = _solve(M, rhs)
    P = [[0.5 * (p[i * n + j] + p[j * n + i]) for j in range(n)] for i in range(n)]
    return _cholesky(P)


def _flat_forms(filters: tuple) -> tuple[float, ...]:
    """The filters as :func:`_von_karman_coefficients` and :func:`_dryden_coefficients` read
    them: per axis d_1 .. d_(n-1), d_n, c_1 .. c_(m-1). What they leave out is checked here:
    every N and D is normalised to N(0) = D(0) = 1 (so d_0/(d_n T) = 1/(d_n T) and
    s c_0 = s, the same numbers as the products with 1.0) and k = 2, 1, 1."""
    flat: list[float] = []
    for (k, num, den), k_axis in zip(filters, (2.0, 1.0, 1.0)):
        if num[0] != 1.0 or den[0] != 1.0 or k != k_axis:
            raise ValueError(f"forming filter {(k, num, den)} is not normalised")
        flat += [*den[1:], *num[1:]]
    return tuple(flat)


def _von_karman_coefficients(forms: tuple, Ts: float, V: float, L_u: float, L_v: float,
                             L_w: float, s_u: float, s_v: float, s_w: float) -> tuple:
    """:meth:`Wind.coefficients` of the von Karman filters (orders 2, 3, 3) at the airspeed V,
    scale lengths L and intensities s, written out: T = L/V; per axis 1/T and d_j/(d_n T)
    (j < n) for :func:`von_karman_rhs`, the noise gains sqrt(k T/Ts)/(d_n T), the output
    weights s c_j, and V; ``forms`` from :func:`_flat_forms` (d_0 = c_0 = 1, k = 2, 1, 1)."""
    du1, dn_u, cu1, dv1, dv2, dn_v, cv1, cv2, dw1, dw2, dn_w, cw1, cw2 = forms
    T_u, T_v, T_w = L_u / V, L_v / V, L_w / V
    i_u, i_v, i_w = 1.0 / (dn_u * T_u), 1.0 / (dn_v * T_v), 1.0 / (dn_w * T_w)
    sqrt = math.sqrt
    return ((1.0 / T_u, i_u, du1 * i_u, 1.0 / T_v, i_v, dv1 * i_v, dv2 * i_v,
             1.0 / T_w, i_w, dw1 * i_w, dw2 * i_w),
            sqrt(2.0 * T_u / Ts) * i_u, sqrt(T_v / Ts) * i_v, sqrt(T_w / Ts) * i_w,
            (s_u, s_u * cu1, s_v, s_v * cv1, s_v * cv2, s_w, s_w * cw1, s_w * cw2), V)


def _dryden_coefficients(forms: tuple, Ts: float, V: float, L_u: float, L_v: float,
                         L_w: float, s_u: float, s_v: float, s_w: float) -> tuple:
    """:func:`_von_karman_coefficients` for the Dryden filters (orders 1, 2, 2; the u filter
    of order 1 has no 1/T_u term)."""
    dn_u, dv1, dn_v, cv1, dw1, dn_w, cw1 = forms
    T_u, T_v, T_w = L_u / V, L_v / V, L_w / V
    i_u, i_v, i_w = 1.0 / (dn_u * T_u), 1.0 / (dn_v * T_v), 1.0 / (dn_w * T_w)
    sqrt = math.sqrt
    return ((i_u, 1.0 / T_v, i_v, dv1 * i_v, 1.0 / T_w, i_w, dw1 * i_w),
            sqrt(2.0 * T_u / Ts) * i_u, sqrt(T_v / Ts) * i_v, sqrt(T_w / Ts) * i_w,
            (s_u, s_v, s_v * cv1, s_w, s_w * cw1), V)


def von_karman_rhs(t: float, x: Sequence[float], c: tuple, gn0: float, gn1: float,
                   gn2: float) -> tuple[float, ...]:
    """x' of the von Karman forming filters (module documentation, 'Realisation'; orders 2, 3,
    3) with the coefficients ``c`` (1/T and d_j/(d_n T) per axis, :meth:`Wind.coefficients`)
    and the held noise terms ``gn`` = noise gain x noise of each axis; in the form
    :func:`components.fusion.rk4_fused` fuses with the RK4 step."""
    iu, au0, au1, iv, av0, av1, av2, iw, aw0, aw1, aw2 = c
    zu1, zu2, zv1, zv2, zv3, zw1, zw2, zw3 = x
    return (iu * zu2, gn0 - au0 * zu1 - au1 * zu2,
            iv * zv2, iv * zv3, gn1 - av0 * zv1 - av1 * zv2 - av2 * zv3,
            iw * zw2, iw * zw3, gn2 - aw0 * zw1 - aw1 * zw2 - aw2 * zw3)


def dryden_rhs(t: float, x: Sequence[float], c: tuple, gn0: float, gn1: float,
               gn2: float) -> tuple[float, ...]:
    """:func:`von_karman_rhs` of the Dryden filters (orders 1, 2, 2: z_u2, z_v3, z_w3 stay)."""
    au0, iv, av0, av1, iw, aw0, aw1 = c
    zu1, _, zv1, zv2, _, zw1, zw2, _ = x
    return (gn0 - au0 * zu1, 0.0,
            iv * zv2, gn1 - av0 * zv1 - av1 * zv2, 0.0,
            iw * zw2, gn2 - aw0 * zw1 - aw1 * zw2, 0.0)


def still_rhs(t: float, x: Sequence[float]) -> tuple[float, ...]:
    """x' without turbulence (model ``none``): the filter states stay."""
    return (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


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
    """Turbulence (von Karman / Dryden), mean wind, discrete gust and quadratic drag
    (model.md 'Disturbance: wind'; equations in the module documentation).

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
        self.chol = ([_stationary_factor(*f) for f in self.filters or ()] if self.turbulent
                     else [])
        # the filters as coefficients() reads them
        self._forms = _flat_forms(self.filters) if self.filters is not None else ()
        self._axes = _dryden_coefficients if self.dryden else _von_karman_coefficients
        self._key: tuple | None = None
        self._coef: tuple = ()
        # what coefficients() reads: the mean wind, V_min, h_min, Ts, the scale lengths'
        # model: MIL-HDBK-1797's T_v = 2 L_v / V with its halved L_v is 8785c's L_v / V, the
        # same number (the factors 0.5 and 2 are exact), so 8785c's L serve both
        self._coef_params = (*self.w_mean, p.airspeed_min, p.altitude_min, p.sample_period)
        self._scale_model = "dryden" if self.dryden else "von_karman_8785c"
        self._rhs = (dryden_rhs if self.dryden else von_karman_rhs) if self.turbulent \
            else still_rhs
        # drag: -k_i (kx, ky, kz negated once), the moment arm and its negative
        self._drag = (-self.drag[0], -self.drag[1], -self.drag[2], p.cp_height, -p.cp_height)

    # -- turbulence parameters from the inputs -------------------------------------------------
    def scales(self, h: float) -> TurbulenceScales:
        """Scale lengths (m) and intensities (m/s) of this block at altitude ``h`` (m), with
        ``altitude_min`` applied."""
        return turbulence_scales(max(h, self.p.altitude_min), self.w20, self.level,
                                 self.p.model if self.turbulent else "von_karman_8785c")

    def airspeed(self, u: Sequence[float]) -> float:
        """V = max(|v - W_mean|, airspeed_min) (m/s) from the flat input ``u``."""
        wx, wy = self.w_mean
        dx, dy, dz = u[3] - wx, u[4] - wy, u[5]
        return max(math.sqrt(dx * dx + dy * dy + dz * dz), self.p.airspeed_min)

    def time_scales(self, sc: TurbulenceScales, V: float) -> tuple[float, float, float]:
        """Filter time scales T_u, T_v, T_w (s) for the scales ``sc`` and airspeed ``V`` (m/s):
        L/V, with 2 L_v, 2 L_w for MIL-HDBK-1797."""
        m = 2.0 if self.p.model == "von_karman_1797" else 1.0
        return sc.L_u / V, m * sc.L_v / V, m * sc.L_w / V

    def coefficients(self, u: Sequence[float]) -> tuple:
        """Filter coefficients for the inputs ``u`` (cached while z and v are unchanged):
        ``(c, g_u, g_v, g_w, weights, V)``.

        ``c``: per axis 1/T and the companion coefficients d_j/(d_n T) (what
        :func:`von_karman_rhs` or :func:`dryden_rhs` reads); ``g``: the noise gains
        sqrt(k T/Ts)/(d_n T) (noise of variance pi/Ts = sqrt(pi/Ts) x standard normal);
        ``weights``: the output weights s c_j; then the airspeed V. Without turbulence
        ``((), 0.0, 0.0, 0.0, (), V)``.
        """
        key = (u[2], u[3], u[4], u[5])
        if key == self._key:
            return self._coef
        # airspeed(u), scales(-z) and time_scales written out (the same operations; max(a, b)
        # is b if b > a else a)
        wx, wy, v_min, h_min, Ts = self._coef_params
        dx, dy, dz = u[3] - wx, u[4] - wy, u[5]
        V = math.sqrt(dx * dx + dy * dy + dz * dz)
        if v_min > V:
            V = v_min
        if self.turbulent:
            h = -u[2]
            L_u, L_v, L_w, s_u, s_v, s_w = _scale_values(h_min if h_min > h else h, self.w20,
                                                         self.level, self._scale_model)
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
        for first, chol in zip(_FIRST_STATE, self.chol):
            xi = [gauss(0.0, 1.0) for _ in chol]
            x[first:first + len(chol)] = [sum(c * e for c, e in zip(row, xi)) for row in chol]
        return x

    def held_system(self, u: Sequence[float]) -> tuple[Callable[..., tuple[float, ...]],
                                                       tuple]:
        """x' of the forming filters (module doc, 'Realisation'; :func:`von_karman_rhs`,
        :func:`dryden_rhs`) with the inputs and the held noise fixed: the coefficients and the
        noise terms are computed once, here."""
        if not self.turbulent:
            return still_rhs, ()
        c, g_u, g_v, g_w, _, _ = self.coefficients(u)
        n0, n1, n2 = self.noise
        return self._rhs, (c, g_u * n0, g_v * n1, g_w * n2)

    def turbulence(self, x: Sequence[float], u: Sequence[float]) -> tuple[float, float, float]:
        """Turbulence velocities (u along the mean wind, v crosswind, w down), m/s."""
        if not self.turbulent:
            return 0.0, 0.0, 0.0
        w = self.coefficients(u)[4]
        if self.dryden:
            return (w[0] * x[0], w[1] * x[2] + w[2] * x[3], w[3] * x[5] + w[4] * x[6])
        return (w[0] * x[0] + w[1] * x[1],
                w[2] * x[2] + w[3] * x[3] + w[4] * x[4],
                w[5] * x[5] + w[6] * x[6] + w[7] * x[7])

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
        _, _, _, _, w, V = self.coefficients(u)
        # turbulence(x, u), from the weights read once
        if not self.turbulent:
            tu = tv = tw = 0.0
        elif self.dryden:
            tu, tv, tw = w[0] * x[0], w[1] * x[2] + w[2] * x[3], w[3] * x[5] + w[4] * x[6]
        else:
            x0, x1, x2, x3, x4, x5, x6, x7 = x
            w0, w1, w2, w3, w4, w5, w6, w7 = w
            tu, tv, tw = w0 * x0 + w1 * x1, w2 * x2 + w3 * x3 + w4 * x4, w5 * x5 + w6 * x6 + w7 * x7
        cu, su = self.e_u
        gx, gy, gz = cu * tu - su * tv, su * tu + cu * tv, tw
        if self.gust_on:
            dx, dy, dz = self.discrete_gust(t)
            gx, gy, gz = gx + dx, gy + dy, gz + dz
        wx, wy, _, _, _ = self._coef_params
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
        gauss = self.rng.gauss
        self.noise = [gauss(0.0, 1.0), gauss(0.0, 1.0), gauss(0.0, 1.0)]
        return x
