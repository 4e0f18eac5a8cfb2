"""The FMUs in Python hosts: fmpy's simulate_fmu and our own CLI exit cleanly every time, any
path works (FMU files, extraction folders and TMPDIR with URI-special and non-ASCII
characters), and extracting again into the same folder in one process works."""
from __future__ import annotations

import re
import shutil
import subprocess
import sys
from collections import Counter
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

from conftest import DEFAULT_LOOP, parse_host_output, unzip

ROOT = Path(__file__).resolve().parents[2]
DEFAULT_SCENARIO = ROOT / "orchestration" / "scenarios" / "default.toml"
#: Every character the resource URI has to escape, and a non-ASCII one, in one folder name.
ODD = "odd dir +(1)#2%3 ü"

_FMPY_HOST = r"""
import math, sys
from fmpy import simulate_fmu
for path in sys.argv[1:]:
    result = simulate_fmu(path, stop_time=1.0, output_interval=0.01)
    assert len(result) == 101 and all(math.isfinite(v) for v in result[-1]), path
print("ok", flush=True)
"""

_RELOAD_HOST = r"""
import sys
from fmpy import extract, simulate_fmu
path, folder = sys.argv[1:]
finals = []
for k in range(3):
    extract(path, unzipdir=folder)            # over the files of the previous run
    finals.append(simulate_fmu(folder, stop_time=0.2, output_interval=0.01)[-1])
assert finals[0] == finals[1] == finals[2], finals
print("ok", flush=True)
"""


def run_python(code, *args, env=None, timeout=180):
    return subprocess.run([sys.executable, "-c", code, *map(str, args)], capture_output=True,
                          text=True, env=env, timeout=timeout)


def cli(*args, env=None, timeout=300):
    return subprocess.run([sys.executable, "-m", "orchestration", *map(str, args)],
                          capture_output=True, text=True, env=env, timeout=timeout, cwd=ROOT)


def scenario_with_paths(fmus: dict[str, Path], target: Path) -> Path:
    """The default scenario with each model name replaced by the path of its FMU file."""
    text = DEFAULT_SCENARIO.read_text(encoding="utf-8")
    for model, path in fmus.items():
        text = re.sub(rf'fmu = "{model}"', f"fmu = '{path.as_posix()}'", text)
    target.write_text(text, encoding="utf-8")
    return target


# Both 100-run loops keep two processes busy: on one xdist worker, one loop after the other.
@pytest.mark.slow
@pytest.mark.xdist_group("two_process_loops")
def test_fmpy_simulate_fmu_host_exits_cleanly_100_times_in_a_row(host_fmus, host_env):
    paths = [host_fmus[m] for m in DEFAULT_LOOP]
    with ThreadPoolExecutor(2) as pool:
        done = list(pool.map(lambda _: run_python(_FMPY_HOST, *paths, env=host_env),
                             range(100)))
    codes = Counter(d.returncode for d in done)
    bad = next((d for d in done if d.returncode != 0), None)
    assert codes == Counter({0: 100}), (dict(codes), bad and bad.stderr[-3000:])
    assert all(d.stdout.splitlines()[-1] == "ok" for d in done)


@pytest.mark.slow
@pytest.mark.xdist_group("two_process_loops")
def test_cli_run_exits_cleanly_100_times_in_a_row(host_fmus, tmp_path, host_env):
    cli("build", "--out", tmp_path / "fmus", env=host_env)      # built once, reused
    scenario = scenario_with_paths({m: tmp_path / "fmus" / f"{m}.fmu" for m in DEFAULT_LOOP},
                                   tmp_path / "default.toml")

    def one(k):
        return cli("run", scenario, "--stop", 1, "--out", tmp_path / f"run{k}", "--quiet",
                   env=host_env)

    with ThreadPoolExecutor(2) as pool:
        done = list(pool.map(one, range(100)))
    codes = Counter(d.returncode for d in done)
    bad = next((d for d in done if d.returncode != 0), None)
    assert codes == Counter({0: 100}), (dict(codes), bad and bad.stderr[-3000:])


@pytest.mark.parametrize("name", ["with space", "paren(copy)", "plus+1", "hash#1", "pct%41",
                                  "umlaut-ü", "literal%20twenty"])
def test_any_folder_name_works_in_the_c_host(name, c_host, host_fmus, tmp_path, host_env):
    from test_c_host import run_host
    f = unzip(host_fmus["BiplaneWind"], tmp_path / name / "BiplaneWind")
    done = run_host(c_host, [f], host_env)
    assert done.returncode == 0, done.stderr[-3000:]
    assert "BiplaneWind" in parse_host_output(done.stdout)


def test_odd_paths_and_tmpdir_work_in_fmpy_and_in_our_master(host_fmus, tmp_path, host_env):
    odd = tmp_path / ODD
    (odd / "tmp").mkdir(parents=True)
    copies = {}
    for m in DEFAULT_LOOP:
        copies[m] = odd / f"{m}(copy)+ü.fmu"
        shutil.copy(host_fmus[m], copies[m])
    env = dict(host_env, TMPDIR=str(odd / "tmp"))
    done = run_python(_FMPY_HOST, *copies.values(), env=env)
    assert done.returncode == 0, done.stderr[-3000:]
    scenario = scenario_with_paths(copies, odd / "scenario ü.toml")
    done = cli("run", scenario, "--stop", 0.2, "--out", odd / "results", "--quiet", env=env)
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-3000:]
    assert (odd / "results" / "results.csv").is_file()


def test_extracting_again_into_the_same_folder_works_in_fmpy(host_fmus, tmp_path, host_env):
    done = run_python(_RELOAD_HOST, host_fmus["BiplanePlant"], tmp_path / "same folder",
                      env=host_env)
    assert done.returncode == 0, done.stderr[-3000:]
    assert done.stdout.splitlines()[-1] == "ok"
