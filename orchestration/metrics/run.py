"""The metrics of one paper run, from its recorded signals.

The signals are a :class:`orchestration.cosim.results.Results`.

Signals used (the paper scenarios record them): ``plant.state`` (true x1..x12), ``plant.applied``,
``plant.disturbance``, ``plant.mass``, ``controller.cmd``, ``controller.att_des`` (the
controller's own filtered phi_d, theta_d and psi_d), ``controller.lambda_hat``, ``estimator.zeta1``,
``estimator.zeta2``, ``estimator.dhat``, ``trajectory.pos``.

Definitions (see :mod:`orchestration.metrics.definitions` for the functions):

- position errors are true position minus reference (m); attitude errors true angle minus the
  controller's desired angle, wrapped (deg);
- legs come from the scenario's trajectory segment table (parsed by
  ``components.trajectory.parse_segments``); the settling band is :data:`POSITION_BAND` for
  position legs and :data:`HEADING_BAND` for heading legs;
- mass-change runs (a time table on ``plant.mass``): steady-state error = mean signed error in
  the windows of :func:`metrics.steady_windows` (5 s after the change or after the axis' move in
  progress, until the axis moves again or the next change); peak deviation = largest |error| in
  the :data:`PEAK_WINDOW` s after each change; mass estimate 1/lambda_hat per constant phase;
- observer errors: RMS of zeta1 - true angle/position, zeta2 - true rate, dhat - plant
  disturbance (and that RMS over the RMS of the disturbance), per channel.
"""
from __future__ import annotations

import math
from typing import Any

import numpy as np

from components.plant import CHANNELS, PlantParams
from components.trajectory import TrajectoryParams, parse_segments

from . import definitions as metrics

#: plant.state element (1-based) of each channel's angle/position and rate.
STATE_OF = {"phi": (1, 2), "theta": (3, 4), "psi": (5, 6), "z": (7, 8), "x": (9, 10),
            "y": (11, 12)}
#: Settling band of position legs, m (the tracking errors under light turbulence are mm-level;
#: a 2 % band of a 20 m leg, 0.4 m, would call every response settled at arrival).
POSITION_BAND = 0.01
#: Settling band of heading legs, rad (0.5 deg).
HEADING_BAND = math.radians(0.5)
#: Window after a mass change for the peak deviation, s.
PEAK_WINDOW = 10.0
#: Skip after a change (or after a move ends) before a steady-state window starts, s.
STEADY_SKIP = 5.0


def _params(meta: dict[str, Any], instance: str) -> dict[str, Any]:
    return ((meta.get("instances") or {}).get(instance) or {}).get("parameters") or {}


def _vector_param(params: dict[str, Any], name: str, default: tuple) -> tuple:
    return tuple(params.get(f"{name}[{i + 1}]", d) for i, d in enumerate(default))


def segments_of(meta: dict[str, Any]) -> tuple[tuple, dict[str, float]]:
    """The trajectory's segments and the axes' start values, from a run's metadata."""
    p = _params(meta, "trajectory")
    d = TrajectoryParams()
    if p.get("shape", d.shape) != "paper":
        return (), {}
    segs = parse_segments(p.get("segments", d.segments))
    x0, y0, z0 = _vector_param(p, "start_position", d.start_position)
    return segs, {"x": x0, "y": y0, "z": z0, "psi": p.get("start_yaw", d.start_yaw)}


def mass_table(meta: dict[str, Any]) -> tuple[list[float], list[float]] | None:
    """(times, values) of the time table on plant.mass, or None."""
    for tt in meta.get("timetables") or []:
        if tt.get("target") == "plant.mass":
            return list(tt["times"]), list(tt["values"])
    return None


