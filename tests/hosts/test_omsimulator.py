"""THE FMUs IN ANOTHER MASTER: OMSimulator (OpenModelica), opening our exported SSP.

OMSimulator 3.0 (commit 2940ef11c2, the prebuilt copy in ``../shared/tools/omsimulator``) reads
the SSP in two ways: its command line (``OMSimulator default.ssp``, the C++ importer of
``libOMSimulator.so``) and its Python package (``OMSimulator.SSP``: the SSD parsed in Python,
the system then built through the C API). Both run in processes of their own here.

- ``OMSimulator default.ssp --stopTime=... --resultFile=out.csv`` exits 0, ten runs in a row:
  one of the full 20 s and nine of 2 s (20 s take about 6 s each);
- its Python API (load, instantiate, initialise, simulate, terminate, delete) exits 0, ten runs
  in a row (the same split), and its 20 s run writes the command line's positions exactly;
- its positions equal a reproduction of its master scheme with plain fmpy calls
  (``oms_master.py``) to the resolution of its CSV (12 significant digits), and their distance
  from our own Jacobi and Gauss-Seidel runs is printed;
- it applies Real, Integer and Boolean parameter bindings, and drops String ones (its command
  line with an error in the log, running on with the default; its Python API with a TypeError).

What the SSD must hold for it (``orchestration/ssp_export.py``): an identifier as the SSD's and
the system's ``name``, its ``oms:FixedStepMaster`` in the first annotation of the system (the
command line takes the step from there and ignores ``--stepSize`` for an SSP), and no child of
the SSD but System, Units, Enumerations and DefaultExperiment. The scripts that end without
``terminate``/``delete`` are in ``test_omsimulator_teardown.py``.
"""
from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest

import host_common as hc
import oms_master
import omsimulator_tool as oms
from orchestration.cosim.scenario import Scenario
from orchestration.ssp_export import write_ssp

_reason = oms.missing()
if _reason is not None:
    pytest.skip(_reason, allow_module_level=True)

#: The runs of each loop: the first flies the full 20 s, the others this long (s).
RUNS = 10
SHORT = 2.0
#: Result columns of the plant's position: ``model.system.instance.variable``. The command line
#: names the model after the SSD's name; the Python API names the signals after the system.
CLI_POSITION = [f"default.default.plant.{v}" for v in hc.POSITION]
API_POSITION = [f"default.plant.{v}" for v in hc.POSITION]

API_SCRIPT = """\
import sys
from OMSimulator import SSP

ssp, result, step, stop = sys.argv[1], sys.argv[2], float(sys.argv[3]), float(sys.argv[4])
model = SSP(ssp)                    # load: the SSD parsed, start values and connections read
inst = model.instantiate()          # fmi2Instantiate, start values, fmi2EnterInitializationMode
inst.setResultFile(result)
inst.setFixedStepSize(step)         # the Python API does not read oms:FixedStepMaster (1 ms else)
inst.setStopTime(stop)              # it reads DefaultExperiment stopTime (20 s here)
inst.initialize()
inst.simulate()
inst.terminate()
inst.delete()
print("simulated to", stop, "s")
"""


@pytest.fixture(scope="module")
def default_ssp(host_fmu_dir, tmp_path_factory) -> tuple[Scenario, Path]:
    """The default loop, 20 s, exported as ``default.ssp`` (its FMUs: this tree's build)."""
    sc = hc.load(hc.DEFAULT_SCENARIO, host_fmu_dir, stop=hc.LOOP_STOP)
    return sc, write_ssp(sc, tmp_path_factory.mktemp("oms_ssp") / "default.ssp")


def _loop(run_one, tmp: Path) -> list[tuple[float, object, Path, float]]:
    """``RUNS`` runs of ``run_one(stop, folder, result_csv)``: ``(stop, process, csv, seconds)``."""
    out = []
    for k in range(RUNS):
        stop = hc.LOOP_STOP if k == 0 else SHORT
        folder = tmp / f"run{k}"
        folder.mkdir()
        t0 = time.perf_counter()
        proc = run_one(stop, folder, folder / "out.csv")
        out.append((stop, proc, folder / "out.csv", time.perf_counter() - t0))
    return out


def _check_loop(runs, what: str, columns: list[str]) -> None:
    """Every run exited 0 and its CSV ends at its stop time after steps of 1 ms."""
    bad = [f"run {k} ({stop} s): {oms.outcome(p)}\n{oms.tail(p)}"
           for k, (stop, p, _, _) in enumerate(runs) if p.returncode != 0]
    assert not bad, f"{what}: {len(bad)} of {len(runs)} runs did not exit 0:\n" + "\n".join(bad)
    for stop, _, out, _ in runs:
        times, _ = oms.read_csv(out, columns)
        assert times[-1] == pytest.approx(stop, abs=1e-9), out
        assert len(times) == round(stop / 0.001) + 1, out
    seconds = [s for *_, s in runs]
    print(f"\n[omsimulator] {what}: {len(runs)} of {len(runs)} exit 0; {runs[0][0]} s run "
          f"{seconds[0]:.1f} s, {SHORT} s runs {min(seconds[1:]):.1f}-{max(seconds[1:]):.1f} s")


