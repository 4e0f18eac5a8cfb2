"""A validated scenario written as an SSP 1.0 archive (``biplane-cosim export --ssp``).

The archive holds ``SystemStructure.ssd`` and every FMU the scenario uses under ``resources/``
(one copy per FMU file, however many instances use it). :func:`ssd_tree` builds the SSD:

- one ``ssd:Component`` per instance (in the scenario's order), with a connector for every output
  and every connected input of its FMU (in the model's order; kind, type, unit and description
  from the model description: an input bound to a value, driven by a time table or left free has
  none, so that readers which drive every input connector leave it alone), its parameter values
  as one inline ``ssv:ParameterSet`` named :data:`~orchestration.cosim.ssp.PARAMETER_SET`, and its
  communication step as an
  ``osp:StepSizeHint`` when it is not the base step;
- one ``ssd:Connection`` per connected element, in the scenario's order (``plant.meas[1:6] ->
  estimator.meas[1:6]`` is six connections);
- ``ssd:Units`` with the definition, from the FMUs, of every unit a connector uses;
- ``ssd:DefaultExperiment`` with the start and stop time and the base step as an
  ``osp:FixedStepAlgorithm``;
- the system's ``ssd:Annotations``: first OMSimulator's
  (:data:`~orchestration.cosim.ssp.OMS_ANNOTATION`, its fixed-step master at the base step;
  OMSimulator reads only the first annotation there), then ours
  (:data:`~orchestration.cosim.ssp.ANNOTATION`): title, algorithm, Gauss-Seidel order, time tables
  and recording.

The SSD's and the system's ``name`` are the file's name as an identifier
(:func:`~orchestration.cosim.ssp.identifier`); the title is in our annotation only.

The file is valid against the SSP 1.0 schemas and depends only on the scenario and the name of
its file (the system's name; no date, fixed archive timestamps): exporting the same scenario
twice gives the same bytes.
"""
from __future__ import annotations

import zipfile
from pathlib import Path
from typing import Any

from fmpy import read_model_description
from lxml import etree

from .cosim import ssp
from .cosim.scenario import Instance, Scenario
from .toml_export import ExportError, signal_texts

#: Timestamp of every archive member (zipfile's earliest), for reproducible archives.
_ZIP_TIME = (1980, 1, 1, 0, 0, 0)
RESOURCES = "resources"


def _num(x: float) -> str:
    """An xs:double that reads back as the same float."""
    return repr(float(x)).replace("inf", "INF").replace("nan", "NaN")


def resources(sc: Scenario) -> dict[str, str]:
    """Instance -> its FMU's member name in the archive (``resources/<file name>``).

    A second, different FMU of the same file name gets ``_2``, ``_3``, ...
    """
    by_file: dict[Path, str] = {}
    out: dict[str, str] = {}
    for name, inst in sc.instances.items():
        if inst.path is None:
            raise ExportError(f"instance '{name}': no FMU file (the scenario was loaded for the "
                              f"in-process backend; load it with the fmu backend to export it)")
        key = inst.path.resolve()
        if key not in by_file:
            member, k = f"{RESOURCES}/{inst.path.name}", 1
            while member in by_file.values():
                k += 1
                member = f"{RESOURCES}/{inst.path.stem}_{k}{inst.path.suffix}"
            by_file[key] = member
        out[name] = by_file[key]
    return out


def _unit_definitions(sc: Scenario) -> dict[str, Any]:
    """Unit name -> its fmpy BaseUnit, from the FMUs' UnitDefinitions (the first FMU wins)."""
    units: dict[str, Any] = {}
    seen: set[Path] = set()
    for inst in sc.instances.values():
        if inst.path is None or inst.path in seen:
            continue
        seen.add(inst.path)
        md = read_model_description(str(inst.path), validate=False)
        for u in md.unitDefinitions:
            if u.name not in units and u.baseUnit is not None:
                units[u.name] = u.baseUnit
    return units


