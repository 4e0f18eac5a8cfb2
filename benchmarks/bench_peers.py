"""Peer benchmark: the default loop through our master and through other FMI masters.

The same five FMUs of ``orchestration/scenarios/default.toml`` (plant, wind, trajectory,
estimator, HC controller), wired from the scenario's own connection list, with its parameter
bindings, its base step (1 ms) and its recording interval (10 ms), recording the same three
signals everywhere: the plant's position x, y, z (``plant.state[9]``, ``[11]``, ``[7]``; the
names come from ``components.plant.STATE_NAMES``). Flown ``--stop`` s (20 by default) by:

==================  ==========================================================================
``jacobi``          our master (``orchestration.api.simulate``), the FMUs, Jacobi
``gauss-seidel``    our master, the FMUs, Gauss-Seidel in the connection graph's order (our
                    default, and the reference of the ratio column)
``inprocess``       our master, the same blocks in-process (no FMI), Gauss-Seidel
``libcosim``        libcosim through libcosimpy (a Jacobi master)
``ecos``            ecos through ecospy, in its process (a Jacobi master)
``fmpy-container``  fmpy's container FMU (``fmpy.container_fmu``, fmpy 0.3.32+; Jacobi in its
                    native code), an FMI 3.0 container of the five FMI 2.0 FMUs, driven
                    through ``fmpy.fmi3.FMU3Slave``
==================  ==========================================================================

Each run is a subprocess of its own (libcosimpy aborts its process on a failing slave, and all
pythonfmu FMUs of a process share one interpreter): ours as much as the others. The benchmark
first copies ``components/``, ``fmus/``, ``orchestration/`` and itself into a temporary folder
and runs from there (``--no-snapshot``: from the tree as it is); the FMUs are built from that
copy once, into a temporary folder (or ``--fmu-dir``), before any run. So every peer loads the
same files and imports the same code, and neither an edit of the tree nor a rebuild of
``fmus/build/`` while the benchmark runs can interfere. A peer whose package is not installed
(or whose native library does not load) is skipped with the reason; a peer whose process fails
is reported with its exit status and last lines (exit status 1).

fmpy's container transfers its connections one by one (get, then set at once) after all
components stepped, so the order of its connection list matters where an output depends
directly on its FMU's inputs (``controller.cmd``, ``plant.applied``, ``wind.force``): the
container is given the connections in an order that reads each such output before its inputs
are written (:func:`transfer_order`), which makes it a plain Jacobi master.

Printed: a table of the loop time (what it includes is listed under the table: our master's
``loop_time``, the other peers timed from after loading, instantiation and, where the API
separates it, initialisation), base steps per second, the loop time as a multiple of our
Gauss-Seidel run's in the same invocation, the whole run (load to free), and the largest
position difference to our Jacobi run (m) and to our run of the same algorithm. Jacobi masters
match our Jacobi run to round-off; a Gauss-Seidel run differs from it by the one-step delay
(tenths of a millimetre over 20 s).

Usage::

    python benchmarks/bench_peers.py [--stop 20] [--peers jacobi libcosim ...] [--repeat 1]
        [--fmu-dir DIR] [--json FILE] [--no-snapshot]

``--repeat N`` runs all peers N times, alternating, and keeps each one's fastest loop.
"""
from __future__ import annotations

import argparse
import importlib.metadata
import json
import math
import os
import shutil
import subprocess
import sys
import tempfile
import time
import uuid
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

if sys.version_info >= (3, 11):
    import tomllib
else:                                   # Python 3.10 (pyproject installs tomli there)
    import tomli as tomllib

from orchestration.cosim.scenario import Scenario  # noqa: E402

DEFAULT_SCENARIO = ROOT / "orchestration" / "scenarios" / "default.toml"
DEFAULT_STOP = 20.0
#: Every peer, in the order they run.
PEERS = ("jacobi", "gauss-seidel", "inprocess", "libcosim", "ecos", "fmpy-container")
#: Always run: the reference of the differences and the reference of the ratio.
REFERENCE = "jacobi"
RATIO_REFERENCE = "gauss-seidel"
#: Seconds a worker may take beyond 20 times the simulated time.
TIMEOUT_MARGIN = 300.0

