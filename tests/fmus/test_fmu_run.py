"""The FMUs run through fmpy: equal to the bare components, independent, restorable, and clear
about bad parameters and foreign builds."""
from __future__ import annotations

import math
import re
import shutil
import sys

import numpy as np
import pytest

import components
from components.catalog import MODELS, block_class
from fmu_host import (
    ERROR,
    OK,
    Extracted,
    Logger,
    input_sequence,
    run_fmu,
    run_reference,
    set_parameters,
    slave_status,
    status_of,
    steps,
)
from orchestration import build

H = 0.01          # communication step, s
N_STEPS = 100

#: Non-default parameters that switch on the random parts (sensor noise of the plant).
NOISY = {"BiplanePlant": {"noise_angle": 0.01, "noise_position": 0.05, "noise_period": 0.004,
                          "noise_seed": 11}}


@pytest.mark.parametrize("model", list(MODELS))
def test_fmu_equals_the_component_stepped_the_same_way(extracted, logger, model):
    ex = extracted(model)
    cls = block_class(model)
    u = input_sequence(cls, N_STEPS)
    y_fmu = run_fmu(ex, logger, u, H)
    y_ref = run_reference(cls, u, H)
    assert y_fmu.shape == y_ref.shape == (N_STEPS + 1, sum(s.size for s in cls.outputs))
    assert np.all(np.isfinite(y_ref))
    # the run is not trivial: the outputs move
    assert np.ptp(y_ref, axis=0).max() > 1e-3
    np.testing.assert_allclose(y_fmu, y_ref, rtol=0, atol=1e-12)
    assert logger.errors() == []


def test_plant_with_sensor_noise_and_other_parameters_equals_the_component(extracted, logger):
    ex = extracted("BiplanePlant")
    cls = block_class("BiplanePlant")
    params = {**NOISY["BiplanePlant"], "Ixx": 2.1, "Ixz": 0.05, "initial_position[3]": -2.0,
              "max_step": 0.0025, "torque_max[2]": 3.0}
    u = input_sequence(cls, N_STEPS, seed=3)
    y_fmu = run_fmu(ex, logger, u, 0.02, params=params, t0=1.5)
    y_ref = run_reference(cls, u, 0.02, params=params, t0=1.5)
    np.testing.assert_allclose(y_fmu, y_ref, rtol=0, atol=1e-12)
    meas, state = y_ref[:, 0:6], y_ref[:, 6:18]
    truth = state[:, [0, 2, 4, 6, 8, 10]]
    assert 0.005 < np.std(meas[:, 0:3] - truth[:, 0:3]) < 0.02     # the noise is really on


def test_direct_feedthrough_outputs_follow_inputs_before_stepping(extracted, logger):
    ex = extracted("BiplanePlant")
    fmu = ex.instantiate("feed", logger)
    try:
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        # in initialisation mode the outputs reflect parameters and inputs set so far
        set_parameters(fmu, ex, {"thrust_max": 200.0})
        fmu.setReal([ex.vr["cmd[1]"]], [250.0])
        assert fmu.getReal([ex.vr["applied[1]"]]) == [200.0]
        fmu.setReal([ex.vr["force[3]"], ex.vr["mass"]], [6.0, 15.0])
        assert fmu.getReal([ex.vr["disturbance[4]"]]) == [6.0 / 15.0]
        fmu.exitInitializationMode()
        fmu.setReal([ex.vr["cmd[1]"]], [-5.0])
        assert fmu.getReal([ex.vr["applied[1]"]]) == [0.0]
        fmu.doStep(0.0, H)
        fmu.setReal([ex.vr["cmd[1]"]], [120.0])
        assert fmu.getReal([ex.vr["applied[1]"]]) == [120.0]
        fmu.terminate()
    finally:
        fmu.freeInstance()
    assert logger.errors() == []


