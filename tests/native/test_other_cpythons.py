"""FMUs built by the tests' interpreter, run under every other CPython 3.10+ on the machine.

As on another machine: the libpython recorded at build time is made unusable. The C host then
finds each other CPython by itself (the ``python3`` on PATH, or the system loader's
``libpython3.X.so.1.0``) and says which in its log line; fmpy under each interpreter's venv runs
every FMU. The numbers must be the same bits as under the tests' own interpreter: the FMUs are
standard-library Python on IEEE doubles (skips with the reason when there is no other CPython or
no venv: ``.ci/run`` makes them, ``python tests/pythons.py make-venvs``).
"""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from fmpy import read_model_description

from conftest import DEFAULT_LOOP, Unzipped, parse_host_output
from orchestration.native_loader import libpython
from pythons import other_cpythons

STOP, STEP = 0.2, 0.001
OTHERS = other_cpythons()

#: Run by each interpreter: every FMU given, with fmpy, inputs at their start values, 0.2 s.
_FMPY_HOST = """
import sys
from fmpy import simulate_fmu
for path in sys.argv[1:]:
    r = simulate_fmu(path, stop_time=0.2, step_size=0.001, output_interval=0.01)
    print(path.rsplit("/", 1)[-1], repr([tuple(map(float, row)) for row in r[-3:]]))
"""


def _ids(pythons):
    return [p.version for p in pythons]


@pytest.fixture(scope="module")
def moved(unzipped, tmp_path_factory) -> dict:
    """The default loop's FMUs extracted again, their recorded libpython made unusable."""
    root = tmp_path_factory.mktemp("moved")
    out = {}
    for model in DEFAULT_LOOP:
        folder = root / model
        shutil.copytree(unzipped[model].folder, folder)
        cfg = folder / "binaries" / "linux64" / "biplane_loader.cfg"
        lines = [("libpython=/nowhere/lib/libpython3.11.so.1.0" if line.startswith("libpython=")
                  else "python_home=/nowhere" if line.startswith("python_home=") else line)
                 for line in cfg.read_text().splitlines()]
        cfg.write_text("\n".join(lines) + "\n")
        out[model] = unzip_again(folder)
    return out


def unzip_again(folder: Path) -> Unzipped:
    """The ``Unzipped`` of an FMU folder that is already extracted."""
    md = read_model_description(str(folder / "modelDescription.xml"))
    signals = [v.valueReference for v in md.modelVariables if v.causality in ("input", "output")]
    return Unzipped(md.coSimulation.modelIdentifier, folder, md.guid, max(signals) + 1)


def c_host_run(c_host, fmus, env):
    args = [str(c_host), str(STOP), str(STEP)]
    for f in fmus.values():
        args += f.host_args()
    return subprocess.run(args, capture_output=True, text=True, env=env, timeout=300)


@pytest.fixture(scope="module")
def reference(c_host, moved):
    """The C host's values with the tests' own interpreter preloaded."""
    env = {k: v for k, v in os.environ.items() if k != "LD_PRELOAD"}
    env["BIPLANE_FMU_LIBPYTHON"] = libpython()
    done = c_host_run(c_host, moved, env)
    assert done.returncode == 0, done.stderr[-3000:]
    return parse_host_output(done.stdout)


@pytest.mark.skipif(not [p for p in OTHERS if p.libpython],
                    reason="no other CPython 3.10+ with a shared libpython on this machine")
@pytest.mark.parametrize("python", [p for p in OTHERS if p.libpython],
                         ids=_ids([p for p in OTHERS if p.libpython]))
def test_the_c_host_finds_the_python3_on_path(c_host, moved, reference, tmp_path, python):
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    (bin_dir / "python3").symlink_to(python.executable)
    env = {k: v for k, v in os.environ.items()
           if k not in ("LD_PRELOAD", "BIPLANE_FMU_LIBPYTHON", "PYTHONHOME", "PYTHONPATH")}
    env.update(PATH=f"{bin_dir}:/usr/bin:/bin", FMI_HOST_LOGGING="1")
    done = c_host_run(c_host, moved, env)
    assert done.returncode == 0, done.stderr[-3000:]
    first = next(line for line in done.stderr.splitlines() if "CPython" in line)
    assert f"CPython {python.version}: " in first and "(python3 on PATH (" in first, first
    assert "recorded at build time" not in first
    assert parse_host_output(done.stdout) == reference


def test_the_c_host_falls_back_to_the_system_loader(c_host, moved, reference):
    """No python3 on PATH, the recorded one gone: ``libpython3.X.so.1.0`` by the system
    loader (skips when the system has none)."""
    probe = subprocess.run(["/sbin/ldconfig", "-p"], capture_output=True, text=True)
    if "libpython3." not in probe.stdout:
        pytest.skip("the system loader knows no libpython3.X.so.1.0")
    env = {k: v for k, v in os.environ.items()
           if k not in ("LD_PRELOAD", "BIPLANE_FMU_LIBPYTHON", "PYTHONHOME", "PYTHONPATH")}
    env.update(PATH="/nonexistent", FMI_HOST_LOGGING="1")
    done = c_host_run(c_host, moved, env)
    assert done.returncode == 0, done.stderr[-3000:]
    first = next(line for line in done.stderr.splitlines() if "CPython" in line)
    assert "(the system loader)" in first, first
    assert parse_host_output(done.stdout) == reference


@pytest.mark.skipif(not [p for p in OTHERS if p.venv],
                    reason="no venv of another CPython 3.10+ (.ci/run makes them: "
                           "python tests/pythons.py make-venvs)")
@pytest.mark.parametrize("python", [p for p in OTHERS if p.venv],
                         ids=_ids([p for p in OTHERS if p.venv]))
def test_fmpy_under_every_other_cpython_gives_the_same_bits(host_fmus, python):
    paths = [str(p) for p in host_fmus.values()]
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME")}
    mine = subprocess.run([sys.executable, "-c", _FMPY_HOST, *paths], capture_output=True,
                          text=True, env=env, timeout=600)
    theirs = subprocess.run([str(Path(python.venv) / "bin" / "python"), "-c", _FMPY_HOST,
                             *paths], capture_output=True, text=True, env=env, timeout=600)
    assert mine.returncode == 0, mine.stderr[-3000:]
    assert theirs.returncode == 0, theirs.stderr[-3000:]
    assert theirs.stdout.splitlines() == mine.stdout.splitlines()
    assert len(mine.stdout.splitlines()) == len(paths)