#: Each peer's name in the table.
LABEL = {"jacobi": "our master, FMUs", "gauss-seidel": "our master, FMUs",
         "inprocess": "our master, in-process blocks (no FMI)", "libcosim": "libcosim",
         "ecos": "ecos (in process)", "fmpy-container": "fmpy container FMU (FMI 3.0)"}
#: What each peer's "loop" time covers.
TIMING = {
    "jacobi": "Master.loop_time: stepping and recording, after extraction, instantiation and "
              "initialisation",
    "gauss-seidel": "as jacobi",
    "inprocess": "as jacobi (the blocks stepped in-process)",
    "libcosim": "execution.step() per recording interval + last-value observer reads; includes "
                "libcosim's initialisation, which it does in the first step (libcosimpy has "
                "no separate call)",
    "ecos": "sim.step() per recording interval + get_real() x 3, after init()",
    "fmpy-container": "fmi3DoStep of 10 ms (10 native steps of 1 ms) + fmi3GetFloat64 x 3 per "
                      "recording interval, after instantiate and initialisation (the container "
                      "FMU is built before, untimed)",
}


# -- the system every peer runs --------------------------------------------------------------------
def position_variables() -> tuple[str, str, str]:
    """The plant's x, y, z as FMI variable names (``state[9]``, ``state[11]``, ``state[7]``)."""
    from components.plant import STATE_NAMES

    x, y, z = (f"state[{STATE_NAMES.index(n) + 1}]" for n in ("x", "y", "z"))
    return x, y, z


def load(stop: float, fmu_dir: Path, algorithm: str = "jacobi", backend: str = "fmu",
         scenario: Path = DEFAULT_SCENARIO) -> Scenario:
    """The default scenario, validated against the FMUs in ``fmu_dir`` (nothing is built), with
    only the three plant positions recorded (at the file's recording interval)."""
    from orchestration.cosim.loader import from_tables
    from orchestration.cosim.scenario import Overrides
    from orchestration.project import ProjectResolver

    text = scenario.read_text(encoding="utf-8")
    raw = tomllib.loads(text)
    interval = raw.get("recording", {}).get("interval")
    raw["recording"] = {"signals": [f"plant.{v}" for v in position_variables()]}
    if interval is not None:
        raw["recording"]["interval"] = interval
    sc = from_tables(raw, scenario, text, Overrides(stop=stop, algorithm=algorithm),
                     resolver=ProjectResolver(fmu_dir), backend=backend, build=False)
    if sc.timetables:
        raise SystemExit(f"{scenario}: time tables are not supported by this benchmark")
    return sc


def links(sc: Scenario) -> list[tuple[str, str, str, str]]:
    """Every connected element: ``(src instance, output, dst instance, input)``."""
    return [(c.src, s, c.dst, d) for c in sc.connections
            for s, d in zip(c.src_vars, c.dst_vars, strict=True)]


def bindings(sc: Scenario) -> list[tuple[str, str, Any]]:
    """The parameter bindings (bound inputs included): ``(instance, variable, value)``."""
    return [(n, v, x) for n, inst in sc.instances.items() for v, x in inst.parameters.items()]


