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
"""
from __future__ import annotations

import copy
import math
import re
import sys

if sys.version_info >= (3, 11):
    import tomllib
else:                        # Python 3.10 (pyproject installs tomli there)
    import tomli as tomllib
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from .endpoints import Endpoint, WiringError, parse_connection, parse_endpoint
from .interface import Interface, InterfaceError, Variable, fmu_interface
from .names import suggest
from .overlay import OVERLAY_KEYS, Origins
from .resolver import Resolver, default_resolver
from .scenario import (
    ALGORITHMS,
    BACKENDS,
    INTERPOLATIONS,
    MAX_STEPS,
    Connection,
    Instance,
    Overrides,
    Recording,
    Scenario,
    ScenarioError,
    Simulation,
    TimeTable,
    is_fmu_path,
)
from .toml_text import KeyPath

#: Stage 1, the structure: the keys each table of a scenario may hold.
_TABLES = {
    "top level": ("title", "description", "connections", "simulation", "instances", "timetable",
                  "recording"),
    "[simulation]": ("start", "stop", "base_step", "algorithm", "order"),
    "[instances.NAME]": ("fmu", "step", "parameters", "description"),
    "[[timetable]]": ("target", "times", "values", "interpolation"),
    "[recording]": ("interval", "signals"),
}
#: The numbers of [simulation] and their defaults (None: required).
_SIM_NUMBERS = {"start": 0.0, "stop": None, "base_step": None}
_TOP_KEYS = _TABLES["top level"]
_SIM_KEYS = _TABLES["[simulation]"]
_INSTANCE_KEYS = _TABLES["[instances.NAME]"]
_TABLE_KEYS = _TABLES["[[timetable]]"]
_RECORDING_KEYS = _TABLES["[recording]"]
_NAME = re.compile(r"^[A-Za-z_]\w*$")
_ORDER = ("simulation", "order")
#: Range of an FMI 2.0 Integer (fmi2Integer is a C int).
_INT_MIN, _INT_MAX = -2 ** 31, 2 ** 31 - 1


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _whole_ratio(step: float, base: float) -> int | None:
    """``step / base`` if it is a whole number >= 1 (to 1e-9 relative), else None."""
    ratio = step / base
    if not math.isfinite(ratio):
        return None
    k = int(round(ratio))
    if k >= 1 and abs(k * base - step) <= 1e-9 * max(step, base):
        return k
    return None


def _parse_value(text: str) -> Any:
    """A ``--set`` value: TOML syntax (``1.5``, ``true``, ``[1, 2]``, ``"s"``) or a bare string."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text.strip()


