"""The paper's claims (Sections 5 and 6), each with an operational test on the metrics, a verdict.

A claim is one or more *checks*, each evaluated per wind seed (seeds paired: seed k of one run
against seed k of the other):

- :class:`Less` ``(key, a, b)``: run ``a`` has a smaller value of metric ``key`` than run ``b``
  by a margin: ``a < b - max(abs_tol, rel_tol |b|)`` (a difference within 5 % or within the
  resolution ``abs_tol`` is no difference). "A has less overshoot than B" is ``Less(overshoot,
  A, B)``; "A has more" is ``Less(overshoot, B, A)``.
- :class:`AtLeast` / :class:`Below` ``(key, run, threshold)``: ``|value| >= threshold`` /
  ``|value| < threshold``.

A check *holds* when it holds for at least :data:`HOLD_SHARE` of the seeds, *fails* when it
holds for fewer than :data:`FAIL_SHARE`, and is *mixed* in between. A claim **holds** when all its
checks hold, **does not hold** when none holds and none is mixed, and holds **partly**
otherwise (e.g. on one axis of two, or for a minority of the seeds). The seed share, the means
and spreads of both sides are reported with every check.

Metric keys are the dotted keys of :func:`orchestration.metrics.run.flatten` (plus
``unsettled``, :func:`orchestration.metrics.aggregate.add_derived`).
"""
from __future__ import annotations

import json
import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

#: Share of seeds for which a check must hold to hold.
HOLD_SHARE = 0.8
#: Below this share of seeds a check fails (between the two it is mixed).
FAIL_SHARE = 0.5
#: Relative margin of a comparison.
REL_TOL = 0.05
#: Resolution of a comparison by the unit of its metric (absolute margin).
ABS_TOL = {"m": 1e-4, "deg": 1e-3, "s": 1e-3, "1": 1e-3, "kg": 1e-2}


@dataclass(frozen=True)
class Less:
    """Run ``a`` has a smaller ``key`` than run ``b`` (by the margins)."""

    key: str
    a: str
    b: str
    unit: str = "m"
    what: str = ""

    def per_seed(self, flat: Mapping[str, Sequence[Mapping[str, float]]]) -> list[bool | None]:
        """Per seed: True if ``a`` is below ``b`` by the margins, None if either is not finite."""
        va, vb = _values(flat, self.a, self.key), _values(flat, self.b, self.key)
        tol = ABS_TOL.get(self.unit, 0.0)
        out: list[bool | None] = []
        for x, y in zip(va, vb):
            if not (math.isfinite(x) and math.isfinite(y)):
                out.append(None)
            else:
                out.append(bool(x < y - max(tol, REL_TOL * abs(y))))
        return out

    def describe(self) -> str:
        """The claim in words, for the report."""
        return f"{self.what or self.key}: {self.a} < {self.b}"

    def sides(self) -> list[tuple[str, str]]:
        """The (run, key) pairs the claim reads."""
        return [(self.a, self.key), (self.b, self.key)]


@dataclass(frozen=True)
class AtLeast:
    """``|key|`` of ``run`` is at least ``threshold``."""

    key: str
    run: str
    threshold: float
    unit: str = "m"
    what: str = ""

    def per_seed(self, flat):
        """Per seed: True if ``|key|`` is at least the threshold, None if it is not finite."""
        return [None if not math.isfinite(v) else bool(abs(v) >= self.threshold)
                for v in _values(flat, self.run, self.key)]

    def describe(self) -> str:
        """The claim in words, for the report."""
        return f"{self.what or self.key}: |{self.run}| >= {self.threshold:g}{_unit(self.unit)}"

    def sides(self):
        """The (run, key) pair the claim reads."""
        return [(self.run, self.key)]


@dataclass(frozen=True)
class Below(AtLeast):
    """``|key|`` of ``run`` is below ``threshold``."""

    def per_seed(self, flat):
        """Per seed: True if ``|key|`` is below the threshold, None if it is not finite."""
        return [None if not math.isfinite(v) else bool(abs(v) < self.threshold)
                for v in _values(flat, self.run, self.key)]

    def describe(self) -> str:
        """The claim in words, for the report."""
        return f"{self.what or self.key}: |{self.run}| < {self.threshold:g}{_unit(self.unit)}"


