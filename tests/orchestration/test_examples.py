"""The examples: the default loop built in Python is the default scenario, number for number."""
from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from orchestration import ScenarioError, load_scenario, simulate
from orchestration.project import SCENARIO_DIR

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


def _example(name: str):
    spec = importlib.util.spec_from_file_location(name, EXAMPLES / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_default_loop_built_in_python_flies_as_the_default_scenario():
    example = _example("default_loop")
    built = simulate(example.default_loop(stop=0.5).build(backend="inprocess"))
    from_file = simulate(load_scenario(SCENARIO_DIR / "default.toml", backend="inprocess"),
                         stop=0.5)
    assert built.columns and set(built.columns) <= set(from_file.columns)
    np.testing.assert_array_equal(built.time, from_file.time)
    for name in built.columns:
        np.testing.assert_array_equal(built[name], from_file[name], err_msg=name)
    assert example.rmse_3d(built) == example.rmse_3d(from_file)


def test_another_controller_in_python_flies_as_use_on_the_default_scenario():
    example = _example("default_loop")
    built = simulate(example.default_loop(stop=0.3, controller_model="BiplaneBSC")
                     .build(backend="inprocess"))
    swapped = load_scenario("default", use={"controller": "BiplaneBSC"},
                            steps={"controller": 0.001}, backend="inprocess")
    assert swapped.changes == ["controller: BiplaneBSC instead of BiplaneHC",
                               "controller step 0.001 s"]
    from_file = simulate(swapped, stop=0.3)
    for name in built.columns:
        np.testing.assert_array_equal(built[name], from_file[name], err_msg=name)
    hc = simulate(example.default_loop(stop=0.3).build(backend="inprocess"))
    assert not np.array_equal(hc["controller.cmd[2]"], built["controller.cmd[2]"])


def test_system_replace_keeps_the_connections_and_says_what_changed():
    example = _example("default_loop")
    system = example.default_loop(stop=0.3, controller={"pos_w": 4.0})
    system.replace("controller", "BiplaneBSC")
    sc = system.build(backend="inprocess")
    assert sc.title == "HC + ESO + DO, built in Python [controller: BiplaneBSC instead of " \
                       "BiplaneHC]"
    assert sc.instances["controller"].parameters == {}      # HC's gain went with HC
    built = simulate(sc)
    direct = simulate(example.default_loop(stop=0.3, controller_model="BiplaneBSC")
                      .build(backend="inprocess"))
    for name in built.columns:
        np.testing.assert_array_equal(built[name], direct[name], err_msg=name)
    system.replace("controler", "BiplaneHC")
    system.add("controller", "BiplaneHC")
    with pytest.raises(ScenarioError) as e:
        system.build(backend="inprocess")
    assert "replace('controler', ...): unknown instance 'controler'; did you mean " \
           "'controller'?" in str(e.value)
    assert "instance 'controller' is added twice (System.replace(name, model) gives an " \
           "instance another model)" in str(e.value)
