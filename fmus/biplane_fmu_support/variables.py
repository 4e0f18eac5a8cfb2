"""The FMI variables of a block: one per signal element and per parameter (element).

:func:`variable_specs` is the single list both the slave (which registers the variables) and the
build (which writes the documentation page) read, so the model description and the page cannot
disagree. Names follow FMI's structured convention with 1-based vectors (``meas[1]`` ..
``meas[6]``; scalars plain). Value references are the positions in that list.

Units: pythonfmu's ``Real`` has no ``unit`` field, so :class:`UnitReal` adds ``unit`` (and
``min``/``max``) to the XML, and :func:`unit_definitions` builds the ``UnitDefinitions`` element,
with SI base-unit exponents for the units it can parse.

Ranges: inputs and parameters carry ``min``/``max`` from the ranges declared in ``components``
(``param(..., gt=, ge=, lt=, le=)`` and :class:`components.block.Signal`), the same ranges the
blocks and the scenario loader check. FMI's ``min``/``max`` are inclusive; :func:`fmi_bounds`
turns a strict bound into the nearest double inside it (``lt = pi/2`` gives ``max`` =
1.5707963267948963), except that a strict bound at 0 gives the smallest positive *normal* double,
``min`` = 2.2250738585072014e-308 (resp. its negative for ``max``), since subnormal numbers are
not read portably from XML. Integer parameters get the nearest integer inside a strict bound.
"""
from __future__ import annotations

import math
import re
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, fields
from typing import TYPE_CHECKING, Any
from xml.etree.ElementTree import Element, SubElement

from pythonfmu.variables import Integer, Real

from components.parameters import describe

if TYPE_CHECKING:
    from components.block import Block

#: Element types of FMI 2.0 variables by Python type of a parameter's default.
FMI_TYPES = {float: "Real", int: "Integer", bool: "Boolean", str: "String"}


@dataclass(frozen=True)
class VarSpec:
    """One FMI variable of a block.

    ``vr`` is the value reference (position in :func:`variable_specs`); ``field`` and ``index``
    locate a parameter in the ``Params`` dataclass (``index`` None for a scalar field); for signals
    ``index`` is the element's position in the flat input or output list.
    """

    vr: int
    name: str
    kind: str          # "Real", "Integer", "Boolean" or "String"
    causality: str     # "input", "output" or "parameter"
    unit: str
    start: Any
    description: str
    range_text: str = ""
    field: str | None = None
    index: int | None = None
    minimum: float | None = None
    maximum: float | None = None


def _signal_element_description(sig: Any, i: int, unit: str) -> str:
    label = sig.labels[i] if sig.labels else (f"element {i + 1}" if sig.size > 1 else "")
    text = sig.description + (f": {label}" if label else "")
    return f"{text} [{unit or '1'}]"


def variable_specs(block_class: type[Block]) -> list[VarSpec]:
    """All FMI variables of ``block_class``: inputs, outputs, then parameters.

    Input starts are the signals' declared starts; output starts are placeholders (the slave
    computes the real initial outputs). Parameter starts are the ``Params`` defaults.
    """
    specs: list[VarSpec] = []

    def add(**kw: Any) -> None:
        specs.append(VarSpec(vr=len(specs), **kw))

    for causality, signals in (("input", block_class.inputs), ("output", block_class.outputs)):
        flat = 0
        for sig in signals:
            starts = sig.starts()
            lo, hi = fmi_bounds(sig.bounds()) if causality == "input" else (None, None)
            range_text = sig.range_text() if causality == "input" else ""
            for i, name in enumerate(sig.element_names()):
                unit = sig.element_unit(i)
                description = _signal_element_description(sig, i, unit)
                if range_text:
                    description += f"; allowed {range_text}"
                add(name=name, kind="Real", causality=causality, unit=unit, start=starts[i],
                    description=description, range_text=range_text, index=flat,
                    minimum=lo, maximum=hi)
                flat += 1
    for info in describe(block_class.Params):
        kind = FMI_TYPES.get(info.kind)
        if kind is None:
            raise TypeError(f"{block_class.model_name}: parameter '{info.name}' has type "
                            f"{info.kind.__name__}; FMI parameters must be float, int, bool, str "
                            f"or a tuple of those")
        meta = next(f.metadata for f in fields(block_class.Params) if f.name == info.name)
        lo, hi = fmi_bounds(meta, integer=kind == "Integer") if kind in ("Real", "Integer") \
            else (None, None)
        desc = f"{info.doc} [{info.unit or '1'}]; allowed {info.range_text}"
        defaults = info.default if info.size else (info.default,)
        for i, value in enumerate(defaults):
            name = f"{info.name}[{i + 1}]" if info.size else info.name
            add(name=name, kind=kind, causality="parameter", unit=info.unit, start=value,
                description=desc, range_text=info.range_text, field=info.name,
                index=i if info.size else None, minimum=lo, maximum=hi)
    return specs


