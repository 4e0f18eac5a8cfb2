"""What a study is: scenarios, the values to vary, seeds, overrides, metrics.

From a study file (TOML) or from the ``sweep`` command line.

A study file (``orchestration/scenarios/studies/*.toml``, paths relative to the file)::

    title = "DO gain against the tracking error"
    scenario = "../default.toml"          # or a [scenarios] table: name = file
    seeds = "1-5"                         # "1-5", "1,3,7", [1, 2], or 5 (= 1-5); default: none
    seed_parameter = "wind.seed"
    stop = 60.0                           # s, optional (default: the scenarios' own)
    backend = "inprocess"                 # optional: "fmu" (default) or "inprocess"
    set = ["estimator.do_enabled=true"]   # fixed for every run
    use = ["controller=BiplaneBSC"]       # another model for an instance, every run (optional)
    steps = ["controller=0.002"]          # an instance's communication step, s (optional)
    metrics = ["rmse.3d", "leg_summary.x.lag_mean_s"]   # the table's and summary's (optional)
    claims = true                         # also evaluate the paper's claims per point

    [[vary]]                              # one group: its parameters move together (zipped)
    "estimator.L_position" = [5.0, 10.0]  # a list, {start, stop, num[, log]}, {start, stop, step}

    [[vary]]                              # groups are combined as a grid
    "wind.intensity" = ["light", "moderate"]

    [[vary]]                              # an instance alone: its model varies
    controller = ["BiplaneBSC", "BiplaneHC"]

    [[override]]                          # per-run overrides: where all of `where` matches
    where = { scenario = "ahc_do", "estimator.L_position" = 10.0 }
    set = ["estimator.max_step=0.0005"]

A varied parameter applies to every scenario whose instance has it (a controller gain of one law
does not exist on another controller); a parameter no scenario has is an error. Every value is
checked against the parameter's range, by the scenario loader, before anything runs
(:func:`orchestration.study.plan.check`).
"""
from __future__ import annotations

import math
import re
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

if sys.version_info >= (3, 11):
    import tomllib
else:                        # Python 3.10 (pyproject installs tomli there)
    import tomli as tomllib

#: The study files shipped with the project.
STUDIES_DIR = Path(__file__).resolve().parent.parent / "scenarios" / "studies"
DEFAULT_SEED_PARAMETER = "wind.seed"
#: Metrics of the table and the summary when a study names none (keys of
#: :func:`orchestration.metrics.run.flatten`).
DEFAULT_METRICS = (
    "rmse.x", "rmse.y", "rmse.z", "rmse.3d",
    "max_abs_error.x", "max_abs_error.y", "max_abs_error.z",
    "leg_summary.x.overshoot_max_m", "leg_summary.y.overshoot_max_m",
    "leg_summary.z.overshoot_max_m",
    "leg_summary.x.settling_mean_s", "leg_summary.y.settling_mean_s",
    "leg_summary.x.lag_mean_s", "leg_summary.y.lag_mean_s",
    "attitude_rmse_deg.phi", "attitude_rmse_deg.theta", "attitude_rmse_deg.psi",
    "max_tilt_deg",
    "effort_rms.T", "effort_rms.L", "effort_rms.M", "effort_rms.N",
    "saturation_fraction",
    "observer.zeta1.x", "observer.zeta1.y", "observer.zeta1.z",
    "observer.dhat.x.ratio", "observer.dhat.y.ratio", "observer.dhat.z.ratio",
    "steady_state_max_abs.y", "steady_state_max_abs.z",
)
_TOP_KEYS = {"title", "description", "scenario", "scenarios", "seeds", "seed_parameter", "stop",
             "backend", "set", "metrics", "vary", "override", "claims", "use", "steps"}
_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*(\[\d+\])?)?\Z")


def is_model_axis(name: str) -> bool:
    """Whether a varied name is an instance rather than a parameter.

    An instance's values are models (``controller``); a parameter is ``controller.k1``.
    """
    return "." not in name


class StudyError(ValueError):
    """A study with problems (all of them listed in the message)."""