class _Loader:
    """One pass over a scenario: collects problems and warnings."""

    def __init__(self, path: Path, resolver: Resolver, backend: str, build: bool,
                 origins: Origins | None = None):
        self.path = path
        #: where each value was written (the file and line a problem names; a copy: the
        #: overrides change it)
        self.origins = Origins(str(path), origins.places if origins is not None else None)
        self.resolver = resolver
        self.models = tuple(resolver.models())
        self.backend = backend
        self.build = build
        self.problems: list[str] = []
        self.warnings: list[str] = []
        #: instances already reported as unusable (their FMU did not resolve)
        self.unresolved: set[str] = set()
        #: inputs whose bound value was refused (not reported again as unconnected)
        self.refused: set[tuple[str, str]] = set()
        #: FMU file -> its interface, each read once
        self._read: dict[Path, Interface] = {}

    def problem(self, text: str, at: KeyPath = ()) -> None:
        """Report ``text`` at the place that wrote the value at ``at`` (its path in the tables)."""
        self.problems.append(f"{self.origins.of(at)}: {text}")

    def warn(self, text: str, at: KeyPath = ()) -> None:
        self.warnings.append(f"{self.origins.of(at)}: {text}")

    def check_keys(self, table: Any, allowed: Iterable[str], where: str, at: KeyPath) -> bool:
        if not isinstance(table, dict):
            self.problem(f"{where} must be a table, got {table!r}", at)
            return False
        allowed = list(allowed)
        for key in table:
            if key not in allowed:
                hint = suggest(key, allowed)
                if where != "top level" and key in _TOP_KEYS + OVERLAY_KEYS:
                    hint += (" (top-level keys such as 'connections' must come before the first "
                             "[table] of the file)")
                self.problem(f"{where}: unknown key '{key}'{hint}", at + (key,))
        return True

    # -- overrides -------------------------------------------------------------------------------
    def apply_overrides(self, raw: dict, ov: Overrides) -> None:
        sim = raw.setdefault("simulation", {})
        if not isinstance(sim, dict):
            return
        for key, value in (("start", ov.start), ("stop", ov.stop), ("base_step", ov.base_step),
                           ("algorithm", ov.algorithm), ("order", ov.order)):
            if value is not None:
                sim[key] = value
                self.origins.given(("simulation", key))
        instances = raw.get("instances")
        for item in ov.set:
            key, eq, text = item.partition("=")
            inst, dot, param = key.strip().partition(".")
            if not eq or not dot or not inst or not param:
                self.problem(f"--set '{item}': expected instance.parameter=value")
                continue
            if not isinstance(instances, dict) or inst not in instances:
                known = instances if isinstance(instances, dict) else []
                self.problem(f"--set '{item}': unknown instance '{inst}'{suggest(inst, known)}")
                continue
            entry = instances[inst]
            if isinstance(entry, dict):
                params = entry.setdefault("parameters", {})
                if isinstance(params, dict):
                    params[param] = _parse_value(text)
                    self.origins.given(("instances", inst, "parameters", param))

    # -- simulation ------------------------------------------------------------------------------
    def number(self, table: dict, key: str, where: str, at: KeyPath,
               default: float | None = None) -> float | None:
        if key not in table:
            if default is None:
                self.problem(f"{where}: '{key}' is missing", at)
            return default
        v = table[key]
        if not _is_number(v) or not math.isfinite(v):
            self.problem(f"{where}: '{key}' = {v!r} must be a finite number", at + (key,))
            return default
        return float(v)

    def simulation(self, raw: dict, force: bool) -> tuple[Any, ...]:
        """``(start, stop, base_step, algorithm, order as written, n_steps)``; a number that
        is not usable is None (reported)."""
        sim = raw.get("simulation", {})
        at = ("simulation",)
        if not self.check_keys(sim, _SIM_KEYS, "[simulation]", at):
            sim = {}
        start, stop, base = (self.number(sim, key, "[simulation]", at, default)
                             for key, default in _SIM_NUMBERS.items())
        algorithm = sim.get("algorithm", "gauss-seidel")
        if algorithm not in ALGORITHMS:
            self.problem(f"[simulation]: unknown algorithm {algorithm!r}; expected one of "
                         f"{', '.join(ALGORITHMS)}{suggest(str(algorithm), ALGORITHMS)}",
                         at + ("algorithm",))
        if base is not None and not base > 0.0:
            self.problem(f"[simulation]: base_step = {base} s must be > 0", at + ("base_step",))
            base = None
        n_steps = 0
        if start is not None and stop is not None and not stop > start:
            self.problem(f"[simulation]: stop time {stop} s is not after the start time "
                         f"{start} s", at + ("stop",))
        elif start is not None and stop is not None and base is not None:
            n_steps, problem = step_count(start, stop, base, force)
            if problem:
                self.problem(f"[simulation]: {problem}", at)
        return start, stop, base, algorithm, sim.get("order"), n_steps

    def instance_entries(self, raw: dict) -> tuple[dict[str, Any], dict[str, str]]:
        """The ``[instances]`` tables as written, and name -> ``fmu`` of the well-formed ones."""
        raw_instances = raw.get("instances")
        if not isinstance(raw_instances, dict) or not raw_instances:
            self.problem("no instances: add [instances.NAME] tables with an 'fmu' each",
                         ("instances",))
            raw_instances = {}
        entries: dict[str, str] = {}
        for name, entry in raw_instances.items():
            if not _NAME.match(name):
                self.problem(f"instance name '{name}' must be an identifier (letters, digits, _)",
                             ("instances", name))
                continue
            if not self.check_keys(entry, _INSTANCE_KEYS, f"[instances.{name}]",
                                   ("instances", name)):
                continue
            fmu = entry.get("fmu")
            if not isinstance(fmu, str) or not fmu:
                self.problem(f"instance '{name}': 'fmu' (a model name or a path to a .fmu) is "
                             f"missing", ("instances", name, "fmu"))
                continue
            entries[name] = fmu
        return raw_instances, entries

    # -- instances and their FMUs ----------------------------------------------------------------
    def interfaces(self, entries: dict[str, str]) -> dict[str, tuple[Interface, Path | None]]:
        """Resolve every instance's ``fmu`` to an interface (and FMU path): a path is read, a
        model name goes to the resolver (its FMU, built if allowed, or in-process its block)."""
        model_names = sorted({f for f in entries.values()
                              if not is_fmu_path(f) and f in self.models})
        built: dict[str, Path] = {}
        if self.backend == "fmu" and model_names:
            built, problems = self.resolver.fmus(model_names, self.build)
            for p in problems:
                self.problem(p)
        out: dict[str, tuple[Interface, Path | None]] = {}
        for name, fmu in entries.items():
            got = self.by_path(name, fmu) if is_fmu_path(fmu) else self.by_model(name, fmu, built)
            if got is not None:
                out[name] = got
        return out

    def read_fmu(self, p: Path, name: str) -> Interface | None:
        """The interface of FMU file ``p`` (read once), or None after reporting why not."""
        if p in self._read:
            return self._read[p]
        if not p.is_file():
            self.problem(f"instance '{name}': FMU file {p} not found", _fmu_key(name))
            return None
        try:
            self._read[p] = fmu_interface(p)
        except InterfaceError as e:
            self.problem(f"instance '{name}': {e}", _fmu_key(name))
            return None
        return self._read[p]

    def by_path(self, name: str, fmu: str) -> tuple[Interface, Path | None] | None:
        """``fmu = "path/to/X.fmu"``: the file (relative to the scenario's folder)."""
        p = (self.path.parent / fmu).resolve()
        iface = self.read_fmu(p, name)
        if iface is None:
            return None
        if self.backend != "inprocess":
            return iface, p
        if iface.model_name not in self.models:
            self.problem(f"instance '{name}': model '{iface.model_name}' of {p} is not a model of "
                         f"this project; the in-process backend runs only "
                         f"{', '.join(self.models) or 'the models of a resolver'}",
                         _fmu_key(name))
            return None
        return self.resolver.block_interface(iface.model_name), None

    def by_model(self, name: str, fmu: str,
                 built: dict[str, Path]) -> tuple[Interface, Path | None] | None:
        """``fmu = "ModelName"``: the resolver's FMU (``built``) or block, or an FMU of that
        name the resolver finds."""
        if fmu in self.models:
            if self.backend == "inprocess":
                return self.resolver.block_interface(fmu), None
            iface = self.read_fmu(built[fmu], name) if fmu in built else None
            return (iface, built[fmu]) if iface is not None else None
        found = self.resolver.find_fmu(fmu) if self.backend == "fmu" else None
        if found is not None:
            iface = self.read_fmu(found, name)
            return (iface, found) if iface is not None else None
        self.problem(f"instance '{name}': fmu = '{fmu}' is neither a path to a .fmu file nor a "
                     f"model of this project{suggest(fmu, self.models)}", _fmu_key(name))
        return None

    def step(self, name: str, entry: dict, base: float | None) -> tuple[float, int]:
        if "step" not in entry or base is None:
            return (base or 0.0), 1
        step = entry["step"]
        if not _is_number(step) or not math.isfinite(step) or not step > 0.0:
            self.problem(f"instance '{name}': step = {step!r} s must be a finite number > 0",
                         ("instances", name, "step"))
            return base, 1
        k = _whole_ratio(float(step), base)
        if k is None:
            self.problem(f"instance '{name}': step {step} s is not a whole multiple of the base "
                         f"step {base} s", ("instances", name, "step"))
            return base, 1
        return float(step), k

    def parameters(self, name: str, iface: Interface, raw: Any) -> dict[str, Any]:
        at = ("instances", name, "parameters")
        if not isinstance(raw, dict):
            self.problem(f"instance '{name}': parameters must be a table, got {raw!r}", at)
            return {}
        settable = [n for n in iface.names()
                    if all(iface.variables[e].causality in ("parameter", "input")
                           for e in iface.vector(n) or ())]
        own_rules = iface.model_name in self.models
        out: dict[str, Any] = {}
        for key, value in raw.items():
            if key in iface.variables:
                pairs = [(iface.variables[key], value)]
            elif key in iface.vectors:
                elems = iface.vectors[key]
                if not isinstance(value, list) or len(value) != len(elems):
                    self.problem(f"instance '{name}': parameter '{key}' is a vector of "
                                 f"{len(elems)} elements; expected a list of {len(elems)} values, "
                                 f"got {value!r}", at + (key,))
                    continue
                pairs = [(iface.variables[e], v) for e, v in zip(elems, value, strict=False)]
            else:
                self.problem(f"instance '{name}': unknown parameter '{key}' (model "
                             f"'{iface.model_name}'){suggest(key, settable)}", at + (key,))
                continue
            for var, v in pairs:
                typed = self.value(name, iface, var, v, own_rules, at + (key,))
                if typed is not None:
                    out[var.name] = typed
        self.block_parameters(name, iface, out, list(raw))
        return out

    def value(self, name: str, iface: Interface, var: Variable, v: Any,
              own_rules: bool, at: KeyPath) -> Any:
        """``v`` typed for parameter or input ``var`` of instance ``name``, or None after
        reporting why it cannot be given (an input's range is checked here; a parameter of the
        resolver's models by its rules afterwards, of other models by its min and max)."""
        if var.causality not in ("parameter", "input"):
            self.problem(f"instance '{name}': '{var.name}' is an {var.causality}, not a "
                         f"parameter or input; it cannot be given a value", at)
            return None
        if var.variability == "constant":
            self.problem(f"instance '{name}': '{var.name}' is a constant", at)
            return None
        typed = _typed(var, v)
        problem = None
        if typed is None:
            problem = f"instance '{name}': {type_problem(var, v)}"
        elif var.causality == "input" and var.type == "Real":
            problem = self.input_range_problem(name, iface, var, typed)
        elif not own_rules and range_problem(var, typed):
            # the resolver's models: their parameters are checked by their own rules afterwards
            self.problem(f"instance '{name}': {range_problem(var, typed)}", at)
            return None
        if problem:
            self.problem(problem, at)
            self.refused.add((name, var.name))
            return None
        return typed

    def input_range_problem(self, name: str, iface: Interface, var: Variable,
                            value: float) -> str | None:
        """The problem text if ``value`` is outside the range of input ``var`` of instance
        ``name``: the resolver's rule for its models (the block's declared range, the same rule
        and wording as the FMU's), else the model description's min/max. None if inside."""
        if iface.model_name in self.models:
            return self.resolver.input_range_problem(f"instance '{name}'", iface.model_name,
                                                     var.name, value)
        problem = range_problem(var, value)
        return f"instance '{name}': {problem}" if problem else None

    def block_parameters(self, name: str, iface: Interface, values: dict[str, Any],
                         keys: list[str]) -> None:
        """For the resolver's models: the values checked by the model's own parameter rules
        (ranges, choices, set-up checks), as the FMU would check them at initialisation. A
        problem is placed at the first parameter of ``keys`` (as written) it names, else at the
        instance's parameters."""
        if iface.model_name not in self.models:
            return
        params = {k: v for k, v in values.items() if iface.variables[k].causality == "parameter"}
        at = ("instances", name, "parameters")
        for p in self.resolver.parameter_problems(f"instance '{name}'", iface.model_name, params):
            named = [k for k in keys if f"'{k}'" in p or f"'{k}[" in p]
            self.problem(p, at + (named[0],) if named else at)

    # -- endpoints -------------------------------------------------------------------------------
    def endpoint(self, ep: Endpoint | str, instances: dict[str, Instance],
                 where: str, at: KeyPath) -> tuple[str, list[Variable]] | None:
        """The variables an endpoint (parsed, or its text) names, or None after reporting why
        not (at ``at``, where it is written)."""
        if isinstance(ep, str):
            try:
                ep = parse_endpoint(ep)
            except ValueError as e:    # WiringError, or int() of an index of > 4300 digits
                self.problem(f"{where}: {_endpoint_error(e)}", at)
                return None
        inst = instances.get(ep.instance)
        if inst is None and ep.instance in self.unresolved:
            return None
        if inst is None:
            self.problem(f"{where}: unknown instance '{ep.instance}'"
                         f"{suggest(ep.instance, instances)}", at)
            return None
        iface = inst.interface
        elems = iface.vector(ep.variable)
        if elems is None:
            single = f"{ep.variable}[{ep.first}]"
            if ep.first is not None and ep.last in (None, ep.first) and single in iface.variables:
                return ep.instance, [iface.variables[single]]
            self.problem(f"{where}: instance '{ep.instance}' (model '{iface.model_name}') has no "
                         f"variable '{ep.variable}'{suggest(ep.variable, iface.names())}", at)
            return None
        if ep.first is not None:
            if elems == [ep.variable]:
                self.problem(f"{where}: '{ep.instance}.{ep.variable}' is a scalar; it has no "
                             f"elements [{ep.first}]", at)
                return None
            try:
                elems = [elems[i] for i in ep.indices(len(elems))]
            except WiringError:
                self.problem(f"{where}: '{ep}': elements outside 1..{len(elems)} of "
                             f"'{ep.instance}.{ep.variable}'", at)
                return None
        return ep.instance, [iface.variables[e] for e in elems]

    def connections(self, raw: Any, instances: dict[str, Instance],
                    driven: dict[tuple[str, str], str]) -> list[Connection]:
        if raw is None:
            return []
        if not isinstance(raw, list) or not all(isinstance(c, str) for c in raw):
            self.problem("connections must be a list of strings like 'a.y -> b.u'",
                         ("connections",))
            return []
        out = []
        for i, text in enumerate(raw):
            where, at = f"connection '{text}'", ("connections", i)
            try:
                src_ep, dst_ep = parse_connection(text)
            except ValueError as e:    # WiringError, or int() of an index of > 4300 digits
                self.problem(f"{where}: {_endpoint_error(e)}", at)
                continue
            src = self.endpoint(src_ep, instances, where, at)
            dst = self.endpoint(dst_ep, instances, where, at)
            if src is None or dst is None:
                continue
            (s_inst, s_vars), (d_inst, d_vars) = src, dst
            problems = connection_problems(src, dst, str(src_ep), str(dst_ep))
            for p in problems:
                self.problem(f"{where}: {p}", at)
            if problems:
                continue
            ok = True
            for dv in d_vars:
                if not self.drive(driven, d_inst, dv.name, where, at):
                    ok = False
            if ok:
                out.append(Connection(s_inst, tuple(v.name for v in s_vars), d_inst,
                                      tuple(v.name for v in d_vars), text))
        return out

    def drive(self, driven: dict[tuple[str, str], str], inst: str, var: str, by: str,
              at: KeyPath) -> bool:
        """Register ``by`` (written at ``at``) as the source of input ``inst.var``; False if it
        already has one."""
        key = (inst, var)
        if key in driven:
            self.problem(f"input '{inst}.{var}' has two sources: {driven[key]} and {by}", at)
            return False
        driven[key] = by
        return True

    def timetables(self, raw: Any, instances: dict[str, Instance],
                   driven: dict[tuple[str, str], str]) -> list[TimeTable]:
        if raw is None:
            return []
        if not isinstance(raw, list):
            self.problem("[[timetable]] must be an array of tables", ("timetable",))
            return []
        out = []
        for i, entry in enumerate(raw):
            where, at = f"[[timetable]] #{i + 1}", ("timetable", i)
            if not self.check_keys(entry, _TABLE_KEYS, where, at):
                continue
            target = entry.get("target")
            if not isinstance(target, str):
                self.problem(f"{where}: 'target' must be a string like 'plant.mass'",
                             at + ("target",))
                continue
            where = f"time table of '{target}'"
            times, values = entry.get("times"), entry.get("values")
            interp = entry.get("interpolation", "hold")
            problems = table_problems(times, values, interp)
            for p in problems:
                self.problem(f"{where}: {p}", at)
            good = not problems
            found = self.table_target(target, instances, where, at + ("target",))
            if found is None:
                continue
            inst, v = found
            if good:
                good = self.table_values_fit(where, instances[inst], v, times, values,
                                             at + ("values",))
            if not good:
                self.refused.add((inst, v.name))
            if good and self.drive(driven, inst, v.name, where, at):
                out.append(TimeTable(inst, v.name, tuple(float(t) for t in times),
                                     tuple(float(x) for x in values), interp))
        return out

    def table_target(self, target: str, instances: dict[str, Instance],
                     where: str, at: KeyPath) -> tuple[str, Variable] | None:
        """The scalar Real input a time table drives, or None after reporting why not."""
        res = self.endpoint(target, instances, where, at)
        if res is None:
            return None
        inst, vars_ = res
        if len(vars_) != 1:
            self.problem(f"{where}: the target must be one scalar input; '{target}' has "
                         f"{len(vars_)} elements", at)
            return None
        v = vars_[0]
        if v.causality != "input" or v.type != "Real":
            self.problem(f"{where}: '{inst}.{v.name}' is a {v.type} {v.causality}; a time "
                         f"table drives a Real input", at)
            return None
        return inst, v

    def table_values_fit(self, where: str, inst: Instance, v: Variable, times: list,
                         values: list, at: KeyPath) -> bool:
        """Whether every value of a time table is in the range of input ``v``; reports the
        first that is not (one problem per table)."""
        for i, (t, x) in enumerate(zip(times, values, strict=False)):
            problem = self.input_range_problem(inst.name, inst.interface, v, float(x))
            if problem:
                self.problem(f"{where}: value at t = {t!r} s: {problem}", at + (i,))
                return False
        return True

    def recording(self, raw: Any, instances: dict[str, Instance], base: float | None) -> Recording:
        known_base = base is not None     # else already reported: no check against it
        base = base or 1.0
        if raw is None:
            raw = {}
        at = ("recording",)
        if not self.check_keys(raw, _RECORDING_KEYS, "[recording]", at):
            raw = {}
        interval = raw.get("interval", base)
        ratio = 1
        if not _is_number(interval) or not math.isfinite(interval) or not interval > 0.0:
            self.problem(f"[recording]: interval = {interval!r} s must be a finite number > 0",
                         at + ("interval",))
            interval = base
        elif known_base:
            k = _whole_ratio(float(interval), base)
            if k is None:
                self.problem(f"[recording]: interval {interval} s is not a whole multiple of the "
                             f"base step {base} s", at + ("interval",))
            else:
                ratio = k
        signals = raw.get("signals")
        if signals is None:
            signals = list(instances)
        if not isinstance(signals, list) or not all(isinstance(s, str) for s in signals):
            self.problem("[recording]: signals must be a list of strings like 'plant.state'",
                         at + ("signals",))
            signals = []
        out: list[tuple[str, str]] = []
        for i, text in enumerate(signals):
            out += self.signal(text, instances, at + ("signals", i))
        unique = list(dict.fromkeys(out))
        return Recording(tuple(unique), float(interval), ratio)

    def signal(self, text: str, instances: dict[str, Instance],
               at: KeyPath) -> list[tuple[str, str]]:
        """The (instance, variable) pairs a recorded signal names: a whole instance's Real
        outputs, or the Real outputs and inputs of an endpoint; [] after reporting why not."""
        where = f"[recording] signal '{text}'"
        if "." not in text and "[" not in text:
            inst = instances.get(text.strip())
            if inst is None and text.strip() not in self.unresolved:
                self.problem(f"{where}: unknown instance '{text}'{suggest(text, instances)}", at)
            if inst is None:
                return []
            return [(inst.name, v.name) for v in inst.interface.of_causality("output")
                    if v.type == "Real"]
        res = self.endpoint(text, instances, where, at)
        if res is None:
            return []
        inst_name, vars_ = res
        bad = [v for v in vars_ if v.type != "Real" or v.causality not in ("output", "input")]
        if bad:
            self.problem(f"{where}: '{inst_name}.{bad[0].name}' is a {bad[0].type} "
                         f"{bad[0].causality}; the master records Real outputs and inputs", at)
            return []
        return [(inst_name, v.name) for v in vars_]

    def order(self, raw: Any, instances: dict[str, Instance]) -> tuple[str, ...] | None:
        if raw is None:
            return None
        if not isinstance(raw, list) or not all(isinstance(n, str) for n in raw):
            self.problem("[simulation]: order must be a list of instance names", _ORDER)
            return None
        problems = order_problems(raw, list(instances), self.unresolved)
        for p in problems:
            self.problem(f"[simulation]: {p}", _ORDER)
        if problems or any(n in self.unresolved for n in raw):
            return None
        return tuple(raw)

    def unconnected(self, instances: dict[str, Instance],
                    driven: dict[tuple[str, str], str]) -> None:
        for inst in instances.values():
            skip = {v for (n, v) in set(driven) | self.refused if n == inst.name}
            for w in unconnected_warnings(inst.name, inst.interface, skip):
                self.warn(w, ("instances", inst.name))


