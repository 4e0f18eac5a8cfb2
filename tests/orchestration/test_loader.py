"""The scenario loader: a valid file loads; each kind of bad file is rejected with a message that
names the file, the instance and the variable; every problem is reported at once."""
from __future__ import annotations

import shutil

import pytest

from orchestration import load_scenario
from orchestration.cosim.scenario import Overrides, ScenarioError

# a: first-order system, g: scalar gain (Real u, Integer select), v: 3-vector gain
BASE = """
connections = [{connections}]

[simulation]
start = {start}
stop = {stop}
base_step = 0.1
algorithm = "{algorithm}"

[instances.a]
fmu = "{{CosimFirstOrder}}"
step = {a_step}
parameters = {{ {a_params} }}

[instances.g]
fmu = "{{CosimGain}}"
parameters = {{ select = 0 }}

[instances.v]
fmu = "{{CosimVector}}"

{extra}
"""
GOOD_LINKS = '"a.x -> g.u", "g.y -> a.u", "g.y -> v.u[1]", "a.x -> v.u[2]", "a.x -> v.u[3]"'


def scenario_text(connections=GOOD_LINKS, start=0.0, stop=1.0, algorithm="jacobi", a_step=0.2,
                  a_params="k = 0.5", extra=""):
    return BASE.format(connections=connections, start=start, stop=stop, algorithm=algorithm,
                       a_step=a_step, a_params=a_params, extra=extra)


def problems_of(path, **kw) -> list[str]:
    with pytest.raises(ScenarioError) as info:
        load_scenario(path, build=False, **kw)
    problems = info.value.problems
    assert problems, "a ScenarioError must list its problems"
    assert all(str(path) in p for p in problems), "every message names the file"
    return problems


def one_problem(path, **kw) -> str:
    problems = problems_of(path, **kw)
    assert len(problems) == 1, problems
    return problems[0]


def test_a_valid_scenario_loads_with_expanded_connections(write_scenario):
    sc = load_scenario(write_scenario(scenario_text()), build=False)
    assert sc.warnings == []
    assert list(sc.instances) == ["a", "g", "v"]
    assert sc.instances["a"].ratio == 2 and sc.instances["g"].ratio == 1
    assert sc.instances["a"].parameters == {"k": 0.5}
    assert sc.simulation.n_steps == 10
    links = {(c.src, c.src_vars, c.dst, c.dst_vars) for c in sc.connections}
    assert ("g", ("y",), "v", ("u[1]",)) in links
    # no [recording]: every Real output of every instance, at the base step
    assert ("v", "y[3]") in sc.recording.signals and ("a", "steps") in sc.recording.signals
    assert sc.recording.ratio == 1


def test_whole_vectors_and_slices_connect_element_by_element(write_scenario):
    sc = load_scenario(write_scenario(scenario_text(
        connections='"a.x -> g.u", "g.y -> a.u", "v.y[1:2] -> v.u[2:3]", "g.y -> v.u[1]"')),
        build=False)
    c = [c for c in sc.connections if c.src == "v"][0]
    assert c.src_vars == ("y[1]", "y[2]") and c.dst_vars == ("u[2]", "u[3]")


def test_unknown_instance_is_named_with_the_nearest_name(write_scenario):
    path = write_scenario(scenario_text(connections=GOOD_LINKS.replace('"a.x -> g.u"',
                                                                       '"a.x -> gg.u"')))
    msg = one_problem(path)
    assert "connection 'a.x -> gg.u'" in msg and "unknown instance 'gg'" in msg
    assert "did you mean 'g'" in msg


def test_unknown_variable_is_named_with_the_nearest_name(write_scenario):
    path = write_scenario(scenario_text(connections=GOOD_LINKS.replace('"a.x -> g.u"',
                                                                       '"a.xx -> g.u"')))
    msg = one_problem(path)
    assert "instance 'a'" in msg and "no variable 'xx'" in msg and "did you mean 'x'" in msg


def test_a_connection_must_go_from_an_output_to_an_input(write_scenario):
    links = '"g.u -> a.u", "a.x -> g.y"'
    problems = problems_of(write_scenario(scenario_text(connections=links)))
    assert any("source 'g.u' is an input" in p for p in problems)
    assert any("destination 'g.y' is an output" in p for p in problems)


