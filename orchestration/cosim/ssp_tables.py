"""The SSP against its FMUs, then as the tables a TOML scenario gives (the SSP importer's stage 2).

:func:`check_against_fmus`: every declared connector matches its FMU variable (kind, type,
unit), parameter and connection units match (no unit conversion). :func:`tables`: the
``connections``, ``[simulation]``, ``[instances.*]``, ``[[timetable]]`` and ``[recording]``
tables :func:`orchestration.cosim.loader.from_tables` validates, with the documented defaults
for what an SSP may leave out (``docs/ssp.md``), each said in a warning: the base step from
``osp:FixedStepAlgorithm``, else the smallest ``DefaultExperiment stepSize`` of the FMUs, else
:data:`DEFAULT_BASE_STEP`; the algorithm from our annotation, else Gauss-Seidel when it gives an
order and Jacobi otherwise (:data:`DEFAULT_ALGORITHM`).
"""
from __future__ import annotations

import math
from typing import Any

from .interface import InterfaceError, fmu_interface
from .scenario import Overrides
from .ssp import ssp_type
from .ssp_reader import SspReader, first_child, nearest, read_double

DEFAULT_BASE_STEP = 0.001
#: Algorithm when the SSD gives neither an algorithm nor an order.
DEFAULT_ALGORITHM = "jacobi"


def same_unit(reader: SspReader, a: str, b: str) -> bool:
    """Units equal by name or definition; an empty unit is unknown (never in conflict)."""
    if not a or not b or a == b:
        return True
    return a in reader.units and b in reader.units and reader.units[a] == reader.units[b]

def check_against_fmus(reader: SspReader) -> None:
    """Connectors, parameter units and connection units against the FMUs' variables."""
    for comp in reader.components.values():
        if not comp.path.is_file():
            continue        # the loader reports the missing FMU
        try:
            comp.iface = fmu_interface(comp.path)
        except InterfaceError:
            continue        # and the unreadable one
        variables = comp.iface.variables
        for c in comp.connectors.values():
            var = variables.get(c.name)
            if var is None:
                reader.problem(c.where, f"component '{comp.name}': connector '{c.name}': the "
                                      f"FMU ({comp.iface.model_name}) has no such variable"
                                      f"{nearest(c.name, variables)}")
                continue
            if c.kind != var.causality:
                reader.problem(c.where, f"component '{comp.name}': connector '{c.name}' of "
                                      f"kind '{c.kind}' is an {var.causality} of the FMU")
            if c.type is not None and c.type != ssp_type(var.type):
                reader.problem(c.where, f"component '{comp.name}': connector '{c.name}' is "
                                      f"{c.type}, the FMU's variable is {var.type}")
            if not same_unit(reader, c.unit, var.unit):
                reader.problem(c.where, f"component '{comp.name}': connector '{c.name}' in "
                                      f"'{c.unit}', the FMU's variable in '{var.unit}': unit "
                                      f"conversion is not supported")
        for name, (_, unit, where) in reader.parameters[comp.name].items():
            var = variables.get(name)
            if var is not None and not same_unit(reader, unit, var.unit):
                reader.problem(where, f"parameter '{name}' of component '{comp.name}' in "
                                    f"'{unit}', the FMU's variable in '{var.unit}': unit "
                                    f"conversion is not supported")
    for where, text, a, ca, b, cb in reader.pending_units:
        ua = ca.unit or (a.iface.variables[ca.name].unit if a.iface and ca.name in
                         a.iface.variables else "")
        ub = cb.unit or (b.iface.variables[cb.name].unit if b.iface and cb.name in
                         b.iface.variables else "")
        if not same_unit(reader, ua, ub):
            reader.problem(where, f"connection '{text}': from '{ua}' to '{ub}': unit "
                                f"conversion is not supported (make the units equal, or set "
                                f"suppressUnitConversion=\"true\" to pass values unchanged)")

def default_base_step(reader: SspReader) -> tuple[float, str]:
    """The smallest DefaultExperiment stepSize of the FMUs, else :data:`DEFAULT_BASE_STEP`."""
    from fmpy import read_model_description  # deferred: fmpy (0.1 s), for SSP files only

    steps = []
    for comp in reader.components.values():
        if comp.iface is None:
            continue
        try:
            de = read_model_description(str(comp.path), validate=False).defaultExperiment
            step = read_double(de.stepSize) if de is not None else None
        except Exception:   # noqa: BLE001 - read once already; any failure: no hint
            step = None
        if step is not None and step > 0.0 and math.isfinite(step):
            steps.append((step, comp.name))
    if steps:
        step, name = min(steps)
        return step, (f"the smallest DefaultExperiment stepSize of the FMUs (component "
                      f"'{name}')")
    return DEFAULT_BASE_STEP, "the default"

def tables(reader: SspReader, root: Any, overrides: Overrides) -> dict[str, Any]:
    """The loader's tables of the SSD read into ``reader`` (``root``: its root element).

    The defaults are warned about unless ``overrides`` gives them.
    """
    sim = dict(reader.simulation)
    where = reader.places[("simulation", "time")]
    if "base_step" not in sim and overrides.base_step is None:
        sim["base_step"], why = default_base_step(reader)
        reader.warn(where, f"no base step in the file (osp:FixedStepAlgorithm baseStepSize): "
                         f"{sim['base_step']} s, {why}")
    if "algorithm" not in sim and overrides.algorithm is None:
        sim["algorithm"] = "gauss-seidel" if "order" in sim else DEFAULT_ALGORITHM
        if "order" not in sim:
            reader.warn(where, f"no algorithm in the file (bcs:Scenario algorithm): "
                             f"{DEFAULT_ALGORITHM}")
    instances = {}
    for name, comp in reader.components.items():
        entry: dict[str, Any] = {"fmu": comp.path.as_posix()}
        if comp.step is not None:
            entry["step"] = comp.step
        params = {k: v for k, (v, _, _) in reader.parameters[name].items()}
        if params:
            entry["parameters"] = params
        instances[name] = entry
    raw: dict[str, Any] = {"connections": reader.connections, "simulation": sim,
                           "instances": instances}
    title = reader.title if reader.ours is not None and reader.title is not None \
        else root.get("name")
    if title:
        raw["title"] = title
    description = root.get("description") or first_child(root, "ssd", "System").get("description")
    if description:
        raw["description"] = description
    if reader.ours is not None:
        if reader.timetables:
            raw["timetable"] = reader.timetables
        if reader.recording_table is not None:
            raw["recording"] = reader.recording_table
    return raw
