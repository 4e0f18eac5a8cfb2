"""``--use INSTANCE=MODEL`` and ``--step INSTANCE=S``: an instance's model or step changed on
the command line is the same run as a scenario file that says so, byte for byte; bad items are
reported with every other problem, and ``--set`` of ``fmu`` or ``step`` points to them."""
from __future__ import annotations

import json
from pathlib import Path

import pytest

from orchestration.cli import main
from orchestration.project import SCENARIO_DIR

DEFAULT = SCENARIO_DIR / "default.toml"


def _overlay(tmp_path: Path, body: str) -> Path:
    p = tmp_path / "overlay.toml"
    p.write_text(f'extends = "{DEFAULT.as_posix()}"\n{body}', encoding="utf-8")
    return p


def _run(scenario: str, out: Path, *extra: str) -> int:
    return main(["run", scenario, "--stop", "1", "--no-plots", "--quiet", "--out", str(out),
                 *extra])


@pytest.mark.parametrize("options, body", [
    (["--use", "controller=BiplaneBSC"], '[instances.controller]\nfmu = "BiplaneBSC"\n'),
    (["--step", "controller=0.005", "--step", "estimator=0.002"],
     "[instances.controller]\nstep = 0.005\n[instances.estimator]\nstep = 0.002\n"),
    (["--use", "controller=BiplaneAHC", "--set", "controller.delta=0.002"],
     '[instances.controller]\nfmu = "BiplaneAHC"\nparameters = { delta = 0.002 }\n'),
])
def test_a_change_on_the_command_line_flies_as_the_file_that_says_so(tmp_path, capsys, options,
                                                                     body):
    assert _run("default", tmp_path / "cli", *options) == 0
    assert _run(str(_overlay(tmp_path, body)), tmp_path / "file") == 0
    cli = (tmp_path / "cli" / "results.csv").read_bytes()
    assert cli == (tmp_path / "file" / "results.csv").read_bytes()
    plain = tmp_path / "plain"
    assert _run("default", plain) == 0
    assert cli != (plain / "results.csv").read_bytes()     # the change changed the flight
    meta = json.loads((tmp_path / "cli" / "metadata.json").read_text())
    changes = meta["scenario"]["changes"]
    assert meta["scenario"]["title"].endswith("[" + "; ".join(changes) + "]")
    if options[0] == "--use":
        model = options[1].partition("=")[2]
        assert changes[0] == f"controller: {model} instead of BiplaneHC"
        assert meta["instances"]["controller"]["model"] == model
    else:
        assert changes == ["controller step 0.005 s", "estimator step 0.002 s"]
        assert meta["instances"]["controller"]["ratio"] == 5
    assert "changes" not in json.loads((plain / "metadata.json").read_text())["scenario"]
    capsys.readouterr()
    assert main(["inspect", str(tmp_path / "cli")]) == 0
    assert meta["scenario"]["title"] in capsys.readouterr().out


def test_a_swapped_instance_loses_its_parameters_unless_set(tmp_path):
    """A gain of the file's HC (BSC has no pos_w) goes with its model: BSC's defaults fly."""
    tuned = _overlay(tmp_path, "[instances.controller]\nparameters = { pos_w = 4.0 }\n")
    assert _run(str(tuned), tmp_path / "tuned", "--use", "controller=BiplaneBSC") == 0
    assert _run("default", tmp_path / "plain", "--use", "controller=BiplaneBSC") == 0
    assert (tmp_path / "tuned" / "results.csv").read_bytes() == \
        (tmp_path / "plain" / "results.csv").read_bytes()
    meta = json.loads((tmp_path / "tuned" / "metadata.json").read_text())
    assert meta["instances"]["controller"]["parameters"] == {}


def test_the_same_model_is_no_change(tmp_path):
    assert _run("default", tmp_path / "same", "--use", "controller=BiplaneHC") == 0
    assert _run("default", tmp_path / "plain") == 0
    assert (tmp_path / "same" / "results.csv").read_bytes() == \
        (tmp_path / "plain" / "results.csv").read_bytes()
    meta = json.loads((tmp_path / "same" / "metadata.json").read_text())
    assert "changes" not in meta["scenario"] and "[" not in meta["scenario"]["title"]


def test_a_model_that_does_not_fit_gets_every_problem_at_once(capsys):
    status = main(["validate", "default", "--use", "plant=BiplaneHC", "--use",
                   "controler=BiplaneBSC", "--step", "estimator=abc", "--step",
                   "controller=0.0015"])
    assert status == 2
    err = capsys.readouterr().err
    assert "--use 'controler=BiplaneBSC': unknown instance 'controler'; did you mean " \
           "'controller'?" in err
    assert "--step 'estimator=abc': instance 'estimator': expected its communication step in " \
           "s, a finite number > 0" in err
    assert "instance 'controller': step 0.0015 s is not a whole multiple of the base step " \
           "0.001 s" in err
    # the plant's connections, checked against the controller it now is: one problem each
    assert "connection 'wind.force -> plant.force': instance 'plant' (model 'BiplaneHC') has " \
           "no variable 'force'" in err
    assert "connection 'controller.cmd -> plant.cmd': the destination 'plant.cmd[1]' is an " \
           "output" in err
    assert "[recording] signal 'plant.state': instance 'plant' (model 'BiplaneHC') has no " \
           "variable 'state'" in err
    assert "20 problems in the scenario" in err


@pytest.mark.parametrize("key, value, option", [("fmu", "BiplaneBSC", "--use"),
                                                ("step", "0.005", "--step")])
def test_set_of_fmu_or_step_points_to_the_option(capsys, key, value, option):
    assert main(["validate", "default", "--set", f"controller.{key}={value}"]) == 2
    err = capsys.readouterr().err
    assert f"unknown parameter '{key}' (model 'BiplaneHC'): '{key}' is not a parameter" in err
    assert f"give it with {option} controller={value}" in err


def test_a_step_that_is_neither_a_number_nor_an_assignment_is_a_usage_error(capsys):
    with pytest.raises(SystemExit) as stopped:
        main(["validate", "default", "--step", "fast"])
    assert stopped.value.code == 2
    assert "expected a base step in s (0.001) or INSTANCE=S" in capsys.readouterr().err


def test_export_writes_the_swapped_scenario(tmp_path, capsys):
    toml = tmp_path / "swapped.toml"
    assert main(["export", "default", "--toml", str(toml), "--use", "controller=BiplaneBSC",
                 "--step", "controller=0.002"]) == 0
    text = toml.read_text()
    assert 'fmu = "BiplaneBSC"' in text and "step = 0.002" in text
    assert "[controller: BiplaneBSC instead of BiplaneHC; controller step 0.002 s]" in text
    capsys.readouterr()
    assert main(["validate", str(toml)]) == 0
    assert "controller: BiplaneBSC, step 0.002 s" in capsys.readouterr().out
