"""Compiling a C source into a shared library with the system's C compiler (``$CC``, else ``cc``).

Shared by the two C sources the project compiles at run or build time: the native stepping loop
(:mod:`orchestration.cosim.native_steps`, ``orchestration/cosim/native/steps.c``) and the FMUs'
loader (:mod:`orchestration.native_loader`, ``fmus/native/biplane_fmu.c``). Standard library
only, so that the generic core may use it.

The compiler and its children (``cc1``, ``as``, ``ld``) run in a process group of their own: on
an interruption (any BaseException while waiting, a KeyboardInterrupt from a signal) the whole
group is killed and waited for, so nothing writes into the output's folder once this returns.
Their temporary files go into a private folder (``TMPDIR``) beside the output, removed
afterwards: a killed ``cc1`` leaves its ``cc*.s`` there, not in the user's temporary folder.
"""
from __future__ import annotations

import os
import shutil
import signal
import subprocess
from collections.abc import Sequence
from pathlib import Path

from . import interruption


class CompileError(RuntimeError):
    """The library cannot be compiled here: no C compiler on PATH, or the compiler failed.

    The message names the command and gives its error output.
    """


def compiler() -> str:
    """The C compiler to use: ``$CC``, else ``cc``."""
    return os.environ.get("CC") or "cc"


def compile_library(source: Path, output: Path, flags: Sequence[str],
                    libraries: Sequence[str] = (), cc: str | None = None) -> Path:
    """Compile ``source`` into ``output``; return ``output``.

    The command is ``cc [flags] -o output source [libraries]`` (``cc``: :func:`compiler` unless
    given; ``flags`` include ``-shared``). Raises :class:`CompileError` with the reason.
    """
    cc = cc or compiler()
    if shutil.which(cc) is None:
        raise CompileError(f"no C compiler '{cc}' on PATH (set CC)")
    output = Path(output)
    cmd = [cc, *flags, "-o", str(output), str(source), *libraries]
    with interruption.temporary_directory(prefix=".cc-", dir=output.parent) as tmp:
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                start_new_session=True, env=dict(os.environ, TMPDIR=tmp))
        try:
            _, err = proc.communicate()
        except BaseException:
            try:
                os.killpg(proc.pid, signal.SIGKILL)
            except ProcessLookupError:   # the compiler had already exited: nothing to kill
                pass
            proc.wait()
            raise
    if proc.returncode != 0:
        raise CompileError(f"'{' '.join(cmd)}' failed:\n{err.strip()}")
    return output
