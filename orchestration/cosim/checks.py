"""The loader's semantic checks as pure functions: the variables in, the problems out.

libcosim's ``is_valid_connection(source, target, reason)`` shape: each says why something is not
valid (an empty list or "" when it is), and knows nothing of files, lines or the loader's pass;
:mod:`orchestration.cosim.semantics` places what they say.
"""
from __future__ import annotations

import math
from collections import Counter
from typing import Any

from .endpoints import WiringError
from .interface import Interface, Variable
from .interface_fmi3 import INT_RANGES
from .messages import short
from .names import suggest
from .scenario import INTERPOLATIONS, MAX_STEPS

#: Range of an FMI 2.0 Integer (fmi2Integer is a C int).
INT_MIN, INT_MAX = -2 ** 31, 2 ** 31 - 1


def int_range(var: Variable) -> tuple[int, int]:
    """The values an Integer or Enumeration variable can take: its FMI 3.0 type's, or a C int."""
    return INT_RANGES.get(var.fmi_type, (INT_MIN, INT_MAX))


def is_number(v: Any) -> bool:
    """A number as TOML gives it: an int or a float, not a bool."""
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def is_finite_number(v: Any) -> bool:
    """:func:`is_number` and finite as a float (an int beyond the largest float is not)."""
    if not is_number(v):
        return False
    try:
        return math.isfinite(v)
    except OverflowError:
        return False


def whole_ratio(step: float, base: float) -> int | None:
    """``step / base`` if it is a whole number >= 1 (to 1e-9 relative), else None."""
    ratio = step / base
    if not math.isfinite(ratio):
        return None
    k = int(round(ratio))
    if k >= 1 and abs(k * base - step) <= 1e-9 * max(step, base):
        return k
    return None


# -- semantic checks: pure functions returning the problems (libcosim's is_valid_connection) ------
def connection_problems(src: tuple[str, list[Variable]], dst: tuple[str, list[Variable]],
                        src_text: str, dst_text: str) -> list[str]:
    """Why output elements ``src`` cannot feed input elements ``dst`` pairwise; empty if they can.

    ``src`` and ``dst`` are (instance, variables); the checks are causalities, element counts and
    types (Real only).
    """
    (s_inst, s_vars), (d_inst, d_vars) = src, dst
    out = []
    bad_src = [v for v in s_vars if v.causality != "output"]
    if bad_src:
        v = bad_src[0]
        out.append(f"the source '{s_inst}.{v.name}' is an {v.causality}; a connection goes "
                   f"from an output to an input")
    bad_dst = [v for v in d_vars if v.causality != "input"]
    if bad_dst:
        v = bad_dst[0]
        out.append(f"the destination '{d_inst}.{v.name}' is an {v.causality}; a connection goes "
                   f"from an output to an input")
    if len(s_vars) != len(d_vars):
        out.append(f"{len(s_vars)} source elements ('{src_text}') for {len(d_vars)} "
                   f"destination elements ('{dst_text}')")
    for sv, dv in zip(s_vars, d_vars, strict=False):
        if sv.type != dv.type:
            out.append(f"type mismatch: '{s_inst}.{sv.name}' is {sv.type}, '{d_inst}.{dv.name}' "
                       f"is {dv.type}")
            break
        if sv.type != "Real":
            out.append(f"'{s_inst}.{sv.name}' is {sv.type}; the master connects Real variables "
                       f"only")
            break
    return out


def table_problems(times: Any, values: Any, interpolation: Any) -> list[str]:
    """Why ``times`` and ``values`` with ``interpolation`` are not a time table.

    They are as written (times in s); a time table is non-empty lists of finite numbers, as many of
    each, times not decreasing.
    """
    out = []
    if (not isinstance(times, list) or not isinstance(values, list) or not times
            or not all(is_number(v) for v in times + values)):
        out.append("'times' and 'values' must be non-empty lists of numbers")
    elif not all(is_finite_number(v) for v in times + values):
        bad = next(v for v in times + values if not is_finite_number(v))
        which = "times" if any(not is_finite_number(v) for v in times) else "values"
        out.append(f"{which} must be finite numbers; got {short(bad)}")
    elif len(times) != len(values):
        out.append(f"{len(times)} times for {len(values)} values")
    elif any(b < a for a, b in zip(times, times[1:], strict=False)):
        out.append("'times' must not decrease")
    if interpolation not in INTERPOLATIONS:
        out.append(f"interpolation {interpolation!r}; expected one of {', '.join(INTERPOLATIONS)}")
    return out


def order_problems(order: list[str], instances: list[str], unresolved: set[str]) -> list[str]:
    """Why ``order`` is not a Gauss-Seidel order of ``instances`` (each once).

    ``unresolved`` instances are already reported and neither required nor refused.
    """
    known, listed = set(instances), set(order)
    out = [f"order names unknown instance '{n}'{suggest(n, instances)}"
           for n in order if n not in unresolved and n not in known]
    counts = Counter(order)
    dup = sorted(n for n, k in counts.items() if k > 1)
    if dup:
        out.append(f"order lists {', '.join(dup)} more than once")
    missing = [n for n in instances if n not in listed and n not in unresolved]
    if missing:
        out.append(f"order must list every instance; missing {', '.join(missing)}")
    return out