@dataclass(frozen=True)
class Group:
    """Parameters that move together: ``values[i]`` of every parameter form point ``i``."""

    parameters: tuple[str, ...]
    values: tuple[tuple[Any, ...], ...]      # per parameter

    def __len__(self) -> int:
        return len(self.values[0]) if self.values else 0


@dataclass(frozen=True)
class Override:
    """Extra ``set`` strings for the runs where every ``where`` entry matches."""

    where: tuple[tuple[str, Any], ...]
    set: tuple[str, ...]


@dataclass
class StudySpec:
    """A study: run every point of the grid of :attr:`groups` for every scenario and seed."""

    title: str
    scenarios: dict[str, Path]
    groups: list[Group] = field(default_factory=list)
    seeds: tuple[int, ...] = ()
    seed_parameter: str = DEFAULT_SEED_PARAMETER
    stop: float | None = None
    backend: str = "fmu"
    set: tuple[str, ...] = ()
    overrides: tuple[Override, ...] = ()
    metrics: tuple[str, ...] = DEFAULT_METRICS
    claims: bool = False
    description: str = ""
    path: Path | None = None
    #: ``INSTANCE=MODEL`` of every run (``--use``; a model axis of :attr:`groups` adds its own).
    use: tuple[str, ...] = ()
    #: ``INSTANCE=S``, the communication steps of every run (``--step``).
    steps: tuple[str, ...] = ()

    @property
    def parameters(self) -> list[str]:
        """Every varied parameter, in group order."""
        return [p for g in self.groups for p in g.parameters]


# -- values -----------------------------------------------------------------------------------
def parse_scalar(text: str) -> Any:
    """A value of ``--vary``: a TOML number, boolean or quoted string, else the bare string."""
    t = text.strip()
    try:
        return tomllib.loads(f"v = {t}")["v"]
    except tomllib.TOMLDecodeError:
        return t


def spaced(start: float, stop: float, num: int, log: bool = False) -> list[float]:
    """``num`` values from ``start`` to ``stop`` inclusive, linear or log-spaced."""
    if num < 1:
        raise ValueError(f"needs num >= 1, got {num}")
    if num == 1:
        return [float(start)]
    if log:
        if start <= 0 or stop <= 0:
            raise ValueError(f"log-spaced values need start, stop > 0, got {start}, {stop}")
        a, b = math.log(start), math.log(stop)
        return [float(_round(math.exp(a + (b - a) * i / (num - 1)))) for i in range(num)]
    return [float(_round(start + (stop - start) * i / (num - 1))) for i in range(num)]


def _round(v: float) -> float:
    """Drop the binary noise of a computed grid value (12 significant digits)."""
    return float(f"{v:.12g}")


def stepped(start: float, stop: float, step: float) -> list[float]:
    """``start, start + step, ...`` up to ``stop`` inclusive (within 1e-9 of a step)."""
    if step == 0 or (stop - start) / step < 0:
        raise ValueError(f"step {step} does not go from {start} to {stop}")
    n = int(math.floor((stop - start) / step + 1e-9)) + 1
    return [_round(start + i * step) for i in range(n)]


def values_from_text(text: str) -> list[Any]:
    """``--vary`` values: ``V1,V2,...``, ``A:B:N`` (N linear), ``log:A:B:N`` (N log-spaced)."""
    t = text.strip()
    if t.startswith("log:") or re.fullmatch(r"[^,:]+:[^,:]+:[^,:]+", t):
        log = t.startswith("log:")
        parts = (t[4:] if log else t).split(":")
        if len(parts) != 3:
            raise ValueError(f"'{text}': expected A:B:N or log:A:B:N")
        a, b, n = float(parts[0]), float(parts[1]), int(parts[2])
        return list(spaced(a, b, n, log))
    return [parse_scalar(v) for v in _split(t)]


def _split(text: str) -> list[str]:
    """Split at commas outside quotes."""
    out, cur, quote = [], "", ""
    for ch in text:
        if quote:
            cur += ch
            quote = "" if ch == quote else quote
        elif ch in "\"'":
            cur += ch
            quote = ch
        elif ch == ",":
            out.append(cur)
            cur = ""
        else:
            cur += ch
    out.append(cur)
    return [v for v in (s.strip() for s in out) if v]


