"""Figures of a run of the biplane loop (matplotlib, Agg backend), saved as PNGs next to the CSV.

The instances are found by the role of the model they run (the model registry,
``components.catalog``, through :func:`orchestration.metrics.roles.instance_roles`), falling
back to the instance names ``plant``, ``trajectory``, ``estimator``, ``controller``. Every figure
is titled with what it shows and the scenario's title (which names what was swapped). Each
figure is drawn only if the signals it needs were recorded:

- ``tracking.png``: x, y, z, psi of the plant against the trajectory's references, and beside
  them the tracking error (mm; psi in mdeg) with its RMSE and largest value;
- ``attitude.png``: phi, theta, psi against the controller's desired (filtered) attitude;
- ``controls.png``: the commanded thrust and moments (and the applied, saturated ones), the
  plant's limits and the samples at a limit marked, with the share of the time there;
- ``observer.png``: the ESO estimates zeta1 (angles, positions) and zeta2 (rates) against the
  true state;
- ``disturbance.png``: the DO estimate d-hat against the disturbance applied in the plant;
- ``adaptation.png``, for an adaptive controller only (the registry's ``adaptive`` flag): the
  controller's lambda-hat (1/m estimate) against the true 1/m, and the mass it implies against
  the true mass (the plant's recorded mass input, else its time table, parameter or start value).
"""
from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from components.plant import CHANNELS, Plant

from .cosim.results import Results, read_results
from .cosim.safe_files import replacing
from .metrics import definitions
from .metrics.roles import instance_roles, is_adaptive
from .metrics.run import command_limits

#: plant.state element (1-based) of each channel and of its rate
STATE_OF = {"phi": 1, "theta": 3, "psi": 5, "z": 7, "x": 9, "y": 11}
RATE_OF = {"phi": 2, "theta": 4, "psi": 6, "z": 8, "x": 10, "y": 12}
UNITS = {"phi": "rad", "theta": "rad", "psi": "rad", "z": "m", "x": "m", "y": "m"}


def roles(results: Results) -> dict[str, str]:
    """Instance name of each role (plant, trajectory, estimator, controller, wind) in a run.

    Parameters
    ----------
    results : Results
        A run's results (its metadata names each instance's model).

    Returns
    -------
    dict of str to str
        :func:`orchestration.metrics.roles.instance_roles` of its metadata.
    """
    return instance_roles(results.metadata)


def figure_title(results: Results, what: str) -> str:
    """The title of a figure: what it shows, then the scenario's title (or file name).

    Parameters
    ----------
    results : Results
        A run's results.
    what : str
        What the figure shows (``"Tracking"``).

    Returns
    -------
    str
        ``what`` alone when the metadata names no scenario.
    """
    sc = results.metadata.get("scenario") or {}
    name = sc.get("title") or (Path(sc["file"]).stem if sc.get("file") else "")
    return f"{what}\n{name}" if name else what


def _get(r: Results, name: str) -> np.ndarray | None:
    return r.signals.get(name)


def _figure(rows: int, cols: int = 1, title: str = "") -> tuple[Any, np.ndarray]:
    import matplotlib  # deferred: matplotlib (0.4 s, pyplot 0.9 s with numpy); only figures need it
    matplotlib.use("Agg")
    # deferred: matplotlib (0.4 s, pyplot 0.9 s with numpy); only figures need it
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(rows, cols, sharex=True, squeeze=False,
                             figsize=(9 if cols == 1 else 12, 1.9 * rows + 1.1))
    if title:
        fig.suptitle(title, fontsize=11)
    return fig, axes


def _save(fig: Any, path: Path) -> Path:
    # deferred: matplotlib (0.4 s, pyplot 0.9 s with numpy); only figures need it
    import matplotlib.pyplot as plt

    for ax in fig.axes:
        ax.grid(True, alpha=0.3)
    fig.axes[-1].set_xlabel("time (s)")
    fig.tight_layout()
    try:    # into a new file renamed into place: never through a link or into a pipe there
        with replacing(path) as f:
            fig.savefig(f, format="png", dpi=110)
    finally:
        plt.close(fig)
    return path


