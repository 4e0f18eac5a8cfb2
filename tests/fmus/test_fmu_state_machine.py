"""The FMUs follow the FMI 2.0 co-simulation state machine: real FMUs driven through
fmpy. Every refused call returns fmi2Error (through the project's native loader), logs one line
"<Model> (instance '<name>'): <function> refused: <why>" and puts the instance in the error
state; the behaviour table is in the docstring of ``fmus/biplane_fmu_support/slave.py``."""
from __future__ import annotations

import ctypes
import math
from pathlib import Path

import pytest
from fmpy.fmi2 import FMU2Slave, fmi2CoSimulation, fmi2False, fmi2True

from fmu_host import ERROR, OK, slave_status, status_of

H = 0.01
NAN, INF = math.nan, math.inf


@pytest.fixture
def plant(extracted):
    return extracted("BiplanePlant")


def started(ex, logger, name: str, state: str) -> FMU2Slave:
    """An instance brought to ``state``: instantiated, init, step (one step done), terminated."""
    fmu = ex.instantiate(name, logger)
    if state != "instantiated":
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
    if state in ("step", "terminated"):
        fmu.exitInitializationMode()
        fmu.doStep(0.0, H)
    if state == "terminated":
        fmu.terminate()
    return fmu


def refused(fmu: FMU2Slave, logger, name: str, call, *args) -> str:
    """Make the call, check that it returns fmi2Error with a log line, and that the instance is
    in error now (the status channel); returns the line."""
    n_before = len(logger.errors(name))
    assert status_of(call, *args) == ERROR
    lines = logger.errors(name)
    assert len(lines) == n_before + 1, lines[n_before:]
    assert slave_status(fmu) == ERROR
    return lines[-1]


# -- calls out of order ---------------------------------------------------------------------------
OUT_OF_ORDER = [
    ("instantiated", "doStep", (0.0, H), "fmi2DoStep refused: called before "
     "fmi2EnterInitializationMode; fmi2DoStep is allowed only after fmi2ExitInitializationMode"),
    ("init", "doStep", (0.0, H), "fmi2DoStep refused: called in initialisation mode"),
    ("terminated", "doStep", (H, H), "fmi2DoStep refused: called after fmi2Terminate"),
    ("instantiated", "exitInitializationMode", (), "fmi2ExitInitializationMode refused: called "
     "before fmi2EnterInitializationMode; fmi2ExitInitializationMode is allowed only after "
     "fmi2EnterInitializationMode"),
    ("step", "exitInitializationMode", (), "fmi2ExitInitializationMode refused: called after "
     "initialisation"),
    ("init", "enterInitializationMode", (), "fmi2EnterInitializationMode refused: called in "
     "initialisation mode; fmi2EnterInitializationMode is allowed only once"),
    ("step", "enterInitializationMode", (), "fmi2EnterInitializationMode refused: called after "
     "initialisation"),
    ("init", "setupExperiment", (None, 0.0), "fmi2SetupExperiment refused: called in "
     "initialisation mode; fmi2SetupExperiment is allowed only between fmi2Instantiate and "
     "fmi2EnterInitializationMode"),
    ("step", "setupExperiment", (None, 0.0), "fmi2SetupExperiment refused: called after "
     "initialisation"),
    ("instantiated", "getReal", ([11],), "fmi2GetReal refused: called before "
     "fmi2EnterInitializationMode; fmi2GetReal is allowed from fmi2EnterInitializationMode on"),
    ("instantiated", "getInteger", ([58],), "fmi2GetInteger refused: called before "
     "fmi2EnterInitializationMode"),
    ("terminated", "setReal", ([0], [1.0]), "fmi2SetReal refused: called after fmi2Terminate"),
    ("terminated", "setInteger", ([58], [3]), "fmi2SetInteger refused: called after "
     "fmi2Terminate"),
    ("terminated", "terminate", (), "fmi2Terminate refused: the instance is already terminated; "
     "fmi2Terminate is allowed once"),
]


