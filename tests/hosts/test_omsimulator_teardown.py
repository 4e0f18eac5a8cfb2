"""OMSimulator's Python API scripts that end with FMU instances alive, and scripts whose
initialisation fails: each must exit 0, twenty runs in a row.

OMSimulator frees what a script leaves behind from a C++ static destructor (its model scope) at
exit, after Python has finalised its interpreter; an FMU library that calls into Python from
``fmi2FreeInstance`` then calls into a dead interpreter. The Reference FMU BouncingBall left
alive in the same kind of script exits 0 (the last test here, the control). A script cannot
always clean up: when ``instantiate()`` fails (OMSimulator enters initialisation mode there,
where our FMUs check their parameters), the Python API raises from the constructor of its model
object, so the script has nothing to call ``delete()`` on, and ``terminate`` refuses a model in
that state. After a failed ``initialize()`` OMSimulator terminates (and frees) the instances
itself.

Measured at commit 839a39b (FMUs with the native loader of b887cd5): the two scripts with
instances alive and the failed ``instantiate()`` die with SIGSEGV in every run; these tests wait
for the FMU binary that survives this (the lead's fix), and fail until it is in. The failed
``initialize()`` and the control exit 0 (20 of 20 each). With FMUs built from main at 59c7592
(its binary of 8f8f995, exported there) the four scripts exited 0 in 20 of 20 runs each.
"""
from __future__ import annotations

from collections import Counter
from pathlib import Path

import pytest

import host_common as hc
import omsimulator_tool as oms
from orchestration.ssp_export import write_ssp

_reason = oms.missing()
if _reason is not None:
    pytest.skip(_reason, allow_module_level=True)

RUNS = 20
#: How long the loop is flown when a script simulates, s.
STOP = 0.1

_OPEN = """\
import sys
from OMSimulator import SSP, CRef

model = SSP(sys.argv[1])
"""

#: case -> (script, the line it prints when it got as far as meant)
SCRIPTS = {
    "instances alive after simulate": (_OPEN + """\
inst = model.instantiate()
inst.setFixedStepSize(0.001)
inst.setStopTime(%(stop)r)
inst.initialize()
inst.simulate()
print("end of script: simulated, no terminate() or delete()", flush=True)
""", "end of script: simulated"),
    "instances alive after instantiate": (_OPEN + """\
inst = model.instantiate()
print("end of script: instantiated, no terminate() or delete()", flush=True)
""", "end of script: instantiated"),
    "instantiate fails (parameter Ixx = -1 kg.m2)": (_OPEN + """\
model.setValue(CRef("default", "plant", "Ixx"), -1.0)
try:
    model.instantiate()
except RuntimeError as e:
    print(f"end of script: instantiate failed as meant: {e}", flush=True)
else:
    raise SystemExit("instantiate did not fail")
""", "end of script: instantiate failed as meant"),
    "initialize fails (input mass = -1 kg)": (_OPEN + """\
model.setValue(CRef("default", "plant", "mass"), -1.0)
inst = model.instantiate()
inst.setFixedStepSize(0.001)
try:
    inst.initialize()
except RuntimeError as e:
    print(f"end of script: initialize failed as meant: {e}", flush=True)
else:
    raise SystemExit("initialize did not fail")
""", "end of script: initialize failed as meant"),
}


@pytest.fixture(scope="module")
def short_ssp(host_fmu_dir, tmp_path_factory) -> Path:
    """The default loop exported with a stop time of :data:`STOP`."""
    sc = hc.load(hc.DEFAULT_SCENARIO, host_fmu_dir, stop=STOP)
    return write_ssp(sc, tmp_path_factory.mktemp("oms_teardown") / "default.ssp")


@pytest.mark.slow
@pytest.mark.parametrize("case", list(SCRIPTS))
def test_the_script_exits_0_twenty_times_in_a_row(case, short_ssp, tmp_path):
    script, reached = SCRIPTS[case]
    failures, outcomes = [], Counter()
    for k in range(RUNS):
        folder = tmp_path / f"run{k}"
        folder.mkdir()
        proc = oms.run_script(script % {"stop": STOP}, folder, str(short_ssp), timeout=120)
        outcomes[oms.outcome(proc)] += 1
        if reached not in proc.stdout:
            failures.append(f"run {k}: {oms.outcome(proc)}, never printed {reached!r}\n"
                            f"{oms.tail(proc, 6)}")
        elif proc.returncode != 0:
            failures.append(f"run {k}: {oms.outcome(proc)} after the end of the script\n"
                            f"{oms.tail(proc, 6)}")
    print(f"\n[omsimulator] {case}: {dict(outcomes)} in {RUNS} runs")
    assert not failures, (f"{case}: {len(failures)} of {RUNS} runs failed "
                          f"({dict(outcomes)}):\n" + "\n".join(failures))


REFERENCE_FMU = oms.TOOLS / "reference-fmus" / "2.0" / "BouncingBall.fmu"
CONTROL_SCRIPT = """\
import sys
from OMSimulator import SSP, CRef

model = SSP()
model.addResource(sys.argv[1], new_name="resources/BouncingBall.fmu")
model.addComponent(CRef("default", "ball"), "resources/BouncingBall.fmu")
inst = model.instantiate()
inst.setFixedStepSize(0.001)
inst.setStopTime(%(stop)r)
inst.initialize()
inst.simulate()
print("end of script: simulated, no terminate() or delete()", flush=True)
"""


@pytest.mark.slow
def test_a_reference_fmu_left_alive_exits_0_twenty_times(tmp_path):
    """The control: the Modelica Association's BouncingBall (a C FMU) left alive in the same
    kind of script exits 0, so a crash of ours at exit is our FMU's, not OMSimulator's."""
    if not REFERENCE_FMU.is_file():
        pytest.skip(f"no {REFERENCE_FMU} (shared/tools/README.md)")
    outcomes = Counter()
    failures = []
    for k in range(RUNS):
        folder = tmp_path / f"run{k}"
        folder.mkdir()
        proc = oms.run_script(CONTROL_SCRIPT % {"stop": STOP}, folder, str(REFERENCE_FMU),
                              timeout=120)
        outcomes[oms.outcome(proc)] += 1
        if proc.returncode != 0 or "end of script" not in proc.stdout:
            failures.append(f"run {k}: {oms.outcome(proc)}\n{oms.tail(proc, 6)}")
    print(f"\n[omsimulator] BouncingBall alive after simulate: {dict(outcomes)} in {RUNS} runs")
    assert not failures, "\n".join(failures)
