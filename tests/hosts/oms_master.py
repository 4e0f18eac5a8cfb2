"""OMSimulator's fixed-step master (``oms-ma``), reproduced with plain fmpy ``FMU2Slave`` calls.

What OMSimulator 3.0 (commit 2940ef11c2) does with a weakly coupled system of co-simulation
FMUs, read in its source (``src/OMSimulatorLib/SystemWC.cpp``, ``ComponentFMUCS.cpp``,
``Model.cpp``) and written here step for step:

- the components in the order of its ``std::map``: by name;
- instantiate each, set the SSP's start values (parameter bindings, bound inputs too),
  ``fmi2SetupExperiment`` (tolerance defined: the command line's ``--tolerance``, 1e-4; no stop
  time), ``fmi2EnterInitializationMode``;
- one transfer over the *initialisation* graph (``updateInputs(initializationGraph)``), then
  ``fmi2ExitInitializationMode`` for each component;
- ``simulate``: one transfer over the *event* graph, then per step: every component steps from
  ``t`` to ``t_next = min(t + h, stop)`` with the inputs it has (time accumulated, ``t =
  t_next``), then one transfer over the event graph.

A **transfer** passes every connection ``output -> input`` once, in dependency order: a
connection whose output depends, inside its FMU, on an input that another connection sets comes
after that connection, so a direct-feedthrough output is read *after* its inputs were set (our
FMUs compute such outputs again when asked). The dependencies are the model descriptions':
``ModelStructure/Outputs`` for the event graph, ``ModelStructure/InitialUnknowns`` for the
initialisation graph (a missing ``dependencies`` attribute: every input; an output that is no
initial unknown: none). OMSimulator solves algebraic loops with its loop solver; the default
loop has none, and :func:`transfer_order` refuses one.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

#: ``(source instance, output, destination instance, input)``
Link = tuple[str, str, str, str]

#: The relative tolerance OMSimulator's command line gives the system (``--tolerance``).
TOLERANCE = 1e-4


@dataclass
class Component:
    """One FMU instance with its value references and its dependency tables."""

    name: str
    md: Any
    fmu: FMU2Slave
    vr: dict[str, int] = field(default_factory=dict)
    types: dict[str, str] = field(default_factory=dict)

    @classmethod
    def load(cls, name: str, path: Path, workdir: Path) -> Component:
        md = read_model_description(str(path))
        unzipped = extract(str(path), str(workdir / name))
        fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzipped,
                        modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
        return cls(name, md, fmu, {v.name: v.valueReference for v in md.modelVariables},
                   {v.name: v.type for v in md.modelVariables})

    def depends_on(self, output: str, graph: str) -> set[str] | None:
        """The inputs ``output`` depends on in ``graph`` ("event" or "initialization"); None:
        on every input."""
        unknowns = self.md.outputs if graph == "event" else self.md.initialUnknowns
        for u in unknowns:
            if u.variable.name == output:
                if u.dependencies is None:
                    return None
                return {v.name for v in u.dependencies if v.causality == "input"}
        return set()        # not an initial unknown: its value is fixed

    def set(self, name: str, value: Any) -> None:
        vr, kind = [self.vr[name]], self.types[name]
        if kind == "Real":
            self.fmu.setReal(vr, [float(value)])
        elif kind in ("Integer", "Enumeration"):
            self.fmu.setInteger(vr, [int(value)])
        elif kind == "Boolean":
            self.fmu.setBoolean(vr, [bool(value)])
        else:
            self.fmu.setString(vr, [str(value)])


def transfer_order(components: dict[str, Component], links: list[Link], graph: str) -> list[Link]:
    """``links`` in dependency order for ``graph`` (Kahn's algorithm; ties in the given order)."""
    after: dict[int, set[int]] = {i: set() for i in range(len(links))}
    for i, (_, _, dst, inp) in enumerate(links):
        for j, (src, out, _, _) in enumerate(links):
            deps = components[src].depends_on(out, graph) if src == dst else set()
            if src == dst and (deps is None or inp in deps):
                after[j].add(i)             # link j reads an output that link i's input feeds
    order: list[int] = []
    ready = [j for j in range(len(links)) if not after[j]]
    while ready:
        i = ready.pop(0)
        order.append(i)
        for j in range(len(links)):
            if i in after[j]:
                after[j].discard(i)
                if not after[j] and j not in order and j not in ready:
                    ready.append(j)
    if len(order) != len(links):
        raise ValueError(f"an algebraic loop in the {graph} graph: OMSimulator would solve it "
                         f"with its loop solver, which this reproduction does not")
    return [links[i] for i in order]


def transfer(components: dict[str, Component], order: list[Link]) -> None:
    """``input := output`` for every link, in ``order`` (one getReal, one setReal each)."""
    for src, out, dst, inp in order:
        a, b = components[src], components[dst]
        assert a.types[out] == b.types[inp] == "Real", (src, out, dst, inp)
        b.fmu.setReal([b.vr[inp]], a.fmu.getReal([a.vr[out]]))


def run(fmus: dict[str, Path], parameters: dict[str, dict[str, Any]], links: list[Link],
        start: float, stop: float, step: float, record: list[tuple[str, str]],
        workdir: Path) -> tuple[np.ndarray, np.ndarray]:
    """The system run as OMSimulator's ``oms-ma`` master runs it: ``(times, values)`` with one
    row per communication point (the start included) and one column per ``record`` entry
    ``(instance, output)``. Each FMU is extracted into ``workdir/<instance>``."""
    components = {n: Component.load(n, fmus[n], workdir) for n in sorted(fmus)}  # std::map order
    init_order = transfer_order(components, links, "initialization")
    event_order = transfer_order(components, links, "event")
    for name, c in components.items():
        c.fmu.instantiate(loggingOn=False)
        for var, value in parameters.get(name, {}).items():
            c.set(var, value)
        c.fmu.setupExperiment(tolerance=TOLERANCE, startTime=start)
        c.fmu.enterInitializationMode()
    transfer(components, init_order)
    for c in components.values():
        c.fmu.exitInitializationMode()

    def sample() -> list[float]:
        return [components[i].fmu.getReal([components[i].vr[v]])[0] for i, v in record]

    transfer(components, event_order)     # stepUntil: "set input derivatives"
    t, times, rows = start, [start], [sample()]
    try:
        while t < stop:
            t_next = min(t + step, stop)
            for c in components.values():
                c.fmu.doStep(currentCommunicationPoint=t, communicationStepSize=t_next - t)
            t = t_next
            transfer(components, event_order)
            times.append(t)
            rows.append(sample())
    finally:
        for c in components.values():
            c.fmu.terminate()
            c.fmu.freeInstance()
    return np.array(times), np.array(rows)
