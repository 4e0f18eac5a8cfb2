"""The metrics of one paper run, from its recorded signals.

The signals are a :class:`orchestration.cosim.results.Results`.

Signals used (the paper scenarios record them): ``plant.state`` (true x1..x12), ``plant.applied``,
``plant.disturbance``, ``plant.mass``, ``controller.cmd``, ``controller.att_des`` (the
controller's own filtered phi_d, theta_d and psi_d), ``controller.lambda_hat``, ``estimator.zeta1``,
``estimator.zeta2``, ``estimator.dhat``, ``trajectory.pos``.

The instances are found by their role (:func:`orchestration.metrics.roles.instance_roles`: the
model each runs, from the registry), so the names above are those of the paper's scenarios.

Definitions (see :mod:`orchestration.metrics.definitions` for the functions):

- position errors are true position minus reference (m); attitude errors true angle minus the
  controller's desired angle, wrapped (deg);
- legs come from the scenario's trajectory segment table (parsed by
  ``components.trajectory.parse_segments``); the settling band is :data:`POSITION_BAND` for
  position legs and :data:`HEADING_BAND` for heading legs; a leg's window ends at the stop
  time at the latest, and a leg the run stopped in the middle of (its reference had not
  arrived) has no overshoot or settling time (n/a, ``nan``) and counts in no summary but the lag;
- mass-change runs (a time table on ``plant.mass``): steady-state error = mean signed error in
  the windows of :func:`metrics.steady_windows` (5 s after the change or after the axis' move in
  progress, until the axis moves again or the next change); peak deviation = largest |error| in
  the :data:`PEAK_WINDOW` s after each change; mass estimate 1/lambda_hat per constant phase;
- observer errors: RMS of zeta1 - true angle/position, zeta2 - true rate, dhat - plant
  disturbance (and that RMS over the RMS of the disturbance), per channel.
"""
from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from components.plant import CHANNELS, PlantParams
from components.trajectory import TrajectoryParams, parse_segments

from . import definitions as metrics
from .roles import instance_roles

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


def segments_of(meta: dict[str, Any], instance: str | None = None
                ) -> tuple[tuple, dict[str, float]]:
    """The trajectory's segments and the axes' start values, from a run's metadata.

    Parameters
    ----------
    meta : dict
        A run's metadata.
    instance : str, optional
        The trajectory's instance (default: the instance of role trajectory).

    Returns
    -------
    tuple
        The segments (``components.trajectory.parse_segments``; empty for a shape other than
        the paper's) and the start value of each axis (m, rad).
    """
    p = _params(meta, instance or instance_roles(meta)["trajectory"])
    d = TrajectoryParams()
    if p.get("shape", d.shape) != "paper":
        return (), {}
    segs = parse_segments(p.get("segments", d.segments))
    x0, y0, z0 = _vector_param(p, "start_position", d.start_position)
    return segs, {"x": x0, "y": y0, "z": z0, "psi": p.get("start_yaw", d.start_yaw)}


def mass_table(meta: dict[str, Any], plant: str = "plant"
               ) -> tuple[list[float], list[float]] | None:
    """(times, values) of the time table on ``plant``'s mass input, or None."""
    for tt in meta.get("timetables") or []:
        if tt.get("target") == f"{plant}.mass":
            return list(tt["times"]), list(tt["values"])
    return None


def command_limits(meta: Mapping[str, Any], plant: str) -> tuple[list[float], list[float]]:
    """The lower and upper limit of each command (T, L, M, N) of a run's plant.

    Parameters
    ----------
    meta : mapping
        A run's metadata (the plant's parameters; the components' defaults where unset).
    plant : str
        The plant's instance name.

    Returns
    -------
    (list of float, list of float)
        ``[thrust_min, -L_max, -M_max, -N_max]`` and ``[thrust_max, L_max, M_max, N_max]``
        (N, N m).
    """
    pp = _params(dict(meta), plant)
    d = PlantParams()
    tq = _vector_param(pp, "torque_max", d.torque_max)
    lower = [pp.get("thrust_min", d.thrust_min)] + [-v for v in tq]
    upper = [pp.get("thrust_max", d.thrust_max)] + list(tq)
    return lower, upper


def position_errors(pos: np.ndarray, ref: np.ndarray) -> dict[str, np.ndarray]:
    """True position minus reference, per axis.

    Parameters
    ----------
    pos, ref : ndarray, shape (n, 3)
        x, y, z of the plant and of the reference (m).

    Returns
    -------
    dict of str to ndarray
        ``{"x": ..., "y": ..., "z": ...}`` (m).
    """
    return {"x": pos[:, 0] - ref[:, 0], "y": pos[:, 1] - ref[:, 1], "z": pos[:, 2] - ref[:, 2]}


