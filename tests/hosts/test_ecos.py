"""THE FMUs IN ANOTHER MASTER: ecos, through ecospy, its command line and its FMU proxy.

ecospy loads the FMUs inside this Python process (libpython is already loaded here, so no
LD_PRELOAD is needed). ecos's fixed-step algorithm is a Jacobi master (every model steps from
``t_n`` with the values transferred after the previous step); it accumulates time
(``t += h``). Variables are named ``instance::variable``.

API used (ecospy 0.7.2): ``EcosSimulationStructure().add_model(name, path_or_uri)``,
``make_real_connection("a::y", "b::u")`` (returns nothing and raises nothing on a bad name: the
endpoints are checked here by reading them), ``EcosSimulation(structure=..., step_size=h)``,
``set_real/set_integer/set_bool/set_string`` (parameter bindings before ``init``; time-table
values between steps), ``init(start_time)``, ``step(n)``, ``get_real``, ``terminate``, ``free``.

Two runs in a separate process, where pythonfmu's library needs libpython preloaded until the
native loader lands: the ``ecos simulate`` command line, and ecos's FMU proxy
(``proxyfmu://localhost?file=...``: the FMU runs in a ``proxyfmu`` child process). The wheel ships
both executables without their execute bit; copies with the bit set are used.
"""
from __future__ import annotations

import csv
import os
import subprocess
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pytest

try:
    ecospy = pytest.importorskip(
        "ecospy", reason="ecospy is not installed (pip install ecospy==0.7.2; needs libtbb12)")
except OSError as e:   # its native library is loaded at import
    pytest.skip(f"ecospy is installed but its library does not load (apt-get install libtbb12): "
                f"{e}", allow_module_level=True)

from ecospy import EcosLib, EcosSimulation, EcosSimulationStructure  # noqa: E402

import fmu_host  # noqa: E402
import host_common as hc  # noqa: E402
from components.catalog import MODELS  # noqa: E402

STEP = 1e-3
STEPS = 1000
BINARIES = Path(ecospy.__file__).resolve().parent / "binaries"


class Ecos:
    """A simulation of one model per instance; the :class:`host_common.Host` calls."""

    def __init__(self, base_step: float, models: dict[str, str], start: float = 0.0,
                 links: Sequence[tuple[str, str, str, str]] = (),
                 steps: dict[str, float] | None = None):
        EcosLib.set_log_level("warn")
        self.start = start
        self.structure = EcosSimulationStructure()
        for name, uri in models.items():
            self.structure.add_model(name, uri, (steps or {}).get(name))
        for src, s, dst, d in links:
            self.structure.make_real_connection(f"{src}::{s}", f"{dst}::{d}")
        self.sim = EcosSimulation(structure=self.structure, step_size=base_step)
        self.links = list(links)
        self.initialised = False

    def set_initial(self, instance: str, variable: str, value: Any) -> None:
        ident = f"{instance}::{variable}"
        if isinstance(value, bool):
            self.sim.set_bool(ident, value)
        elif isinstance(value, int):
            self.sim.set_integer(ident, value)
        elif isinstance(value, str):
            self.sim.set_string(ident, value)
        else:
            self.sim.set_real(ident, float(value))

    def set_input(self, instance: str, variable: str, value: float) -> None:
        self.sim.set_real(f"{instance}::{variable}", float(value))

    def step(self, n: int) -> None:
        if not self.initialised:
            assert self.sim.init(self.start), EcosLib.get_last_error()
            self.initialised = True
            for src, s, dst, d in self.links:  # a misspelt endpoint is silently not connected;
                self.sim.get_real(f"{src}::{s}")   # reading it raises (only after init)
                self.sim.get_real(f"{dst}::{d}")
        self.sim.step(n)

    def read(self, instance: str, variables: list[str]) -> list[float]:
        return [self.sim.get_real(f"{instance}::{v}") for v in variables]

    def close(self) -> None:
        if self.initialised:
            self.sim.terminate()
        self.sim.free()
        self.structure.free()


def _alone(model: str, uri: str, inputs: dict[str, float], outputs: list[str]) -> np.ndarray:
    host = Ecos(STEP, {"m": uri})
    try:
        for name, value in inputs.items():
            host.set_initial("m", name, value)
        host.step(STEPS)
        assert host.sim.get_time() == pytest.approx(1.0, abs=1e-12)
        return np.array(host.read("m", outputs))
    finally:
        host.close()


@pytest.mark.parametrize("model", list(MODELS))
def test_each_fmu_alone_matches_our_fmpy_host(model, host_fmu_dir, fmpy_reference):
    """Loads, initialises, steps 1 s with its inputs held; outputs as our host's to 1e-12."""
    inputs, expected = fmpy_reference(model, STEP, STEPS)
    outputs = list(expected)
    got = _alone(model, str(host_fmu_dir / f"{model}.fmu"), inputs, outputs)
    want = np.array([expected[n] for n in outputs])
    assert np.isfinite(got).all(), dict(zip(outputs, got))
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12, err_msg=model)
    hc.report(f"ecos {model} alone, largest output difference", hc.largest_difference(got, want),
              "")


def _fly(sc) -> dict[str, np.ndarray]:
    host = Ecos(sc.simulation.base_step, {n: str(i.path) for n, i in sc.instances.items()},
                sc.simulation.start, hc.links(sc),
                {n: i.step for n, i in sc.instances.items() if i.ratio != 1})
    try:
        return hc.drive(host, sc)
    finally:
        host.close()