@pytest.mark.parametrize("state,call,args,text", OUT_OF_ORDER,
                         ids=[f"{c}-{s}" for s, c, _, _ in OUT_OF_ORDER])
def test_a_call_out_of_order_is_an_error(plant, logger, state, call, args, text):
    fmu = started(plant, logger, "order", state)
    try:
        line = refused(fmu, logger, "order", getattr(fmu, call), *args)
        assert line.startswith("BiplanePlant (instance 'order'): ") and text in line, line
    finally:
        fmu.freeInstance()


# -- bad arguments ---------------------------------------------------------------------------------
BAD_ARGUMENTS = [
    # (state, call, args, text); value references of BiplanePlant: inputs 0-10 (cmd[1] 0, mass
    # 10), outputs 11-38 (meas[1] 11), parameters 39-59 (Ixx 40, noise_seed 58 an Integer)
    ("init", "getReal", ([11, 60],), "fmi2GetReal refused: no variable has the valueReference "
     "60 (BiplanePlant has 0 .. 59)"),
    ("step", "getReal", ([58],), "fmi2GetReal refused: variable 'noise_seed' (valueReference "
     "58) is of type Integer, not Real"),
    ("step", "getReal", ([2**31 - 1],), "no variable has the valueReference 2147483647"),
    ("step", "getReal", ([2**32 - 1],), "no variable has the valueReference 4294967295"),
    ("step", "getInteger", ([11],), "fmi2GetInteger refused: variable 'meas[1]' "
     "(valueReference 11) is of type Real, not Integer"),
    ("step", "getBoolean", ([58],), "fmi2GetBoolean refused: variable 'noise_seed' "
     "(valueReference 58) is of type Integer, not Boolean"),
    ("step", "getString", ([1000],), "fmi2GetString refused: no variable has the "
     "valueReference 1000"),
    ("step", "setReal", ([0, 500], [1.0, 2.0]), "fmi2SetReal refused: no variable has the "
     "valueReference 500"),
    ("step", "setReal", ([11], [1.0]), "fmi2SetReal refused: output 'meas[1]' (valueReference "
     "11) cannot be set"),
    ("instantiated", "setReal", ([12], [1.0]), "fmi2SetReal refused: output 'meas[2]'"),
    ("step", "setReal", ([40], [1.0]), "fmi2SetReal refused: parameter 'Ixx' is fixed after "
     "initialisation; the value 1.0 is ignored"),
    ("step", "setReal", ([58], [1.0]), "fmi2SetReal refused: variable 'noise_seed' "
     "(valueReference 58) is of type Integer, not Real"),
    ("step", "setInteger", ([58], [3]), "fmi2SetInteger refused: parameter 'noise_seed' is fixed "
     "after initialisation; the value 3 is ignored"),
    ("init", "setInteger", ([0], [3]), "fmi2SetInteger refused: variable 'cmd[1]' "
     "(valueReference 0) is of type Real, not Integer"),
    ("init", "setBoolean", ([58], [True]), "fmi2SetBoolean refused: variable 'noise_seed'"),
    ("init", "setString", ([77], ["x"]), "fmi2SetString refused: no variable has the "
     "valueReference 77"),
    ("step", "setReal", ([0, 1], [1.0, NAN]), "fmi2SetReal refused: input 'cmd[2]' "
     "(valueReference 1) = nan N.m: not a finite number"),
    ("step", "setReal", ([10], [INF]), "fmi2SetReal refused: input 'mass' (valueReference 10) "
     "= inf kg: not a finite number"),
    ("init", "setReal", ([10], [-INF]), "input 'mass' (valueReference 10) = -inf kg"),
    ("instantiated", "setReal", ([40], [NAN]), "fmi2SetReal refused: parameter 'Ixx' "
     "(valueReference 40) = nan kg.m2: not a finite number"),
    ("step", "doStep", (H, 0.0), "fmi2DoStep refused: the step size 0.0 s is not positive and "
     "finite"),
    ("step", "doStep", (H, -H), "fmi2DoStep refused: the step size -0.01 s"),
    ("step", "doStep", (H, NAN), "fmi2DoStep refused: the step size nan s"),
    ("step", "doStep", (H, INF), "fmi2DoStep refused: the step size inf s"),
    ("step", "doStep", (NAN, H), "fmi2DoStep refused: the step starts at t = nan s, but the "
     "instance is at t = 0.01 s"),
    ("step", "doStep", (0.5, H), "fmi2DoStep refused: the step starts at t = 0.5 s, but the "
     "instance is at t = 0.01 s (the end of the last step, the start time, or the time of the "
     "restored FMU state); this FMU steps on from where it is, it cannot jump in time"),
    ("step", "doStep", (0.0, H), "the step starts at t = 0.0 s, but the instance is at t = "
     "0.01 s"),
    ("step", "doStep", (H + 1e-8, H), "cannot jump in time"),
    ("instantiated", "setupExperiment", (None, NAN), "fmi2SetupExperiment refused: the start "
     "time nan s is not finite"),
    ("instantiated", "setupExperiment", (None, 2.0, 1.0), "fmi2SetupExperiment refused: the stop "
     "time 1.0 s is not a finite time at or after the start time 2.0 s"),
    ("instantiated", "setupExperiment", (-1.0, 0.0), "fmi2SetupExperiment refused: the "
     "tolerance -1.0 is not a finite number >= 0"),
]


