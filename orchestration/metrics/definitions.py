"""Tracking metrics on recorded signals (numpy arrays sampled on a common time vector, in s).

Definitions (used in the metrics tables and the claims of ``orchestration.paper``):

- RMSE: sqrt(mean(e^2)) per axis; the 3D RMSE is sqrt(mean(ex^2 + ey^2 + ez^2)) (m).
- A *leg* is a reference move of one axis from ``initial`` to ``target`` over [t0, t1], judged in
  the window [t0, t_end] (until the next move of any axis). Overshoot: the largest excursion of
  the response beyond ``target`` in the direction of motion (m, and % of the move). Settling time:
  from t1 (the reference has arrived) until the response stays within ``band`` (m) of the target
  for the rest of the window (0 if it already is, ``nan`` if it is still outside at the end of
  the window). Lag: the time the response crosses the midpoint of the move minus the
  time the reference does (s); a faster response has a smaller lag. A leg whose window ends
  before the reference arrives (t_end < t1: a run stopped mid-move) has no overshoot or
  settling time (``nan``: n/a), only a lag if both have crossed the midpoint.
- Steady-state error: the mean of the signed error over a window (m).
- Tilt: acos(cos(phi) cos(theta)), the angle of the thrust axis from the vertical (deg).
- Control effort: RMS of each command over the run (N, N m).
- Saturation fraction: the share of samples where any applied command differs from the command.
- Time at the limit: the share of samples where a command sits at its lower or upper limit,
  per command (:func:`limit_shares`) or for any of them (:func:`limit_fraction`).
"""
from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import TypedDict

import numpy as np


def rmse(err: np.ndarray) -> float:
    """Root mean square of ``err`` (any shape; over all elements)."""
    e = np.asarray(err, dtype=float)
    return float(np.sqrt(np.mean(e * e))) if e.size else float("nan")


def max_abs(err: np.ndarray) -> float:
    """Largest absolute value of ``err``.

    Parameters
    ----------
    err : ndarray
        Errors (any shape; over all elements).

    Returns
    -------
    float
        ``nan`` for no element.
    """
    e = np.asarray(err, dtype=float)
    return float(np.max(np.abs(e))) if e.size else float("nan")


def tracking_rmse(pos: np.ndarray, ref: np.ndarray, axes: Sequence[str] = ("x", "y", "z")
                  ) -> dict[str, float]:
    """Per-axis and 3D RMSE of ``pos - ref`` (arrays of shape (n, 3), m)."""
    e = np.asarray(pos, float) - np.asarray(ref, float)
    out = {a: rmse(e[:, i]) for i, a in enumerate(axes)}
    out["3d"] = float(np.sqrt(np.mean(np.sum(e * e, axis=1))))
    return out


def _window(t: np.ndarray, t0: float, t1: float) -> np.ndarray:
    return (t >= t0 - 1e-9) & (t <= t1 + 1e-9)


def leg_response(t: np.ndarray, y: np.ndarray, ref: np.ndarray, t0: float, t1: float,
                 t_end: float, initial: float, target: float, band: float = 0.02
                 ) -> dict[str, float]:
    """Overshoot (m, %), settling time after t1 (s) and lag (s) of one leg (see module doc)."""
    t, y, ref = (np.asarray(a, float) for a in (t, y, ref))
    move = target - initial
    if move == 0.0:
        raise ValueError("leg_response: a leg needs target != initial")
    s = math.copysign(1.0, move)
    w = _window(t, t0, t_end)
    mid = initial + 0.5 * move
    lag = _crossing(t[w], s * (y[w] - mid)) - _crossing(t[w], s * (ref[w] - mid))
    if t1 > t_end + 1e-9:            # the window ends before the reference arrives: n/a
        nan = float("nan")
        return {"overshoot_m": nan, "overshoot_pct": nan, "settling_time_s": nan, "lag_s": lag}
    over = max(0.0, float(np.max(s * (y[w] - target))))
    after = _window(t, t1, t_end)
    ta, ea = t[after], np.abs(y[after] - target)
    outside = np.nonzero(ea > band)[0]
    if outside.size == 0:
        settle = 0.0
    elif outside[-1] == ea.size - 1:
        settle = float("nan")
    else:
        settle = float(ta[outside[-1] + 1] - t1)
    return {"overshoot_m": over, "overshoot_pct": 100.0 * over / abs(move),
            "settling_time_s": settle, "lag_s": lag}


def leg_finished(leg: Mapping[str, float]) -> bool:
    """Whether the reference of ``leg`` arrived within its judging window (t1 <= t_end).

    Parameters
    ----------
    leg : mapping
        A leg with its ``t1`` and ``t_end`` (s), the judging window already cut at the stop
        time (:func:`orchestration.metrics.run.run_metrics` legs).

    Returns
    -------
    bool
        False for a leg the run stopped in the middle of: its overshoot and settling time
        are n/a.
    """
    return leg["t1"] <= leg["t_end"] + 1e-9


