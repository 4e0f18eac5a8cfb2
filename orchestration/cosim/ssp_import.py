"""Reading an SSP 1.0 system (ours or anyone's) into the scenario the TOML loader produces.

:func:`load_ssp` reads an ``.ssp`` archive (extracted into a temporary folder that lives as long
as the scenario, :attr:`Scenario.workdir <orchestration.cosim.scenario.Scenario.workdir>`) or an
``.ssd`` with its FMUs beside it, checks it against the official SSP 1.0 schema, and turns it into
the tables a TOML scenario file gives (``connections``, ``[simulation]``, ``[instances.*]``,
``[[timetable]]``, ``[recording]``), which :func:`orchestration.cosim.loader.from_tables` then
validates with every check a TOML file gets. Each SSP connection becomes one element-wise
connection.

What only an SSP has is checked here: that the file uses nothing this master cannot honour
(signal dictionaries, parameter mappings, nested systems, system connectors, non-FMU components,
connection transformations, unit conversions are each named in a problem), that every connector a
connection names is declared, and that every declared connector matches its FMU variable (kind,
type, unit). Every problem, ours and the loader's, names the file and the line of the element it
comes from (``archive.ssp/SystemStructure.ssd:57: ...``), all reported at once in one
:class:`~orchestration.cosim.scenario.ScenarioError`.

Settings an SSP may leave out get documented defaults (``docs/ssp.md``), each said in a warning:
the base step from ``osp:FixedStepAlgorithm``, else the smallest ``DefaultExperiment stepSize`` of
the FMUs, else :data:`DEFAULT_BASE_STEP`; the algorithm from our annotation, else Gauss-Seidel when
it gives an order and Jacobi otherwise (:data:`DEFAULT_ALGORITHM`); the recording from our
annotation, else every output at the base step (the loader's default).
"""
from __future__ import annotations

import math
import re
import tempfile
import zipfile
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any
from urllib.parse import unquote, urlsplit

from . import ssp
from .interface import Interface, InterfaceError, fmu_interface
from .names import suggest
from .scenario import Origin as Where  # a place in the SSP: the file as the user knows it, a line
from .scenario import Overrides, ScenarioError

#: Base step when neither the SSD nor any FMU's DefaultExperiment gives one, s.
DEFAULT_BASE_STEP = 0.001
#: Algorithm when the SSD gives neither an algorithm nor an order.
DEFAULT_ALGORITHM = "jacobi"
_NAME = re.compile(r"^[A-Za-z_]\w*$")
_TRANSFORMATIONS = ("LinearTransformation", "BooleanMappingTransformation",
                    "IntegerMappingTransformation", "EnumerationMappingTransformation")
_SCENARIO_ATTRS = ("version", "title", "algorithm", "order")
_TABLE_ATTRS = ("target", "times", "values", "interpolation")
_RECORDING_ATTRS = ("interval", "signals")


@dataclass
class _Connector:
    name: str
    kind: str
    type: str | None
    unit: str
    where: Where


@dataclass
class _Component:
    name: str
    path: Path
    where: Where
    connectors: dict[str, _Connector] = field(default_factory=dict)
    step: float | None = None
    step_where: Where | None = None
    iface: Interface | None = None


def _local(el: Any) -> str:
    return el.tag.rsplit("}", 1)[-1] if isinstance(el.tag, str) else ""


def _children(el: Any, prefix: str | None = None, name: str | None = None) -> list[Any]:
    """Element children of ``el`` (comments left out), optionally only ``prefix:name``."""
    from lxml import etree

    kids = list(el.iterchildren(etree.Element))
    if prefix is not None and name is not None:
        kids = [k for k in kids if k.tag == ssp.q(prefix, name)]
    return kids


def _child(el: Any, prefix: str, name: str) -> Any:
    kids = _children(el, prefix, name) if el is not None else []
    return kids[0] if kids else None


def _under(el: Any, *steps: str) -> list[Any]:
    """The elements at ``steps`` (``"ssd:Connectors"``, ``"ssd:Connector"``) below ``el``."""
    found = [el] if el is not None else []
    for step in steps:
        prefix, name = step.split(":")
        found = [k for f in found for k in _children(f, prefix, name)]
    return found


def _near(name: str, known: Iterable[str]) -> str:
    """The nearest names only (an SSP's lists are long)."""
    return suggest(name, known, list_known=False)


def _double(text: str | None) -> float | None:
    try:
        v = float(text) if text is not None else None
    except ValueError:
        return None
    return v


