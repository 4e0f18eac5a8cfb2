"""Scenario overlays (``extends``): how tables merge, where each problem is placed (the base's file
and line, or the overlay's), the errors of a chain, and the shipped overlays: each paper run is
exactly the scenario it was when written out in full, and each is short."""
from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

if sys.version_info >= (3, 11):
    import tomllib
else:
    import tomli as tomllib

from orchestration import load_scenario
from orchestration.cli import main
from orchestration.cosim.overlay import read_tables
from orchestration.cosim.scenario import ScenarioError
from orchestration.project import SCENARIO_DIR
from orchestration.toml_export import write_toml

PAPER_DIR = SCENARIO_DIR / "paper"
DEFAULT = SCENARIO_DIR / "default.toml"


def write(folder: Path, name: str, text: str) -> Path:
    p = folder / name
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text(text, encoding="utf-8")
    return p


def line_of(path: Path, needle: str) -> int:
    """The line (1-based) of the first line of ``path`` holding ``needle``."""
    for n, line in enumerate(path.read_text(encoding="utf-8").splitlines(), start=1):
        if needle in line:
            return n
    raise AssertionError(f"{needle!r} not in {path}")


def form(sc) -> dict:
    """Everything a run depends on, comparable between two loaded scenarios (values with their
    types: 1 and 1.0 differ)."""
    return {"simulation": sc.simulation, "title": sc.title, "description": sc.description,
            "instances": [(n, i.path, i.step, i.ratio, i.model_name,
                           {k: (type(v).__name__, v) for k, v in i.parameters.items()})
                          for n, i in sc.instances.items()],
            "connections": sc.connections, "timetables": sc.timetables,
            "recording": sc.recording, "warnings": sc.warnings}


def problems(path: Path) -> list[str]:
    with pytest.raises(ScenarioError) as info:
        load_scenario(path, backend="inprocess")
    return info.value.problems


# -- merging --------------------------------------------------------------------------------------
BASE = """
title = "base"
connections = ["a.y -> b.u", "b.y -> a.u"]

[simulation]
stop = 10.0
base_step = 0.1

[instances.a]
fmu = "A"
step = 0.2
parameters = { k = 1.0, v = [1.0, 2.0], keep = "yes" }

[instances.b]
fmu = "B"

[recording]
interval = 0.5
signals = ["a", "b"]
"""


def test_tables_merge_key_by_key_and_arrays_are_replaced_whole(tmp_path):
    write(tmp_path, "base.toml", BASE)
    over = write(tmp_path, "over.toml", """
extends = "base.toml"
title = "over"
connections = ["a.y -> b.u"]

[simulation]
stop = 20.0

[instances.a]
fmu = "A2"
parameters = { k = 2.0, v = [3.0], new = true }

[recording]
signals = ["a.y"]
""")
    raw = read_tables(over).raw
    assert "extends" not in raw
    assert raw["title"] == "over"
    assert raw["connections"] == ["a.y -> b.u"]                       # replaced, not appended
    assert raw["simulation"] == {"stop": 20.0, "base_step": 0.1}       # one key changed
    assert raw["instances"]["a"] == {"fmu": "A2", "step": 0.2,
                                     "parameters": {"k": 2.0, "v": [3.0], "keep": "yes",
                                                    "new": True}}
    assert raw["instances"]["b"] == {"fmu": "B"}
    assert raw["recording"] == {"interval": 0.5, "signals": ["a.y"]}


def test_a_chain_merges_from_the_root_base_outwards(tmp_path):
    write(tmp_path, "base.toml", BASE)
    write(tmp_path, "sub/middle.toml", 'extends = "../base.toml"\ntitle = "middle"\n'
                                       '[instances.a]\nparameters = { k = 2.0 }\n')
    top = write(tmp_path, "top.toml", 'extends = "sub/middle.toml"\n'
                                      '[instances.a]\nparameters = { keep = "no" }\n')
    tables = read_tables(top)
    assert tables.raw["title"] == "middle"
    assert tables.raw["instances"]["a"]["parameters"] == {"k": 2.0, "v": [1.0, 2.0],
                                                          "keep": "no"}
    assert [p.name for p in tables.files] == ["top.toml", "middle.toml", "base.toml"]


def test_remove_takes_keys_out_of_the_base_and_a_removed_table_may_be_stated_again(tmp_path):
    write(tmp_path, "base.toml", BASE)
    over = write(tmp_path, "over.toml", """
extends = "base.toml"
remove = ["instances.a.parameters.k", 'instances.a.parameters."v"', "instances.b", "recording"]
[instances.b]
fmu = "B2"
""")
    tables = read_tables(over)
    assert tables.problems == []
    assert tables.raw["instances"]["a"]["parameters"] == {"keep": "yes"}
    assert tables.raw["instances"]["b"] == {"fmu": "B2"}                 # nothing of the base's
    assert "recording" not in tables.raw


