"""The command line's changes to instances: another model (``--use``), another step (``--step``).

:func:`apply_instance_changes` writes :attr:`~orchestration.cosim.scenario.Overrides.use` and
:attr:`~orchestration.cosim.scenario.Overrides.steps` into a scenario's tables before they are
validated, so that the loader checks the swapped instance's connections, recorded signals and
bound values against the new model's interface like those of a file (every problem at once). An
instance given another model keeps its connections and loses its parameters (the new model's
defaults apply; ``--set`` after it gives values again). Each change is described in one line,
which the loader appends to the scenario's title and keeps in
:attr:`~orchestration.cosim.scenario.Scenario.changes` (and so in the run's metadata).
"""
from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from .checks import is_number
from .names import suggest
from .problems import Problems
from .scenario import Overrides, is_fmu_path


def assignments(option: str, items: Mapping[str, Any] | Iterable[str],
                report: Problems) -> list[tuple[str, Any, str]]:
    """``(instance, value, as given)`` of ``INSTANCE=VALUE`` strings or of a mapping.

    Parameters
    ----------
    option : str
        The option's name in the messages (``--use``).
    items : mapping or iterable of str
        ``{"controller": "BiplaneBSC"}`` or ``["controller=BiplaneBSC"]``.
    report : Problems
        Where a string that is not ``INSTANCE=VALUE`` is reported.

    Returns
    -------
    list of tuple
        The instance, the value (a string for a string item) and the item as given.
    """
    if isinstance(items, Mapping):
        return [(str(k), v, f"{k}={v}") for k, v in items.items()]
    out = []
    for item in items:
        inst, eq, value = str(item).partition("=")
        inst, value = inst.strip(), value.strip()
        if not eq or not inst or not value or "." in inst:
            report.problem(f"{option} '{item}': expected INSTANCE=VALUE (an instance name, "
                           f"'=', a value)")
            continue
        out.append((inst, value, str(item)))
    return out


def _instance(report: Problems, instances: Any, option: str, inst: str,
              given: str) -> dict | None:
    """The table of instance ``inst``, or None after reporting that there is none."""
    if isinstance(instances, dict) and isinstance(instances.get(inst), dict):
        return instances[inst]
    known = list(instances) if isinstance(instances, dict) else []
    report.problem(f"{option} '{given}': unknown instance '{inst}'{suggest(inst, known)}")
    return None


def _use(report: Problems, instances: Any, ov: Overrides) -> list[str]:
    changes = []
    for inst, model, given in assignments("--use", ov.use, report):
        entry = _instance(report, instances, "--use", inst, given)
        if entry is None:
            continue
        if not isinstance(model, str) or not model:
            report.problem(f"--use '{given}': expected a model name or a path to a .fmu file")
            continue
        if is_fmu_path(model):
            model = str(Path(model).resolve())
        old = entry.get("fmu")
        if old == model:
            continue            # the model it has: nothing changes, its parameters stay
        entry["fmu"] = model
        entry.pop("parameters", None)
        report.origins.given(("instances", inst, "fmu"))
        report.origins.drop(("instances", inst, "parameters"))
        changes.append(swap_line(inst, old, model))
    return changes


def _steps(report: Problems, instances: Any, ov: Overrides) -> list[str]:
    changes = []
    for inst, text, given in assignments("--step", ov.steps, report):
        entry = _instance(report, instances, "--step", inst, given)
        if entry is None:
            continue
        step = _seconds(text)
        if not math.isfinite(step) or not step > 0.0:
            report.problem(f"--step '{given}': instance '{inst}': expected its communication "
                           f"step in s, a finite number > 0 (a whole multiple of the base "
                           f"step), got {text!r}")
            continue
        entry["step"] = step
        report.origins.given(("instances", inst, "step"))
        changes.append(f"{inst} step {step:g} s")
    return changes


def _seconds(value: Any) -> float:
    """``value`` (a number, or its text) as a float; NaN when it is neither."""
    if is_number(value):
        return float(value)
    try:
        return float(value) if isinstance(value, str) else math.nan
    except ValueError:
        return math.nan


def _short(fmu: Any) -> str:
    """A model name as written; a path by its file name."""
    text = str(fmu)
    return Path(text).name if is_fmu_path(text) else text


def swap_line(instance: str, old: Any, new: Any) -> str:
    """The line that says an instance was given another model.

    Parameters
    ----------
    instance : str
        The instance.
    old, new : str or Path
        Its model before and after (a model name, or an FMU path: named by its file).

    Returns
    -------
    str
        ``"controller: BiplaneBSC instead of BiplaneHC"``.
    """
    return f"{instance}: {_short(new)} instead of {_short(old)}"


def apply_instance_changes(report: Problems, raw: dict, ov: Overrides) -> list[str]:
    """Write ``ov.use`` and ``ov.steps`` into the tables ``raw``; one line per change.

    Parameters
    ----------
    report : Problems
        Where bad items are reported; the changed values are marked as given on the command
        line.
    raw : dict
        A scenario's tables (changed in place).
    ov : Overrides
        The command line's changes.

    Returns
    -------
    list of str
        ``"controller: BiplaneBSC instead of BiplaneHC"``, ``"controller step 0.005 s"``.
    """
    if not ov.use and not ov.steps:
        return []
    instances = raw.get("instances")
    return _use(report, instances, ov) + _steps(report, instances, ov)


def titled(title: str, changes: list[str]) -> str:
    """``title`` followed by the changes in brackets (the title alone without changes).

    Parameters
    ----------
    title : str
        The scenario's title.
    changes : list of str
        What the command line changed (:func:`apply_instance_changes`).

    Returns
    -------
    str
        ``"HC + ESO + DO [controller: BiplaneBSC instead of BiplaneHC]"``.
    """
    if not changes:
        return title
    note = "[" + "; ".join(changes) + "]"
    return f"{title} {note}" if title else note
