"""The Gauss-Seidel order of the instances, from the connection graph.

Gauss-Seidel steps the instances one after the other, each with inputs taken from the latest
outputs, so a source should be stepped before the instances it feeds. The order is a topological
sort of the connection graph (instance A before B when an output of A feeds B), taking the
earliest-declared ready instance first. A cycle is broken at an instance whose outputs into the
cycle do not depend directly on its inputs (no direct feedthrough, e.g. an observer or an
integrator): stepping it first is exact. A cycle in which every instance has direct feedthrough is
an algebraic loop: it is broken at its first-declared instance (a one-step delay) and reported.
"""
from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence


def gauss_seidel_order(names: Sequence[str],
                       links: Iterable[tuple[str, str, str, str]],
                       depends_on: Callable[[str, str], frozenset[str]]
                       ) -> tuple[list[str], list[str]]:
    """Order ``names`` for Gauss-Seidel stepping.

    Parameters
    ----------
    names : sequence of str
        Instance names in declaration order.
    links : iterable of (src, src_output, dst, dst_input)
        Every connected element.
    depends_on : callable
        ``depends_on(instance, output)`` -> the inputs that output depends on directly.

    Returns
    -------
    order : list of str
    notes : list of str
        One line per cycle broken (and why there).
    """
    # feeds[a][b]: outputs of a read by b (b != a)
    feeds: dict[str, dict[str, set[str]]] = {n: {} for n in names}
    for src, out, dst, _ in links:
        if src != dst:
            feeds[src].setdefault(dst, set()).add(out)
    order: list[str] = []
    notes: list[str] = []
    remaining = list(names)
    while remaining:
        rest = set(remaining)
        ready = [n for n in remaining if not any(n in feeds[m] for m in rest if m != n)]
        if ready:
            pick = ready[0]
        else:
            cycle = ", ".join(remaining)
            breakers = [n for n in remaining
                        if all(not depends_on(n, out)
                               for dst, outs in feeds[n].items() if dst in rest for out in outs)]
            if breakers:
                pick = breakers[0]
                notes.append(f"cycle among {cycle} broken at '{pick}' (its outputs into the cycle "
                             f"do not depend directly on its inputs)")
            else:
                pick = remaining[0]
                notes.append(f"algebraic loop among {cycle}: every instance has direct "
                             f"feedthrough; Gauss-Seidel breaks it at '{pick}' with a one-step "
                             f"delay")
        order.append(pick)
        remaining.remove(pick)
    return order, notes
