"""The master on small FMUs with closed-form answers.

Two first-order systems x1' = -a1 x1 + k1 x2, x2' = -a2 x2 + k2 x1, each an FMU that integrates
its own equation exactly over a step with its input held. The master's only error is then the
coupling: Jacobi and Gauss-Seidel must reproduce their exact discrete recursions to rounding, and
converge to the continuous solution x(t) = expm(A t) x0 at first order as the step shrinks.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from orchestration import (
    ScenarioError,
    SimulationError,
    System,
    load_scenario,
    read_results,
    simulate,
)
from orchestration.cosim.master import Master
from orchestration.cosim.observers import CsvRecorder
from orchestration.cosim.scenario import Overrides

A1, K1, A2, K2 = 1.0, 0.5, 2.0, 1.0
X0 = (1.0, 0.0)

SIGNALS = ["a.x", "b.x", "a.steps", "b.steps", "a.last_time", "b.last_time", "a.last_h",
           "b.last_h", "b.last_u", "b.u"]


def coupled(test_fmus, h, algorithm="jacobi", stop=2.0, step_a=None, step_b=None,
            interval=None, order=None):
    """The two coupled first-order FMUs as a :class:`orchestration.System`."""
    system = System(stop=stop, base_step=h, algorithm=algorithm, order=order)
    fmu = test_fmus["CosimFirstOrder"]
    system.add("a", fmu, step=step_a or h, parameters={"a": A1, "k": K1, "x0": X0[0]})
    system.add("b", fmu, step=step_b or h, parameters={"a": A2, "k": K2, "x0": X0[1]})
    system.connect("a.x", "b.u")
    system.connect("b.x", "a.u")
    system.record(SIGNALS, interval=interval or h)
    return system


def run_coupled(test_fmus, h, algorithm="jacobi", **options):
    return simulate(coupled(test_fmus, h, algorithm, **options).build())


def exact(t):
    """x(t) = V exp(L t) V^-1 x0 of the coupled continuous system."""
    A = np.array([[-A1, K1], [K2, -A2]])
    lam, V = np.linalg.eig(A)
    c = np.linalg.solve(V, np.array(X0))
    return (V * np.exp(np.outer(np.atleast_1d(t), lam))[:, None, :] * c).sum(axis=2)


def recursion(h, n, kind):
    """The exact discrete co-simulation sequence (exact zero-order-hold steps)."""
    e1, e2 = math.exp(-A1 * h), math.exp(-A2 * h)
    c1, c2 = (1 - e1) * K1 / A1, (1 - e2) * K2 / A2
    x1, x2 = X0
    out = [(x1, x2)]
    for _ in range(n):
        if kind == "jacobi":
            x1, x2 = e1 * x1 + c1 * x2, e2 * x2 + c2 * x1
        elif kind == "a-then-b":
            x1 = e1 * x1 + c1 * x2
            x2 = e2 * x2 + c2 * x1
        else:   # b then a
            x2 = e2 * x2 + c2 * x1
            x1 = e1 * x1 + c1 * x2
        out.append((x1, x2))
    return np.array(out)


@pytest.mark.parametrize("algorithm, order, kind", [
    ("jacobi", None, "jacobi"),
    ("gauss-seidel", None, "a-then-b"),          # an algebraic loop: declaration order
    ("gauss-seidel", ["b", "a"], "b-then-a"),    # explicit override
])
def test_results_equal_the_exact_discrete_recursion(test_fmus, algorithm, order,
                                                    kind):
    h = 0.05
    r = run_coupled(test_fmus, h, algorithm, order=order)
    expected = recursion(h, 40, kind)
    assert len(r.time) == 41
    np.testing.assert_allclose(r["a.x"], expected[:, 0], rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(r["b.x"], expected[:, 1], rtol=1e-13, atol=1e-15)


@pytest.mark.parametrize("algorithm", ["jacobi", "gauss-seidel"])
def test_first_order_convergence_to_the_continuous_solution(test_fmus, algorithm):
    steps = [0.1, 0.05, 0.025, 0.0125]
    errors = []
    for h in steps:
        r = run_coupled(test_fmus, h, algorithm, stop=2.0, interval=0.1)
        truth = exact(r.time)
        errors.append(max(np.max(np.abs(r["a.x"] - truth[:, 0])),
                          np.max(np.abs(r["b.x"] - truth[:, 1]))))
    orders = [math.log2(e0 / e1) for e0, e1 in zip(errors, errors[1:])]
    assert all(0.85 < p < 1.15 for p in orders), (errors, orders)
    assert errors[-1] < 0.01


def test_multi_rate_steps_each_instance_the_right_number_of_times(test_fmus):
    h = 0.01
    r = run_coupled(test_fmus, h, "jacobi", stop=1.0, step_a=h, step_b=5 * h,
                    interval=5 * h)
    # a every base step, b every 5th; counts at every recorded time
    np.testing.assert_array_equal(r["a.steps"], np.round(r.time / h))
    np.testing.assert_array_equal(r["b.steps"], np.round(r.time / (5 * h)))
    assert r["a.steps"][-1] == 100 and r["b.steps"][-1] == 20
    # b's steps start at whole multiples of its step, over its step
    assert r["b.last_time"][-1] == pytest.approx(0.95, abs=1e-12) and r["b.last_h"][-1] == 0.05
    # b's input is held between its steps: it got a.x as it was when its step started
    # (Jacobi), and the recorded input is the value it holds
    np.testing.assert_array_equal(r["b.last_u"][1:], r["a.x"][:-1])
    np.testing.assert_array_equal(r["b.u"][1:], r["a.x"][:-1])


def test_the_last_slow_step_is_shortened_to_end_at_the_stop_time(test_fmus):
    h = 0.01
    r = run_coupled(test_fmus, h, "gauss-seidel", stop=0.97, step_a=h,
                    step_b=5 * h, interval=h)
    assert r["b.steps"][-1] == 20 and r["a.steps"][-1] == 97
    assert r["b.last_time"][-1] == pytest.approx(0.95, abs=1e-12)
    assert r["b.last_h"][-1] == pytest.approx(0.02, abs=1e-12)


def test_time_comes_from_the_step_count_not_a_sum(test_fmus):
    h, n = 0.1, 1000
    r = run_coupled(test_fmus, h, "jacobi", stop=n * h)
    np.testing.assert_array_equal(r.time, np.arange(n + 1) * h)
    assert r["a.last_time"][-1] == (n - 1) * h
    accumulated = 0.0
    for _ in range(n - 1):
        accumulated += h
    assert accumulated != (n - 1) * h     # what t += h would have passed instead


TABLES = """
connections = []
[simulation]
stop = 1.0
base_step = 0.1
[instances.hold]
fmu = "{CosimGain}"
parameters = { g = 2.0, b = 0.5, select = 0 }
[instances.ramp]
fmu = "{CosimGain}"
parameters = { select = 0 }
[[timetable]]
target = "hold.u"
times = [0.0, 0.3, 0.6]
values = [1.0, 2.0, 3.0]
[[timetable]]
target = "ramp.u"
times = [0.2, 0.7]
values = [0.0, 10.0]
interpolation = "linear"
[recording]
signals = ["hold.u", "hold.y", "ramp.u"]
"""


def test_time_tables_hold_or_interpolate_and_feed_the_inputs(write_scenario, tmp_path):
    sc = load_scenario(write_scenario(TABLES))
    Master(sc, [CsvRecorder(tmp_path / "tables")]).run()
    r = read_results(tmp_path / "tables")
    # the row at t_{n+1} shows the input held over the step from t_n (and at t0 its value at t0)
    t_in = np.concatenate([[0.0], r.time[:-1]])
    hold = np.where(t_in < 0.3 - 1e-9, 1.0, np.where(t_in < 0.6 - 1e-9, 2.0, 3.0))
    np.testing.assert_array_equal(r["hold.u"], hold)
    np.testing.assert_allclose(r["hold.y"], 2.0 * hold + 0.5, rtol=1e-15)
    ramp = np.clip((t_in - 0.2) / 0.5, 0.0, 1.0) * 10.0
    np.testing.assert_allclose(r["ramp.u"], ramp, atol=1e-12)


@pytest.mark.parametrize("times, values", [
    ([0.0, 0.3, 0.6], [1.0, 2.0, 3.0]),                         # on the grid (0.1 * 3 > 0.3)
    ([0.05, 0.25, 0.3 - 1e-13, 0.65], [4.0, 1.0, 2.0, 1.0]),     # off it, just before it, repeats
    ([0.0, 0.31, 0.32, 5.0], [1.0, 1.0, 7.0, 9.0]),             # two changes in one step; after
])
def test_held_tables_change_at_the_steps_their_values_say(write_scenario, tmp_path, times,
                                                          values):
    """The master applies a held table's value only at the steps where it changes; the input
    the instance holds over each step is the table's value at the step's start, as evaluated
    at every step."""
    text = TABLES.replace("times = [0.0, 0.3, 0.6]", f"times = {times}").replace(
        "values = [1.0, 2.0, 3.0]", f"values = {values}")
    sc = load_scenario(write_scenario(text))
    table = next(tt for tt in sc.timetables if tt.target == "hold")
    Master(sc, [CsvRecorder(tmp_path / "tables")]).run()
    r = read_results(tmp_path / "tables")
    expected = [table.value(0.0)] + [table.value(0.0 + n * 0.1) for n in range(10)]
    assert r["hold.u"].tolist() == expected


CHAIN = """
connections = ["src.x -> g1.u", "g1.y -> g2.u"]
[simulation]
stop = 1.0
base_step = 0.1
algorithm = "{algorithm}"
# declared sink first: the order must come from the connection graph
[instances.g2]
fmu = "{{CosimGain}}"
parameters = {{ g = 3.0, b = 1.0, select = 0 }}
[instances.g1]
fmu = "{{CosimGain}}"
parameters = {{ g = 2.0, b = -1.0, select = 0 }}
[instances.src]
fmu = "{{CosimFirstOrder}}"
parameters = {{ a = 1.0, k = 0.0, x0 = 2.0, u = 0.0 }}
[recording]
signals = ["src.x", "g1.y", "g2.y"]
"""


def chain(x):
    return 3.0 * (2.0 * x - 1.0) + 1.0


@pytest.mark.parametrize("algorithm", ["jacobi", "gauss-seidel"])
def test_initialisation_propagates_through_feedthrough_chains(write_scenario, tmp_path,
                                                              algorithm):
    sc = load_scenario(write_scenario(CHAIN.format(algorithm=algorithm)))
    master = Master(sc, [CsvRecorder(tmp_path / algorithm)])
    assert master.order == ["src", "g1", "g2"]
    master.run()
    r = read_results(tmp_path / algorithm)
    assert r["src.x"][0] == 2.0 and r["g1.y"][0] == 3.0 and r["g2.y"][0] == chain(2.0)
    x = r["src.x"]
    np.testing.assert_allclose(x, 2.0 * np.exp(-r.time), rtol=1e-12)   # exact steps, k = 0
    if algorithm == "gauss-seidel":   # in graph order: no delay along the chain
        np.testing.assert_allclose(r["g2.y"], chain(x), rtol=1e-14)
    else:                             # Jacobi: one step of delay per link
        np.testing.assert_allclose(r["g2.y"][2:], chain(x[:-2]), rtol=1e-14)


def test_in_process_backend_falls_at_the_analytic_rate(write_scenario, tmp_path):
    """The plant block alone in-process, thrust 0: free fall z = g t^2 / 2 (RK4 is exact)."""
    path = write_scenario("""
        [simulation]
        stop = 0.5
        base_step = 0.01
        [instances.plant]
        fmu = "BiplanePlant"
        [instances.plant.parameters]
        "cmd[1]" = 0.0
        force = [0.0, 0.0, 0.0]
        moment = [0.0, 0.0, 0.0]
        mass = 12.0
        [recording]
        interval = 0.05
        signals = ["plant.state[7]", "plant.state[8]", "plant.applied[1]", "plant.cmd[1]"]
        """)
    sc = load_scenario(path, Overrides(set=["plant.cmd[2]=0", "plant.cmd[3]=0", "plant.cmd[4]=0"]),
                       backend="inprocess")
    assert sc.warnings == []
    Master(sc, [CsvRecorder(tmp_path / "fall")]).run()
    r = read_results(tmp_path / "fall")
    g = 9.8
    np.testing.assert_allclose(r["plant.state[7]"], 0.5 * g * r.time ** 2, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(r["plant.state[8]"], g * r.time, rtol=1e-12, atol=1e-15)
    assert np.all(r["plant.applied[1]"] == 0.0) and np.all(r["plant.cmd[1]"] == 0.0)


def test_each_step_makes_one_set_one_step_and_one_get_per_instance(test_fmus, monkeypatch):
    """Performance by design: per base step and instance exactly one fmi2SetReal, one
    fmi2DoStep and one fmi2GetReal (all inputs / outputs in one call each)."""
    from collections import Counter

    from orchestration.cosim.fmu_instance import FmuInstance

    calls: Counter = Counter()
    bind, hot_calls = FmuInstance.bind, FmuInstance.hot_calls

    def counting(f, key):
        def counted(*a):
            calls[key] += 1
            return f(*a)
        return counted

    def counting_bind(self, *args):       # the calls of the initialisation
        bind(self, *args)
        for attr in ("_set_real", "_do_step", "_get_real"):
            setattr(self, attr, counting(getattr(self, attr), (self.name, attr)))

    def counting_hot_calls(self, clock):  # the stepping loop's
        set_in, step_over, get = hot_calls(self, clock)
        return (counting(set_in, (self.name, "_set_real")),
                lambda h: counting(step_over(h), (self.name, "_do_step")),
                counting(get, (self.name, "_get_real")))

    monkeypatch.setattr(FmuInstance, "bind", counting_bind)
    monkeypatch.setattr(FmuInstance, "hot_calls", counting_hot_calls)
    h = 0.01
    run_coupled(test_fmus, h, "gauss-seidel", stop=1.0, step_b=2 * h)
    init_a = calls[("a", "_set_real")] - calls[("a", "_do_step")]
    for name, n in (("a", 100), ("b", 50)):
        assert calls[(name, "_do_step")] == n
        init = calls[(name, "_set_real")] - n          # the initialisation sweeps
        assert calls[(name, "_get_real")] - n == init == init_a and 2 <= init <= 6


def test_results_in_memory_equal_the_results_file(test_fmus, tmp_path):
    """simulate(out_dir=...) returns what read_results reads back, bit for bit."""
    system = coupled(test_fmus, 0.01, "gauss-seidel", stop=0.5, step_b=0.02, interval=0.02)
    in_memory = simulate(system.build(), out_dir=tmp_path / "run")
    from_disk = read_results(tmp_path / "run")
    assert in_memory.columns == from_disk.columns == SIGNALS
    assert len(in_memory.time) == 26 and in_memory.summary.steps == 50
    for name in ["time", *SIGNALS]:
        np.testing.assert_array_equal(in_memory[name], from_disk[name], err_msg=name)
    assert in_memory.metadata["status"] == from_disk.metadata["status"] == "ok"


def test_a_built_system_equals_the_same_scenario_from_a_file(test_fmus, write_scenario):
    """System(...).build() and the TOML file with the same tables give the same run."""
    system = coupled(test_fmus, 0.05, "jacobi", stop=1.0)
    text = f"""
