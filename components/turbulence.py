"""Atmospheric turbulence of MIL-F-8785C / MIL-HDBK-1797.

Scale lengths and intensities, the von Karman and Dryden forming filters and their realisation
(model.md 'Disturbance: wind'; the paper, Section 5, uses von Karman gusts [41] but gives no model).
The wind block (:mod:`components.wind`) drives them with held white noise and turns them into drag.

Three forming filters driven by Gaussian white noise, with the airspeed ``V`` and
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

Per step: the filter coefficients depend on V and h, which change at every step (h to the last
bit too, except while the altitude is clamped at ``altitude_min`` on the ground), so they are
computed once per step (:func:`von_karman_coefficients`, :func:`dryden_coefficients`) with no
operation that does not change the number: the filters are normalised to N(0) = D(0) = 1 and
k = 2, 1, 1 (checked, :func:`flat_forms`), so the products with d_0, c_0 and k = 1 (exactly
x 1.0) are left out; MIL-HDBK-1797's T_v = 2 (L_v / 2) / V is 8785c's L_v / V to the bit
(scaling by 2 is exact), so the filters take 8785c's L for both.
"""
from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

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
FIRST_STATE = (0, 2, 5)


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


def scale_values(h: float, w20: float, level: str, model: str
                 ) -> tuple[float, float, float, float, float, float]:
    """Scale lengths (m) and intensities (m/s) ``(L_u, L_v, L_w, s_u, s_v, s_w)``.

    At altitude ``h`` (m) for the wind ``w20`` (m/s at 20 ft) (module documentation; a plain tuple:
    the wind computes them at every step, :class:`TurbulenceScales` names them).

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


def stationary_factor(k: float, num: Sequence[float], den: Sequence[float]) -> list[list[float]]:
    """Cholesky factor of the stationary covariance P of one forming filter at T = 1.

    Lower triangular, a list of rows; P is the covariance of the companion states z (module
    documentation, 'Realisation'; model.md 'Disturbance: wind'; used by ``start_stationary``).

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


def flat_forms(filters: tuple) -> tuple[float, ...]:
    """The filters as :func:`von_karman_coefficients` and :func:`dryden_coefficients` read them.

    Per axis d_1 .. d_(n-1), d_n, c_1 .. c_(m-1). What they leave out is checked here: every N and D
    is normalised to N(0) = D(0) = 1 (so d_0/(d_n T) = 1/(d_n T) and s c_0 = s, the same numbers as
    the products with 1.0) and k = 2, 1, 1.
    """
    flat: list[float] = []
    for (k, num, den), k_axis in zip(filters, (2.0, 1.0, 1.0)):
        if num[0] != 1.0 or den[0] != 1.0 or k != k_axis:
            raise ValueError(f"forming filter {(k, num, den)} is not normalised")
        flat += [*den[1:], *num[1:]]
    return tuple(flat)


def von_karman_coefficients(forms: tuple, Ts: float, V: float, L_u: float, L_v: float,
                             L_w: float, s_u: float, s_v: float, s_w: float) -> tuple:
    """The coefficients of the von Karman filters (orders 2, 3, 3).

    At the airspeed V, scale lengths L and intensities s, with the noise sample time Ts: T = L/V;
    per axis 1/T and d_j/(d_n T) (j < n) for :func:`von_karman_rhs`, the noise gains sqrt(k
    T/Ts)/(d_n T), the output weights s c_j, and V (what :meth:`components.wind.Wind.coefficients`
    gives); ``forms`` from :func:`flat_forms` (d_0 = c_0 = 1, k = 2, 1, 1).
    """
    du1, dn_u, cu1, dv1, dv2, dn_v, cv1, cv2, dw1, dw2, dn_w, cw1, cw2 = forms
    T_u, T_v, T_w = L_u / V, L_v / V, L_w / V
    i_u, i_v, i_w = 1.0 / (dn_u * T_u), 1.0 / (dn_v * T_v), 1.0 / (dn_w * T_w)
    sqrt = math.sqrt
    return ((1.0 / T_u, i_u, du1 * i_u, 1.0 / T_v, i_v, dv1 * i_v, dv2 * i_v,
             1.0 / T_w, i_w, dw1 * i_w, dw2 * i_w),
            sqrt(2.0 * T_u / Ts) * i_u, sqrt(T_v / Ts) * i_v, sqrt(T_w / Ts) * i_w,
            (s_u, s_u * cu1, s_v, s_v * cv1, s_v * cv2, s_w, s_w * cw1, s_w * cw2), V)


def dryden_coefficients(forms: tuple, Ts: float, V: float, L_u: float, L_v: float,
                         L_w: float, s_u: float, s_v: float, s_w: float) -> tuple:
    """:func:`von_karman_coefficients` for the Dryden filters (orders 1, 2, 2).

    The u filter of order 1 has no 1/T_u term.
    """
    dn_u, dv1, dn_v, cv1, dw1, dn_w, cw1 = forms
    T_u, T_v, T_w = L_u / V, L_v / V, L_w / V
    i_u, i_v, i_w = 1.0 / (dn_u * T_u), 1.0 / (dn_v * T_v), 1.0 / (dn_w * T_w)
    sqrt = math.sqrt
    return ((i_u, 1.0 / T_v, i_v, dv1 * i_v, 1.0 / T_w, i_w, dw1 * i_w),
            sqrt(2.0 * T_u / Ts) * i_u, sqrt(T_v / Ts) * i_v, sqrt(T_w / Ts) * i_w,
            (s_u, s_v, s_v * cv1, s_w, s_w * cw1), V)


def von_karman_rhs(t: float, x: Sequence[float], c: tuple, gn0: float, gn1: float,
                   gn2: float) -> tuple[float, ...]:
    """The derivative x' of the von Karman forming filters (orders 2, 3, 3).

    See the module documentation, 'Realisation'. The coefficients ``c`` are 1/T and d_j/(d_n T) per
    axis, of :func:`von_karman_coefficients`, and the held noise terms ``gn`` = noise gain x noise
    of each axis; in the form :func:`components.fusion.rk4_fused` fuses with the RK4 step.
    """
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


def von_karman_velocities(x: Sequence[float], w: tuple) -> tuple[float, float, float]:
    """The turbulence velocities u, v, w (m/s) of the von Karman filters' states ``x``.

    y = s (c_0 z_1 + ... + c_(n-1) z_n) per axis, with the output weights ``w`` = s c_j (module
    documentation, 'Realisation').
    """
    x0, x1, x2, x3, x4, x5, x6, x7 = x
    w0, w1, w2, w3, w4, w5, w6, w7 = w
    return w0 * x0 + w1 * x1, w2 * x2 + w3 * x3 + w4 * x4, w5 * x5 + w6 * x6 + w7 * x7


def dryden_velocities(x: Sequence[float], w: tuple) -> tuple[float, float, float]:
    """:func:`von_karman_velocities` of the Dryden filters (orders 1, 2, 2)."""
    return w[0] * x[0], w[1] * x[2] + w[2] * x[3], w[3] * x[5] + w[4] * x[6]


def still_rhs(t: float, x: Sequence[float]) -> tuple[float, ...]:
    """The derivative x' without turbulence (model ``none``): the filter states stay."""
    return (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


