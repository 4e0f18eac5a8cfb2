"""The command line maps its arguments onto the library: validate, run (with overrides), plot,
inspect; exit status 2 for an invalid scenario."""
from __future__ import annotations

import json

from orchestration.cli import main, scenario_file

COUPLED = """
connections = ["a.x -> b.u", "b.x -> a.u"]
[simulation]
stop = 1.0
base_step = 0.1
algorithm = "jacobi"
[instances.a]
fmu = "{CosimFirstOrder}"
[instances.b]
fmu = "{CosimFirstOrder}"
[recording]
signals = ["a.x", "b.x"]
"""


def test_validate_prints_the_plan_or_every_problem(write_scenario, capsys):
    good = write_scenario(COUPLED)
    assert main(["validate", str(good)]) == 0
    out = capsys.readouterr().out
    assert "OK: 2 instances, 2 connections" in out and "order: a -> b" in out
    bad = write_scenario(COUPLED.replace("a.x -> b.u", "a.xx -> b.u"), "bad.toml")
    assert main(["validate", str(bad), "--stop", "-1"]) == 2
    err = capsys.readouterr().err
    assert "2 problems" in err and "no variable 'xx'" in err and "not after the start time" in err


def test_validate_never_builds_a_missing_fmu_it_reports_it(tmp_path, capsys):
    empty = tmp_path / "no_fmus"
    empty.mkdir()
    assert main(["validate", "default", "--fmu-dir", str(empty)]) == 2
    err = capsys.readouterr().err
    assert "FMU of model 'BiplanePlant' not found" in err and "biplane-cosim build" in err
    assert list(empty.iterdir()) == []         # nothing was built


def test_run_applies_the_overrides_and_reports_where_the_results_are(write_scenario, tmp_path,
                                                                    capsys):
    out = tmp_path / "res"
    status = main(["run", str(write_scenario(COUPLED)), "--out", str(out), "--stop", "0.5",
                   "--step", "0.05", "--algorithm", "gauss-seidel", "--set", "a.k=2",
                   "--set", "b.x0=0.5", "--quiet"])
    assert status == 0
    printed = capsys.readouterr().out
    assert f"Results: {out / 'results.csv'}" in printed and "metadata.json" in printed
    meta = json.loads((out / "metadata.json").read_text())
    assert (meta["stop"], meta["base_step"], meta["algorithm"]) == (0.5, 0.05, "gauss-seidel")
    assert meta["instances"]["a"]["parameters"] == {"k": 2.0}
    assert meta["instances"]["b"]["parameters"] == {"x0": 0.5}
    assert meta["status"] == "ok" and meta["rows"] == 11 and meta["steps_done"] == 10
    assert "content" in meta["scenario"] and "a.x -> b.u" in meta["scenario"]["content"]


def test_plot_draws_the_figures_whose_signals_were_recorded(write_scenario, tmp_path, capsys):
    path = write_scenario("""
        connections = ["plant.applied -> plant.cmd"]
        [simulation]
        stop = 0.2
        base_step = 0.01
        [instances.plant]
        fmu = "BiplanePlant"
        parameters = { mass = 12.0, force = [0.0, 0.0, 0.0], moment = [0.0, 0.0, 0.0] }
        [recording]
        signals = ["plant.state", "plant.applied"]
        """)
    out = tmp_path / "plant"
    assert main(["run", str(path), "--out", str(out), "--backend", "inprocess", "--quiet",
                 "--no-plots"]) == 0
    capsys.readouterr()
    assert main(["plot", str(out)]) == 0
    files = capsys.readouterr().out.split()
    names = {f.rsplit("/", 1)[-1] for f in files}
    # plant state recorded: tracking and attitude; applied commands: controls; no estimator,
    # no controller: no observer, disturbance or adaptation figures
    assert names == {"tracking.png", "attitude.png", "controls.png"}
    assert all((out / n).stat().st_size > 1000 for n in names)


def test_inspect_lists_variables_units_and_start_values(test_fmus, capsys):
    assert main(["inspect", str(test_fmus["CosimVector"])]) == 0
    out = capsys.readouterr().out
    assert "CosimVector" in out and "inputs:" in out and "outputs:" in out
    assert "offset[3]" in out and "u[1]" in out and "y[2]" in out
    assert main(["inspect", "NoSuchModel"]) == 2


def test_shipped_scenarios_are_found_by_name():
    assert scenario_file("default").name == "default.toml"
    assert scenario_file("default").is_file()