def range_problem(var: Variable, value: float) -> str:
    """Why ``value`` is outside the min and max the model description gives ``var`` ("" if not)."""
    if var.min is not None and value < var.min or var.max is not None and value > var.max:
        lo = "-inf" if var.min is None else short(var.min)
        hi = "inf" if var.max is None else short(var.max)
        return (f"{var.causality} '{var.name}' = {short(value)} is outside [{lo}, {hi}] (its "
                f"min and max in the model)")
    return ""


def type_problem(var: Variable, value: Any) -> str:
    """Why ``value`` is not a value of ``var``'s type (when :func:`typed_value` refuses it)."""
    kind = f"a {var.type} value"
    if is_number(value) and var.type == "Real":
        kind = "a finite Real value"
    elif isinstance(value, int) and var.type in ("Integer", "Enumeration"):
        lo, hi = int_range(var)
        kind = (f"an {var.fmi_type} value in [{lo}, {hi}]" if var.fmi_type else
                f"an Integer value in [{INT_MIN}, {INT_MAX}] (FMI 2.0's C int)")
    elif is_number(value) and var.type == "Float32":
        kind = "a finite Float32 value"
    return f"{var.causality} '{var.name}' is {var.type}; {short(value)} is not {kind}"


def unconnected_warnings(name: str, iface: Interface, driven: set[str]) -> list[str]:
    """A warning for every input of instance ``name`` not in ``driven``.

    Those have no source and no bound value; whole vectors are warned about once, with their start
    values.
    """
    free = [v for v in iface.of_causality("input") if v.name not in driven]
    if not free:
        return []
    free_names = {v.name for v in free}
    reported: set[str] = set()
    out = []
    for base in iface.names():
        elems = iface.vector(base)
        if elems is None or base in reported or not set(elems) <= free_names or elems == [base]:
            continue
        starts = short(tuple(iface.variables[e].start for e in elems))
        out.append(f"instance '{name}': input '{base}' is not connected; it stays at its start "
                   f"values {starts}")
        reported.update(elems)
    out += [f"instance '{name}': input '{v.name}' is not connected; it stays at its start value "
            f"{short(v.start)}" for v in free if v.name not in reported]
    return out


def endpoint_error(e: ValueError) -> str:
    """The text of a parse error of an endpoint."""
    if isinstance(e, WiringError):
        return str(e)
    return f"an element index is not a usable number ({e})"


def typed_value(var: Variable, v: Any) -> Any:
    """``v`` converted to the variable's type, or None if it is not a value of that type."""
    t = var.type
    if t in ("Real", "Float32"):
        return float(v) if is_finite_number(v) else None
    if t in ("Integer", "Enumeration"):
        if isinstance(v, bool):
            return None
        if isinstance(v, float) and v.is_integer():
            v = int(v)
        lo, hi = int_range(var)
        if isinstance(v, int) and lo <= v <= hi:
            return v
        return None
    if t == "Boolean":
        return v if isinstance(v, bool) else None
    if t == "String":
        return v if isinstance(v, str) else None
    return None


#: Doubles a base step must span at the run's largest time (so that every time
#: ``start + n * base_step`` is within 0.1 % of a step of the exact one, and all are distinct).
STEP_SPACINGS = 1024


def step_count(start: float, stop: float, base: float, force: bool = False) -> tuple[int, str]:
    """The number of base steps from ``start`` to ``stop``, and the problem with it ("" if none).

    Times in s, ``stop > start``, ``base > 0``. The problem: not finite, not a whole number of
    steps, more than :data:`~orchestration.cosim.scenario.MAX_STEPS` without ``force``, or a
    step too small for the times' doubles (:data:`STEP_SPACINGS`).
    """
    span = stop - start
    steps = span / base
    if not math.isfinite(span) or not math.isfinite(steps):
        return 0, (f"(stop - start) / base_step = ({short(stop)} - {short(start)}) s / "
                   f"{short(base)} s is not a finite number of steps")
    n_steps = int(round(steps))
    if abs(n_steps * base - span) > 1e-9 * span:
        return n_steps, (f"stop - start = {short(span)} s is not a whole multiple of the base "
                         f"step {short(base)} s")
    if n_steps > MAX_STEPS and not force:
        return n_steps, (f"{n_steps:.4g} base steps ({span:.6g} s at {base:g} s); a run of more "
                         f"than {MAX_STEPS:.0e} base steps needs --force (at 5,000 steps/s it "
                         f"takes about {n_steps / 5000 / 3600:.3g} hours)")
    spacing = math.ulp(max(abs(start), abs(stop)))
    if base < STEP_SPACINGS * spacing:
        return n_steps, (f"the base step {base} s is too small for times as large as "
                         f"{max(abs(start), abs(stop)):.17g} s: doubles there are {spacing:g} s "
                         f"apart, so the times start + n * base_step would not be distinct and "
                         f"evenly spaced (a base step must span at least {STEP_SPACINGS} of "
                         f"those spacings: {STEP_SPACINGS * spacing:g} s or more here; or "
                         f"start nearer 0)")
    return n_steps, ""
