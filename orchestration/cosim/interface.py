"""The interface of a model as the master sees it: its variables, grouped into vectors.

An interface is read from an FMU's ``modelDescription.xml`` (:func:`fmu_interface`, any FMI 2.0
or 3.0 co-simulation FMU; FMI 3.0's types and arrays: :mod:`orchestration.cosim.interface_fmi3`)
or given by a resolver for the in-process backend (this project's:
:func:`orchestration.project.block_interface`, with the same variable names the FMU wrappers
register: ``name`` for a scalar signal, ``name[1]`` .. ``name[n]`` for a vector).

FMI's structured naming gives vectors as scalar variables ``v[1]`` .. ``v[n]``;
:meth:`Interface.vector` groups them back so a connection can name ``plant.meas`` or
``plant.meas[2:4]``.
"""
from __future__ import annotations

import re
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .archives import policy, size_text

_ELEMENT = re.compile(r"^(.*)\[(\d+)\]\Z")


class InterfaceError(ValueError):
    """An FMU cannot be used by the master (unreadable, not FMI 2.0 or 3.0 co-simulation)."""


@dataclass(frozen=True)
class Variable:
    """One scalar FMI variable.

    ``start`` is converted to the variable's Python type (None when the FMU gives none).
    ``fmi_type`` is the FMI 3.0 type (``Float64``, ``Int8``, ...; "" for FMI 2.0 and blocks),
    ``type`` the master's kind of it (:mod:`orchestration.cosim.interface_fmi3`).
    """

    name: str
    vr: int
    type: str            # "Real", "Integer", "Boolean", "String", "Enumeration" (FMI 3.0 also
    #                      "Float32", "Binary")
    causality: str       # "input", "output", "parameter", "calculatedParameter", "local", ...
    variability: str = "continuous"
    start: Any = None
    unit: str = ""
    description: str = ""
    min: float | None = None
    max: float | None = None
    fmi_type: str = ""