def recording_steps(sc: Scenario) -> list[int]:
    """The base steps between two readings: the recording ratio, and a shorter last one when
    the stop time is not on the recording grid."""
    n, r = sc.simulation.n_steps, sc.recording.ratio
    return [r] * (n // r) + ([n % r] if n % r else [])


@dataclass
class Run:
    """One peer's run: times (s), positions ``[[x, y, z], ...]`` at each reading after the
    start, and what the peer is."""

    peer: str
    algorithm: str
    version: str
    loop: float
    whole: float
    steps: int
    time: list[float]
    positions: list[list[float]]
    notes: list[str] = field(default_factory=list)


def _version(*packages: str) -> str:
    out = []
    for p in packages:
        try:
            out.append(f"{p} {importlib.metadata.version(p)}")
        except importlib.metadata.PackageNotFoundError:
            pass
    return ", ".join(out)


class Skip(Exception):
    """The peer cannot run here (not installed, no native library): the reason."""


# -- our master ------------------------------------------------------------------------------------
def run_ours(peer: str, stop: float, fmu_dir: Path) -> Run:
    from orchestration.api import simulate

    algorithm = "jacobi" if peer == "jacobi" else "gauss-seidel"
    backend = "inprocess" if peer == "inprocess" else "fmu"
    sc = load(stop, fmu_dir, algorithm, backend)
    w0 = time.perf_counter()
    r = simulate(sc, handle_signals=False)
    whole = time.perf_counter() - w0
    if r.summary.status != "ok":
        raise RuntimeError(f"our master: {r.summary.status}: {r.summary.error}")
    cols = [r[f"plant.{v}"][1:] for v in position_variables()]
    return Run(peer, "Jacobi" if algorithm == "jacobi" else "Gauss-Seidel",
               _version("biplane-cosim", "FMPy") if backend == "fmu" else _version("biplane-cosim"),
               r.summary.loop_time, whole, r.summary.steps, r.time[1:].tolist(),
               [list(row) for row in zip(*(c.tolist() for c in cols), strict=True)],
               [f"order {' -> '.join(r.summary.order)}"] if algorithm != "jacobi" else [])


# -- libcosim --------------------------------------------------------------------------------------
def run_libcosim(stop: float, fmu_dir: Path) -> Run:
    try:
        from libcosimpy._internal import get_last_error_message
        from libcosimpy.CosimEnums import CosimVariableType
        from libcosimpy.CosimExecution import CosimExecution
        from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
        from libcosimpy.CosimObserver import CosimObserver
        from libcosimpy.CosimSlave import CosimLocalSlave
    except (ImportError, OSError) as e:
        raise Skip(f"libcosimpy is not installed or does not load (pip install "
                   f"libcosimpy==0.0.6): {e}") from None
    sc = load(stop, fmu_dir)
    if any(i.ratio != 1 for i in sc.instances.values()):
        raise Skip("libcosimpy cannot give a slave its own step")
    sim = sc.simulation
    w0 = time.perf_counter()
    log_output_level(CosimLogLevel.WARNING)
    ex = CosimExecution.from_step_size(int(round(sim.base_step * 1e9)))
    slaves, index, refs, types = [], {}, {}, {}
    for name, inst in sc.instances.items():
        slave = CosimLocalSlave(fmu_path=str(inst.path), instance_name=name)
        idx = ex.add_local_slave(slave)
        if idx < 0:
            raise RuntimeError(f"libcosim did not load {inst.path}: {get_last_error_message()}")
        slaves.append(slave)             # keep the slave objects alive with the execution
        index[name] = idx
        variables = ex.slave_variables(idx)
        refs[name] = {v.name.decode(): v.reference for v in variables}
        types[name] = {v.name.decode(): v.type for v in variables}
    for src, s, dst, d in links(sc):
        if ex.connect_real_variables(index[src], refs[src][s], index[dst], refs[dst][d]) != 0:
            raise RuntimeError(f"{src}.{s} -> {dst}.{d}: {get_last_error_message()}")
    setters = {CosimVariableType.REAL.value: ex.real_initial_value,
               CosimVariableType.INTEGER.value: ex.integer_initial_value,
               CosimVariableType.BOOLEAN.value: ex.boolean_initial_value,
               CosimVariableType.STRING.value: ex.string_initial_value}
    for inst_name, var, value in bindings(sc):
        if not setters[types[inst_name][var]](index[inst_name], refs[inst_name][var], value):
            raise RuntimeError(f"{inst_name}.{var} = {value!r}: {get_last_error_message()}")
    observer = CosimObserver.create_last_value()
    ex.add_observer(observer)
    plant, pos_refs = index["plant"], [refs["plant"][v] for v in position_variables()]
    times, rows, n = [], [], 0
    read = observer.last_real_values
    loop0 = time.perf_counter()
    for k in recording_steps(sc):
        if not ex.step(k):
            raise RuntimeError(f"libcosim step failed: {get_last_error_message()}")
        rows.append(read(plant, pos_refs))
        n += k
        times.append(sim.start + n * sim.base_step)
    loop = time.perf_counter() - loop0
    del ex, slaves, observer
    whole = time.perf_counter() - w0
    return Run("libcosim", "Jacobi", _version("libcosimpy"), loop, whole, n, times,
               [list(map(float, r)) for r in rows])


# -- ecos ------------------------------------------------------------------------------------------
def run_ecos(stop: float, fmu_dir: Path) -> Run:
    try:
        from ecospy import EcosLib, EcosSimulation, EcosSimulationStructure
    except ImportError as e:
        raise Skip(f"ecospy is not installed (pip install ecospy==0.7.2): {e}") from None
    except OSError as e:               # its native library is loaded at import
        raise Skip(f"ecospy's library does not load (apt-get install libtbb12): {e}") from None
    sc = load(stop, fmu_dir)
    sim = sc.simulation
    w0 = time.perf_counter()
    EcosLib.set_log_level("warn")
    structure = EcosSimulationStructure()
    for name, inst in sc.instances.items():
        structure.add_model(name, str(inst.path),
                            inst.step if inst.ratio != 1 else None)
    for src, s, dst, d in links(sc):
        structure.make_real_connection(f"{src}::{s}", f"{dst}::{d}")
    es = EcosSimulation(structure=structure, step_size=sim.base_step)
    for inst_name, var, value in bindings(sc):
        ident = f"{inst_name}::{var}"
        if isinstance(value, bool):
            es.set_bool(ident, value)
        elif isinstance(value, int):
            es.set_integer(ident, value)
        elif isinstance(value, str):
            es.set_string(ident, value)
        else:
            es.set_real(ident, float(value))
    if not es.init(sim.start):
        raise RuntimeError(f"ecos init failed: {EcosLib.get_last_error()}")
    for src, s, dst, d in links(sc):   # a misspelt endpoint is silently not connected;
        es.get_real(f"{src}::{s}")      # reading it raises
        es.get_real(f"{dst}::{d}")
    idents = [f"plant::{v}" for v in position_variables()]
    get, step = es.get_real, es.step
    times, rows, n = [], [], 0
    loop0 = time.perf_counter()
    for k in recording_steps(sc):
        step(k)
        rows.append([get(i) for i in idents])
        n += k
        times.append(sim.start + n * sim.base_step)
    loop = time.perf_counter() - loop0
    es.terminate()
    es.free()
    structure.free()
    whole = time.perf_counter() - w0
    return Run("ecos", "Jacobi", _version("ecospy"), loop, whole, n, times, rows)


# -- fmpy's container FMU --------------------------------------------------------------------------
#: FMI 2.0 type names -> the FMI 3.0 names the container's configuration must use.
FMI3_TYPE = {"Real": "Float64", "Integer": "Int32", "Enumeration": "Int32",
             "Boolean": "Boolean", "String": "String"}


def transfer_order(sc: Scenario, descriptions: dict[str, Any]) -> tuple[list[Any], list[str]]:
    """``sc``'s connections in an order in which fmpy's container transfers them as a Jacobi
    master does: every output that depends directly on inputs of its FMU (the model
    description's output dependencies; none given means all inputs, as FMI 2.0 says) is read
    before any of those inputs is written.

    The container transfers connection by connection, ``get`` then ``set`` at once, after all
    components have stepped; an output read after its own FMU's inputs were set in the same
    transfer already sees the new inputs. In the scenario's own order that happens to
    ``controller.cmd`` (after the trajectory and estimator values reached the controller) and
    ``wind.force`` / ``moment`` (after the plant's state reached the wind): a mixture of Jacobi
    and Gauss-Seidel (measured over 0.2 s: 2.8e-5 m from our Jacobi run, 5.2e-6 m from our
    Gauss-Seidel run; in this order: 0.0 m from our Jacobi run). With an algebraic loop there
    is no such order: the scenario's order is kept, with a note."""
    feeds: dict[tuple[str, str], set[str] | None] = {}
    for name, md in descriptions.items():
        for u in md.outputs:
            deps = u.dependencies
            feeds[(name, u.variable.name)] = (None if deps is None
                                              else {v.name for v in deps if v.causality == "input"})

    def before(c1: Any, c2: Any) -> bool:       # must c1 be transferred before c2?
        if c1.src != c2.dst or c1 is c2:
            return False
        for v in c1.src_vars:
            deps = feeds.get((c1.src, v), None)
            if deps is None or deps & set(c2.dst_vars):
                return True
        return False

    todo = list(sc.connections)
    ordered: list[Any] = []
    while todo:
        free = [c for c in todo if not any(before(o, c) for o in todo)]
        if not free:
            return list(sc.connections), ["no connection order reads every direct-feedthrough "
                                          "output before its inputs are written (an algebraic "
                                          "loop): the scenario's order is kept"]
        ordered.append(free[0])
        todo.remove(free[0])
    return ordered, []


def build_container(sc: Scenario, out_dir: Path) -> tuple[Path, str, dict[str, int], list[str]]:
    """An FMI 3.0 container FMU of ``sc`` (fmpy's ``container_fmu``): the instances as
    components, one container connection per scenario connection (Float64, all its elements),
    each parameter binding a container parameter with its start value, the positions as
    container outputs, the connections in :func:`transfer_order`. Returns the FMU, its
    instantiation token, the outputs' value references and notes.

    Two traps of fmpy 0.3.32's writer: ``time`` must be value reference 0 (the writer numbers
    the container's variables by their position, and the native code answers value reference
    0 with its time), and connections carry the type of their first connector as it is, while
    the native code only knows FMI 3.0 names (``Float64``, not ``Real``): the connectors are
    given as FMI 3.0-typed copies."""
    try:
        from fmpy import read_model_description
        from fmpy.container_fmu.cli import create_container_fmu
        from fmpy.container_fmu.config import Component, Configuration, Connection
        from fmpy.model_description import CoSimulation, ModelDescription, ModelVariable, Unknown
    except ImportError as e:
        raise Skip(f"fmpy {_version('FMPy') or '(not installed)'} has no fmpy.container_fmu "
                   f"(fmpy 0.3.32 or newer): {e}") from None
    import fmpy.container_fmu as cf
    if not (Path(cf.__file__).parent / "binaries" / "x86_64-linux" / "container_fmu.so").exists():
        raise Skip("fmpy.container_fmu has no native library for this platform")

    components = {}
    for name, inst in sc.instances.items():
        assert inst.path is not None
        components[name] = Component(name=name, filename=Path(inst.path),
                                     modelDescription=read_model_description(str(inst.path)))

    def connector(inst: str, var: str) -> Any:
        v = sc.instances[inst].interface.variables[var]
        if v.type != "Real":
            raise Skip(f"{inst}.{var}: only Real connections are wired into the container")
        return ModelVariable(name=var, valueReference=v.vr, type="Float64")

    ordered, notes = transfer_order(sc, {n: c.modelDescription for n, c in components.items()})
    connections = [Connection(components[c.src], [connector(c.src, s) for s in c.src_vars],
                              components[c.dst], [connector(c.dst, d) for d in c.dst_vars])
                   for c in ordered]
    variables = [ModelVariable(type="Float64", variability="continuous",
                               causality="independent", name="time")]
    mappings: dict[Any, list[tuple[Any, Any]]] = {}
    comp_vars = {n: {v.name: v for v in c.modelDescription.modelVariables}
                 for n, c in components.items()}
    for inst_name, var, value in bindings(sc):
        t = FMI3_TYPE[sc.instances[inst_name].interface.variables[var].type]
        start = ("true" if value else "false") if isinstance(value, bool) else str(value)
        cv = ModelVariable(type=t, variability="tunable", causality="parameter",
                           initial="exact", name=f"{inst_name}.{var}", start=start)
        variables.append(cv)
        mappings[cv] = [(components[inst_name], comp_vars[inst_name][var])]
    outputs = []
    for var in position_variables():
        cv = ModelVariable(type="Float64", variability="continuous", causality="output",
                           initial="calculated", name=f"plant.{var}")
        variables.append(cv)
        outputs.append(cv)
        mappings[cv] = [(components["plant"], comp_vars["plant"][var])]
    token = "{" + str(uuid.uuid4()) + "}"
    md = ModelDescription(fmiVersion="3.0", modelName="BiplaneLoop", instantiationToken=token,
                          coSimulation=CoSimulation(fixedInternalStepSize=sc.simulation.base_step),
                          modelVariables=variables)
    md.outputs = [Unknown(variable=v) for v in outputs]
    config = Configuration(parallelDoStep=False, modelDescription=md,
                           components=list(components.values()), connections=connections,
                           variableMappings=mappings)
    unzipdir = out_dir / "container"
    unzipdir.mkdir(parents=True, exist_ok=True)
    fmu = out_dir / "BiplaneLoop.fmu"
    create_container_fmu(config, unzipdir, fmu)
    # create_container_fmu numbers the variables by position: time first, i.e. 0
    assert variables[0].valueReference == 0
    return fmu, token, {v.name: v.valueReference for v in outputs}, notes


def run_container(stop: float, fmu_dir: Path, work: Path) -> Run:
    sc = load(stop, fmu_dir)
    if any(i.ratio != 1 for i in sc.instances.values()):
        raise Skip("fmpy's container steps every component at its one fixed step")
    fmu, token, out_vrs, notes = build_container(sc, work)
    from fmpy import extract
    from fmpy.fmi3 import FMU3Slave

    sim = sc.simulation
    messages: list[str] = []

    def log(env: Any, status: int, category: bytes, message: bytes) -> None:
        messages.append(message.decode(errors="replace"))

    w0 = time.perf_counter()
    unzipped = extract(str(fmu), unzipdir=str(work / "extracted"))
    slave = FMU3Slave(guid=token, unzipDirectory=unzipped, modelIdentifier="container_fmu",
                      instanceName="loop")
    try:
        slave.instantiate(logMessage=log)
        slave.enterInitializationMode(startTime=sim.start, stopTime=sim.stop)
        slave.exitInitializationMode()
    except Exception as e:
        raise RuntimeError(f"container: {e}; {' | '.join(messages[-5:])}") from None
    vrs = [out_vrs[f"plant.{v}"] for v in position_variables()]
    get, do_step, h = slave.getFloat64, slave.doStep, sim.base_step
    times, rows, n, t = [], [], 0, sim.start
    loop0 = time.perf_counter()
    try:
        for k in recording_steps(sc):
            do_step(t, k * h)
            rows.append(get(vrs))
            n += k
            t = get([0])[0]     # the container's own (accumulated) time: doStep wants it
            times.append(sim.start + n * h)
    except Exception as e:
        raise RuntimeError(f"container at t = {t}: {e}; {' | '.join(messages[-5:])}") from None
    loop = time.perf_counter() - loop0
    if abs(t - (sim.start + n * h)) > 0.5 * h:
        notes.append(f"the container's time is {t!r} s after {n} steps of {h} s")
    slave.terminate()
    slave.freeInstance()
    whole = time.perf_counter() - w0
    return Run("fmpy-container", "Jacobi", _version("FMPy"), loop, whole, n, times, rows, notes)


# -- one peer in this process (the worker) ---------------------------------------------------------
def run_here(peer: str, stop: float, fmu_dir: Path, work: Path) -> Run:
    """Run ``peer`` in this process (raises :class:`Skip` when it cannot run here)."""
    if peer in ("jacobi", "gauss-seidel", "inprocess"):
        return run_ours(peer, stop, fmu_dir)
    if peer == "libcosim":
        return run_libcosim(stop, fmu_dir)
    if peer == "ecos":
        return run_ecos(stop, fmu_dir)
    if peer == "fmpy-container":
        return run_container(stop, fmu_dir, work)
    raise ValueError(f"unknown peer {peer!r}; expected one of {', '.join(PEERS)}")


def _worker(peer: str, stop: float, fmu_dir: Path, out: Path) -> int:
    work = out.parent / f"work_{peer}"
    work.mkdir(parents=True, exist_ok=True)
    try:
        result: dict[str, Any] = {"run": vars(run_here(peer, stop, fmu_dir, work))}
    except Skip as e:
        result = {"skipped": str(e)}
    out.write_text(json.dumps(result), encoding="utf-8")
    return 0


# -- every peer in its own process (the parent) ----------------------------------------------------
@dataclass
class Outcome:
    """What one peer gave: a run, or why there is none."""

    peer: str
    run: Run | None = None
    skipped: str | None = None
    failed: str | None = None


def run_peer(peer: str, stop: float, fmu_dir: Path, work: Path) -> Outcome:
    """``peer`` in a subprocess of this script (its temporary files under ``work``)."""
    work.mkdir(parents=True, exist_ok=True)
    out = work / f"{peer}.json"
    out.unlink(missing_ok=True)
    env = dict(os.environ, TMPDIR=str(work))     # libcosim and ecos unzip the FMUs there
    cmd = [sys.executable, str(Path(__file__).resolve()), "--worker", peer, "--stop", repr(stop),
           "--fmu-dir", str(fmu_dir), "--out", str(out)]
    try:
        p = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True,
                           timeout=TIMEOUT_MARGIN + 20 * stop)
    except subprocess.TimeoutExpired:
        return Outcome(peer, failed=f"no result in {TIMEOUT_MARGIN + 20 * stop:.0f} s")
    if p.returncode != 0 or not out.exists():
        tail = " | ".join((p.stderr or p.stdout).strip().splitlines()[-3:])
        return Outcome(peer, failed=f"exit status {p.returncode}: {tail}")
    data = json.loads(out.read_text(encoding="utf-8"))
    if "skipped" in data:
        return Outcome(peer, skipped=data["skipped"])
    return Outcome(peer, run=Run(**data["run"]))