def test_type_mismatch(write_scenario):
    links = GOOD_LINKS + ', "a.x -> g.select"'
    path = write_scenario(scenario_text(connections=links).replace("parameters = { select = 0 }",
                                                                  ""))
    msg = one_problem(path)
    assert "type mismatch" in msg and "'a.x' is Real" in msg and "'g.select' is Integer" in msg


def test_slice_length_mismatch_and_out_of_range(write_scenario):
    links = '"a.x -> g.u", "g.y -> a.u", "v.y[1:2] -> v.u", "v.y[2:5] -> v.u[1:4]"'
    problems = problems_of(write_scenario(scenario_text(connections=links)))
    assert any("2 source elements" in p and "3 destination elements" in p for p in problems)
    assert any("'v.y[2:5]'" in p and "outside 1..3" in p for p in problems)


def test_an_input_with_two_sources(write_scenario):
    links = GOOD_LINKS + ', "v.y[1] -> g.u"'
    msg = one_problem(write_scenario(scenario_text(connections=links)))
    assert "input 'g.u' has two sources" in msg
    assert "'a.x -> g.u'" in msg and "'v.y[1] -> g.u'" in msg


def test_a_bound_input_that_is_also_connected_has_two_sources(write_scenario):
    msg = one_problem(write_scenario(scenario_text(a_params="u = 1.5")))
    assert "input 'a.u' has two sources: the value 1.5 bound in its parameters" in msg
    assert "connection 'g.y -> a.u'" in msg


def test_a_time_table_on_a_connected_input_is_a_second_source(write_scenario):
    extra = '[[timetable]]\ntarget = "g.u"\ntimes = [0.0]\nvalues = [1.0]\n'
    msg = one_problem(write_scenario(scenario_text(extra=extra)))
    assert "input 'g.u' has two sources" in msg and "time table of 'g.u'" in msg


def test_unconnected_inputs_are_warnings_not_errors(write_scenario):
    links = '"a.x -> g.u", "g.y -> v.u[1]"'
    sc = load_scenario(write_scenario(scenario_text(connections=links)), build=False)
    text = "\n".join(sc.warnings)
    assert "instance 'a': input 'u' is not connected; it stays at its start value 0.0" in text
    assert "instance 'v': input 'u[2]' is not connected" in text
    assert "instance 'v': input 'u[3]' is not connected" in text
    # a bound input is deliberate: no warning for g.select
    assert "select" not in text


def test_unknown_parameter_is_named_with_the_nearest_name(write_scenario):
    msg = one_problem(write_scenario(scenario_text(a_params="kk = 0.5")))
    assert "instance 'a'" in msg and "unknown parameter 'kk'" in msg and "did you mean 'k'" in msg


def test_parameter_values_of_the_wrong_type_or_length(write_scenario):
    text = scenario_text(a_params='k = "big"') + "\n"
    text = text.replace('fmu = "{CosimVector}"',
                        'fmu = "{CosimVector}"\nparameters = { offset = [1.0, 2.0] }')
    problems = problems_of(write_scenario(text))
    assert any("parameter 'k' is Real; 'big' is not a Real value" in p for p in problems)
    assert any("parameter 'offset' is a vector of 3 elements" in p for p in problems)


def test_parameters_of_this_projects_models_are_checked_by_the_blocks_rules(write_scenario):
    path = write_scenario("""
        [simulation]
        stop = 1.0
        base_step = 0.01
        [instances.wind]
        fmu = "BiplaneWind"
        parameters = { model = "vonkarman", rho = -1.0, "area[2]" = -3.0 }
        """)
    problems = problems_of(path, backend="inprocess")
    assert len(problems) == 3
    assert any("instance 'wind' (BiplaneWind): parameter 'model' = 'vonkarman' is not allowed"
               in p and "'von_karman_8785c'" in p for p in problems)
    assert any("parameter 'rho' = -1.0 kg/m3 is out of range" in p for p in problems)
    assert any("parameter 'area[2]' = -3.0 m2 is out of range" in p for p in problems)


def test_outputs_cannot_be_given_values(write_scenario):
    msg = one_problem(write_scenario(scenario_text(a_params="x = 1.0")))
    assert "instance 'a'" in msg and "'x' is an output" in msg


def test_step_not_a_whole_multiple_of_the_base_step(write_scenario):
    msg = one_problem(write_scenario(scenario_text(a_step=0.25)))
    assert "instance 'a': step 0.25 s is not a whole multiple of the base step 0.1 s" in msg