def _connectors(comp: Any, iname: str, inst: Instance, connected: set[tuple[str, str]],
                defined: dict[str, Any], used: list[str]) -> None:
    """``ssd:Connectors`` of one component: every output and every connected input.

    The units they use are appended to ``used`` (first use first).
    """
    E = ssp.q
    connectors = etree.SubElement(comp, E("ssd", "Connectors"))
    for v in inst.interface.of_causality("input", "output"):
        if v.causality == "input" and (iname, v.name) not in connected:
            continue        # an input bound to a value, driven by a time table, or free
        c = etree.SubElement(connectors, E("ssd", "Connector"), name=v.name, kind=v.causality)
        if v.description:
            c.set("description", v.description)
        if v.type == "Enumeration":
            continue        # ssc:Enumeration needs the type's name; the type is optional
        t = etree.SubElement(c, E("ssc", ssp.ssp_type(v.type)))
        if ssp.ssp_type(v.type) == "Real" and v.unit in defined:
            t.set("unit", v.unit)
            if v.unit not in used:
                used.append(v.unit)


def _parameter_binding(comp: Any, inst: Instance) -> None:
    """One inline ``ssv:ParameterSet`` with the parameter values of a component."""
    E = ssp.q
    binding = etree.SubElement(etree.SubElement(comp, E("ssd", "ParameterBindings")),
                               E("ssd", "ParameterBinding"))
    pset = etree.SubElement(etree.SubElement(binding, E("ssd", "ParameterValues")),
                            E("ssv", "ParameterSet"), version="1.0", name=ssp.PARAMETER_SET)
    params = etree.SubElement(pset, E("ssv", "Parameters"))
    for pname, value in inst.parameters.items():
        var = inst.interface.variables[pname]
        p = etree.SubElement(params, E("ssv", "Parameter"), name=pname)
        if ssp.ssp_type(var.type) == "Real":
            etree.SubElement(p, E("ssv", "Real"), value=_num(value))
        elif var.type in ("Integer", "Enumeration"):
            if not -2 ** 31 <= int(value) < 2 ** 31:
                raise ExportError(f"instance '{inst.name}': {var.fmi_type or var.type} "
                                  f"parameter '{pname}' = {int(value)} does not fit SSP 1.0's "
                                  f"ssv:Integer (a 32-bit int)")
            etree.SubElement(p, E("ssv", "Integer"), value=str(int(value)))
        elif var.type == "Boolean":
            etree.SubElement(p, E("ssv", "Boolean"), value="true" if value else "false")
        else:
            etree.SubElement(p, E("ssv", "String"), value=str(value))


def _units(root: Any, used: list[str], defined: dict[str, Any]) -> None:
    """``ssd:Units``: the definition of every unit in ``used``."""
    E = ssp.q
    units = etree.SubElement(root, E("ssd", "Units"))
    for uname in used:
        bu = defined[uname]
        u = etree.SubElement(units, E("ssc", "Unit"), name=uname)
        base = etree.SubElement(u, E("ssc", "BaseUnit"))
        for attr in ("kg", "m", "s", "A", "K", "mol", "cd", "rad"):
            if getattr(bu, attr, 0):
                base.set(attr, str(getattr(bu, attr)))
        if getattr(bu, "factor", 1.0) != 1.0:
            base.set("factor", _num(bu.factor))
        if getattr(bu, "offset", 0.0) != 0.0:
            base.set("offset", _num(bu.offset))


def ssd_tree(sc: Scenario, sources: dict[str, str]) -> Any:
    """The lxml tree of the ``SystemStructure.ssd`` of ``sc``.

    ``sources[instance]`` is the URI of its FMU relative to the SSD.
    """
    E = ssp.q
    sim = sc.simulation
    name = ssp.identifier(Path(sc.path).stem if sc.path is not None else "scenario")
    root = etree.Element(E("ssd", "SystemStructureDescription"), nsmap=ssp.NAMESPACES,
                         version="1.0", name=name, generationTool="biplane-cosim")
    if sc.description:
        root.set("description", sc.description)
    system = etree.SubElement(root, E("ssd", "System"), name=name)
    elements = etree.SubElement(system, E("ssd", "Elements"))
    defined = _unit_definitions(sc)
    used: list[str] = []
    connected = set(sc.sources())
    for iname, inst in sc.instances.items():
        comp = etree.SubElement(elements, E("ssd", "Component"), name=iname,
                                type=ssp.FMU_TYPE, source=sources[iname],
                                implementation="CoSimulation")
        _connectors(comp, iname, inst, connected, defined, used)
        if inst.parameters:
            _parameter_binding(comp, inst)
        if inst.ratio != 1:
            ann = etree.SubElement(etree.SubElement(comp, E("ssd", "Annotations")),
                                   E("ssc", "Annotation"), type=ssp.OSP_ANNOTATION)
            etree.SubElement(ann, E("osp", "StepSizeHint"), value=_num(inst.step))
    links = [(c.src, s, c.dst, d) for c in sc.connections for s, d in zip(c.src_vars, c.dst_vars)]
    if links:
        connections = etree.SubElement(system, E("ssd", "Connections"))
        for src, s, dst, d in links:
            etree.SubElement(connections, E("ssd", "Connection"), startElement=src,
                             startConnector=s, endElement=dst, endConnector=d)
    annotations = etree.SubElement(system, E("ssd", "Annotations"))
    _oms_annotation(annotations, sim.base_step)
    _our_annotation(annotations, sc)
    if used:
        _units(root, used, defined)
    ex = etree.SubElement(root, E("ssd", "DefaultExperiment"), startTime=_num(sim.start),
                          stopTime=_num(sim.stop))
    ann = etree.SubElement(etree.SubElement(ex, E("ssd", "Annotations")), E("ssc", "Annotation"),
                           type=ssp.OSP_ANNOTATION)
    etree.SubElement(etree.SubElement(ann, E("osp", "Algorithm")),
                     E("osp", "FixedStepAlgorithm"), baseStepSize=_num(sim.base_step))
    return etree.ElementTree(root)


