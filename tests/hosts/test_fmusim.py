"""THE FMUs IN THE REFERENCE SIMULATOR: fmusim (Modelica Association, Reference-FMUs v0.0.39).

fmusim is a C program (``../shared/tools/fmusim/fmusim``): it loads each FMU in a process without
Python, so our native loader starts the interpreter. Its co-simulation loop
(``fmusim/FMI2CSSimulation.c``) is the one of fmpy's ``simulate_fmu`` (``simulateCS``): step
``k`` ends at ``start + (k + 1) * output_interval``, the inputs are the start values given with
``--start-value`` (set after instantiation, before initialisation, held), the outputs are
recorded after each step. So both must give the same numbers, and the only difference allowed is
fmusim's CSV: each Float64 is written with ``%.16g`` (``fmusim/FMIRecorder.c``), 16 significant
digits, so a value ``x`` comes back within ``0.5 * 10**(E - 15)`` (``E`` the decimal exponent of
``x``) plus the half unit in the last place of reading the text back (:func:`csv_tolerance`).

Every FMU runs twice: with its inputs left at their start values (what ``fmusim X.fmu`` does),
where the plant and the five controllers sit in an exact hover equilibrium (no output moves), and
with its inputs held at one sample of the FMU tests' excitation (``fmu_host.input_sequence``), so
that the outputs move.

State: ``--final-fmu-state-file`` saves the serialised FMU state after the last step and
``--initial-fmu-state-file`` restores it right after instantiation (no initialisation), the run
then starting at ``--start-time``. The step is 2**-10 s there, so that the restored run's
communication points ``t1 + k * h`` are the same doubles as the uninterrupted run's
``(n1 + k) * h``; with 1 ms they differ by up to 1.1e-16 s, and the step sizes with them, which
moved the controllers' outputs by up to 6.4e-13 (measured) without any error in the state.

The Reference FMU BouncingBall runs through the same tests as a control: a failure on it is the
tool's, not ours.
"""
from __future__ import annotations

import csv
import subprocess
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu

import fmu_host
import host_common as hc
import shared_tools
from components.catalog import MODELS, block_class

STOP = 1.0
STEP = 1e-3                 # s, the comparison with fmpy: 1000 steps
STATE_STEP = 2.0 ** -10     # s, the state runs: 1024 steps, every communication point exact
STATE_T1 = 0.5              # s, where the state is saved (step 512)
REFERENCE = "BouncingBall"  # the control, from shared/tools/reference-fmus/2.0/

EXCITED = [m for m in MODELS if block_class(m).inputs]   # the FMUs that have inputs
#: ``(model, excited)``: every FMU with its start values, and those with inputs excited too.
RUNS = [*((m, False) for m in [*MODELS, REFERENCE]), *((m, True) for m in EXCITED)]


@pytest.fixture(scope="module")
def fmusim() -> Path:
    return shared_tools.tool("fmusim/fmusim")


def fmu_of(model: str, host_fmu_dir: Path) -> Path:
    if model == REFERENCE:
        return shared_tools.reference_fmu(model)
    return host_fmu_dir / f"{model}.fmu"


def held_inputs(model: str, fmu: Path, excited: bool) -> dict[str, float]:
    """Input name -> value: nothing (the start values stay) or one excitation sample."""
    if not excited:
        return {}
    names = [v.name for v in read_model_description(str(fmu)).modelVariables
             if v.causality == "input"]
    u0 = fmu_host.input_sequence(block_class(model), 0)[0]
    assert len(names) == len(u0)
    return dict(zip(names, u0.tolist()))


def run_fmusim(exe: Path, fmu: Path, tmp: Path, name: str, *options: str,
               start_values: dict[str, float] | None = None) -> tuple[list[str], list[list[str]]]:
    """fmusim in co-simulation, exit 0 asserted: the CSV's header and rows, as text."""
    out = tmp / f"{name}.csv"
    args = [str(exe), "--interface-type", "cs", *options]
    for variable, value in (start_values or {}).items():
        args += ["--start-value", variable, repr(value)]     # repr: the double exactly
    args += ["--output-file", str(out), str(fmu)]
    p = subprocess.run(args, capture_output=True, text=True, timeout=300, cwd=tmp,
                       env=shared_tools.tool_env(tmp))
    assert p.returncode == 0, (f"fmusim exited {p.returncode} on {fmu.name}\n"
                               f"{' '.join(args)}\n{p.stdout}\n{p.stderr}")
    with out.open(newline="") as f:
        header, *rows = list(csv.reader(f))
    return header, rows


def csv_tolerance(reference: np.ndarray) -> np.ndarray:
    """Per element, how far a value written with ``%.16g`` and read back can be from
    ``reference``: half a unit in the 16th significant digit, plus half an ulp (rounded up to
    one) for the conversion back to a double; zero for an exact 0."""
    ref = np.abs(reference)
    exponent = np.floor(np.log10(np.where(ref > 0, ref, 1.0)))
    return np.where(ref > 0, 0.5 * 10.0 ** (exponent - 15), 0.0) + np.spacing(ref)


def as_array(rows: list[list[str]]) -> np.ndarray:
    return np.array(rows, dtype=float)