def test_stop_time_before_start_time(write_scenario):
    msg = one_problem(write_scenario(scenario_text(start=2.0, stop=1.0)))
    assert "stop time 1.0 s is not after the start time 2.0 s" in msg


def test_unknown_algorithm(write_scenario):
    msg = one_problem(write_scenario(scenario_text(algorithm="jacoby")))
    assert "unknown algorithm 'jacoby'" in msg and "did you mean 'jacobi'" in msg


def test_unknown_recorded_signal(write_scenario):
    extra = '[recording]\ninterval = 0.2\nsignals = ["a.x", "a.xx", "vv"]\n'
    problems = problems_of(write_scenario(scenario_text(extra=extra)))
    assert any("signal 'a.xx'" in p and "instance 'a'" in p and "no variable 'xx'" in p
               for p in problems)
    assert any("signal 'vv'" in p and "unknown instance 'vv'" in p for p in problems)


def test_record_interval_must_be_a_multiple_of_the_base_step(write_scenario):
    extra = '[recording]\ninterval = 0.15\nsignals = ["a.x"]\n'
    msg = one_problem(write_scenario(scenario_text(extra=extra)))
    assert "interval 0.15 s is not a whole multiple of the base step 0.1 s" in msg


def test_time_table_problems(write_scenario):
    extra = ('[[timetable]]\ntarget = "g.y"\ntimes = [0.0]\nvalues = [1.0]\n'
             '[[timetable]]\ntarget = "v.u[2]"\ntimes = [1.0, 0.5]\nvalues = [1.0, 2.0]\n'
             'interpolation = "cubic"\n')
    links = '"a.x -> g.u", "g.y -> a.u", "g.y -> v.u[1]", "a.x -> v.u[3]"'
    problems = problems_of(write_scenario(scenario_text(connections=links, extra=extra)))
    assert any("'g.y' is a Real output; a time table drives a Real input" in p for p in problems)
    assert any("time table of 'v.u[2]'" in p and "must not decrease" in p for p in problems)
    assert any("interpolation 'cubic'" in p for p in problems)


def test_every_problem_is_reported_at_once(write_scenario):
    links = '"a.xx -> g.u", "g.y -> zz.u", "g.u -> a.u"'
    text = scenario_text(connections=links, start=3.0, stop=1.0, algorithm="newton",
                         a_step=0.33, a_params="kk = 1.0")
    problems = problems_of(write_scenario(text))
    kinds = ["no variable 'xx'", "unknown instance 'zz'", "source 'g.u' is an input",
             "not after the start time", "unknown algorithm", "not a whole multiple",
             "unknown parameter 'kk'"]
    for kind in kinds:
        assert any(kind in p for p in problems), (kind, problems)
    assert len(problems) == len(kinds)


def test_overrides_are_applied_before_validation(write_scenario):
    path = write_scenario(scenario_text())
    sc = load_scenario(path, Overrides(stop=0.5, base_step=0.05, algorithm="gauss-seidel",
                                       set=["g.g=3", "a.k=2", "v.offset=[1, 2, 3]"]), build=False)
    assert (sc.simulation.stop, sc.simulation.base_step) == (0.5, 0.05)
    assert sc.simulation.algorithm == "gauss-seidel" and sc.simulation.n_steps == 10
    assert sc.instances["a"].ratio == 4          # its step 0.2 s over the new base step
    assert sc.instances["g"].parameters["g"] == 3.0
    assert sc.instances["a"].parameters["k"] == 2.0
    assert sc.instances["v"].parameters == {"offset[1]": 1.0, "offset[2]": 2.0, "offset[3]": 3.0}
    with pytest.raises(ScenarioError) as info:
        load_scenario(path, Overrides(stop=-1.0, set=["gg.g=1", "g.gg=1", "bad"]), build=False)
    # a problem with a value an option gave names the option, not the file
    assert sorted(info.value.problems) == sorted([
        "--stop: [simulation]: stop time -1.0 s is not after the start time 0.0 s",
        "--set 'gg.g=1': unknown instance 'gg'; did you mean 'g'?",
        "--set 'g.gg=1': instance 'g': unknown parameter 'gg' (model 'CosimGain'); did you "
        "mean 'g'?",
        "--set 'bad': expected instance.parameter=value"]), info.value.problems


