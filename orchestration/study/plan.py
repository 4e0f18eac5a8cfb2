"""The runs of a study: the grid of its groups x scenarios x seeds, each with a key.

A run's key is a digest of everything that decides its result: the scenario's name and content hash
(SHA-256 of the file, or of an overlay merged with its bases), every ``set`` string applied to it
(fixed, varied, per-run overrides and the seed), and the stop time. Keys, not positions, identify
runs in ``runs.csv``: a rerun skips the keys already done whatever order the values are given in, a
grid extended by a value only adds runs, and two points that set the same parameters of a scenario
(a varied gain its controller does not have) are one run.
"""
from __future__ import annotations

import difflib
import hashlib
import itertools
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..cosim.scenario import Overrides, ScenarioError
from .spec import StudyError, StudySpec, is_model_axis


def scenario_hash(path: str | Path) -> str:
    """SHA-256 (first 16 hex digits) of a scenario file's bytes (line ends normalised).

    Of an overlay (``extends``), of the merged scenario written out, so that a change to a base
    changes the hash of every scenario over it.
    """
    # deferred: the TOML overlay reader (2 ms); --help reads none
    from orchestration.cosim.overlay import merged_text

    merged = merged_text(path)
    data = (Path(path).read_bytes().replace(b"\r\n", b"\n") if merged is None
            else merged.encode("utf-8"))
    return hashlib.sha256(data).hexdigest()[:16]


def format_value(v: Any) -> str:
    """A value in the TOML syntax of ``--set`` (strings quoted)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        if not math.isfinite(v):
            return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf")
        return repr(v)
    if isinstance(v, int):
        return str(v)
    return json.dumps(str(v))


def run_key(scenario: str, digest: str, sets: Sequence[str], stop: float | None,
            uses: Sequence[str] = (), steps: Sequence[str] = ()) -> str:
    """The key of a run (16 hex digits).

    ``uses`` and ``steps`` (``INSTANCE=...``) count only when given, so that a run without them
    keeps the key it had before they existed.
    """
    fields: dict[str, Any] = {"scenario": scenario, "hash": digest, "set": sorted(sets),
                              "stop": stop}
    if uses:
        fields["use"] = sorted(uses)
    if steps:
        fields["steps"] = sorted(steps)
    text = json.dumps(fields, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


@dataclass(frozen=True)
class Run:
    """One simulation of the study."""

    key: str
    scenario: str
    scenario_path: str
    scenario_hash: str
    #: The varied parameters applied to this scenario (name, value), in the study's order.
    point: tuple[tuple[str, Any], ...]
    seed: int | None
    #: Every ``set`` string of the run (fixed, varied, overrides, seed).
    sets: tuple[str, ...]
    stop: float | None
    #: ``INSTANCE=MODEL`` of the run (``--use`` and a model axis).
    uses: tuple[str, ...] = ()
    #: ``INSTANCE=S`` communication steps of the run (``--step``).
    steps: tuple[str, ...] = ()


@dataclass
class Plan:
    """The unique runs, and per grid point which run stands for each (scenario, seed)."""

    spec: StudySpec
    runs: list[Run]
    #: Full grid points (every varied parameter), in grid order.
    points: list[tuple[tuple[str, Any], ...]]
    #: (point index, scenario, seed) -> run key.
    cells: dict[tuple[int, str, int | None], str] = field(default_factory=dict)
    #: scenario -> varied parameters it does not have (not applied to it).
    skipped: dict[str, list[str]] = field(default_factory=dict)
    hashes: dict[str, str] = field(default_factory=dict)

    @property
    def by_key(self) -> dict[str, Run]:
        """The runs by their key."""
        return {r.key: r for r in self.runs}


def grid(spec: StudySpec) -> list[tuple[tuple[str, Any], ...]]:
    """The grid points: the product of the groups, each group's parameters zipped."""
    per_group = [[tuple(zip(g.parameters, vals)) for vals in zip(*g.values)]
                 for g in spec.groups]
    return [tuple(itertools.chain.from_iterable(p)) for p in itertools.product(*per_group)] or [()]


def _has(variables: Any, var: str) -> bool:
    return var in variables or f"{var}[1]" in variables


#: ``INSTANCE=MODEL`` strings of one run: the study's ``use`` and its point's model axes.
Uses = tuple[str, ...]


def uses_of(spec: StudySpec, point: Sequence[tuple[str, Any]]) -> Uses:
    """The ``INSTANCE=MODEL`` strings of a run at ``point`` (a model axis after ``--use``)."""
    return tuple(spec.use) + tuple(f"{p}={v}" for p, v in point if is_model_axis(p))


@dataclass
class Applicability:
    """Which varied parameters (and the seed parameter) each scenario has, and the problems found.

    Keyed by ``(scenario, uses)``, each choice of models; also which of them are Real (an
    integer value is the same run as its float).
    """

    has: dict[tuple[str, Uses], set[str]]
    reals: set[str]
    problems: list[str]


