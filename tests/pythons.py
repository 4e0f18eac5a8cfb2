"""The other CPythons on this machine (3.10 or newer), and a ready virtual environment for each.

Tests that run our FMUs under another interpreter than the one running the tests import this
module (``tests/`` is on pytest's ``pythonpath``: ``import pythons``) and call
:func:`other_cpythons`. An interpreter is looked for as ``python3.X`` (X >= 10) in
``$(pyenv root)/versions/*/bin/`` (``~/.pyenv/versions`` when ``pyenv`` is not on PATH) and in
``/usr/bin/``; duplicates are removed by real path, and the interpreter running this module (the
tests' own, also through a venv of it) is left out.

Each one's virtual environment is ``.venvs/py3X/`` at the repository root, with this project
installed (editable, with fmpy) and the test runner, so that ``.ci/run`` runs the fast test
subset under every CPython (the FMUs themselves need only the standard library). ``.ci/run``
makes them before the tests with this module's command line::

    .venv/bin/python tests/pythons.py make-venvs

A venv counts as ready when its ``pyvenv.cfg`` names that interpreter and version and its
``fmpy-ready`` file (written once ``import fmpy`` worked in it) is there. Standard library only:
the command line runs before anything else is installed.
"""
from __future__ import annotations

import functools
import json
import os
import platform
import re
import shutil
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

#: The repository root (this file is ``tests/pythons.py``).
REPO = Path(__file__).resolve().parent.parent
#: Where the venvs of the other CPythons are: ``py310``, ``py312`` ...
VENVS = REPO / ".venvs"
#: What the fast test subset needs besides the project (``.ci/run`` runs it in each venv).
FAST_SUBSET_NEEDS = ("pytest>=7", "pytest-xdist>=3", "hypothesis>=6.100")
#: Written in a venv once fmpy imports in it; holds fmpy's version.
READY = "fmpy-ready"
OLDEST = (3, 10)

#: Run by each candidate (``-I``: no user site, no PYTHONPATH): what it is, as JSON.
_PROBE = r"""
import json, os, platform, sys, sysconfig
var = sysconfig.get_config_var
libdir, names = var("LIBDIR") or "", [n for n in (var("INSTSONAME"), var("LDLIBRARY")) if n]
dirs = [libdir] + ([os.path.join(libdir, var("MULTIARCH"))] if var("MULTIARCH") else [])
found = [os.path.join(d, n) for n in names for d in dirs
         if ".so" in n and os.path.isfile(os.path.join(d, n))]
print(json.dumps({"implementation": platform.python_implementation(),
                  "version": platform.python_version(), "version_info": sys.version_info[:2],
                  "base_prefix": sys.base_prefix, "libpython": found[0] if found else ""}))
"""


@dataclass(frozen=True)
class CPython:
    """One CPython other than the tests' own."""

    version: str            # "3.12.1"
    executable: str         # the python3.X found
    libpython: str          # its shared libpython, '' when it has none
    prefix: str             # its sys.base_prefix
    venv: str | None        # .venvs/py3X when ready (fmpy installed), else None

    @property
    def venv_name(self) -> str:
        return venv_name(self.version)


def venv_name(version: str) -> str:
    """``"3.12.1"`` -> ``"py312"``."""
    major, minor = version.split(".")[:2]
    return f"py{major}{minor}"


def _pyenv_versions() -> Path:
    pyenv = shutil.which("pyenv")
    if pyenv:
        try:
            root = subprocess.run([pyenv, "root"], capture_output=True, text=True, timeout=30,
                                  check=True).stdout.strip()
        except (OSError, subprocess.SubprocessError):
            root = ""
        if root:
            return Path(root) / "versions"
    return Path.home() / ".pyenv" / "versions"


def candidates() -> list[str]:
    """Every ``python3.X`` (X >= 10) in pyenv's versions and /usr/bin, one per real path."""
    name = re.compile(r"python3\.(\d+)")
    found: dict[str, str] = {}
    for folder in [*sorted(_pyenv_versions().glob("*/bin")), Path("/usr/bin")]:
        for path in sorted(folder.glob("python3.*")):
            m = name.fullmatch(path.name)
            if (m and (3, int(m.group(1))) >= OLDEST and path.is_file()
                    and os.access(path, os.X_OK)):
                found.setdefault(os.path.realpath(path), str(path))
    return list(found.values())


@functools.cache
def _probe(executable: str) -> dict | None:
    try:
        p = subprocess.run([executable, "-I", "-c", _PROBE], capture_output=True, text=True,
                           timeout=60)
    except (OSError, subprocess.SubprocessError):
        return None
    if p.returncode != 0:
        return None
    return json.loads(p.stdout)