def test_different_fmus_and_two_instances_of_one_run_together_independently(extracted, logger):
    models = ["BiplanePlant", "BiplaneWind", "BiplaneEstimator", "BiplaneBSC"]
    exs = {m: extracted(m) for m in models}
    runs = {   # (model, instance name, parameters, input seed)
        "plant_a": ("BiplanePlant", {}, 1),
        "plant_b": ("BiplanePlant", NOISY["BiplanePlant"], 2),
        "wind": ("BiplaneWind", {}, 3),
        "estimator": ("BiplaneEstimator", {}, 4),
        "bsc": ("BiplaneBSC", {}, 5),
    }
    n = 60
    u = {k: input_sequence(block_class(m), n, seed=s) for k, (m, _, s) in runs.items()}
    fmus = {}
    try:
        for key, (m, params, _) in runs.items():
            ex = exs[m]
            fmus[key] = f = ex.instantiate(key, logger)
            f.setupExperiment(startTime=0.0)
            set_parameters(f, ex, params)
            f.enterInitializationMode()
            f.setReal([ex.vr[x] for x in ex.names("input")], list(u[key][0]))
            f.exitInitializationMode()
        got = {k: [] for k in runs}
        for k in range(n):      # interleaved, as a master steps them
            for key, (m, _, _) in runs.items():
                ex, f = exs[m], fmus[key]
                f.setReal([ex.vr[x] for x in ex.names("input")], list(u[key][k]))
                got[key].append(f.getReal([ex.vr[x] for x in ex.names("output")]))
                f.doStep(k * H, H)
        for f in fmus.values():
            f.terminate()
    finally:
        for f in fmus.values():
            f.freeInstance()
    for key, (m, params, _) in runs.items():
        ref = run_reference(block_class(m), u[key], H, params=params)[:n]
        np.testing.assert_allclose(np.array(got[key]), ref, rtol=0, atol=1e-12, err_msg=key)
    assert not np.allclose(got["plant_a"], got["plant_b"])
    assert logger.errors() == []


@pytest.mark.parametrize("model,params", [
    ("BiplaneWind", {}),
    ("BiplanePlant", NOISY["BiplanePlant"]),
    ("BiplaneEstimator", {}),
    ("BiplaneAHC", {}),
    ("BiplaneTrajectory", {}),
])
def test_fmu_state_restores_exactly_also_twice_and_serialized(extracted, logger, model, params):
    ex = extracted(model)
    cls = block_class(model)
    u = input_sequence(cls, 90, seed=21)
    ins = [ex.vr[x] for x in ex.names("input")]
    outs = [ex.vr[x] for x in ex.names("output")]

    def started(name):
        f = ex.instantiate(name, logger)
        f.setupExperiment(startTime=0.0)
        set_parameters(f, ex, params)
        f.enterInitializationMode()
        if ins:
            f.setReal(ins, list(u[0]))
        f.exitInitializationMode()
        return f

    a = started("a")
    b = started("b")
    try:
        steps(a, ins, outs, u, 0, 30, H)
        state = a.getFMUstate()
        blob = a.serializeFMUstate(state)
        first = steps(a, ins, outs, u, 30, 30, H)
        a.setFMUstate(state)
        again = steps(a, ins, outs, u, 30, 30, H)
        a.setFMUstate(state)
        third = steps(a, ins, outs, u, 30, 30, H)
        np.testing.assert_array_equal(again, first)
        np.testing.assert_array_equal(third, first)
        # into another instance, which had run elsewhere
        steps(b, ins, outs, u, 0, 7, H)
        restored = b.deSerializeFMUstate(blob)
        b.setFMUstate(restored)
        other = steps(b, ins, outs, u, 30, 30, H)
        np.testing.assert_array_equal(other, first)
        a.freeFMUstate(state)
        b.freeFMUstate(restored)
        # and the state matters: an instance started at the same time without it continues
        # differently (the trajectory is a function of time only)
        c = ex.instantiate("c", logger)
        c.setupExperiment(startTime=30 * H)
        set_parameters(c, ex, params)
        c.enterInitializationMode()
        if ins:
            c.setReal(ins, list(u[30]))
        c.exitInitializationMode()
        later = steps(c, ins, outs, u, 30, 30, H)
        c.freeInstance()
        assert np.array_equal(later, first) == (not cls.state_names)
    finally:
        a.freeInstance()
        b.freeInstance()
    assert logger.errors() == []