def run_metrics(res: Any) -> dict[str, Any]:
    """All metrics of one run (a nested dict of floats; see the module docstring)."""
    meta = res.metadata or {}
    t = res.time
    stop = float(t[-1])
    s = res.vector("plant.state", 12)
    ref = res.vector("trajectory.pos", 3)
    pos = s[:, [8, 10, 6]]                              # x, y, z
    err = {"x": pos[:, 0] - ref[:, 0], "y": pos[:, 1] - ref[:, 1], "z": pos[:, 2] - ref[:, 2]}
    out: dict[str, Any] = {"stop_time": stop}
    out["rmse"] = metrics.tracking_rmse(pos, ref)
    out["max_abs_error"] = {a: float(np.max(np.abs(e))) for a, e in err.items()}

    att = res.vector("controller.att_des", 3)
    att_err = {a: np.degrees(metrics.wrapped(s[:, 2 * i] - att[:, i]))
               for i, a in enumerate(("phi", "theta", "psi"))}
    out["attitude_rmse_deg"] = {a: metrics.rmse(e) for a, e in att_err.items()}
    out["attitude_max_deg"] = {a: float(np.max(np.abs(e))) for a, e in att_err.items()}

    # legs of the trajectory
    segs, start = segments_of(meta)
    legs = []
    values = {"x": pos[:, 0], "y": pos[:, 1], "z": pos[:, 2], "psi": s[:, 4]}
    refs = {"x": ref[:, 0], "y": ref[:, 1], "z": ref[:, 2]}
    if "trajectory.yaw[1]" in res:
        refs["psi"] = res["trajectory.yaw[1]"]
    for leg in metrics.trajectory_legs(segs, start, stop):
        if leg["t0"] >= stop or leg["axis"] not in refs:
            continue
        band = HEADING_BAND if leg["axis"] == "psi" else POSITION_BAND
        r = metrics.leg_response(t, values[leg["axis"]], refs[leg["axis"]], leg["t0"], leg["t1"],
                                 min(leg["t_end"], stop), leg["initial"], leg["target"], band)
        legs.append({**leg, **r})
    out["legs"] = legs
    out["leg_summary"] = _leg_summary(legs)

    # effort, saturation, tilt
    cmd = res.vector("controller.cmd", 4)
    applied = res.vector("plant.applied", 4)
    pp = _params(meta, "plant")
    d = PlantParams()
    tq = _vector_param(pp, "torque_max", d.torque_max)
    lower = [pp.get("thrust_min", d.thrust_min)] + [-v for v in tq]
    upper = [pp.get("thrust_max", d.thrust_max)] + list(tq)
    out["effort_rms"] = dict(zip(("T", "L", "M", "N"), metrics.control_effort(cmd)))
    out["saturation_fraction"] = metrics.limit_fraction(applied, lower, upper)
    out["clipped_fraction"] = metrics.saturation_fraction(cmd, applied)
    out["max_tilt_deg"] = metrics.max_tilt_deg(s[:, 0], s[:, 2])

    # observers
    z1, z2 = res.vector("estimator.zeta1", 6), res.vector("estimator.zeta2", 6)
    dh, dist = res.vector("estimator.dhat", 6), res.vector("plant.disturbance", 6)
    obs: dict[str, Any] = {"zeta1": {}, "zeta2": {}, "dhat": {}}
    for i, c in enumerate(CHANNELS):
        xi, vi = STATE_OF[c]
        e1 = z1[:, i] - s[:, xi - 1]
        if c == "psi":
            e1 = metrics.wrapped(e1)
        obs["zeta1"][c] = metrics.rmse(e1)
        obs["zeta2"][c] = metrics.rmse(z2[:, i] - s[:, vi - 1])
        obs["dhat"][c] = metrics.estimate_error(t, dh[:, i], dist[:, i], skip=1.0)
    out["observer"] = obs

    # mass change
    table = mass_table(meta)
    if table is not None:
        times, vals = table
        events = [tc for tc, v0, v1 in zip(times[1:], vals, vals[1:]) if v1 != v0 and tc < stop]
        out["mass_changes"] = events
        sse: list[dict[str, Any]] = []
        for axis in ("x", "y", "z"):
            for tc, a, b in metrics.steady_windows(segs, axis, events, stop, STEADY_SKIP):
                sse.append({"axis": axis, "event": tc, "t_from": a, "t_to": b,
                            "error_m": metrics.steady_state_error(t, err[axis], (a, b))})
        out["steady_state"] = sse
        out["steady_state_max_abs"] = {
            axis: max((abs(w["error_m"]) for w in sse if w["axis"] == axis), default=float("nan"))
            for axis in ("x", "y", "z")}
        out["peak_after_change"] = {
            axis: max((metrics.peak_deviation(t, err[axis], tc, PEAK_WINDOW) for tc in events),
                      default=float("nan")) for axis in ("x", "y", "z")}
        lam = res["controller.lambda_hat"]
        m_hat = 1.0 / np.maximum(lam, 1e-12)
        phases = metrics.constant_phases(times, vals, float(t[0]), stop)
        out["mass_estimate"] = metrics.mass_estimate(t, m_hat, phases)
    return out


def _leg_summary(legs: list[dict[str, Any]]) -> dict[str, dict[str, float]]:
    """Per axis: largest and mean overshoot (m, %), mean settling time, unsettled legs, mean lag.

    An unsettled leg counts in the settling time with its judging window t_end - t1.
    """
    out = {}
    for axis in ("x", "y", "z", "psi"):
        mine = [g for g in legs if g["axis"] == axis]
        if not mine:
            continue
        # an unsettled leg counts with its whole judging window (a censored settling time)
        settle = [g["settling_time_s"] if not math.isnan(g["settling_time_s"])
                  else g["t_end"] - g["t1"] for g in mine]
        out[axis] = {
            "overshoot_max_m": max(g["overshoot_m"] for g in mine),
            "overshoot_mean_m": float(np.mean([g["overshoot_m"] for g in mine])),
            "overshoot_max_pct": max(g["overshoot_pct"] for g in mine),
            "settling_mean_s": float(np.mean(settle)),
            "unsettled_legs": float(sum(math.isnan(g["settling_time_s"]) for g in mine)),
            "lag_mean_s": float(np.nanmean([g["lag_s"] for g in mine]))
            if any(not math.isnan(g["lag_s"]) for g in mine) else float("nan"),
        }
    return out


def flatten(m: Any, prefix: str = "") -> dict[str, float]:
    """Nested metrics -> ``{"rmse.x": 0.01, "legs.0.overshoot_m": ...}`` (numbers only)."""
    out: dict[str, float] = {}
    if isinstance(m, dict):
        for k, v in m.items():
            out.update(flatten(v, f"{prefix}{k}."))
    elif isinstance(m, list):
        for i, v in enumerate(m):
            out.update(flatten(v, f"{prefix}{i}."))
    elif isinstance(m, (int, float)) and not isinstance(m, bool):
        out[prefix[:-1]] = float(m)
    return out