def largest_difference(a: Run, b: Run) -> float:
    """Largest absolute position difference (m) between two runs at the same readings (inf
    when they read at other times or a value is not finite)."""
    if len(a.time) != len(b.time) or any(abs(x - y) > 1e-9 for x, y in zip(a.time, b.time)):
        return math.inf
    worst = 0.0
    for ra, rb in zip(a.positions, b.positions, strict=True):
        for x, y in zip(ra, rb, strict=True):
            d = abs(x - y)
            if not math.isfinite(d):
                return math.inf
            worst = max(worst, d)
    return worst


def run_all(peers: Sequence[str], stop: float, fmu_dir: Path, work: Path, repeat: int = 1,
            progress: Callable[[str], None] | None = None) -> dict[str, Outcome]:
    """Every peer of ``peers`` (plus the two references) ``repeat`` times, alternating; per
    peer its fastest run (the positions of every run must agree)."""
    wanted = [p for p in PEERS if p in set(peers) | {REFERENCE, RATIO_REFERENCE}]
    best: dict[str, Outcome] = {}
    for i in range(max(1, repeat)):
        for peer in wanted:
            if peer in best and best[peer].run is None:
                continue                 # skipped or failed once: not again
            if progress:
                progress(f"{peer} ({i + 1}/{repeat}) ...")
            o = run_peer(peer, stop, fmu_dir, work / f"{i}")
            prev = best.get(peer)
            if prev is None or prev.run is None or o.run is None:
                best[peer] = o
                continue
            if largest_difference(prev.run, o.run) != 0.0:
                o.run.notes.append("repeated runs gave other positions")
            if o.run.loop < prev.run.loop:
                o.run.notes = sorted(set(o.run.notes) | set(prev.run.notes))
                best[peer] = o
    return best


