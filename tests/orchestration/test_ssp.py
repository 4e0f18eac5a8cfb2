"""SSP export and import, on the real FMUs through our fmpy master (no mocks).

- every shipped scenario exports to an SSP archive valid against the official SSP 1.0 schemas
  (fmpy's copies), fmpy's own SSD reader reads it, and importing it gives back the same scenario;
  its TOML export equals the TOML export of the original, and exporting that again is stable;
- TOML -> SSP -> run gives results bit-identical to the TOML run (the default loop, and a variant
  that uses every annotation: multi-rate, time table, Gauss-Seidel order, recording), also from
  the archive unpacked into a folder;
- an SSP we did not write (built here in the style of the standard's examples: other component
  names, only the connectors used, a connection written end-to-start, parameters inline and in an
  .ssv file at system level, no annotations) runs from an unpacked .ssd and from an .ssp, as the
  same system written as TOML;
- (every problem of a bad SSP reported at once, each with its line: ``test_ssp_problems.py``);
- the exported default loop runs in libcosim (and ecos) as our Jacobi run, to 1e-9 m.
"""
from __future__ import annotations

import copy
import gc
import tempfile
import zipfile
from pathlib import Path

import numpy as np
import pytest
import tomllib
from lxml import etree

from components.catalog import MODELS
from orchestration import load_scenario
from orchestration.build import build_fmus
from orchestration.cli import main
from orchestration.cosim import ssp
from orchestration.cosim.master import Master
from orchestration.cosim.observers import CsvRecorder
from orchestration.cosim.overlay import read_tables
from orchestration.cosim.results import read_results
from orchestration.cosim.scenario import Overrides, ScenarioError
from orchestration.project import SCENARIO_DIR
from orchestration.ssp_export import write_ssp
from orchestration.toml_export import write_toml

PAPER_DIR = SCENARIO_DIR / "paper"
SHIPPED = sorted(SCENARIO_DIR.glob("*.toml")) + sorted(   # the scenarios, overlays merged
    p for p in PAPER_DIR.glob("*.toml") if "simulation" in read_tables(p).raw)
DEFAULT = SCENARIO_DIR / "default.toml"
#: plant.state elements that are the position x, y, z (NED): components/plant.py
POSITION = ("state[9]", "state[11]", "state[7]")


# -- helpers ------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def fmu_dir(tmp_path_factory) -> Path:
    """Every FMU of the project, built once from this tree for these tests (not fmus/build/,
    which other runs may rebuild meanwhile)."""
    out = tmp_path_factory.mktemp("ssp_fmus")
    build_fmus(out, list(MODELS))
    return out


def summary(sc) -> dict:
    """Everything a run depends on, comparable between two loaded scenarios."""
    sim = sc.simulation
    typed = {n: {k: (type(v).__name__, v) for k, v in i.parameters.items()}
             for n, i in sc.instances.items()}
    return {
        "title": sc.title, "description": sc.description,
        "simulation": (sim.start, sim.stop, sim.base_step, sim.algorithm, sim.order, sim.n_steps),
        "instances": [(n, i.model_name, i.step, i.ratio, typed[n])
                      for n, i in sc.instances.items()],
        "links": [(c.src, s, c.dst, d) for c in sc.connections
                  for s, d in zip(c.src_vars, c.dst_vars)],
        "timetables": [(t.target, t.variable, t.times, t.values, t.interpolation)
                       for t in sc.timetables],
        "recording": (sc.recording.signals, sc.recording.interval, sc.recording.ratio),
    }


def schema(name: str) -> etree.XMLSchema:
    """One of the official SSP 1.0 schemas, as fmpy ships them."""
    return etree.XMLSchema(etree.parse(str(ssp.schema_dir() / name)))