def _truth_vs(r: Results, out: Path, name: str, title: str, pairs: list[tuple[str, Any, Any, str]],
              labels: tuple[str, str]) -> Path | None:
    """One subplot per (label, truth, estimate-or-reference, unit) with either recorded."""
    pairs = [p for p in pairs if p[1] is not None or p[2] is not None]
    if not pairs:
        return None
    fig, axes = _figure(len(pairs), 1, figure_title(r, title))
    t = r.time
    for ax, (label, truth, other, unit) in zip(axes[:, 0], pairs):
        if other is not None:
            ax.plot(t, other, "--", color="tab:orange", label=labels[1])
        if truth is not None:
            ax.plot(t, truth, color="tab:blue", lw=1.0, label=labels[0])
        ax.set_ylabel(f"{label} ({unit})")
    axes[0, 0].legend(loc="best", fontsize="small")
    return _save(fig, out / name)


#: Scale and unit of each channel's tracking error in the error panel.
ERROR_UNITS = {"x": (1e3, "mm"), "y": (1e3, "mm"), "z": (1e3, "mm"),
               "psi": (1e3 * 180.0 / np.pi, "mdeg")}


def plot_tracking(r: Results, out: Path) -> Path | None:
    """x, y, z, psi against the references; beside them the error (mm, mdeg), RMSE and max."""
    ro = roles(r)
    p, tr = ro["plant"], ro["trajectory"]
    ref = {"x": f"{tr}.pos[1]", "y": f"{tr}.pos[2]", "z": f"{tr}.pos[3]", "psi": f"{tr}.yaw[1]"}
    pairs = [(ch, _get(r, f"{p}.state[{STATE_OF[ch]}]"), _get(r, ref[ch]), UNITS[ch])
             for ch in ("x", "y", "z", "psi")]
    title = "Tracking (NED, z down): the plant against the reference, and the error"
    if not any(truth is not None and other is not None for _, truth, other, _ in pairs):
        return _truth_vs(r, out, "tracking.png", "Tracking (NED, z down)", pairs,
                         ("plant", "reference"))
    pairs = [pr for pr in pairs if pr[1] is not None or pr[2] is not None]
    fig, axes = _figure(len(pairs), 2, figure_title(r, title))
    t = r.time
    for row, (ch, truth, other, unit) in enumerate(pairs):
        ax, ex = axes[row, 0], axes[row, 1]
        if other is not None:
            ax.plot(t, other, "--", color="tab:orange", label="reference")
        if truth is not None:
            ax.plot(t, truth, color="tab:blue", lw=1.0, label="plant")
        ax.set_ylabel(f"{ch} ({unit})")
        if truth is None or other is None:
            ex.axis("off")
            continue
        err = truth - other
        if ch == "psi":
            err = definitions.wrapped(err)
        scale, eunit = ERROR_UNITS[ch]
        ex.plot(t, scale * err, color="tab:red", lw=0.8)
        ex.axhline(0.0, color="black", lw=0.6)
        ex.set_ylabel(f"{ch} error ({eunit})")
        ex.set_title(f"RMSE {scale * definitions.rmse(err):.3g} {eunit}, max "
                     f"{scale * definitions.max_abs(err):.3g} {eunit}", fontsize=9, loc="right")
    axes[0, 0].legend(loc="best", fontsize="small")
    axes[-1, 0].set_xlabel("time (s)")
    return _save(fig, out / "tracking.png")


def plot_attitude(r: Results, out: Path) -> Path | None:
    """phi, theta, psi against the desired attitude."""
    ro = roles(r)
    p, c = ro["plant"], ro["controller"]
    pairs = [(ch, _get(r, f"{p}.state[{STATE_OF[ch]}]"), _get(r, f"{c}.att_des[{i + 1}]"), "rad")
             for i, ch in enumerate(("phi", "theta", "psi"))]
    return _truth_vs(r, out, "attitude.png", "Attitude", pairs, ("plant", "desired"))