def values_from_toml(entry: Any) -> list[Any]:
    """A ``[[vary]]`` entry: a list, ``{start, stop, num[, log]}`` or ``{start, stop, step}``."""
    if isinstance(entry, list):
        return list(entry)
    if isinstance(entry, dict):
        unknown = set(entry) - {"start", "stop", "num", "log", "step"}
        if unknown:
            raise ValueError(f"unknown key(s) {', '.join(sorted(unknown))}; expected start, "
                             f"stop and num (with log = true for log spacing) or step")
        if "start" not in entry or "stop" not in entry:
            raise ValueError("a range needs start and stop")
        if "step" in entry:
            return stepped(float(entry["start"]), float(entry["stop"]), float(entry["step"]))
        if "num" not in entry:
            raise ValueError("a range needs num (or step)")
        return spaced(float(entry["start"]), float(entry["stop"]), int(entry["num"]),
                      bool(entry.get("log", False)))
    return [entry]


def parse_seeds(value: Any) -> tuple[int, ...]:
    """``"1-10"``, ``"1,3,7"``, ``"1-3,8"``, ``[1, 2]`` or ``5`` (= 1..5) -> sorted seeds."""
    if isinstance(value, bool):
        raise ValueError(f"seeds: expected a count, a list or a range, got {value!r}")
    if isinstance(value, int):
        if value < 1:
            raise ValueError(f"seeds: a count must be >= 1, got {value}")
        return tuple(range(1, value + 1))
    if isinstance(value, (list, tuple)):
        seeds = [int(v) for v in value]
    else:
        seeds = []
        for part in str(value).split(","):
            part = part.strip()
            if not part:
                continue
            m = re.fullmatch(r"(-?\d+)\s*-\s*(-?\d+)", part)
            if m:
                a, b = int(m.group(1)), int(m.group(2))
                if b < a:
                    raise ValueError(f"seeds: range '{part}' goes down")
                seeds += list(range(a, b + 1))
            else:
                seeds.append(int(part))
    if not seeds:
        raise ValueError(f"seeds: no seed in {value!r}")
    return tuple(sorted(set(seeds)))


def parse_vary(text: str) -> tuple[str, list[Any]]:
    """The (name, values) of ``INSTANCE.PARAMETER=V1,V2,...`` or ``INSTANCE=M1,M2,...``.

    The second is a model axis: the instance's model, each value a model name or a ``.fmu``
    path.
    """
    if "=" not in text:
        raise ValueError(f"--vary '{text}': expected INSTANCE.PARAMETER=V1,V2,... or "
                         f"INSTANCE=MODEL1,MODEL2,...")
    name, _, vals = text.partition("=")
    name = name.strip()
    if not _NAME.match(name):
        raise ValueError(f"--vary '{text}': '{name}' is neither INSTANCE.PARAMETER nor "
                         f"INSTANCE")
    if is_model_axis(name):
        models = [v.strip().strip("\"'") for v in _split(vals)]
        if not models:
            raise ValueError(f"--vary '{text}': no models")
        return name, models
    values = values_from_text(vals)
    if not values:
        raise ValueError(f"--vary '{text}': no values")
    return name, values


# -- building specs -----------------------------------------------------------------------------
def _group(entries: dict[str, list[Any]], where: str, problems: list[str]) -> Group | None:
    lengths = {len(v) for v in entries.values()}
    if len(lengths) > 1:
        problems.append(f"{where}: the parameters of one group move together and need as many "
                        f"values each; got " + ", ".join(f"{k}: {len(v)}"
                                                         for k, v in entries.items()))
        return None
    if 0 in lengths:
        problems.append(f"{where}: a parameter without values")
        return None
    return Group(tuple(entries), tuple(tuple(v) for v in entries.values()))


