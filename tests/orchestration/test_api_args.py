"""Every entry point of the Python API checks its arguments: a value of the wrong type or out of
range is one clear error naming the call and the argument, never a string iterated character by
character, a bool taken for a number or an OverflowError. Scenario values give ScenarioError (as
in a file); how to run gives TypeError / ValueError. Real in-process runs, no mocks."""
from __future__ import annotations

import pytest

from orchestration import ScenarioError, System, load_scenario, simulate
from orchestration.api import add_metrics, with_stop

BIG = 10**400


def system(**kw) -> System:
    s = System(**{"stop": 0.1, "base_step": 0.01, **kw})
    s.add("trajectory", "BiplaneTrajectory")
    s.record(["trajectory.pos[3]"])
    return s


@pytest.fixture(scope="module")
def built():
    return system().build(backend="inprocess")


def problems(s: System) -> list[str]:
    with pytest.raises(ScenarioError) as info:
        s.build(backend="inprocess")
    return info.value.problems


@pytest.mark.parametrize("stop,text", [
    ("10", "stop must be a finite number (s; an int or a float, not a bool); got str '10'"),
    (True, "got bool True"),
    (False, "got bool False"),
    (BIG, "got int 100000...(401 digits)"),
    (float("nan"), "got float nan"),
    ([1.0], "got list [1.0]"),
], ids=["string", "true", "false", "10**400", "nan", "list"])
def test_simulate_stop_of_the_wrong_type_is_a_scenario_error_as_in_a_system(built, stop, text):
    with pytest.raises(ScenarioError) as info:
        simulate(built, stop=stop)
    [problem] = info.value.problems
    assert problem.startswith("simulate(stop=") and text in problem, problem
    with pytest.raises(ScenarioError) as info:            # the same value in a System
        system(stop=stop).build(backend="inprocess")
    [problem] = info.value.problems
    assert "'stop' = " in problem and "must be a finite number" in problem, problem
    with pytest.raises(ScenarioError, match="with_stop"):
        with_stop(built, stop)


def test_a_good_stop_still_runs(built):
    assert simulate(built, stop=0.05).time.tolist() == [0.0, 0.01, 0.02, 0.03, 0.04, 0.05]
    assert simulate(built, stop=1).time[-1] == 1.0               # an int is a number


def test_a_string_where_a_list_is_expected_is_one_problem_not_its_characters():
    s = System(stop=0.1, base_step=0.01)
    s.add("trajectory", "BiplaneTrajectory")
    s.record("trajectory.pos")
    assert problems(s) == ["<System>: System.record(signals='trajectory.pos'): signals must be a "
                           "list of signal names, not a single str (write ['trajectory.pos'])"]
    s = system(order="trajectory")
    assert problems(s) == ["<System>: System(order='trajectory'): order must be a list of "
                           "instance names, not a single str (write ['trajectory'])"]


def test_iterables_other_than_lists_are_still_taken_whole():
    s = System(stop=0.1, base_step=0.01, order=(n for n in ["trajectory"]))
    s.add("trajectory", "BiplaneTrajectory")
    s.record(n for n in ["trajectory.pos[3]"])
    r = simulate(s.build(backend="inprocess"))
    assert r.columns == ["trajectory.pos[3]"] and len(r.time) == 11