def fmi_bounds(m: Mapping[str, Any], integer: bool = False
               ) -> tuple[float | int | None, float | int | None]:
    """FMI's inclusive ``(min, max)`` of the range ``gt``/``ge``/``lt``/``le`` in ``m``.

    None where unbounded; strict bounds as the module documentation says.
    """
    def inner(strict: Any, inclusive: Any, up: bool) -> float | int | None:
        if strict is None:
            if inclusive is None:
                return None
            return (math.ceil(inclusive) if up else math.floor(inclusive)) if integer \
                else float(inclusive)
        if integer:
            return math.floor(strict) + 1 if up else math.ceil(strict) - 1
        v = math.nextafter(float(strict), math.inf if up else -math.inf)
        if 0.0 < abs(v) < sys.float_info.min:       # subnormal: the smallest normal instead
            v = math.copysign(sys.float_info.min, v)
        return v

    lo = inner(m.get("gt"), m.get("ge"), True)
    hi = inner(m.get("lt"), m.get("le"), False)
    return lo, hi


def params_from_values(block_class: type[Block], specs: Sequence[VarSpec],
                       values: Sequence[Any]) -> Any:
    """The ``Params`` of ``block_class`` from the values of its FMI variables; not validated.

    ``values`` is indexed by value reference, as :func:`variable_specs` numbers them.
    """
    kwargs: dict[str, Any] = {}
    for spec in specs:
        if spec.causality != "parameter":
            continue
        value = values[spec.vr]
        assert spec.field is not None       # a parameter names its Params field
        if spec.index is None:
            kwargs[spec.field] = value
        else:
            kwargs.setdefault(spec.field, []).append(value)
    known = {f.name for f in fields(block_class.Params)}
    return block_class.Params(**{k: tuple(v) if isinstance(v, list) else v
                                 for k, v in kwargs.items() if k in known})


# -- units ----------------------------------------------------------------------------------------
#: SI base-unit exponents (kg, m, s, A, K, mol, cd, rad) of the unit symbols used in the project.
_BASE = {
    "kg": {"kg": 1}, "g": {"kg": 1}, "m": {"m": 1}, "s": {"s": 1}, "rad": {"rad": 1},
    "N": {"kg": 1, "m": 1, "s": -2}, "W": {"kg": 1, "m": 2, "s": -3}, "Hz": {"s": -1},
    "K": {"K": 1}, "A": {"A": 1}, "deg": {"rad": 1}, "Pa": {"kg": 1, "m": -1, "s": -2},
}
_FACTOR = {"g": 1e-3, "deg": math.pi / 180.0}
_TOKEN = re.compile(r"^([A-Za-z]+)(-?\d+)?$")


def base_unit(unit: str) -> tuple[dict[str, int], float] | None:
    """SI exponents and factor of ``unit``, or None if a symbol is unknown.

    ``unit`` is written as ``a.b2/c.d2`` (``"1/kg"``, ``"N.m"``, ``"m/s2"``, ``"kg.m2"``).
    """
    if unit in ("", "1", "-"):
        return {}, 1.0
    exps: dict[str, int] = {}
    factor = 1.0
    parts = unit.split("/")
    if len(parts) > 2:
        return None
    for sign, part in zip((1, -1), parts):
        for tok in part.split("."):
            if tok == "1" and sign == 1:
                continue
            m = _TOKEN.match(tok)
            if not m or m.group(1) not in _BASE:
                return None
            power = sign * int(m.group(2) or 1)
            for k, e in _BASE[m.group(1)].items():
                exps[k] = exps.get(k, 0) + e * power
            factor *= _FACTOR.get(m.group(1), 1.0) ** power
    return {k: e for k, e in exps.items() if e}, factor


def unit_definitions(units: set[str]) -> Element:
    """The ``UnitDefinitions`` element for ``units`` (BaseUnit where the unit parses)."""
    root = Element("UnitDefinitions")
    for name in sorted(units):
        u = SubElement(root, "Unit", {"name": name})
        parsed = base_unit(name)
        if parsed is not None:
            exps, factor = parsed
            attrib = {k: str(v) for k, v in exps.items()}
            if factor != 1.0:
                attrib["factor"] = repr(factor)
            SubElement(u, "BaseUnit", attrib)
    return root


class UnitReal(Real):
    """pythonfmu's ``Real`` plus ``unit``, ``min`` and ``max`` attributes.

    Start values are written with ``repr`` (shortest round-trip form) rather than pythonfmu's 16
    significant digits, so a start value read back equals the documented default exactly.
    """

    def __init__(self, name: str, unit: str = "", minimum: float | None = None,
                 maximum: float | None = None, **kwargs: Any):
        super().__init__(name, **kwargs)
        self.unit = unit
        self.minimum = minimum
        self.maximum = maximum

    def to_xml(self) -> Element:
        """The element of pythonfmu, with the start, unit and range of the Real variable."""
        node = super().to_xml()
        real = node.find("Real")
        if self.start is not None:
            real.set("start", repr(float(self.start)))
        if self.unit and self.unit != "-":
            real.set("unit", self.unit)
        if self.minimum is not None:
            real.set("min", repr(float(self.minimum)))
        if self.maximum is not None:
            real.set("max", repr(float(self.maximum)))
        return node


class BoundedInteger(Integer):
    """pythonfmu's ``Integer`` plus ``min`` and ``max`` attributes."""

    def __init__(self, name: str, minimum: int | None = None, maximum: int | None = None,
                 **kwargs: Any):
        super().__init__(name, **kwargs)
        self.minimum = minimum
        self.maximum = maximum

    def to_xml(self) -> Element:
        """The element of pythonfmu, with the range of the Integer variable."""
        node = super().to_xml()
        integer = node.find("Integer")
        if self.minimum is not None:
            integer.set("min", str(int(self.minimum)))
        if self.maximum is not None:
            integer.set("max", str(int(self.maximum)))
        return node
