"""Reading an SSP 1.0 system (ours or anyone's) into the scenario the TOML loader produces.

:func:`orchestration.cosim.files.load_ssp` reads an ``.ssp`` archive (extracted into a
temporary folder that lives as long as the scenario, :attr:`Scenario.workdir
<orchestration.cosim.scenario.Scenario.workdir>`) or an ``.ssd`` with its FMUs beside it, checks
it against the official SSP 1.0 schema, and turns it into the tables a TOML scenario file gives
(``connections``, ``[simulation]``, ``[instances.*]``, ``[[timetable]]``, ``[recording]``), which
:func:`orchestration.cosim.loader.from_tables` then validates with every check a TOML file gets.
Each SSP connection becomes one element-wise connection.

What only an SSP has is checked here: that the file uses nothing this master cannot honour
(signal dictionaries, parameter mappings, nested systems, system connectors, non-FMU components,
connection transformations, unit conversions are each named in a problem), that every connector a
connection names is declared, and that every declared connector matches its FMU variable (kind,
type, unit). Every problem, ours and the loader's, names the file and the line of the element it
comes from (``archive.ssp/SystemStructure.ssd:57: ...``), all reported at once in one
:class:`~orchestration.cosim.scenario.ScenarioError`.

Settings an SSP may leave out get documented defaults (``docs/ssp.md``), each said in a warning:
the base step from ``osp:FixedStepAlgorithm``, else the smallest ``DefaultExperiment stepSize`` of
the FMUs, else :data:`~orchestration.cosim.ssp_tables.DEFAULT_BASE_STEP`; the algorithm from our
annotation, else Gauss-Seidel when it gives an order and Jacobi otherwise
(:data:`~orchestration.cosim.ssp_tables.DEFAULT_ALGORITHM`); the recording from our
annotation, else every output at the base step (the loader's default).

Its stages, each a module: reading the SSD (:mod:`orchestration.cosim.ssp_reader`), checking it
against its FMUs and making the tables (:mod:`orchestration.cosim.ssp_tables`), and placing the
loader's problems back into the SSP (:mod:`orchestration.cosim.ssp_places`); this module opens
the file (:func:`parse`) and says what it holds (:func:`inspect_ssp`).
"""
from __future__ import annotations

import re
import tempfile
import zipfile
from pathlib import Path
from typing import Any

from . import ssp
from .archives import ArchiveLimitError, ExtractionError, Extractor
from .messages import printable
from .scenario import ScenarioError, UnreadableScenario
from .ssp_places import messages
from .ssp_reader import SspReader, parse_xml, xml_error
from .ssp_tables import DEFAULT_ALGORITHM, check_against_fmus, default_base_step


def _extract(path: Path) -> tuple[tempfile.TemporaryDirectory, Path, Extractor]:
    """A new temporary folder with the archive's SSD extracted into it.

    Also the SSD's path, and the extractor of the members its sources name
    (:meth:`SspReader.resolve`): nothing else of the archive is written.
    """
    tmp = tempfile.TemporaryDirectory(prefix="biplane-cosim-ssp-")
    try:
        extractor = Extractor(path, Path(tmp.name))
        if ssp.SSD_FILE not in extractor:
            others = [n for n in extractor.members if n.lower().endswith(".ssd")]
            raise ScenarioError([f"{path}: no {ssp.SSD_FILE} in the archive"
                                 + (f" (it holds {', '.join(others)}; only the default SSD "
                                    f"is read)" if others else "")])
        twice = extractor.twice(ssp.SSD_FILE)
        if twice:
            raise ScenarioError([f"{path}: {twice}"])
        ssd = extractor.extract(ssp.SSD_FILE)
    except ArchiveLimitError as e:
        tmp.cleanup()
        raise ScenarioError([str(e)]) from None
    except (ExtractionError, ScenarioError):
        tmp.cleanup()
        raise                   # ExtractionError: an I/O failure (a full TMPDIR), exit status 1
    except (OSError, zipfile.BadZipFile, ValueError, EOFError) as e:
        tmp.cleanup()
        raise UnreadableScenario(path, str(getattr(e, 'strerror', None) or e),
                                 "the SSP archive") from None
    except BaseException:
        tmp.cleanup()
        raise
    return tmp, ssd, extractor


