"""The prebuilt third-party FMI tools of ``../shared/tools/`` (its README.md says what each is).

They sit beside the repository, not in it: ``shared/`` is the sibling of the repository root on
every developer's machine and in CI (a fresh clone with a copy of ``shared/`` beside it). A test
that uses one skips with the reason when the folder, the program or a system library that it
needs is missing (``ldd`` says which; ``.ci/run`` installs them from Debian's packages).
"""
from __future__ import annotations

import os
import re
import subprocess
from pathlib import Path

import pytest

import host_common as hc

#: ``../shared/tools`` from the repository root.
TOOLS = hc.REPO.parent / "shared" / "tools"
#: The Modelica Association's compiled Reference FMUs, FMI 2.0: the control for any host.
REFERENCE_FMUS_2 = TOOLS / "reference-fmus" / "2.0"


def missing_libraries(program: Path) -> list[str]:
    """The shared libraries that ``ldd`` reports ``not found`` for ``program``."""
    out = subprocess.run(["ldd", str(program)], capture_output=True, text=True, timeout=60)
    return re.findall(r"^\s*(\S+) => not found", out.stdout, flags=re.MULTILINE)


def tool(relative: str) -> Path:
    """``TOOLS / relative``, an executable program whose libraries are all there; else skip."""
    path = TOOLS / relative
    if not TOOLS.is_dir():
        pytest.skip(f"no shared tools folder {TOOLS} (shared/ beside the repository root)")
    if not path.is_file() or not os.access(path, os.X_OK):
        pytest.skip(f"{path} is missing or not executable")
    missing = missing_libraries(path)
    if missing:
        pytest.skip(f"{path.name} needs system libraries that are missing: {', '.join(missing)} "
                    "(apt-get install libminizip1 libsundials-cvode6 libxml2; see "
                    "shared/tools/README.md)")
    return path


def reference_fmu(name: str) -> Path:
    """A Reference FMU (FMI 2.0) by model name; skips when it is not there."""
    path = REFERENCE_FMUS_2 / f"{name}.fmu"
    if not path.is_file():
        pytest.skip(f"no Reference FMU {path}")
    return path


def tool_env(tmp: Path) -> dict[str, str]:
    """The environment of a C host started from a shell: no LD_PRELOAD (our FMUs' native loader
    finds libpython itself), and the loader's cache in ``tmp``, not the user's."""
    env = {k: v for k, v in os.environ.items() if k != "LD_PRELOAD"}
    env["BIPLANE_FMU_CACHE"] = str(tmp / "loader cache")
    return env