def attitude_errors_deg(state: np.ndarray, att_des: np.ndarray) -> dict[str, np.ndarray]:
    """True angle minus the controller's desired angle, wrapped, per angle.

    Parameters
    ----------
    state : ndarray, shape (n, 12)
        ``plant.state``.
    att_des : ndarray, shape (n, 3)
        The controller's desired phi, theta, psi (rad).

    Returns
    -------
    dict of str to ndarray
        ``{"phi": ..., "theta": ..., "psi": ...}`` (deg).
    """
    return {a: np.degrees(metrics.wrapped(state[:, 2 * i] - att_des[:, i]))
            for i, a in enumerate(("phi", "theta", "psi"))}


def tracking_of(res: Any, roles: Mapping[str, str]) -> tuple[np.ndarray, np.ndarray] | None:
    """The plant's ``state`` and the reference position of a run, when both were recorded.

    Parameters
    ----------
    res : Results
        A run's recorded signals.
    roles : mapping
        Role -> instance (:func:`~orchestration.metrics.roles.instance_roles`).

    Returns
    -------
    (ndarray, ndarray) or None
        ``plant.state`` (n, 12) and the trajectory's ``pos`` (n, 3); None if either is missing.
    """
    s = res.vector(f"{roles['plant']}.state", 12)
    ref = res.vector(f"{roles['trajectory']}.pos", 3)
    return None if s is None or ref is None else (s, ref)


def run_metrics(res: Any, roles: Mapping[str, str] | None = None) -> dict[str, Any]:
    """All metrics of one run (a nested dict of floats; see the module docstring).

    Parameters
    ----------
    res : Results
        The run's recorded signals and metadata (the signals of the module docstring).
    roles : mapping, optional
        Role -> instance (default: from the metadata,
        :func:`~orchestration.metrics.roles.instance_roles`).

    Returns
    -------
    dict
        Tracking, legs, attitude, effort, saturation, observer and (with a time table on the
        plant's mass) mass-change metrics.
    """
    meta = res.metadata or {}
    ro = dict(roles) if roles is not None else instance_roles(meta)
    pl, ctl, est = ro["plant"], ro["controller"], ro["estimator"]
    t = res.time
    stop = float(t[-1])
    found = tracking_of(res, ro)
    if found is None:
        raise KeyError(f"run_metrics: '{pl}.state' or '{ro['trajectory']}.pos' was not recorded")
    s, ref = found
    pos = s[:, [8, 10, 6]]                              # x, y, z
    err = position_errors(pos, ref)
    out: dict[str, Any] = {"stop_time": stop}
    out["rmse"] = metrics.tracking_rmse(pos, ref)
    out["max_abs_error"] = {a: metrics.max_abs(e) for a, e in err.items()}

    att_err = attitude_errors_deg(s, res.vector(f"{ctl}.att_des", 3))
    out["attitude_rmse_deg"] = {a: metrics.rmse(e) for a, e in att_err.items()}
    out["attitude_max_deg"] = {a: float(np.max(np.abs(e))) for a, e in att_err.items()}

    segs, start = segments_of(meta, ro["trajectory"])
    out["legs"] = _legs(res, ro, segs, start, pos, ref, s[:, 4])
    out["leg_summary"] = _leg_summary(out["legs"])

    # effort, saturation, tilt
    cmd = res.vector(f"{ctl}.cmd", 4)
    applied = res.vector(f"{pl}.applied", 4)
    lower, upper = command_limits(meta, pl)
    out["effort_rms"] = dict(zip(("T", "L", "M", "N"), metrics.control_effort(cmd)))
    out["saturation_fraction"] = metrics.limit_fraction(applied, lower, upper)
    out["clipped_fraction"] = metrics.saturation_fraction(cmd, applied)
    out["max_tilt_deg"] = metrics.max_tilt_deg(s[:, 0], s[:, 2])
    out["observer"] = _observer(res, pl, est, s)

    table = mass_table(meta, pl)
    if table is not None:
        out.update(_mass_change(res, ctl, table, segs, err))
    return out


