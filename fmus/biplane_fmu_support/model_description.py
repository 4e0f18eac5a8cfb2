"""The model description a slave writes at build time: pythonfmu's, plus what it lacks.

pythonfmu's ``to_xml`` gives the variables and capabilities; :func:`extend` adds the
``UnitDefinitions``, the output dependencies in ``ModelStructure/Outputs`` (``dependencies=""``
for the outputs without direct feedthrough) and ``InitialUnknowns``: the calculated outputs
(found by perturbation at build time, :mod:`.initial`) with the inputs they depend on and every
parameter, or no ``dependencies`` attribute for the direct-feedthrough ones (every known). It
also makes the FMU's GUID a function of its build stamp (:func:`stamp_guid`) and writes it into
the builder's resources folder (:data:`.status.GUID_NAME`).
"""
from __future__ import annotations

import json
import uuid
from pathlib import Path
from typing import TYPE_CHECKING
from xml.etree.ElementTree import Element, SubElement

from pythonfmu.enums import Fmi2Initial

from . import build_mode
from .initial import initial_analysis
from .stamp import STAMP_NAME
from .status import GUID_NAME, resources_dir
from .variables import unit_definitions

if TYPE_CHECKING:
    from .slave import BlockSlave


def stamp_guid(stamp_file: Path) -> str | None:
    """A name-based (version 5) UUID of the build stamp without its build time.

    The same model built from the same code has the same GUID, whenever and wherever it is built. So
    a host that reads ``modelDescription.xml`` while another process rebuilds the FMU file (two test
    workers, two shells) instantiates with a GUID the new file still has. None without a stamp
    (pythonfmu's random GUID stays).
    """
    try:
        stamp = json.loads(stamp_file.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    identity = {k: v for k, v in stamp.items() if k != "build_time"}
    return str(uuid.uuid5(uuid.NAMESPACE_URL,
                          "urn:biplane-cosim:fmu:" + json.dumps(identity, sort_keys=True)))


def extend(slave: BlockSlave, root: Element) -> Element:
    """``root``, pythonfmu's model description of ``slave``, completed.

    See the module documentation.
    """
    res = resources_dir(slave.resources)
    if build_mode.ACTIVE and res is not None and res.is_dir():   # the builder's resources
        guid = stamp_guid(res / STAMP_NAME)
        if guid is not None:
            root.set("guid", guid)
        (res / GUID_NAME).write_text(f"{root.get('guid')}\n", encoding="utf-8")
    units = {s.unit for s in slave._specs if s.kind == "Real" and s.unit and s.unit != "-"}
    if units:
        pos = next(i for i, c in enumerate(root) if c.tag == "CoSimulation") + 1
        root.insert(pos, unit_definitions(units))
    block_class = slave.block_class
    feed = block_class.feedthrough_signals()
    names = [s.name for s in block_class.outputs for _ in range(s.size)]
    outputs = root.find("ModelStructure/Outputs")
    if outputs is not None:
        for unknown in outputs.findall("Unknown"):
            vr = int(unknown.get("index", "0")) - 1
            if names[vr - slave._y0] not in feed:
                unknown.set("dependencies", "")
    initial = slave._initial or initial_analysis(block_class)
    calculated = [i for i in range(slave._n_y)       # as registered (all, outside a build)
                  if slave.vars[slave._y0 + i].initial == Fmi2Initial.calculated]
    structure = root.find("ModelStructure")
    if calculated and structure is not None:
        unknowns = SubElement(structure, "InitialUnknowns")   # after Outputs (no Derivatives)
        for i in calculated:           # ScalarVariable indices = value reference + 1
            attrib = {"index": str(slave._y0 + i + 1)}
            deps = initial.dependencies(i)
            if deps is not None:           # None: every input and parameter
                attrib["dependencies"] = " ".join(str(vr + 1) for vr in sorted(deps))
            SubElement(unknowns, "Unknown", attrib)
    return root
