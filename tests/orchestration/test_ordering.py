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


def test_a_large_generated_system_is_ordered_source_first_and_its_loops_reported():
    # 10,000 instances: a chain declared last first, side branches, and a ring of 3 in the
    # middle whose instance r1 has no direct feedthrough (the cycle is broken exactly there)
    import random
    rng = random.Random(7)
    n = 10_000
    names = [f"g{i}" for i in reversed(range(n))] + ["r0", "r1", "r2"]
    links = [(f"g{i}", "y", f"g{i + 1}", "u") for i in range(n - 1)]
    links += [(f"g{i}", "y", f"g{j}", "v") for i, j in
              ((rng.randrange(n - 1), 0) for _ in range(2000)) for j in [rng.randrange(i + 1, n)]]
    links += [("g5000", "y", "r0", "u"), ("r0", "y", "r1", "u"), ("r1", "y", "r2", "u"),
              ("r2", "y", "r0", "v"), ("r2", "y", "g6000", "w")]
    order, notes = gauss_seidel_order(names, links, deps({("r1", "y"): set()}))
    assert sorted(order) == sorted(names)
    pos = {name: k for k, name in enumerate(order)}
    broken = [(s, d) for s, _, d, _ in links if pos[s] > pos[d]]
    assert broken == [("r0", "r1")]            # the only link against the order: r1 first
    assert notes == ["cycle among r0, r1, r2 broken at 'r1' (its outputs into the cycle do not "
                     "depend directly on its inputs)"]


def test_a_self_loop_through_direct_feedthrough_is_an_algebraic_loop_note():
    links = [("a", "y", "a", "u"), ("a", "y", "a", "v"), ("a", "y", "b", "u"),
             ("b", "y", "b", "u")]
    order, notes = gauss_seidel_order(["a", "b"], links,
                                      deps({("a", "y"): {"u", "v"}, ("b", "y"): set()}))
    assert order == ["a", "b"]
    assert notes == ["algebraic loop in 'a': its output 'y' feeds its own input 'u' and depends "
                     "on it directly; the input gets the output of the step before (a one-step "
                     "delay)"]      # once for 'a'; none for 'b', whose y does not depend on u


def _ring(n: int, fmu) -> str:
    links = "\n".join(f'"g{i}.y -> g{(i + 1) % n}.u",' for i in range(n))
    instances = "\n".join(f'[instances.g{i}]\nfmu = "{fmu.as_posix()}"' for i in range(n))
    return (f"connections = [\n{links}\n]\n[simulation]\nstop = 0.1\nbase_step = 0.01\n"
            f'algorithm = "jacobi"\n{instances}\n')


def test_validate_of_a_ring_of_10000_fmus_names_the_loop_in_one_bounded_note(
        tmp_path, test_fmus, capsys):
    from orchestration.cli import main
    path = tmp_path / "ring.toml"
    path.write_text(_ring(10_000, test_fmus["CosimGain"]), encoding="utf-8")
    assert main(["validate", str(path)]) == 0
    out = capsys.readouterr().out
    assert "OK: 10000 instances, 10000 connections" in out
    notes = [line for line in out.splitlines() if "note:" in line]
    assert notes == ["  note: algebraic loop among g0, g1, g2, g3, g4, g5, g6, g7, g8, g9 and "
                     "9990 more: every instance has direct feedthrough; Gauss-Seidel breaks it "
                     "at 'g0' with a one-step delay"]


def test_validate_notes_an_fmu_whose_output_feeds_its_own_input(write_scenario, capsys):
    from orchestration.cli import main
    path = write_scenario("""
        connections = ["a.y -> a.u"]
        [simulation]
        stop = 0.1
        base_step = 0.01
        [instances.a]
        fmu = "{CosimGain}"
        """)
    assert main(["validate", str(path)]) == 0
    out = capsys.readouterr().out
    assert "note: algebraic loop in 'a': its output 'y' feeds its own input 'u'" in out


def test_a_connection_written_100000_times_is_one_problem_with_the_count(write_scenario, capsys):
    from orchestration.cli import main
    repeated = '"a.y -> b.u",\n' * 100_000
    path = write_scenario(f"""
connections = [
{repeated}]
[simulation]
stop = 0.1
base_step = 0.01
[instances.a]
fmu = "{{CosimGain}}"
[instances.b]
fmu = "{{CosimGain}}"
""")
    assert main(["validate", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: 1 problem in the scenario:\n")
    assert (f"{path}:4: connection 'a.y -> b.u' is written 100000 times (the first repeat "
            "here); an input has one source: write it once") in err
    assert len(err.splitlines()) < 10
