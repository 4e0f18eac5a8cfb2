"""The loader's semantic checks are pure functions: variables in, the problems out."""
from __future__ import annotations

from orchestration.cosim.checks import (
    connection_problems,
    order_problems,
    range_problem,
    table_problems,
    unconnected_warnings,
)
from orchestration.cosim.interface import Interface, Variable


def var(name, causality, type_="Real", **kw):
    return Variable(name=name, vr=0, type=type_, causality=causality, **kw)


def test_a_connection_goes_from_outputs_to_inputs_element_by_element():
    y, u = var("y", "output"), var("u", "input")
    assert connection_problems(("a", [y]), ("b", [u]), "a.y", "b.u") == []
    problems = connection_problems(("a", [u]), ("b", [y, y]), "a.u", "b.y")
    assert problems == [
        "the source 'a.u' is an input; a connection goes from an output to an input",
        "the destination 'b.y' is an output; a connection goes from an output to an input",
        "1 source elements ('a.u') for 2 destination elements ('b.y')"]
    n = var("n", "output", "Integer")
    assert connection_problems(("a", [n]), ("b", [u]), "a.n", "b.u") == [
        "type mismatch: 'a.n' is Integer, 'b.u' is Real"]


def test_an_order_lists_every_resolved_instance_once():
    assert order_problems(["b", "a"], ["a", "b"], set()) == []
    assert order_problems(["a", "a", "x"], ["a", "b", "c"], {"c"}) == [
        "order names unknown instance 'x'; known: a, b, c",
        "order lists a more than once",
        "order must list every instance; missing b"]


def test_ranges_and_time_tables():
    v = var("k", "parameter", min=0.0, max=1.0)
    assert range_problem(v, 0.5) == ""
    assert range_problem(v, 2.0) == ("parameter 'k' = 2.0 is outside [0.0, 1.0] (its min and "
                                     "max in the model)")
    assert table_problems([0.0, 1.0], [1.0, 2.0], "hold") == []
    assert table_problems([1.0, 0.0], [1.0, 2.0], "cubic") == [
        "'times' must not decrease", "interpolation 'cubic'; expected one of hold, linear"]


def test_unconnected_inputs_warn_once_per_vector():
    iface = Interface("M", {v.name: v for v in (var("u[1]", "input", start=0.0),
                                                 var("u[2]", "input", start=1.0),
                                                 var("w", "input", start=2.0))})
    assert unconnected_warnings("m", iface, {"w"}) == [
        "instance 'm': input 'u' is not connected; it stays at its start values (0.0, 1.0)"]
    assert unconnected_warnings("m", iface, {"u[1]"}) == [
        "instance 'm': input 'u[2]' is not connected; it stays at its start value 1.0",
        "instance 'm': input 'w' is not connected; it stays at its start value 2.0"]
