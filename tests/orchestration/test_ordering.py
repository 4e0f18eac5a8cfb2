"""Gauss-Seidel order from the connection graph."""
from orchestration.cosim.ordering import gauss_seidel_order


def deps(table):
    """depends_on from {(instance, output): inputs}; missing entries depend on everything."""
    return lambda inst, out: frozenset(table.get((inst, out), {"*"}))


def test_a_chain_is_ordered_source_first_whatever_the_declaration_order():
    links = [("src", "y", "g1", "u"), ("g1", "y", "g2", "u")]
    order, notes = gauss_seidel_order(["g2", "g1", "src"], links, deps({}))
    assert order == ["src", "g1", "g2"] and notes == []


def test_a_cycle_is_broken_at_the_instance_without_direct_feedthrough():
    # the paper's loop: trajectory -> controller -> plant -> estimator -> controller,
    # plant <-> wind; estimator outputs and plant.state do not depend on inputs
    links = [("trajectory", "pos", "controller", "pos"),
             ("estimator", "zeta1", "controller", "zeta1"),
             ("controller", "cmd", "plant", "cmd"),
             ("plant", "meas", "estimator", "meas"),
             ("plant", "applied", "estimator", "applied"),
             ("plant", "state", "wind", "velocity"),
             ("wind", "force", "plant", "force")]
    table = {("estimator", "zeta1"): set(), ("plant", "meas"): set(), ("plant", "state"): set(),
             ("trajectory", "pos"): set()}
    order, notes = gauss_seidel_order(["plant", "wind", "trajectory", "estimator", "controller"],
                                      links, deps(table))
    assert order == ["trajectory", "estimator", "controller", "plant", "wind"]
    assert len(notes) == 2 and "broken at 'estimator'" in notes[0] and "'plant'" in notes[1]


def test_an_algebraic_loop_is_broken_at_the_first_declared_instance_and_reported():
    links = [("a", "y", "b", "u"), ("b", "y", "a", "u")]
    order, notes = gauss_seidel_order(["b", "a"], links, deps({}))
    assert order == ["b", "a"]
    assert len(notes) == 1 and "algebraic loop" in notes[0]


def test_self_connections_do_not_constrain_the_order():
    links = [("a", "y", "a", "u"), ("a", "y", "b", "u")]
    order, notes = gauss_seidel_order(["b", "a"], links, deps({}))
    assert order == ["a", "b"] and notes == []