def assert_valid(archive: Path) -> etree._ElementTree:
    """The archive's SSD, and every inline parameter set in it, valid against the schemas."""
    with zipfile.ZipFile(archive) as zf:
        tree = etree.ElementTree(etree.fromstring(zf.read(ssp.SSD_FILE)))
    ssd_schema = schema("SystemStructureDescription.xsd")
    assert ssd_schema.validate(tree), ssd_schema.error_log
    ssv_schema = schema("SystemStructureParameterValues.xsd")
    for pset in tree.getroot().iter(ssp.q("ssv", "ParameterSet")):
        assert ssv_schema.validate(copy.deepcopy(pset)), ssv_schema.error_log
    return tree


def run(sc, out: Path):
    Master(sc, [CsvRecorder(out)]).run()
    return read_results(out)


def assert_same_results(a, b) -> None:
    assert list(a.signals) == list(b.signals)
    np.testing.assert_array_equal(a.time, b.time)
    for name in a.signals:
        np.testing.assert_array_equal(a[name], b[name], err_msg=name)


def positions(r) -> np.ndarray:
    return np.column_stack([r[f"plant.{v}"] for v in POSITION])


# -- export: schema, fmpy's reader, and back -------------------------------------------------------
@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.stem)
def test_shipped_scenario_exports_a_valid_ssp_that_imports_as_the_same_scenario(path, tmp_path,
                                                                                fmu_dir):
    from fmpy.ssp.ssd import read_ssd

    sc = load_scenario(path, fmu_dir=fmu_dir, build=False)
    archive = write_ssp(sc, tmp_path / f"{path.stem}.ssp")
    tree = assert_valid(archive)
    root = tree.getroot()
    assert root.get("version") == "1.0"
    # a second reader of the standard: fmpy validates with the same schemas and reads the system
    ssd = read_ssd(str(archive))
    assert [c.name for c in ssd.system.elements] == list(sc.instances)
    n_links = sum(len(c.src_vars) for c in sc.connections)
    assert len(ssd.system.connections) == n_links
    # every connector with its kind, type and unit, and every unit defined
    units = {u.get("name") for u in root.iter(ssp.q("ssc", "Unit"))}
    for comp in root.iter(ssp.q("ssd", "Component")):
        iface = sc.instances[comp.get("name")].interface
        for c in comp.iter(ssp.q("ssd", "Connector")):
            var = iface.variables[c.get("name")]
            assert c.get("kind") == var.causality
            (t,) = list(c)
            assert t.tag == ssp.q("ssc", var.type)
            assert t.get("unit", "") == var.unit and (not var.unit or var.unit in units)
    again = load_scenario(archive)
    assert again.warnings == sc.warnings == []
    assert summary(again) == summary(sc)
    # TOML: the SSP's export equals the original's, and a second round trip changes nothing
    first = write_toml(sc, tmp_path / "from_toml.toml").read_text("utf-8")
    second = write_toml(again, tmp_path / "b" / f"{path.stem}.toml")
    assert second.read_text("utf-8") == first
    reloaded = load_scenario(second, fmu_dir=fmu_dir, build=False)
    assert summary(reloaded) == summary(sc)
    archive2 = write_ssp(reloaded, tmp_path / "b" / f"{path.stem}.ssp")
    third = write_toml(load_scenario(archive2), tmp_path / "c" / "third.toml")
    assert third.read_text("utf-8") == first
    # the export depends only on the scenario (and its file's name): the same bytes again
    assert archive2.read_bytes() == archive.read_bytes()