def bound_inputs(instances: dict[str, Instance]) -> dict[tuple[str, str], str]:
    """(instance, input) -> how it is driven, for the inputs bound in ``parameters``."""
    return {(inst.name, var): f"the value {value!r} bound in its parameters"
            for inst in instances.values() for var, value in inst.parameters.items()
            if inst.interface.variables[var].causality == "input"}


# -- semantic checks: pure functions returning the problems (libcosim's is_valid_connection) ------
def connection_problems(src: tuple[str, list[Variable]], dst: tuple[str, list[Variable]],
                        src_text: str, dst_text: str) -> list[str]:
    """Why output elements ``src`` (instance, variables) cannot feed input elements ``dst``
    pairwise: causalities, element counts, types (Real only). Empty if they can."""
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
    """Why ``times`` and ``values`` (s, as written) with ``interpolation`` are not a time table:
    non-empty lists of finite numbers, as many of each, times not decreasing."""
    out = []
    if (not isinstance(times, list) or not isinstance(values, list) or not times
            or not all(_is_number(v) for v in times + values)):
        out.append("'times' and 'values' must be non-empty lists of numbers")
    elif not all(math.isfinite(v) for v in times + values):
        bad = next(v for v in times + values if not math.isfinite(v))
        which = "times" if any(not math.isfinite(v) for v in times) else "values"
        out.append(f"{which} must be finite numbers; got {bad!r}")
    elif len(times) != len(values):
        out.append(f"{len(times)} times for {len(values)} values")
    elif any(b < a for a, b in zip(times, times[1:], strict=False)):
        out.append("'times' must not decrease")
    if interpolation not in INTERPOLATIONS:
        out.append(f"interpolation {interpolation!r}; expected one of {', '.join(INTERPOLATIONS)}")
    return out


