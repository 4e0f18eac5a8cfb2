"""The slave class instantiated in-process, without building an FMU."""
from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import pytest

import components
from orchestration import build

sys.path.insert(0, str(build.FMUS_DIR))   # the FMU scripts import the top-level support package
import biplane_fmu_support as support  # noqa: E402
from biplane_fmu_support import binding  # noqa: E402
from biplane_fmu_support.variables import base_unit  # noqa: E402
from fmu_host import script_module  # noqa: E402

BiplanePlant = script_module("BiplanePlant").BiplanePlant
BiplaneWind = script_module("BiplaneWind").BiplaneWind


@pytest.fixture
def resources(tmp_path) -> str:
    """A resources folder with a stamp of the code loaded in this process."""
    (tmp_path / support.STAMP_NAME).write_text(json.dumps(
        {**support.stamp.loaded_versions(), "build_time": "test"}))
    return str(tmp_path)


def test_get_real_returns_a_list_of_python_floats(resources):
    s = BiplanePlant(instance_name="p", resources=resources)
    s.enter_initialization_mode()           # FMI 2.0: no getters before initialisation
    values = s.get_real(list(range(s._p0)))
    assert type(values) is list and all(type(v) is float for v in values)


def test_outputs_are_recomputed_after_inputs_change(resources):
    s = BiplanePlant(instance_name="p", resources=resources)
    vr = {v.name: v.value_reference for v in s.vars.values()}
    s.setup_experiment(0.0)
    s.enter_initialization_mode()
    s.exit_initialization_mode()
    s.set_real([vr["cmd[2]"]], [100.0])
    assert s.get_real([vr["applied[2]"]]) == [9.0]        # saturated at torque_max[1]
    s.set_real([vr["cmd[2]"]], [-2.5])
    assert s.get_real([vr["applied[2]"]]) == [-2.5]


def test_bad_calls_are_logged_not_raised(resources):
    s = BiplanePlant(instance_name="p", resources=resources)
    s.enter_initialization_mode()
    assert math.isnan(s.get_real([10_000])[0])
    s.set_real([10_000], [1.0])                             # refused: in error since
    assert s.get_integer([0]) == [0]                        # vr 0 is a Real
    messages = [m.msg for m in s.log_queue]
    assert any("fmi2GetReal refused: no variable has the valueReference 10000" in m
               for m in messages)
    assert any("fmi2SetReal refused: the instance is in error since" in m for m in messages)
    assert any("is of type Real, not Integer" in m for m in messages)


def test_state_bytes_round_trip_keeps_the_random_generator(resources):
    a = BiplaneWind(instance_name="a", resources=resources)
    a.setup_experiment(0.0)
    a.enter_initialization_mode()
    a.exit_initialization_mode()
    outs = list(range(a._y0, a._p0))
    for k in range(20):
        a.do_step(k * 0.01, 0.01)
    blob = BiplaneWind._fmu_state_to_bytes(a._get_fmu_state())
    first = [a.do_step(k * 0.01, 0.01) and a.get_real(outs) for k in range(20, 40)]
    b = BiplaneWind(instance_name="b", resources=resources)
    b._set_fmu_state(BiplaneWind._fmu_state_from_bytes(blob))
    second = [b.do_step(k * 0.01, 0.01) and b.get_real(outs) for k in range(20, 40)]
    assert first == second


def test_stamp_mismatch_fails_instantiation_naming_both_versions(tmp_path):
    (tmp_path / support.STAMP_NAME).write_text(json.dumps(
        {**support.stamp.loaded_versions(), "components_version": "0.0.0-other"}))
    with pytest.raises(support.StampMismatch) as info:
        BiplanePlant(instance_name="x", resources=str(tmp_path))
    text = str(info.value)
    assert "BiplanePlant" in text and "0.0.0-other" in text
    assert components.__version__ in text


def test_a_support_package_of_another_build_is_a_mismatch_too(tmp_path):
    (tmp_path / support.STAMP_NAME).write_text(json.dumps(
        {**support.stamp.loaded_versions(), "support_digest": "ffffffffffffffff"}))
    with pytest.raises(support.StampMismatch, match="support digest ffffffffffffffff"):
        BiplanePlant(instance_name="x", resources=str(tmp_path))


def test_missing_stamp_fails_instantiation(tmp_path):
    with pytest.raises(support.StampMismatch, match="build stamp"):
        BiplanePlant(instance_name="x", resources=str(tmp_path))