def _fmt(x: float | None, spec: str) -> str:
    if x is None:
        return "-"
    if math.isinf(x):
        return "inf"
    return format(x, spec)


def table(outcomes: dict[str, Outcome], stop: float) -> str:
    """The results as a Markdown table, then what each loop time includes, then skips."""
    ref = outcomes.get(REFERENCE)
    gs = outcomes.get(RATIO_REFERENCE)
    ref_run = ref.run if ref else None
    gs_run = gs.run if gs else None
    head = ("| peer | version | algorithm | loop (s) | steps/s | loop / ours GS "
            "| whole run (s) | max \\|Δ position\\| vs our Jacobi (m) "
            "| vs ours, same algorithm (m) |")
    lines = [head, "|" + "---|" * 9]
    for peer in PEERS:
        o = outcomes.get(peer)
        if o is None or o.run is None:
            continue
        r = o.run
        ratio = r.loop / gs_run.loop if gs_run and gs_run.loop > 0 else None
        d_ref = largest_difference(r, ref_run) if ref_run else None
        same = ref_run if r.algorithm == "Jacobi" else gs_run
        d_same = largest_difference(r, same) if same is not None else None
        lines.append(f"| {LABEL[peer]} | {r.version} | {r.algorithm} | {r.loop:.2f} "
                     f"| {r.steps / r.loop:,.0f} | {_fmt(ratio, '.2f')} | {r.whole:.2f} "
                     f"| {_fmt(d_ref, '.1e')} | {_fmt(d_same, '.1e')} |")
    n = ref_run.steps if ref_run else round(stop * 1000)
    out = [f"default loop, 5 FMUs, {stop:g} s at 1 ms ({n} base steps), 3 signals read every "
           f"10 ms, each peer in its own process", "", *lines, "", "loop time:"]
    out += [f"  {p}: {TIMING[p]}" for p in PEERS if p in outcomes and outcomes[p].run]
    out.append("  whole run: from before loading the FMUs to after freeing them, in the "
               "peer's process (interpreter start and imports excluded)")
    for p in PEERS:
        o = outcomes.get(p)
        if o is None:
            continue
        if o.skipped:
            out.append(f"skipped {p}: {o.skipped}")
        if o.failed:
            out.append(f"failed {p}: {o.failed}")
        if o.run and o.run.notes:
            out.append(f"notes {p}: {'; '.join(o.run.notes)}")
    return "\n".join(out)