# -- round trip: bit-identical runs -------------------------------------------------------------
def test_default_loop_through_ssp_gives_bit_identical_results(tmp_path, capsys, fmu_dir,
                                                              monkeypatch):
    """TOML -> SSP (the CLI) -> run, from the archive and from it unpacked: the TOML run's
    results.csv, exactly. The archive's temporary folder is gone after the run."""
    archive = tmp_path / "default.ssp"
    assert main(["export", "default", "--stop", "2", "--ssp", str(archive), "--fmu-dir",
                 str(fmu_dir)]) == 0
    assert f"SSP: {archive}" in capsys.readouterr().out
    assert main(["run", "default", "--stop", "2", "--out", str(tmp_path / "toml"), "--quiet",
                 "--no-plots", "--fmu-dir", str(fmu_dir)]) == 0
    tmp_root = tmp_path / "tmp"
    tmp_root.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_root))
    assert main(["run", str(archive), "--out", str(tmp_path / "ssp"), "--quiet",
                 "--no-plots"]) == 0
    gc.collect()
    assert not list(tmp_root.glob("biplane-cosim-ssp-*")), "extracted archive left behind"
    monkeypatch.undo()
    unpacked = tmp_path / "unpacked"
    with zipfile.ZipFile(archive) as zf:
        zf.extractall(unpacked)
    monkeypatch.chdir(tmp_path)          # an SSD named by a relative path (its FMUs beside it)
    assert main(["run", f"unpacked/{ssp.SSD_FILE}", "--out", str(tmp_path / "ssd"), "--quiet",
                 "--no-plots"]) == 0
    toml = read_results(tmp_path / "toml")
    assert len(toml.time) == 201
    for other in ("ssp", "ssd"):
        assert_same_results(read_results(tmp_path / other), toml)


VARIANT = """
title = "every annotation: multi-rate, time table, order, recording"
description = "a variant of default.toml"
connections = {connections}

[simulation]
start = 0.5
stop = 2.5
base_step = 0.001
algorithm = "gauss-seidel"
order = ["trajectory", "plant", "wind", "estimator", "controller"]

[instances.trajectory]
fmu = "BiplaneTrajectory"

[instances.plant]
fmu = "BiplanePlant"
parameters = {{ Ixz = 0.2, "torque_max[3]" = 6.0 }}

[instances.wind]
fmu = "BiplaneWind"
parameters = {{ seed = 7, intensity = "moderate" }}

[instances.estimator]
fmu = "BiplaneEstimator"
step = 0.002
parameters = {{ do_enabled = false }}

[instances.controller]
fmu = "BiplaneHC"
step = 0.004

[[timetable]]
target = "plant.mass"
times = [0.0, 1.0, 2.0]
values = [12.0, 14.5, 11.0]
interpolation = "linear"

[recording]
interval = 0.02
signals = ["plant.state[7:12]", "controller.cmd", "estimator.dhat[4]", "plant.mass"]
"""


def variant(tmp_path: Path) -> Path:
    connections = tomllib.loads(DEFAULT.read_text("utf-8"))["connections"]
    text = VARIANT.format(connections="[" + ", ".join(f'"{c}"' for c in connections) + "]")
    path = tmp_path / "variant.toml"
    path.write_text(text, encoding="utf-8")
    return path


def test_every_annotation_survives_the_round_trip_and_the_run(tmp_path, fmu_dir):
    sc = load_scenario(variant(tmp_path), fmu_dir=fmu_dir, build=False)
    archive = write_ssp(sc, tmp_path / "variant.ssp")
    assert_valid(archive)
    again = load_scenario(archive)
    assert summary(again) == summary(sc)
    assert [i.ratio for i in again.instances.values()] == [1, 1, 1, 2, 4]
    assert again.simulation.order == ("trajectory", "plant", "wind", "estimator", "controller")
    # the command line's overrides apply to an SSP as to a TOML file
    over = load_scenario(archive, Overrides(stop=1.5, algorithm="jacobi", set=["plant.Ixz=0.3"]))
    assert (over.simulation.stop, over.simulation.algorithm) == (1.5, "jacobi")
    assert over.instances["plant"].parameters["Ixz"] == 0.3
    assert_same_results(run(again, tmp_path / "ssp"), run(sc, tmp_path / "toml"))


