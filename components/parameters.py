"""Parameters as frozen dataclasses: a default, a unit, a description and an allowed range.

Every physical constant and gain of a block is a field declared with :func:`param`. The FMU
wrappers turn the fields into FMI parameters (start value = default, description with unit), the
scenario loader overrides them by name, and :func:`validate` rejects bad values with a message that
names the component, the parameter and the allowed range.
"""
from __future__ import annotations

import difflib
import math
from collections.abc import Iterable, Mapping
from dataclasses import MISSING, dataclass, field, fields, replace
from typing import Any


class ParameterError(ValueError):
    """A parameter value is unknown, of the wrong type or outside its allowed range."""


def param(default: Any, unit: str, doc: str, *, gt: float | None = None, ge: float | None = None,
          lt: float | None = None, le: float | None = None, choices: Iterable[str] | None = None):
    """Declare a parameter field.

    Parameters
    ----------
    default : float, int, bool, str or tuple of float
        Default value (a tuple declares a fixed-length vector parameter).
    unit : str
        Unit of the value (``"1"`` for dimensionless, ``"-"`` for switches and names).
    doc : str
        One-line description; the paper's symbol and equation number where there is one.
    gt, ge, lt, le : float, optional
        Allowed range (strictly greater than, greater or equal, ...), checked element-wise.
    choices : iterable of str, optional
        Allowed values of a string parameter.
    """
    meta = {"unit": unit, "doc": doc, "gt": gt, "ge": ge, "lt": lt, "le": le,
            "choices": tuple(choices) if choices is not None else None}
    return field(default=default, metadata=meta)


@dataclass(frozen=True)
class ParamInfo:
    """What a user needs to know about one parameter."""

    name: str
    default: Any
    unit: str
    doc: str
    range_text: str
    kind: type
    size: int  # 0 for a scalar, n for an n-vector


def range_text(m: Mapping[str, Any]) -> str:
    """The allowed range of ``m`` as text: ``(0.0, inf)``, ``[0.0, 1.0]``, ``one of 'a', 'b'``.

    ``m`` is a field's metadata, or any mapping with the keys ``gt``, ``ge``, ``lt``, ``le`` and
    optionally ``choices``.
    """
    if m.get("choices"):
        return "one of " + ", ".join(repr(c) for c in m["choices"])
    if m.get("gt") is not None:
        lo = "(" + repr(m["gt"])
    elif m.get("ge") is not None:
        lo = "[" + repr(m["ge"])
    else:
        lo = "(-inf"
    if m.get("lt") is not None:
        hi = repr(m["lt"]) + ")"
    elif m.get("le") is not None:
        hi = repr(m["le"]) + "]"
    else:
        hi = "inf)"
    return f"{lo}, {hi}"


def describe(params_cls: type) -> list[ParamInfo]:
    """List the parameters of a parameter dataclass with defaults, units and ranges."""
    out = []
    for f in fields(params_cls):
        if f.default is not MISSING:
            default = f.default
        elif f.default_factory is not MISSING:
            default = f.default_factory()
        else:
            raise TypeError(f"{params_cls.__name__}.{f.name}: a parameter needs a default")
        if isinstance(default, tuple):
            kind, size = type(default[0]), len(default)
        else:
            kind, size = type(default), 0
        out.append(ParamInfo(f.name, default, f.metadata.get("unit", ""), f.metadata.get("doc", ""),
                             range_text(f.metadata), kind, size))
    return out


def _check_one(owner: str, name: str, value: Any, m: Mapping[str, Any], unit: str) -> str | None:
    if m.get("choices"):
        if value not in m["choices"]:
            return (f"{owner}: parameter '{name}' = {value!r} is not allowed; expected "
                    f"{range_text(m)}")
        return None
    if isinstance(value, bool) or isinstance(value, str):
        return None
    return range_problem(owner, "parameter", name, value, m, unit)


def in_range(value: float, m: Mapping[str, Any]) -> bool:
    """Whether ``value`` is finite and inside the bounds ``gt``, ``ge``, ``lt``, ``le`` of ``m``."""
    v = float(value)
    return not (not math.isfinite(v)
                or (m.get("gt") is not None and not v > m["gt"])
                or (m.get("ge") is not None and not v >= m["ge"])
                or (m.get("lt") is not None and not v < m["lt"])
                or (m.get("le") is not None and not v <= m["le"]))


