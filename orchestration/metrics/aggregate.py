"""Metrics over wind seeds: mean and spread per run, and the Markdown / JSON metrics tables.

Input: for each run name, the list of per-seed metrics (:func:`orchestration.metrics.run.
run_metrics` dicts, seeds in the same order for every run). Every number is flattened to a dotted
key (``rmse.3d``, ``leg_summary.x.overshoot_max_m``) and summarised as mean, standard deviation
(ddof = 1; 0 for one seed), min, max and the per-seed values.
"""
from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np


def stats(values: Sequence[float]) -> dict[str, Any]:
    """Mean, std (ddof 1), min, max, n over the finite values; the values themselves."""
    v = np.asarray([x for x in values if x is not None], float)
    f = v[np.isfinite(v)]
    nan = float("nan")
    return {"mean": float(np.mean(f)) if f.size else nan,
            "std": float(np.std(f, ddof=1)) if f.size > 1 else (0.0 if f.size else nan),
            "min": float(np.min(f)) if f.size else nan, "max": float(np.max(f)) if f.size else nan,
            "n": int(f.size), "n_nan": int(v.size - f.size), "values": [float(x) for x in v]}


def aggregate(flat: Mapping[str, Sequence[Mapping[str, float]]]) -> dict[str, dict[str, dict]]:
    """The statistics of each run and key over the seeds: run -> key -> :func:`stats`.

    Keys present in any seed.
    """
    out = {}
    for run, seeds in flat.items():
        keys = list(dict.fromkeys(k for s in seeds for k in s))
        out[run] = {k: stats([s.get(k, float("nan")) for s in seeds]) for k in keys}
    return out


def fmt(st: Mapping[str, Any] | None, scale: float = 1.0, digits: int = 3) -> str:
    """``mean ± std`` of a stats entry (scaled), ``-`` when absent."""
    if not st:
        return "-"
    if st["n"] == 0:
        return "nan" if st.get("n_nan") else "-"
    m, s = st["mean"] * scale, st["std"] * scale
    text = f"{m:.{digits}g}"
    if st["n"] > 1:
        text += f" ± {s:.2g}"
    if st.get("n_nan"):
        text += f" ({st['n_nan']} nan)"
    return text


#: The metrics tables: (title, note, [(column header, key, scale)]).
TABLES: list[tuple[str, str, list[tuple[str, str, float]]]] = [
    ("Position tracking", "RMSE of true position minus reference over the whole run, mm.",
     [("RMSE x", "rmse.x", 1e3), ("RMSE y", "rmse.y", 1e3), ("RMSE z", "rmse.z", 1e3),
      ("RMSE 3D", "rmse.3d", 1e3), ("max abs x", "max_abs_error.x", 1e3),
      ("max abs y", "max_abs_error.y", 1e3), ("max abs z", "max_abs_error.z", 1e3)]),
    ("Legs: overshoot", "Largest overshoot over the legs of each axis, mm (psi: deg x 1000).",
     [("x", "leg_summary.x.overshoot_max_m", 1e3), ("y", "leg_summary.y.overshoot_max_m", 1e3),
      ("z", "leg_summary.z.overshoot_max_m", 1e3),
      ("psi", "leg_summary.psi.overshoot_max_m", 1e3 * 180.0 / math.pi)]),
    ("Legs: settling time and lag",
     "Mean settling time after the reference arrives (band 10 mm / 0.5 deg; an unsettled leg "
     "counts with its whole window), s; number of unsettled legs; mean lag of the midpoint "
     "crossing behind the reference, ms.",
     [("settle x", "leg_summary.x.settling_mean_s", 1.0),
      ("settle y", "leg_summary.y.settling_mean_s", 1.0),
      ("settle z", "leg_summary.z.settling_mean_s", 1.0),
      ("unsettled x+y+z", "unsettled", 1.0),
      ("lag x", "leg_summary.x.lag_mean_s", 1e3), ("lag y", "leg_summary.y.lag_mean_s", 1e3),
      ("lag z", "leg_summary.z.lag_mean_s", 1e3)]),
    ("Attitude tracking", "RMSE of the true angle minus the controller's desired angle, deg "
     "x 1000 (millidegrees); largest tilt, deg.",
     [("phi", "attitude_rmse_deg.phi", 1e3), ("theta", "attitude_rmse_deg.theta", 1e3),
      ("psi", "attitude_rmse_deg.psi", 1e3), ("max tilt", "max_tilt_deg", 1.0)]),
    ("Control effort and saturation", "RMS of the commands (N, N m); share of samples with an "
     "applied command at a limit, %.",
     [("T", "effort_rms.T", 1.0), ("L", "effort_rms.L", 1.0), ("M", "effort_rms.M", 1.0),
      ("N", "effort_rms.N", 1.0), ("saturated", "saturation_fraction", 100.0)]),
    ("Observer errors", "RMS of zeta1 - true (mm), zeta2 - true rate (mm/s) for x, y, z; DO: RMS "
     "of dhat - d over RMS of d (1 = no better than dhat = 0).",
     [("zeta1 x", "observer.zeta1.x", 1e3), ("zeta1 y", "observer.zeta1.y", 1e3),
      ("zeta1 z", "observer.zeta1.z", 1e3), ("zeta2 x", "observer.zeta2.x", 1e3),
      ("zeta2 y", "observer.zeta2.y", 1e3), ("zeta2 z", "observer.zeta2.z", 1e3),
      ("dhat x", "observer.dhat.x.ratio", 1.0), ("dhat y", "observer.dhat.y.ratio", 1.0),
      ("dhat z", "observer.dhat.z.ratio", 1.0), ("dhat phi", "observer.dhat.phi.ratio", 1.0),
      ("dhat theta", "observer.dhat.theta.ratio", 1.0)]),
    ("Mass change: steady-state error and peak deviation",
     "Largest |mean error| over the steady windows after the mass changes, mm; largest |error| "
     "in the 10 s after a change, mm.",
     [("sse x", "steady_state_max_abs.x", 1e3), ("sse y", "steady_state_max_abs.y", 1e3),
      ("sse z", "steady_state_max_abs.z", 1e3), ("peak x", "peak_after_change.x", 1e3),
      ("peak y", "peak_after_change.y", 1e3), ("peak z", "peak_after_change.z", 1e3)]),
]


