"""The paper's figures (matplotlib, Agg): one PNG per manifest figure.

Each figure has one row per panel and two columns: left, the signal of every compared run (seed 1)
against the reference (black, dashed); right, the tracking error of every run (seed 1, a line)
with the band between the smallest and largest error over all seeds (shaded). Mass-change
instants are drawn as vertical dotted lines when the figure asks for them.

Panels: ``x``, ``y`` (m), ``altitude`` (h = -z, m), ``phi``, ``theta``, ``psi`` (deg; the
reference is each run's own desired angle, the left column draws the first run's), ``mass``
(1/lambda_hat against plant.mass, kg).
"""
from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

#: Panel -> (axis label, error label, error scale).
PANEL_INFO = {
    "x": ("x (m)", "x error (mm)", 1e3),
    "y": ("y (m)", "y error (mm)", 1e3),
    "altitude": ("altitude h = -z (m)", "altitude error (mm)", 1e3),
    "phi": ("roll phi (deg)", "phi - phi_d (deg)", 1.0),
    "theta": ("pitch theta (deg)", "theta - theta_d (deg)", 1.0),
    "psi": ("yaw psi (deg)", "psi - psi_d (deg)", 1.0),
    "mass": ("mass (kg)", "1/lambda_hat - m (kg)", 1.0),
}


def panel_signals(res: Any, key: str) -> tuple[np.ndarray, np.ndarray] | None:
    """(value, reference) of panel ``key`` from a run's results; None if not recorded."""
    s = res.vector("plant.state", 12)
    if key in ("x", "y", "altitude"):
        ref = res.vector("trajectory.pos", 3)
        if s is None or ref is None:
            return None
        if key == "x":
            return s[:, 8], ref[:, 0]
        if key == "y":
            return s[:, 10], ref[:, 1]
        return -s[:, 6], -ref[:, 2]
    if key in ("phi", "theta", "psi"):
        att = res.vector("controller.att_des", 3)
        if s is None or att is None:
            return None
        i = ("phi", "theta", "psi").index(key)
        return np.degrees(s[:, 2 * i]), np.degrees(att[:, i])
    if key == "mass":
        if "controller.lambda_hat" not in res or "plant.mass" not in res:
            return None
        lam = res["controller.lambda_hat"]
        return 1.0 / np.maximum(lam, 1e-12), res["plant.mass"]
    raise KeyError(f"figures: unknown panel '{key}'")


def draw_figure(title: str, panels: Sequence[str], runs: Sequence[str],
                labels: Mapping[str, str], first: Mapping[str, Any],
                seed_traces: Mapping[str, Sequence[Mapping[str, np.ndarray]]],
                path: Path, marks: Sequence[float] = (), seed_note: str = "") -> Path:
    """Draw one figure and save it as ``path`` (PNG).

    Parameters
    ----------
    title : str
    panels : sequence of str
        Panel keys (rows).
    runs : sequence of str
        The compared runs (one colour each).
    labels : mapping
        Run -> legend label.
    first : mapping
        Run -> Results of the seed drawn as lines (seed 1).
    seed_traces : mapping
        Run -> per-seed traces (``traces.npz`` contents) for the error bands.
    marks : sequence of float
        Times (s) of vertical marks (the mass changes).
    """
    import matplotlib  # deferred: matplotlib (0.4 s, pyplot 0.9 s with numpy); only figures need it
    matplotlib.use("Agg")
    # deferred: matplotlib (0.4 s, pyplot 0.9 s with numpy); only figures need it
    import matplotlib.pyplot as plt

    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    n = len(panels)
    fig, axes = plt.subplots(n, 2, figsize=(13, 2.7 * n + 1.0), squeeze=False, sharex=True)
    for row, key in enumerate(panels):
        ylabel, elabel, scale = PANEL_INFO[key]
        ax, ex = axes[row]
        ref_drawn = False
        for j, run in enumerate(runs):
            res = first.get(run)
            color = colors[j % len(colors)]
            if res is not None:
                sig = panel_signals(res, key)
                if sig is None:
                    continue
                value, ref = sig
                t = res.time
                if not ref_drawn:
                    ref_label = ("reference" if key in ("x", "y", "altitude") else
                                 "true mass" if key == "mass" else
                                 f"desired ({labels.get(run, run)})")
                    ax.plot(t, ref, "k--", lw=1.0, label=ref_label, zorder=3)
                    ref_drawn = True
                ax.plot(t, value, color=color, lw=1.2, label=labels.get(run, run))
                err = value - ref
                if key == "psi":
                    err = (err + 180.0) % 360.0 - 180.0
                ex.plot(t, err * scale, color=color, lw=0.9, label=labels.get(run, run))
            band = [tr for tr in seed_traces.get(run, ()) if f"{key}.error" in tr]
            if len(band) > 1:
                m = min(len(tr["time"]) for tr in band)
                errs = np.stack([tr[f"{key}.error"][:m] for tr in band]).astype(float)
                if key == "psi":
                    errs = (errs + 180.0) % 360.0 - 180.0
                ex.fill_between(band[0]["time"][:m], errs.min(axis=0) * scale,
                                errs.max(axis=0) * scale, color=color, alpha=0.2, lw=0)
        for a in (ax, ex):
            for k, tm in enumerate(marks):
                a.axvline(tm, color="0.4", ls=":", lw=1.0,
                          label="mass change" if (k == 0 and a is ax) else None)
            a.grid(True, alpha=0.3)
        ax.set_ylabel(ylabel)
        ex.set_ylabel(elabel)
        ex.axhline(0.0, color="k", lw=0.6)
        if row == 0:
            ax.legend(fontsize=8, loc="best")
            ex.legend(fontsize=8, loc="upper right")
    for a in axes[-1]:
        a.set_xlabel("time (s)")
    axes[0][0].set_title("signal and reference (seed 1)", fontsize=10)
    axes[0][1].set_title("tracking error: seed 1, band = min..max over "
                         f"{seed_note or 'the seeds'}", fontsize=10)
    fig.suptitle(title, fontsize=12)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