def range_problem(owner: str, what: str, name: str, value: Any, m: Mapping[str, Any],
                  unit: str) -> str | None:
    """The message for a number outside the bounds of ``m``, or None if it is inside.

    The number is ``value`` of ``what`` (``"parameter"``, ``"input"``) ``name``. Parameters and
    inputs (signal ranges, :class:`components.block.Signal`) share this rule and this wording.
    """
    if in_range(value, m):
        return None
    return (f"{owner}: {what} '{name}' = {value!r} {unit} is out of range; expected a finite "
            f"value in {range_text(m)}")


def validate(params: Any, owner: str) -> None:
    """Raise :class:`ParameterError` listing every parameter of ``params`` outside its range."""
    problems = []
    for f in fields(params):
        value = getattr(params, f.name)
        values = value if isinstance(value, tuple) else (value,)
        for i, v in enumerate(values):
            label = f"{f.name}[{i + 1}]" if isinstance(value, tuple) else f.name
            msg = _check_one(owner, label, v, f.metadata, f.metadata.get("unit", ""))
            if msg:
                problems.append(msg)
    if problems:
        raise ParameterError("; ".join(problems))


def _coerce(owner: str, name: str, value: Any, default: Any) -> Any:
    """Convert ``value`` to the type of ``default`` or raise a clear error."""
    if isinstance(default, tuple):
        if not isinstance(value, (list, tuple)) or len(value) != len(default):
            raise ParameterError(f"{owner}: parameter '{name}' expects a list of {len(default)} "
                                 f"numbers, got {value!r}")
        return tuple(_coerce(owner, f"{name}[{i + 1}]", v, default[i]) for i, v in enumerate(value))
    try:
        if isinstance(default, bool):
            if isinstance(value, str):
                if value.lower() in ("true", "1", "yes", "on"):
                    return True
                if value.lower() in ("false", "0", "no", "off"):
                    return False
                raise ValueError(value)
            return bool(value)
        if isinstance(default, int):
            if isinstance(value, float) and not value.is_integer():
                raise ValueError(value)
            return int(value)
        if isinstance(default, float):
            if isinstance(value, bool):
                raise ValueError(value)
            return float(value)
        if isinstance(default, str):
            return str(value)
    except (TypeError, ValueError):
        pass
    else:
        return value
    raise ParameterError(f"{owner}: parameter '{name}' expects a {type(default).__name__}, "
                         f"got {value!r}")


def with_overrides(params_cls: type, overrides: Mapping[str, Any] | None, owner: str,
                   base: Any = None) -> Any:
    """Build a validated parameter object from defaults (or ``base``) and ``overrides``.

    Vector parameters may be given whole (``area = [0.2, 0.9, 0.4]``) or element-wise with the
    FMI name (``"area[2]" = 0.9``). Unknown names are rejected with the nearest known names.
    """
    obj = base if base is not None else params_cls()
    known = {f.name: f for f in fields(params_cls)}
    changes: dict[str, Any] = {}
    for key, value in (overrides or {}).items():
        name, index = key, None
        if key.endswith("]") and "[" in key:
            name, idx = key[:-1].split("[", 1)
            if not idx.isdigit():
                raise ParameterError(f"{owner}: parameter '{key}': element index '{idx}' is not "
                                     f"a positive integer")
            index = int(idx)
        if name not in known:
            near = difflib.get_close_matches(name, list(known), n=3)
            hint = f"; did you mean {', '.join(near)}?" if near else ""
            raise ParameterError(f"{owner}: unknown parameter '{key}'{hint}")
        default = getattr(obj, name)
        if index is not None:
            if not isinstance(default, tuple) or not 1 <= index <= len(default):
                raise ParameterError(f"{owner}: parameter '{key}' has no element {index}")
            current = list(changes.get(name, default))
            current[index - 1] = _coerce(owner, key, value, default[index - 1])
            changes[name] = tuple(current)
        else:
            changes[name] = _coerce(owner, key, value, default)
    result = replace(obj, **changes)
    validate(result, owner)
    return result
