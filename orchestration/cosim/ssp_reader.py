"""Reading an SSP 1.0 system description: its components, connectors, parameters, connections.

:class:`SspReader` is one pass over an SSD (:func:`orchestration.cosim.ssp_import.parse` opens the
file and checks it against the schema): what it holds (components and their FMUs, connectors,
parameter values from the SSD or SSV files, connections, the default experiment, our
``bcs:Scenario`` annotation), where each of it is written (:attr:`SspReader.places`, for the
messages), and the problems only an SSP has: what this master cannot honour (signal
dictionaries, parameter mappings, nested systems, system connectors, non-FMU components,
connection transformations: each named in a problem) and every connector a connection names
declared. The FMUs are read in the next stage (:mod:`orchestration.cosim.ssp_tables`).
"""
from __future__ import annotations

import copy
import io
import posixpath
import re
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any
from urllib.parse import unquote, urlsplit

from . import ssp
from .archives import ArchiveLimitError, Extractor, policy
from .interface import Interface
from .messages import printable
from .names import is_identifier, suggest
from .scenario import Origin as Where  # a place in the SSP: the file as the user knows it, a line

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
    from lxml import etree  # deferred: lxml (35 ms), for SSP files only

    kids = list(el.iterchildren(etree.Element))
    if prefix is not None and name is not None:
        kids = [k for k in kids if k.tag == ssp.q(prefix, name)]
    return kids


def first_child(el: Any, prefix: str, name: str) -> Any:
    """The first ``prefix:name`` child of ``el`` (None if none, or ``el`` is None)."""
    kids = _children(el, prefix, name) if el is not None else []
    return kids[0] if kids else None


def _under(el: Any, *steps: str) -> list[Any]:
    """The elements at ``steps`` (``"ssd:Connectors"``, ``"ssd:Connector"``) below ``el``."""
    found = [el] if el is not None else []
    for step in steps:
        prefix, name = step.split(":")
        found = [k for f in found for k in _children(f, prefix, name)]
    return found


def nearest(name: str, known: Iterable[str]) -> str:
    """The nearest names only (an SSP's lists are long)."""
    return suggest(name, known, list_known=False)


def read_double(text: str | None) -> float | None:
    """``text`` as a float, None if it is missing or not a number."""
    try:
        v = float(text) if text is not None else None
    except ValueError:
        return None
    return v


def _parser() -> Any:
    """The XML parser of SSD and SSV files.

    Entities declared in the document's internal DTD subset are replaced by their text (in
    element text and in attributes alike); an entity declared nowhere, or only outside the
    document (an external DTD, a ``SYSTEM`` entity), is a well-formedness error, never read.
    """
    from lxml import etree  # deferred: lxml (35 ms), for SSP files only

    return etree.XMLParser(resolve_entities="internal", no_network=True, huge_tree=False,
                           load_dtd=False)


def parse_xml(data: bytes) -> Any:
    """The lxml tree of the XML document ``data`` (read with :func:`_parser`).

    Parsed from the bytes, so that an error names the file as the caller knows it (not a
    temporary path) and has its line.

    Raises
    ------
    lxml.etree.XMLSyntaxError
        If ``data`` is not well-formed XML, its encoding included.
    """
    from lxml import etree  # deferred: lxml (35 ms), for SSP files only

    return etree.parse(io.BytesIO(data), _parser())


def xml_error(e: Any) -> str:
    """The message of an lxml ``XMLSyntaxError``, with what an undefined entity means here."""
    msg = str(e.msg)
    if re.match(r"Entity '.*' not defined", msg):
        msg += (" (only entities declared in the document's internal DTD subset are read; "
                "an external DTD or entity is not)")
    return msg


def _standalone(el: Any) -> Any:
    """A copy of ``el`` as the root of its own document (line numbers kept)."""
    return copy.deepcopy(el)


