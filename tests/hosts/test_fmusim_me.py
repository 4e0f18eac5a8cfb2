"""THE MODEL EXCHANGE PLANT IN THE REFERENCE SIMULATOR: fmusim's CVode and Euler integrate it.

fmusim (Reference-FMUs v0.0.39, no Python in its process) loads ``BiplanePlant_me.fmu`` with
``--interface-type me``: its own solver calls fmi3SetTime, fmi3SetContinuousStates,
fmi3GetContinuousStateDerivatives and fmi3CompletedIntegratorStep, and handles the time events of
the held sensor noise (fmi3UpdateDiscreteStates' nextEventTime). It must exit 0, and give the
closed form of a constant yaw moment (psi = N t^2 / (2 Izz), z = 0 at T = m g); the noise it
records (after each event) is the co-simulation plant's noise at the same instants. The
Reference FMU VanDerPol (Model Exchange) runs as the control.
"""
from __future__ import annotations

import csv
import subprocess
from pathlib import Path

import numpy as np
import pytest

import shared_tools
from orchestration.build import build_fmus, fmu_path

STOP = 1.0
INTERVAL = 0.01
IZZ = 3.617


@pytest.fixture(scope="module")
def fmusim() -> Path:
    return shared_tools.tool("fmusim/fmusim")


@pytest.fixture(scope="module")
def me_dir(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("fmusim_me")
    build_fmus(out, ["BiplanePlant"], fmi=3, model_exchange=True)
    return out


def run(exe: Path, fmu: Path, out: Path, interface: str, start: dict[str, float],
        *options: str) -> dict[str, np.ndarray]:
    args = [str(exe), "--interface-type", interface, "--stop-time", str(STOP),
            "--output-interval", str(INTERVAL), *options]
    for name, value in start.items():
        args += ["--start-value", name, repr(value)]
    args += ["--output-file", str(out), str(fmu)]
    p = subprocess.run(args, capture_output=True, text=True, timeout=300, cwd=out.parent,
                       env=shared_tools.tool_env(out.parent))
    assert p.returncode == 0, f"fmusim exited {p.returncode}\n{p.stdout}\n{p.stderr}"
    with out.open() as f:
        rows = list(csv.reader(f))
    return {name: np.array([float(r[k]) for r in rows[1:]]) for k, name in enumerate(rows[0])}


@pytest.mark.parametrize("solver", ["cvode", "euler"])
def test_fmusim_integrates_the_me_plant_to_the_closed_form(fmusim, me_dir, tmp_path, solver):
    moment = 0.5
    fmu = fmu_path("BiplanePlant", me_dir, fmi=3, model_exchange=True)
    r = run(fmusim, fmu, tmp_path / "me.csv", "me", {"cmd[1]": 12.0 * 9.8, "cmd[4]": moment},
            "--solver", solver, "--tolerance", "1e-10")
    t = r["time"]
    assert len(t) == round(STOP / INTERVAL) + 1 and t[-1] == 1.0
    psi = 0.5 * moment / IZZ * t ** 2
    # fmusim's Euler steps by the output interval h: psi_n = N h^2 n (n - 1) / (2 Izz)
    expected = psi - (0.5 * moment / IZZ * INTERVAL * t if solver == "euler" else 0.0)
    assert np.max(np.abs(r["state[5]"] - expected)) < {"cvode": 1e-7, "euler": 1e-12}[solver]
    assert np.max(np.abs(r["state[7]"])) == 0.0
    assert np.array_equal(r["meas[3]"], r["state[5]"])     # no sensor noise by default


def test_fmusim_draws_the_sensor_noise_at_time_events(fmusim, me_dir, tmp_path):
    noise = {"noise_angle": 0.01, "noise_position": 0.02, "noise_period": 0.05,
             "noise_seed": 5, "cmd[2]": 0.3}
    me = run(fmusim, fmu_path("BiplanePlant", me_dir, fmi=3, model_exchange=True),
             tmp_path / "me.csv", "me", noise, "--solver", "cvode")
    cs = run(fmusim, fmu_path("BiplanePlant", me_dir, fmi=3), tmp_path / "cs.csv", "cs", noise)
    # fmusim records the outputs before and after each event: a row twice at 0.05, 0.10, ...
    t = me["time"]
    after = np.append(t[1:] != t[:-1], True)
    assert np.count_nonzero(~after) == round(STOP / 0.05)
    assert np.array_equal(t[after], cs["time"])
    held_me = (me["meas[1]"] - me["state[1]"])[after]
    held_cs = cs["meas[1]"] - cs["state[1]"]
    assert len(np.unique(np.round(held_cs, 12))) == round(STOP / 0.05) + 1   # 21 draws
    np.testing.assert_allclose(held_me, held_cs, rtol=0, atol=1e-12)


def test_fmusim_runs_the_me_reference_fmu_as_the_control(fmusim, tmp_path):
    fmu = shared_tools.TOOLS / "reference-fmus" / "3.0" / "VanDerPol.fmu"
    if not fmu.is_file():
        pytest.skip(f"no Reference FMU {fmu}")
    r = run(fmusim, fmu, tmp_path / "vdp.csv", "me", {}, "--solver", "cvode")
    assert r["time"][-1] == 1.0 and abs(r["x0"][0] - 2.0) < 1e-12
