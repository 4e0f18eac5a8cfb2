"""The FMUs need only a CPython and its standard library: no numpy in the host.

Every module of ``components`` (the build bundles the whole package into each FMU, and the stamp
check imports all of it at instantiation) imports with numpy blocked; and each of the nine FMUs,
built as usual, runs a few steps in a subprocess Python started without site-packages (``-I -S``)
and with ``import numpy`` made to fail, driven through the plain FMI 2.0 C API with ctypes by
``raw_fmi2_host.py`` (not fmpy, which needs numpy itself).
"""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

from components.catalog import MODELS
from orchestration.build import build_fmus

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent.parent
HOST = HERE / "raw_fmi2_host.py"

_IMPORT_ALL = r"""
import importlib, pkgutil, sys
sys.modules["numpy"] = None
sys.path.insert(0, sys.argv[1])
import components
names = ["components"] + [m.name for m in pkgutil.walk_packages(components.__path__,
                                                                 "components.")]
for name in names:
    importlib.import_module(name)
print(len(names), "modules")
"""


def _no_site(*args: str, cwd: Path, env: dict[str, str] | None = None,
             timeout: float = 60) -> subprocess.CompletedProcess:
    """This interpreter without site-packages (``-I -S``): the standard library only."""
    return subprocess.run([sys.executable, "-I", "-S", *args], capture_output=True, text=True,
                          cwd=cwd, env=env, timeout=timeout)


def test_every_components_module_imports_without_numpy(tmp_path):
    done = _no_site("-c", _IMPORT_ALL, str(ROOT), cwd=tmp_path)
    assert done.returncode == 0, done.stderr[-3000:]
    assert done.stdout.split()[1] == "modules" and int(done.stdout.split()[0]) >= 10


def test_the_host_really_has_no_numpy(tmp_path):
    """The flags and the block in the host do what they claim (else the test below proves
    nothing)."""
    done = _no_site("-c", "import sys; sys.modules['numpy'] = None; import numpy", cwd=tmp_path)
    assert done.returncode != 0 and "import of numpy halted" in done.stderr
    done = _no_site("-c", "import numpy", cwd=tmp_path)
    assert done.returncode != 0 and "ModuleNotFoundError" in done.stderr


def _run_host(paths: list[Path], tmp_path: Path) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k != "LD_PRELOAD"}
    return _no_site(str(HOST), str(tmp_path / "extracted"), *map(str, paths), cwd=tmp_path,
                    env=env, timeout=300)


def test_all_nine_fmus_step_in_a_host_without_numpy(fmu_dir, tmp_path):
    paths = [fmu_dir / f"{m}.fmu" for m in MODELS]
    assert len(paths) == 9 and all(p.is_file() for p in paths), sorted(os.listdir(fmu_dir))
    done = _run_host(paths, tmp_path)
    assert done.returncode == 0, (done.stdout + done.stderr)[-4000:]
    ran = {line.split()[1]: int(line.split()[2]) for line in done.stdout.splitlines()
           if line.startswith("ok ")}
    assert sorted(ran) == sorted(MODELS), done.stdout
    assert all(n > 0 for n in ran.values())
    assert "numpy importable: False" in done.stdout


def test_the_host_catches_an_fmu_that_imports_numpy(tmp_path):
    """Negative control: a wind FMU bundling a ``components`` copy whose wind module imports
    numpy fails in the host (at instantiation), with the import error in its log."""
    copy = tmp_path / "components"
    shutil.copytree(ROOT / "components", copy, ignore=shutil.ignore_patterns("__pycache__"))
    wind = copy / "wind.py"
    wind.write_text(wind.read_text().replace("import math\n", "import math\nimport numpy\n", 1))
    (fmu,) = build_fmus(tmp_path / "fmu", ["BiplaneWind"], components_dir=copy)
    done = _run_host([fmu], tmp_path)
    assert done.returncode == 1, done.stdout + done.stderr
    assert "FAILED BiplaneWind" in done.stdout, done.stdout[-3000:]
    assert "import of numpy halted" in done.stdout, done.stdout[-3000:]