class _Reader:
    """One pass over an SSD: the loader's tables, our own problems, where everything came from."""

    def __init__(self, path: Path, ssd: Path, label: str, root_dir: Path, archive: bool):
        self.path = path            # what the user named: the .ssp or the .ssd
        self.ssd = ssd              # the SSD file read
        self.label = label          # how the SSD is named in messages
        self.dir = ssd.parent       # the base of relative URIs
        self.root_dir = root_dir    # an archive's extraction folder (sources must stay inside)
        self.archive = archive
        self.problems: list[tuple[Where, str]] = []
        self.warnings: list[tuple[Where, str]] = []
        #: where each subject of a loader problem comes from (see :meth:`locate`)
        self.places: dict[tuple, Where] = {}
        self.components: dict[str, _Component] = {}
        #: component, parameter name -> (value, unit or "", where)
        self.parameters: dict[str, dict[str, tuple[Any, str, Where]]] = {}
        self.connections: list[str] = []
        self.units: dict[str, tuple] = {}
        #: elements reported as unusable: connections to them are not reported again
        self.skipped: set[str] = set()
        #: connections whose two ends' units are compared once the FMUs are read
        self.pending_units: list[tuple] = []
        self.simulation: dict[str, Any] = {}
        self.ours: Any = None               # our bcs:Scenario element, if any
        self.title: str | None = None
        self.timetables: list[dict] = []
        self.recording_table: dict | None = None

    # -- reporting -------------------------------------------------------------------------------
    def at(self, el: Any, file: str | None = None) -> Where:
        return Where(file or self.label, el.sourceline if el is not None else None)

    def problem(self, where: Where, text: str) -> None:
        self.problems.append((where, text))

    def warn(self, where: Where, text: str) -> None:
        self.warnings.append((where, text))

    def display(self, p: Path) -> str:
        """A file as the user knows it: inside an archive, ``archive.ssp/member``."""
        if self.archive:
            try:
                return f"{self.path}/{p.resolve().relative_to(self.root_dir.resolve()).as_posix()}"
            except ValueError:
                pass
        return str(p)

    def unsupported(self, el: Any, what: str, why: str = "") -> None:
        self.problem(self.at(el), f"{what}: not supported by this importer{why} "
                                  f"(docs/ssp.md lists what is)")

    # -- sources ---------------------------------------------------------------------------------
    def resolve(self, el: Any, uri: str, what: str) -> Path | None:
        """The local file a ``source`` URI names (relative to the SSD), or None after a problem."""
        parts = urlsplit(uri)
        if parts.fragment:
            self.unsupported(el, f"{what} source '{uri}'", " (a fragment: a variant SSD or an "
                                                           "embedded system)")
            return None
        if parts.scheme == "file" and parts.netloc in ("", "localhost"):
            p = Path(unquote(parts.path))
        elif parts.scheme == "" and not parts.netloc:
            # absolute: the loader would read a relative path against the SSD's folder again
            p = (self.dir / unquote(parts.path)).resolve()
        else:
            self.unsupported(el, f"{what} source '{uri}'", f" (URI scheme '{parts.scheme}': "
                                                           f"only files are read)")
            return None
        if self.archive and parts.scheme == "":
            try:
                p.resolve().relative_to(self.root_dir.resolve())
            except ValueError:
                self.problem(self.at(el), f"{what} source '{uri}' points outside the archive")
                return None
        return p

    # -- the SSD ---------------------------------------------------------------------------------
    def read(self, root: Any) -> None:
        system = _child(root, "ssd", "System")
        self.places[("system",)] = self.at(system)
        for unit in _under(root, "ssd:Units", "ssc:Unit"):
            base = _child(unit, "ssc", "BaseUnit")
            attrs = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")
            dims = tuple(int(base.get(a, "0")) for a in attrs) if base is not None else ()
            scale = (float(base.get("factor", "1")), float(base.get("offset", "0"))) \
                if base is not None else ()
            self.units[unit.get("name")] = dims + scale
        self.system(system)
        self.experiment(_child(root, "ssd", "DefaultExperiment"), root)
        # ours is in the system's annotations; files written before 2026-12-24 have it in the
        # SSD's own (which OMSimulator refuses)
        ours = [a for a in _under(system, "ssd:Annotations", "ssc:Annotation")
                + _under(root, "ssd:Annotations", "ssc:Annotation")
                if a.get("type") == ssp.ANNOTATION]
        for a in ours[1:]:
            self.problem(self.at(a), f"a second Annotation of type '{ssp.ANNOTATION}' (one only)")
        if ours:
            self.scenario_annotation(ours[0])

    def system(self, system: Any) -> None:
        if _child(system, "ssd", "Connectors") is not None:
            names = [c.get("name") for c in _children(_child(system, "ssd", "Connectors"))]
            self.unsupported(_child(system, "ssd", "Connectors"),
                             f"the connectors of system '{system.get('name')}' "
                             f"({', '.join(names)})", " (connect the components to each other)")
        if _child(system, "ssd", "SignalDictionaries") is not None:
            self.unsupported(_child(system, "ssd", "SignalDictionaries"),
                             f"the signal dictionaries of system '{system.get('name')}'")
        elements = _child(system, "ssd", "Elements")
        for el in _children(elements) if elements is not None else []:
            kind = _local(el)
            if kind == "Component":
                self.component(el)
                continue
            self.skipped.add(el.get("name", ""))
            if kind == "System":
                self.unsupported(el, f"nested system '{el.get('name')}'",
                                 " (flatten it into one system)")
            else:
                self.unsupported(el, f"{kind} '{el.get('name')}'")
        self.bindings(system, None)
        connections = _child(system, "ssd", "Connections")
        for c in _children(connections) if connections is not None else []:
            self.connection(c)

    def component(self, el: Any) -> None:
        name = el.get("name", "")
        where = self.at(el)
        ctype = el.get("type", ssp.FMU_TYPE)
        if ctype != ssp.FMU_TYPE or el.get("implementation", "any") == "ModelExchange" or \
                not _NAME.match(name) or name in self.components:
            self.skipped.add(name)
        if ctype != ssp.FMU_TYPE:
            self.unsupported(el, f"component '{name}' of type '{ctype}'",
                             f" (components must be FMUs, {ssp.FMU_TYPE})")
            return
        if el.get("implementation", "any") == "ModelExchange":
            self.unsupported(el, f"component '{name}' with implementation 'ModelExchange'",
                             " (the master runs FMUs as co-simulation)")
            return
        if not _NAME.match(name):
            self.problem(where, f"component name '{name}' must be an identifier (letters, digits, "
                                f"_; not starting with a digit): instance names are")
            return
        if name in self.components:
            self.problem(where, f"a second component named '{name}' (first at line "
                                f"{self.components[name].where.line})")
            return
        path = self.resolve(el, el.get("source", ""), f"component '{name}'")
        if path is None:
            self.skipped.add(name)
            return
        comp = _Component(name, path, where)
        self.places[("instance", name)] = where
        for c in _under(el, "ssd:Connectors", "ssd:Connector"):
            self.connector(comp, c)
        for ann in _under(el, "ssd:Annotations", "ssc:Annotation"):
            if ann.get("type") != ssp.OSP_ANNOTATION:
                continue
            hint = _child(ann, "osp", "StepSizeHint")
            if hint is not None:
                value = _double(hint.get("value"))
                if value is None:
                    self.problem(self.at(hint), f"component '{name}': osp:StepSizeHint value "
                                                f"{hint.get('value')!r} is not a number")
                else:
                    comp.step, comp.step_where = value, self.at(hint)
                    self.places[("step", name)] = comp.step_where
        self.components[name] = comp
        self.parameters.setdefault(name, {})
        self.bindings(el, name)

    def connector(self, comp: _Component, el: Any) -> None:
        name, kind = el.get("name", ""), el.get("kind", "")
        types = [k for k in _children(el) if k.tag in {ssp.q("ssc", t) for t in ssp.TYPES}]
        ctype = _local(types[0]) if types else None
        unit = types[0].get("unit", "") if types else ""
        where = self.at(el)
        if name in comp.connectors:
            self.problem(where, f"component '{comp.name}': a second connector '{name}'")
            return
        comp.connectors[name] = _Connector(name, kind, ctype, unit, where)
        self.places[("connector", comp.name, name)] = where

    # -- parameters ------------------------------------------------------------------------------
    def bindings(self, el: Any, component: str | None) -> None:
        """The ParameterBindings of a component (``component``) or of the system (None: names
        are ``component.variable``)."""
        owner = f"component '{component}'" if component else "the system"
        for b in _under(el, "ssd:ParameterBindings", "ssd:ParameterBinding"):
            if b.get("type", ssp.PARAMETER_SET_TYPE) != ssp.PARAMETER_SET_TYPE:
                self.unsupported(b, f"a parameter binding of {owner} of type '{b.get('type')}'",
                                 f" (parameter sets are {ssp.PARAMETER_SET_TYPE})")
                continue
            if _child(b, "ssd", "ParameterMapping") is not None:
                self.unsupported(_child(b, "ssd", "ParameterMapping"),
                                 f"the parameter mapping of a binding of {owner}")
                continue
            if b.get("sourceBase", "SSD") != "SSD":
                self.unsupported(b, f"a parameter binding of {owner} with sourceBase "
                                    f"'{b.get('sourceBase')}'", " (sources relative to the SSD)")
                continue
            values = _child(b, "ssd", "ParameterValues")
            sets: list[tuple[Any, str]] = []
            if b.get("source"):                 # empty or missing: the values are inline
                if values is not None:
                    self.problem(self.at(b), f"a parameter binding of {owner} has both a source "
                                             f"and inline ParameterValues (one or the other)")
                    continue
                sets = self.ssv_file(b, owner)
            elif values is not None:
                sets = [(s, self.label) for s in _children(values)]
                for s in sets:
                    if s[0].tag != ssp.q("ssv", "ParameterSet"):
                        self.unsupported(s[0], f"inline parameter values <{s[0].tag}> of {owner}",
                                         " (an ssv:ParameterSet is expected)")
                        sets = []
                        break
                for s, file in sets:
                    for line, msg in ssp.schema_problems(_standalone(s), "ssv"):
                        self.problem(Where(file, line), f"not a valid SSP 1.0 parameter set: "
                                                        f"{msg}")
            prefix = b.get("prefix", "")
            for pset, file in sets:
                for p in _under(pset, "ssv:Parameters", "ssv:Parameter"):
                    self.parameter(p, prefix + p.get("name", ""), component, file)

    def ssv_file(self, b: Any, owner: str) -> list[tuple[Any, str]]:
        from lxml import etree

        p = self.resolve(b, b.get("source"), f"the parameter binding of {owner}")
        if p is None:
            return []
        shown = self.display(p)
        if not p.is_file():
            self.problem(self.at(b), f"parameter binding of {owner}: source {shown} not found")
            return []
        try:
            tree = etree.parse(str(p), _parser())
        except etree.XMLSyntaxError as e:
            self.problem(Where(shown, e.lineno), f"not well-formed XML: {e.msg}")
            return []
        bad = ssp.schema_problems(tree, "ssv")
        for line, msg in bad:
            self.problem(Where(shown, line), f"not a valid SSP 1.0 parameter set: {msg}")
        return [] if bad else [(tree.getroot(), shown)]

    def parameter(self, el: Any, name: str, component: str | None, file: str) -> None:
        where = Where(file, el.sourceline)
        if component is None:           # a system-level binding: component.variable
            component, dot, name = name.partition(".")
            if not dot or component not in self.components:
                self.problem(where, f"system parameter '{component}{dot}{name}': expected "
                                    f"component.variable with a component of the system"
                                    f"{_near(component, self.components)}")
                return
        values = _children(el)
        kind = _local(values[0]) if values else ""
        text = values[0].get("value") if values else None
        if kind in ("Enumeration", "Binary"):
            self.unsupported(values[0], f"the {kind} value of parameter '{name}' of component "
                                        f"'{component}'", " (Real, Integer, Boolean and String "
                                                          "values are)")
            return
        value: Any
        if kind == "Real":
            value = _double(text)
        elif kind == "Integer":
            value = int(text) if text is not None and re.match(r"^\s*[+-]?\d+\s*$", text) else None
        elif kind == "Boolean":
            value = {"true": True, "1": True, "false": False, "0": False}.get((text or "").strip())
        else:
            value = text
        if value is None:
            self.problem(where, f"parameter '{name}' of component '{component}': {kind} value "
                                f"{text!r} cannot be read")
            return
        unit = values[0].get("unit", "") if kind == "Real" else ""
        self.parameters[component][name] = (value, unit, where)
        self.places[("parameter", component, name)] = where

    # -- connections -----------------------------------------------------------------------------
    def connection(self, el: Any) -> None:
        se, sc_, ee, ec = (el.get(a) for a in ("startElement", "startConnector", "endElement",
                                               "endConnector"))
        what = f"connection {se or '(system)'}.{sc_} - {ee or '(system)'}.{ec}"
        where = self.at(el)
        for t in _TRANSFORMATIONS:
            if _child(el, "ssc", t) is not None:
                self.unsupported(_child(el, "ssc", t), f"{what}: ssc:{t}",
                                 " (the master passes values unchanged)")
                return
        if se is None or ee is None:
            return      # a system connector: reported with the system's connectors
        ends = []
        for elem, conn in ((se, sc_), (ee, ec)):
            comp = self.components.get(elem)
            if comp is None:
                if elem not in self.skipped:
                    self.problem(where, f"{what}: no component '{elem}' in the system"
                                        f"{_near(elem, self.components)}")
                return
            c = comp.connectors.get(conn)
            if c is None:
                self.problem(where, f"{what}: component '{elem}' declares no connector '{conn}' "
                                    f"(a connection needs the connectors of both ends)"
                                    f"{_near(conn, comp.connectors)}")
                return
            ends.append((comp, c))
        (a, ca), (b, cb) = ends
        if ca.kind == "input" and cb.kind == "output":
            (a, ca), (b, cb) = (b, cb), (a, ca)  # start and end do not give the direction
        text = f"{a.name}.{ca.name} -> {b.name}.{cb.name}"
        if el.get("suppressUnitConversion", "false") not in ("true", "1"):
            self.pending_units.append((where, text, a, ca, b, cb))
        self.connections.append(text)
        self.places.setdefault(("connection", text), where)
        self.places[("last connection", text)] = where

    # -- experiment and annotations --------------------------------------------------------------
    def experiment(self, ex: Any, root: Any) -> None:
        self.places[("simulation", "time")] = self.at(ex if ex is not None else root)
        if ex is None:
            return
        for attr, key in (("startTime", "start"), ("stopTime", "stop")):
            if ex.get(attr) is not None:
                self.simulation[key] = float(ex.get(attr))   # xs:double, checked by the schema
        for ann in _under(ex, "ssd:Annotations", "ssc:Annotation"):
            if ann.get("type") != ssp.OSP_ANNOTATION:
                continue
            algo = _child(ann, "osp", "Algorithm")
            fixed = _child(algo, "osp", "FixedStepAlgorithm") if algo is not None else None
            if algo is not None and fixed is None:
                self.unsupported(algo, "an osp:Algorithm other than osp:FixedStepAlgorithm")
            elif fixed is not None:
                value = _double(fixed.get("baseStepSize"))
                if value is None:
                    self.problem(self.at(fixed), f"osp:FixedStepAlgorithm baseStepSize "
                                                 f"{fixed.get('baseStepSize')!r} is not a number")
                else:
                    self.simulation["base_step"] = value
                    self.places[("simulation", "base_step")] = self.at(fixed)

    def attributes(self, el: Any, allowed: tuple[str, ...], what: str) -> None:
        for key in el.attrib:
            if key not in allowed:
                self.problem(self.at(el), f"{what}: unknown attribute '{key}'"
                                          f"{_near(key, allowed)}")

    def numbers(self, el: Any, attr: str, what: str) -> list[float] | None:
        words = (el.get(attr) or "").split()
        values = [_double(w) for w in words]
        if not words or None in values:
            self.problem(self.at(el), f"{what}: {attr} = {el.get(attr)!r} must be a list of "
                                      f"numbers separated by spaces")
            return None
        return values     # type: ignore[return-value]

    def scenario_annotation(self, ann: Any) -> None:
        kids = _children(ann)
        top = kids[0] if kids else None
        if top is None or top.tag != ssp.q("bcs", "Scenario"):
            self.problem(self.at(ann), f"Annotation '{ssp.ANNOTATION}' must hold one bcs:Scenario "
                                       f"element (namespace {ssp.NS})")
            return
        self.ours = top
        what = "bcs:Scenario"
        self.attributes(top, _SCENARIO_ATTRS, what)
        where = self.at(top)
        self.places[("simulation", "algorithm")] = where
        if top.get("version", ssp.VERSION) != ssp.VERSION:
            self.problem(where, f"{what} version {top.get('version')!r}: this importer reads "
                                f"version {ssp.VERSION}")
        self.title = top.get("title")
        if top.get("algorithm") is not None:
            self.simulation["algorithm"] = top.get("algorithm")
        if top.get("order") is not None:
            self.simulation["order"] = top.get("order").split()
        for el in _children(top):
            kind = _local(el) if el.tag.startswith(f"{{{ssp.NS}}}") else el.tag
            if kind == "TimeTable":
                self.attributes(el, _TABLE_ATTRS, "bcs:TimeTable")
                table: dict[str, Any] = {"target": el.get("target")}
                for attr in ("times", "values"):
                    v = self.numbers(el, attr, f"bcs:TimeTable '{el.get('target')}'")
                    if v is not None:
                        table[attr] = v
                if el.get("interpolation") is not None:
                    table["interpolation"] = el.get("interpolation")
                self.timetables.append(table)
                self.places[("timetable", len(self.timetables))] = self.at(el)
                self.places[("table of", el.get("target"))] = self.at(el)
            elif kind == "Recording" and self.recording_table is None:
                self.attributes(el, _RECORDING_ATTRS, "bcs:Recording")
                rec: dict[str, Any] = {}
                if el.get("interval") is not None:
                    interval = _double(el.get("interval"))
                    rec["interval"] = interval if interval is not None else el.get("interval")
                if el.get("signals") is not None:
                    rec["signals"] = el.get("signals").split()
                self.recording_table = rec
                self.places[("recording",)] = self.at(el)
            else:
                self.problem(self.at(el), f"{what}: unknown element <{kind}> (expected "
                                          f"bcs:TimeTable, one bcs:Recording)")

    # -- against the FMUs ------------------------------------------------------------------------
    def same_unit(self, a: str, b: str) -> bool:
        """Units equal by name or definition; an empty unit is unknown (never in conflict)."""
        if not a or not b or a == b:
            return True
        return a in self.units and b in self.units and self.units[a] == self.units[b]

    def check_against_fmus(self) -> None:
        """Connectors, parameter units and connection units against the FMUs' variables."""
        for comp in self.components.values():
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
                    self.problem(c.where, f"component '{comp.name}': connector '{c.name}': the "
                                          f"FMU ({comp.iface.model_name}) has no such variable"
                                          f"{_near(c.name, variables)}")
                    continue
                if c.kind != var.causality:
                    self.problem(c.where, f"component '{comp.name}': connector '{c.name}' of "
                                          f"kind '{c.kind}' is an {var.causality} of the FMU")
                if c.type is not None and c.type != var.type:
                    self.problem(c.where, f"component '{comp.name}': connector '{c.name}' is "
                                          f"{c.type}, the FMU's variable is {var.type}")
                if not self.same_unit(c.unit, var.unit):
                    self.problem(c.where, f"component '{comp.name}': connector '{c.name}' in "
                                          f"'{c.unit}', the FMU's variable in '{var.unit}': unit "
                                          f"conversion is not supported")
            for name, (_, unit, where) in self.parameters[comp.name].items():
                var = variables.get(name)
                if var is not None and not self.same_unit(unit, var.unit):
                    self.problem(where, f"parameter '{name}' of component '{comp.name}' in "
                                        f"'{unit}', the FMU's variable in '{var.unit}': unit "
                                        f"conversion is not supported")
        for where, text, a, ca, b, cb in self.pending_units:
            ua = ca.unit or (a.iface.variables[ca.name].unit if a.iface and ca.name in
                             a.iface.variables else "")
            ub = cb.unit or (b.iface.variables[cb.name].unit if b.iface and cb.name in
                             b.iface.variables else "")
            if not self.same_unit(ua, ub):
                self.problem(where, f"connection '{text}': from '{ua}' to '{ub}': unit "
                                    f"conversion is not supported (make the units equal, or set "
                                    f"suppressUnitConversion=\"true\" to pass values unchanged)")

    def default_base_step(self) -> tuple[float, str]:
        """The smallest DefaultExperiment stepSize of the FMUs, else :data:`DEFAULT_BASE_STEP`."""
        from fmpy import read_model_description

        steps = []
        for comp in self.components.values():
            if comp.iface is None:
                continue
            try:
                de = read_model_description(str(comp.path), validate=False).defaultExperiment
                step = _double(de.stepSize) if de is not None else None
            except Exception:   # noqa: BLE001 - read once already; any failure: no hint
                step = None
            if step is not None and step > 0.0 and math.isfinite(step):
                steps.append((step, comp.name))
        if steps:
            step, name = min(steps)
            return step, (f"the smallest DefaultExperiment stepSize of the FMUs (component "
                          f"'{name}')")
        return DEFAULT_BASE_STEP, "the default"

    # -- the tables ------------------------------------------------------------------------------
    def tables(self, root: Any, overrides: Overrides) -> dict[str, Any]:
        sim = dict(self.simulation)
        where = self.places[("simulation", "time")]
        if "base_step" not in sim and overrides.base_step is None:
            sim["base_step"], why = self.default_base_step()
            self.warn(where, f"no base step in the file (osp:FixedStepAlgorithm baseStepSize): "
                             f"{sim['base_step']} s, {why}")
        if "algorithm" not in sim and overrides.algorithm is None:
            sim["algorithm"] = "gauss-seidel" if "order" in sim else DEFAULT_ALGORITHM
            if "order" not in sim:
                self.warn(where, f"no algorithm in the file (bcs:Scenario algorithm): "
                                 f"{DEFAULT_ALGORITHM}")
        instances = {}
        for name, comp in self.components.items():
            entry: dict[str, Any] = {"fmu": comp.path.as_posix()}
            if comp.step is not None:
                entry["step"] = comp.step
            params = {k: v for k, (v, _, _) in self.parameters[name].items()}
            if params:
                entry["parameters"] = params
            instances[name] = entry
        raw: dict[str, Any] = {"connections": self.connections, "simulation": sim,
                               "instances": instances}
        title = self.title if self.ours is not None and self.title is not None \
            else root.get("name")
        if title:
            raw["title"] = title
        description = root.get("description") or _child(root, "ssd", "System").get("description")
        if description:
            raw["description"] = description
        if self.ours is not None:
            if self.timetables:
                raw["timetable"] = self.timetables
            if self.recording_table is not None:
                raw["recording"] = self.recording_table
        return raw

    # -- the loader's problems, placed -----------------------------------------------------------
    def locate(self, text: str) -> Where:
        """Where the subject of a loader problem (or warning) ``text`` is in the SSP."""
        places = self.places
        m = re.match(r"^connection '(.+?)': ", text)
        if m:
            return places.get(("connection", m.group(1)), Where(self.label))
        m = re.match(r"^input '(\w+)\.(.+?)' has two sources: .* and (.*)$", text)
        if m:
            second = m.group(3)
            c = re.match(r"^connection '(.+)'$", second)
            if c:
                return places.get(("last connection", c.group(1)), Where(self.label))
            t = re.match(r"^time table of '(.+)'$", second)
            if t:
                return places.get(("table of", t.group(1)), Where(self.label))
            return places.get(("parameter", m.group(1), m.group(2)),
                              places.get(("instance", m.group(1)), Where(self.label)))
        m = re.match(r"^instance '(\w+)'", text)
        if m:
            return self._locate_instance(m.group(1), text)
        if text.startswith("[simulation]"):
            if "order" in text or "algorithm" in text:
                return places.get(("simulation", "algorithm"), places[("simulation", "time")])
            if ("base_step" in text or "base step" in text) and "stop - start" not in text:
                return places.get(("simulation", "base_step"), places[("simulation", "time")])
            return places[("simulation", "time")]
        if text.startswith("[recording]"):
            return places.get(("recording",), Where(self.label))
        m = re.match(r"^time table of '(.+?)'", text)
        if m:
            return places.get(("table of", m.group(1)), Where(self.label))
        m = re.match(r"^\[\[timetable\]\] #(\d+)", text)
        if m:
            return places.get(("timetable", int(m.group(1))), Where(self.label))
        if text.startswith("no instances"):
            return places[("system",)]
        return Where(self.label)

    def _locate_instance(self, inst: str, text: str) -> Where:
        """Where the subject of a problem ``text`` about instance ``inst`` is: its step, the
        parameter or connector named (or an element of it), else the component."""
        places = self.places
        if text.startswith(f"instance '{inst}': step "):
            return places.get(("step", inst), places.get(("instance", inst), Where(self.label)))
        v = re.match(r"^instance '\w+'[^']*'([^']+)'", text)
        if v:
            var = v.group(1)
            for key in (("parameter", inst, var), ("connector", inst, var)):
                if key in places:
                    return places[key]
            for key, w in places.items():
                if key[0] in ("parameter", "connector") and key[1] == inst and \
                        key[2].startswith(f"{var}["):
                    return w
        return places.get(("instance", inst), Where(self.label))

    def placed(self, messages: list[str], tmp: Path | None) -> list[tuple[Where, str]]:
        """Loader messages (``"<path>: text"``) with their place, extraction paths shown as
        members of the archive."""
        prefix = f"{self.path}: "
        out = []
        for msg in messages:
            text = msg[len(prefix):] if msg.startswith(prefix) else msg
            if tmp is not None:
                text = text.replace(f"{tmp.resolve()}/", f"{self.path}/")
                text = text.replace(f"{tmp}/", f"{self.path}/")
            out.append((self.locate(text), text))
        return out