@pytest.mark.parametrize(("model", "excited"), RUNS,
                         ids=[f"{m}-{'held-excitation' if e else 'start-values'}" for m, e in RUNS])
def test_fmusim_runs_the_fmu_alone_as_fmpy_does(model, excited, fmusim, host_fmu_dir, tmp_path):
    """1 s at 1 ms, exit 0; every output at every step as fmpy's ``simulate_fmu`` with the same
    settings, within the digits of fmusim's CSV."""
    fmu = fmu_of(model, host_fmu_dir)
    inputs = held_inputs(model, fmu, excited)
    header, rows = run_fmusim(fmusim, fmu, tmp_path, "fmusim", "--stop-time", str(STOP),
                              "--output-interval", str(STEP), start_values=inputs)
    outputs = [v.name for v in read_model_description(str(fmu)).modelVariables
               if v.causality == "output"]
    assert header == ["time", *outputs]
    theirs = as_array(rows)
    assert theirs.shape == (round(STOP / STEP) + 1, len(header))
    assert np.isfinite(theirs).all()

    r = simulate_fmu(str(fmu), stop_time=STOP, output_interval=STEP, start_values=inputs,
                     output=outputs)
    ours = np.column_stack([r[n] for n in header])
    assert ours.shape == theirs.shape
    excess = np.abs(theirs - ours) - csv_tolerance(ours)
    worst = np.unravel_index(np.argmax(excess), excess.shape)
    assert excess[worst] <= 0, (
        f"{model}: fmusim {rows[worst[0]][worst[1]]} vs fmpy {float(ours[worst])!r} "
        f"({header[worst[1]]} at t = {ours[worst[0], 0]})")
    same = sum(text == f"{value:.16g}" for row, values in zip(rows, ours.tolist())
               for text, value in zip(row, values))
    moving = int(np.sum(np.ptp(theirs[:, 1:], axis=0) > 0))
    hc.report(f"fmusim {model} {'held excitation' if excited else 'start values'}: largest "
              f"difference from fmpy ({same} of {theirs.size} values with identical digits, "
              f"{moving} of {len(outputs)} outputs moving)", hc.largest_difference(theirs, ours),
              "")
    if excited:     # the inputs reached the FMU: its outputs are not those of the start values
        plain = simulate_fmu(str(fmu), stop_time=STOP, output_interval=STEP, output=outputs)
        assert hc.largest_difference(np.column_stack([plain[n] for n in header]), ours) > 1e-6


@pytest.mark.parametrize("model", [*MODELS, REFERENCE])
def test_fmusim_state_saved_and_restored_continues_the_run(model, fmusim, host_fmu_dir,
                                                            tmp_path):
    """Run to ``t1`` and save the state; a second fmusim process restores it and runs to 1 s:
    its rows are those of one uninterrupted run, digit for digit (the same doubles give the
    same ``%.16g`` text, so the tolerance from the CSV's digits is zero here)."""
    fmu = fmu_of(model, host_fmu_dir)
    inputs = held_inputs(model, fmu, model in EXCITED)
    state = tmp_path / "state.bin"
    step = ("--output-interval", repr(STATE_STEP))
    header, whole = run_fmusim(fmusim, fmu, tmp_path, "whole", "--stop-time", str(STOP), *step,
                               start_values=inputs)
    _, first = run_fmusim(fmusim, fmu, tmp_path, "first", "--stop-time", repr(STATE_T1), *step,
                          "--final-fmu-state-file", str(state), start_values=inputs)
    assert state.is_file() and state.stat().st_size > 0
    h2, second = run_fmusim(fmusim, fmu, tmp_path, "second", "--start-time", repr(STATE_T1),
                            "--stop-time", str(STOP), *step, "--initial-fmu-state-file",
                            str(state), start_values=inputs)
    n1 = round(STATE_T1 / STATE_STEP)
    assert len(whole) == round(STOP / STATE_STEP) + 1 and len(first) == n1 + 1
    assert first == whole[:n1 + 1]
    assert h2 == header and len(second) == len(whole) - n1
    differing = [(row[0], name, a, b) for row, other in zip(second, whole[n1:])
                 for name, a, b in zip(header, row, other) if a != b]
    assert not differing, (f"{model}: {len(differing)} values differ after the restore; first "
                           f"(t, variable, restored, uninterrupted): {differing[:5]}")
    # How much the state matters: a fresh instance started at t1 (printed, not asserted: an FMU
    # whose outputs depend on time and inputs only continues the same without its state).
    _, fresh = run_fmusim(fmusim, fmu, tmp_path, "fresh", "--start-time", repr(STATE_T1),
                          "--stop-time", str(STOP), *step, start_values=inputs)
    hc.report(f"fmusim {model} state restored at t1 = {STATE_T1} s ({state.stat().st_size} "
              f"bytes): largest difference from one run", hc.largest_difference(
                  as_array(second), as_array(whole[n1:])), "")
    hc.report(f"fmusim {model} started fresh at t1 instead: largest difference from one run",
              hc.largest_difference(as_array(fresh), as_array(whole[n1:])), "")