def test_remove_of_a_key_the_base_lacks_names_the_overlay_line_and_the_nearest_key(tmp_path):
    write(tmp_path, "base.toml", BASE)
    over = write(tmp_path, "over.toml", 'extends = "base.toml"\nremove = [\n'
                                        '    "instances.a.parameters.kk",\n    "a b",\n]\n')
    found = read_tables(over).problems
    assert len(found) == 2, found
    assert found[0].startswith(f"{over}:3: remove 'instances.a.parameters.kk': the base")
    assert "no key 'kk' in instances.a.parameters; did you mean 'k'" in found[0]
    assert found[1].startswith(f"{over}:4: remove 'a b': not a dotted key")
    # reported with the loader's problems, all at once
    assert f"{over}:3: remove" in str(pytest.raises(ScenarioError, load_scenario, over,
                                                    backend="inprocess").value)


def test_remove_without_extends_is_a_problem(tmp_path):
    p = write(tmp_path, "s.toml", 'remove = ["title"]\n' + BASE)
    assert read_tables(p).problems == [f"{p}:1: 'remove' takes keys out of a base, and this "
                                       f"file extends none"]


def test_fmu_paths_of_a_base_in_another_folder_are_rebased_onto_the_overlay(tmp_path):
    write(tmp_path, "lib/base.toml", BASE.replace('fmu = "A"', 'fmu = "fmus/a.fmu"'))
    over = write(tmp_path, "runs/over.toml", 'extends = "../lib/base.toml"\n')
    raw = read_tables(over).raw
    assert raw["instances"]["a"]["fmu"] == "../lib/fmus/a.fmu"
    assert (over.parent / raw["instances"]["a"]["fmu"]).resolve() == \
        (tmp_path / "lib" / "fmus" / "a.fmu").resolve()
    assert raw["instances"]["b"]["fmu"] == "B"                          # a model name stays


# -- errors of a chain ----------------------------------------------------------------------------
def test_a_missing_base_names_the_overlay_its_extends_line_and_the_path_tried(tmp_path):
    over = write(tmp_path, "over.toml", '# an overlay\ntitle = "x"\nextends = "nope/base.toml"\n')
    with pytest.raises(ScenarioError) as info:
        load_scenario(over, backend="inprocess")
    assert info.value.problems == [
        f"{over}:3: extends = 'nope/base.toml': cannot read the base scenario "
        f"{tmp_path / 'nope' / 'base.toml'}: no such file"]


def test_a_cycle_is_an_error_naming_every_file_of_it(tmp_path):
    a = write(tmp_path, "a.toml", 'extends = "b.toml"\n')
    b = write(tmp_path, "b.toml", 'title = "b"\nextends = "a.toml"\n')
    with pytest.raises(ScenarioError) as info:
        read_tables(a)
    (msg,) = info.value.problems
    assert msg == (f"{b}:2: extends = 'a.toml': the bases make a cycle: "
                   f"{a.resolve()} -> {b.resolve()} -> {a.resolve()}")
    itself = write(tmp_path, "self.toml", 'extends = "self.toml"\n')
    with pytest.raises(ScenarioError, match="cycle"):
        read_tables(itself)


def test_a_bad_extends_and_a_base_that_is_not_toml_are_named(tmp_path):
    p = write(tmp_path, "s.toml", "extends = 3\n")
    with pytest.raises(ScenarioError, match=rf"{p}:1: extends = 3: expected the path"):
        read_tables(p)
    base = write(tmp_path, "base.toml", "title = \n")
    over = write(tmp_path, "over.toml", 'extends = "base.toml"\n')
    with pytest.raises(ScenarioError, match=rf"{base}: not valid TOML"):
        read_tables(over)


# -- where problems are placed --------------------------------------------------------------------
def test_a_problem_names_the_line_of_its_value_in_a_plain_file(tmp_path):
    p = write(tmp_path, "s.toml", DEFAULT.read_text(encoding="utf-8")
              .replace('"plant.meas -> estimator.meas"', '"plant.meass -> estimator.meas"')
              .replace('algorithm = "gauss-seidel"', 'algorithm = "jacobbi"'))
    found = problems(p)
    assert len(found) == 2, found
    assert f"{p}:{line_of(p, 'jacobbi')}: [simulation]: unknown algorithm" in found[0]
    assert found[1].startswith(f"{p}:{line_of(p, 'plant.meass')}: connection 'plant.meass")