def order_problems(order: list[str], instances: list[str], unresolved: set[str]) -> list[str]:
    """Why ``order`` is not a Gauss-Seidel order of ``instances`` (each once; ``unresolved``
    instances are already reported and neither required nor refused)."""
    out = [f"order names unknown instance '{n}'{suggest(n, instances)}"
           for n in order if n not in unresolved and n not in instances]
    dup = sorted({n for n in order if order.count(n) > 1})
    if dup:
        out.append(f"order lists {', '.join(dup)} more than once")
    missing = [n for n in instances if n not in order and n not in unresolved]
    if missing:
        out.append(f"order must list every instance; missing {', '.join(missing)}")
    return out


def range_problem(var: Variable, value: float) -> str:
    """Why ``value`` is outside the min and max the model description gives ``var`` ("" if
    inside)."""
    if var.min is not None and value < var.min or var.max is not None and value > var.max:
        lo = "-inf" if var.min is None else var.min
        hi = "inf" if var.max is None else var.max
        return (f"{var.causality} '{var.name}' = {value!r} is outside [{lo}, {hi}] (its min and "
                f"max in the model)")
    return ""


def type_problem(var: Variable, value: Any) -> str:
    """Why ``value`` is not a value of ``var``'s type (when :func:`_typed` refuses it)."""
    kind = f"a {var.type} value"
    if _is_number(value) and var.type == "Real":
        kind = "a finite Real value"
    elif isinstance(value, int) and var.type in ("Integer", "Enumeration"):
        kind = f"an Integer value in [{_INT_MIN}, {_INT_MAX}] (FMI 2.0's C int)"
    return f"{var.causality} '{var.name}' is {var.type}; {value!r} is not {kind}"


