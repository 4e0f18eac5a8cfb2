"""Stage 1 of the loader, the structure: the tables' keys and types, the overrides, the settings.

What a scenario's tables may hold (:data:`TABLES`), the command line's overrides applied to them
(:func:`apply_overrides`), the ``[simulation]`` settings (:func:`simulation_settings`) and the
well-formed ``[instances]`` (:func:`instance_entries`); every problem into one
:class:`~orchestration.cosim.problems.Problems`.
"""
from __future__ import annotations

import sys

if sys.version_info >= (3, 11):
    import tomllib
else:                        # Python 3.10 (pyproject installs tomli there)
    import tomli as tomllib
from collections.abc import Iterable
from typing import Any

from .checks import is_finite_number, step_count
from .messages import printable, short
from .names import is_identifier, suggest
from .overlay import OVERLAY_KEYS
from .problems import Problems
from .scenario import ALGORITHMS, Overrides
from .toml_text import KeyPath

#: The keys each table of a scenario may hold.
TABLES = {
    "top level": ("title", "description", "connections", "simulation", "instances", "timetable",
                  "recording"),
    "[simulation]": ("start", "stop", "base_step", "algorithm", "order"),
    "[instances.NAME]": ("fmu", "step", "parameters", "description"),
    "[[timetable]]": ("target", "times", "values", "interpolation"),
    "[recording]": ("interval", "signals"),
}
#: The numbers of [simulation] and their defaults (None: required).
_SIM_NUMBERS = {"start": 0.0, "stop": None, "base_step": None}
TOP_KEYS = TABLES["top level"]
SIM_KEYS = TABLES["[simulation]"]
INSTANCE_KEYS = TABLES["[instances.NAME]"]
TABLE_KEYS = TABLES["[[timetable]]"]
RECORDING_KEYS = TABLES["[recording]"]
#: The option that gives each override of [simulation], named in a problem with its value.
_OPTIONS = {"start": "the start override", "stop": "--stop", "base_step": "--step",
            "algorithm": "--algorithm", "order": "the order override"}


def parse_value(text: str) -> Any:
    """A ``--set`` value: TOML syntax (``1.5``, ``true``, ``[1, 2]``, ``"s"``) or a bare string."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except (tomllib.TOMLDecodeError, RecursionError):
        return text.strip()


def check_keys(report: Problems, table: Any, allowed: Iterable[str], where: str,
               at: KeyPath) -> bool:
    """Whether ``table`` is a table; reports each key not in ``allowed``.

    ``where``: the table's name in the messages, ``at``: its path in the tables.
    """
    if not isinstance(table, dict):
        report.problem(f"{where} must be a table, got {table!r}", at)
        return False
    allowed = list(allowed)
    for key in table:
        if key not in allowed:
            hint = suggest(key, allowed)
            if where != "top level" and key in TOP_KEYS + OVERLAY_KEYS:
                hint += (" (top-level keys such as 'connections' must come before the first "
                         "[table] of the file)")
            report.problem(f"{where}: unknown key '{key}'{hint}", at + (key,))
    return True


def apply_overrides(report: Problems, raw: dict, ov: Overrides) -> None:
    """The command line's changes (``Overrides``) written into ``raw``.

    Each is marked as given there (not in the file).
    """
    sim = raw.setdefault("simulation", {})
    if not isinstance(sim, dict):
        return
    for key, value in (("start", ov.start), ("stop", ov.stop), ("base_step", ov.base_step),
                       ("algorithm", ov.algorithm), ("order", ov.order)):
        if value is not None:
            sim[key] = value
            report.origins.given(("simulation", key), _OPTIONS[key])
    instances = raw.get("instances")
    for item in ov.set:
        key, eq, text = item.partition("=")
        inst, dot, param = key.strip().partition(".")
        by = f"--set '{item}'"
        if not eq or not dot or not inst or not param:
            report.problem("expected instance.parameter=value", by=by)
            continue
        if not isinstance(instances, dict) or inst not in instances:
            known = instances if isinstance(instances, dict) else []
            report.problem(f"unknown instance '{inst}'{suggest(inst, known)}", by=by,
                           cause=f"the unknown instance '{inst}'")
            continue
        entry = instances[inst]
        if isinstance(entry, dict):
            params = entry.setdefault("parameters", {})
            if isinstance(params, dict):
                params[param] = parse_value(text)
                report.origins.given(("instances", inst, "parameters", param), by)


def number(report: Problems, table: dict, key: str, where: str, at: KeyPath,
           default: float | None = None) -> float | None:
    """``table[key]`` as a finite float.

    ``default`` when missing (reported if None) or not one (reported).
    """
    if key not in table:
        if default is None:
            report.problem(f"{where}: '{key}' is missing", at)
        return default
    v = table[key]
    if not is_finite_number(v):
        report.problem(f"{where}: '{key}' = {short(v)} must be a finite number", at + (key,))
        return default
    return float(v)


def simulation_settings(report: Problems, raw: dict, force: bool) -> tuple[Any, ...]:
    """``(start, stop, base_step, algorithm, order as written, n_steps)``.

    A number that is not usable is None (reported).
    """
    sim = raw.get("simulation", {})
    at = ("simulation",)
    if not check_keys(report, sim, SIM_KEYS, "[simulation]", at):
        sim = {}
    start, stop, base = (number(report, sim, key, "[simulation]", at, default)
                         for key, default in _SIM_NUMBERS.items())
    algorithm = sim.get("algorithm", "gauss-seidel")
    if algorithm not in ALGORITHMS:
        report.problem(f"[simulation]: unknown algorithm {algorithm!r}; expected one of "
                     f"{', '.join(ALGORITHMS)}{suggest(str(algorithm), ALGORITHMS)}",
                     at + ("algorithm",))
    if base is not None and not base > 0.0:
        report.problem(f"[simulation]: base_step = {short(base)} s must be > 0",
                       at + ("base_step",))
        base = None
    n_steps = 0
    if start is not None and stop is not None and not stop > start:
        report.problem(f"[simulation]: stop time {short(stop)} s is not after the start "
                     f"time {short(start)} s", at + ("stop",))
    elif start is not None and stop is not None and base is not None:
        n_steps, problem = step_count(start, stop, base, force)
        if problem:
            report.problem(f"[simulation]: {problem}", at)
    return start, stop, base, algorithm, sim.get("order"), n_steps


def instance_entries(report: Problems, raw: dict) -> tuple[dict[str, Any], dict[str, str]]:
    """The ``[instances]`` tables as written, and name -> ``fmu`` of the well-formed ones."""
    raw_instances = raw.get("instances")
    if not isinstance(raw_instances, dict) or not raw_instances:
        report.problem("no instances: add [instances.NAME] tables with an 'fmu' each",
                     ("instances",))
        raw_instances = {}
    entries: dict[str, str] = {}
    for name, entry in raw_instances.items():
        if not is_identifier(name):
            report.problem(f"instance name '{printable(name, lines=False)}' must be an "
                           f"identifier (letters, digits, _)", ("instances", name))
            continue
        if not check_keys(report, entry, INSTANCE_KEYS, f"[instances.{name}]",
                               ("instances", name)):
            continue
        fmu = entry.get("fmu")
        if not isinstance(fmu, str) or not fmu:
            report.problem(f"instance '{name}': 'fmu' (a model name or a path to a .fmu) is "
                         f"missing", ("instances", name, "fmu"))
            continue
        entries[name] = fmu
    return raw_instances, entries
