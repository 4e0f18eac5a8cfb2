"""THE FMI 3.0 FMUs IN ANOTHER MASTER: OMSimulator, opening our SSP of the all-FMI-3.0 loop.

The default scenario with every instance's FMI 3.0 FMU (``use``: ``<Model>_fmi3.fmu``),
exported with :func:`write_ssp` as ``test_omsimulator.py`` exports the FMI 2.0 one, run by
OMSimulator 3.0 (commit 2940ef11c2, ``../shared/tools/omsimulator``) through its command line
and its Python API. What it does with it (read in its source, ``Values.cpp``,
``ComponentFMU3CS.cpp``, and measured here):

- both exit 0 and fly the loop; it loads each FMU with ``Loading FMI version 3...``;
- it reads no ``<InitialUnknown>`` of an FMI 3.0 model description (its FMI 3.0 reader looks
  for ``InitialUnknowns``, the FMI 2.0 element's name), so every initial unknown depends on
  every input: it reports ``Alg. loop (size 33/325)`` for the initialisation graph and solves it
  with KINSOL. The FMI 2.0 SSP of the same loop has no loop. The loop's solution is the values
  that one pass in dependency order gives: the 20 s CSV of the FMI 3.0 SSP has every value of
  the FMI 2.0 SSP's CSV, same text in every row (the FMI 3.0 one has the five ``time``
  variables more);
- its positions equal :func:`oms_master.run` with the FMI 3.0 FMUs (its scheme, plain fmpy
  ``FMU3Slave`` calls) to the resolution of its CSV;
- our master's run of the same SSP (loaded from the ``.ssp``, Gauss-Seidel as the file says)
  is another scheme: its positions are 7.6e-4 m from OMSimulator's (6.6e-4 m for our Jacobi
  run), the numbers of the FMI 2.0 loop (our FMI 3.0 loop equals our FMI 2.0 loop to the bit:
  ``tests/orchestration/test_fmi3_loop.py``). The test allows 1e-3 m and requires more than
  1e-4 m (the schemes differ by more than our Jacobi and Gauss-Seidel runs, 1.4e-4 m).
"""
from __future__ import annotations

import csv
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

#: Result columns of the plant's position: the command line's and the Python API's names.
CLI_POSITION = [f"default.default.plant.{v}" for v in hc.POSITION]
API_POSITION = [f"default.plant.{v}" for v in hc.POSITION]
#: What OMSimulator logs on stdout for the initialisation graph of the all-FMI-3.0 loop: every
#: one of its 325 connected elements' initial unknowns depends on every input (none read), 33
#: of the connections form one strongly connected component.
INIT_LOOP = "Alg. loop (size 33/325)"
#: How far our master's Gauss-Seidel and Jacobi runs of the SSP may be from OMSimulator's, m
#: (measured 7.6e-4 and 6.6e-4 m), and how far at least (the schemes differ).
SCHEME_LIMIT = 1e-3
SCHEME_FLOOR = 1e-4

API_SCRIPT = """\
import sys
from OMSimulator import SSP

ssp, result, step, stop = sys.argv[1], sys.argv[2], float(sys.argv[3]), float(sys.argv[4])
model = SSP(ssp)
inst = model.instantiate()
inst.setResultFile(result)
inst.setFixedStepSize(step)
inst.setStopTime(stop)
inst.initialize()
inst.simulate()
inst.terminate()
inst.delete()
print("simulated to", stop, "s")
"""


def _export(fmu_dir: Path, out: Path, use: dict[str, str] | None = None) -> tuple[Scenario, Path]:
    sc = hc.load(hc.DEFAULT_SCENARIO, fmu_dir, stop=hc.LOOP_STOP, use=use or {})
    return sc, write_ssp(sc, out)


@pytest.fixture(scope="module")
def ssp3(host_fmu3_dir, tmp_path_factory) -> tuple[Scenario, Path]:
    """The default loop, 20 s, every instance's FMI 3.0 FMU, exported as ``default.ssp``."""
    sc, path = _export(host_fmu3_dir, tmp_path_factory.mktemp("oms3_ssp") / "default.ssp",
                       hc.fmi3_use(host_fmu3_dir))
    assert {i.interface.fmi_version for i in sc.instances.values()} == {"3.0"}
    return sc, path