def test_the_ssd_has_the_names_and_annotations_omsimulator_needs(tmp_path, fmu_dir):
    """OMSimulator makes a model named after the SSD's ``name`` and a system after the system's
    (identifiers only), builds the system from the first annotation of the system (its
    ``oms:FixedStepMaster``), and refuses any child of the SSD but System, Units, Enumerations
    and DefaultExperiment. The title travels in our annotation, now in the system's; a file with
    ours in the SSD's own annotations (as written before) still reads as the same scenario."""
    assert [ssp.identifier(n) for n in ("default", "2 flights-x", "_a.b")] == \
        ["default", "s_2_flights_x", "s__a_b"]
    odd = tmp_path / "2 flights-x.toml"
    odd.write_bytes(DEFAULT.read_bytes())
    sc = load_scenario(odd, Overrides(stop=20.0), fmu_dir=fmu_dir, build=False)
    root = assert_valid(write_ssp(sc, tmp_path / "odd.ssp")).getroot()
    system = root.find(ssp.q("ssd", "System"))
    assert root.get("name") == system.get("name") == "s_2_flights_x"
    assert [etree.QName(k).localname for k in root] == ["System", "Units", "DefaultExperiment"]
    annotations = list(system.find(ssp.q("ssd", "Annotations")))
    assert [a.get("type") for a in annotations] == [ssp.OMS_ANNOTATION, ssp.ANNOTATION]
    master = annotations[0].find(f"{ssp.q('oms', 'Annotations')}/"
                                 f"{ssp.q('oms', 'SimulationInformation')}/"
                                 f"{ssp.q('oms', 'FixedStepMaster')}")
    assert dict(master.attrib) == {"description": "oms-ma", "stepSize": "0.001",
                                   "relativeTolerance": "0.0001"}
    assert annotations[0].nsmap["oms"] == ssp.OMS      # OMSimulator matches "oms:" literally
    ours = annotations[1].find(ssp.q("bcs", "Scenario"))
    assert ours.get("title") == sc.title == "HC + ESO + DO, default trajectory, light turbulence, 12 kg"
    again = load_scenario(tmp_path / "odd.ssp")
    assert summary(again) == summary(sc)
    # the layout of before: our annotation in the SSD's own Annotations, the title as its name
    system.remove(system.find(ssp.q("ssd", "Annotations")))
    etree.SubElement(root, ssp.q("ssd", "Annotations")).append(annotations[1])
    root.set("name", sc.title)
    old = tmp_path / "old"
    with zipfile.ZipFile(tmp_path / "odd.ssp") as zf:
        zf.extractall(old)
    (old / ssp.SSD_FILE).write_bytes(etree.tostring(root, xml_declaration=True, encoding="UTF-8"))
    assert summary(load_scenario(old / ssp.SSD_FILE)) == summary(sc)


