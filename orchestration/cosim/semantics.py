"""Stage 3 of the loader, the semantics: values, connections, tables, recording, order.

Checked against the interfaces the resolution gave (:mod:`orchestration.cosim.resolution`):
parameters by the resolver's rules for its models, or the model description's min/max; bound
inputs and time-table values against the input's range; connections element by element
(:func:`~orchestration.cosim.checks.connection_problems`), each input driven once; the recorded
signals and the Gauss-Seidel order; inputs left unconnected are warnings. One cause gives one
problem: an instance whose FMU did not resolve is not reported again by the links to it, and an
input whose bound value was refused is not also called unconnected.
"""
from __future__ import annotations

import re
from collections.abc import Sequence
from typing import Any

from .checks import (
    connection_problems,
    endpoint_error,
    is_finite_number,
    order_problems,
    range_problem,
    table_problems,
    type_problem,
    typed_value,
    unconnected_warnings,
    whole_ratio,
)
from .endpoints import Endpoint, WiringError, parse_connection, parse_endpoint
from .interface import Interface, Variable
from .messages import short
from .names import near, suggest
from .problems import Problems
from .resolver import Resolver
from .scenario import Connection, Instance, Recording, TimeTable
from .structure import RECORDING_KEYS, TABLE_KEYS, check_keys
from .toml_text import KeyPath

_ORDER = ("simulation", "order")


#: Keys of an instance's table mistaken for parameters, and the option that changes each.
_INSTANCE_KEY_OPTIONS = {"fmu": ("its model", "--use"), "step": ("its communication step",
                                                                 "--step")}


def _instance_key_hint(name: str, key: str, value: Any) -> str:
    """For ``fmu`` or ``step`` given as a parameter: which option (or key) changes it."""
    if key not in _INSTANCE_KEY_OPTIONS:
        return ""
    what, option = _INSTANCE_KEY_OPTIONS[key]
    return (f": '{key}' is not a parameter but {what}, a key of [instances.{name}]: give it "
            f"with {option} {name}={value} (in a file: {key} = ... in [instances.{name}])")