@pytest.mark.parametrize("state,call,args,text", BAD_ARGUMENTS,
                         ids=[f"{c}-{i}" for i, (_, c, _, _) in enumerate(BAD_ARGUMENTS)])
def test_a_bad_argument_is_an_error(plant, logger, state, call, args, text):
    fmu = started(plant, logger, "bad", state)
    try:
        line = refused(fmu, logger, "bad", getattr(fmu, call), *args)
        assert line.startswith("BiplanePlant (instance 'bad'): ") and text in line, line
    finally:
        fmu.freeInstance()


def test_a_refused_call_changes_nothing(plant, logger):
    fmu = started(plant, logger, "same", "step")
    try:
        mass, meas = plant.vr["mass"], plant.vr["meas[1]"]
        before = fmu.getReal([mass, meas])
        state = fmu.getFMUstate()
        assert status_of(fmu.setReal, [mass], [NAN]) == ERROR
        assert status_of(fmu.setReal, [meas], [5.0]) == ERROR
        assert fmu.getReal([mass, meas]) == before          # getters are allowed in error
        fmu.setFMUstate(state)
        fmu.freeFMUstate(state)
    finally:
        fmu.freeInstance()


def test_small_drift_of_the_communication_point_is_accepted(plant, logger):
    """Masters that accumulate t += h drift; within 1e-9 of the time (or step) a step goes on."""
    fmu = started(plant, logger, "drift", "step")
    try:
        t = H
        for _ in range(200):
            fmu.doStep(t, H)
            t += H                                  # accumulates rounding, 1e-16 per step
        fmu.doStep(t * (1 + 5e-10), H)              # 5e-10 relative: accepted
        assert status_of(fmu.doStep, t + H + 2e-9 * (t + H), H) == ERROR   # 2e-9: refused
    finally:
        fmu.freeInstance()
    assert len(logger.errors("drift")) == 1


def test_the_start_time_is_where_the_first_step_starts(plant, logger):
    fmu = plant.instantiate("start", logger)
    try:
        fmu.setupExperiment(startTime=2.5)
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        line = refused(fmu, logger, "start", fmu.doStep, 0.0, H)
        assert "the step starts at t = 0.0 s, but the instance is at t = 2.5 s" in line
    finally:
        fmu.freeInstance()
    fmu = plant.instantiate("start2", logger)
    try:
        fmu.setupExperiment(startTime=2.5)
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        fmu.doStep(2.5, H)
        fmu.terminate()
    finally:
        fmu.freeInstance()
    assert logger.errors("start2") == []


