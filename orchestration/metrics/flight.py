"""How well one run flew: the tracking summary every run reports (``run``, ``inspect``, the API).

When a run recorded the plant's state and the trajectory's reference position (the instances
found by their role in the model registry, :func:`~orchestration.metrics.roles.instance_roles`),
:func:`flight_metrics` gives, with the definitions of the sweeps and the paper study
(:mod:`orchestration.metrics.definitions`, through the helpers of
:mod:`orchestration.metrics.run`; the keys are theirs, in SI units):

- ``rmse``: per axis and 3D RMSE of true position minus reference (m);
- ``max_abs_error``: the largest |error| per axis (m);
- ``attitude_rmse_deg``: RMSE of the true angle minus the controller's desired one (deg), when
  the controller's ``att_des`` was recorded;
- ``limit_share``: the share of the time (0 to 1) each command (T, L, M, N) sat at its limit
  (the plant's ``applied``, else the controller's ``cmd``, against the plant's limits), and
  ``saturation_fraction``, the share with any of them at its limit.

:func:`format_flight_metrics` prints them with their units (mm, mdeg, %).
"""
from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from . import definitions as metrics
from .roles import instance_roles
from .run import attitude_errors_deg, command_limits, position_errors, tracking_of

#: The commands, in the order of ``cmd`` and ``applied``.
COMMANDS = ("T", "L", "M", "N")


def flight_metrics(res: Any, roles: Mapping[str, str] | None = None) -> dict[str, Any] | None:
    """The tracking summary of one run (see the module docstring).

    Parameters
    ----------
    res : Results
        The run's recorded signals and metadata (the rows up to a failure, if it failed).
    roles : mapping, optional
        Role -> instance (default: from the metadata).

    Returns
    -------
    dict or None
        ``samples``, ``from_s``, ``to_s``, ``rmse``, ``max_abs_error`` and, when recorded,
        ``attitude_rmse_deg``, ``limit_share``, ``saturation_fraction`` (m, deg, shares 0-1);
        None when the plant's state or the reference position was not recorded, or fewer
        than two rows were (a run that failed at its first step).
    """
    meta = res.metadata or {}
    ro = dict(roles) if roles is not None else instance_roles(meta)
    found = tracking_of(res, ro)
    if found is None or len(res.time) < 2:
        return None
    s, ref = found
    pos = s[:, [8, 10, 6]]                              # x, y, z
    err = position_errors(pos, ref)
    out: dict[str, Any] = {"samples": int(len(res.time)), "from_s": float(res.time[0]),
                           "to_s": float(res.time[-1]),
                           "rmse": metrics.tracking_rmse(pos, ref),
                           "max_abs_error": {a: metrics.max_abs(e) for a, e in err.items()}}
    att = res.vector(f"{ro['controller']}.att_des", 3)
    if att is not None:
        out["attitude_rmse_deg"] = {a: metrics.rmse(e)
                                    for a, e in attitude_errors_deg(s, att).items()}
    source = f"{ro['plant']}.applied"
    commands = res.vector(source, 4)
    if commands is None:
        source = f"{ro['controller']}.cmd"
        commands = res.vector(source, 4)
    if commands is not None:
        lower, upper = command_limits(meta, ro["plant"])
        out["limit_share"] = dict(zip(COMMANDS, metrics.limit_shares(commands, lower, upper)))
        out["saturation_fraction"] = metrics.limit_fraction(commands, lower, upper)
        out["limits_of"] = source
    return out


def _row(name: str, values: Mapping[str, Any], keys: tuple[str, ...], scale: float) -> str:
    cells = ", ".join(_num(values.get(k), scale) for k in keys)
    return f"  {name:<38} {cells}"


def _num(v: Any, scale: float) -> str:
    if v is None or v != v:                 # null in the JSON, nan
        return "n/a"
    return f"{v * scale:.4g}"


def format_flight_metrics(m: Mapping[str, Any] | None, failed: bool = False) -> list[str]:
    """The lines ``run`` and ``inspect`` print for :func:`flight_metrics` (units in the names).

    Parameters
    ----------
    m : mapping or None
        :func:`flight_metrics` of a run, or what ``metadata.json`` keeps of it.
    failed : bool
        The run failed: the metrics are over the rows up to the failure.

    Returns
    -------
    list of str
        A header and one line per metric; empty when ``m`` is None.
    """
    if not m:
        return []
    span = f"{_num(m.get('from_s'), 1)}-{_num(m.get('to_s'), 1)} s, {m.get('samples')} samples"
    lines = [f"How it flew (plant against the reference, {span}"
             f"{', up to the failure' if failed else ''}):",
             _row("3D RMSE (mm)", m["rmse"], ("3d",), 1e3),
             _row("RMSE x, y, z (mm)", m["rmse"], ("x", "y", "z"), 1e3),
             _row("max error x, y, z (mm)", m["max_abs_error"], ("x", "y", "z"), 1e3)]
    if m.get("attitude_rmse_deg"):
        lines.append(_row("attitude RMSE phi, theta, psi (mdeg)", m["attitude_rmse_deg"],
                          ("phi", "theta", "psi"), 1e3))
    if m.get("limit_share"):
        lines.append(_row("time at the limit T, L, M, N (%)", m["limit_share"], COMMANDS,
                          100.0))
    return lines