@pytest.fixture(scope="module")
def ssp2(host_fmu_dir, tmp_path_factory) -> tuple[Scenario, Path]:
    """The same loop with the FMI 2.0 FMUs (the SSP of ``test_omsimulator.py``)."""
    return _export(host_fmu_dir, tmp_path_factory.mktemp("oms2_ssp") / "default.ssp")


def _cli(ssp: Path, folder: Path, stop: float):
    folder.mkdir(parents=True, exist_ok=True)
    proc = oms.run_cli(ssp, folder, f"--stopTime={stop}", f"--resultFile={folder / 'out.csv'}")
    assert proc.returncode == 0, f"{oms.outcome(proc)}\n{oms.tail(proc)}"
    return proc, folder / "out.csv"


@pytest.fixture(scope="module")
def cli3(ssp3, tmp_path_factory):
    """OMSimulator's command line, the FMI 3.0 SSP, 20 s: ``(process, result csv)``."""
    return _cli(ssp3[1], tmp_path_factory.mktemp("oms3_cli"), hc.LOOP_STOP)


def _text_columns(path: Path) -> tuple[list[str], list[list[str]]]:
    """Header and rows of an OMSimulator CSV, the values as the text it printed."""
    with path.open(newline="") as f:
        reader = csv.reader(f, skipinitialspace=True)
        return next(reader), list(reader)


def test_it_runs_the_fmi3_ssp_and_solves_a_loop_it_made_at_initialisation(ssp3, ssp2, tmp_path):
    """0.5 s of each SSP: both exit 0 and fly; the FMI 3.0 one loads five FMI 3.0 FMUs and logs
    the initialisation loop that its reading of ``<InitialUnknown>`` makes; the FMI 2.0 one,
    with the same dependencies declared, logs none."""
    proc3, out3 = _cli(ssp3[1], tmp_path / "fmi3", 0.5)
    proc2, out2 = _cli(ssp2[1], tmp_path / "fmi2", 0.5)
    assert proc3.stdout.count("Loading FMI version 3...") == 5, oms.tail(proc3)
    assert INIT_LOOP in proc3.stdout, oms.tail(proc3, 40)
    assert "Alg. loop" not in proc2.stdout + proc2.stderr, oms.tail(proc2, 40)
    assert "Loading FMI version 3" not in proc2.stdout
    for out, columns in ((out3, CLI_POSITION), (out2, CLI_POSITION)):
        times, z = oms.read_csv(out, columns)
        np.testing.assert_allclose(np.diff(times), 0.001, rtol=0, atol=1e-12)
        assert times[-1] == pytest.approx(0.5, abs=1e-12)
        assert np.isfinite(z).all() and np.ptp(z[:, 2]) > 0.0
    header3, _ = _text_columns(out3)
    assert "default.default.plant.time" in header3         # FMI 3.0's independent variable


@pytest.mark.slow
def test_its_fmi3_run_prints_every_value_its_fmi2_run_prints(ssp2, cli3, tmp_path):
    """20 s: the FMI 3.0 SSP's CSV against the FMI 2.0 SSP's, every common column, every row,
    as text: the same. The FMI 3.0 CSV has the five instances' ``time`` more, nothing less."""
    _, out3 = cli3
    _, out2 = _cli(ssp2[1], tmp_path / "fmi2", hc.LOOP_STOP)
    h3, r3 = _text_columns(out3)
    h2, r2 = _text_columns(out2)
    assert sorted(set(h3) - set(h2)) == sorted(f"default.default.{i}.time"
                                               for i in hc.DEFAULT_MODELS)
    assert set(h2) <= set(h3)
    assert len(r3) == len(r2) == 2 * round(hc.LOOP_STOP / 0.001) + 2
    pairs = [(c, h3.index(c), j) for j, c in enumerate(h2)]
    differing = [c for c, k, j in pairs if any(a[k] != b[j] for a, b in zip(r3, r2))]
    assert not differing, f"{len(differing)} columns differ: {differing[:10]}"