def plot_controls(r: Results, out: Path) -> Path | None:
    """Commanded (and applied) thrust and body moments; the limits and the samples at them."""
    ro = roles(r)
    c, p = ro["controller"], ro["plant"]
    names = (("T", "N"), ("L", "N.m"), ("M", "N.m"), ("N", "N.m"))
    lower, upper = command_limits(r.metadata, p)
    rows = [(lab, unit, _get(r, f"{c}.cmd[{i + 1}]"), _get(r, f"{p}.applied[{i + 1}]"),
             lower[i], upper[i]) for i, (lab, unit) in enumerate(names)]
    rows = [row for row in rows if row[2] is not None or row[3] is not None]
    if not rows:
        return None
    fig, axes = _figure(len(rows), 1, figure_title(
        r, "Control inputs: commanded, applied, and the time at the plant's limits (red)"))
    for ax, (lab, unit, cmd, applied, lo, hi) in zip(axes[:, 0], rows):
        if cmd is not None:
            ax.plot(r.time, cmd, lw=1.0, label="commanded")
        if applied is not None:
            ax.plot(r.time, applied, "--", lw=1.0, label="applied (saturated)")
        shown = applied if applied is not None else cmd
        assert shown is not None                        # rows without either are left out
        _mark_limits(ax, r.time, shown, lo, hi, unit)
        ax.set_ylabel(f"{lab} ({unit})")
    axes[0, 0].legend(loc="upper right", fontsize="x-small")
    return _save(fig, out / "controls.png")


def _mark_limits(ax: Any, t: np.ndarray, v: np.ndarray, lo: float, hi: float, unit: str) -> None:
    """Mark the limits a command comes near and the time it sits at one.

    The limits as dotted lines, the time spans at one as red bands (the samples as red dots)
    and the share of the time there in the panel's title.
    """
    at = definitions.at_limits(v[:, None], [lo], [hi])[:, 0]
    span = hi - lo
    for limit in (lo, hi):
        if np.min(np.abs(v - limit)) < 0.1 * span:
            ax.axhline(limit, color="tab:red", lw=0.8, ls=":")
    share = 100.0 * float(np.mean(at))
    ax.set_title(f"at the limit ({lo:g} or {hi:g} {unit}): {share:.2g} % of the time",
                 fontsize=9, loc="right", color="tab:red" if at.any() else "black")
    if not at.any():
        return
    edges = np.flatnonzero(np.diff(np.concatenate(([0], at.astype(np.int8), [0]))))
    # runs of samples at a limit, each at least 0.3 % of the time axis wide (visible)
    half = max(float(np.median(np.diff(t))) if len(t) > 1 else 0.0,
               0.003 * float(t[-1] - t[0])) / 2
    for i, j in zip(edges[0::2], edges[1::2]):
        ax.axvspan(t[i] - half, t[j - 1] + half, color="tab:red", alpha=0.25, lw=0)
    ax.plot(t[at], v[at], ".", color="tab:red", ms=4, zorder=5)


def plot_observer(r: Results, out: Path) -> Path | None:
    """ESO zeta1 and zeta2 against the true state (left: channels, right: rates)."""
    ro = roles(r)
    p, e = ro["plant"], ro["estimator"]
    have = [_get(r, f"{e}.zeta1[{i + 1}]") is not None or _get(r, f"{e}.zeta2[{i + 1}]") is not None
            for i in range(6)]
    if not any(have) or _get(r, f"{p}.state[1]") is None:
        return None
    fig, axes = _figure(6, 2, figure_title(r, "Observer estimates (ESO) against the truth"))
    for i, ch in enumerate(CHANNELS):
        for col, (est, elem, unit) in enumerate(
                ((f"{e}.zeta1[{i + 1}]", STATE_OF[ch], UNITS[ch]),
                 (f"{e}.zeta2[{i + 1}]", RATE_OF[ch], UNITS[ch] + "/s"))):
            ax = axes[i, col]
            truth, estimate = _get(r, f"{p}.state[{elem}]"), _get(r, est)
            if estimate is not None:
                ax.plot(r.time, estimate, "--", color="tab:orange", label="estimate")
            if truth is not None:
                ax.plot(r.time, truth, color="tab:blue", lw=1.0, label="truth")
            ax.set_ylabel(f"{ch}{'' if col == 0 else chr(39)} ({unit})")
    axes[0, 0].legend(loc="best", fontsize="small")
    axes[-1, 1].set_xlabel("time (s)")
    return _save(fig, out / "observer.png")


