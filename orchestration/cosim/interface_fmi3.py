"""An FMI 3.0 model description in the master's terms, for :mod:`orchestration.cosim.interface`.

The master's names, kinds and value references for FMI 3.0 (docs/architecture.md, "FMI 3.0 in
the engine"):

- **types**: ``Float64`` is the master's ``Real`` (connected, recorded, driven by time tables,
  exchanged per step as doubles); ``Float32`` keeps its own kind (a parameter or start value,
  never connected: the master's signals are doubles); ``Int8`` .. ``UInt64`` are ``Integer``
  (their values checked against the type's range), ``Enumeration`` (set as ``Int64``),
  ``Boolean`` and ``String`` are what they are in FMI 2.0; ``Binary`` is listed but cannot be
  given a value, connected or recorded. ``Variable.fmi_type`` keeps the FMI 3.0 type, which
  says which ``fmi3Set*`` sets it;
- **arrays** (variables with ``<Dimension>``s) become one variable per element, ``x[1]`` ..
  ``x[n]``, 1-based, as our FMI 2.0 structured names are, so that ``plant.state`` and
  ``plant.state[2:4]`` name them the same way in both versions; an array of several dimensions
  is flattened in FMI 3.0's own (row-major) order of its values: ``x[1]`` .. ``x[n*m]``. A
  dimension given by a structural parameter takes that parameter's start value. An element's
  ``Variable.vr`` is a key of the master's above every value reference of the FMU;
  ``Interface.elements`` maps it to the array's value reference and position;
- **refused**, with the reason: an FMU without co-simulation (Model Exchange only, or
  Scheduled Execution only), and clocks (``Clock`` variables, or variables that name clocks:
  the master has no event mode).
"""
from __future__ import annotations

from pathlib import Path
from typing import Any


class Fmi3Unsupported(ValueError):
    """What the master cannot run in an FMI 3.0 FMU (the interface's InterfaceError says it)."""

#: The master's kind of each FMI 3.0 type.
KINDS = {"Float64": "Real", "Float32": "Float32", "Int8": "Integer", "UInt8": "Integer",
         "Int16": "Integer", "UInt16": "Integer", "Int32": "Integer", "UInt32": "Integer",
         "Int64": "Integer", "UInt64": "Integer", "Boolean": "Boolean", "String": "String",
         "Enumeration": "Enumeration", "Binary": "Binary"}
#: The range of each FMI 3.0 integer type (Enumeration: an Int64).
INT_RANGES = {"Int8": (-2**7, 2**7 - 1), "UInt8": (0, 2**8 - 1), "Int16": (-2**15, 2**15 - 1),
              "UInt16": (0, 2**16 - 1), "Int32": (-2**31, 2**31 - 1), "UInt32": (0, 2**32 - 1),
              "Int64": (-2**63, 2**63 - 1), "UInt64": (0, 2**64 - 1),
              "Enumeration": (-2**63, 2**63 - 1)}


def _start(kind: str, text: Any, n: int) -> list[Any]:
    """The ``n`` start values of a variable (None each when it has none)."""
    if text is None:
        return [None] * n
    parts = [str(text)] if kind in ("String", "Binary") and n == 1 else str(text).split()
    values: list[Any] = []
    for p in parts:
        if kind in ("Real", "Float32"):
            values.append(float(p))
        elif kind in ("Integer", "Enumeration"):
            values.append(int(p))
        elif kind == "Boolean":
            values.append(p.strip().lower() in ("true", "1"))
        else:
            values.append(p)
    if len(values) == 1 and n > 1:
        values *= n
    return values if len(values) == n else [None] * n


def _bound(kind: str, text: Any) -> float | None:
    if text is None or kind not in ("Real", "Float32", "Integer", "Enumeration"):
        return None
    try:
        return float(text)
    except (TypeError, ValueError):
        return None


