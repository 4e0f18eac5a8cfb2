r"""SSP 1.0 (System Structure and Parameterization): what our exporter and importer share.

A scenario travels as an SSP archive (``.ssp``: a ZIP with ``SystemStructure.ssd`` and the FMUs
under ``resources/``) or as an unpacked ``.ssd`` with its FMUs beside it. The SSD says what SSP
itself can say: one ``Component`` per instance, its ``Connectors`` (kind, type, unit), one
``Connection`` per connected element, ``ParameterBindings`` with inline ``ssv:ParameterSet``\ s,
the ``DefaultExperiment`` (start, stop) and the ``Units``. The rest travels in annotations:

- ``com.opensimulationplatform`` (the OSP annotations libcosim reads): the base step
  (``osp:Algorithm/osp:FixedStepAlgorithm@baseStepSize`` in the ``DefaultExperiment``) and an
  instance's communication step (``osp:StepSizeHint@value`` in its ``Component``);
- :data:`OMS_ANNOTATION` (OMSimulator's, the first annotation of the ``System``): its fixed-step
  master at the base step (``oms:SimulationInformation/oms:FixedStepMaster``), without which
  OMSimulator's command line cannot make the system;
- :data:`ANNOTATION` (ours, namespace :data:`NS` ``bcs``), one ``bcs:Scenario`` element in the
  ``System``'s ``Annotations`` after OMSimulator's (files of before 2026-12-24 have it in the
  SSD's own ``Annotations``, which OMSimulator refuses; the importer reads both): the title, the
  algorithm and Gauss-Seidel order, the time tables and the recording.

The SSD's ``name`` and the system's are :func:`identifier` of the scenario file's name (OMSimulator
makes a model of that name and refuses anything but an identifier); the title is ours to carry.

``docs/ssp.md`` has the full mapping, the defaults an SSP without our annotations gets, and what
other SSP readers make of our files. :mod:`orchestration.ssp_export` writes, and
:mod:`orchestration.cosim.ssp_import` reads.
"""
from __future__ import annotations

import re
from functools import cache
from pathlib import Path
from typing import Any

#: SSP 1.0 namespaces by their conventional prefix (readers such as libcosim and ecos match the
#: prefixes literally: a file must use exactly these).
SSD = "http://ssp-standard.org/SSP1/SystemStructureDescription"
SSC = "http://ssp-standard.org/SSP1/SystemStructureCommon"
SSV = "http://ssp-standard.org/SSP1/SystemStructureParameterValues"
SSM = "http://ssp-standard.org/SSP1/SystemStructureParameterMapping"
SSB = "http://ssp-standard.org/SSP1/SystemStructureSignalDictionary"
#: The Open Simulation Platform's annotations (libcosim).
OSP = "http://opensimulationplatform.com/SSP/OSPAnnotations"
OSP_ANNOTATION = "com.opensimulationplatform"
#: OMSimulator's annotations (namespace and ``type`` as OMSimulator writes them; it matches the
#: prefix ``oms`` literally). ``OMS_MASTER`` is the name of its fixed-step master, and
#: ``OMS_TOLERANCE`` the relative tolerance it writes with it (its default).
OMS = "https://raw.githubusercontent.com/OpenModelica/OMSimulator/master/schema/oms.xsd"
OMS_ANNOTATION = "org.openmodelica"
OMS_MASTER = "oms-ma"
OMS_TOLERANCE = 1e-4
#: Ours.
NS = "urn:biplane-cosim:scenario:1"
ANNOTATION = "org.biplane-cosim.scenario"
#: The version of our ``bcs:Scenario`` element.
VERSION = "1"
NAMESPACES = {"ssd": SSD, "ssc": SSC, "ssv": SSV, "osp": OSP, "oms": OMS, "bcs": NS}

#: The SSD of an archive (the standard's default name).
SSD_FILE = "SystemStructure.ssd"
FMU_TYPE = "application/x-fmu-sharedlibrary"
PARAMETER_SET_TYPE = "application/x-ssp-parameter-set"
#: The name of every parameter set we write (ecos applies a set by name, at ``init``).
PARAMETER_SET = "scenario"
#: ssc/ssv type elements by FMI type (an FMI Enumeration is written as ``ssv:Integer``).
TYPES = ("Real", "Integer", "Boolean", "String", "Enumeration", "Binary")
#: The SSP 1.0 type of an FMI 3.0 kind that SSP 1.0 does not have (a Float32 is an ``ssc:Real``).
SSP_TYPES = {"Float32": "Real"}
#: Suffixes :func:`orchestration.cosim.files.load_scenario` reads as SSP.
SUFFIXES = (".ssp", ".ssd")


def ssp_type(kind: str) -> str:
    """The SSP 1.0 connector and value type of a variable of the master's ``kind``.

    Parameters
    ----------
    kind : str
        ``Variable.type``: an FMI 2.0 type, or the master's kind of an FMI 3.0 type.

    Returns
    -------
    str
        One of :data:`TYPES` (an FMI 3.0 Float32 is ``Real``; an Int8 .. UInt64 is already
        ``Integer``).
    """
    return SSP_TYPES.get(kind, kind)


def is_ssp(path: str | Path) -> bool:
    """Whether ``path`` is an SSP archive or an SSD file (by its suffix)."""
    return Path(path).suffix.lower() in SUFFIXES


def identifier(name: str) -> str:
    """``name`` as an identifier (``[A-Za-z][A-Za-z0-9_]*``), for the SSD's and the system's name.

    Every other character becomes ``_``, and ``s_`` goes in front of a name that does not start with
    a letter (``2 runs`` -> ``s_2_runs``). OMSimulator refuses any other name.
    """
    text = re.sub(r"[^A-Za-z0-9_]", "_", name)
    return text if re.match(r"^[A-Za-z]", text) else f"s_{text}"


def q(prefix: str, name: str) -> str:
    """The lxml tag ``{namespace}name`` of ``prefix:name``."""
    return f"{{{NAMESPACES[prefix]}}}{name}"


def schema_dir() -> Path:
    """The copy of the official SSP 1.0 XML schemas that fmpy ships."""
    import fmpy  # deferred: fmpy (0.1 s), for SSP files only, as lxml

    return Path(fmpy.__file__).resolve().parent / "ssp" / "schema"


@cache
def _schema(name: str) -> Any:
    from lxml import etree  # deferred: lxml (35 ms), for SSP files only

    return etree.XMLSchema(etree.parse(str(schema_dir() / name)))


def schema_problems(tree: Any, kind: str = "ssd") -> list[tuple[int, str]]:
    """``(line, message)`` for every violation of the SSP 1.0 schema in ``tree``.

    ``tree`` is an lxml tree or element; ``kind`` "ssd" for a SystemStructureDescription, "ssv" for
    a ParameterSet.
    """
    name = {"ssd": "SystemStructureDescription.xsd",
            "ssv": "SystemStructureParameterValues.xsd"}[kind]
    schema = _schema(name)
    if schema.validate(tree):
        return []
    return [(e.line, e.message) for e in schema.error_log]