@dataclass(frozen=True)
class Claim:
    """A claim of the paper: its words, where it is, the operational test (checks)."""

    id: str
    source: str
    text: str
    test: str
    checks: tuple = field(default_factory=tuple)


def _unit(unit: str) -> str:
    return "" if unit in ("", "1") else f" {unit}"


def _values(flat: Mapping[str, Sequence[Mapping[str, float]]], run: str, key: str) -> list[float]:
    if run not in flat:
        raise KeyError(f"claims: run '{run}' has no metrics; runs: {', '.join(flat)}")
    return [float(s.get(key, float("nan"))) for s in flat[run]]


def _os(axis: str) -> str:
    return f"leg_summary.{axis}.overshoot_max_m"


def _lag(axis: str) -> str:
    return f"leg_summary.{axis}.lag_mean_s"


def _att(axis: str) -> str:
    return f"attitude_rmse_deg.{axis}"


#: The paper's claims and their tests (fixed before the full study was run; the relative checks
#: of C15 and C16 were added after a first look at one seed, which showed the absolute ones alone
#: could not tell "ABSC worse than AHC" from "both fine").
CLAIMS: tuple[Claim, ...] = (
    Claim("C1", "Sec. 5, Fig. 4",
          "ESO-based BSC with DO is faster with less overshoot than without DO",
          "x and y legs: largest overshoot and mean lag smaller with DO",
          (Less(_os("x"), "bsc_do", "bsc", what="x overshoot"),
           Less(_os("y"), "bsc_do", "bsc", what="y overshoot"),
           Less(_lag("x"), "bsc_do", "bsc", "s", "x lag"),
           Less(_lag("y"), "bsc_do", "bsc", "s", "y lag"))),
    Claim("C2", "Sec. 5, Fig. 4",
          "BSC without DO has more fluctuations and higher overshoot in y than with DO",
          "y RMSE and y overshoot larger without DO",
          (Less("rmse.y", "bsc_do", "bsc", what="y RMSE"),
           Less(_os("y"), "bsc_do", "bsc", what="y overshoot"))),
    Claim("C3", "Sec. 5, Fig. 4",
          "BSC without DO has a significantly larger altitude error than with DO",
          "z RMSE smaller with DO",
          (Less("rmse.z", "bsc_do", "bsc", what="z RMSE"),)),
    Claim("C4", "Sec. 5, Fig. 5",
          "ESO-based ITSMC with DO handles wind gusts more efficiently than without DO",
          "3D RMSE smaller with DO",
          (Less("rmse.3d", "itsmc_do", "itsmc", what="3D RMSE"),)),
    Claim("C5", "Sec. 5, Fig. 5",
          "ITSMC with DO: less overshoot and less settling time in x, similar in y and z",
          "x overshoot and x mean settling time smaller with DO; y and z RMSE smaller with DO",
          (Less(_os("x"), "itsmc_do", "itsmc", what="x overshoot"),
           Less("leg_summary.x.settling_mean_s", "itsmc_do", "itsmc", "s", "x settling"),
           Less("rmse.y", "itsmc_do", "itsmc", what="y RMSE"),
           Less("rmse.z", "itsmc_do", "itsmc", what="z RMSE"))),
    Claim("C6", "Sec. 5, Fig. 6; Sec. 6",
          "HC+DO has less overshoot than BSC+DO while tracking x and y",
          "x and y overshoot: HC+DO < BSC+DO",
          (Less(_os("x"), "hc_do", "bsc_do", what="x overshoot"),
           Less(_os("y"), "hc_do", "bsc_do", what="y overshoot"))),
    Claim("C7", "Sec. 5, Fig. 6; Sec. 6",
          "HC+DO responds faster than ITSMC+DO while tracking x and y",
          "x and y mean lag: HC+DO < ITSMC+DO",
          (Less(_lag("x"), "hc_do", "itsmc_do", "s", "x lag"),
           Less(_lag("y"), "hc_do", "itsmc_do", "s", "y lag"))),
    Claim("C8", "Sec. 5, Fig. 6",
          "HC+DO has less altitude overshoot than BSC+DO",
          "z overshoot: HC+DO < BSC+DO",
          (Less(_os("z"), "hc_do", "bsc_do", what="z overshoot"),)),
    Claim("C9", "Sec. 6",
          "In altitude tracking ITSMC+DO has less overshoot than the other two controllers",
          "z overshoot: ITSMC+DO < BSC+DO and ITSMC+DO < HC+DO",
          (Less(_os("z"), "itsmc_do", "bsc_do", what="z overshoot"),
           Less(_os("z"), "itsmc_do", "hc_do", what="z overshoot"))),
    Claim("C10", "Sec. 5, Fig. 7; Sec. 6",
          "Roll, pitch and yaw tracking by HC+DO is far better than by BSC+DO and ITSMC+DO",
          "attitude RMSE (vs each controller's desired angle) of phi, theta, psi: HC+DO smaller "
          "than both",
          tuple(Less(_att(a), "hc_do", other, "deg", f"{a} RMSE")
                for a in ("phi", "theta", "psi") for other in ("bsc_do", "itsmc_do"))),
    Claim("C11", "Sec. 6",
          "x tracking by BSC+DO has a faster response, but its overshoot is significant in "
          "comparison",
          "x lag: BSC+DO smallest of the three; x overshoot: BSC+DO larger than HC+DO and "
          "ITSMC+DO",
          (Less(_lag("x"), "bsc_do", "hc_do", "s", "x lag"),
           Less(_lag("x"), "bsc_do", "itsmc_do", "s", "x lag"),
           Less(_os("x"), "hc_do", "bsc_do", what="x overshoot"),
           Less(_os("x"), "itsmc_do", "bsc_do", what="x overshoot"))),
    Claim("C12", "Sec. 6",
          "ITSMC+DO has a sluggish response (x)",
          "x lag: ITSMC+DO larger than BSC+DO and HC+DO",
          (Less(_lag("x"), "bsc_do", "itsmc_do", "s", "x lag"),
           Less(_lag("x"), "hc_do", "itsmc_do", "s", "x lag"))),
    Claim("C13", "Sec. 6",
          "HC+DO is the faster and most effective controller among the three",
          "3D RMSE: HC+DO smaller than BSC+DO and ITSMC+DO",
          (Less("rmse.3d", "hc_do", "bsc_do", what="3D RMSE"),
           Less("rmse.3d", "hc_do", "itsmc_do", what="3D RMSE"))),
    Claim("C14", "Sec. 5, Fig. 8; Sec. 6",
          "ABSC+DO generates a comparatively large overshoot during x tracking (vs AHC+DO)",
          "x overshoot: AHC+DO < ABSC+DO",
          (Less(_os("x"), "ahc_do", "absc_do", what="x overshoot"),)),
    Claim("C15", "Sec. 5, Fig. 8; Sec. 6",
          "ABSC+DO leaves a 0.044 m steady-state error in y after the mass change; AHC+DO has "
          "none",
          "largest |steady-state error| in y after the changes: ABSC+DO >= 0.022 m (half the "
          "paper's value); AHC+DO < 0.0044 m (a tenth of it); AHC+DO's smaller than ABSC+DO's",
          (AtLeast("steady_state_max_abs.y", "absc_do", 0.022, what="y steady-state error"),
           Below("steady_state_max_abs.y", "ahc_do", 0.0044, what="y steady-state error"),
           Less("steady_state_max_abs.y", "ahc_do", "absc_do", what="y steady-state error"))),
    Claim("C16", "Sec. 5, Fig. 9; Sec. 6",
          "ABSC+DO leaves a 0.01 m steady-state error in altitude after the mass change; AHC+DO "
          "tracks the altitude",
          "largest |steady-state error| in z after the changes: ABSC+DO >= 0.005 m (half the "
          "paper's value); AHC+DO < 0.001 m (a tenth of it); AHC+DO's smaller than ABSC+DO's",
          (AtLeast("steady_state_max_abs.z", "absc_do", 0.005, what="z steady-state error"),
           Below("steady_state_max_abs.z", "ahc_do", 0.001, what="z steady-state error"),
           Less("steady_state_max_abs.z", "ahc_do", "absc_do", what="z steady-state error"))),
    Claim("C17", "Sec. 5, Fig. 10",
          "AHC+DO responds better than ABSC+DO while tracking roll and pitch",
          "phi and theta RMSE: AHC+DO < ABSC+DO",
          (Less(_att("phi"), "ahc_do", "absc_do", "deg", "phi RMSE"),
           Less(_att("theta"), "ahc_do", "absc_do", "deg", "theta RMSE"))),
    Claim("C18", "Sec. 5, Fig. 10",
          "Yaw tracking by AHC+DO has a smaller error than by ABSC+DO",
          "psi RMSE: AHC+DO < ABSC+DO",
          (Less(_att("psi"), "ahc_do", "absc_do", "deg", "psi RMSE"),)),
    Claim("C19", "Sec. 6",
          "The dual observer-based AHC tracks the altitude despite the wind gust and the mass "
          "change",
          "AHC+DO: largest |z error| over the run < 0.1 m (1 % of the hover altitude)",
          (Below("max_abs_error.z", "ahc_do", 0.1, what="largest |z error|"),)),
    Claim("C20", "Sec. 6",
          "The ESO estimates position and velocity from position and attitude only, and the DO "
          "estimates the disturbance",
          "HC+DO: zeta1 error RMS < 1 mm and zeta2 error RMS < 10 mm/s in x, y, z; DO error RMS "
          "below half the disturbance RMS in x, y, z",
          tuple([Below(f"observer.zeta1.{a}", "hc_do", 1e-3, what=f"zeta1 {a} error")
                 for a in ("x", "y", "z")]
                + [Below(f"observer.zeta2.{a}", "hc_do", 1e-2, "m/s", f"zeta2 {a} error")
                   for a in ("x", "y", "z")]
                + [Below(f"observer.dhat.{a}.ratio", "hc_do", 0.5, "1", f"dhat {a} error ratio")
                   for a in ("x", "y", "z")])),
)