def add_derived(flat_seed: dict[str, float]) -> dict[str, float]:
    """Derived keys of one seed: ``unsettled`` = unsettled legs of x, y and z."""
    flat_seed = dict(flat_seed)
    flat_seed["unsettled"] = sum(flat_seed.get(f"leg_summary.{a}.unsettled_legs", 0.0)
                                 for a in ("x", "y", "z"))
    return flat_seed


def metrics_markdown(agg: Mapping[str, Mapping[str, dict]], labels: Mapping[str, str],
                     n_seeds: int, legs: Sequence[Mapping[str, Any]] = ()) -> str:
    """The metrics tables (mean ± std over the seeds) as Markdown.

    With the per-leg table when ``legs`` are given.
    """
    lines = [f"Mean ± standard deviation over {n_seeds} wind seed(s).", ""]
    for title, note, cols in TABLES:
        rows = [r for r in agg if any(k in agg[r] for _, k, _ in cols)]
        if not rows:
            continue
        lines += [f"### {title}", "", note, "",
                  "| run | " + " | ".join(c for c, _, _ in cols) + " |",
                  "|---|" + "---|" * len(cols)]
        for r in rows:
            cells = [fmt(agg[r].get(k), scale) for _, k, scale in cols]
            lines.append(f"| {labels.get(r, r)} | " + " | ".join(cells) + " |")
        lines.append("")
        if title == "Legs: settling time and lag":
            lines += legs_markdown(agg, labels, legs)
    lines += mass_markdown(agg, labels)
    return "\n".join(lines)


def legs_markdown(agg: Mapping[str, Mapping[str, dict]], labels: Mapping[str, str],
                  legs: Sequence[Mapping[str, Any]]) -> list[str]:
    """Per-leg table: largest overshoot (mm) / settling time (s) of every position leg.

    ``legs`` are the leg descriptors of one run's metrics (``run_metrics(...)["legs"]``), in the
    same order as every run's (all runs fly the same trajectory).
    """
    cols = [(i, g) for i, g in enumerate(legs) if g["axis"] in ("x", "y", "z")]
    if not cols:
        return []
    head = [f"{g['axis']} {g['initial']:g}->{g['target']:g} m ({g['t0']:g}-{g['t1']:g} s)"
            for _, g in cols]
    lines = ["### Legs: overshoot and settling time per leg", "",
             "Per position leg of the trajectory: overshoot (mm) / settling time (s, band 10 mm; "
             "'never': outside the band at the end of the leg's window in every seed), mean over "
             "the seeds.", "",
             "| run | " + " | ".join(head) + " |", "|---|" + "---|" * len(head)]
    for r in agg:
        cells = []
        for i, _ in cols:
            o = agg[r].get(f"legs.{i}.overshoot_m")
            st = agg[r].get(f"legs.{i}.settling_time_s")
            if not o or o["n"] == 0:
                cells.append("-")
                continue
            if st is None or st["n"] == 0:
                settle = "never"
            else:
                settle = f"{st['mean']:.3g}" + (f" ({st['n_nan']} never)" if st["n_nan"] else "")
            cells.append(f"{o['mean'] * 1e3:.3g} / {settle}")
        lines.append(f"| {labels.get(r, r)} | " + " | ".join(cells) + " |")
    lines.append("")
    return lines


def mass_markdown(agg: Mapping[str, Mapping[str, dict]], labels: Mapping[str, str]) -> list[str]:
    """The mass-estimate table: 1/lambda_hat over the last 5 s of each constant-mass phase."""
    rows = [r for r in agg if "mass_estimate.0.mass" in agg[r]]
    if not rows:
        return []
    n_ph = max(sum(1 for k in agg[r] if k.startswith("mass_estimate.") and k.endswith(".mass"))
               for r in rows)
    head = []
    for i in range(n_ph):
        head += [f"phase {i + 1}: estimate (kg)", "error (%)", "settling (s)"]
    lines = ["### Mass estimate 1/lambda_hat",
             "",
             "Mean of 1/lambda_hat over the last 5 s of each constant-mass phase (the true mass "
             "in the header), its error, and the time from the phase start until it stays within "
             "5 % of the true mass (nan: never within the phase).", "",
             "| run | " + " | ".join(head) + " |", "|---|" + "---|" * len(head)]
    for r in rows:
        cells = []
        for i in range(n_ph):
            m = agg[r].get(f"mass_estimate.{i}.mass")
            cells += [f"{fmt(agg[r].get(f'mass_estimate.{i}.estimate'))} (true "
                      f"{m['mean']:.3g})" if m else "-",
                      fmt(agg[r].get(f"mass_estimate.{i}.error_pct"), digits=2),
                      fmt(agg[r].get(f"mass_estimate.{i}.settling_time_s"))]
        lines.append(f"| {labels.get(r, r)} | " + " | ".join(cells) + " |")
    lines.append("")
    return lines