def _size(path: Path, v: Any, by_vr: dict[int, Any]) -> int:
    """The number of values of variable ``v`` (1 for a scalar)."""
    n = 1
    for d in v.dimensions:
        if d.start is not None:
            size = int(d.start)
        else:
            ref = by_vr.get(int(d.valueReference)) if d.valueReference is not None else None
            if ref is None or ref.start is None:
                raise Fmi3Unsupported(f"{path}: array '{v.name}': a dimension has neither a start "
                                     f"nor a structural parameter with a start value")
            size = int(ref.start)
        n *= size
    return n


def _refuse_unsupported(path: Path, md: Any) -> None:
    """Raise for what the master cannot run: no co-simulation, clocks."""
    if md.coSimulation is None:
        other = ("Model Exchange" if md.modelExchange is not None else
                 "Scheduled Execution" if getattr(md, "scheduledExecution", None) is not None
                 else "no")
        raise Fmi3Unsupported(f"{path}: model '{md.modelName}' (FMI {md.fmiVersion}) has no "
                             f"co-simulation interface ({other} only); the master runs "
                             f"co-simulation FMUs")
    clocks = [v.name for v in md.modelVariables if v.type == "Clock" or v.clocks]
    if clocks:
        raise Fmi3Unsupported(f"{path}: model '{md.modelName}' has clocks or clocked variables "
                             f"({', '.join(clocks[:5])}); the master does not support FMI 3.0 "
                             f"clocks (it has no event mode)")


def fmi3_variables(path: Path, md: Any) -> tuple[
        list[dict[str, Any]], dict[str, frozenset[str] | None], dict[int, tuple[int, int, int]]]:
    """The variables of an FMI 3.0 co-simulation FMU in the master's terms.

    Parameters
    ----------
    path : Path
        The FMU file (for the messages).
    md : fmpy.model_description.ModelDescription
        Its model description, as fmpy reads it.

    Returns
    -------
    variables : list of dict
        The fields of each :class:`~orchestration.cosim.interface.Variable`, in model order,
        with the names, kinds and keys of this module's docstring.
    depends : dict
        For each output, the inputs it depends on (None: unknown).
    elements : dict
        ``Interface.elements``: each array element's key to (value reference, position, size).

    Raises
    ------
    Fmi3Unsupported
        For a model without co-simulation, with clocks, or with an array of unknown size.
    """
    _refuse_unsupported(path, md)
    by_vr = {int(v.valueReference): v for v in md.modelVariables}
    next_key = max(by_vr, default=-1) + 1
    variables: list[dict[str, Any]] = []
    elements: dict[int, tuple[int, int, int]] = {}
    names_of: dict[str, list[str]] = {}
    for v in md.modelVariables:
        kind = KINDS.get(v.type, v.type)
        n = _size(path, v, by_vr) if v.dimensions else 1
        starts = _start(kind, v.start, n)
        unit = v.unit or getattr(v.declaredType, "unit", None) or ""
        lo, hi = _bound(kind, v.min), _bound(kind, v.max)
        if v.type in INT_RANGES:
            lo = max(lo, INT_RANGES[v.type][0]) if lo is not None else INT_RANGES[v.type][0]
            hi = min(hi, INT_RANGES[v.type][1]) if hi is not None else INT_RANGES[v.type][1]
        common = dict(type=kind, causality=v.causality, variability=v.variability or "continuous",
                      unit=unit, description=v.description or "", min=lo, max=hi,
                      fmi_type=v.type)
        vr = int(v.valueReference)
        if not v.dimensions:
            variables.append(dict(name=v.name, vr=vr, start=starts[0], **common))
            names_of[v.name] = [v.name]
            continue
        names_of[v.name] = []
        for i in range(n):
            name = f"{v.name}[{i + 1}]"
            elements[next_key] = (vr, i, n)
            variables.append(dict(name=name, vr=next_key, start=starts[i], **common))
            names_of[v.name].append(name)
            next_key += 1
    depends: dict[str, frozenset[str] | None] = {}
    for unknown in md.outputs:
        deps = None if unknown.dependencies is None else frozenset(
            e for d in unknown.dependencies if d.causality == "input" for e in names_of[d.name])
        for name in names_of[unknown.variable.name]:
            depends[name] = deps
    return variables, depends, elements