def _is_this_one(info: dict) -> bool:
    return (os.path.realpath(info["base_prefix"]) == os.path.realpath(sys.base_prefix)
            and info["version"] == platform.python_version())


def _ready_venv(executable: str, version: str) -> str | None:
    """``.venvs/py3X`` when it is a venv of ``executable`` at ``version`` with fmpy in it."""
    folder = VENVS / venv_name(version)
    try:
        cfg = dict(line.split("=", 1) for line in
                   (folder / "pyvenv.cfg").read_text(encoding="utf-8").splitlines() if "=" in line)
    except OSError:
        return None
    cfg = {k.strip(): v.strip() for k, v in cfg.items()}
    home = os.path.realpath(cfg.get("home", ""))
    if (home != os.path.realpath(os.path.dirname(executable)) or cfg.get("version") != version
            or not (folder / READY).is_file() or not (folder / "bin" / "python").exists()):
        return None
    return str(folder)


def _others() -> list[tuple[str, dict]]:
    out = []
    for exe in candidates():
        info = _probe(exe)
        if (info and info["implementation"] == "CPython"
                and tuple(info["version_info"]) >= OLDEST and not _is_this_one(info)):
            out.append((exe, info))
    return out


def other_cpythons() -> list[CPython]:
    """Every CPython 3.10+ on this machine but the one running this, oldest first."""
    found = [CPython(info["version"], exe, info["libpython"], info["base_prefix"],
                     _ready_venv(exe, info["version"])) for exe, info in _others()]
    return sorted(found, key=lambda c: (tuple(int(x) for x in re.findall(r"\d+", c.version)),
                                        c.executable))


# -- the command line: make the venvs ---------------------------------------------------------
def _make_venv(python: CPython) -> str:
    """Create ``.venvs/py3X`` for ``python`` with this project (editable) and the test runner:
    fmpy for the host tests, and what the fast test subset needs; one line says how it went."""
    start = time.monotonic()
    folder = VENVS / python.venv_name
    steps = [[python.executable, "-m", "venv", "--clear", str(folder)],
             [str(folder / "bin" / "pip"), "install", "-q", "-e", str(REPO), *FAST_SUBSET_NEEDS],
             [str(folder / "bin" / "python"), "-c", "import fmpy; print(fmpy.__version__)"]]
    for k, args in enumerate(steps):
        try:
            p = subprocess.run(args, capture_output=True, text=True, timeout=600)
        except (OSError, subprocess.SubprocessError) as e:
            p = subprocess.CompletedProcess(args, -1, "", str(e))
        if p.returncode != 0:
            shutil.rmtree(folder, ignore_errors=True)
            lines = [ln for ln in (p.stderr + p.stdout).splitlines() if ln.strip()]
            what = "has no usable venv module" if k == 0 else f"failed at: {' '.join(args)}"
            return (f"note: {python.executable} ({python.version}) {what}; no venv: "
                    f"{lines[-1] if lines else f'exit {p.returncode}'}")
    (folder / READY).write_text(p.stdout.strip() + "\n", encoding="utf-8")
    return (f"{folder.relative_to(REPO)}: {python.executable} {python.version}, fmpy "
            f"{p.stdout.strip()}, {time.monotonic() - start:.1f} s")


def make_venvs(workers: int = 1) -> int:
    """A venv for every other CPython that has none ready yet (one at a time: the editable
    installs of one tree write into it)."""
    start = time.monotonic()
    todo: list[CPython] = []
    for python in other_cpythons():
        if python.venv:
            print(f"{python.venv_name}: ready already ({python.executable} {python.version})")
        elif any(t.venv_name == python.venv_name for t in todo):
            print(f"note: {python.executable} ({python.version}) shares "
                  f".venvs/{python.venv_name} with another CPython; no venv")
        else:
            todo.append(python)
    VENVS.mkdir(exist_ok=True)
    with ThreadPoolExecutor(max_workers=workers) as pool:
        for line in pool.map(_make_venv, todo):
            print(line, flush=True)
    print(f"other CPythons' venvs: {len(todo)} made in {time.monotonic() - start:.1f} s")
    return 0


def main(argv: list[str]) -> int:
    if argv == ["make-venvs"]:
        return make_venvs()
    if argv == ["list"]:
        for python in other_cpythons():
            print(python)
        return 0
    print("usage: python tests/pythons.py make-venvs | list", file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
