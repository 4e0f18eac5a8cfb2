"""A sweep over models (``--vary controller=A,B``), ``--use`` and ``--step`` in a sweep, and
scenario names resolved as ``run`` resolves them."""
from __future__ import annotations

import csv
from pathlib import Path

from orchestration.cli import main


def _rows(out: Path) -> list[dict[str, str]]:
    with open(out / "runs.csv", newline="") as f:
        return list(csv.DictReader(f))


def test_a_model_axis_runs_each_model_as_run_use_does(tmp_path, capsys):
    out = tmp_path / "models"
    assert main(["sweep", "default", "--vary", "controller=BiplaneBSC,BiplaneAHC", "--step",
                 "controller=0.002", "--stop", "0.5", "--backend", "inprocess", "--workers", "1",
                 "--keep-traces", "--quiet", "--out", str(out)]) == 0
    rows = _rows(out)
    assert [(r["controller"], r["status"]) for r in rows] == [("BiplaneBSC", "ok"),
                                                              ("BiplaneAHC", "ok")]
    for r in rows:
        single = tmp_path / r["controller"]
        assert main(["run", "default", "--use", f"controller={r['controller']}", "--step",
                     "controller=0.002", "--stop", "0.5", "--backend", "inprocess", "--quiet",
                     "--no-plots", "--out", str(single)]) == 0
        trace = out / "runs" / "default" / r["key"] / "results.csv"
        assert trace.read_bytes() == (single / "results.csv").read_bytes()
    assert rows[0]["rmse.3d"] != rows[1]["rmse.3d"]
    # rerun: nothing to do, the keys are the same
    assert main(["sweep", "default", "--vary", "controller=BiplaneAHC,BiplaneBSC", "--step",
                 "controller=0.002", "--stop", "0.5", "--backend", "inprocess", "--workers", "1",
                 "--quiet", "--out", str(out)]) == 0
    assert "0 run now" in capsys.readouterr().out


def test_a_model_that_does_not_fit_is_refused_before_anything_runs(tmp_path, capsys):
    out = tmp_path / "bad"
    assert main(["sweep", "default", "--vary", "controller=BiplaneHC,BiplaneWind", "--stop",
                 "0.1", "--backend", "inprocess", "--quiet", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "scenario 'default'" in err and "with --use controller=BiplaneWind" in err
    assert "instance 'controller' (model 'BiplaneWind') has no variable 'cmd'" in err
    assert not (out / "runs.csv").exists()


def test_sweep_resolves_scenario_names_as_run_does(tmp_path, capsys):
    assert main(["sweep", "defualt", "--vary", "wind.mean_speed=1,2", "--quiet", "--out",
                 str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err
    assert "scenario 'defualt' not found" in err and "did you mean 'default'?" in err
    assert main(["sweep", "default", "--step", "0.002", "--vary", "wind.mean_speed=1",
                 "--quiet", "--out", str(tmp_path / "y")]) == 2
    assert "a sweep keeps each scenario's base step" in capsys.readouterr().err


def test_an_instance_alone_is_a_model_axis():
    from orchestration.study.spec import parse_vary
    assert parse_vary("controller=BiplaneBSC, 'BiplaneHC'") == ("controller",
                                                                ["BiplaneBSC", "BiplaneHC"])