# -- an SSP we did not write --------------------------------------------------------------------
FOREIGN_SSD = """\
<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription version="1.0" name="ReferenceShaping"
    xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon"
    xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"
    xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription">
  <ssd:System name="Shaping" description="a reference scaled and lagged">
    <ssd:ParameterBindings>
      <ssd:ParameterBinding source="parameters/lag.ssv" prefix="Lag."/>
    </ssd:ParameterBindings>
    <ssd:Elements>
      <ssd:Component name="Reference" source="resources/BiplaneTrajectory.fmu">
        <ssd:Connectors>
          <ssd:Connector name="pos[1]" kind="output"><ssc:Real unit="m"/></ssd:Connector>
          <ssd:Connector name="pos[2]" kind="output"><ssc:Real unit="m"/></ssd:Connector>
          <ssd:Connector name="pos[3]" kind="output"><ssc:Real unit="m"/></ssd:Connector>
        </ssd:Connectors>
      </ssd:Component>
      <ssd:Component name="Scale" source="resources/CosimVector.fmu">
        <ssd:Connectors>
          <ssd:Connector name="u[1]" kind="input"><ssc:Real/></ssd:Connector>
          <ssd:Connector name="u[2]" kind="input"><ssc:Real/></ssd:Connector>
          <ssd:Connector name="u[3]" kind="input"/>
          <ssd:Connector name="y[3]" kind="output"><ssc:Real/></ssd:Connector>
        </ssd:Connectors>
        <ssd:ParameterBindings>
          <ssd:ParameterBinding>
            <ssd:ParameterValues>
              <ssv:ParameterSet version="1.0" name="gains">
                <ssv:Parameters>
                  <ssv:Parameter name="g"><ssv:Real value="2.0"/></ssv:Parameter>
                  <ssv:Parameter name="offset[2]"><ssv:Real value="0.25"/></ssv:Parameter>
                </ssv:Parameters>
              </ssv:ParameterSet>
            </ssd:ParameterValues>
          </ssd:ParameterBinding>
        </ssd:ParameterBindings>
      </ssd:Component>
      <ssd:Component name="Lag" source="resources/CosimFirstOrder.fmu">
        <ssd:Connectors>
          <ssd:Connector name="u" kind="input"><ssc:Real/></ssd:Connector>
          <ssd:Connector name="x" kind="output"><ssc:Real/></ssd:Connector>
        </ssd:Connectors>
      </ssd:Component>
    </ssd:Elements>
    <ssd:Connections>
      <ssd:Connection startElement="Reference" startConnector="pos[1]" endElement="Scale" endConnector="u[1]"/>
      <ssd:Connection startElement="Reference" startConnector="pos[2]" endElement="Scale" endConnector="u[2]"/>
      <ssd:Connection startElement="Reference" startConnector="pos[3]" endElement="Scale" endConnector="u[3]"/>
      <ssd:Connection startElement="Lag" startConnector="u" endElement="Scale" endConnector="y[3]"/>
    </ssd:Connections>
  </ssd:System>
  <ssd:DefaultExperiment startTime="0.0" stopTime="2.0"/>
</ssd:SystemStructureDescription>
"""

FOREIGN_SSV = """\
<?xml version="1.0" encoding="UTF-8"?>
<ssv:ParameterSet version="1.0" name="lag"
    xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues">
  <ssv:Parameters>
    <ssv:Parameter name="a"><ssv:Real value="2.0"/></ssv:Parameter>
    <ssv:Parameter name="k"><ssv:Real value="0.5"/></ssv:Parameter>
  </ssv:Parameters>
</ssv:ParameterSet>
"""

#: The same system as a TOML scenario, with the defaults the importer documents spelt out.
FOREIGN_TOML = """
title = "ReferenceShaping"
description = "a reference scaled and lagged"
connections = ["Reference.pos -> Scale.u", "Scale.y[3] -> Lag.u"]
[simulation]
stop = 2.0
base_step = 0.001      # the trajectory FMU's DefaultExperiment stepSize
algorithm = "jacobi"
[instances.Reference]
fmu = "{BiplaneTrajectory}"
[instances.Scale]
fmu = "{CosimVector}"
parameters = {{ g = 2.0, "offset[2]" = 0.25 }}
[instances.Lag]
fmu = "{CosimFirstOrder}"
parameters = {{ a = 2.0, k = 0.5 }}
"""


@pytest.fixture
def foreign(tmp_path, test_fmus, fmu_dir):
    """``(folder with SystemStructure.ssd and its FMUs, the same zipped as .ssp, the TOML)``."""
    fmus = dict(test_fmus)
    fmus["BiplaneTrajectory"] = fmu_dir / "BiplaneTrajectory.fmu"
    folder = tmp_path / "foreign"
    (folder / "resources").mkdir(parents=True)
    (folder / "parameters").mkdir()
    for model in ("BiplaneTrajectory", "CosimVector", "CosimFirstOrder"):
        (folder / "resources" / f"{model}.fmu").write_bytes(Path(fmus[model]).read_bytes())
    (folder / ssp.SSD_FILE).write_text(FOREIGN_SSD, encoding="utf-8")
    (folder / "parameters" / "lag.ssv").write_text(FOREIGN_SSV, encoding="utf-8")
    archive = tmp_path / "foreign.ssp"
    with zipfile.ZipFile(archive, "w", zipfile.ZIP_DEFLATED) as zf:
        for f in sorted(folder.rglob("*")):
            if f.is_file():
                zf.write(f, f.relative_to(folder).as_posix())
    toml = tmp_path / "foreign.toml"
    toml.write_text(FOREIGN_TOML.format(**{m: Path(p).as_posix() for m, p in fmus.items()}),
                    encoding="utf-8")
    return folder, archive, toml