def plot_disturbance(r: Results, out: Path) -> Path | None:
    """DO estimates d-hat against the disturbance applied in the plant."""
    ro = roles(r)
    p, e = ro["plant"], ro["estimator"]
    units = ("rad/s2",) * 3 + ("m/s2",) * 3
    pairs = [(f"d_{ch}", _get(r, f"{p}.disturbance[{i + 1}]"), _get(r, f"{e}.dhat[{i + 1}]"),
              units[i]) for i, ch in enumerate(CHANNELS)]
    return _truth_vs(r, out, "disturbance.png", "Disturbance: DO estimate against the applied",
                     pairs, ("applied (plant, eq. 1)", "estimate (d-hat)"))


def true_mass(r: Results) -> np.ndarray | None:
    """The plant's true mass at every recorded time (kg).

    Parameters
    ----------
    r : Results
        A run's results.

    Returns
    -------
    ndarray or None
        The recorded mass input; else its time table (held or linear), its parameter value or
        the plant's start value, from the metadata; None without a plant in the metadata.
    """
    p = roles(r)["plant"]
    recorded = _get(r, f"{p}.mass")
    if recorded is not None:
        return recorded
    meta = r.metadata
    for tt in meta.get("timetables") or []:
        if tt.get("target") == f"{p}.mass":
            times, values = np.asarray(tt["times"], float), np.asarray(tt["values"], float)
            if tt.get("interpolation") == "linear":
                return np.interp(r.time, times, values)
            i = np.searchsorted(times, r.time + 1e-9, side="right") - 1
            return values[np.clip(i, 0, len(values) - 1)]
    inst = (meta.get("instances") or {}).get(p)
    if inst is None:
        return None
    mass = (inst.get("parameters") or {}).get("mass")
    if mass is None:
        start = next(sig.start for sig in Plant.inputs if sig.name == "mass")
        mass = start[0] if isinstance(start, tuple) else start
    return np.full(r.time.shape, float(mass))


def plot_adaptation(r: Results, out: Path) -> Path | None:
    """lambda-hat against the true 1/m, and the mass it implies (adaptive controllers only)."""
    ro = roles(r)
    lam = _get(r, f"{ro['controller']}.lambda_hat")
    if lam is None or not is_adaptive(r.metadata, ro["controller"]):
        return None
    fig, axes = _figure(2, 1, figure_title(
        r, "Adaptation: lambda-hat, the controller's estimate of 1/m, against the truth"))
    mass = true_mass(r)
    for ax, est, truth, unit, label in (
            (axes[0, 0], lam, None if mass is None else 1.0 / mass, "1/kg", "1/m"),
            (axes[1, 0], 1.0 / np.maximum(lam, 1e-12), mass, "kg", "m")):
        if truth is not None:
            ax.plot(r.time, truth, "--", color="tab:orange", label=f"true {label} (plant)")
        ax.plot(r.time, est, color="tab:blue", lw=1.0,
                label="lambda-hat" if unit == "1/kg" else "1 / lambda-hat")
        ax.set_ylabel(f"{label} ({unit})")
        ax.legend(loc="best", fontsize="small")
    return _save(fig, out / "adaptation.png")


PLOTS = (plot_tracking, plot_attitude, plot_controls, plot_observer, plot_disturbance,
         plot_adaptation)


def plot_results(path: str | Path | Results) -> list[Path]:
    """Draw every figure whose signals are in the results.

    Parameters
    ----------
    path : path or Results
        A results folder or its CSV, or results already read (with their ``path``).

    Returns
    -------
    list of Path
        The PNG files written, in the folder of the CSV.
    """
    r = path if isinstance(path, Results) else read_results(path)
    if r.path is None and isinstance(path, Results):
        raise ValueError("plot_results: these results have no folder to draw into")
    out = r.path if r.path is not None else Path(str(path))
    if len(r.time) == 0:
        return []
    files = []
    for plot in PLOTS:
        f = plot(r, out)
        if f is not None:
            files.append(f)
    return files