@pytest.mark.slow
@pytest.mark.parametrize("name", ["default", "variant"])
def test_default_loop_matches_our_jacobi_run(name, loop_scenarios, jacobi_reference):
    """The default loop (and its variant with non-default parameters and a mass time table),
    wired from the scenario's own connection list, flown 20 s: positions as ours to 1e-9 m."""
    sc = loop_scenarios[name]
    assert len(hc.links(sc)) > 50
    ours = jacobi_reference(name)
    theirs = _fly(sc)
    np.testing.assert_allclose(theirs["time"], ours["time"], rtol=0, atol=1e-9)
    diff = hc.largest_difference(hc.positions(theirs), hc.positions(ours))
    hc.report(f"ecos {name} loop, 20 s, largest position difference vs our Jacobi run", diff)
    assert diff < 1e-9
    if name == "variant":   # the bindings and the table matter: ignoring them would show
        effect = hc.largest_difference(hc.positions(ours),
                                       hc.positions(jacobi_reference("default")))
        hc.report("variant vs default loop, largest position difference (our Jacobi runs)", effect)
        assert effect > 1e-3


# -- a separate process -------------------------------------------------------------------------
@pytest.fixture(scope="module")
def ecos_bin(tmp_path_factory) -> Path:
    """A folder with executable copies of ``ecos`` and ``proxyfmu`` (ecos looks for
    ``proxyfmu`` in the working folder, then beside its own executable)."""
    out = tmp_path_factory.mktemp("ecos_bin")
    for name in ("ecos", "proxyfmu"):
        hc.executable_copy(BINARIES / name, out)
    return out


def _cli(ecos_bin: Path, fmu: Path, cwd: Path, stop: float) -> subprocess.CompletedProcess:
    """``ecos simulate`` in ``cwd`` (its CSV lands there; ecos extracts the FMU into TMPDIR and
    leaves the folder behind when it crashes, so TMPDIR is ``cwd`` too)."""
    env = dict(os.environ, TMPDIR=str(cwd))
    return subprocess.run([str(ecos_bin / "ecos"), "simulate", "--path", str(fmu),
                           "--stopTime", repr(stop), "--stepSize", repr(STEP), "-l", "warn"],
                          cwd=cwd, env=env, capture_output=True, text=True, timeout=120)


@pytest.fixture
def separate_process(ecos_bin, host_fmu_dir, tmp_path):
    """A separate process (ecos simulate) loads these FMUs: the FMUs' binary finds a Python by
    itself. The environment is this process's: no LD_PRELOAD and no PYTHONPATH are set here (the
    FMUs need only the standard library of the Python they find)."""
    fmu = host_fmu_dir / "BiplaneTrajectory.fmu"
    probe = tmp_path / "probe"
    probe.mkdir()
    r = _cli(ecos_bin, fmu, probe, 0.01)
    assert r.returncode == 0, f"ecos simulate failed ({r.returncode}):\n{r.stdout}\n{r.stderr}"


def _read_ecos_csv(path: Path) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    with open(path, newline="") as f:
        rows = [[c.strip() for c in row] for row in csv.reader(f)]
    head, body = rows[0], rows[1:]
    cols: dict[str, np.ndarray] = {}
    for k, name in enumerate(head[2:], start=2):
        if name.endswith("[REAL]"):
            cols[name[:-len("[REAL]")].split("::", 1)[1]] = np.array([float(r[k]) for r in body])
    return np.array([int(r[0]) for r in body]), cols


def test_the_command_line_runs_an_fmu_in_its_own_process(ecos_bin, host_fmu_dir, tmp_path,
                                                         separate_process):
    """``ecos simulate --path BiplaneTrajectory.fmu``: its CSV (6 decimals, ``%f``) against our
    host, row by row."""
    model = "BiplaneTrajectory"
    r = _cli(ecos_bin, host_fmu_dir / f"{model}.fmu", tmp_path, STEPS * STEP)
    assert r.returncode == 0, f"{r.stdout}\n{r.stderr}"
    iterations, cols = _read_ecos_csv(tmp_path / f"{model}.csv")
    ex = fmu_host.Extracted.of(host_fmu_dir / f"{model}.fmu")
    ys = fmu_host.run_fmu(ex, fmu_host.Logger(), np.zeros((STEPS + 1, 0)), STEP, name="cli_ref")
    outputs = ex.names("output")
    assert set(outputs) <= set(cols) and iterations[-1] >= STEPS - 1
    got = np.column_stack([cols[n] for n in outputs])
    want = ys[iterations]
    diff = hc.largest_difference(got, want)
    hc.report(f"ecos simulate (CLI) {model}, {len(iterations)} rows, largest difference", diff, "")
    assert diff <= 5.1e-7        # the CSV's rounding to 6 decimals


def test_the_proxy_runs_an_fmu_in_a_child_process(ecos_bin, host_fmu_dir, fmpy_reference,
                                                  monkeypatch, separate_process):
    """``proxyfmu://localhost?file=BiplanePlant.fmu``: the plant stepped in a ``proxyfmu``
    child process, its inputs set and outputs read over the proxy, as our host's to 1e-12."""
    model = "BiplanePlant"
    monkeypatch.chdir(ecos_bin)        # where ecos looks for the proxyfmu executable first
    inputs, expected = fmpy_reference(model, STEP, STEPS)
    outputs = list(expected)
    got = _alone(model, f"proxyfmu://localhost?file={host_fmu_dir / f'{model}.fmu'}", inputs,
                 outputs)
    want = np.array([expected[n] for n in outputs])
    # a proxy that failed to start leaves every value at 0 without any error
    assert np.abs(got).max() > 0.0 and np.isfinite(got).all()
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)
    hc.report(f"ecos proxy {model}, largest output difference", hc.largest_difference(got, want),
              "")