connections = ["a.x -> b.u", "b.x -> a.u"]
[simulation]
stop = 1.0
base_step = 0.05
algorithm = "jacobi"
[instances.a]
fmu = "{{CosimFirstOrder}}"
parameters = {{ a = {A1}, k = {K1}, x0 = {X0[0]} }}
[instances.b]
fmu = "{{CosimFirstOrder}}"
parameters = {{ a = {A2}, k = {K2}, x0 = {X0[1]} }}
[recording]
interval = 0.05
signals = {SIGNALS!r}
""".replace("'", '"')
    from_file = simulate(load_scenario(write_scenario(text)))
    built = simulate(system.build())
    for name in ["time", *SIGNALS]:
        np.testing.assert_array_equal(built[name], from_file[name], err_msg=name)


def test_build_reports_every_problem_at_once(test_fmus):
    system = System(stop=1.0, base_step=0.01)
    system.add("a", test_fmus["CosimFirstOrder"], step=0.015, parameters={"aa": 1.0})
    system.add("a", test_fmus["CosimFirstOrder"])
    system.connect("a.x", "a.nope")
    with pytest.raises(ScenarioError) as info:
        system.build()
    problems = "\n".join(info.value.problems)
    assert len(info.value.problems) == 4, problems
    for text in ("added twice", "not a whole multiple", "unknown parameter 'aa'", "'nope'"):
        assert text in problems


def test_a_failed_simulate_carries_the_partial_results(test_fmus):
    system = System(stop=1.0, base_step=0.01)
    system.add("f", test_fmus["CosimFaulty"], parameters={"fail_time": 0.5, "mode": 1,
                                                          "u": 0.0})
    system.record(["f.y"], interval=0.1)
    with pytest.raises(SimulationError) as info:
        simulate(system.build())
    partial = info.value.results
    assert info.value.instance == "f" and info.value.time == pytest.approx(0.49)
    assert partial.summary.status == "failed" and partial.metadata["status"] == "failed"
    # the rows up to the failure: t = 0 .. 0.4 s, y = t
    np.testing.assert_allclose(partial.time, [0.0, 0.1, 0.2, 0.3, 0.4], atol=1e-15)
    np.testing.assert_allclose(partial["f.y"], partial.time, atol=1e-12)
