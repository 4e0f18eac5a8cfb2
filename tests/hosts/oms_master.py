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

FMI 3.0 FMUs (``ComponentFMU3CS.cpp``) go through the same master with ``fmi3`` calls:
``fmi3EnterInitializationMode`` with the tolerance *not* defined, ``fmi3DoStep`` from ``t``
to ``t_next``, ``fmi3Get/SetFloat64``. One difference is not reproduced here: its FMI 3.0
model-description reader (``Values::parseModelDescriptionFmi3``) looks for ``InitialUnknowns``
elements, the FMI 2.0 name, where FMI 3.0 has ``<InitialUnknown>``; it reads none, so every
initial unknown depends on every input, the initialisation graph has an algebraic loop ("Alg.
loop (size 33/325)" for the default loop) and its KINSOL solver iterates it. This reproduction
passes the initialisation values on in the order of the declared ``InitialUnknown``
dependencies instead (the order it uses for FMI 2.0); ``test_omsimulator3.py`` measures that
both give the same trajectory.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave

#: ``(source instance, output, destination instance, input)``
Link = tuple[str, str, str, str]

#: The relative tolerance OMSimulator's command line gives the system (``--tolerance``).
TOLERANCE = 1e-4
#: The variable types a connection passes as a double: FMI 2.0 ``Real``, FMI 3.0 ``Float64``.
REALS = ("Real", "Float64")


@dataclass
class Component:
    """One FMU instance with its value references and its dependency tables."""

    name: str
    md: Any
    fmu: Any
    vr: dict[str, int] = field(default_factory=dict)
    types: dict[str, str] = field(default_factory=dict)

    @classmethod
    def load(cls, name: str, path: Path, workdir: Path) -> Component:
        md = read_model_description(str(path))
        unzipped = extract(str(path), str(workdir / name))
        slave = FMU3Slave if md.fmiVersion.startswith("3.") else FMU2Slave
        fmu = slave(guid=md.guid, unzipDirectory=unzipped,
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
        return cls(name, md, fmu, {v.name: v.valueReference for v in md.modelVariables},
                   {v.name: v.type for v in md.modelVariables})

    @property
    def fmi3(self) -> bool:
        """Whether this is an FMI 3.0 FMU (``fmi3`` calls, FMI 3.0 type names)."""
        return isinstance(self.fmu, FMU3Slave)

    def get_real(self, name: str) -> float:
        """The value of the Real (FMI 2.0) or Float64 (FMI 3.0) variable ``name``."""
        get = self.fmu.getFloat64 if self.fmi3 else self.fmu.getReal
        return get([self.vr[name]])[0]

    def set_real(self, name: str, value: float) -> None:
        """Set the Real (FMI 2.0) or Float64 (FMI 3.0) variable ``name``."""
        put = self.fmu.setFloat64 if self.fmi3 else self.fmu.setReal
        put([self.vr[name]], [value])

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
        if self.fmi3:
            if kind.startswith("Float"):
                getattr(self.fmu, f"set{kind}")(vr, [float(value)])
            elif kind == "Enumeration":
                self.fmu.setInt64(vr, [int(value)])
            elif "Int" in kind:
                getattr(self.fmu, f"set{kind}")(vr, [int(value)])
            elif kind == "Boolean":
                self.fmu.setBoolean(vr, [bool(value)])
            else:
                self.fmu.setString(vr, [str(value)])
        elif kind == "Real":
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
        assert a.types[out] in REALS and b.types[inp] in REALS, (src, out, dst, inp)
        b.set_real(inp, a.get_real(out))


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
        if c.fmi3:      # toleranceDefined = fmi3False, stopTimeDefined = fmi3False
            c.fmu.enterInitializationMode(tolerance=None, startTime=start)
        else:
            c.fmu.setupExperiment(tolerance=TOLERANCE, startTime=start)
            c.fmu.enterInitializationMode()
    transfer(components, init_order)
    for c in components.values():
        c.fmu.exitInitializationMode()

    def sample() -> list[float]:
        return [components[i].get_real(v) for i, v in record]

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