def _text(data: bytes, tree: Any) -> str:
    """The SSD's text, without a byte order mark.

    Its bytes decoded in the encoding the parser found (a BOM, the XML declaration).
    """
    from lxml import etree  # deferred: lxml (35 ms), for SSP files only

    encoding = (tree.docinfo.encoding or "utf-8").lower().replace("_", "-")
    if encoding in ("utf-8", "utf8"):
        encoding = "utf-8-sig"
    try:
        return data.decode(encoding).lstrip("\ufeff")
    except (LookupError, UnicodeDecodeError):     # an encoding only libxml2 knows
        return str(etree.tostring(tree, encoding="unicode"))


def parse(path: Path) -> tuple[SspReader, Path, str, tempfile.TemporaryDirectory | None, Any]:
    """Open an ``.ssp`` (extracted) or ``.ssd`` after the XML and schema checks.

    Returns ``(reader, ssd path, SSD text, temporary folder, lxml tree)``; raises a
    :class:`ScenarioError` otherwise.
    """
    from lxml import etree  # deferred: lxml (35 ms), for SSP files only

    path = Path(path)
    archive = path.suffix.lower() == ".ssp"
    tmp = None
    if archive:
        if not path.is_file():
            raise UnreadableScenario(path, "No such file or directory")
        tmp, ssd, extractor = _extract(path)
        label, root_dir = f"{path}/{ssp.SSD_FILE}", Path(tmp.name)
    else:
        ssd, label, root_dir, extractor = path, str(path), path.parent, None
    try:
        try:
            data = ssd.read_bytes()
            tree = parse_xml(data)
        except OSError as e:
            raise UnreadableScenario(label, str(e.strerror or e)) from None
        except etree.XMLSyntaxError as e:
            raise ScenarioError([f"{label}:{e.lineno}: not well-formed XML: {xml_error(e)}"]) \
                from None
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
        reader = SspReader(path, ssd, label, root_dir, archive, extractor)
        return reader, ssd, _text(data, tree), tmp, tree
    except BaseException:
        if tmp is not None:
            tmp.cleanup()
        raise


def _say(text: str) -> None:
    print(printable(text))


def inspect_ssp(path: Path) -> int:
    """``biplane-cosim inspect FILE.ssp``: what the SSP holds and what the importer makes of it.

    Nothing is built or run; ``validate`` checks everything. Returns the exit status.
    """
    path = Path(path)
    reader, ssd, text, tmp, tree = parse(path)
    try:
        root = tree.getroot()
        reader.read(root)
        check_against_fmus(reader)
        tool = root.get("generationTool")
        _say(f"{path}: SSP {root.get('version')} system '{root.get('name')}'"
              + (f", written by {tool}" if tool else ""))
        sim = reader.simulation
        base = sim.get("base_step")
        _say(f"  {len(reader.components)} components, {len(reader.connections)} connections; "
              f"start {sim.get('start', 0.0)} s, stop {sim.get('stop', '-')} s, base step "
              + (f"{base} s (osp:FixedStepAlgorithm)" if base is not None
                 else "{} s ({})".format(*default_base_step(reader))))
        if reader.ours is not None:
            _say(f"  {ssp.ANNOTATION}: algorithm {sim.get('algorithm', '-')}, "
                  f"order {' -> '.join(sim['order']) if 'order' in sim else '(from the graph)'}, "
                  f"{len(reader.timetables)} time tables, recording "
                  f"{(reader.recording_table or {}).get('interval', '(base step)')} s")
        else:
            _say(f"  no {ssp.ANNOTATION} annotation: {DEFAULT_ALGORITHM}, every output recorded")
        for name, comp in reader.components.items():
            iface = comp.iface
            model = (f"{iface.model_name}, FMI {iface.fmi_version}, GUID {iface.guid}"
                     if iface is not None else "FMU not readable")
            kinds = [c.kind for c in comp.connectors.values()]
            step = f", step {comp.step} s" if comp.step is not None else ""
            shown = reader.display(comp.path)
            _say(f"  {name}: {shown} ({model}); {kinds.count('input')} input and "
                  f"{kinds.count('output')} output connectors, "
                  f"{len(reader.parameters.get(name, {}))} parameter values{step}")
        if reader.problems:
            _say(f"\n{len(reader.problems)} problems (biplane-cosim validate lists every one):")
            for m in messages(reader.problems):
                _say(f"  - {m}")
        return 0
    finally:
        if tmp is not None:
            tmp.cleanup()