@pytest.mark.parametrize("model,params,name,value,allowed", [
    ("BiplanePlant", {"Ixx": -1.0}, "Ixx", "-1.0 kg.m2", "(0.0, inf)"),
    ("BiplanePlant", {"max_step": 0.0}, "max_step", "0.0 s", "(0.0, inf)"),
    ("BiplanePlant", {"torque_max[3]": -2.0}, "torque_max[3]", "-2.0 N.m", "(0.0, inf)"),
    ("BiplaneWind", {"model": "karman"}, "model", "'karman'", "'von_karman_8785c'"),
])
def test_bad_parameter_gives_a_clear_error_at_initialisation(extracted, logger, model, params,
                                                              name, value, allowed):
    ex = extracted(model)
    fmu = ex.instantiate("bad", logger)
    try:
        fmu.setupExperiment(startTime=0.0)
        set_parameters(fmu, ex, params)
        # fmi2Error through the native loader (pythonfmu alone cannot return it)
        assert status_of(fmu.enterInitializationMode) == ERROR
        assert slave_status(fmu) == ERROR
        errors = logger.errors("bad")
        assert errors, "no error reached the FMI logger"
        for text in (model, "instance 'bad'", f"'{name}' = {value}", allowed):
            assert text in errors[0], (text, errors[0])
        # a host that goes on anyway: the instance refuses to run, and stays usable
        assert status_of(fmu.exitInitializationMode) == ERROR
        outs = [ex.vr[x] for x in ex.names("output")]
        assert all(math.isnan(v) for v in fmu.getReal(outs))
        assert status_of(fmu.doStep, 0.0, H) == ERROR
        assert f"'{name}'" in logger.errors("bad")[-1]
        assert slave_status(fmu) == ERROR
        fmu.terminate()
    finally:
        fmu.freeInstance()


def test_a_bad_value_replaced_before_it_is_used_is_accepted(extracted, logger):
    """Parameters are checked when entering and exiting initialisation mode, inputs when
    exiting it: a bad value replaced before then is no error."""
    ex = extracted("BiplanePlant")
    u = input_sequence(block_class("BiplanePlant"), 10)
    fmu = ex.instantiate("fixed", logger)
    try:
        fmu.setupExperiment(startTime=0.0)
        set_parameters(fmu, ex, {"Iyy": -3.0})
        set_parameters(fmu, ex, {"Iyy": 2.5})
        fmu.enterInitializationMode()
        assert slave_status(fmu) == OK
        set_parameters(fmu, ex, {"Ixx": 0.0})            # in initialisation mode
        fmu.setReal([ex.vr["mass"]], [-1.0])
        assert slave_status(fmu) == ERROR                  # the parameter counts at once
        set_parameters(fmu, ex, {"Ixx": 2.0})
        fmu.setReal([ex.vr["mass"]], [13.0])
        assert slave_status(fmu) == OK
        fmu.exitInitializationMode()
        assert slave_status(fmu) == OK
        ins = [ex.vr[x] for x in ex.names("input")]
        outs = [ex.vr[x] for x in ex.names("output")]
        y = steps(fmu, ins, outs, u, 0, 5, H)
        fmu.terminate()
    finally:
        fmu.freeInstance()
    assert logger.errors() == []
    assert np.all(np.isfinite(y))


def test_negative_mass_input_is_a_clear_error_not_a_crash(extracted, logger):
    ex = extracted("BiplanePlant")
    fmu = ex.instantiate("mass", logger)
    try:
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        fmu.doStep(0.0, H)
        fmu.setReal([ex.vr["mass"]], [-12.0])
        assert status_of(fmu.doStep, H, H) == ERROR
        [message] = logger.errors("mass")
        for text in ("BiplanePlant (instance 'mass')", "input 'mass' = -12.0 kg",
                     "expected a finite value in (0.0, inf)", "t = 0.01 s"):
            assert text in message, (text, message)
        assert slave_status(fmu) == ERROR
        # the state may be half-advanced: no more steps, even with a good mass
        assert status_of(fmu.setReal, [ex.vr["mass"]], [12.0]) == ERROR
        assert status_of(fmu.doStep, H, H) == ERROR
        assert "the instance is in error since: BiplanePlant (instance 'mass'): input 'mass'" \
            in logger.errors("mass")[-1]
        fmu.terminate()
    finally:
        fmu.freeInstance()


