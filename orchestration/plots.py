"""Figures of a run of the biplane loop (matplotlib, Agg backend), saved as PNGs next to the CSV.

The instances are found by the model they run (from the metadata: ``BiplanePlant``,
``BiplaneTrajectory``, ``BiplaneEstimator``, a controller), falling back to the instance names
``plant``, ``trajectory``, ``estimator``, ``controller``. Each figure is drawn only if the
signals it needs were recorded:

- ``tracking.png``: x, y, z, psi of the plant against the trajectory's references;
- ``attitude.png``: phi, theta, psi against the controller's desired (filtered) attitude;
- ``controls.png``: the commanded thrust and moments (and the applied, saturated ones);
- ``observer.png``: the ESO estimates zeta1 (angles, positions) and zeta2 (rates) against the
  true state;
- ``disturbance.png``: the DO estimate d-hat against the disturbance applied in the plant;
- ``adaptation.png``: the controller's lambda-hat (1/m estimate) against 1/m of the plant.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from components.catalog import MODELS
from components.plant import CHANNELS

from .cosim.results import Results, read_results

#: plant.state element (1-based) of each channel and of its rate
STATE_OF = {"phi": 1, "theta": 3, "psi": 5, "z": 7, "x": 9, "y": 11}
RATE_OF = {"phi": 2, "theta": 4, "psi": 6, "z": 8, "x": 10, "y": 12}
UNITS = {"phi": "rad", "theta": "rad", "psi": "rad", "z": "m", "x": "m", "y": "m"}


def roles(results: Results) -> dict[str, str]:
    """Instance name of each role (plant, trajectory, estimator, controller, wind) in a run."""
    found: dict[str, str] = {}
    models = {name: info.get("model", "")
              for name, info in results.metadata.get("instances", {}).items()}
    for name, model in models.items():
        role = MODELS[model].role if model in MODELS else None
        if role and role not in found:
            found[role] = name
    for role in ("plant", "trajectory", "estimator", "controller", "wind"):
        found.setdefault(role, role)
    return found


def _get(r: Results, name: str) -> np.ndarray | None:
    return r.signals.get(name)


def _figure(rows: int, cols: int = 1, title: str = "") -> tuple[Any, np.ndarray]:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(rows, cols, sharex=True, squeeze=False,
                             figsize=(9 if cols == 1 else 12, 1.9 * rows + 0.8))
    if title:
        fig.suptitle(title)
    return fig, axes


def _save(fig: Any, path: Path) -> Path:
    import matplotlib.pyplot as plt

    for ax in fig.axes:
        ax.grid(True, alpha=0.3)
    fig.axes[-1].set_xlabel("time (s)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _truth_vs(r: Results, out: Path, name: str, title: str, pairs: list[tuple[str, Any, Any, str]],
              labels: tuple[str, str]) -> Path | None:
    """One subplot per (label, truth, estimate-or-reference, unit) with either recorded."""
    pairs = [p for p in pairs if p[1] is not None or p[2] is not None]
    if not pairs:
        return None
    fig, axes = _figure(len(pairs), 1, title)
    t = r.time
    for ax, (label, truth, other, unit) in zip(axes[:, 0], pairs):
        if other is not None:
            ax.plot(t, other, "--", color="tab:orange", label=labels[1])
        if truth is not None:
            ax.plot(t, truth, color="tab:blue", lw=1.0, label=labels[0])
        ax.set_ylabel(f"{label} ({unit})")
    axes[0, 0].legend(loc="best", fontsize="small")
    return _save(fig, out / name)


def plot_tracking(r: Results, out: Path) -> Path | None:
    """x, y, z, psi against the references."""
    ro = roles(r)
    p, tr = ro["plant"], ro["trajectory"]
    ref = {"x": f"{tr}.pos[1]", "y": f"{tr}.pos[2]", "z": f"{tr}.pos[3]", "psi": f"{tr}.yaw[1]"}
    pairs = [(ch, _get(r, f"{p}.state[{STATE_OF[ch]}]"), _get(r, ref[ch]), UNITS[ch])
             for ch in ("x", "y", "z", "psi")]
    return _truth_vs(r, out, "tracking.png", "Tracking (NED, z down)", pairs,
                     ("plant", "reference"))


def plot_attitude(r: Results, out: Path) -> Path | None:
    """phi, theta, psi against the desired attitude."""
    ro = roles(r)
    p, c = ro["plant"], ro["controller"]
    pairs = [(ch, _get(r, f"{p}.state[{STATE_OF[ch]}]"), _get(r, f"{c}.att_des[{i + 1}]"), "rad")
             for i, ch in enumerate(("phi", "theta", "psi"))]
    return _truth_vs(r, out, "attitude.png", "Attitude", pairs, ("plant", "desired"))


def plot_controls(r: Results, out: Path) -> Path | None:
    """Commanded (and applied) thrust and body moments."""
    ro = roles(r)
    c, p = ro["controller"], ro["plant"]
    names = (("T", "N"), ("L", "N.m"), ("M", "N.m"), ("N", "N.m"))
    rows = [(lab, unit, _get(r, f"{c}.cmd[{i + 1}]"), _get(r, f"{p}.applied[{i + 1}]"))
            for i, (lab, unit) in enumerate(names)]
    rows = [row for row in rows if row[2] is not None or row[3] is not None]
    if not rows:
        return None
    fig, axes = _figure(len(rows), 1, "Control inputs")
    for ax, (lab, unit, cmd, applied) in zip(axes[:, 0], rows):
        if cmd is not None:
            ax.plot(r.time, cmd, lw=1.0, label="commanded")
        if applied is not None:
            ax.plot(r.time, applied, "--", lw=1.0, label="applied (saturated)")
        ax.set_ylabel(f"{lab} ({unit})")
    axes[0, 0].legend(loc="best", fontsize="small")
    return _save(fig, out / "controls.png")


def plot_observer(r: Results, out: Path) -> Path | None:
    """ESO zeta1 and zeta2 against the true state (left: channels, right: rates)."""
    ro = roles(r)
    p, e = ro["plant"], ro["estimator"]
    have = [_get(r, f"{e}.zeta1[{i + 1}]") is not None or _get(r, f"{e}.zeta2[{i + 1}]") is not None
            for i in range(6)]
    if not any(have) or _get(r, f"{p}.state[1]") is None:
        return None
    fig, axes = _figure(6, 2, "Observer estimates (ESO) against the truth")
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


def plot_adaptation(r: Results, out: Path) -> Path | None:
    """lambda-hat against 1/m (when the plant's mass input was recorded)."""
    ro = roles(r)
    lam = _get(r, f"{ro['controller']}.lambda_hat")
    if lam is None:
        return None
    fig, axes = _figure(1, 1, "Adaptation: lambda-hat = estimate of 1/m")
    ax = axes[0, 0]
    mass = _get(r, f"{ro['plant']}.mass")
    if mass is not None:
        ax.plot(r.time, 1.0 / mass, "--", color="tab:orange", label="1/m (plant)")
    ax.plot(r.time, lam, color="tab:blue", lw=1.0, label="lambda-hat")
    ax.set_ylabel("1/kg")
    ax.legend(loc="best", fontsize="small")
    return _save(fig, out / "adaptation.png")


PLOTS = (plot_tracking, plot_attitude, plot_controls, plot_observer, plot_disturbance,
         plot_adaptation)


def plot_results(path: str | Path) -> list[Path]:
    """Draw every figure whose signals are in the results at ``path`` (folder or CSV).

    Returns the PNG files written, in the folder of the CSV.
    """
    r = read_results(path)
    out = r.path if r.path is not None else Path(path)
    if len(r.time) == 0:
        return []
    files = []
    for plot in PLOTS:
        f = plot(r, out)
        if f is not None:
            files.append(f)
    return files