def test_each_problem_names_the_base_or_the_overlay_that_wrote_the_value(tmp_path):
    """Two problems in values the base gives, two in values the overlay gives (one in a table
    both write: the estimator's parameters merge), all reported at once."""
    base = write(tmp_path, "base.toml", DEFAULT.read_text(encoding="utf-8")
                 .replace('"plant.meas -> estimator.meas"', '"plant.meass -> estimator.meas"')
                 .replace("parameters = { mass = 12.0 }", "parameters = { mass = -5.0 }")
                 .replace('fmu = "BiplaneEstimator"      # ESO + DO',
                          'fmu = "BiplaneEstimator"\nparameters = { L_position = -1.0 }'))
    over = write(tmp_path, "over.toml", """extends = "base.toml"
title = "an overlay with problems"

[simulation]
algorithm = "jacobbi"

[instances.plant]
step = 0.001

[instances.estimator]
parameters = { do_enabled = 3 }
""")
    found = problems(over)
    assert len(found) == 5, found
    expected = {
        "unknown algorithm": (over, "jacobbi"),
        "no variable 'meass'": (base, "plant.meass"),
        "input 'mass' = -5.0": (base, "mass = -5.0"),
        "'L_position' = -1.0": (base, "L_position = -1.0"),
        "'do_enabled' is Boolean": (over, "do_enabled = 3"),
    }
    for piece, (file, needle) in expected.items():
        (msg,) = [m for m in found if piece in m]
        assert msg.startswith(f"{file}:{line_of(file, needle)}: "), (piece, msg)


def test_a_warning_about_an_instance_names_the_file_that_last_wrote_its_table(tmp_path):
    links = tomllib.loads(DEFAULT.read_text(encoding="utf-8"))["connections"]
    kept = [c for c in links if c not in ("wind.force -> plant.force",
                                          "trajectory.yaw -> controller.yaw")]
    over = write(tmp_path, "over.toml", f'extends = "{DEFAULT.as_posix()}"\n'
                                        f"connections = {json.dumps(kept)}\n\n"
                                        "[instances.plant]\nstep = 0.001\n")
    warnings = load_scenario(over, backend="inprocess").warnings
    assert len(warnings) == 2, warnings
    (plant,) = [w for w in warnings if "'force'" in w]
    (controller,) = [w for w in warnings if "'yaw'" in w]
    assert plant.startswith(f"{over}:{line_of(over, '[instances.plant]')}: instance 'plant'")
    assert controller.startswith(
        f"{DEFAULT}:{line_of(DEFAULT, '[instances.controller]')}: instance 'controller'")


def test_a_command_line_override_is_placed_at_the_option_not_a_line(tmp_path):
    from orchestration.cosim.scenario import Overrides

    with pytest.raises(ScenarioError) as info:
        load_scenario(DEFAULT, Overrides(set=["estimator.do_enabled=3"]), backend="inprocess")
    assert info.value.problems == ["--set 'estimator.do_enabled=3': instance 'estimator': "
                                   "parameter 'do_enabled' is Boolean; 3 is not a Boolean value"]


# -- the shipped overlays -------------------------------------------------------------------------
#: The paper's runs as they were written out in full before they became overlays of
#: paper/base.toml: one text, with what differs between the runs left open. A deliberate change
#: to the base changes this too.
FULL_FORM = """
title = "{title}"
description = "{description}"
connections = [
    "trajectory.pos -> controller.pos",
    "trajectory.vel -> controller.vel",
    "trajectory.acc -> controller.acc",
    "trajectory.yaw -> controller.yaw",
    "controller.cmd -> plant.cmd",
    "plant.meas -> estimator.meas",
    "plant.applied -> estimator.applied",
    "controller.lambda_hat -> estimator.inv_mass",
    "estimator.zeta1 -> controller.zeta1",
    "estimator.zeta2 -> controller.zeta2",
    "estimator.dhat -> controller.dhat",
    "plant.state[9] -> wind.position[1]",
    "plant.state[11] -> wind.position[2]",
    "plant.state[7] -> wind.position[3]",
    "plant.state[10] -> wind.velocity[1]",
    "plant.state[12] -> wind.velocity[2]",
    "plant.state[8] -> wind.velocity[3]",
    "plant.state[1] -> wind.attitude[1]",
    "plant.state[3] -> wind.attitude[2]",
    "plant.state[5] -> wind.attitude[3]",
    "wind.force -> plant.force",
    "wind.moment -> plant.moment",
]

[simulation]
start = 0.0
stop = 180.0
base_step = 0.001
algorithm = "gauss-seidel"

[instances.trajectory]
fmu = "BiplaneTrajectory"

[instances.plant]
fmu = "BiplanePlant"
{plant_parameters}

[instances.wind]
fmu = "BiplaneWind"
parameters = {{ model = "von_karman_8785c", intensity = "light", mean_speed = 3.0, seed = 1 }}

[instances.estimator]
fmu = "BiplaneEstimator"
parameters = {{ do_enabled = {do} }}

[instances.controller]
fmu = "Biplane{controller}"
{timetable}
[recording]
interval = 0.01
signals = [
    "plant.state",
    "plant.applied",
    "plant.disturbance",
    "plant.mass",
    "controller.cmd",
    "controller.att_des",
    "controller.lambda_hat",
    "estimator.zeta1",
    "estimator.zeta2",
    "estimator.dhat",
    "trajectory.pos",
    "trajectory.yaw[1]",
]
"""
DESCRIPTION = ("Section 5 of the paper by co-simulation, model.md defaults; the paper runner "
               "sets wind.seed")