def build(fmu_dir: Path, scenario: Path = DEFAULT_SCENARIO) -> list[str]:
    """Build the scenario's FMUs into ``fmu_dir`` unless they are there and current; returns
    the model names."""
    from orchestration.build import build_fmus, stale_or_missing

    raw = tomllib.loads(scenario.read_text(encoding="utf-8"))
    models = sorted({i["fmu"] for i in raw["instances"].values()})
    if stale_or_missing(fmu_dir, models):
        build_fmus(fmu_dir, models)
    return models


SNAPSHOT = ("components", "fmus", "orchestration")


def _in_snapshot(argv: list[str]) -> int:
    """Run this benchmark from a copy of the code taken now: the FMUs are built from it and
    every process imports it, so edits to the tree while the benchmark runs (a minute or more)
    cannot make the peers run different code, nor make our master refuse FMUs built from
    other sources."""
    with tempfile.TemporaryDirectory(prefix="bench_peers_tree_") as tmp:
        tree = Path(tmp)
        skip = shutil.ignore_patterns("__pycache__", "*.pyc", "build")
        for name in SNAPSHOT:
            shutil.copytree(ROOT / name, tree / name, ignore=skip)
        (tree / "benchmarks").mkdir()
        script = tree / "benchmarks" / Path(__file__).name
        shutil.copy2(Path(__file__).resolve(), script)
        return subprocess.run([sys.executable, str(script), *argv, "--no-snapshot"],
                              cwd=ROOT).returncode


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--stop", type=float, default=DEFAULT_STOP, help="stop time, s (20)")
    ap.add_argument("--peers", nargs="+", default=list(PEERS), metavar="PEER",
                    help=f"any of {', '.join(PEERS)} (comma or space separated); "
                         f"{REFERENCE} and {RATIO_REFERENCE} always run")
    ap.add_argument("--repeat", type=int, default=1,
                    help="runs of every peer, alternated; the fastest loop of each counts")
    ap.add_argument("--fmu-dir", type=Path, default=None,
                    help="use (or build into) this folder (default: a temporary one)")
    ap.add_argument("--json", type=Path, default=None, help="also write the results here")
    ap.add_argument("--no-snapshot", action="store_true",
                    help="run the tree as it is (default: a copy of components/, fmus/, "
                         "orchestration/ and this script, taken at the start)")
    ap.add_argument("--worker", default=None, help=argparse.SUPPRESS)
    ap.add_argument("--out", type=Path, default=None, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.worker:
        return _worker(args.worker, args.stop, args.fmu_dir, args.out)
    peers = [p for item in args.peers for p in item.split(",") if p]
    unknown = sorted(set(peers) - set(PEERS))
    if unknown:
        ap.error(f"unknown peer(s) {', '.join(unknown)}; expected {', '.join(PEERS)}")
    if not args.no_snapshot:
        return _in_snapshot(list(sys.argv[1:] if argv is None else argv))
    with tempfile.TemporaryDirectory(prefix="bench_peers_") as tmp:
        fmu_dir = args.fmu_dir or Path(tmp) / "fmus"
        build(fmu_dir)
        outcomes = run_all(peers, args.stop, fmu_dir.resolve(), Path(tmp) / "runs", args.repeat,
                           progress=lambda s: print(s, file=sys.stderr, flush=True))
    print(table(outcomes, args.stop))
    if args.json:
        args.json.write_text(json.dumps(
            {p: {"run": vars(o.run) if o.run else None, "skipped": o.skipped,
                 "failed": o.failed} for p, o in outcomes.items()}), encoding="utf-8")
    failed = [p for p, o in outcomes.items() if o.failed]
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