def test_fmu_paths_are_relative_to_the_scenario_file(write_scenario, test_fmus, tmp_path):
    (tmp_path / "lib").mkdir()
    shutil.copy(test_fmus["CosimGain"], tmp_path / "lib" / "Gain.fmu")
    path = write_scenario("""
        [simulation]
        stop = 1.0
        base_step = 0.5
        [instances.g]
        fmu = "lib/Gain.fmu"
        parameters = { u = 2.0, select = 1 }
        [instances.h]
        fmu = "lib/Missing.fmu"
        """)
    msg = one_problem(path)
    assert "instance 'h'" in msg and "Missing.fmu not found" in msg


def test_unknown_model_name(write_scenario, tmp_path):
    path = write_scenario("""
        [simulation]
        stop = 1.0
        base_step = 0.5
        [instances.plant]
        fmu = "BiplanePlnt"
        """)
    msg = one_problem(path, fmu_dir=tmp_path)
    assert "instance 'plant'" in msg and "did you mean 'BiplanePlant'" in msg


def test_gauss_seidel_order_override_must_name_every_instance_once(write_scenario):
    text = scenario_text().replace('algorithm = "jacobi"',
                                   'algorithm = "jacobi"\norder = ["a", "a", "x"]')
    problems = problems_of(write_scenario(text))
    assert any("unknown instance 'x'" in p for p in problems)
    assert any("lists a more than once" in p for p in problems)
    assert any("missing g, v" in p for p in problems)


def test_misplaced_top_level_key_gets_a_hint(write_scenario):
    path = write_scenario("""
        [simulation]
        stop = 1.0
        base_step = 0.5
        [instances.g]
        fmu = "{CosimGain}"
        connections = ["g.y -> g.u"]
        """)
    msg = one_problem(path)
    assert "[instances.g]: unknown key 'connections'" in msg and "top-level keys" in msg


def test_invalid_toml_is_one_clear_problem(write_scenario):
    msg = one_problem(write_scenario("[simulation\nstop = 1\n"))
    assert "not valid TOML" in msg


def test_in_process_backend_validates_against_the_block_classes(write_scenario):
    path = write_scenario("""
        connections = ["plant.applied -> plant.cmd"]
        [simulation]
        stop = 0.01
        base_step = 0.001
        [instances.plant]
        fmu = "BiplanePlant"
        parameters = { mass = 10.0, initial_position = [0.0, 1.0, -2.0], noise_seed = 3 }
        """)
    sc = load_scenario(path, backend="inprocess")
    inst = sc.instances["plant"]
    assert inst.path is None and inst.model_name == "BiplanePlant"
    assert inst.parameters["initial_position[3]"] == -2.0 and inst.parameters["noise_seed"] == 3
    assert any("input 'force' is not connected" in w for w in sc.warnings)


def test_values_given_to_inputs_are_checked_against_the_blocks_input_ranges(write_scenario):
    """Bound inputs and time tables: the range declared on the block's input signal, the one
    the FMU declares as min/max and checks, with the wording of the parameter errors."""
    path = write_scenario("""
        [simulation]
        stop = 1.0
        base_step = 0.01
        [instances.plant]
        fmu = "BiplanePlant"
        parameters = { mass = -2.0 }
        [instances.estimator]
        fmu = "BiplaneEstimator"
        [[timetable]]
        target = "estimator.inv_mass"
        times = [0.0, 0.5, 0.7]
        values = [0.1, 0.0, 0.05]
        """)
    problems = problems_of(path, backend="inprocess")
    assert len(problems) == 2, problems
    assert any(p.endswith("instance 'plant' (BiplanePlant): input 'mass' = -2.0 kg is out of "
                          "range; expected a finite value in (0.0, inf)") for p in problems)
    assert any("time table of 'estimator.inv_mass': value at t = 0.5 s: instance 'estimator' "
               "(BiplaneEstimator): input 'inv_mass' = 0.0 1/kg is out of range; expected a "
               "finite value in (0.0, inf)" in p for p in problems)


def test_input_values_inside_the_range_load(write_scenario):
    path = write_scenario("""
        [simulation]
        stop = 1.0
        base_step = 0.01
        [instances.plant]
        fmu = "BiplanePlant"
        parameters = { mass = 1e-3 }
        [[timetable]]
        target = "plant.cmd[1]"
        times = [0.0, 0.5]
        values = [-1.0, 300.0]
        """)
    sc = load_scenario(path, backend="inprocess")
    assert sc.instances["plant"].parameters["mass"] == 1e-3