def runs_needed(claims: Sequence[Claim] = CLAIMS) -> set[str]:
    """Every run a claim compares."""
    return {r for c in claims for ch in c.checks for r, _ in ch.sides()}


def _mean_spread(values: Sequence[float]) -> dict[str, float]:
    v = np.asarray([x for x in values if math.isfinite(x)], float)
    if not v.size:
        return {"mean": float("nan"), "std": float("nan"), "n": 0}
    return {"mean": float(v.mean()), "std": float(v.std(ddof=1)) if v.size > 1 else 0.0,
            "n": int(v.size)}


def check_verdict(share: float) -> str:
    """'holds', 'mixed' or 'fails' for the share of seeds where a check holds."""
    if not math.isfinite(share):
        return "no data"
    if share >= HOLD_SHARE:
        return "holds"
    return "fails" if share < FAIL_SHARE else "mixed"


def claim_verdict(check_verdicts: Sequence[str]) -> str:
    """'holds', 'does not hold' or 'partly' from the verdicts of a claim's checks."""
    vs = [v for v in check_verdicts if v != "no data"]
    if not vs:
        return "no data"
    if all(v == "holds" for v in vs):
        return "holds"
    if all(v == "fails" for v in vs):
        return "does not hold"
    return "partly"


def evaluate(flat: Mapping[str, Sequence[Mapping[str, float]]],
             claims: Sequence[Claim] = CLAIMS) -> list[dict[str, Any]]:
    """Evaluate ``claims`` on per-seed flattened metrics (run -> list over seeds).

    Claims naming a run that is missing are reported with verdict "no data".
    """
    results = []
    for c in claims:
        checks = []
        for ch in c.checks:
            entry: dict[str, Any] = {"check": ch.describe(), "key": ch.key}
            try:
                ok = ch.per_seed(flat)
            except KeyError as e:
                entry.update(share=float("nan"), verdict="no data", error=str(e.args[0]))
                checks.append(entry)
                continue
            valid = [o for o in ok if o is not None]
            share = sum(valid) / len(valid) if valid else float("nan")
            entry["sides"] = {run: _mean_spread(_values(flat, run, key))
                              for run, key in ch.sides()}
            if hasattr(ch, "threshold"):
                entry["threshold"] = ch.threshold
            entry.update(unit=ch.unit, per_seed=ok, share=share, verdict=check_verdict(share))
            checks.append(entry)
        results.append({"id": c.id, "source": c.source, "claim": c.text, "test": c.test,
                        "checks": checks,
                        "verdict": claim_verdict([ch["verdict"] for ch in checks])})
    return results