def test_an_ssp_we_did_not_write_runs_as_the_same_system_in_toml(foreign, tmp_path, capsys,
                                                                 fmu_dir):
    folder, archive, toml = foreign
    reference = load_scenario(toml)
    expected = run(reference, tmp_path / "toml")
    for name, path in (("ssd", folder / ssp.SSD_FILE), ("ssp", archive)):
        sc = load_scenario(path)
        assert summary(sc) == summary(reference), name
        # the defaults are said, with where they come from
        assert any("no base step" in w and "0.001 s" in w and "'Reference'" in w
                   for w in sc.warnings), sc.warnings
        assert any("no algorithm" in w and "jacobi" in w for w in sc.warnings), sc.warnings
        assert_same_results(run(sc, tmp_path / name), expected)
    # and the TOML system (FMUs given by path, not ours) exports to an SSP that imports as itself
    archive2 = write_ssp(reference, tmp_path / "from_toml" / "foreign.ssp")
    assert_valid(archive2)
    assert summary(load_scenario(archive2)) == summary(reference)
    lag = expected["Lag.x"]
    assert lag[0] == 1.0 and np.isfinite(lag).all() and abs(lag[-1] - lag[0]) > 0.1
    # the CLI reads it too; inspect says what the importer makes of it
    assert main(["validate", str(archive)]) == 0
    assert main(["inspect", str(archive)]) == 0
    out = capsys.readouterr().out
    assert "3 components, 4 connections" in out and "Scale:" in out and "2 parameter values" in out
    # and its TOML export (FMUs that are not ours copied beside it) runs the same
    exported = write_toml(load_scenario(archive), tmp_path / "out" / "foreign.toml")
    text = exported.read_text("utf-8")
    assert 'fmu = "BiplaneTrajectory"' in text and 'fmu = "resources/CosimVector.fmu"' in text
    assert (tmp_path / "out" / "resources" / "CosimFirstOrder.fmu").is_file()
    assert '"Reference.pos -> Scale.u"' in text and '"Scale.y[3] -> Lag.u"' in text
    assert_same_results(run(load_scenario(exported, fmu_dir=fmu_dir, build=False),
                            tmp_path / "exported"), expected)


def test_an_archive_without_its_ssd_or_fmu_is_named(tmp_path):
    empty = tmp_path / "empty.ssp"
    with zipfile.ZipFile(empty, "w") as zf:
        zf.writestr("Other.ssd", "<x/>")
    with pytest.raises(ScenarioError, match=r"no SystemStructure.ssd in the archive \(it holds "
                                            r"Other.ssd"):
        load_scenario(empty)
    missing = tmp_path / "missing.ssp"
    with zipfile.ZipFile(missing, "w") as zf:
        zf.writestr(ssp.SSD_FILE, FOREIGN_SSD)
    with pytest.raises(ScenarioError) as info:
        load_scenario(missing)
    # the FMUs are named as members of the archive, at the lines of their components
    for model in ("BiplaneTrajectory", "CosimVector", "CosimFirstOrder"):
        (line,) = [i + 1 for i, text in enumerate(FOREIGN_SSD.splitlines())
                   if f'source="resources/{model}.fmu"' in text]
        assert any(p.startswith(f"{missing}/{ssp.SSD_FILE}:{line}: ")
                   and f"{missing}/resources/{model}.fmu not found" in p
                   for p in info.value.problems), info.value.problems


# -- another master: libcosim (and ecos) ----------------------------------------------------------
#: Bindings that differ from the FMUs' defaults: a reader that ignores them flies differently.
BINDINGS = ["plant.Ixz=0.2", "plant.mass=13.0", "plant.torque_max[3]=6.0"]