def _crossing(t: np.ndarray, v: np.ndarray) -> float:
    """First time ``v`` rises through 0 (linear interpolation); nan if never."""
    idx = np.nonzero((v[:-1] < 0.0) & (v[1:] >= 0.0))[0]
    if idx.size == 0:
        return float("nan")
    i = idx[0]
    return float(t[i] + (t[i + 1] - t[i]) * (-v[i]) / (v[i + 1] - v[i]))


def steady_state_error(t: np.ndarray, err: np.ndarray, window: tuple[float, float]) -> float:
    """Mean signed error over ``window`` = (start s, end s)."""
    w = _window(np.asarray(t, float), *window)
    if not w.any():
        raise ValueError(f"steady_state_error: no samples in window {window}")
    return float(np.mean(np.asarray(err, float)[w]))


def max_tilt_deg(phi: np.ndarray, theta: np.ndarray) -> float:
    """Largest tilt acos(cos(phi) cos(theta)) in degrees."""
    c = np.clip(np.cos(np.asarray(phi, float)) * np.cos(np.asarray(theta, float)), -1.0, 1.0)
    return float(np.degrees(np.max(np.arccos(c))))


def control_effort(cmd: np.ndarray) -> list[float]:
    """RMS of each command column (N for T, N m for L, M, N)."""
    c = np.asarray(cmd, float)
    return [rmse(c[:, j]) for j in range(c.shape[1])]


def saturation_fraction(cmd: np.ndarray, applied: np.ndarray, tol: float = 1e-9) -> float:
    """Share of samples where any applied command differs from the commanded one."""
    d = np.abs(np.asarray(cmd, float) - np.asarray(applied, float)) > tol
    return float(np.mean(np.any(d, axis=1)))


# -- legs, windows and estimates (added for the paper runner) ------------------------------------
#: Axes whose moves are position legs (the others, psi, are heading legs).
POSITION_AXES = ("x", "y", "z")


class Leg(TypedDict):
    """One leg of the trajectory (:func:`trajectory_legs`)."""

    axis: str
    t0: float
    t1: float
    t_end: float
    initial: float
    target: float


def trajectory_legs(segments: Sequence, start: dict[str, float], stop_time: float
                    ) -> list[Leg]:
    """The legs of a segment table (``components.trajectory.parse_segments`` output).

    ``start`` gives each axis' value before its first segment (m, rad). A position leg is judged
    until the next move of any *position* axis starts (a heading turn during a hover does not end
    it); a heading leg until the next move of any axis; the last legs until ``stop_time``.
    Returns dicts with axis, t0, t1, t_end (s), initial and target (m or rad).
    """
    segs = sorted(segments, key=lambda s: (s.t_start, s.axis))
    value = dict(start)
    legs: list[Leg] = []
    for s in segs:
        initial = value.get(s.axis, 0.0)
        value[s.axis] = s.target
        if s.target == initial:
            continue
        later = [o.t_start for o in segs if o.t_start >= s.t_end - 1e-9 and o is not s
                 and (s.axis == "psi" or o.axis in POSITION_AXES)]
        legs.append({"axis": s.axis, "t0": s.t_start, "t1": s.t_end,
                     "t_end": min(later) if later else stop_time,
                     "initial": initial, "target": s.target})
    return legs


def moving_intervals(segments: Sequence, axis: str) -> list[tuple[float, float]]:
    """(t_start, t_end) of every segment of ``axis``."""
    return [(s.t_start, s.t_end) for s in segments if s.axis == axis]


def steady_windows(segments: Sequence, axis: str, events: Sequence[float], stop_time: float,
                   skip: float = 5.0) -> list[tuple[float, float, float]]:
    """Windows where ``axis`` should be at rest after each event (a mass change).

    For an event at ``t_c`` (the next event or ``stop_time`` ends its interval): the window
    starts ``skip`` s after the later of ``t_c`` and the end of the axis' move in progress (or
    starting) then, and ends when the axis' next move starts or the interval ends. Returns
    (t_c, start, end) for the non-empty windows.
    """
    events = sorted(events)
    moves = sorted(moving_intervals(segments, axis))
    out = []
    for i, tc in enumerate(events):
        t_next = events[i + 1] if i + 1 < len(events) else stop_time
        start = tc
        for a, b in moves:
            if a <= start + skip and b > start:     # a move in progress, or starting soon
                start = b
        start += skip
        end = t_next
        for a, _ in moves:
            if a >= start:
                end = min(end, a)
                break
        if end > start:
            out.append((tc, start, end))
    return out


def wrapped(err: np.ndarray) -> np.ndarray:
    """Angle error wrapped to (-pi, pi] (rad)."""
    e = np.asarray(err, float)
    return np.pi - np.mod(np.pi - e, 2.0 * np.pi)


