"""The slave's error state and the error messages every host must see: real FMUs through fmpy.
A slave in error makes the call return fmi2Error."""
from __future__ import annotations

import pytest

from components.catalog import MODELS
from fmu_host import ERROR, OK, set_parameters, slave_status, status_of

H = 0.01


@pytest.mark.parametrize("model", list(MODELS))
def test_the_status_is_0_while_the_instance_is_fine_and_logs_nothing(extracted, logger,
                                                                          model):
    ex = extracted(model)
    fmu = ex.instantiate("fine", logger)
    try:
        answers = [slave_status(fmu)]
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        answers.append(slave_status(fmu))
        fmu.exitInitializationMode()
        answers.append(slave_status(fmu))
        for k in range(3):
            fmu.doStep(k * H, H)
            answers.append(slave_status(fmu))
        fmu.terminate()
    finally:
        fmu.freeInstance()
    assert answers == [OK] * 6
    assert [r for r in logger.records if r.status >= 1] == []


@pytest.mark.parametrize("model,params,text", [
    ("BiplanePlant", {"noise_seed": -1}, "parameter 'noise_seed' = -1 - is out of range"),
    ("BiplaneEstimator", {"w0_attitude": 0.0}, "'w0_attitude' = 0.0"),
    ("BiplaneHC", {"torque_max[2]": 0.0},
     "parameter 'torque_max[2]' = 0.0 N.m is out of range; expected a finite value in (0.0, inf)"),
    ("BiplaneAHC", {"lambda0": 1.0}, "'lambda0' = 1.0"),
    ("BiplaneTrajectory", {"shape": "square"}, "'shape' = 'square' is not allowed"),
])
def test_a_bad_parameter_is_an_error_when_entering_initialisation(extracted, logger, model,
                                                                  params, text):
    ex = extracted(model)
    fmu = ex.instantiate("bad", logger)
    try:
        fmu.setupExperiment(startTime=0.0)
        set_parameters(fmu, ex, params)
        assert slave_status(fmu) == ERROR                    # already before entering
        assert status_of(fmu.enterInitializationMode) == ERROR
        assert slave_status(fmu) == ERROR
        [message] = logger.errors("bad")
        assert f"{model} (instance 'bad'): invalid parameters" in message and text in message
    finally:
        fmu.freeInstance()


@pytest.mark.parametrize("model,name,value,allowed", [
    ("BiplanePlant", "mass", 0.0, "(0.0, inf)"),
    ("BiplaneEstimator", "inv_mass", -0.05, "(0.0, inf)"),
])
def test_an_initial_input_outside_its_range_is_an_error_when_exiting_initialisation(
        extracted, logger, model, name, value, allowed):
    ex = extracted(model)
    fmu = ex.instantiate("input", logger)
    try:
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.setReal([ex.vr[name]], [value])
        assert slave_status(fmu) == OK                 # inputs count when initialisation ends
        assert status_of(fmu.exitInitializationMode) == ERROR
        assert slave_status(fmu) == ERROR
        [message] = logger.errors("input")
        unit = next(v.unit for v in ex.md.modelVariables if v.name == name)
        assert (f"{model} (instance 'input'): input '{name}' = {value!r} {unit} is out of "
                f"range; expected a finite value in {allowed}") in message
        assert status_of(fmu.doStep, 0.0, H) == ERROR
    finally:
        fmu.freeInstance()


def test_a_failed_step_is_an_error_until_a_state_from_before_is_restored(extracted, logger):
    ex = extracted("BiplanePlant")
    fmu = ex.instantiate("rollback", logger)
    try:
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        fmu.doStep(0.0, H)
        saved = fmu.getFMUstate()
        fmu.setReal([ex.vr["mass"]], [-1.0])          # (NaN is refused by fmi2SetReal)
        assert status_of(fmu.doStep, H, H) == ERROR
        assert slave_status(fmu) == ERROR
        assert "input 'mass' = -1.0 kg is out of range" in logger.errors("rollback")[-1]
        fmu.setFMUstate(saved)                  # FMI: retry from a state stored before
        assert slave_status(fmu) == OK
        fmu.doStep(H, H)
        assert slave_status(fmu) == OK
        fmu.freeFMUstate(saved)
        fmu.terminate()
    finally:
        fmu.freeInstance()


def test_through_the_binary_errors_are_fmi2Error(extracted, logger):
    ex = extracted("BiplanePlant")
    fmu = ex.instantiate("loader", logger)
    try:
        fmu.setupExperiment(startTime=0.0)
        set_parameters(fmu, ex, {"Ixx": -1.0})
        assert status_of(fmu.enterInitializationMode) == ERROR
    finally:
        fmu.freeInstance()