def test_parameters_are_fixed_after_initialisation(extracted, logger):
    ex = extracted("BiplanePlant")
    fmu = ex.instantiate("late", logger)
    try:
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        assert status_of(fmu.setReal, [ex.vr["g"]], [1.0]) == ERROR
        assert fmu.getReal([ex.vr["g"]]) == [9.8]
        assert any("fmi2SetReal refused: parameter 'g' is fixed after initialisation" in m
                   for m in logger.errors("late"))
        # FMI 2.0: after fmi2Error the simulation cannot go on
        assert status_of(fmu.doStep, 0.0, H) == ERROR
        fmu.terminate()
    finally:
        fmu.freeInstance()


def test_fmu_built_from_another_components_version_fails_clearly(extracted, tmp_path, logger,
                                                                capfd):
    foreign = tmp_path / "components"
    shutil.copytree(build.COMPONENTS_DIR, foreign, ignore=shutil.ignore_patterns("__pycache__"))
    init = foreign / "__init__.py"
    text = init.read_text()
    init.write_text(re.sub(r'__version__ = "[^"]*"', '__version__ = "99.0.0"', text))
    [path] = build.build_fmus(tmp_path / "out", ["BiplanePlant"], components_dir=foreign)
    stamp = build.read_stamp(path)
    assert stamp["components_version"] == "99.0.0"
    assert stamp["components_digest"] != components.source_digest()

    ex = Extracted.of(path)
    with pytest.raises(Exception, match="Failed to instantiate"):
        ex.instantiate("foreign", logger)
    # its resources folder is off sys.path again: a process spawned from this one inherits
    # sys.path and would import the foreign components first
    assert not [p for p in sys.path if str(p).startswith(str(ex.directory))], sys.path[:3]
    err = capfd.readouterr().err
    [fatal] = [r for r in logger.records if r.status == 4]
    for text in (err, fatal.message):
        assert "BiplanePlant" in text and "99.0.0" in text and components.__version__ in text
        assert stamp["components_digest"] in text and components.source_digest() in text
    # and a good FMU still runs in this process afterwards
    good = extracted("BiplanePlant")
    u = input_sequence(block_class("BiplanePlant"), 5)
    np.testing.assert_allclose(run_fmu(good, Logger(), u, H),
                               run_reference(block_class("BiplanePlant"), u, H), atol=1e-12)


_FRESH_HOST = r"""
import sys
from pathlib import Path
from fmpy import simulate_fmu
for path in sys.argv[1:]:
    result = simulate_fmu(path, stop_time=0.2, output_interval=0.01)
    assert len(result) == 21, path
folders = {Path(m.__file__).parent for name, m in sys.modules.items()
           if name.split(".")[0] == "components" and getattr(m, "__file__", None)}
folders = {f.parent if f.name == "controllers" else f for f in folders}
print(len(folders), sorted(str(f) for f in folders), flush=True)
"""


def test_fmus_run_one_after_another_in_a_fresh_host_that_exits_cleanly(fmu_dir):
    """fmpy's simulate_fmu deletes each FMU's folder after its run while the modules stay
    loaded: later FMUs must still pass the stamp check and all code must come from one folder.
    The host then shuts its interpreter down normally: before the native loader this aborted
    now and then ('corrupted double-linked list', pythonfmu's exit-time double release; see
    docs/fmu-loader.md); tests/native repeats it 100 times."""
    import subprocess
    import sys
    paths = [str(fmu_dir / f"{m}.fmu") for m in ("BiplaneTrajectory", "BiplaneEstimator",
                                                 "BiplaneWind", "BiplaneHC", "BiplanePlant")]
    done = subprocess.run([sys.executable, "-c", _FRESH_HOST, *paths], capture_output=True,
                          text=True, timeout=120, cwd=fmu_dir)
    assert done.returncode == 0, done.stderr[-3000:]
    assert done.stdout.startswith("1 "), done.stdout