@pytest.fixture(scope="module")
def cli_runs(default_ssp, tmp_path_factory):
    _, ssp = default_ssp
    return _loop(lambda stop, folder, out: oms.run_cli(ssp, folder, f"--stopTime={stop}",
                                                       "--stepSize=0.001",
                                                       f"--resultFile={out}"),
                 tmp_path_factory.mktemp("oms_cli"))


@pytest.fixture(scope="module")
def api_runs(default_ssp, tmp_path_factory):
    sc, ssp = default_ssp
    step = str(sc.simulation.base_step)
    return _loop(lambda stop, folder, out: oms.run_script(API_SCRIPT, folder, str(ssp), str(out),
                                                          step, str(stop)),
                 tmp_path_factory.mktemp("oms_api"))


def test_the_command_line_takes_the_step_from_our_annotation(default_ssp, tmp_path):
    """One short run: exit 0, steps of 1 ms (the base step in our oms:FixedStepMaster) although
    ``--stepSize`` asks for 2 ms (the command line applies it to single FMUs only)."""
    _, ssp = default_ssp
    proc = oms.run_cli(ssp, tmp_path, "--stopTime=0.5", "--stepSize=0.002",
                       f"--resultFile={tmp_path / 'out.csv'}")
    assert proc.returncode == 0, f"{oms.outcome(proc)}\n{oms.tail(proc)}"
    times, z = oms.read_csv(tmp_path / "out.csv", CLI_POSITION)
    np.testing.assert_allclose(np.diff(times), 0.001, rtol=0, atol=1e-12)
    assert times[-1] == pytest.approx(0.5, abs=1e-12)
    assert np.isfinite(z).all() and np.ptp(z[:, 2]) > 0.0     # it flew


@pytest.mark.slow
def test_the_command_line_runs_our_ssp_ten_times_in_a_row(cli_runs):
    _check_loop(cli_runs, "command line", CLI_POSITION)


@pytest.mark.slow
def test_the_python_api_runs_our_ssp_ten_times_in_a_row(api_runs, cli_runs):
    """Load, instantiate, initialise, simulate, terminate, delete, each run in a process of its
    own; the 20 s run's positions are the command line's, digit for digit (one master)."""
    _check_loop(api_runs, "Python API", API_POSITION)
    t_api, p_api = oms.read_csv(api_runs[0][2], API_POSITION)
    t_cli, p_cli = oms.read_csv(cli_runs[0][2], CLI_POSITION)
    np.testing.assert_array_equal(t_api, t_cli)
    np.testing.assert_array_equal(p_api, p_cli)


@pytest.mark.slow
def test_its_positions_equal_a_reproduction_of_its_master(default_ssp, cli_runs, tmp_path,
                                                          jacobi_reference):
    """OMSimulator's 20 s positions against :func:`oms_master.run` (its scheme, plain fmpy
    calls, the FMUs and start values of the SSP): equal to what its CSV can say, half a unit in
    the 12th significant digit (5e-11 m for the altitude of 10 m). Its distance from our own
    Jacobi and Gauss-Seidel runs is printed (a different master scheme, not asserted)."""
    sc, _ = default_ssp
    stop, proc, out, _ = cli_runs[0]
    assert stop == hc.LOOP_STOP and proc.returncode == 0, oms.tail(proc)
    t_oms, p_oms = oms.read_csv(out, CLI_POSITION)
    t_rep, p_rep = oms_master.run({n: i.path for n, i in sc.instances.items()},
                                  {n: dict(i.parameters) for n, i in sc.instances.items()},
                                  hc.links(sc), sc.simulation.start, sc.simulation.stop,
                                  sc.simulation.base_step, [("plant", v) for v in hc.POSITION],
                                  tmp_path)
    t_rep, p_rep = oms.as_printed(t_rep, p_rep)
    assert t_rep.shape == t_oms.shape, (t_rep.shape, t_oms.shape)
    np.testing.assert_allclose(t_oms, t_rep, rtol=0, atol=1e-11)
    diff = np.abs(p_oms - p_rep)
    limit = oms.csv_tolerance(p_oms)
    worst = np.unravel_index(np.argmax(diff / limit), diff.shape)
    hc.report("OMSimulator vs the reproduction of its master, 20 s, largest position difference",
              float(diff.max()))
    assert (diff <= limit).all(), \
        (f"{int((diff > limit).sum())} positions differ by more than the CSV's resolution; the "
         f"worst at t = {t_oms[worst[0]]} s, {hc.POSITION[worst[1]]}: OMSimulator "
         f"{p_oms[worst]!r}, reproduction {p_rep[worst]!r} (allowed {limit[worst]:.1e} m)")
    # our own masters, compared every recording interval (10 ms)
    gs = hc.our_run(hc.load(hc.DEFAULT_SCENARIO, sc.instances["plant"].path.parent,
                            stop=hc.LOOP_STOP, algorithm="gauss-seidel"), tmp_path / "gs")
    for name, rows in (("Jacobi", jacobi_reference("default")), ("Gauss-Seidel", gs)):
        n = np.round((rows["time"] - sc.simulation.start) / sc.simulation.base_step).astype(int)
        d = np.abs(p_oms[n] - hc.positions(rows))
        k = int(d.max(axis=1).argmax())
        hc.report(f"OMSimulator vs our {name} run, 20 s, largest position difference (at t = "
                  f"{rows['time'][k]:.2f} s)", float(d.max()))


