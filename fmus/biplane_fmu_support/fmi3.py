"""The FMI 3.0 binding of the slave: its messages' names and its model description.

An FMI 3.0 FMU is the same slave as the FMI 2.0 one (:class:`.slave.BlockSlave`), called by the
FMI 3.0 front end of the binary (``fmus/native/biplane_fmu3.c``) through the same callables
(:data:`.binding.CALLS`). Two things differ, both here:

* **Names in messages.** The slave names the FMI function it refuses (``"fmi2DoStep refused:
  ..."``); an instance made for FMI 3.0 (:func:`.binding.instantiate_fmi3`) names the FMI 3.0
  function instead (:func:`rename`, applied by ``BlockSlave.log`` to every message of such an
  instance), so that a host's log speaks of the functions it called.
* **The model description** (:func:`model_description`): written from the FMI 2.0 one the build
  makes for the same slave (variables, value references, units, ranges, start values, initial
  dependencies, ``DefaultExperiment``), so both versions declare the same variables by
  construction. Every variable stays a scalar (``cmd[1]`` .. ``cmd[4]``, as in FMI 2.0; the
  reason is in ``docs/architecture.md``). FMI 3.0 adds the independent variable ``time``, whose
  value reference is the one after the slave's last variable (the binary answers it).
"""
from __future__ import annotations

import re
from xml.etree import ElementTree
from xml.etree.ElementTree import Element, SubElement

#: The FMI 3.0 function for each FMI 2.0 function the slave names in its messages.
NAMES = {
    "fmi2Instantiate": "fmi3InstantiateCoSimulation",
    "fmi2FreeInstance": "fmi3FreeInstance",
    "fmi2SetupExperiment": "fmi3EnterInitializationMode",
    "fmi2EnterInitializationMode": "fmi3EnterInitializationMode",
    "fmi2ExitInitializationMode": "fmi3ExitInitializationMode",
    "fmi2DoStep": "fmi3DoStep",
    "fmi2Terminate": "fmi3Terminate",
    "fmi2Reset": "fmi3Reset",
    "fmi2GetReal": "fmi3GetFloat64",
    "fmi2SetReal": "fmi3SetFloat64",
    "fmi2GetInteger": "fmi3GetInt32",
    "fmi2SetInteger": "fmi3SetInt32",
    "fmi2GetBoolean": "fmi3GetBoolean",
    "fmi2SetBoolean": "fmi3SetBoolean",
    "fmi2GetString": "fmi3GetString",
    "fmi2SetString": "fmi3SetString",
    "fmi2GetFMUstate": "fmi3GetFMUState",
    "fmi2SetFMUstate": "fmi3SetFMUState",
    "fmi2FreeFMUstate": "fmi3FreeFMUState",
    "fmi2SerializeFMUstate": "fmi3SerializeFMUState",
    "fmi2DeSerializeFMUstate": "fmi3DeserializeFMUState",
    "fmi2Error": "fmi3Error",
    "fmi2Fatal": "fmi3Fatal",
}
_NAME = re.compile(r"\bfmi2[A-Z][A-Za-z]*\b")

#: FMI 3.0 element of each FMI 2.0 type element.
TYPES = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean", "String": "String"}
#: Attributes of ``CoSimulation`` carried over, FMI 2.0 name -> FMI 3.0 name.
CO_SIMULATION = {"modelIdentifier": "modelIdentifier",
                 "needsExecutionTool": "needsExecutionTool",
                 "canHandleVariableCommunicationStepSize":
                     "canHandleVariableCommunicationStepSize",
                 "canBeInstantiatedOnlyOncePerProcess": "canBeInstantiatedOnlyOncePerProcess",
                 "canGetAndSetFMUstate": "canGetAndSetFMUState",
                 "canSerializeFMUstate": "canSerializeFMUState"}
#: Root attributes carried over (``guid`` becomes ``instantiationToken``).
ROOT = ("modelName", "description", "author", "version", "copyright", "license",
        "generationTool", "generationDateAndTime", "variableNamingConvention")