# -- the error state -------------------------------------------------------------------------------
def test_after_an_error_only_getters_state_functions_reset_terminate_and_free_work(plant, logger):
    fmu = started(plant, logger, "err", "step")
    try:
        saved = fmu.getFMUstate()
        cause = refused(fmu, logger, "err", fmu.setReal, [plant.vr["meas[1]"]], [1.0])
        for call, args in [(fmu.doStep, (H, H)), (fmu.setReal, ([0], [1.0])),
                           (fmu.setInteger, ([58], [2])),
                           (fmu.enterInitializationMode, ()), (fmu.setupExperiment, (None, 0.0))]:
            line = refused(fmu, logger, "err", call, *args)
            assert ("refused: the instance is in error since: BiplanePlant (instance 'err'): "
                    "fmi2SetReal refused: output 'meas[1]'") in line, line
            assert "after fmi2Error only the getters" in line
        n = len(logger.errors("err"))
        # diagnosis: getters, FMU state functions
        assert all(math.isfinite(x) for x in fmu.getReal([plant.vr["meas[1]"], 0]))
        assert fmu.getInteger([58]) == [1] and slave_status(fmu) == ERROR
        other = fmu.getFMUstate()
        fmu.freeFMUstate(other)
        assert len(logger.errors("err")) == n                # none of these is refused
        # a state saved before the error leaves it
        fmu.setFMUstate(saved)
        assert slave_status(fmu) == OK
        fmu.doStep(H, H)
        fmu.freeFMUstate(saved)
        fmu.terminate()
    finally:
        fmu.freeInstance()
    assert "fmi2SetReal refused" in cause


def test_terminate_is_accepted_in_the_error_state_and_the_error_stays(plant, logger):
    fmu = started(plant, logger, "term", "step")
    try:
        refused(fmu, logger, "term", fmu.doStep, 0.5, H)
        fmu.terminate()
        assert slave_status(fmu) == ERROR
    finally:
        fmu.freeInstance()


def test_reset_after_an_error_gives_a_fresh_instance(plant, logger):
    fmu = started(plant, logger, "reset", "step")
    try:
        refused(fmu, logger, "reset", fmu.doStep, H, -1.0)
        fmu.reset()
        assert slave_status(fmu) == OK
        # instantiated again: the life cycle starts over, the GUID was checked again
        assert status_of(fmu.getReal, [11]) == ERROR
        fmu.reset()
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        fmu.doStep(0.0, H)
        fmu.terminate()
    finally:
        fmu.freeInstance()


def test_terminate_before_initialisation_is_accepted(plant, logger):
    """A host tearing down after a failed set-up may call fmi2Terminate first (FMI 2.0 allows it
    only after initialisation; refusing it would only add a second error)."""
    for state in ("instantiated", "init"):
        fmu = started(plant, logger, f"early-{state}", state)
        try:
            fmu.terminate()
            assert slave_status(fmu) == OK
            assert status_of(fmu.doStep, 0.0, H) == ERROR
        finally:
            fmu.freeInstance()


def test_the_status_is_answered_in_every_state(plant, logger):
    for state in ("instantiated", "init", "step", "terminated"):
        fmu = started(plant, logger, f"chan-{state}", state)
        try:
            assert slave_status(fmu) == OK
        finally:
            fmu.freeInstance()
    assert logger.errors() == []


def test_a_good_run_logs_no_error(plant, logger):
    fmu = started(plant, logger, "good", "step")
    try:
        ins = [plant.vr[n] for n in plant.names("input")]
        outs = [plant.vr[n] for n in plant.names("output")]
        u = fmu.getReal(ins)
        for k in range(1, 50):
            fmu.setReal(ins, u)
            fmu.doStep(k * H, H)
            assert all(math.isfinite(y) for y in fmu.getReal(outs))
        fmu.terminate()
    finally:
        fmu.freeInstance()
    assert logger.errors() == []


