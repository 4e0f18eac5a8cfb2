"""OMSimulator (OpenModelica), the prebuilt copy in ``../shared/tools/omsimulator``: where it is,
whether it can run here, and how the tests run it (its command line, and Python scripts that use
its Python package, each in a process of its own).

The tools folder is ``shared/tools`` beside the repository (``Path(repo).parent``; in CI the
repository is a fresh clone with ``shared/`` as its sibling). Its README says what each tool is
and which system libraries it needs: OMSimulator needs ``libcurl4`` and ``libicu72``.
"""
from __future__ import annotations

import csv
import os
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np

import host_common as hc

TOOLS = hc.REPO.parent / "shared" / "tools"
HOME = TOOLS / "omsimulator"
BIN = HOME / "bin" / "OMSimulator"
LIB = HOME / "lib" / "x86_64-linux-gnu"
#: Its Python package (``from OMSimulator import SSP``): pure Python over ``libOMSimulator.so``
#: (found as ``../libOMSimulator.so`` from the package), lxml its one dependency.
PACKAGE = LIB / "OMSimulator"
#: Significant digits of its CSV result files (``CSVWriter.cpp``: ``"%.12g"``).
CSV_DIGITS = 12


def missing() -> str | None:
    """Why OMSimulator cannot run here, or None when it can."""
    for path in (BIN, LIB / "libOMSimulator.so", PACKAGE / "__init__.py"):
        if not path.is_file():
            return (f"OMSimulator not found: no {path} (the prebuilt tools are kept in "
                    f"../shared/tools beside the repository: shared/tools/README.md)")
    ldd = shutil.which("ldd")
    if ldd is not None:
        for path in (BIN, LIB / "libOMSimulator.so"):
            out = subprocess.run([ldd, str(path)], capture_output=True, text=True).stdout
            lost = [line.split()[0] for line in out.splitlines() if "not found" in line]
            if lost:
                return (f"OMSimulator's {path.name} needs system libraries that are missing: "
                        f"{', '.join(lost)} (apt-get install libcurl4 libicu72)")
    try:
        import lxml  # noqa: F401  (its Python package parses the SSD with lxml)
    except ImportError:
        return "OMSimulator's Python package needs lxml, which is not installed"
    return None


def env(cwd: Path) -> dict[str, str]:
    """The environment its ``OMSimulatorPython3`` wrapper sets: its library folder first on
    ``PYTHONPATH`` (the package) and on ``LD_LIBRARY_PATH``; no ``LD_PRELOAD`` (our FMUs find
    libpython themselves), the FMU loader's cache in ``cwd``, not the user's."""
    e = {k: v for k, v in os.environ.items() if k != "LD_PRELOAD"}
    e["BIPLANE_FMU_CACHE"] = str(cwd / "loader cache")
    for key in ("PYTHONPATH", "LD_LIBRARY_PATH"):
        e[key] = os.pathsep.join([str(LIB)] + ([e[key]] if e.get(key) else []))
    return e


def run_cli(ssp: Path, cwd: Path, *options: str, timeout: float = 300.0
            ) -> subprocess.CompletedProcess:
    """``OMSimulator SSP OPTIONS...`` in ``cwd`` (it writes its temporary folder there)."""
    return subprocess.run([str(BIN), str(ssp), *options], cwd=cwd, capture_output=True,
                          text=True, timeout=timeout, env=env(cwd))


def run_script(text: str, cwd: Path, *args: str, timeout: float = 300.0
               ) -> subprocess.CompletedProcess:
    """The Python script ``text`` (written to ``cwd/script.py``) run by this interpreter with
    OMSimulator's package on its path, in a process of its own; ``TMPDIR`` is ``cwd`` (the
    package makes temporary folders with ``tempfile.mkdtemp`` and leaves some behind)."""
    script = cwd / "script.py"
    script.write_text(text, encoding="utf-8")
    return subprocess.run([sys.executable, str(script), *args], cwd=cwd, capture_output=True,
                          text=True, timeout=timeout, env={**env(cwd), "TMPDIR": str(cwd)})


def outcome(proc: subprocess.CompletedProcess) -> str:
    """``exit 0``, ``exit 1`` or ``SIGSEGV (-11)``."""
    if proc.returncode < 0:
        return f"{signal.Signals(-proc.returncode).name} ({proc.returncode})"
    return f"exit {proc.returncode}"


def tail(proc: subprocess.CompletedProcess, lines: int = 12) -> str:
    """The last ``lines`` lines of its stderr and stdout (OMSimulator logs its errors and
    warnings to stderr, its info lines to stdout)."""
    def last(text: str) -> str:
        return "\n".join(text.rstrip().splitlines()[-lines:])
    return f"--- stderr (tail) ---\n{last(proc.stderr)}\n--- stdout (tail) ---\n{last(proc.stdout)}"


def read_csv(path: Path, columns: list[str]) -> tuple[np.ndarray, np.ndarray]:
    """``(times, values)`` of ``columns`` from an OMSimulator CSV, one row per time: it writes a
    row before and one after each transfer at a communication point (and the stop time once
    more); the last row of each time is kept (the values after the transfer)."""
    with path.open(newline="") as f:
        reader = csv.reader(f, skipinitialspace=True)
        header = next(reader)
        missing_columns = [c for c in columns if c not in header]
        assert not missing_columns, f"{path}: no columns {missing_columns}; it has {header[:8]}..."
        index = [header.index(c) for c in columns]
        rows = [[float(r[0])] + [float(r[i]) for i in index] for r in reader]
    data = np.array(rows)
    last = np.r_[data[1:, 0] != data[:-1, 0], True]
    return data[last, 0], data[last, 1:]


def as_printed(times: np.ndarray, values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rows of a run the way :func:`read_csv` gives OMSimulator's: one per time as the CSV
    prints it (``%.12g``), the last one kept. OMSimulator accumulates time; where the sum falls
    short of the stop time it takes one more step of about 1e-13 s (3 s at 1 ms: 3000 steps
    to 2.9999999999997806 s), whose time prints as the stop time."""
    printed = [f"%.{CSV_DIGITS}g" % t for t in times]
    last = np.array([a != b for a, b in zip(printed[:-1], printed[1:])] + [True])
    return times[last], values[last]


def csv_tolerance(values: np.ndarray) -> np.ndarray:
    """How far a value written with ``%.12g`` may be from the double it was printed from: half a
    unit in its 12th significant digit (5e-12 for 1 <= |v| < 10, 5e-11 for 10 <= |v| < 100),
    plus 4 units in the last place of the double (the decimal read back is itself rounded)."""
    v = np.abs(values)
    with np.errstate(divide="ignore"):
        exponent = np.where(v > 0.0, np.floor(np.log10(np.where(v > 0.0, v, 1.0))), -300.0)
    return 0.5 * 10.0 ** (exponent - (CSV_DIGITS - 1)) + 4.0 * np.spacing(v)
