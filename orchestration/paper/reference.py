"""The monolithic reference of a scenario: the same ``components``, one closed loop, no FMI.

:func:`reference_loop` builds a :class:`orchestration.paper.closed_loop.ClosedLoop` from a validated
scenario: each instance's block from its model name (``components.catalog.block_class``) with
its parameters (``components.parameters.with_overrides``, element-wise FMI names accepted), the
scenario's connections element by element, its held time tables, and the inputs bound to fixed
values in the file as constant tables. :func:`run_reference` integrates it and returns the
scenario's recorded signals under the same column names as the master's CSV.

Co-simulation holds every input over a communication step h (zero-order hold); the reference
evaluates all outputs at every RK4 stage. The difference is O(h): halving the step halves it.
"""
from __future__ import annotations

from typing import Any

import numpy as np

from components.catalog import block_class
from components.parameters import with_overrides

from .closed_loop import ClosedLoop


def reference_loop(sc: Any) -> ClosedLoop:
    """The closed loop of a validated :class:`orchestration.cosim.scenario.Scenario`.

    Raises
    ------
    ValueError
        For a linearly interpolated time table (the reference holds its tables).
    """
    blocks = {}
    tables: dict[str, list[tuple[float, float]]] = {}
    for name, inst in sc.instances.items():
        cls = block_class(inst.model_name)
        iface = inst.interface
        params = {k: v for k, v in inst.parameters.items()
                  if iface.variables[k].causality != "input"}
        for k, v in inst.parameters.items():
            if iface.variables[k].causality == "input":
                tables[f"{name}.{k}"] = [(sc.simulation.start, float(v))]
        blocks[name] = cls(with_overrides(cls.Params, params, f"{name} ({inst.model_name})"))
    for tt in sc.timetables:
        if tt.interpolation != "hold":
            raise ValueError(f"reference: time table of '{tt.target}.{tt.variable}' is "
                             f"interpolated '{tt.interpolation}'; the monolithic reference "
                             f"supports 'hold' only")
        tables[f"{tt.target}.{tt.variable}"] = list(zip(tt.times, tt.values))
    links = [f"{c.src}.{s} -> {c.dst}.{d}" for c in sc.connections
             for s, d in zip(c.src_vars, c.dst_vars)]
    return ClosedLoop(blocks, links, tables)


def run_reference(sc: Any, step: float | None = None, interval: float | None = None
                  ) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Integrate the reference of ``sc`` from its start to its stop time.

    Parameters
    ----------
    sc : Scenario
    step : float, optional
        RK4 step, s (default the scenario's base step).
    interval : float, optional
        Output interval, s (default the scenario's recording interval).

    Returns
    -------
    time, signals
        ``signals`` by the recording's column names (``plant.state[9]``). A recorded input is
        the output that drives it, or its time table, or its bound value.
    """
    sim = sc.simulation
    step = step or sim.base_step
    interval = interval or sc.recording.interval
    loop = reference_loop(sc)
    sources = sc.sources()
    tables = {(t.target, t.variable): t for t in sc.timetables}
    record: list[str] = []
    columns: dict[str, str | None] = {}
    for inst, var in sc.recording.signals:
        v = sc.instances[inst].interface.variables[var]
        if v.causality == "output":
            src = (inst, var)
        elif (inst, var) in sources:
            src = sources[(inst, var)]
        else:
            src = None
        if src is not None:
            name = f"{src[0]}.{src[1]}"
            record.append(name)
            columns[f"{inst}.{var}"] = name
        else:
            columns[f"{inst}.{var}"] = None
    out = loop.run(sim.stop, step, record=list(dict.fromkeys(record)), interval=interval,
                   start_time=sim.start)
    t = np.asarray(out["time"], float)
    signals = {}
    for col, src_name in columns.items():
        if src_name is not None:
            signals[col] = np.asarray(out[src_name], float)
            continue
        inst, var = col.split(".", 1)
        if (inst, var) in tables:
            signals[col] = np.array([tables[(inst, var)].value(x) for x in t])
        else:
            v = sc.instances[inst].interface.variables[var]
            signals[col] = np.full(t.shape, float(sc.instances[inst].parameters.get(var, v.start)))
    return t, signals
