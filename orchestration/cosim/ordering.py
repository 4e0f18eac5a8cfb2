"""The Gauss-Seidel order of the instances, from the connection graph.

Gauss-Seidel steps the instances one after the other, each with inputs taken from the latest
outputs, so a source should be stepped before the instances it feeds. The order is a topological
sort of the connection graph (instance A before B when an output of A feeds B), taking the
earliest-declared ready instance first. A cycle is broken at an instance whose outputs into the
cycle do not depend directly on its inputs (no direct feedthrough, e.g. an observer or an
integrator): stepping it first is exact. A cycle in which every instance has direct feedthrough is
an algebraic loop: it is broken at its first-declared instance (a one-step delay) and reported.
An output that feeds an input of its own instance and depends on it directly is an algebraic
loop too (the input gets the value of the step before), reported once per instance.

A cycle is broken only in a strongly connected component of what is left that nothing else left
feeds (an instance downstream of a cycle is never stepped before it). The sort takes time linear
in the instances and links (a heap of the ready instances, counts of the predecessors and of
the feedthrough links each instance still has into the rest), plus, per cycle broken, one pass
over the instances and links left (the components, Tarjan's algorithm).
"""
from __future__ import annotations

import heapq
from collections.abc import Callable, Iterable, Sequence

#: Most instance names a note on a cycle lists (the rest are counted).
NOTE_NAMES = 10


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
        One line per cycle broken (and why there), and one per instance whose output feeds
        its own input through direct feedthrough.
    """
    graph = _Graph(names, links, depends_on)
    return graph.sort(), graph.self_loops + graph.notes


class _Graph:
    """The connection graph over declaration indices, and the state of the sort."""

    def __init__(self, names: Sequence[str], links: Iterable[tuple[str, str, str, str]],
                 depends_on: Callable[[str, str], frozenset[str]]):
        self.names = list(names)
        index = {n: i for i, n in enumerate(self.names)}
        n = len(self.names)
        self.succ: list[set[int]] = [set() for _ in range(n)]
        self.pred: list[set[int]] = [set() for _ in range(n)]
        # hard[a]: successors b of a fed by an output of a that depends directly on its inputs
        self.hard: list[set[int]] = [set() for _ in range(n)]
        self.self_loops: list[str] = []
        self.notes: list[str] = []
        looped: set[int] = set()
        cache: dict[tuple[int, str], frozenset[str]] = {}
        for src, out, dst, inp in links:
            a, b = index[src], index[dst]
            key = (a, out)
            if key not in cache:
                cache[key] = depends_on(src, out)
            if a == b:
                if inp in cache[key] and a not in looped:
                    looped.add(a)
                    self.self_loops.append(
                        f"algebraic loop in '{src}': its output '{out}' feeds its own input "
                        f"'{inp}' and depends on it directly; the input gets the output of the "
                        f"step before (a one-step delay)")
                continue
            self.succ[a].add(b)
            self.pred[b].add(a)
            if cache[key]:
                self.hard[a].add(b)

    def sort(self) -> list[str]:
        """The order, the notes of the cycles broken in :attr:`notes`."""
        n = len(self.names)
        indegree = [len(p) for p in self.pred]
        hard_left = [len(h) for h in self.hard]
        done = [False] * n
        ready = [i for i in range(n) if indegree[i] == 0]
        heapq.heapify(ready)
        order: list[int] = []
        while len(order) < n:
            if ready:
                pick = heapq.heappop(ready)
            else:
                pick = self._break(done, hard_left)
            done[pick] = True
            order.append(pick)
            for b in self.succ[pick]:
                indegree[b] -= 1
                if indegree[b] == 0 and not done[b]:
                    heapq.heappush(ready, b)
            for a in self.pred[pick]:
                if pick in self.hard[a]:
                    hard_left[a] -= 1
        return [self.names[i] for i in order]

    def _break(self, done: list[bool], hard_left: list[int]) -> int:
        """The instance at which to break a cycle when none is ready, its note in :attr:`notes`.

        The candidates are the instances of the cycles that nothing else left feeds (the
        source components of what is left); of those the first declared whose outputs into the
        rest do not depend directly on its inputs, else the first declared.
        """
        sources = self._source_components(done)
        candidates = [i for comp in sources for i in comp]
        exact = [i for i in candidates if hard_left[i] == 0]
        pick = min(exact) if exact else min(candidates)
        members = sorted(next(comp for comp in sources if pick in comp))
        self.notes.append(self._note(pick, bool(exact), members))
        return pick

    def _source_components(self, done: list[bool]) -> list[set[int]]:
        """The strongly connected components of the instances left that none left feeds.

        Tarjan's algorithm, iterative, over the instances not ``done``.
        """
        n = len(self.names)
        index = [-1] * n
        low = [0] * n
        comp_of = [-1] * n
        comps: list[set[int]] = []
        stack: list[int] = []
        on_stack = [False] * n
        counter = 0
        for root in range(n):
            if done[root] or index[root] >= 0:
                continue
            work = [(root, iter(self.succ[root]))]
            index[root] = low[root] = counter
            counter += 1
            stack.append(root)
            on_stack[root] = True
            while work:
                v, edges = work[-1]
                w = next((j for j in edges if not done[j]), None)
                if w is not None:
                    if index[w] < 0:
                        index[w] = low[w] = counter
                        counter += 1
                        stack.append(w)
                        on_stack[w] = True
                        work.append((w, iter(self.succ[w])))
                    elif on_stack[w]:
                        low[v] = min(low[v], index[w])
                    continue
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[v])
                if low[v] == index[v]:
                    comp: set[int] = set()
                    while True:
                        w = stack.pop()
                        on_stack[w] = False
                        comp_of[w] = len(comps)
                        comp.add(w)
                        if w == v:
                            break
                    comps.append(comp)
        fed = {comp_of[i] for i in range(n) if not done[i]
               for j in self.pred[i] if not done[j] and comp_of[j] != comp_of[i]}
        return [c for k, c in enumerate(comps) if k not in fed]

    def _note(self, pick: int, exact: bool, members: list[int]) -> str:
        shown = ", ".join(self.names[i] for i in members[:NOTE_NAMES])
        if len(members) > NOTE_NAMES:
            shown += f" and {len(members) - NOTE_NAMES} more"
        name = self.names[pick]
        if exact:
            return (f"cycle among {shown} broken at '{name}' (its outputs into the cycle do not "
                    f"depend directly on its inputs)")
        return (f"algebraic loop among {shown}: every instance has direct feedthrough; "
                f"Gauss-Seidel breaks it at '{name}' with a one-step delay")