def _parser() -> Any:
    from lxml import etree

    return etree.XMLParser(resolve_entities=False, no_network=True, huge_tree=False)


def _standalone(el: Any) -> Any:
    """A copy of ``el`` as the root of its own document (line numbers kept)."""
    import copy

    return copy.deepcopy(el)


def messages(items: list[tuple[Where, str]]) -> list[str]:
    """``file:line: text``, ordered by file and line (file-level ones first)."""
    ordered = sorted(enumerate(items), key=lambda x: (x[1][0].file, x[1][0].line or 0, x[0]))
    return [f"{w}: {text}" for _, (w, text) in ordered]


def _extract(path: Path) -> tuple[tempfile.TemporaryDirectory, Path]:
    """Extract the archive ``path`` into a new temporary folder; its SSD's path."""
    tmp = tempfile.TemporaryDirectory(prefix="biplane-cosim-ssp-")
    try:
        with zipfile.ZipFile(path) as zf:
            names = zf.namelist()
            if ssp.SSD_FILE not in names:
                others = [n for n in names if n.lower().endswith(".ssd")]
                raise ScenarioError([f"{path}: no {ssp.SSD_FILE} in the archive"
                                     + (f" (it holds {', '.join(others)}; only the default SSD "
                                        f"is read)" if others else "")])
            zf.extractall(tmp.name)     # zipfile keeps every member inside the folder
    except (OSError, zipfile.BadZipFile, ValueError, EOFError) as e:
        tmp.cleanup()
        raise ScenarioError([f"{path}: cannot read the SSP archive: "
                             f"{getattr(e, 'strerror', None) or e}"]) from None
    except ScenarioError:
        tmp.cleanup()
        raise
    return tmp, Path(tmp.name) / ssp.SSD_FILE


