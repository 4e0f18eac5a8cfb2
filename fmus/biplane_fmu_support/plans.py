"""Per-call plans of the hot path, worked out once.

What ``fmi2GetReal`` / ``fmi2SetReal`` / ``fmi2DoStep`` do with the value references a host passes.

A master passes the same value-reference list at every step (ours: one ``fmi2SetReal`` of the
driven inputs, one ``fmi2GetReal`` of the outputs it reads, each a few contiguous runs). The
slave checks such a list once (unknown references, types, causality: the refusal messages come
from that checked path), then keeps a plan keyed by the tuple of references:

* :func:`reader`: a function of the value list returning the values as a new ``list`` (what
  pythonfmu's ``GetReal`` needs: it reads the result with ``PyList_GetItem``): a slice for one
  contiguous run, two slices for two runs, ``operator.itemgetter`` otherwise;
* :func:`contiguous`: the ``slice`` a reference list covers, if it is one run (a setter then
  does two slice assignments instead of a loop per value);
* :func:`range_check`: one chained comparison per bounded input, ``lo < u[vr] < hi``, equal to
  :func:`components.parameters.in_range` for every float (below).

These are pure functions of their arguments (no slave, no pythonfmu).
"""
from __future__ import annotations

import math
import operator
from collections.abc import Callable, Mapping, Sequence
from typing import Any

#: A function of the value list giving the values of a key's references, as a new list.
Reader = Callable[[list[Any]], list[Any]]
#: A function of the input list: are the bounded inputs inside their ranges?
RangeCheck = Callable[[Sequence[float]], bool]

#: Plans kept per instance (a host passing ever new lists must not grow memory).
MAX_PLANS = 64


def runs(key: Sequence[int]) -> list[tuple[int, int]]:
    """The contiguous ascending runs ``(start, stop)`` of the references ``key``, in order."""
    out: list[tuple[int, int]] = []
    for r in key:
        if out and out[-1][1] == r:
            out[-1] = (out[-1][0], r + 1)
        else:
            out.append((r, r + 1))
    return out


def contiguous(key: Sequence[int]) -> slice | None:
    """``slice(a, b)`` if ``key`` is ``a, a+1, ..., b-1`` (not empty), else None."""
    spans = runs(key)
    return slice(*spans[0]) if len(spans) == 1 else None


def reader(key: Sequence[int]) -> Reader:
    """A function ``f(values)`` returning ``[values[r] for r in key]`` as a new list.

    It has no Python loop per value.
    """
    spans = runs(key)
    if not spans:
        return lambda v: []
    if len(spans) == 1:
        return operator.itemgetter(slice(*spans[0]))      # a list slice is a new list
    if len(spans) == 2:
        first, second = slice(*spans[0]), slice(*spans[1])
        return lambda v: v[first] + v[second]
    pick = operator.itemgetter(*key)
    return lambda v: list(pick(v))


def open_bounds(bounds: Mapping[str, Any]) -> tuple[float, float]:
    """``(lo, hi)`` such that ``lo < x < hi`` exactly when ``in_range(x, bounds)``.

    For every float ``x``: finite and inside ``gt``/``ge``/``lt``/``le``.

    An inclusive bound becomes the neighbouring double outside it (``x >= ge`` is ``x >
    nextafter(ge, -inf)`` for floats: there is no double between the two), an absent one
    -inf / inf (``-inf < x < inf`` is "finite"; NaN fails every comparison).
    """
    lo, hi = -math.inf, math.inf
    if bounds.get("gt") is not None:
        lo = max(lo, float(bounds["gt"]))
    if bounds.get("ge") is not None:
        lo = max(lo, math.nextafter(float(bounds["ge"]), -math.inf))
    if bounds.get("lt") is not None:
        hi = min(hi, float(bounds["lt"]))
    if bounds.get("le") is not None:
        hi = min(hi, math.nextafter(float(bounds["le"]), math.inf))
    return lo, hi


def _always(u: Sequence[float]) -> bool:
    return True


def range_check(bounded: Sequence[tuple[int, Mapping[str, Any]]]) -> RangeCheck:
    """A function ``ok(u)`` telling whether the inputs ``u[vr]`` of ``bounded`` are in range.

    ``bounded`` holds (value reference, bounds); one comparison chain per bounded input, no call per
    value.
    """
    limits = tuple((vr, *open_bounds(b)) for vr, b in bounded)
    if not limits:
        return _always
    if len(limits) == 1:
        ((vr, lo, hi),) = limits
        return lambda u: lo < u[vr] < hi
    return lambda u: all(lo < u[vr] < hi for vr, lo, hi in limits)