@dataclass
class Interface:
    """The variables of one model and what the master needs to know about it.

    Attributes
    ----------
    model_name : str
    variables : dict of str to Variable
        By name, in the model's order.
    guid, version, generation_tool, fmi_version : str
        From the model description ("" for a block class).
    source : Path or None
        The FMU file (None for a block class).
    depends : dict of str to frozenset of str or None
        For each output, the names of the inputs it depends on directly; None when unknown
        (the master then assumes every input).
    elements : dict of int to (int, int, int)
        FMI 3.0 arrays: for the key that is an array element's ``Variable.vr``, the array's value
        reference, the element's position in its values (row-major, from 0) and their number.
        Empty for FMI 2.0 (every ``vr`` is then the FMU's value reference).
    """

    model_name: str
    variables: dict[str, Variable]
    guid: str = ""
    version: str = ""
    generation_tool: str = ""
    fmi_version: str = "2.0"
    source: Path | None = None
    model_identifier: str = ""
    depends: dict[str, frozenset[str] | None] = field(default_factory=dict)
    elements: dict[int, tuple[int, int, int]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        groups: dict[str, dict[int, str]] = {}
        for name in self.variables:
            m = _ELEMENT.match(name)
            if m:
                groups.setdefault(m.group(1), {})[int(m.group(2))] = name
        #: base name -> element names in order, for the vectors ``v[1]`` .. ``v[n]`` (complete)
        self.vectors: dict[str, list[str]] = {}
        for base, elems in groups.items():
            n = max(elems)
            if base not in self.variables and sorted(elems) == list(range(1, n + 1)):
                self.vectors[base] = [elems[i] for i in range(1, n + 1)]

    def vector(self, base: str) -> list[str] | None:
        """Element names of ``base``, None if there is no such variable.

        ``[base]`` for a scalar variable, ``base[1]`` .. for a vector.
        """
        if base in self.variables:
            return [base]
        return self.vectors.get(base)

    def names(self) -> list[str]:
        """Names a user can write: scalar variables outside vectors, and vector base names."""
        in_vectors = {e for elems in self.vectors.values() for e in elems}
        return [n for n in self.variables if n not in in_vectors] + list(self.vectors)

    def of_causality(self, *causalities: str) -> list[Variable]:
        """Variables with one of ``causalities``, in model order."""
        return [v for v in self.variables.values() if v.causality in causalities]

    def depends_on(self, output: str) -> frozenset[str]:
        """Inputs that output ``output`` depends on directly (all inputs when unknown)."""
        dep = self.depends.get(output)
        if dep is None:
            return frozenset(v.name for v in self.of_causality("input"))
        return dep


def _convert_start(type_: str, text: Any) -> Any:
    if text is None:
        return None
    if not isinstance(text, str):
        return text
    if type_ == "Real":
        return float(text)
    if type_ in ("Integer", "Enumeration"):
        return int(text)
    if type_ == "Boolean":
        return text.strip().lower() in ("true", "1")
    return text


def _bound(type_: str, text: Any) -> float | None:
    if text is None or type_ not in ("Real", "Integer", "Enumeration"):
        return None
    try:
        return float(text)
    except (TypeError, ValueError):
        return None


def _fmi3_interface(path: Path, md: Any) -> Interface:
    """The interface of an FMI 3.0 FMU (:mod:`orchestration.cosim.interface_fmi3`)."""
    # deferred: an FMI 2.0 description needs none of it; at the top it would be read first
    from .interface_fmi3 import Fmi3Unsupported, fmi3_variables

    try:
        fields, depends, elements = fmi3_variables(path, md)
    except Fmi3Unsupported as e:
        raise InterfaceError(str(e)) from None
    _check_identifier(path, md.coSimulation.modelIdentifier)
    seen: dict[str, Variable] = {}
    for v in md.modelVariables:
        _check_variable(path, v, seen)
        seen[v.name] = Variable(name=v.name, vr=int(v.valueReference), type=v.type,
                                causality=v.causality, variability=v.variability or "",
                                start=None)
    return Interface(model_name=md.modelName, variables={f["name"]: Variable(**f) for f in fields},
                     guid=md.guid or "", version=md.version or "",
                     generation_tool=md.generationTool or "", fmi_version=md.fmiVersion,
                     source=path, model_identifier=md.coSimulation.modelIdentifier,
                     depends=depends, elements=elements)


def check_archive(path: Path) -> None:
    """Refuse an FMU archive with an entry that would be extracted outside its folder ("zip slip").

    Such an entry has a backslash (a Windows separator: FMI requires forward slashes), an absolute
    path, a drive letter or a ``..`` component.

    Raises
    ------
    InterfaceError
        Naming the file and the first such entry; also when the file is not a ZIP archive.
    """
    if not Path(path).is_file():        # a folder, a named pipe (would block), a device
        raise InterfaceError(f"{path}: not an FMU (not a regular file)")
    try:
        with zipfile.ZipFile(path) as zf:
            infos = zf.infolist()
    except (OSError, zipfile.BadZipFile, ValueError, EOFError) as e:
        raise InterfaceError(f"{path}: not an FMU (cannot read it as a ZIP archive: {e})") from None
    names = [i.filename for i in infos]
    _check_size(path, infos)
    for name in names:
        why = None
        if "\\" in name:
            why = "contains a backslash (FMI requires forward slashes)"
        elif name.startswith("/") or re.match(r"^[A-Za-z]:", name):
            why = "is an absolute path"
        elif ".." in name.split("/"):
            why = "has a '..' component"
        elif "\0" in name:
            why = "contains a NUL character"
        if why:
            raise InterfaceError(f"{path}: unsafe archive entry {name!r}: it {why}; it would be "
                                 f"extracted outside the FMU's folder, so the FMU is refused")


#: A value reference is an unsigned 32-bit int (fmi2ValueReference, fmi3ValueReference).
VR_MAX = 2 ** 32 - 1


def _fmi_version(path: Path) -> str:
    """The ``fmiVersion`` attribute of the FMU's ``modelDescription.xml`` (read alone)."""
    from lxml import etree  # deferred: lxml (35 ms), only where an FMU is read

    try:
        with zipfile.ZipFile(path) as zf, zf.open("modelDescription.xml") as f:
            for _, el in etree.iterparse(f, events=("start",), resolve_entities=False,
                                         no_network=True):
                return str(el.get("fmiVersion", ""))
    except (KeyError, OSError, zipfile.BadZipFile, etree.XMLSyntaxError) as e:
        raise InterfaceError(f"{path}: cannot read the model description: {e}") from None
    return ""


def _check_identifier(path: Path, identifier: str) -> None:
    """Refuse a ``modelIdentifier`` that is not a plain file name (it names the library)."""
    if not identifier or identifier in (".", "..") or any(c in identifier for c in "/\\\0:"):
        raise InterfaceError(f"{path}: modelIdentifier {identifier!r} is not a plain file name; "
                             f"it names the FMU's library (binaries/<platform>/<modelIdentifier>"
                             f".so), which must be inside the FMU")


def _check_variable(path: Path, v: Any, seen: dict[str, Variable]) -> None:
    """Refuse a variable whose name is declared twice or whose value reference does not fit."""
    vr = int(v.valueReference)
    if not 0 <= vr <= VR_MAX:
        raise InterfaceError(f"{path}: variable '{v.name}': valueReference {vr} is outside 0 .. "
                             f"{VR_MAX} (an FMI value reference is an unsigned 32-bit int)")
    if v.name in seen:
        raise InterfaceError(f"{path}: variable name '{v.name}' is declared twice "
                             f"(valueReferences {seen[v.name].vr} and {vr}); names must be "
                             f"unique")


def _check_size(path: Path, infos: list) -> None:
    """Refuse an FMU whose extraction would go over the process's archive limits."""
    limits = policy()
    if len(infos) > limits.max_entries:
        raise InterfaceError(f"{path}: {len(infos)} entries, more than the limit of "
                             f"{limits.max_entries} entries an archive may have (--max-entries "
                             f"N raises it)")
    total = sum(i.file_size for i in infos)
    if total > limits.max_bytes:
        big = max(infos, key=lambda i: i.file_size)
        raise InterfaceError(f"{path}: {size_text(total)} uncompressed in all (the largest "
                             f"member: '{big.filename}', {size_text(big.file_size)}), over the "
                             f"limit of {size_text(limits.max_bytes)} extracted from one archive "
                             f"(--max-extract SIZE raises it)")


def fmu_interface(path: Path) -> Interface:
    """Read the interface of an FMI 2.0 or 3.0 co-simulation FMU (without extracting it).

    Raises
    ------
    InterfaceError
        If the file cannot be read, or is not an FMI 2.0 or 3.0 FMU with co-simulation, or uses
        what the master does not support (:mod:`~orchestration.cosim.interface_fmi3`).
    """
    from fmpy import read_model_description  # deferred: fmpy (0.1 s); --help never reads an FMU

    path = Path(path)
    check_archive(path)
    version = _fmi_version(path)
    if version not in ("2.0", "3.0"):
        raise InterfaceError(f"{path}: FMI version {version!r} (modelDescription.xml, "
                             f"fmiVersion); the master runs FMI 2.0 and 3.0 FMUs")
    try:
        md = read_model_description(str(path), validate=False)
    except Exception as e:  # fmpy raises plain Exceptions, zipfile and lxml errors
        raise InterfaceError(f"{path}: cannot read the model description (FMI {version}): "
                             f"{e}") from None
    if version == "3.0":       # else 2.0: _fmi_version let no other through
        return _fmi3_interface(path, md)
    if md.coSimulation is None:
        raise InterfaceError(f"{path}: model '{md.modelName}' has no co-simulation interface "
                             f"(model exchange only)")
    _check_identifier(path, md.coSimulation.modelIdentifier)
    variables: dict[str, Variable] = {}
    for v in md.modelVariables:
        _check_variable(path, v, variables)
        variables[v.name] = Variable(
            name=v.name, vr=int(v.valueReference), type=v.type, causality=v.causality,
            variability=v.variability or "continuous", start=_convert_start(v.type, v.start),
            unit=v.unit or getattr(v.declaredType, "unit", None) or "",
            description=v.description or "",
            min=_bound(v.type, getattr(v, "min", None)),
            max=_bound(v.type, getattr(v, "max", None)))
    depends: dict[str, frozenset[str] | None] = {}
    for unknown in md.outputs:
        if unknown.dependencies is None:
            depends[unknown.variable.name] = None
        else:
            depends[unknown.variable.name] = frozenset(
                d.name for d in unknown.dependencies if d.causality == "input")
    return Interface(model_name=md.modelName, variables=variables, guid=md.guid or "",
                     version=md.version or "", generation_tool=md.generationTool or "",
                     fmi_version=md.fmiVersion, source=path,
                     model_identifier=md.coSimulation.modelIdentifier, depends=depends)
