"""THE FMUs IN ANOTHER MASTER: a container FMU of the FMU Manipulation Toolbox, run by fmpy.

fmu-manipulation-toolbox builds one FMU that embeds the others and steps them with its own
native master (``binaries/linux64/<container>.so``, shipped in its wheel): Jacobi by default,
Gauss-Seidel in the order of its configuration with ``sequential``. Its configuration is built
here from the loaded scenario through the toolbox's Python API (``AssemblyNode``: ``add_fmu``,
``add_link``, ``add_start_value`` for the parameter bindings, ``add_input`` for a time-table
target, ``add_output`` for the positions, ``make_fmu``); fmpy's ``simulate_fmu`` runs the
container (a time table becomes fmpy's ``input`` signal).

The container initialises the embedded FMUs one after the other in its configuration order, and
an FMU inside a loop gets 0.0 for the inputs fed from FMUs after it: with our Gauss-Seidel order
(estimator before controller) the estimator's ``inv_mass`` is 0.0 and its initialisation fails.
So the containers here list the controller before the estimator.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

fmt = pytest.importorskip("fmu_manipulation_toolbox",
                          reason="fmu-manipulation-toolbox is not installed "
                                 "(pip install fmu-manipulation-toolbox==2.0)")

from fmpy import simulate_fmu  # noqa: E402
from fmpy.fmi1 import FMICallException  # noqa: E402
from fmu_manipulation_toolbox.assembly import AssemblyNode  # noqa: E402

import host_common as hc  # noqa: E402

#: A configuration order the container can initialise (see the module docstring).
CONTAINER_ORDER = ["trajectory", "controller", "estimator", "plant", "wind"]
#: Our own Gauss-Seidel order of the default loop.
OUR_ORDER = ["trajectory", "estimator", "controller", "plant", "wind"]


def _port(instance: str, variable: str) -> str:
    return f"{instance}_{variable.replace('[', '_').replace(']', '')}"


def build_container(sc, order: list[str], out_dir: Path, sequential: bool, name: str,
                    fmi_version: int = 2) -> Path:
    """A container FMU of ``sc``'s instances, wired from its connection list; its own interface
    FMI ``fmi_version`` (2 or 3), whatever the embedded FMUs' versions."""
    assert sorted(order) == sorted(sc.instances)
    fmu = {inst: f"{inst}.fmu" for inst in order}      # embedded under the instance's name
    node = AssemblyNode(f"{name}.fmu", step_size=sc.simulation.base_step, sequential=sequential,
                        auto_link=False, auto_input=False, auto_output=False)
    for inst in order:
        node.add_fmu(fmu[inst], str(sc.instances[inst].path))
    for src, s, dst, d in hc.links(sc):
        node.add_link(fmu[src], s, fmu[dst], d)
    tables = {(tt.target, tt.variable) for tt in sc.timetables}
    for inst, var, value in hc.initial_values(sc):
        if (inst, var) in tables:
            node.add_input(_port(inst, var), fmu[inst], var)
        else:
            node.add_start_value(fmu[inst], var, value if isinstance(value, (bool, str))
                                 else repr(value))
    for inst, var in hc.recorded(sc):
        if inst == "plant" and var in hc.POSITION:
            node.add_output(fmu[inst], var, _port(inst, var))
    out_dir.mkdir(parents=True, exist_ok=True)
    node.make_fmu(out_dir, fmi_version=fmi_version)
    return out_dir / f"{name}.fmu"


def _input_signals(sc) -> np.ndarray | None:
    """The time tables as fmpy input. fmpy interpolates a Real input linearly and sets it at
    each communication point; a jump (two samples at one time) is an input event, at which fmpy
    shortens the step. So every jump becomes a ramp between two and one quarter of a recording
    interval before it: each communication point at or after the jump gets the new value, each
    one before it the old value, as our master's hold."""
    if not sc.timetables:
        return None
    sim, oi = sc.simulation, sc.recording.interval
    changes = hc.table_changes(sc)
    times = [sim.start]
    for n in sorted(changes):
        t = sim.start + n * sim.base_step
        times += [t - oi / 2, t - oi / 4]
    times.append(sim.stop)
    cols = {}
    for tt in sc.timetables:
        values, v = [tt.value(sim.start)], tt.value(sim.start)
        for n in sorted(changes):
            new = next((x for i, var, x in changes[n] if (i, var) == (tt.target, tt.variable)), v)
            values += [v, new]
            v = new
        values.append(v)
        cols[_port(tt.target, tt.variable)] = values
    dtype = [("time", np.float64)] + [(c, np.float64) for c in cols]
    return np.array(list(zip(times, *cols.values())), dtype=dtype)


def _fly(container: Path, sc) -> np.ndarray:
    r = simulate_fmu(str(container), start_time=sc.simulation.start, stop_time=sc.simulation.stop,
                     output_interval=sc.recording.interval, input=_input_signals(sc))
    n = round((sc.simulation.stop - sc.simulation.start) / sc.recording.interval)
    assert len(r) == n + 1, "fmpy stepped at other times than the recording grid"
    return np.column_stack([r[_port("plant", v)] for v in hc.POSITION])[1:]


@pytest.mark.slow
@pytest.mark.parametrize("name", ["default", "variant"])
def test_jacobi_container_matches_our_jacobi_run(name, loop_scenarios, jacobi_reference,
                                                 tmp_path):
    """The container's default (Jacobi) master on the default loop and its variant, 20 s."""
    sc = loop_scenarios[name]
    container = build_container(sc, CONTAINER_ORDER, tmp_path, sequential=False,
                                name=f"jacobi_{name}")
    diff = hc.largest_difference(_fly(container, sc), hc.positions(jacobi_reference(name)))
    hc.report(f"fmu container (Jacobi) {name} loop, 20 s, largest position difference vs our "
              f"Jacobi run", diff)
    assert diff < 1e-9


@pytest.mark.slow
def test_sequential_container_matches_our_gauss_seidel_run_in_its_order(host_fmu_dir, tmp_path):
    """``sequential``: Gauss-Seidel in the configuration order, as our master in that order."""
    sc = hc.load(hc.DEFAULT_SCENARIO, host_fmu_dir, stop=hc.LOOP_STOP,
                 algorithm="gauss-seidel", order=CONTAINER_ORDER)
    ours = hc.positions(hc.our_run(sc, tmp_path / "ours"))
    container = build_container(sc, CONTAINER_ORDER, tmp_path / "c", sequential=True,
                                name="sequential")
    diff = hc.largest_difference(_fly(container, sc), ours)
    hc.report("fmu container (sequential) default loop, 20 s, largest position difference vs "
              "our Gauss-Seidel run in the same order", diff)
    assert diff < 1e-9


def test_container_in_our_order_fails_to_initialise_with_the_reason(loop_scenarios, tmp_path):
    """The trap: the estimator initialised before the controller gets ``inv_mass = 0.0``, out
    of its range; the FMU says so and the container's initialisation returns fmi2Error."""
    sc = loop_scenarios["default"]
    container = build_container(sc, OUR_ORDER, tmp_path, sequential=False, name="our_order")
    messages: list[str] = []

    def logger(component, instance, status, category, message):  # noqa: ANN001 (ctypes)
        messages.append(message.decode(errors="replace"))

    with pytest.raises(FMICallException, match="fmi2ExitInitializationMode"):
        simulate_fmu(str(container), stop_time=0.01, output_interval=0.01, logger=logger,
                     debug_logging=True)
    assert any("inv_mass" in m and "out of range" in m for m in messages), messages
