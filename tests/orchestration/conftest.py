"""Fixtures of the master's tests: small pythonfmu FMUs with known answers, built once.

The FMU scripts are in ``fmus/`` (each with a unique module name: all pythonfmu FMUs loaded in
this process share one interpreter and one ``sys.modules``). They are built in a subprocess so
that the builder's imports do not land in the test process.
"""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
import textwrap
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

FMU_SCRIPTS = Path(__file__).resolve().parent / "fmus"

_BUILD = """
import sys
from pythonfmu.builder import FmuBuilder
out = sys.argv[1]
for script in sys.argv[2:]:
    FmuBuilder.build_FMU(script, dest=out, needsExecutionTool=False)
"""


@pytest.fixture(scope="session")
def test_fmus(tmp_path_factory) -> dict[str, Path]:
    """Model name -> FMU file of every script in ``fmus/`` (CosimFirstOrder, CosimGain, ...)."""
    out = tmp_path_factory.mktemp("test_fmus")
    scripts = sorted(str(p) for p in FMU_SCRIPTS.glob("cosim_test_*.py"))
    subprocess.run([sys.executable, "-c", _BUILD, str(out), *scripts], check=True,
                   capture_output=True)
    fmus = {p.stem: p for p in out.glob("*.fmu")}
    assert {"CosimFirstOrder", "CosimGain", "CosimFaulty", "CosimVector"} <= set(fmus)
    return fmus


@pytest.fixture
def write_scenario(tmp_path, test_fmus):
    """``write_scenario(text, name="s.toml")`` -> path; ``{CosimGain}`` etc. in the text become
    the test FMUs' paths."""

    def write(text: str, name: str = "scenario.toml") -> Path:
        body = textwrap.dedent(text)
        for model, path in test_fmus.items():
            body = body.replace("{" + model + "}", path.as_posix())
        p = tmp_path / name
        p.write_text(body, encoding="utf-8")
        return p

    return write


def mounted_tmpfs(mnt: Path, size: str) -> Iterator[Path]:
    """A tmpfs of ``size`` (mount's syntax: ``1m``) mounted at the new folder ``mnt`` for a
    fixture to yield; skipped where it cannot be mounted (root only)."""
    mnt.mkdir()
    if os.geteuid() != 0 or shutil.which("mount") is None:
        pytest.skip("mounting a tmpfs needs root")
    proc = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(mnt)],
                          capture_output=True, text=True)
    if proc.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {proc.stderr.strip()}")
    yield mnt
    subprocess.run(["umount", "-l", str(mnt)], capture_output=True)


def wait_stepping(proc: subprocess.Popen, out: Path, rows: int = 200, timeout: float = 120.0):
    """Wait until the run has flushed ``rows`` rows (it is in its stepping loop)."""
    csv = out / "results.csv"
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end:
        assert proc.poll() is None, proc.communicate()
        if csv.is_file() and csv.read_bytes().count(b"\n") > rows:
            return
        time.sleep(0.05)
    proc.kill()
    raise AssertionError("the run did not start stepping")
