"""Reading and validating a scenario file: every problem found, reported at once.

:func:`load_scenario` (a TOML or SSP file) and :func:`from_tables` (a scenario's tables from any
front end: the TOML reader, the SSP importer, :class:`orchestration.api.System`) turn a scenario
into a :class:`~orchestration.cosim.scenario.Scenario`. Each instance's ``fmu`` is resolved (a path
is read; a model name goes to the :class:`~orchestration.cosim.resolver.Resolver`) and its model
description read (nothing is instantiated), then the simulation settings, parameter bindings,
connections, time tables, recording and Gauss-Seidel order are checked against the variables.
Values given to inputs (bound in ``parameters`` or by a time table) are checked against the input's
range: for the resolver's models by the resolver's rule (this project: the range declared on the
block's signal, the one the FMU declares as min/max and checks), for other FMUs the model
description's min/max. Problems are collected, not raised one by one: the
:class:`~orchestration.cosim.scenario.ScenarioError` lists them all, each naming the file and line
of the value it is about (for an overlay, the overlay's or its base's:
:mod:`orchestration.cosim.overlay`), the instance and the variable, with the nearest known names
when a name is unknown. Inputs left unconnected are warnings (they keep their start values).

Every value is checked once, by one rule: parameters by the resolver's rules for its models (this
project's blocks are constructed, so their own set-up checks run at load time: the estimator's
ESO and RK4 stability, the inertia), or the model description's min/max;
bound inputs and time-table values against the input's range; times, steps and intervals finite.
One cause gives one problem: a bad base step is not reported again by the checks that depend on
it, and an input whose bound value was refused is not also called unconnected. A run of more
than :data:`~orchestration.cosim.scenario.MAX_STEPS` base steps needs ``Overrides.force``.

Its stages, each a module: the structure (:mod:`orchestration.cosim.structure`: keys, types,
overrides, settings), the resolution (:mod:`orchestration.cosim.resolution`: interfaces), the
semantics (:mod:`orchestration.cosim.semantics`, over the pure checks of
:mod:`orchestration.cosim.checks`), all reporting into one
:class:`~orchestration.cosim.problems.Problems`.
"""
from __future__ import annotations

import copy
from pathlib import Path

from .overlay import Origins
from .problems import Problems
from .resolution import Resolution
from .resolver import Resolver, default_resolver
from .scenario import BACKENDS, Instance, Overrides, Scenario, Simulation
from .semantics import Semantics, bound_inputs
from .structure import TOP_KEYS, apply_overrides, check_keys, instance_entries, simulation_settings
from .swaps import apply_instance_changes, titled


def from_tables(raw: dict, path: Path, text: str, overrides: Overrides, *,
                resolver: Resolver | None = None, backend: str = "fmu",
                build: bool = True, origins: Origins | None = None) -> Scenario:
    """Apply ``overrides`` to ``raw`` and validate.

    ``raw`` is a scenario's tables, as TOML reads them (the SSP importer and
    :class:`orchestration.api.System` build the same tables). ``path`` names the file in every
    problem and is the folder of relative FMU paths; ``text`` is the file's content (kept in the
    metadata); ``resolver`` resolves model names (default:
    :func:`orchestration.cosim.resolver.default_resolver`) and is kept on the scenario; ``origins``
    gives the file and line of each value (:func:`orchestration.cosim.overlay.read_tables`), named
    in the problems (without it, every problem names ``path``).
    """
    if backend not in BACKENDS:
        raise ValueError(f"unknown backend {backend!r}; expected one of {', '.join(BACKENDS)}")
    if resolver is None:
        resolver = default_resolver()
    report = Problems(path, origins)
    raw = copy.deepcopy(raw)
    changes = apply_instance_changes(report, raw, overrides)
    apply_overrides(report, raw, overrides)
    check_keys(report, raw, TOP_KEYS, "top level", ())

    # 1. structure: the tables' keys and types
    start, stop, base, algorithm, order_raw, n_steps = simulation_settings(report, raw,
                                                                           overrides.force)
    raw_instances, entries = instance_entries(report, raw)
    # 2. resolution: every instance's interface (its FMU, built if allowed, or its block)
    resolution = Resolution(report, path, resolver, backend, build)
    resolved = resolution.interfaces(entries)
    # 3. semantics: values, connections, tables, recording, order, against the interfaces;
    # instances whose FMU could not be resolved are reported once: links to them are skipped
    checks = Semantics(report, resolver, resolution.models, set(raw_instances) - set(resolved))
    instances: dict[str, Instance] = {}
    for name, (iface, fmu_file) in resolved.items():
        entry = raw_instances[name]
        step, ratio = checks.step(name, entry, base)
        params = checks.parameters(name, iface, entry.get("parameters", {}))
        instances[name] = Instance(name, entries[name], step, ratio, params, iface, fmu_file)
    checks.long_steps(instances, start, stop, n_steps)
    driven = bound_inputs(instances)
    connections = checks.connections(raw.get("connections"), instances, driven)
    timetables = checks.timetables(raw.get("timetable"), instances, driven)
    recording = checks.recording(raw.get("recording"), instances, base)
    order = checks.order(order_raw, instances)
    checks.unconnected(instances, driven)
    for w in resolver.warnings(instances, timetables, driven):
        checks.resolver_warning(w, raw_instances)
    if report.problems:
        raise report.error()
    sim = Simulation(start, stop, base, algorithm, order, n_steps)
    title = raw.get("title", "")
    description = raw.get("description", "")
    return Scenario(simulation=sim, instances=instances, connections=connections,
                    timetables=timetables, recording=recording, path=path, text=text,
                    title=titled(title if isinstance(title, str) else "", changes),
                    description=description if isinstance(description, str) else "",
                    backend=backend, warnings=report.warnings, resolver=resolver,
                    changes=changes)