class SspReader:
    """One pass over an SSD: what it holds, our own problems, where everything came from."""

    def __init__(self, path: Path, ssd: Path, label: str, root_dir: Path, archive: bool,
                 extractor: Extractor | None = None):
        self.path = path            # what the user named: the .ssp or the .ssd
        self.ssd = ssd              # the SSD file read
        self.label = label          # how the SSD is named in messages
        self.dir = ssd.parent       # the base of relative URIs
        self.root_dir = root_dir    # an archive's extraction folder (sources must stay inside)
        self.archive = archive
        self.extractor = extractor  # an archive's members, extracted when a source names them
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
        """The place of element ``el`` (its file and line)."""
        return Where(file or self.label, el.sourceline if el is not None else None)

    def problem(self, where: Where, text: str) -> None:
        """Report a problem at ``where``."""
        self.problems.append((where, text))

    def warn(self, where: Where, text: str) -> None:
        """Report a warning at ``where``."""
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
        """Report ``what`` of element ``el`` as not supported by this importer."""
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
        if parts.scheme not in ("", "file") or parts.netloc not in ("", "localhost") or \
                (parts.scheme == "" and parts.netloc):
            self.unsupported(el, f"{what} source '{uri}'", f" (URI scheme '{parts.scheme}': "
                                                           f"only files are read)")
            return None
        name = unquote(parts.path)
        if self.archive and self.extractor is not None:
            return self._member(el, uri, name, what)
        if parts.scheme == "file":
            return Path(name) if name.startswith("/") else (self.dir / name).resolve()
        # absolute: the loader would read a relative path against the SSD's folder again
        return (self.dir / name).resolve()

    def _member(self, el: Any, uri: str, name: str, what: str) -> Path | None:
        """The archive member a source names, extracted; a file outside only if allowed."""
        assert self.extractor is not None
        rel = self.ssd.parent.relative_to(self.root_dir).as_posix()
        member = posixpath.normpath(posixpath.join(rel, name))
        if name.startswith("/") or member == ".." or member.startswith("../"):
            if policy().allow_outside and name.startswith("/"):
                return Path(name)
            self.problem(self.at(el), f"{what} source '{uri}' points outside the archive (a "
                                      f"source must be a member of {self.path}; "
                                      f"--allow-outside-sources reads files outside it)")
            return None
        if member not in self.extractor:
            return self.root_dir / member         # reported as not found by its reader
        twice = self.extractor.twice(member)
        if twice:
            self.problem(self.at(el), f"{what} source '{uri}': {self.path}: {twice}")
            return None
        try:
            return self.extractor.extract(member)
        except ArchiveLimitError as e:
            self.problem(self.at(el), f"{what} source '{uri}': {e}")
            return None

    # -- the SSD ---------------------------------------------------------------------------------
    def read(self, root: Any) -> None:
        """Read the SSD whose root element is ``root``."""
        system = first_child(root, "ssd", "System")
        self.places[("system",)] = self.at(system)
        for unit in _under(root, "ssd:Units", "ssc:Unit"):
            base = first_child(unit, "ssc", "BaseUnit")
            attrs = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")
            dims = tuple(int(base.get(a, "0")) for a in attrs) if base is not None else ()
            scale = (float(base.get("factor", "1")), float(base.get("offset", "0"))) \
                if base is not None else ()
            self.units[unit.get("name")] = dims + scale
        self.system(system)
        self.experiment(first_child(root, "ssd", "DefaultExperiment"), root)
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
        """Read the system: its components, connections and parameter bindings."""
        if first_child(system, "ssd", "Connectors") is not None:
            names = [c.get("name") for c in _children(first_child(system, "ssd", "Connectors"))]
            self.unsupported(first_child(system, "ssd", "Connectors"),
                             f"the connectors of system '{system.get('name')}' "
                             f"({', '.join(names)})", " (connect the components to each other)")
        if first_child(system, "ssd", "SignalDictionaries") is not None:
            self.unsupported(first_child(system, "ssd", "SignalDictionaries"),
                             f"the signal dictionaries of system '{system.get('name')}'")
        elements = first_child(system, "ssd", "Elements")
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
        connections = first_child(system, "ssd", "Connections")
        for c in _children(connections) if connections is not None else []:
            self.connection(c)

    def component(self, el: Any) -> None:
        """Read one component of the system."""
        name = el.get("name", "")
        where = self.at(el)
        ctype = el.get("type", ssp.FMU_TYPE)
        if ctype != ssp.FMU_TYPE or el.get("implementation", "any") == "ModelExchange" or \
                not is_identifier(name) or name in self.components:
            self.skipped.add(name)
        if ctype != ssp.FMU_TYPE:
            self.unsupported(el, f"component '{name}' of type '{ctype}'",
                             f" (components must be FMUs, {ssp.FMU_TYPE})")
            return
        if el.get("implementation", "any") == "ModelExchange":
            self.unsupported(el, f"component '{name}' with implementation 'ModelExchange'",
                             " (the master runs FMUs as co-simulation)")
            return
        if not is_identifier(name):
            self.problem(where, f"component name '{printable(name, lines=False)}' must be an "
                                f"identifier (letters, digits, _; not starting with a digit): "
                                f"instance names are")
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
            hint = first_child(ann, "osp", "StepSizeHint")
            if hint is not None:
                value = read_double(hint.get("value"))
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
        """Read one connector of component ``comp``."""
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
        """The ParameterBindings of a component (``component``) or of the system.

        For the system (None) the names are ``component.variable``.
        """
        owner = f"component '{component}'" if component else "the system"
        for b in _under(el, "ssd:ParameterBindings", "ssd:ParameterBinding"):
            if b.get("type", ssp.PARAMETER_SET_TYPE) != ssp.PARAMETER_SET_TYPE:
                self.unsupported(b, f"a parameter binding of {owner} of type '{b.get('type')}'",
                                 f" (parameter sets are {ssp.PARAMETER_SET_TYPE})")
                continue
            if first_child(b, "ssd", "ParameterMapping") is not None:
                self.unsupported(first_child(b, "ssd", "ParameterMapping"),
                                 f"the parameter mapping of a binding of {owner}")
                continue
            if b.get("sourceBase", "SSD") != "SSD":
                self.unsupported(b, f"a parameter binding of {owner} with sourceBase "
                                    f"'{b.get('sourceBase')}'", " (sources relative to the SSD)")
                continue
            values = first_child(b, "ssd", "ParameterValues")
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
        """The parameter set of the SSV file that binding ``b`` of ``owner`` names, and its name."""
        from lxml import etree  # deferred: lxml (35 ms), for SSP files only

        p = self.resolve(b, b.get("source"), f"the parameter binding of {owner}")
        if p is None:
            return []
        shown = self.display(p)
        if not p.is_file():
            self.problem(self.at(b), f"parameter binding of {owner}: source {shown} not found")
            return []
        try:
            tree = parse_xml(p.read_bytes())
        except OSError as e:
            self.problem(self.at(b), f"parameter binding of {owner}: cannot read {shown}: "
                                     f"{e.strerror or e}")
            return []
        except etree.XMLSyntaxError as e:
            self.problem(Where(shown, e.lineno), f"not well-formed XML: {xml_error(e)}")
            return []
        bad = ssp.schema_problems(tree, "ssv")
        for line, msg in bad:
            self.problem(Where(shown, line), f"not a valid SSP 1.0 parameter set: {msg}")
        return [] if bad else [(tree.getroot(), shown)]

    def parameter(self, el: Any, name: str, component: str | None, file: str) -> None:
        """Read one parameter (``name``) of ``component`` (None: of the system) from ``file``."""
        where = Where(file, el.sourceline)
        if component is None:           # a system-level binding: component.variable
            component, dot, name = name.partition(".")
            if not dot or component not in self.components:
                self.problem(where, f"system parameter '{component}{dot}{name}': expected "
                                    f"component.variable with a component of the system"
                                    f"{nearest(component, self.components)}")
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
            value = read_double(text)
        elif kind == "Integer":
            value = int(text) if text is not None and re.match(r"^\s*[+-]?\d+\s*\Z", text) else None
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
        """Read one connection."""
        se, sc_, ee, ec = (el.get(a) for a in ("startElement", "startConnector", "endElement",
                                               "endConnector"))
        what = f"connection {se or '(system)'}.{sc_} - {ee or '(system)'}.{ec}"
        where = self.at(el)
        for t in _TRANSFORMATIONS:
            if first_child(el, "ssc", t) is not None:
                self.unsupported(first_child(el, "ssc", t), f"{what}: ssc:{t}",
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
                                        f"{nearest(elem, self.components)}")
                return
            c = comp.connectors.get(conn)
            if c is None:
                self.problem(where, f"{what}: component '{elem}' declares no connector '{conn}' "
                                    f"(a connection needs the connectors of both ends)"
                                    f"{nearest(conn, comp.connectors)}")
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
        """Read the DefaultExperiment ``ex`` (None: there is none): start, stop and base step."""
        self.places[("simulation", "time")] = self.at(ex if ex is not None else root)
        if ex is None:
            return
        for attr, key in (("startTime", "start"), ("stopTime", "stop")):
            if ex.get(attr) is not None:
                self.simulation[key] = float(ex.get(attr))   # xs:double, checked by the schema
        for ann in _under(ex, "ssd:Annotations", "ssc:Annotation"):
            if ann.get("type") != ssp.OSP_ANNOTATION:
                continue
            algo = first_child(ann, "osp", "Algorithm")
            fixed = first_child(algo, "osp", "FixedStepAlgorithm") if algo is not None else None
            if algo is not None and fixed is None:
                self.unsupported(algo, "an osp:Algorithm other than osp:FixedStepAlgorithm")
            elif fixed is not None:
                value = read_double(fixed.get("baseStepSize"))
                if value is None:
                    self.problem(self.at(fixed), f"osp:FixedStepAlgorithm baseStepSize "
                                                 f"{fixed.get('baseStepSize')!r} is not a number")
                else:
                    self.simulation["base_step"] = value
                    self.places[("simulation", "base_step")] = self.at(fixed)

    def attributes(self, el: Any, allowed: tuple[str, ...], what: str) -> None:
        """Report each attribute of ``el`` not in ``allowed``."""
        for key in el.attrib:
            if key not in allowed:
                self.problem(self.at(el), f"{what}: unknown attribute '{key}'"
                                          f"{nearest(key, allowed)}")

    def numbers(self, el: Any, attr: str, what: str) -> list[float] | None:
        """The numbers in attribute ``attr`` of ``el``, or None after reporting why not."""
        words = (el.get(attr) or "").split()
        values = [read_double(w) for w in words]
        if not words or None in values:
            self.problem(self.at(el), f"{what}: {attr} = {el.get(attr)!r} must be a list of "
                                      f"numbers separated by spaces")
            return None
        return values     # type: ignore[return-value]

    def scenario_annotation(self, ann: Any) -> None:
        """Read our scenario annotation (what SSP cannot say); report what is wrong with it."""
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
                    interval = read_double(el.get("interval"))
                    rec["interval"] = interval if interval is not None else el.get("interval")
                if el.get("signals") is not None:
                    rec["signals"] = el.get("signals").split()
                self.recording_table = rec
                self.places[("recording",)] = self.at(el)
            else:
                self.problem(self.at(el), f"{what}: unknown element <{kind}> (expected "
                                          f"bcs:TimeTable, one bcs:Recording)")
