"""What the other-host tests share: one way to drive a loaded scenario through any master.

A host adapter (see ``test_libcosim.py``, ``test_ecos.py``) wires the instances and connections of
a :class:`orchestration.cosim.scenario.Scenario` through its own API, then :func:`drive` runs it:
the parameter bindings and the time tables' values at the start time are set before initialisation,
the time tables' later values are set from the step at which they change on (the master's own
semantics: the value at ``t_n`` drives the step that starts at ``t_n``), and the recorded outputs
are read every recording interval. Everything is read from the scenario as loaded: no connection
is written by hand.

An adapter provides ``set_initial(instance, variable, value)`` (before initialisation),
``set_input(instance, variable, value)`` (between steps, held from the next step on),
``step(n)`` (``n`` base steps) and ``read(instance, variables) -> list[float]``.
"""
from __future__ import annotations

import math
import os
import stat
import sysconfig
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from orchestration.api import load_scenario
from orchestration.build import FMUS_DIR, fmu_path
from orchestration.cosim.master import Master
from orchestration.cosim.observers import CsvRecorder
from orchestration.cosim.results import read_results
from orchestration.cosim.scenario import Overrides, Scenario
from orchestration.project import SCENARIO_DIR

#: The tree whose code runs (the FMUs are built from it).
REPO = FMUS_DIR.parent
DEFAULT_SCENARIO = SCENARIO_DIR / "default.toml"
#: How long the default loop is flown by every host, s.
LOOP_STOP = 20.0
#: Elements of ``plant.state`` that are the position x, y, z (NED): components/plant.py.
POSITION = ("state[9]", "state[11]", "state[7]")

#: The instances of ``default.toml`` and their models (``use`` swaps in the FMI 3.0 FMUs).
DEFAULT_MODELS = {"trajectory": "BiplaneTrajectory", "plant": "BiplanePlant",
                  "wind": "BiplaneWind", "estimator": "BiplaneEstimator",
                  "controller": "BiplaneHC"}


def fmi3_use(fmu3_dir: Path) -> dict[str, str]:
    """``use`` for the default loop with every instance's FMI 3.0 FMU from ``fmu3_dir``."""
    return {inst: str(fmu_path(model, fmu3_dir, fmi=3)) for inst, model in DEFAULT_MODELS.items()}


def libpython() -> str:
    """The shared libpython of this interpreter (what a process without libpython must preload
    to load FMUs built without the native loader)."""
    return os.path.join(sysconfig.get_config_var("LIBDIR"), sysconfig.get_config_var("INSTSONAME"))


def executable_copy(src: Path, dest_dir: Path) -> Path:
    """A copy of ``src`` with its execute bits set (ecospy's wheel ships ``ecos`` and
    ``proxyfmu`` without them)."""
    dest = dest_dir / src.name
    dest.write_bytes(src.read_bytes())
    dest.chmod(dest.stat().st_mode | stat.S_IXUSR | stat.S_IXGRP | stat.S_IXOTH)
    return dest


# -- our own run, the reference --------------------------------------------------------------------
def load(path: Path, fmu_dir: Path, **overrides: Any) -> Scenario:
    """A scenario validated against the FMUs in ``fmu_dir`` (nothing is built)."""
    return load_scenario(path, Overrides(**overrides), fmu_dir=fmu_dir, build=False)


def our_run(sc: Scenario, out: Path) -> dict[str, np.ndarray]:
    """``sc`` run by our master: ``time`` and each recorded column (rows after the start)."""
    Master(sc, [CsvRecorder(out)]).run()
    r = read_results(out)
    return {"time": r.time[1:], **{name: r[name][1:] for name in r.signals}}


def positions(rows: dict[str, np.ndarray], instance: str = "plant") -> np.ndarray:
    """``(n, 3)`` positions x, y, z from recorded rows."""
    return np.column_stack([rows[f"{instance}.{v}"] for v in POSITION])


# -- any host --------------------------------------------------------------------------------------
class Host(Protocol):
    def set_initial(self, instance: str, variable: str, value: Any) -> None: ...
    def set_input(self, instance: str, variable: str, value: float) -> None: ...
    def step(self, n: int) -> None: ...
    def read(self, instance: str, variables: list[str]) -> list[float]: ...


def links(sc: Scenario) -> list[tuple[str, str, str, str]]:
    """Every connected element: ``(src instance, output, dst instance, input)``."""
    return [(c.src, s, c.dst, d) for c in sc.connections for s, d in zip(c.src_vars, c.dst_vars)]


def initial_values(sc: Scenario) -> list[tuple[str, str, Any]]:
    """Parameter bindings (bound inputs included) and time-table values at the start time."""
    out = [(name, var, value) for name, inst in sc.instances.items()
           for var, value in inst.parameters.items()]
    out += [(tt.target, tt.variable, tt.value(sc.simulation.start)) for tt in sc.timetables]
    return out


def table_changes(sc: Scenario) -> dict[int, list[tuple[str, str, float]]]:
    """Step index ``n`` -> time-table inputs whose value for the step from ``t_n`` differs from
    the step before (as the master computes them, ``table.value(t0 + n * h)``)."""
    sim = sc.simulation
    out: dict[int, list[tuple[str, str, float]]] = {}
    for tt in sc.timetables:
        last = tt.value(sim.start)
        for n in range(1, sim.n_steps):
            v = tt.value(sim.start + n * sim.base_step)
            if v != last:
                out.setdefault(n, []).append((tt.target, tt.variable, v))
                last = v
    return out


def recorded(sc: Scenario) -> list[tuple[str, str]]:
    """The recorded outputs as ``(instance, variable)``."""
    return [(i, v) for i, v in sc.recording.signals
            if sc.instances[i].interface.variables[v].causality == "output"]


def drive(host: Host, sc: Scenario) -> dict[str, np.ndarray]:
    """Run ``sc`` on ``host`` (already wired): rows like :func:`our_run`'s, outputs only."""
    for inst, var, value in initial_values(sc):
        host.set_initial(inst, var, value)
    sim, rec = sc.simulation, sc.recording.ratio
    changes = table_changes(sc)
    signals = recorded(sc)
    by_instance: dict[str, list[str]] = {}
    for inst, var in signals:
        by_instance.setdefault(inst, []).append(var)
    times, rows = [], []
    events = sorted(set(range(rec, sim.n_steps + 1, rec)) | set(changes) | {sim.n_steps})
    n = 0
    for nxt in events:
        host.step(nxt - n)
        n = nxt
        for inst, var, value in changes.get(n, []):
            host.set_input(inst, var, value)
        if n % rec == 0:
            values = {inst: dict(zip(vs, host.read(inst, vs))) for inst, vs in by_instance.items()}
            times.append(sim.start + n * sim.base_step)
            rows.append([values[i][v] for i, v in signals])
    data = np.array(rows)
    return {"time": np.array(times),
            **{f"{i}.{v}": data[:, k] for k, (i, v) in enumerate(signals)}}


def largest_difference(a: np.ndarray, b: np.ndarray) -> float:
    """Largest absolute element-wise difference (inf when either is not finite)."""
    if not (np.isfinite(a).all() and np.isfinite(b).all()):
        return math.inf
    return float(np.max(np.abs(a - b)))


def report(label: str, value: float, unit: str = "m") -> None:
    """One measured number, printed (``pytest -s`` or ``-rA`` shows it)."""
    print(f"\n[hosts] {label}: {value:.3e} {unit}")