#: Display scale and unit of a check's numbers by the unit of its metric.
_DISPLAY = {"m": (1e3, "mm"), "s": (1e3, "ms"), "deg": (1e3, "mdeg"), "m/s": (1e3, "mm/s"),
            "1": (1.0, ""), "kg": (1.0, "kg")}


def _display(unit: str, magnitude: float) -> tuple[float, str]:
    """Display scale and unit: mm, ms, mdeg for small values; m, s, deg from 0.5 up."""
    scale, shown = _DISPLAY.get(unit, (1.0, unit))
    if scale == 1e3 and math.isfinite(magnitude) and magnitude >= 0.5:
        return 1.0, unit
    return scale, shown


def _side_text(entry: Mapping[str, Any]) -> str:
    """``run mean ± std unit`` per side (3 significant digits, spread 2), one unit for all."""
    sides = (entry.get("sides") or {}).values()
    big = max((abs(st["mean"]) for st in sides if st["n"]), default=float("nan"))
    scale, unit = _display(entry.get("unit", ""), big)
    parts = []
    for run, st in (entry.get("sides") or {}).items():
        if st["n"] == 0:
            parts.append(f"{run} n/a")
            continue
        parts.append(f"{run} {st['mean'] * scale:.3g} ± {st['std'] * scale:.2g}"
                     + (f" {unit}" if unit else ""))
    return "; ".join(parts)