MASS_CHANGE = """
[[timetable]]
target = "plant.mass"
times = [0.0, 50.0, 80.0]
values = [18.0, 12.0, 18.0]
interpolation = "hold"
"""
#: run -> (title, controller, DO on, mass change)
RUNS = {
    "bsc": ("ESO + BSC without DO under wind (Fig. 4)", "BSC", False, False),
    "bsc_do": ("ESO + BSC + DO under wind (Figs. 4, 6, 7)", "BSC", True, False),
    "itsmc": ("ESO + ITSMC without DO under wind (Fig. 5)", "ITSMC", False, False),
    "itsmc_do": ("ESO + ITSMC + DO under wind (Figs. 5, 6, 7)", "ITSMC", True, False),
    "hc_do": ("ESO + HC + DO under wind (Figs. 6, 7)", "HC", True, False),
    "absc": ("ESO + ABSC without DO, mass 18 -> 12 -> 18 kg, under wind (mass-estimate report)",
             "ABSC", False, True),
    "absc_do": ("ESO + ABSC + DO, mass 18 -> 12 -> 18 kg, under wind (Figs. 8-10)", "ABSC", True,
                True),
    "ahc": ("ESO + AHC without DO, mass 18 -> 12 -> 18 kg, under wind (mass-estimate report)",
            "AHC", False, True),
    "ahc_do": ("ESO + AHC + DO, mass 18 -> 12 -> 18 kg, under wind (Figs. 8-10)", "AHC", True,
               True),
}


def test_the_manifest_runs_are_the_overlays_checked_here():
    manifest = tomllib.loads((PAPER_DIR / "paper.toml").read_text(encoding="utf-8"))
    assert {Path(r["scenario"]).stem for r in manifest["runs"].values()} == set(RUNS)


@pytest.mark.parametrize("run", RUNS)
def test_each_paper_run_is_exactly_its_full_form(run, tmp_path):
    title, controller, do, mass_change = RUNS[run]
    full = write(tmp_path, f"{run}.toml", FULL_FORM.format(
        title=title, description=DESCRIPTION, controller=controller, do=str(do).lower(),
        plant_parameters="" if mass_change else "parameters = { mass = 12.0 }",
        timetable=MASS_CHANGE if mass_change else ""))
    overlay = PAPER_DIR / f"{run}.toml"
    assert "extends" in tomllib.loads(overlay.read_text(encoding="utf-8"))
    assert form(load_scenario(overlay, backend="inprocess")) == \
        form(load_scenario(full, backend="inprocess"))


def test_the_mass_change_scenario_is_the_default_with_what_it_changes():
    default = load_scenario(DEFAULT, backend="inprocess")
    mass = load_scenario(SCENARIO_DIR / "mass_change_ahc.toml", backend="inprocess")
    assert mass.instances["controller"].model_name == "BiplaneAHC"
    assert mass.instances["plant"].parameters == {}
    assert [(t.target, t.variable, t.times, t.values, t.interpolation) for t in mass.timetables] \
        == [("plant", "mass", (0.0, 50.0, 80.0), (18.0, 12.0, 18.0), "hold")]
    assert [s for s in mass.recording.signals if s not in default.recording.signals] == \
        [("plant", "mass")]
    assert mass.connections == default.connections and mass.simulation == default.simulation
    for name in ("trajectory", "wind", "estimator"):
        assert mass.instances[name].parameters == default.instances[name].parameters