@pytest.mark.parametrize("change,text", [
    (lambda s: s.add(3, "BiplanePlant"), "System.add(name=...): name must be a string; got int 3"),
    (lambda s: s.add("plant", 7), "System.add(fmu=...): fmu must be a path or a name"),
    (lambda s: s.add("plant", "BiplanePlant", parameters=[("mass", 2.0)]),
     "System.add(parameters=...): parameters must be a dict of names to values; got list"),
    (lambda s: s.add("plant", "BiplanePlant", parameters={1: 2.0}),
     "parameters has the key int 1, not a name"),
    (lambda s: s.add("plant", "BiplanePlant", parameters={"mass": BIG}),
     "input 'mass' is Real; 100000...(401 digits) is not a finite Real value"),
    (lambda s: s.add("plant", "BiplanePlant", parameters={"mass": True}),
     "True is not a Real value"),
    (lambda s: s.add("plant", "BiplanePlant", step=True), "step = True s must be a finite number"),
    (lambda s: s.add("plant", "BiplanePlant", step=BIG), "step = 100000...(401 digits) s"),
    (lambda s: s.replace("trajectory", "BiplaneTrajectory", parameters="mass=2"),
     "System.replace(parameters=...): parameters must be a dict"),
    (lambda s: s.connect("trajectory.pos", 5), "System.connect(dst=...): dst must be a string"),
    (lambda s: s.timetable("trajectory.x", "01", [1.0, 2.0]),
     "System.timetable(times=...): times must be a list of numbers; got str '01'"),
    (lambda s: s.timetable("trajectory.x", [0.0, BIG], [1.0, 2.0]),
     "times must be finite numbers; got 100000...(401 digits)"),
    (lambda s: s.timetable("trajectory.x", [0.0], [True]), "must be non-empty lists of numbers"),
    (lambda s: s.record(["trajectory.pos", 3]), "its item int 3 is not a string"),
    (lambda s: s.record({"trajectory.pos": 1}), "signals must be a list of signal names; got dict"),
    (lambda s: s.record(["trajectory.pos"], interval=True), "interval = True s must be a finite"),
    (lambda s: s.record(["trajectory.pos"], interval=BIG), "interval = 100000...(401 digits)"),
], ids=["name", "fmu", "parameters-list", "parameter-key", "parameter-10**400", "parameter-bool",
        "step-bool", "step-10**400", "replace-parameters", "connect", "times-string",
        "times-10**400", "values-bool", "signal-not-a-string", "signals-dict", "interval-bool",
        "interval-10**400"])
def test_a_system_method_given_the_wrong_type_reports_it_at_build(change, text):
    s = system()
    change(s)
    found = problems(s)
    assert any(text in p for p in found), found


@pytest.mark.parametrize("call,error,text", [
    (lambda b: simulate(5), TypeError, "simulate(scenario=...): scenario must be a Scenario, a "
     "path or a name (str or Path); got int 5"),
    (lambda b: simulate(b, out_dir=3), TypeError, "simulate(out_dir=...): out_dir must be a path"),
    (lambda b: simulate(b, progress="yes"), TypeError, "progress must be a function or None"),
    (lambda b: simulate(b, overwrite=1), TypeError, "overwrite must be True or False; got int 1"),
    (lambda b: simulate(b, handle_signals="no"), TypeError, "handle_signals must be True or"),
    (lambda b: simulate(b, time_calls=None), TypeError, "time_calls must be True or False"),
    (lambda b: system().build(backend="gpu"), ValueError, "System.build(backend='gpu'): backend "
     "must be 'fmu' or 'inprocess'"),
    (lambda b: system().build(backend=None), TypeError, "backend must be 'fmu' or 'inprocess'"),
    (lambda b: system().build(backend="inprocess", force="yes"), TypeError, "force must be True"),
    (lambda b: system().build(backend="inprocess", fmu_dir=1), TypeError, "fmu_dir must be a"),
    (lambda b: load_scenario(3), TypeError, "load_scenario(path=...): path must be a path"),
    (lambda b: load_scenario("default", backend="gpu"), ValueError, "backend must be 'fmu'"),
    (lambda b: load_scenario("default", overrides={"stop": 1}), TypeError, "overrides must be an "
     "Overrides or None; got dict"),
    (lambda b: load_scenario("default", steps={"controller": "0.01"}), ScenarioError,
     "load_scenario(steps['controller']='0.01'): steps['controller'] must be a finite number"),
    (lambda b: load_scenario("default", steps={"controller": True}), ScenarioError, "not a bool"),
    (lambda b: load_scenario("default", use="controller=BiplaneHC"), ScenarioError,
     "use must be a dict of names to values; got str"),
    (lambda b: load_scenario("default", use={"controller": 3}), ScenarioError,
     "use['controller'] must be a path or a name"),
    (lambda b: add_metrics("results"), TypeError, "add_metrics(results=...): results must be a "
     "Results; got str"),
], ids=["scenario", "out_dir", "progress", "overwrite", "handle_signals", "time_calls",
        "backend-value", "backend-type", "force", "fmu_dir", "load-path", "load-backend",
        "load-overrides", "load-steps", "load-steps-bool", "load-use", "load-use-value",
        "add_metrics"])
def test_an_argument_of_the_wrong_type_names_the_call_and_the_argument(built, call, error, text):
    with pytest.raises(error) as info:
        call(built)
    assert type(info.value) is error or error is ScenarioError
    assert text in str(info.value), str(info.value)