def parse(path: Path) -> tuple[Any, Path, str, tempfile.TemporaryDirectory | None, Any]:
    """Open an ``.ssp`` (extracted) or ``.ssd``: ``(reader, ssd path, SSD text, temporary folder,
    lxml tree)``, after the XML and schema checks (a :class:`ScenarioError` otherwise)."""
    from lxml import etree

    path = Path(path)
    archive = path.suffix.lower() == ".ssp"
    tmp = None
    if archive:
        if not path.is_file():
            raise ScenarioError([f"{path}: cannot read the scenario: no such file"])
        tmp, ssd = _extract(path)
        label, root_dir = f"{path}/{ssp.SSD_FILE}", Path(tmp.name)
    else:
        ssd, label, root_dir = path, str(path), path.parent
    try:
        try:
            data = ssd.read_bytes()
            tree = etree.parse(str(ssd), _parser())
        except OSError as e:
            raise ScenarioError([f"{label}: cannot read the scenario: {e.strerror or e}"]) from None
        except etree.XMLSyntaxError as e:
            raise ScenarioError([f"{label}:{e.lineno}: not well-formed XML: {e.msg}"]) from None
        root = tree.getroot()
        if root.tag != ssp.q("ssd", "SystemStructureDescription"):
            raise ScenarioError([f"{label}:{root.sourceline}: the root element <{root.tag}> is "
                                 f"not an SSP 1.0 ssd:SystemStructureDescription (namespace "
                                 f"{ssp.SSD})"])
        version = root.get("version", "")
        if not re.match(r"^1\.\d+", version):
            raise ScenarioError([f"{label}:{root.sourceline}: SSD version {version!r}: this "
                                 f"importer reads SSP 1.0 (docs/ssp.md: where SSP 2.0 differs)"])
        bad = ssp.schema_problems(tree, "ssd")
        if bad:
            raise ScenarioError([f"{label}:{line}: not valid against the SSP 1.0 schema: {msg}"
                                 for line, msg in bad])
        reader = _Reader(path, ssd, label, root_dir, archive)
        try:
            text = data.decode("utf-8")
        except UnicodeDecodeError:
            text = data.decode("latin-1")
        return reader, ssd, text, tmp, tree
    except BaseException:
        if tmp is not None:
            tmp.cleanup()
        raise