def unconnected_warnings(name: str, iface: Interface, driven: set[str]) -> list[str]:
    """A warning for every input of instance ``name`` not in ``driven`` (no source, no bound
    value): whole vectors once, with their start values."""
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
        starts = tuple(iface.variables[e].start for e in elems)
        out.append(f"instance '{name}': input '{base}' is not connected; it stays at its start "
                   f"values {starts}")
        reported.update(elems)
    out += [f"instance '{name}': input '{v.name}' is not connected; it stays at its start value "
            f"{v.start}" for v in free if v.name not in reported]
    return out


def _endpoint_error(e: ValueError) -> str:
    """The text of a parse error of an endpoint."""
    if isinstance(e, WiringError):
        return str(e)
    return f"an element index is not a usable number ({e})"


def _fmu_key(name: str) -> KeyPath:
    return ("instances", name, "fmu")


def _typed(var: Variable, v: Any) -> Any:
    """``v`` converted to the variable's type, or None if it is not a value of that type."""
    t = var.type
    if t == "Real":
        return float(v) if _is_number(v) and math.isfinite(v) else None
    if t in ("Integer", "Enumeration"):
        if isinstance(v, bool):
            return None
        if isinstance(v, float) and v.is_integer():
            v = int(v)
        if isinstance(v, int) and _INT_MIN <= v <= _INT_MAX:
            return v
        return None
    if t == "Boolean":
        return v if isinstance(v, bool) else None
    if t == "String":
        return v if isinstance(v, str) else None
    return None