def _oms_annotation(annotations: Any, base_step: float) -> None:
    """OMSimulator's annotation of a system: its fixed-step master (``oms-ma``) at the base step.

    As OMSimulator writes it itself (``oms_export``), the relative tolerance its default.
    """
    E = ssp.q
    ann = etree.SubElement(annotations, E("ssc", "Annotation"), type=ssp.OMS_ANNOTATION)
    info = etree.SubElement(etree.SubElement(ann, E("oms", "Annotations")),
                            E("oms", "SimulationInformation"))
    etree.SubElement(info, E("oms", "FixedStepMaster"), description=ssp.OMS_MASTER,
                     stepSize=_num(base_step), relativeTolerance=_num(ssp.OMS_TOLERANCE))


def _our_annotation(annotations: Any, sc: Scenario) -> None:
    """Our annotation: title, algorithm, order, time tables and recording."""
    E = ssp.q
    sim = sc.simulation
    ann = etree.SubElement(annotations, E("ssc", "Annotation"), type=ssp.ANNOTATION)
    ours = etree.SubElement(ann, E("bcs", "Scenario"), version=ssp.VERSION, title=sc.title,
                            algorithm=sim.algorithm)
    if sim.order is not None:
        ours.set("order", " ".join(sim.order))
    for tt in sc.timetables:
        etree.SubElement(ours, E("bcs", "TimeTable"), target=f"{tt.target}.{tt.variable}",
                         interpolation=tt.interpolation,
                         times=" ".join(_num(t) for t in tt.times),
                         values=" ".join(_num(v) for v in tt.values))
    etree.SubElement(ours, E("bcs", "Recording"), interval=_num(sc.recording.interval),
                     signals=" ".join(signal_texts(sc)))


def ssd_bytes(sc: Scenario, sources: dict[str, str]) -> bytes:
    """The ``SystemStructure.ssd`` of ``sc`` as UTF-8 XML."""
    return etree.tostring(ssd_tree(sc, sources), xml_declaration=True, encoding="UTF-8",
                          pretty_print=True)


def write_ssp(sc: Scenario, dest: str | Path) -> Path:
    """Write ``sc`` as the SSP archive ``dest`` (``.ssp``): the SSD and its FMUs."""
    dest = Path(dest)
    if dest.suffix.lower() != ".ssp":
        raise ExportError(f"{dest}: an SSP archive's name ends in .ssp")
    sources = resources(sc)
    data = ssd_bytes(sc, sources)
    files: dict[str, Path] = {}
    for name, member in sources.items():
        path = sc.instances[name].path
        assert path is not None         # resources() refuses an instance without an FMU file
        files[member] = path
    dest.parent.mkdir(parents=True, exist_ok=True)
    tmp = dest.with_name(dest.name + ".part")
    with zipfile.ZipFile(tmp, "w") as zf:
        info = zipfile.ZipInfo(ssp.SSD_FILE, _ZIP_TIME)
        info.compress_type = zipfile.ZIP_DEFLATED
        zf.writestr(info, data)
        for member in sorted(set(files)):
            info = zipfile.ZipInfo(member, _ZIP_TIME)
            info.compress_type = zipfile.ZIP_STORED      # an FMU is a ZIP already
            info.external_attr = 0o644 << 16
            zf.writestr(info, files[member].read_bytes())
    tmp.replace(dest)
    return dest
