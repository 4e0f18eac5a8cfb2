"""The examples: the default loop built in Python is the default scenario, number for number."""
from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np

from orchestration import load_scenario, simulate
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