# -- the GUID --------------------------------------------------------------------------------------
def _instantiate_raw(ex, logger, guid: bytes | None):
    """fmi2Instantiate with ``guid`` (None: a NULL pointer); returns the fmpy object and the
    instance pointer (None for NULL)."""
    fmu = FMU2Slave(guid=ex.md.guid, unzipDirectory=ex.directory,
                    modelIdentifier=ex.md.coSimulation.modelIdentifier, instanceName="guid")
    resources = Path(ex.directory, "resources").as_uri().encode()
    c = fmu.fmi2Instantiate(b"guid", fmi2CoSimulation, guid, resources,
                            ctypes.byref(logger.callbacks), fmi2False, fmi2True)
    return fmu, c


@pytest.mark.parametrize("guid", [b"{00000000-0000-0000-0000-000000000000}", b"", None],
                         ids=["another-guid", "empty", "null"])
def test_a_guid_that_is_not_the_fmus_makes_instantiate_return_null(plant, logger, capfd, guid):
    fmu, c = _instantiate_raw(plant, logger, guid)
    try:
        assert not c
        [line] = logger.errors("guid")
        given = (guid or b"").decode()
        assert (f"BiplanePlant (instance 'guid'): fmi2Instantiate refused: the GUID {given!r} "
                f"given by the host is not this FMU's GUID {plant.md.guid!r}") in line
        assert "the host read the model description of another FMU" in line
        assert line in capfd.readouterr().err              # on stderr too
    finally:
        fmu.freeLibrary()


def test_the_right_guid_is_accepted_and_logs_nothing(plant, logger):
    fmu, c = _instantiate_raw(plant, logger, plant.md.guid.encode())
    try:
        assert c
        fmu.fmi2FreeInstance(c)
    finally:
        fmu.freeLibrary()
    assert [r for r in logger.records if r.status >= 1] == []


def test_the_guid_is_checked_in_every_model(extracted, logger):
    from components.catalog import MODELS
    for model in MODELS:
        ex = extracted(model)
        fmu, c = _instantiate_raw(ex, logger, b"{wrong}")
        fmu.freeLibrary()
        assert not c, model
    assert len(logger.errors()) == len(MODELS)


# -- functions pythonfmu does not implement -------------------------------------------------------
@pytest.mark.parametrize("call,args", [("cancelStep", ()), ("getStatus", (0,))])
def test_unsupported_functions_are_errors(plant, logger, call, args):
    fmu = started(plant, logger, "unsupported", "step")
    try:
        assert status_of(getattr(fmu, call), *args) == ERROR
        assert any("not supported" in m for m in logger.errors("unsupported"))
    finally:
        fmu.freeInstance()


def test_without_its_guid_file_the_fmu_reads_its_guid_from_the_model_description(
        plant, logger, tmp_path):
    import shutil
    from types import SimpleNamespace
    folder = tmp_path / "plant"
    shutil.copytree(plant.directory, folder)
    (folder / "resources" / "fmu_guid.txt").unlink()
    ex = SimpleNamespace(md=plant.md, directory=str(folder))
    fmu, c = _instantiate_raw(ex, logger, b"{wrong}")
    fmu.freeLibrary()
    assert not c
    assert f"is not this FMU's GUID {plant.md.guid!r} ({folder / 'modelDescription.xml'})" \
        in logger.errors("guid")[-1]
    fmu, c = _instantiate_raw(ex, logger, plant.md.guid.encode())
    assert c
    fmu.fmi2FreeInstance(c)
    fmu.freeLibrary()
    # neither: the GUID cannot be checked, which is said (a warning), and the FMU runs
    (folder / "modelDescription.xml").unlink()
    fmu, c = _instantiate_raw(ex, logger, b"{anything}")
    assert c
    fmu.fmi2FreeInstance(c)
    fmu.freeLibrary()
    [warning] = [r.message for r in logger.records if r.status == 1]
    assert "cannot read the FMU's own GUID to check the host's" in warning