class Semantics:
    """Checks the resolved instances and their links, reporting into ``report``.

    Parameters
    ----------
    report : Problems
    resolver : Resolver
        Its rules check the values given to its models.
    models : sequence of str
        The resolver's model names.
    unresolved : set of str
        Instances already reported as unusable (their FMU did not resolve): links to them are
        not reported again.
    """

    def __init__(self, report: Problems, resolver: Resolver, models: Sequence[str],
                 unresolved: set[str]):
        self.report = report
        self.problem, self.warn = report.problem, report.warn
        self.resolver = resolver
        self.models = tuple(models)
        self.unresolved = unresolved
        #: inputs whose bound value or connection was refused (not reported again as
        #: unconnected)
        self.refused: set[tuple[str, str]] = set()
        #: instance names used but not defined -> the cause the problems naming them follow from
        self.unknown: dict[str, str] = {}
        #: unknown instance name -> the hint naming the nearest instances
        self.hints: dict[str, str] = {}

    def check_keys(self, table: Any, allowed: Sequence[str], where: str, at: KeyPath) -> bool:
        """:func:`orchestration.cosim.structure.check_keys` into this pass's report."""
        return check_keys(self.report, table, allowed, where, at)

    def step(self, name: str, entry: dict, base: float | None) -> tuple[float, int]:
        """The instance's step and its ratio to the base step, or the base step after a problem."""
        if "step" not in entry or base is None:
            return (base or 0.0), 1
        step = entry["step"]
        if not is_finite_number(step) or not step > 0.0:
            self.problem(f"instance '{name}': step = {short(step)} s must be a finite number > 0",
                         ("instances", name, "step"))
            return base, 1
        k = whole_ratio(float(step), base)
        if k is None:
            self.problem(f"instance '{name}': step {short(step)} s is not a whole multiple of "
                         f"the base step {short(base)} s", ("instances", name, "step"))
            return base, 1
        return float(step), k

    def long_steps(self, instances: dict[str, Instance], start: float, stop: float,
                   n_steps: int) -> None:
        """Warn of every instance whose step is longer than the run (it steps once, shortened)."""
        for name, inst in instances.items():
            if n_steps > 0 and inst.ratio > n_steps:
                self.warn(f"instance '{name}': step {short(inst.step)} s is longer than the run "
                          f"({short(stop - start)} s, from {short(start)} s to {short(stop)} s): "
                          f"it steps once, by {short(stop - start)} s; expected a step of at "
                          f"most the run's length", ("instances", name, "step"))

    def parameters(self, name: str, iface: Interface, raw: Any) -> dict[str, Any]:
        """The instance's parameters and start values, typed; those refused are reported."""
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
                                 f"got {short(value)}", at + (key,))
                    continue
                pairs = [(iface.variables[e], v) for e, v in zip(elems, value, strict=False)]
            else:
                self.problem(f"instance '{name}': unknown parameter '{key}' (model "
                             f"'{iface.model_name}'){_instance_key_hint(name, key, value)}"
                             f"{suggest(key, settable)}", at + (key,))
                continue
            for var, v in pairs:
                typed = self.value(name, iface, var, v, own_rules, at + (key,))
                if typed is not None:
                    out[var.name] = typed
        self.block_parameters(name, iface, out, list(raw))
        return out

    def value(self, name: str, iface: Interface, var: Variable, v: Any,
              own_rules: bool, at: KeyPath) -> Any:
        """``v`` typed for parameter or input ``var`` of instance ``name``, or None.

        None after reporting why it cannot be given. An input's range is checked here; a parameter
        of the resolver's models by its rules afterwards, of other models by its min and max.
        """
        if var.causality not in ("parameter", "input"):
            self.problem(f"instance '{name}': '{var.name}' is an {var.causality}, not a "
                         f"parameter or input; it cannot be given a value", at)
            return None
        if var.variability == "constant":
            self.problem(f"instance '{name}': '{var.name}' is a constant", at)
            return None
        typed = typed_value(var, v)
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
        """The problem text if ``value`` is outside the range of input ``var`` of instance ``name``.

        The resolver's rule for its models (the block's declared range, the same rule and wording as
        the FMU's), else the model description's min/max. None if inside.
        """
        if iface.model_name in self.models:
            return self.resolver.input_range_problem(f"instance '{name}'", iface.model_name,
                                                     var.name, value)
        problem = range_problem(var, value)
        return f"instance '{name}': {problem}" if problem else None

    def block_parameters(self, name: str, iface: Interface, values: dict[str, Any],
                         keys: list[str]) -> None:
        """For the resolver's models: the values checked by the model's own parameter rules.

        The rules are ranges, choices and set-up checks, as the FMU would check them at
        initialisation. A problem is placed at the first parameter of ``keys`` (as written) it
        names, else at the instance's parameters.
        """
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
        """The variables an endpoint (parsed, or its text) names, or None after reporting why not.

        The report is placed at ``at``, where the endpoint is written.
        """
        if isinstance(ep, str):
            try:
                ep = parse_endpoint(ep)
            except ValueError as e:    # WiringError, or int() of an index of > 4300 digits
                self.problem(f"{where}: {endpoint_error(e)}", at)
                return None
        inst = instances.get(ep.instance)
        if inst is None and ep.instance in self.unresolved:
            return None
        if inst is None:
            self.unknown_instance(ep.instance, instances, where, at)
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

    def unknown_instance(self, name: str, instances: dict[str, Instance], where: str,
                         at: KeyPath) -> None:
        """Report that ``where`` (written at ``at``) names an undefined instance ``name``.

        Every such problem follows from one cause, the unknown instance.
        """
        if name not in self.unknown:
            self.unknown[name] = f"the unknown instance '{name}'"
            self.hints[name] = suggest(name, instances)
        self.problem(f"{where}: unknown instance '{name}'{self.hints[name]}", at,
                     cause=self.unknown[name])

    def connections(self, raw: Any, instances: dict[str, Instance],
                    driven: dict[tuple[str, str], str]) -> list[Connection]:
        """The connections, each source registered in ``driven``; the bad ones reported."""
        if raw is None:
            return []
        if not isinstance(raw, list) or not all(isinstance(c, str) for c in raw):
            self.problem("connections must be a list of strings like 'a.y -> b.u'",
                         ("connections",))
            return []
        out = []
        # a connection written again (the same endpoints): one problem with the count
        repeats: dict[str, list[int]] = {}
        for i, text in enumerate(raw):
            where, at = f"connection '{text}'", ("connections", i)
            try:
                src_ep, dst_ep = parse_connection(text)
            except ValueError as e:    # WiringError, or int() of an index of > 4300 digits
                self.problem(f"{where}: {endpoint_error(e)}", at)
                continue
            key = f"{src_ep} -> {dst_ep}"
            if key in repeats:
                repeats[key].append(i)
                continue
            repeats[key] = []
            src = self.endpoint(src_ep, instances, where, at)
            dst = self.endpoint(dst_ep, instances, where, at)
            if src is None or dst is None:
                # the destination is not unconnected by choice: not warned about again
                if dst is not None:
                    self.refused.update((dst[0], v.name) for v in dst[1])
                continue
            (s_inst, s_vars), (d_inst, d_vars) = src, dst
            problems = connection_problems(src, dst, str(src_ep), str(dst_ep))
            for p in problems:
                self.problem(f"{where}: {p}", at)
            if problems:
                self.refused.update((d_inst, v.name) for v in d_vars)
                continue
            # the elements of one connection that already have a source: one cause
            cause = f"{where} to inputs that already have a source" if len(d_vars) > 1 else None
            ok = True
            for dv in d_vars:
                if not self.drive(driven, d_inst, dv.name, where, at, cause):
                    ok = False
            if ok:
                out.append(Connection(s_inst, tuple(v.name for v in s_vars), d_inst,
                                      tuple(v.name for v in d_vars), text))
        self.repeated_connections(repeats)
        return out

    def repeated_connections(self, repeats: dict[str, list[int]]) -> None:
        """One problem per connection written more than once, with the count of the repeats.

        Parameters
        ----------
        repeats : dict
            ``"a.y -> b.u"`` -> the indices in ``connections`` of its repeats (after the first).
        """
        for key, again in repeats.items():
            if again:
                self.problem(f"connection '{key}' is written {len(again) + 1} times (the "
                             f"first repeat here); an input has one source: write it once",
                             ("connections", again[0]))

    def drive(self, driven: dict[tuple[str, str], str], inst: str, var: str, by: str,
              at: KeyPath, cause: str | None = None) -> bool:
        """Register ``by`` (written at ``at``) as the source of input ``inst.var``.

        False if it already has one (a problem that follows from ``cause``, if given).
        """
        key = (inst, var)
        if key in driven:
            self.problem(f"input '{inst}.{var}' has two sources: {driven[key]} and {by}", at,
                         cause=cause)
            return False
        driven[key] = by
        return True

    def timetables(self, raw: Any, instances: dict[str, Instance],
                   driven: dict[tuple[str, str], str]) -> list[TimeTable]:
        """The time tables, each target registered in ``driven``; the bad ones reported."""
        if raw is None:
            return []
        if not isinstance(raw, list):
            self.problem("[[timetable]] must be an array of tables", ("timetable",))
            return []
        out = []
        for i, entry in enumerate(raw):
            where, at = f"[[timetable]] #{i + 1}", ("timetable", i)
            if not self.check_keys(entry, TABLE_KEYS, where, at):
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
        """Whether every value of a time table is in the range of input ``v``.

        Reports the first that is not (one problem per table).
        """
        for i, (t, x) in enumerate(zip(times, values, strict=False)):
            problem = self.input_range_problem(inst.name, inst.interface, v, float(x))
            if problem:
                self.problem(f"{where}: value at t = {short(t)} s: {problem}", at + (i,))
                return False
        return True

    def recording(self, raw: Any, instances: dict[str, Instance], base: float | None) -> Recording:
        """The recording (signals and interval); the bad signals and interval reported."""
        known_base = base is not None     # else already reported: no check against it
        base = base or 1.0
        if raw is None:
            raw = {}
        at = ("recording",)
        if not self.check_keys(raw, RECORDING_KEYS, "[recording]", at):
            raw = {}
        interval = raw.get("interval", base)
        ratio = 1
        if not is_finite_number(interval) or not interval > 0.0:
            self.problem(f"[recording]: interval = {short(interval)} s must be a finite number > 0",
                         at + ("interval",))
            interval = base
        elif known_base:
            k = whole_ratio(float(interval), base)
            if k is None:
                self.problem(f"[recording]: interval {short(interval)} s is not a whole "
                             f"multiple of the base step {short(base)} s", at + ("interval",))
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
        """The (instance, variable) pairs a recorded signal names; [] after reporting why not.

        A whole instance's Real outputs, or the Real outputs and inputs of an endpoint.
        """
        where = f"[recording] signal '{text}'"
        if "." not in text and "[" not in text:
            inst = instances.get(text.strip())
            if inst is None and text.strip() not in self.unresolved:
                self.unknown_instance(text.strip(), instances, where, at)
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
        """The Gauss-Seidel order as written, or None when none is given or it is reported."""
        if raw is None:
            return None
        if not isinstance(raw, list) or not all(isinstance(n, str) for n in raw):
            self.problem("[simulation]: order must be a list of instance names", _ORDER)
            return None
        problems = order_problems(raw, list(instances), self.unresolved)
        for p in problems:
            named = [n for n in self.unknown if p.startswith(f"order names unknown instance '{n}'")]
            self.problem(f"[simulation]: {p}", _ORDER,
                         cause=self.unknown[named[0]] if named else None)
        if problems or any(n in self.unresolved for n in raw):
            return None
        return tuple(raw)

    def resolver_warning(self, text: str, raw_instances: dict[str, Any]) -> None:
        """Warn ``text`` (one of the resolver's warnings) at the value it is about.

        That is the first parameter of the instance it names (``"instance 'plant': mass ..."``)
        that it mentions, else that instance, else the file.
        """
        m = re.match(r"instance '(\w+)'", text)
        entry = raw_instances.get(m.group(1)) if m else None
        at: KeyPath = ()
        if m and isinstance(entry, dict):
            at = ("instances", m.group(1))
            params = entry.get("parameters")
            named = [k for k in params if re.search(rf"\b{re.escape(k)}\b", text)] \
                if isinstance(params, dict) else []
            at = at + ("parameters", named[0]) if named else at
        self.warn(text, at)

    def unconnected(self, instances: dict[str, Instance],
                    driven: dict[tuple[str, str], str]) -> None:
        """Warn about the inputs of each instance that nothing drives."""
        skips: dict[str, set[str]] = {}
        for n, v in set(driven) | self.refused:
            skips.setdefault(n, set()).add(v)
        # an instance whose name is near one used but not defined is unconnected because of
        # that name: its warnings follow from the (first such) unknown instance
        meant: dict[str, str] = {}
        for unknown, because in self.unknown.items():
            for n in near(unknown, instances):
                meant.setdefault(n, because)
        for inst in instances.values():
            skip = skips.get(inst.name, set())
            cause = meant.get(inst.name)
            for w in unconnected_warnings(inst.name, inst.interface, skip):
                self.warn(w, ("instances", inst.name), cause=cause)


def bound_inputs(instances: dict[str, Instance]) -> dict[tuple[str, str], str]:
    """(instance, input) -> how it is driven, for the inputs bound in ``parameters``."""
    return {(inst.name, var): f"the value {short(value)} bound in its parameters"
            for inst in instances.values() for var, value in inst.parameters.items()
            if inst.interface.variables[var].causality == "input"}
