"""Nothing grows per instantiation: the short version of ``benchmarks/soak_fmus.py`` (the full
one: 1000 cycles of every FMU and 1000 master runs), each part in its own process. ``sys.path``,
the script modules' dict reference counts and the number of slave classes stay as they are after
the first cycle, and the resident memory grows by less than 1 %."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SOAK = ROOT / "benchmarks" / "soak_fmus.py"


def _soak(tmp_path: Path, *args: str) -> dict:
    out = tmp_path / "soak.json"
    done = subprocess.run([sys.executable, str(SOAK), *args, "--json", str(out)],
                          capture_output=True, text=True, timeout=600, cwd=ROOT)
    assert out.is_file(), done.stderr[-3000:]
    [result] = json.loads(out.read_text())
    assert result.get("crashed") is None, (result, done.stderr[-3000:])
    return result


def test_instantiate_step_free_cycles_grow_nothing(fmu_dir, tmp_path):
    """With ``gc.collect()`` after each cycle (what is really kept; the soak benchmark also runs
    with the automatic collector: there RSS first climbs to the high-water mark of the cyclic
    garbage fmpy leaves at every library load)."""
    r = _soak(tmp_path, "--part", "fmus", "--cycles", "100", "--models", "BiplanePlant",
              "BiplaneWind", "--fmu-dir", str(fmu_dir), "--collect")
    assert r["failures"] == 0 and r["cycles"] == 200
    for model, m in r["models"].items():
        first, last = m["watched_first"], m["watched_last"]
        assert last["sys_path"] == first["sys_path"], model
        assert last["module_dict_refs"] == first["module_dict_refs"], model
        assert last["slave_classes"] == first["slave_classes"], model
        assert m["kb_per_cycle"] < 2.0, m           # measured 0.3-0.5 (before: 2.8)
        assert m["growth_percent"] < 1.0, m         # measured 0.25
    assert r["watched_last"]["slave_classes"] == 2          # one class per FMU, for good
    assert set(r["watched_last"]["module_dict_refs"]) == {"biplane_plant", "biplane_wind"}


@pytest.mark.slow
def test_short_runs_of_the_default_loop_through_the_master_grow_nothing(fmu_dir, tmp_path):
    r = _soak(tmp_path, "--part", "master", "--runs", "30", "--fmu-dir", str(fmu_dir))
    assert r["failures"] == 0 and r["runs"] == 30 and r["steps_per_run"] == 50
    first, last = r["watched_first"], r["watched_last"]
    assert last["sys_path"] == first["sys_path"]
    # the master forgets the modules a run imported from its extraction folder when it removes
    # the folder: after each run no FMU script module, and no slave class, is left alive
    assert last["module_dict_refs"] == first["module_dict_refs"] == {}
    assert last["slave_classes"] == first["slave_classes"] == 0