def from_args(scenario: str | Path, vary: list[str], *, zip_values: bool = False,
              seeds: str | None = None, seed_parameter: str = DEFAULT_SEED_PARAMETER,
              stop: float | None = None, backend: str = "fmu", set_: list[str] | None = None,
              metrics: list[str] | None = None, use: list[str] | None = None,
              steps: list[str] | None = None) -> StudySpec:
    """The study of a ``sweep SCENARIO --vary ...`` command line.

    ``--zip``: one group; ``use``, ``steps``: ``--use`` and ``--step`` of every run.
    """
    problems: list[str] = []
    parsed: list[tuple[str, list[Any]]] = []
    for v in vary:
        try:
            parsed.append(parse_vary(v))
        except ValueError as e:
            problems.append(str(e))
    names = [n for n, _ in parsed]
    for n in sorted({n for n in names if names.count(n) > 1}):
        problems.append(f"--vary: '{n}' is given twice")
    groups: list[Group] = []
    if zip_values and parsed:
        g = _group(dict(parsed), "--zip", problems)
        groups = [g] if g else []
    else:
        groups = [Group((n,), (tuple(vals),)) for n, vals in parsed]
    seed_tuple: tuple[int, ...] = ()
    if seeds is not None:
        try:
            seed_tuple = parse_seeds(seeds)
        except ValueError as e:
            problems.append(f"--{e}")
    path = Path(scenario)
    if not path.is_file():
        problems.append(f"scenario file {path} not found")
    if problems:
        raise StudyError("sweep: " + (problems[0] if len(problems) == 1 else
                         f"{len(problems)} problems:\n" + "\n".join(f"  - {p}"
                                                                     for p in problems)))
    return StudySpec(title=f"sweep of {path.name}", scenarios={path.stem: path.resolve()},
                     groups=groups, seeds=seed_tuple, seed_parameter=seed_parameter, stop=stop,
                     backend=backend, set=tuple(set_ or ()),
                     metrics=tuple(metrics) if metrics else DEFAULT_METRICS,
                     use=tuple(use or ()), steps=tuple(steps or ()))


def _study_scenarios(raw: dict[str, Any], path: Path, problems: list[str]) -> dict[str, Path]:
    """The study's scenario files by name (``scenario`` or ``[scenarios]``)."""
    scen: dict[str, Path] = {}
    if ("scenario" in raw) == ("scenarios" in raw):
        problems.append("needs exactly one of 'scenario' (a file) or [scenarios] (name = file)")
    elif "scenario" in raw:
        p = (path.parent / str(raw["scenario"])).resolve()
        scen[p.stem] = p
    elif not isinstance(raw["scenarios"], dict) or not raw["scenarios"]:
        problems.append("[scenarios] must map names to scenario files")
    else:
        for name, f in raw["scenarios"].items():
            scen[name] = (path.parent / str(f)).resolve()
    for name, p in scen.items():
        if not p.is_file():
            problems.append(f"scenario '{name}': file {p} not found")
    return scen


def _study_groups(vary: Any, problems: list[str]) -> tuple[list[Group], set[str]]:
    """The ``[[vary]]`` tables as groups, and every parameter varied."""
    groups: list[Group] = []
    seen: set[str] = set()
    for i, table in enumerate([vary] if isinstance(vary, dict) else vary, start=1):
        where = f"[[vary]] #{i}"
        if not isinstance(table, dict) or not table:
            problems.append(f"{where}: expected a table of INSTANCE.PARAMETER = values")
            continue
        entries: dict[str, list[Any]] = {}
        for name, entry in table.items():
            if not _NAME.match(name):
                problems.append(f"{where}: '{name}' is neither INSTANCE.PARAMETER nor INSTANCE "
                                f"(a model axis)")
                continue
            if name in seen:
                problems.append(f"{where}: '{name}' is varied twice")
            seen.add(name)
            try:
                entries[name] = values_from_toml(entry)
            except (TypeError, ValueError) as e:
                problems.append(f"{where}: '{name}': {e}")
        g = _group(entries, where, problems) if entries else None
        if g:
            groups.append(g)
    return groups, seen


def _study_overrides(raw: dict[str, Any], scen: dict[str, Path], varied: set[str],
                     problems: list[str]) -> list[Override]:
    """The ``[[override]]`` tables, their ``where`` keys checked."""
    overrides = []
    seed_parameter = raw.get("seed_parameter", DEFAULT_SEED_PARAMETER)
    for i, ov in enumerate(raw.get("override", []), start=1):
        where = f"[[override]] #{i}"
        if not isinstance(ov, dict) or set(ov) - {"where", "set"} or "set" not in ov:
            problems.append(f"{where}: expected 'where' (a table) and 'set' (a list)")
            continue
        w = ov.get("where", {})
        for k in w:
            if k != "scenario" and k not in varied and k != seed_parameter:
                problems.append(f"{where}: where '{k}' is neither 'scenario', the seed parameter "
                                f"nor a varied parameter")
        if "scenario" in w and w["scenario"] not in scen:
            problems.append(f"{where}: unknown scenario '{w['scenario']}'; scenarios: "
                            f"{', '.join(scen)}")
        overrides.append(Override(tuple(sorted(w.items())), tuple(str(s) for s in ov["set"])))
    return overrides