def _overlays() -> list[Path]:
    return sorted(p for p in SCENARIO_DIR.rglob("*.toml")
                  if "extends" in tomllib.loads(p.read_text(encoding="utf-8")))


def test_the_paper_overlays_are_short():
    paper = [p for p in _overlays() if p.parent == PAPER_DIR]
    assert {p.stem for p in paper} == set(RUNS) | {"mass_change"}
    for p in paper:
        assert len(p.read_text(encoding="utf-8").splitlines()) <= 15, p


@pytest.mark.parametrize("path", _overlays(), ids=lambda p: p.stem)
def test_the_merged_text_of_an_overlay_is_the_same_scenario(path, tmp_path):
    tables = read_tables(path)
    assert len(tables.files) > 1 and tables.problems == []
    flat = write(tmp_path, path.name, tables.merged_text)
    assert "extends" not in tomllib.loads(flat.read_text(encoding="utf-8"))
    assert form(load_scenario(flat, backend="inprocess")) == \
        form(load_scenario(path, backend="inprocess"))


# -- the commands see the merged scenario ---------------------------------------------------------
COUPLED = """
title = "coupled"
connections = ["a.x -> b.u", "b.x -> a.u"]
[simulation]
stop = 1.0
base_step = 0.1
algorithm = "jacobi"
[instances.a]
fmu = "{CosimFirstOrder}"
[instances.b]
fmu = "{CosimFirstOrder}"
parameters = { k = 1.5 }
[recording]
signals = ["a.x", "b.x"]
"""


@pytest.fixture
def coupled_overlay(write_scenario) -> Path:
    write_scenario(COUPLED, "base.toml")
    return write_scenario('extends = "base.toml"\ntitle = "overlay"\n'
                          '[instances.a]\nparameters = { k = 2.0 }\n', "over.toml")


def test_validate_run_inspect_and_export_see_the_merged_scenario(coupled_overlay, tmp_path,
                                                                 capsys):
    assert main(["validate", str(coupled_overlay)]) == 0
    assert "OK: 2 instances, 2 connections" in capsys.readouterr().out

    out = tmp_path / "res"
    assert main(["run", str(coupled_overlay), "--out", str(out), "--stop", "0.5",
                 "--quiet", "--no-plots"]) == 0
    meta = json.loads((out / "metadata.json").read_text())
    assert meta["instances"]["a"]["parameters"] == {"k": 2.0}
    assert meta["instances"]["b"]["parameters"] == {"k": 1.5}
    content = tomllib.loads(meta["scenario"]["content"])      # the merged scenario, in full
    assert "extends" not in content and content["connections"] == ["a.x -> b.u", "b.x -> a.u"]
    capsys.readouterr()

    assert main(["inspect", str(coupled_overlay)]) == 0
    shown = tomllib.loads(capsys.readouterr().out)
    assert shown["title"] == "overlay" and shown["instances"]["b"]["parameters"] == {"k": 1.5}

    exported = tmp_path / "elsewhere" / "full.toml"
    assert main(["export", str(coupled_overlay), "--toml", str(exported)]) == 0
    assert "extends" not in tomllib.loads(exported.read_text(encoding="utf-8"))
    assert form(load_scenario(exported)) == form(load_scenario(coupled_overlay))


def test_export_of_a_paper_overlay_writes_the_whole_scenario(tmp_path):
    sc = load_scenario(PAPER_DIR / "absc.toml", backend="inprocess")
    out = write_toml(sc, tmp_path / "absc_full.toml")
    raw = tomllib.loads(out.read_text(encoding="utf-8"))
    assert "extends" not in raw and len(raw["instances"]) == 5 and raw["timetable"]
    assert form(load_scenario(out, backend="inprocess")) == form(sc)


def test_a_study_keys_an_overlay_by_its_merged_content_and_ships_it_whole(tmp_path):
    from orchestration.cosim.overlay import merged_text
    from orchestration.study.plan import scenario_hash

    base = write(tmp_path, "base.toml", BASE)
    over = write(tmp_path, "over.toml", 'extends = "base.toml"\ntitle = "over"\n')
    before = scenario_hash(over)
    base.write_text("# a comment changes nothing\n" + BASE, encoding="utf-8")
    assert scenario_hash(over) == before
    base.write_text(BASE.replace("stop = 10.0", "stop = 11.0"), encoding="utf-8")
    assert scenario_hash(over) != before
    # what a worker without the files gets: the whole scenario, no extends
    shipped = tomllib.loads(merged_text(over))
    assert "extends" not in shipped and shipped["simulation"]["stop"] == 11.0
    assert merged_text(base) is None           # a plain file is shipped as it is
