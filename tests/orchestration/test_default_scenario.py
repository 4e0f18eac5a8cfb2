"""END TO END ON THE REAL FMUs: the default scenario through the command line.

These tests build the project's FMUs into ``fmus/build/`` if they are missing or stale (the
first run takes a while) and fly the default scenario (HC + ESO + DO, light turbulence) for a
shortened time. They need every component and FMU script of the project.
"""
from __future__ import annotations

import json

import numpy as np
import pytest

from orchestration import load_scenario
from orchestration.cli import main
from orchestration.cosim.master import Master
from orchestration.cosim.observers import CsvRecorder
from orchestration.cosim.results import read_results
from orchestration.cosim.scenario import Overrides
from orchestration.project import SCENARIO_DIR

pytestmark = pytest.mark.slow


def test_default_scenario_runs_through_the_cli_and_tracks_the_reference(tmp_path, capsys):
    out = tmp_path / "default"
    assert main(["run", "default", "--stop", "12", "--out", str(out), "--quiet"]) == 0
    printed = capsys.readouterr().out
    assert f"Results: {out / 'results.csv'}" in printed and "Plots:" in printed
    for name in ("tracking", "attitude", "controls", "observer", "disturbance"):
        assert (out / f"{name}.png").is_file(), name
    r = read_results(out)
    meta = json.loads((out / "metadata.json").read_text())
    assert meta["status"] == "ok" and meta["steps_done"] == 12000
    assert {i["model"] for i in meta["instances"].values()} == {
        "BiplanePlant", "BiplaneWind", "BiplaneTrajectory", "BiplaneEstimator", "BiplaneHC"}
    assert all(i["guid"] and i["stamp"]["components_digest"] for i in meta["instances"].values())
    assert r.time[-1] == 12.0 and len(r.time) == 1201          # recorded every 10 ms
    pos = np.column_stack([r["plant.state[9]"], r["plant.state[11]"], r["plant.state[7]"]])
    err = np.linalg.norm(pos - r.vector("trajectory.pos", 3), axis=1)
    # the climb to z = -10 m over 0-10 s, in light turbulence: centimetre tracking
    assert np.sqrt(np.mean(err ** 2)) < 0.02 and err.max() < 0.05
    assert abs(pos[-1, 2] + 10.0) < 0.02
    assert np.abs(r["plant.state[5]"] - r["trajectory.yaw[1]"]).max() < 0.01
    # the wind acts: the disturbance the DO estimates is not zero
    assert np.abs(r["plant.disturbance[5]"]).max() > 1e-3


def test_fmus_and_in_process_components_give_the_same_numbers(tmp_path):
    """The same loop stepped through FMI and without it: bit-identical results."""
    runs = {}
    for backend in ("fmu", "inprocess"):
        sc = load_scenario(SCENARIO_DIR / "default.toml", Overrides(stop=2.0),
                           backend=backend)
        Master(sc, [CsvRecorder(tmp_path / backend)]).run()
        runs[backend] = read_results(tmp_path / backend)
    a, b = runs["fmu"], runs["inprocess"]
    assert list(a.signals) == list(b.signals)
    for name in a.signals:
        np.testing.assert_array_equal(a[name], b[name], err_msg=name)