def step_count(start: float, stop: float, base: float, force: bool = False) -> tuple[int, str]:
    """The number of base steps from ``start`` to ``stop`` (s, ``stop > start``, ``base > 0``)
    and the problem with it ("" if none): not finite, not a whole number of steps, or more than
    :data:`~orchestration.cosim.scenario.MAX_STEPS` without ``force``."""
    span = stop - start
    steps = span / base
    if not math.isfinite(span) or not math.isfinite(steps):
        return 0, (f"(stop - start) / base_step = ({stop} - {start}) s / {base} s is not a "
                   f"finite number of steps")
    n_steps = int(round(steps))
    if abs(n_steps * base - span) > 1e-9 * span:
        return n_steps, (f"stop - start = {span} s is not a whole multiple of the base step "
                         f"{base} s")
    if n_steps > MAX_STEPS and not force:
        return n_steps, (f"{n_steps:.4g} base steps ({span:.6g} s at {base:g} s); a run of more "
                         f"than {MAX_STEPS:.0e} base steps needs --force (at 5,000 steps/s it "
                         f"takes about {n_steps / 5000 / 3600:.3g} hours)")
    return n_steps, ""


def from_tables(raw: dict, path: Path, text: str, overrides: Overrides, *,
                resolver: Resolver | None = None, backend: str = "fmu",
                build: bool = True, origins: Origins | None = None) -> Scenario:
    """Apply ``overrides`` to ``raw`` (a scenario's tables, as TOML reads them; the SSP importer
    and :class:`orchestration.api.System` build the same tables) and validate. ``path`` names
    the file in every problem and is the folder of relative FMU paths; ``text`` is the file's
    content (kept in the metadata); ``resolver`` resolves model names (default:
    :func:`orchestration.cosim.resolver.default_resolver`) and is kept on the scenario; ``origins``
    gives the file and line of each value (:func:`orchestration.cosim.overlay.read_tables`), named
    in the problems (without it, every problem names ``path``)."""
    if backend not in BACKENDS:
        raise ValueError(f"unknown backend {backend!r}; expected one of {', '.join(BACKENDS)}")
    if resolver is None:
        resolver = default_resolver()
    ld = _Loader(path, resolver, backend, build, origins)
    raw = copy.deepcopy(raw)
    ld.apply_overrides(raw, overrides)
    ld.check_keys(raw, _TOP_KEYS, "top level", ())

    # 1. structure: the tables' keys and types
    start, stop, base, algorithm, order_raw, n_steps = ld.simulation(raw, overrides.force)
    raw_instances, entries = ld.instance_entries(raw)
    # 2. resolution: every instance's interface (its FMU, built if allowed, or its block)
    resolved = ld.interfaces(entries)
    # instances whose FMU could not be resolved are reported once: links to them are skipped
    ld.unresolved = set(raw_instances) - set(resolved)
    # 3. semantics: values, connections, tables, recording, order, against the interfaces
    instances: dict[str, Instance] = {}
    for name, (iface, fmu_file) in resolved.items():
        entry = raw_instances[name]
        step, ratio = ld.step(name, entry, base)
        params = ld.parameters(name, iface, entry.get("parameters", {}))
        instances[name] = Instance(name, entries[name], step, ratio, params, iface, fmu_file)
    driven = bound_inputs(instances)
    connections = ld.connections(raw.get("connections"), instances, driven)
    timetables = ld.timetables(raw.get("timetable"), instances, driven)
    recording = ld.recording(raw.get("recording"), instances, base)
    order = ld.order(order_raw, instances)
    ld.unconnected(instances, driven)
    for w in resolver.warnings(instances, timetables, driven):
        ld.warn(w)
    if ld.problems:
        raise ScenarioError(ld.problems, ld.warnings)
    sim = Simulation(start, stop, base, algorithm, order, n_steps)
    title = raw.get("title", "")
    description = raw.get("description", "")
    return Scenario(simulation=sim, instances=instances, connections=connections,
                    timetables=timetables, recording=recording, path=path, text=text,
                    title=title if isinstance(title, str) else "",
                    description=description if isinstance(description, str) else "",
                    backend=backend, warnings=ld.warnings, resolver=resolver)
