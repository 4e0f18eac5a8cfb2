"""THE FMUs IN ANOTHER MASTER: libcosim (Open Simulation Platform), through libcosimpy.

libcosim loads the FMUs inside this Python process (libpython is already loaded here, so no
LD_PRELOAD is needed) and steps them from its own worker threads (the pythonfmu library takes
the GIL for each call). Its fixed-step algorithm is a Jacobi master: every simulator steps from
``t_n`` with the inputs transferred after the previous step. Time is integer nanoseconds.

API used (libcosimpy 0.0.6): ``CosimExecution.from_step_size(ns)``, ``CosimLocalSlave(fmu_path,
instance_name)`` + ``add_local_slave``, ``slave_variables`` (names -> value references),
``real_initial_value`` (parameter bindings, set before initialisation),
``connect_real_variables``, ``CosimManipulator.create_override().slave_real_values`` (time
tables: held from the next step on), ``CosimObserver.create_last_value().last_real_values``,
``step(n)``.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

libcosimpy = pytest.importorskip(
    "libcosimpy", reason="libcosimpy is not installed (pip install libcosimpy==0.0.6)")

from libcosimpy._internal import get_last_error_message  # noqa: E402
from libcosimpy.CosimEnums import CosimVariableCausality, CosimVariableType  # noqa: E402
from libcosimpy.CosimExecution import CosimExecution  # noqa: E402
from libcosimpy.CosimLogging import CosimLogLevel, log_output_level  # noqa: E402
from libcosimpy.CosimManipulator import CosimManipulator  # noqa: E402
from libcosimpy.CosimObserver import CosimObserver  # noqa: E402
from libcosimpy.CosimSlave import CosimLocalSlave  # noqa: E402

import host_common as hc  # noqa: E402
from components.catalog import MODELS  # noqa: E402

STEP = 1e-3            # s, the base step of the single-FMU runs
STEPS = 1000           # 1 s


def _ns(seconds: float) -> int:
    return int(round(seconds * 1e9))


class Libcosim:
    """An execution with one local slave per instance; the :class:`host_common.Host` calls."""

    def __init__(self, base_step: float, instances: dict[str, Path]):
        log_output_level(CosimLogLevel.WARNING)
        self.ex = CosimExecution.from_step_size(_ns(base_step))
        self.slaves: list[Any] = []          # keep the slave objects alive with the execution
        self.index: dict[str, int] = {}
        self.vars: dict[str, dict[str, Any]] = {}
        for name, path in instances.items():
            slave = CosimLocalSlave(fmu_path=str(path), instance_name=name)
            idx = self.ex.add_local_slave(slave)
            assert idx >= 0, f"libcosim did not load {path}: {get_last_error_message()}"
            self.slaves.append(slave)
            self.index[name] = idx
            self.vars[name] = {v.name.decode(): v for v in self.ex.slave_variables(idx)}
        self.observer = CosimObserver.create_last_value()
        assert self.ex.add_observer(self.observer)
        self.override = CosimManipulator.create_override()
        assert self.ex.add_manipulator(self.override)

    def vr(self, instance: str, variable: str) -> int:
        return self.vars[instance][variable].reference

    def connect(self, links: list[tuple[str, str, str, str]]) -> None:
        for src, s, dst, d in links:
            rc = self.ex.connect_real_variables(self.index[src], self.vr(src, s),
                                                self.index[dst], self.vr(dst, d))
            assert rc == 0, f"{src}.{s} -> {dst}.{d}: {get_last_error_message()}"

    def set_initial(self, instance: str, variable: str, value: Any) -> None:
        v = self.vars[instance][variable]
        setter = {CosimVariableType.REAL.value: self.ex.real_initial_value,
                  CosimVariableType.INTEGER.value: self.ex.integer_initial_value,
                  CosimVariableType.BOOLEAN.value: self.ex.boolean_initial_value,
                  CosimVariableType.STRING.value: self.ex.string_initial_value}[v.type]
        assert setter(self.index[instance], v.reference, value), get_last_error_message()

    def set_input(self, instance: str, variable: str, value: float) -> None:
        assert self.override.slave_real_values(self.index[instance], [self.vr(instance, variable)],
                                               [float(value)])

    def step(self, n: int) -> None:
        assert self.ex.step(n), f"libcosim step failed: {get_last_error_message()}"

    def read(self, instance: str, variables: list[str]) -> list[float]:
        return list(self.observer.last_real_values(self.index[instance],
                                                   [self.vr(instance, v) for v in variables]))

    def time(self) -> float:
        return self.ex.status().current_time * 1e-9


@pytest.mark.parametrize("model", list(MODELS))
def test_each_fmu_alone_matches_our_fmpy_host(model, host_fmu_dir, fmpy_reference):
    """Loads, initialises, steps 1 s with its inputs held; outputs as our host's to 1e-12."""
    inputs, expected = fmpy_reference(model, STEP, STEPS)
    host = Libcosim(STEP, {"m": host_fmu_dir / f"{model}.fmu"})
    outputs = [name for name, v in host.vars["m"].items()
               if v.causality == CosimVariableCausality.OUTPUT.value]
    assert sorted(outputs) == sorted(expected)
    for name, value in inputs.items():
        host.set_initial("m", name, value)
    host.step(STEPS)
    assert host.time() == pytest.approx(1.0, abs=1e-12)
    got = np.array(host.read("m", outputs))
    want = np.array([expected[n] for n in outputs])
    assert np.isfinite(got).all(), dict(zip(outputs, got))
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12, err_msg=model)
    hc.report(f"libcosim {model} alone, largest output difference",
              hc.largest_difference(got, want), "")


def _fly(sc) -> dict[str, np.ndarray]:
    assert all(i.ratio == 1 for i in sc.instances.values()), \
        "libcosimpy cannot give a slave its own step (no step-size hint in its C API)"
    host = Libcosim(sc.simulation.base_step, {n: i.path for n, i in sc.instances.items()})
    host.connect(hc.links(sc))
    return hc.drive(host, sc)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["default", "variant"])
def test_default_loop_matches_our_jacobi_run(name, loop_scenarios, jacobi_reference):
    """The default loop (and its variant with non-default parameters and a mass time table),
    wired from the scenario's own connection list, flown 20 s: positions as ours to 1e-9 m."""
    sc = loop_scenarios[name]
    assert len(hc.links(sc)) > 50
    ours = jacobi_reference(name)
    theirs = _fly(sc)
    np.testing.assert_allclose(theirs["time"], ours["time"], rtol=0, atol=1e-9)
    diff = hc.largest_difference(hc.positions(theirs), hc.positions(ours))
    hc.report(f"libcosim {name} loop, 20 s, largest position difference vs our Jacobi run", diff)
    assert diff < 1e-9
    if name == "variant":   # the bindings and the table matter: ignoring them would show
        assert hc.largest_difference(hc.positions(ours),
                                     hc.positions(jacobi_reference("default"))) > 1e-3