def claims_markdown(results: Sequence[Mapping[str, Any]], labels: Mapping[str, str] | None = None
                    ) -> str:
    """The claims table: claim, test, measured numbers (mean ± std over seeds), verdict."""
    lines = ["| # | claim (source) | operational test | measured (mean ± std over seeds; share "
             "of seeds where the check holds) | verdict |", "|---|---|---|---|---|"]
    for r in results:
        measured = []
        for ch in r["checks"]:
            share = ch.get("share", float("nan"))
            share_text = f"{100 * share:.0f} %" if math.isfinite(share) else "n/a"
            measured.append(f"{ch['check']}: {_side_text(ch)} ({share_text}, {ch['verdict']})")
        text = "<br>".join(measured)
        for run, label in (labels or {}).items():
            text = re.sub(rf"\b{re.escape(run)}\b", label, text)
        cells = [r["id"], f"{r['claim']} ({r['source']})", r["test"], text, f"**{r['verdict']}**"]
        lines.append("| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |")
    return "\n".join(lines) + "\n"


def claims_json(results: Sequence[Mapping[str, Any]]) -> str:
    """The claims results as JSON (NaN written as null)."""
    def clean(o: Any) -> Any:
        if isinstance(o, float) and not math.isfinite(o):
            return None
        if isinstance(o, dict):
            return {k: clean(v) for k, v in o.items()}
        if isinstance(o, (list, tuple)):
            return [clean(v) for v in o]
        return o
    doc = {"rules": {"hold_share": HOLD_SHARE, "fail_share": FAIL_SHARE, "rel_tol": REL_TOL,
                     "abs_tol": ABS_TOL}, "claims": clean(list(results))}
    return json.dumps(doc, indent=2) + "\n"