def _legs(res: Any, ro: Mapping[str, str], segs: tuple, start: dict[str, float],
          pos: np.ndarray, ref: np.ndarray, psi: np.ndarray) -> list[dict[str, Any]]:
    """Every started leg of the trajectory with its response (window cut at the stop time)."""
    t = res.time
    stop = float(t[-1])
    values = {"x": pos[:, 0], "y": pos[:, 1], "z": pos[:, 2], "psi": psi}
    refs = {"x": ref[:, 0], "y": ref[:, 1], "z": ref[:, 2]}
    if f"{ro['trajectory']}.yaw[1]" in res:
        refs["psi"] = res[f"{ro['trajectory']}.yaw[1]"]
    legs = []
    for leg in metrics.trajectory_legs(segs, start, stop):
        if leg["t0"] >= stop or leg["axis"] not in refs:
            continue
        band = HEADING_BAND if leg["axis"] == "psi" else POSITION_BAND
        t_end = min(leg["t_end"], stop)
        r = metrics.leg_response(t, values[leg["axis"]], refs[leg["axis"]], leg["t0"], leg["t1"],
                                 t_end, leg["initial"], leg["target"], band)
        legs.append({**leg, "t_end": t_end, **r})
    return legs


def _observer(res: Any, pl: str, est: str, s: np.ndarray) -> dict[str, Any]:
    """RMS errors of the ESO's zeta1, zeta2 and of the DO's dhat, per channel."""
    t = res.time
    z1, z2 = res.vector(f"{est}.zeta1", 6), res.vector(f"{est}.zeta2", 6)
    dh, dist = res.vector(f"{est}.dhat", 6), res.vector(f"{pl}.disturbance", 6)
    obs: dict[str, Any] = {"zeta1": {}, "zeta2": {}, "dhat": {}}
    for i, c in enumerate(CHANNELS):
        xi, vi = STATE_OF[c]
        e1 = z1[:, i] - s[:, xi - 1]
        if c == "psi":
            e1 = metrics.wrapped(e1)
        obs["zeta1"][c] = metrics.rmse(e1)
        obs["zeta2"][c] = metrics.rmse(z2[:, i] - s[:, vi - 1])
        obs["dhat"][c] = metrics.estimate_error(t, dh[:, i], dist[:, i], skip=1.0)
    return obs


def _mass_change(res: Any, ctl: str, table: tuple[list[float], list[float]], segs: tuple,
                 err: dict[str, np.ndarray]) -> dict[str, Any]:
    """Steady-state errors, peak deviations and the mass estimate around the mass changes."""
    t = res.time
    stop = float(t[-1])
    times, vals = table
    events = [tc for tc, v0, v1 in zip(times[1:], vals, vals[1:]) if v1 != v0 and tc < stop]
    out: dict[str, Any] = {"mass_changes": events}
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
    lam = res[f"{ctl}.lambda_hat"]
    m_hat = 1.0 / np.maximum(lam, 1e-12)
    phases = metrics.constant_phases(times, vals, float(t[0]), stop)
    out["mass_estimate"] = metrics.mass_estimate(t, m_hat, phases)
    return out


def _leg_summary(legs: list[dict[str, Any]]) -> dict[str, dict[str, float]]:
    """Per axis: largest and mean overshoot (m, %), mean settling time, unsettled legs, mean lag.

    An unsettled leg counts in the settling time with its judging window t_end - t1. A leg the
    run stopped in the middle of counts in the lag only: with no finished leg the axis'
    overshoot and settling time are ``nan`` (n/a), never 0.
    """
    out = {}
    nan = float("nan")
    for axis in ("x", "y", "z", "psi"):
        mine = [g for g in legs if g["axis"] == axis]
        if not mine:
            continue
        done = [g for g in mine if metrics.leg_finished(g)]
        # an unsettled leg counts with its whole judging window (a censored settling time)
        settle = [g["settling_time_s"] if not math.isnan(g["settling_time_s"])
                  else g["t_end"] - g["t1"] for g in done]
        out[axis] = {
            "overshoot_max_m": max(g["overshoot_m"] for g in done) if done else nan,
            "overshoot_mean_m": float(np.mean([g["overshoot_m"] for g in done])) if done else nan,
            "overshoot_max_pct": max(g["overshoot_pct"] for g in done) if done else nan,
            "settling_mean_s": float(np.mean(settle)) if done else nan,
            "unsettled_legs": float(sum(math.isnan(g["settling_time_s"]) for g in done)),
            "lag_mean_s": float(np.nanmean([g["lag_s"] for g in mine]))
            if any(not math.isnan(g["lag_s"]) for g in mine) else nan,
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
