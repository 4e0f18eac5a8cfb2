"""The other CPythons of this machine (``tests/pythons.py``) and their venvs with fmpy.

Other tests run our FMUs under these interpreters; this one checks that each found CPython is what
:func:`pythons.other_cpythons` says (version, prefix, shared libpython) and that fmpy imports in
its venv (``.venvs/py3X``, made by ``.ci/run``: ``python tests/pythons.py make-venvs``).
"""
from __future__ import annotations

import os
import platform
import subprocess
import sys

import pytest

import pythons

OTHERS = pythons.other_cpythons()

_CHECK = ("import fmpy, platform, sys; "
          "print(platform.python_version(), sys.base_prefix, fmpy.__version__)")


@pytest.mark.parametrize("python", OTHERS or [None],
                         ids=[p.version for p in OTHERS] or ["none"])
def test_fmpy_imports_in_the_venv_of_each_other_cpython(python):
    if python is None:
        pytest.skip("no CPython 3.10+ on this machine besides the one running the tests "
                    f"({sys.executable})")
    assert (os.path.realpath(python.prefix), python.version) != (
        os.path.realpath(sys.base_prefix), platform.python_version()), "the tests' own Python"
    assert python.libpython == "" or os.path.isfile(python.libpython), python
    print(f"\n[hosts] {python.executable} {python.version}: prefix {python.prefix}, "
          f"libpython {python.libpython or '(none)'}, venv {python.venv}")
    if python.venv is None:
        pytest.skip(f"no ready venv for {python.executable} at "
                    f"{pythons.VENVS / python.venv_name} (python tests/pythons.py make-venvs)")
    exe = os.path.join(python.venv, "bin", "python")
    p = subprocess.run([exe, "-I", "-c", _CHECK], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, f"{exe}: exit {p.returncode}\n{p.stdout}\n{p.stderr}"
    version, prefix, fmpy_version = p.stdout.split()
    assert (version, os.path.realpath(prefix)) == (python.version,
                                                   os.path.realpath(python.prefix))
    print(f"[hosts] {python.venv}: Python {version}, fmpy {fmpy_version}")