def _flight(tmp: Path, fmu_dir: Path, stop: float, bindings: list[str]) -> tuple[Path, np.ndarray]:
    """The default loop exported (``stop`` s, ``bindings`` set) and our Jacobi run of that SSP:
    ``(archive, positions every 10 ms)``."""
    sc = load_scenario(DEFAULT, Overrides(stop=stop, set=bindings), fmu_dir=fmu_dir, build=False)
    archive = write_ssp(sc, tmp / "loop.ssp")
    ours = run(load_scenario(archive, Overrides(algorithm="jacobi")), tmp / "jacobi")
    return archive, positions(ours)[1:]


@pytest.fixture(scope="module")
def default_20s(tmp_path_factory, fmu_dir):
    return _flight(tmp_path_factory.mktemp("default_20s"), fmu_dir, 20.0, [])


@pytest.fixture(scope="module")
def bound_5s(tmp_path_factory, fmu_dir, default_20s):
    """The loop with :data:`BINDINGS`, 5 s; its positions differ from the default loop's."""
    archive, ours = _flight(tmp_path_factory.mktemp("bound_5s"), fmu_dir, 5.0, BINDINGS)
    assert np.max(np.abs(ours - default_20s[1][:len(ours)])) > 1e-4
    return archive, ours


def _libcosim(archive: Path, rows: int) -> np.ndarray:
    try:
        from libcosimpy.CosimExecution import CosimExecution
        from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
        from libcosimpy.CosimObserver import CosimObserver
    except Exception as e:   # noqa: BLE001 - not installed, or its library does not load
        pytest.skip(f"libcosimpy cannot be imported ({e}); pip install libcosimpy==0.0.6")
    log_output_level(CosimLogLevel.WARNING)
    ex = CosimExecution.from_ssp_file(str(archive))    # base step from osp:FixedStepAlgorithm
    observer = CosimObserver.create_last_value()
    assert ex.add_observer(observer)
    plant = ex.slave_index_from_instance_name("plant")
    refs = {v.name.decode(): v.reference for v in ex.slave_variables(plant)}
    out = []
    for _ in range(rows):
        assert ex.step(10)
        out.append(observer.last_real_values(plant, [refs[v] for v in POSITION]))
    assert ex.status().current_time == rows * 10 ** 7
    return np.array(out)


def _ecos(archive: Path, rows: int) -> np.ndarray:
    try:
        from ecospy import EcosLib, EcosSimulation
    except Exception as e:   # noqa: BLE001 - not installed, or libtbb12 missing
        pytest.skip(f"ecospy cannot be imported ({e}); pip install ecospy==0.7.2")
    EcosLib.set_log_level("warn")
    sim = EcosSimulation(step_size=0.001, ssp_path=str(archive))
    assert sim.init(0.0, ssp.PARAMETER_SET), EcosLib.get_last_error()   # the sets by name
    out = []
    for _ in range(rows):
        sim.step(10)
        out.append([sim.get_real(f"plant::{v}") for v in POSITION])
    sim.terminate()
    sim.free()
    return np.array(out)


@pytest.mark.slow
@pytest.mark.parametrize("flight", ["default_20s", "bound_5s"])
def test_the_exported_loop_runs_in_libcosim_as_our_jacobi_run(flight, request):
    """libcosim reads the base step (OSP annotation) and the parameter sets of our SSP."""
    archive, ours = request.getfixturevalue(flight)
    diff = float(np.max(np.abs(_libcosim(archive, len(ours)) - ours)))
    print(f"\n[ssp] libcosim, exported loop ({flight}): largest position difference "
          f"{diff:.3e} m")
    assert diff < 1e-9


@pytest.mark.slow
def test_the_exported_loop_runs_in_ecos_with_its_parameter_set(bound_5s):
    archive, ours = bound_5s
    diff = float(np.max(np.abs(_ecos(archive, len(ours)) - ours)))
    print(f"\n[ssp] ecos, exported loop (bound_5s): largest position difference {diff:.3e} m")
    assert diff < 1e-9