#: Variable attributes carried over from ``ScalarVariable`` and from its type element.
VARIABLE = ("name", "valueReference", "description", "causality", "variability", "initial")
TYPE_ATTRIBUTES = ("declaredType", "quantity", "unit", "displayUnit", "min", "max", "nominal",
                   "start")
#: The independent variable FMI 3.0 asks for.
TIME_NAME = "time"


def rename(message: str) -> str:
    """``message`` with every FMI 2.0 function named as its FMI 3.0 counterpart."""
    return _NAME.sub(lambda m: NAMES.get(m.group(0), m.group(0)), message)


def _variable(scalar: Element) -> Element:
    typed = next(iter(scalar))
    kind = TYPES[typed.tag]
    node = Element(kind, {k: scalar.get(k, "") for k in VARIABLE if scalar.get(k) is not None})
    for k in TYPE_ATTRIBUTES:
        value = typed.get(k)
        if value is None:
            continue
        if k == "start" and kind == "String":
            SubElement(node, "Start", {"value": value})
        else:
            node.set(k, value)
    return node


def _structure(structure: Element | None, vrs: list[str]) -> Element:
    """``ModelStructure`` with value references (FMI 2.0 lists 1-based variable indices)."""
    out = Element("ModelStructure")
    if structure is None:
        return out
    for section, tag in (("Outputs", "Output"), ("InitialUnknowns", "InitialUnknown")):
        for unknown in structure.findall(f"{section}/Unknown"):
            attrib = {"valueReference": vrs[int(unknown.get("index", "0")) - 1]}
            deps = unknown.get("dependencies")
            if deps is not None:
                attrib["dependencies"] = " ".join(vrs[int(d) - 1] for d in deps.split())
            kinds = unknown.get("dependenciesKind")
            if kinds is not None:
                attrib["dependenciesKind"] = kinds
            SubElement(out, tag, attrib)
    return out


def model_description(fmi2_xml: bytes) -> bytes:
    """The FMI 3.0 co-simulation model description of the FMU whose FMI 2.0 one is given.

    Same variables, value references, units, ranges, start values, documentation texts,
    dependencies and ``DefaultExperiment``; the GUID is the ``instantiationToken``; ``time`` is
    added as the independent variable.
    """
    old = ElementTree.fromstring(fmi2_xml)
    root = Element("fmiModelDescription", {"fmiVersion": "3.0"})
    for k in ROOT:
        if old.get(k) is not None:
            root.set(k, old.get(k, ""))
    root.set("instantiationToken", old.get("guid", ""))
    cs = old.find("CoSimulation")
    cs_attrib = {new: cs.get(k, "") for k, new in CO_SIMULATION.items()
                 if cs is not None and cs.get(k) is not None}
    cs_attrib["hasEventMode"] = "false"
    SubElement(root, "CoSimulation", cs_attrib)
    for tag in ("UnitDefinitions", "LogCategories", "DefaultExperiment"):
        element = old.find(tag)
        if element is not None:
            root.append(element)
    for category in root.findall("LogCategories/Category"):
        category.set("description", rename(category.get("description", "")))
    units = {u.get("name") for u in root.findall("UnitDefinitions/Unit")}
    scalars = old.findall("ModelVariables/ScalarVariable")
    vrs = [s.get("valueReference", "") for s in scalars]
    variables = SubElement(root, "ModelVariables")
    time_vr = str(max((int(v) for v in vrs), default=-1) + 1)
    time = SubElement(variables, "Float64", {"name": TIME_NAME, "valueReference": time_vr,
                                             "causality": "independent",
                                             "variability": "continuous",
                                             "description": "simulation time [s]"})
    if "s" in units:
        time.set("unit", "s")
    for scalar in scalars:
        variables.append(_variable(scalar))
    root.append(_structure(old.find("ModelStructure"), vrs))
    ElementTree.indent(root)
    return ElementTree.tostring(root, encoding="UTF-8", xml_declaration=True) + b"\n"