def at_limits(values: np.ndarray, lower: Sequence[float], upper: Sequence[float],
              rel_tol: float = 1e-6) -> np.ndarray:
    """Where each column sits at (or beyond) its lower or upper limit.

    Parameters
    ----------
    values : ndarray, shape (n, k)
        Sampled commands, one column each (N, N m).
    lower, upper : sequence of float, length k
        Each column's limits.
    rel_tol : float
        A value within ``rel_tol`` times the range (at least 1) of a limit is at it.

    Returns
    -------
    ndarray of bool, shape (n, k)
    """
    v = np.asarray(values, float)
    lo, hi = np.asarray(lower, float), np.asarray(upper, float)
    tol = rel_tol * np.maximum(np.abs(hi - lo), 1.0)
    return (v <= lo + tol) | (v >= hi - tol)


def limit_fraction(values: np.ndarray, lower: Sequence[float], upper: Sequence[float],
                   rel_tol: float = 1e-6) -> float:
    """Share of samples where any column sits at its lower or upper limit (saturated)."""
    return float(np.mean(np.any(at_limits(values, lower, upper, rel_tol), axis=1)))


def limit_shares(values: np.ndarray, lower: Sequence[float], upper: Sequence[float],
                 rel_tol: float = 1e-6) -> list[float]:
    """Share of samples where each column sits at its lower or upper limit.

    Parameters
    ----------
    values : ndarray, shape (n, k)
        Sampled commands, one column each; samples evenly spaced in time, so a share of the
        samples is a share of the time.
    lower, upper : sequence of float, length k
        Each column's limits.
    rel_tol : float
        As :func:`at_limits`.

    Returns
    -------
    list of float
        One share (0 to 1) per column.
    """
    at = at_limits(values, lower, upper, rel_tol)
    return [float(x) for x in np.mean(at, axis=0)]


def estimate_error(t: np.ndarray, est: np.ndarray, true: np.ndarray, skip: float = 0.0
                   ) -> dict[str, float]:
    """RMS of ``est - true`` after ``skip`` s, the RMS of ``true`` and their ratio (1-D arrays).

    A ratio near 0 is a good estimate; an estimate stuck at 0 gives a ratio of 1.
    """
    t = np.asarray(t, float)
    w = t >= t[0] + skip - 1e-9
    e = rmse(np.asarray(est, float)[w] - np.asarray(true, float)[w])
    r = rmse(np.asarray(true, float)[w])
    return {"rms_error": e, "rms_true": r, "ratio": e / r if r > 0 else float("nan")}


def constant_phases(times: Sequence[float], values: Sequence[float], start: float,
                    stop: float) -> list[tuple[float, float, float]]:
    """(t_from, t_to, value) of each phase of a held time table within [start, stop]."""
    pts = sorted(zip(times, values))
    out = []
    for i, (t, v) in enumerate(pts):
        a = max(t, start)
        b = min(pts[i + 1][0], stop) if i + 1 < len(pts) else stop
        if b > a:
            out.append((a, b, float(v)))
    return out


def mass_estimate(t: np.ndarray, m_hat: np.ndarray, phases: Sequence[tuple[float, float, float]],
                  window: float = 5.0, tol: float = 0.05) -> list[dict[str, float]]:
    """How close ``m_hat`` gets to the true mass of each constant phase.

    Per phase (t_from, t_to, m): the mean estimate over the last ``window`` s of the phase, its
    error (kg, %), and the settling time: from t_from until ``m_hat`` stays within ``tol``
    (relative) of m to the end of the phase (nan if it is outside at the end).
    """
    t, m_hat = np.asarray(t, float), np.asarray(m_hat, float)
    out = []
    for a, b, m in phases:
        # a phase is [a, b): the sample at b already has the next mass (except at the end)
        end = np.ones(t.shape, bool) if b >= t[-1] - 1e-9 else (t < b - 1e-9)
        w = _window(t, max(a, b - window), b) & end
        est = float(np.mean(m_hat[w])) if w.any() else float("nan")
        ph = _window(t, a, b) & end
        bad = np.nonzero(np.abs(m_hat[ph] - m) > tol * m)[0]
        tp = t[ph]
        if bad.size == 0:
            settle = 0.0
        elif bad[-1] == tp.size - 1:
            settle = float("nan")
        else:
            settle = float(tp[bad[-1] + 1] - a)
        out.append({"t_from": a, "t_to": b, "mass": m, "estimate": est, "error_kg": est - m,
                    "error_pct": 100.0 * (est - m) / m, "settling_time_s": settle})
    return out


def peak_deviation(t: np.ndarray, err: np.ndarray, t0: float, duration: float) -> float:
    """Largest |err| over [t0, t0 + duration]."""
    w = _window(np.asarray(t, float), t0, t0 + duration)
    return float(np.max(np.abs(np.asarray(err, float)[w]))) if w.any() else float("nan")
