"""The figures of a run, drawn from real runs of the project's blocks: the tracking error beside
the trajectory, the time at the limits marked, the adaptation figure for adaptive controllers
only with the true 1/m, every figure titled with the scenario."""
from __future__ import annotations

import struct
from pathlib import Path

import numpy as np
import pytest

from orchestration.cli import main
from orchestration.cosim.results import read_results
from orchestration.plots import figure_title, plot_results, true_mass
from orchestration.project import SCENARIO_DIR


def png_size(path: Path) -> tuple[int, int]:
    head = path.read_bytes()[:24]
    assert head[:8] == b"\x89PNG\r\n\x1a\n"
    return struct.unpack(">II", head[16:24])


def red_pixels(path: Path) -> int:
    """Pixels of the limit marks (tab:red, solid or as the light band) in a PNG."""
    import matplotlib.image as mpimg

    img = (mpimg.imread(path)[:, :, :3] * 255).astype(int)
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    return int(np.sum((r > 190) & (r - g > 35) & (r - b > 35) & (abs(g - b) < 25)))


def run(out: Path, *extra: str, scenario: str = "default", stop: str = "3") -> list[str]:
    assert main(["run", scenario, "--stop", stop, "--out", str(out), "--quiet",
                 "--backend", "inprocess", *extra]) == 0
    return sorted(p.name for p in out.glob("*.png"))


def test_hc_has_no_adaptation_figure_and_the_error_panel_is_beside_the_track(tmp_path, capsys):
    names = run(tmp_path / "hc")
    assert names == ["attitude.png", "controls.png", "disturbance.png", "observer.png",
                     "tracking.png"]                      # HC does not adapt: no adaptation.png
    # two columns (trajectory | error) are wider than the one-column figures
    assert png_size(tmp_path / "hc" / "tracking.png")[0] > \
        1.3 * png_size(tmp_path / "hc" / "attitude.png")[0]
    r = read_results(tmp_path / "hc")
    assert figure_title(r, "Tracking") == \
        "Tracking\nHC + ESO + DO, default trajectory, light turbulence, 12 kg"


def test_saturation_is_marked_on_the_command_plot(tmp_path, capsys):
    run(tmp_path / "free")
    run(tmp_path / "limited", "--set", "plant.torque_max[1]=4")
    free = red_pixels(tmp_path / "free" / "controls.png")
    limited = red_pixels(tmp_path / "limited" / "controls.png")
    m = read_results(tmp_path / "limited").metrics
    assert m["limit_share"]["L"] > 0.3 and read_results(tmp_path / "free").metrics[
        "limit_share"]["L"] == 0.0
    assert limited > 20 * max(free, 50), (free, limited)


def test_adaptive_controller_gets_the_figure_with_the_true_mass(tmp_path, capsys):
    # AHC under a mass step 18 -> 12 kg at 1 s, the mass not recorded: the truth comes from
    # the time table in the metadata
    scen = tmp_path / "ahc.toml"
    scen.write_text(f'extends = "{(SCENARIO_DIR / "mass_change_ahc.toml").as_posix()}"\n'
                    'title = "AHC, mass 18 -> 12 kg at 1 s"\n'
                    '[[timetable]]\ntarget = "plant.mass"\ntimes = [0.0, 1.0]\n'
                    'values = [18.0, 12.0]\ninterpolation = "hold"\n'
                    '[recording]\ninterval = 0.01\n'
                    'signals = ["plant.state", "trajectory.pos", "controller.lambda_hat"]\n')
    names = run(tmp_path / "ahc", scenario=str(scen), stop="2")
    assert "adaptation.png" in names
    r = read_results(tmp_path / "ahc")
    assert "plant.mass" not in r
    m = true_mass(r)
    assert m[r.time < 1.0 - 1e-9] == pytest.approx(18.0) and m[r.time >= 1.0] == pytest.approx(12.0)
    assert figure_title(r, "x") == "x\nAHC, mass 18 -> 12 kg at 1 s"
    # the figures are the same drawn again from the folder
    for p in plot_results(tmp_path / "ahc"):
        assert p.stat().st_size > 5000


def test_a_swapped_in_adaptive_controller_gets_the_figure_titled_with_the_swap(tmp_path, capsys):
    names = run(tmp_path / "swap", "--use", "controller=BiplaneAHC", stop="1")
    assert "adaptation.png" in names
    r = read_results(tmp_path / "swap")
    assert "BiplaneAHC instead of BiplaneHC" in figure_title(r, "Adaptation")
    assert true_mass(r) == pytest.approx(np.full(len(r.time), 12.0))   # the plant's parameter