def applicable(spec: StudySpec) -> Applicability:
    """Which varied parameters each scenario has, with each choice of models of the grid.

    Each is loaded once, in-process, nothing built. Problems: scenarios that do not load,
    parameters no scenario has (with the nearest names), a seed parameter missing.
    """
    from orchestration.api import load_scenario  # deferred: loads fmpy (0.1 s), which --help skips

    names = [p for p in spec.parameters if not is_model_axis(p)]
    has: dict[tuple[str, Uses], set[str]] = {}
    reals: set[str] = set()
    known: set[str] = set()
    problems: list[str] = []
    choices = list(dict.fromkeys(uses_of(spec, point) for point in grid(spec)))
    for (name, path), uses in itertools.product(spec.scenarios.items(), choices):
        with_models = f" with --use {' '.join(uses)}" if uses else ""
        try:
            sc = load_scenario(path, Overrides(stop=spec.stop, set=list(spec.set),
                                               use=list(uses), steps=list(spec.steps)),
                               backend="inprocess", build=False)
        except ScenarioError as e:
            problems.append(f"scenario '{name}' ({path}){with_models}: {e}")
            continue
        mine = set()
        for p in names + ([spec.seed_parameter] if spec.seeds else []):
            inst, _, var = p.partition(".")
            if inst in sc.instances and _has(sc.instances[inst].interface.variables, var):
                mine.add(p)
                v = sc.instances[inst].interface.variables.get(var)
                if v is not None and v.type == "Real":
                    reals.add(p)
        known |= {f"{i}.{v}" for i, inst_ in sc.instances.items()
                  for v, var_ in inst_.interface.variables.items()
                  if var_.causality in ("parameter", "input")}
        has[(name, uses)] = mine
        if spec.seeds and spec.seed_parameter not in mine:
            problems.append(f"scenario '{name}'{with_models}: has no seed parameter "
                            f"'{spec.seed_parameter}' (--seed-parameter INSTANCE.PARAMETER)")
    if has:
        for p in names:
            if not any(p in m for m in has.values()):
                inst, _, var = p.partition(".")
                near = difflib.get_close_matches(p, sorted(known), n=3)
                problems.append(f"'{p}': no scenario of the study has a variable '{var}' in an "
                                f"instance '{inst}'"
                                + (f"; did you mean {', '.join(near)}?" if near else ""))
    return Applicability(has, reals, problems)


def _matches(where: tuple[tuple[str, Any], ...], scenario: str, values: dict[str, Any]) -> bool:
    for k, v in where:
        if k == "scenario":
            if scenario != v:
                return False
        elif k not in values or values[k] != v:
            return False
    return True


def make_plan(spec: StudySpec, app: Applicability | None = None) -> Plan:
    """Every run of the study (unique by key), in grid order (seeds innermost)."""
    if app is None:
        app = applicable(spec)
        if app.problems:
            raise StudyError(_problem_text(app.problems))
    has = app.has
    points = [tuple((p, float(v) if p in app.reals and isinstance(v, int)
                     and not isinstance(v, bool) else v) for p, v in point)
              for point in grid(spec)]
    seeds: Sequence[int | None] = spec.seeds or (None,)
    plan = Plan(spec, [], points)
    seen: set[str] = set()
    for name, path in spec.scenarios.items():
        plan.hashes[name] = scenario_hash(path)
        anywhere = set().union(*(m for (n, _), m in has.items() if n == name))
        plan.skipped[name] = [p for p in spec.parameters
                              if not is_model_axis(p) and p not in anywhere]
    for i, point in enumerate(points):
        uses = uses_of(spec, point)
        for name, path in spec.scenarios.items():
            applied = has.get((name, uses), set())
            mine = tuple((p, v) for p, v in point if is_model_axis(p) or p in applied)
            for seed in seeds:
                values = dict(mine)
                if seed is not None:
                    values[spec.seed_parameter] = seed
                sets = list(spec.set) + [f"{p}={format_value(v)}" for p, v in mine
                                         if not is_model_axis(p)]
                for ov in spec.overrides:
                    if _matches(ov.where, name, values):
                        sets += list(ov.set)
                if seed is not None:
                    sets.append(f"{spec.seed_parameter}={seed}")
                key = run_key(name, plan.hashes[name], sets, spec.stop, uses, spec.steps)
                plan.cells[(i, name, seed)] = key
                if key not in seen:
                    seen.add(key)
                    plan.runs.append(Run(key, name, str(path), plan.hashes[name], mine, seed,
                                         tuple(sets), spec.stop, uses, tuple(spec.steps)))
    return plan


def _problem_text(problems: Sequence[str], limit: int = 40) -> str:
    unique = list(dict.fromkeys(problems))
    shown = unique[:limit]
    more = f"\n  ... and {len(unique) - limit} more" if len(unique) > limit else ""
    return (f"{len(unique)} problem(s) in the study:\n"
            + "\n".join(f"  - {p}" for p in shown) + more)


def check(plan: Plan) -> None:
    """Validate every run's settings by the scenario loader before anything runs.

    The settings are the parameter ranges and the blocks' own set-up checks; raises
    :class:`StudyError` with every problem.

    Runs differing only by seed are checked once, with the smallest and the largest seed.
    """
    from orchestration.api import load_scenario  # deferred: loads fmpy (0.1 s), which --help skips

    spec = plan.spec
    seed_prefix = f"{spec.seed_parameter}="
    todo: dict[tuple[str, tuple[str, ...], Uses], str] = {}
    for r in plan.runs:
        base = tuple(s for s in r.sets if not s.startswith(seed_prefix))
        todo.setdefault((r.scenario, base, r.uses), r.scenario_path)
    extremes = [f"{seed_prefix}{min(spec.seeds)}", f"{seed_prefix}{max(spec.seeds)}"] \
        if spec.seeds else [None]
    problems: list[str] = []
    for (name, base, uses), path in todo.items():
        for extra in dict.fromkeys(extremes):
            sets = list(base) + ([extra] if extra else [])
            try:
                load_scenario(path, Overrides(stop=spec.stop, set=sets, use=list(uses),
                                              steps=list(spec.steps)),
                              backend="inprocess", build=False)
            except ScenarioError as e:
                problems += [f"scenario '{name}': {p}" for p in e.problems] \
                    if getattr(e, "problems", None) else [f"scenario '{name}': {e}"]
    if problems:
        raise StudyError(_problem_text(problems))