def test_the_binding_finds_the_class_the_fmu_script_names(tmp_path):
    """What the FMU's binary instantiates: the class named by the model identifier in the module
    that ``slavemodule.txt`` names; another name is refused with both names."""
    (tmp_path / binding.SCRIPT_NAME_FILE).write_text("biplane_plant\n")
    assert binding.slave_class(tmp_path, "BiplanePlant") is BiplanePlant
    with pytest.raises(LookupError, match="biplane_plant.py .* defines no slave class 'Nope'"):
        binding.slave_class(tmp_path, "Nope")


def test_the_binding_reports_a_failed_instantiation_as_text(tmp_path):
    (tmp_path / binding.SCRIPT_NAME_FILE).write_text("biplane_plant\n")
    made = binding.instantiate(str(tmp_path), "BiplanePlant", "x", "guid", False, 1)
    assert isinstance(made, str)
    assert made.startswith("BiplanePlant (instance 'x'): fmi2Instantiate failed: ")
    assert "build stamp" in made


def test_the_binding_hands_out_one_callable_per_fmi_call(resources):
    (Path(resources) / binding.SCRIPT_NAME_FILE).write_text("biplane_plant\n")
    made = binding.instantiate(resources, "BiplanePlant", "x", "", False, 7)
    assert not isinstance(made, str)
    slave, queue, calls = made
    assert isinstance(slave, BiplanePlant) and queue is slave.log_queue
    assert len(calls) == len(binding.CALLS) and all(callable(c) for c in calls)
    assert binding.LIVE[7] is slave
    status = calls[binding.CALLS.index("status")]
    assert status() == support.status.STATUS_OK


@pytest.mark.parametrize("unit,exps,factor", [
    ("N.m", {"kg": 1, "m": 2, "s": -2}, 1.0), ("1/kg", {"kg": -1}, 1.0),
    ("m/s2", {"m": 1, "s": -2}, 1.0), ("kg.m2", {"kg": 1, "m": 2}, 1.0),
    ("deg", {"rad": 1}, math.pi / 180), ("1", {}, 1.0),
])
def test_base_units(unit, exps, factor):
    assert base_unit(unit) == (exps, pytest.approx(factor))


def test_unknown_unit_symbols_have_no_base_unit():
    assert base_unit("rad or m") is None and base_unit("furlong/s") is None


def test_the_first_check_loads_all_of_components_from_one_folder():
    loaded = support.stamp.loaded_versions()
    folder = Path(loaded["components_folder"])
    modules = {n: m for n, m in sys.modules.items() if n.split(".")[0] == "components"}
    on_disk = {p for p in folder.rglob("*.py") if "__pycache__" not in p.parts}
    assert {Path(m.__file__).resolve() for m in modules.values()} == on_disk


def _stepped(s, calls, steps: int = 300) -> list[str]:
    """Step the slave ``s`` through ``calls`` (set_real, get_real, do_step) with varying inputs;
    every output of every step as ``repr``."""
    set_real, get_real, do_step = calls
    ins, outs = list(range(s._n_u)), list(range(s._y0, s._p0))
    s.setup_experiment(0.0)
    s.enter_initialization_mode()
    s.exit_initialization_mode()
    u0 = s.get_real(ins)
    seen = []
    for k in range(steps):
        set_real(ins, [x * (1.0 + 0.001 * (k % 7)) for x in u0])
        assert do_step(k * 1e-3, 1e-3) is True
        seen.extend(repr(y) for y in get_real(outs))
    return seen


def test_the_fast_path_calls_are_the_bound_entry_points_and_give_the_same_numbers(resources):
    from biplane_fmu_support.slave import HotPath

    plant = BiplanePlant(instance_name="p", resources=resources)
    fast = plant._fast_path_calls()
    for call, name in zip(fast, ("set_real", "get_real", "do_step")):
        assert call.__self__ is plant._hot and call.__func__ is getattr(HotPath, name)
    # what the loader calls computes exactly what the methods compute, step after step (the
    # outputs computed in line by get_real, as refresh_outputs computes them)
    other = BiplanePlant(instance_name="r", resources=resources)
    assert _stepped(plant, fast) == _stepped(other, (other.set_real, other.get_real,
                                                     other.do_step))


def test_the_fast_path_calls_an_entry_point_the_slave_class_overrides(resources):
    seen = []

    class Spied(BiplanePlant):
        def get_real(self, vrs):
            seen.append(vrs)
            return super().get_real(vrs)

    plant = Spied(instance_name="p", resources=resources)
    set_real, get_real, do_step = plant._fast_path_calls()
    assert get_real.__self__ is plant and set_real.__self__ is plant._hot
    plant.setup_experiment(0.0)
    plant.enter_initialization_mode()
    assert get_real([plant._y0]) == plant._hot.get_real([plant._y0]) and seen == [[plant._y0]]