def inspect_ssp(path: Path) -> int:
    """``biplane-cosim inspect FILE.ssp``: what the SSP holds and what the importer makes of it
    (nothing is built or run; ``validate`` checks everything). Returns the exit status."""
    path = Path(path)
    reader, ssd, text, tmp, tree = parse(path)
    try:
        root = tree.getroot()
        reader.read(root)
        reader.check_against_fmus()
        tool = root.get("generationTool")
        print(f"{path}: SSP {root.get('version')} system '{root.get('name')}'"
              + (f", written by {tool}" if tool else ""))
        sim = reader.simulation
        base = sim.get("base_step")
        print(f"  {len(reader.components)} components, {len(reader.connections)} connections; "
              f"start {sim.get('start', 0.0)} s, stop {sim.get('stop', '-')} s, base step "
              + (f"{base} s (osp:FixedStepAlgorithm)" if base is not None
                 else "{} s ({})".format(*reader.default_base_step())))
        if reader.ours is not None:
            print(f"  {ssp.ANNOTATION}: algorithm {sim.get('algorithm', '-')}, "
                  f"order {' -> '.join(sim['order']) if 'order' in sim else '(from the graph)'}, "
                  f"{len(reader.timetables)} time tables, recording "
                  f"{(reader.recording_table or {}).get('interval', '(base step)')} s")
        else:
            print(f"  no {ssp.ANNOTATION} annotation: {DEFAULT_ALGORITHM}, every output recorded")
        for name, comp in reader.components.items():
            iface = comp.iface
            model = (f"{iface.model_name}, FMI {iface.fmi_version}, GUID {iface.guid}"
                     if iface is not None else "FMU not readable")
            kinds = [c.kind for c in comp.connectors.values()]
            step = f", step {comp.step} s" if comp.step is not None else ""
            shown = reader.display(comp.path)
            print(f"  {name}: {shown} ({model}); {kinds.count('input')} input and "
                  f"{kinds.count('output')} output connectors, "
                  f"{len(reader.parameters.get(name, {}))} parameter values{step}")
        if reader.problems:
            print(f"\n{len(reader.problems)} problems (biplane-cosim validate lists every one):")
            for m in messages(reader.problems):
                print(f"  - {m}")
        return 0
    finally:
        if tmp is not None:
            tmp.cleanup()