@pytest.mark.slow
def test_its_fmi3_positions_equal_a_reproduction_of_its_master(ssp3, cli3, tmp_path):
    """OMSimulator's 20 s positions against :func:`oms_master.run` with the FMI 3.0 FMUs: every
    value within half a unit of the CSV's 12th significant digit."""
    sc, _ = ssp3
    _, out = cli3
    t_oms, p_oms = oms.read_csv(out, CLI_POSITION)
    sim = sc.simulation
    t_rep, p_rep = oms.as_printed(*oms_master.run(
        {n: i.path for n, i in sc.instances.items()},
        {n: dict(i.parameters) for n, i in sc.instances.items()}, hc.links(sc), sim.start,
        sim.stop, sim.base_step, [("plant", v) for v in hc.POSITION], tmp_path))
    assert t_rep.shape == t_oms.shape, (t_rep.shape, t_oms.shape)
    np.testing.assert_allclose(t_oms, t_rep, rtol=0, atol=1e-11)
    diff = np.abs(p_oms - p_rep)
    hc.report("OMSimulator FMI 3.0 vs the reproduction of its master, 20 s, largest position "
              "difference", float(diff.max()))
    assert (diff <= oms.csv_tolerance(p_oms)).all(), \
        f"{int((diff > oms.csv_tolerance(p_oms)).sum())} positions beyond the CSV's resolution"


@pytest.mark.slow
def test_our_master_runs_the_same_ssp_within_the_schemes_difference(ssp3, cli3, tmp_path):
    """Our master's runs of the very file (the ``.ssp`` loaded, FMI 3.0 FMUs from its
    ``resources/``): not OMSimulator's scheme, so not to the bit; between ``SCHEME_FLOOR`` and
    ``SCHEME_LIMIT`` from its positions, compared every recording interval (10 ms)."""
    sc, ssp = ssp3
    t_oms, p_oms = oms.read_csv(cli3[1], CLI_POSITION)
    for algorithm in ("gauss-seidel", "jacobi"):
        ours_sc = hc.load(ssp, ssp.parent, algorithm=algorithm)
        assert {i.interface.fmi_version for i in ours_sc.instances.values()} == {"3.0"}
        assert ours_sc.simulation.stop == hc.LOOP_STOP
        rows = hc.our_run(ours_sc, tmp_path / algorithm)
        n = np.round((rows["time"] - sc.simulation.start) / sc.simulation.base_step).astype(int)
        d = np.abs(p_oms[n] - hc.positions(rows))
        k = int(d.max(axis=1).argmax())
        hc.report(f"OMSimulator FMI 3.0 vs our {algorithm} run of the same SSP, 20 s, largest "
                  f"position difference (at t = {rows['time'][k]:.2f} s)", float(d.max()))
        assert SCHEME_FLOOR < d.max() < SCHEME_LIMIT, (algorithm, float(d.max()))


@pytest.mark.slow
def test_its_python_api_runs_the_fmi3_ssp_as_its_command_line(ssp3, cli3, tmp_path):
    """Load, instantiate, initialise, simulate, terminate, delete in a process of its own: exit
    0, the same initialisation loop logged, the command line's positions digit for digit."""
    sc, ssp = ssp3
    out = tmp_path / "api.csv"
    proc = oms.run_script(API_SCRIPT, tmp_path, str(ssp), str(out), str(sc.simulation.base_step),
                          str(hc.LOOP_STOP))
    assert proc.returncode == 0, f"{oms.outcome(proc)}\n{oms.tail(proc)}"
    assert INIT_LOOP in proc.stdout, oms.tail(proc, 40)
    t_api, p_api = oms.read_csv(out, API_POSITION)
    t_cli, p_cli = oms.read_csv(cli3[1], CLI_POSITION)
    np.testing.assert_array_equal(t_api, t_cli)
    np.testing.assert_array_equal(p_api, p_cli)
