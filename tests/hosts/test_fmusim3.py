"""THE FMI 3.0 FMUs IN THE REFERENCE SIMULATOR: fmusim (Reference-FMUs v0.0.39), as FMI 2.0's.

fmusim loads each FMU in a process without Python, so the binary's FMI 3.0 front end starts the
interpreter as the FMI 2.0 one does. Each FMU runs alone, 1 s at 1 ms, with its inputs held at
one sample of the FMU tests' excitation (``fmu_host.input_sequence``): fmusim must exit 0 and
write the very CSV it writes for the FMI 2.0 FMU of the same model (byte for byte: the same
doubles printed with ``%.16g``, the time column included). fmusim's FMI 3.0 loop
(``FMI3CSSimulation.c``) and its FMI 2.0 loop compute the communication points the same way.

Not tried here: ``--final-fmu-state-file`` with an FMI 3.0 FMU. fmusim v0.0.39 passes the state
itself where ``fmi3FreeFMUState`` wants its address (the FMI 2.0 counterpart of that bug is
fixed in ``../shared/tools``, the FMI 3.0 one is not): our FMU then releases a pointer read from
inside the state object and the process dies with SIGSEGV (gdb: ``Py_DecRef(0x1)`` in
``fmi3FreeFMUState`` from ``FMISaveFMUStateToFile``). The Reference FMUs survive it by luck of
their layout. The FMI 3.0 state functions are tested through fmpy (``tests/fmus/test_fmi3.py``).

The Reference FMU BouncingBall (FMI 3.0) runs as the control.
"""
from __future__ import annotations

import subprocess
from pathlib import Path

import pytest
from fmpy import read_model_description

import fmu_host
import shared_tools
from components.catalog import MODELS, block_class
from orchestration.build import build_fmus, fmu_path

STOP = 1.0
STEP = 1e-3


@pytest.fixture(scope="module")
def fmusim() -> Path:
    return shared_tools.tool("fmusim/fmusim")


@pytest.fixture(scope="module")
def fmu3_dir(tmp_path_factory) -> Path:
    """Every model as an FMI 3.0 FMU and as an FMI 2.0 one, built from this tree."""
    out = tmp_path_factory.mktemp("fmi3_fmusim")
    build_fmus(out, list(MODELS), fmi=(2, 3))
    return out


def held(model: str, fmu: Path) -> dict[str, float]:
    names = [v.name for v in read_model_description(str(fmu)).modelVariables
             if v.causality == "input"]
    if not names:
        return {}
    u0 = fmu_host.input_sequence(block_class(model), 0)[0]
    return dict(zip(names, u0.tolist()))


def fmusim_run(exe: Path, fmu: Path, out: Path, start: dict[str, float],
               *options: str) -> subprocess.CompletedProcess:
    args = [str(exe), "--interface-type", "cs", "--stop-time", str(STOP), "--output-interval",
            str(STEP), *options]
    for name, value in start.items():
        args += ["--start-value", name, repr(value)]
    args += ["--output-file", str(out), str(fmu)]
    return subprocess.run(args, capture_output=True, text=True, timeout=300, cwd=out.parent,
                          env=shared_tools.tool_env(out.parent))


@pytest.mark.parametrize("model", list(MODELS))
def test_fmusim_runs_the_fmi3_fmu_as_it_runs_the_fmi2_one(model, fmusim, fmu3_dir, tmp_path):
    fmu3, fmu2 = fmu_path(model, fmu3_dir, fmi=3), fmu_path(model, fmu3_dir)
    start = held(model, fmu2)
    p3 = fmusim_run(fmusim, fmu3, tmp_path / "fmi3.csv", start)
    assert p3.returncode == 0, f"fmusim exited {p3.returncode}\n{p3.stdout}\n{p3.stderr}"
    p2 = fmusim_run(fmusim, fmu2, tmp_path / "fmi2.csv", start)
    assert p2.returncode == 0, p2.stderr
    text3 = (tmp_path / "fmi3.csv").read_text()
    rows = text3.splitlines()
    assert len(rows) == round(STOP / STEP) + 2            # the header, t = 0 .. 1
    assert rows[-1].startswith("1,")
    assert len(set(rows[1:])) > 2, "the outputs must move for the comparison to mean much"
    assert text3 == (tmp_path / "fmi2.csv").read_text()


def test_fmusim_shows_an_fmi3_fmu_error_and_fails(fmusim, fmu3_dir, tmp_path):
    """A parameter out of range: fmusim prints the FMU's message (through logMessage, without
    logging on) and exits with the status Error."""
    p = fmusim_run(fmusim, fmu_path("BiplanePlant", fmu3_dir, fmi=3), tmp_path / "bad.csv",
                   {"Ixx": -1.0})
    assert p.returncode == 3, p
    assert ("[Error] BiplanePlant (instance 'instance1'): invalid parameters: BiplanePlant: "
            "parameter 'Ixx' = -1.0 kg.m2 is out of range") in p.stdout + p.stderr


def test_fmusim_runs_the_fmi3_reference_fmu_as_the_control(fmusim, tmp_path):
    fmu = shared_tools.TOOLS / "reference-fmus" / "3.0" / "BouncingBall.fmu"
    if not fmu.is_file():
        pytest.skip(f"no Reference FMU {fmu}")
    p = fmusim_run(fmusim, fmu, tmp_path / "bb.csv", {})
    assert p.returncode == 0, p.stderr
    assert (tmp_path / "bb.csv").read_text().splitlines()[0].startswith('"time","h"')