def _study_settings(raw: dict[str, Any], problems: list[str]) -> tuple[tuple[int, ...], str,
                                                                       Any, Any]:
    """``seeds``, ``backend``, ``stop`` and ``metrics``, checked."""
    seeds: tuple[int, ...] = ()
    if "seeds" in raw:
        try:
            seeds = parse_seeds(raw["seeds"])
        except (TypeError, ValueError) as e:
            problems.append(str(e))
    backend = raw.get("backend", "fmu")
    if backend not in ("fmu", "inprocess"):
        problems.append(f"backend = {backend!r}; expected 'fmu' or 'inprocess'")
    stop = raw.get("stop")
    if stop is not None and (isinstance(stop, bool) or not isinstance(stop, (int, float))
                             or not stop > 0):
        problems.append(f"stop = {stop!r}; expected a time > 0 (s)")
    metrics = raw.get("metrics")
    if metrics is not None and (not isinstance(metrics, list) or not metrics):
        problems.append("metrics: expected a non-empty list of metric keys")
        metrics = None
    return seeds, backend, stop, metrics


def _strings(raw: dict[str, Any], key: str, problems: list[str]) -> tuple[str, ...]:
    """``raw[key]``, a list of ``INSTANCE=VALUE`` strings (empty when missing)."""
    value = raw.get(key, [])
    if not isinstance(value, list) or not all(isinstance(v, str) and "=" in v for v in value):
        problems.append(f"{key} = {value!r}: expected a list of \"INSTANCE=VALUE\" strings")
        return ()
    return tuple(value)


def load_study(path: str | Path) -> StudySpec:
    """Read and check a study file; every problem is reported at once (:class:`StudyError`)."""
    path = Path(path)
    try:
        raw = tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, tomllib.TOMLDecodeError) as e:
        raise StudyError(f"{path}: cannot read the study file: {e}") from None
    problems: list[str] = []
    unknown = set(raw) - _TOP_KEYS
    if unknown:
        problems.append(f"unknown key(s) {', '.join(sorted(unknown))}; expected "
                        f"{', '.join(sorted(_TOP_KEYS))}")
    scen = _study_scenarios(raw, path, problems)
    groups, varied = _study_groups(raw.get("vary", []), problems)
    seeds, backend, stop, metrics = _study_settings(raw, problems)
    overrides = _study_overrides(raw, scen, varied, problems)
    use, steps = _strings(raw, "use", problems), _strings(raw, "steps", problems)
    if problems:
        raise StudyError(f"{path}: {len(problems)} problem(s) in the study file:\n"
                         + "\n".join(f"  - {p}" for p in problems))
    return StudySpec(title=str(raw.get("title", path.stem)), scenarios=scen, groups=groups,
                     seeds=seeds, seed_parameter=str(raw.get("seed_parameter",
                                                             DEFAULT_SEED_PARAMETER)),
                     stop=float(stop) if stop is not None else None, backend=backend,
                     set=tuple(str(s) for s in raw.get("set", [])), overrides=tuple(overrides),
                     metrics=tuple(metrics) if metrics else DEFAULT_METRICS,
                     claims=bool(raw.get("claims", False)),
                     description=str(raw.get("description", "")), path=path.resolve(),
                     use=use, steps=steps)


def is_study_file(path: str | Path) -> bool:
    """True for a TOML file that is a study, not a scenario.

    A study has ``[[vary]]``, ``scenario`` or ``scenarios`` and no ``[simulation]`` table.
    """
    try:
        raw = tomllib.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, tomllib.TOMLDecodeError):
        return False
    return "simulation" not in raw and ("scenario" in raw or "scenarios" in raw)