#: Bindings of the default loop that differ from the FMUs' defaults: Real, Integer, Boolean.
BINDINGS = ["plant.Ixz=0.2", "plant.mass=13.0", "plant.torque_max[3]=6.0", "wind.mean_speed=5.0",
            "wind.seed=7", "wind.start_stationary=false"]
#: A String binding (the wind's turbulence intensity).
STRING_BINDING = "wind.intensity=moderate"
#: How long the bound loop is flown, s.
BOUND_STOP = 3.0


def _reproduce(sc: Scenario, parameters: dict, workdir: Path) -> tuple[np.ndarray, np.ndarray]:
    sim = sc.simulation
    return oms.as_printed(*oms_master.run(
        {n: i.path for n, i in sc.instances.items()}, parameters, hc.links(sc), sim.start,
        sim.stop, sim.base_step, [("plant", v) for v in hc.POSITION], workdir))


@pytest.mark.slow
def test_it_applies_real_integer_boolean_bindings_and_drops_string_ones(host_fmu_dir, tmp_path):
    """The loop with non-default bindings of all four types, 3 s. Its command line applies the
    Real, Integer and Boolean ones (positions equal the reproduction with them, to the CSV's
    resolution) and drops the String one with an error in its log, the run going on with the
    FMU's default (OMSimulator 2940ef11c2: ``Values::importStartValuesHelper`` reads ssv:Real,
    Integer, Boolean only). Its Python API applies the first three too, and stops at a String
    one (``capi.setString`` hands ctypes a str where bytes are needed)."""
    sc = hc.load(hc.DEFAULT_SCENARIO, host_fmu_dir, stop=BOUND_STOP,
                 set=BINDINGS + [STRING_BINDING])
    plain = {n: {k: v for k, v in i.parameters.items() if not isinstance(v, str)}
             for n, i in sc.instances.items()}
    with_string = write_ssp(sc, tmp_path / "with_string" / "default.ssp")
    without = write_ssp(hc.load(hc.DEFAULT_SCENARIO, host_fmu_dir, stop=BOUND_STOP, set=BINDINGS),
                        tmp_path / "without" / "default.ssp")
    proc = oms.run_cli(with_string, tmp_path, f"--stopTime={BOUND_STOP}",
                       f"--resultFile={tmp_path / 'cli.csv'}")
    assert proc.returncode == 0, f"{oms.outcome(proc)}\n{oms.tail(proc)}"
    assert ("[importStartValuesHelper] Failed to import ssv:Parameter:Unknown "
            "ParameterBinding-type") in proc.stderr, oms.tail(proc)
    t_cli, p_cli = oms.read_csv(tmp_path / "cli.csv", CLI_POSITION)
    t_rep, p_rep = _reproduce(sc, plain, tmp_path / "plain")
    np.testing.assert_allclose(t_cli, t_rep, rtol=0, atol=1e-11)
    assert (np.abs(p_cli - p_rep) <= oms.csv_tolerance(p_cli)).all(), \
        f"{np.abs(p_cli - p_rep).max():.3e} m from the reproduction with its non-String bindings"
    hc.report("OMSimulator, bound loop 3 s, vs the reproduction with its non-String bindings",
              float(np.abs(p_cli - p_rep).max()))
    # the bindings matter: with the String one too, or with none, the flight is another
    for label, parameters in (("every binding", {n: dict(i.parameters)
                                                 for n, i in sc.instances.items()}),
                              ("no binding", {"plant": {"mass": 12.0}})):
        _, other = _reproduce(sc, parameters, tmp_path / label.replace(" ", "_"))
        far = float(np.abs(p_cli - other).max())
        hc.report(f"OMSimulator, bound loop 3 s, vs the reproduction with {label}", far)
        assert far > 1e-3, label
    # the Python API: the same positions without the String binding, a TypeError with it
    out = tmp_path / "api.csv"
    proc = oms.run_script(API_SCRIPT, tmp_path, str(without), str(out),
                          str(sc.simulation.base_step), str(BOUND_STOP))
    assert proc.returncode == 0, f"{oms.outcome(proc)}\n{oms.tail(proc)}"
    t_api, p_api = oms.read_csv(out, API_POSITION)
    np.testing.assert_array_equal(t_api, t_cli)
    np.testing.assert_array_equal(p_api, p_cli)
    proc = oms.run_script(API_SCRIPT, tmp_path, str(with_string), str(out),
                          str(sc.simulation.base_step), str(BOUND_STOP))
    assert proc.returncode == 1 and "ctypes.ArgumentError" in proc.stderr \
        and "in setString" in proc.stderr, f"{oms.outcome(proc)}\n{oms.tail(proc)}"
