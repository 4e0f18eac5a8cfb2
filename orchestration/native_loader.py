"""The FMUs' binary on Linux (``fmus/native/``), build side.

The binary has one front end per FMI version, ``biplane_fmu.c`` (FMI 2.0) and ``biplane_fmu3.c``
(FMI 3.0), each including the shared ``python_slave.c`` (Python, the slave, logging, teardown).
pythonfmu's builder writes its own library as ``binaries/linux64/<id>.so`` (and a Windows one).
The build compiles the project's binary once per FMI version with the system's C compiler
(``$CC``, else ``cc``; :mod:`orchestration.cosim.ccompile`) and rewrites each FMU so that it is
the FMU's only library:

* ``binaries/linux64/<id>.so`` (FMI 3.0: ``binaries/x86_64-linux/<id>.so``): the binary, which
  calls the Python slave in ``resources/``;
* ``biplane_loader.cfg`` beside it: ``key=value`` lines, the libpython and prefix of the
  interpreter that built the FMU (one of the places the binary looks for a Python);
* pythonfmu's libraries (``linux64`` and ``win64``) are left out.

The design and the measurements are in ``docs/fmu-loader.md``.
"""
from __future__ import annotations

import hashlib
import os
import sys
import sysconfig
import zipfile
from pathlib import Path

from .cosim.ccompile import CompileError, compile_library

NATIVE_DIR = Path(__file__).resolve().parent.parent / "fmus" / "native"
#: The binary's front end for each FMI version (the file compiled).
SOURCES = {2: NATIVE_DIR / "biplane_fmu.c", 3: NATIVE_DIR / "biplane_fmu3.c"}
#: The FMI 2.0 binary's source.
SOURCE = SOURCES[2]
#: What every front end includes.
COMMON_SOURCE = NATIVE_DIR / "python_slave.c"
#: Sources a front end ``#include`` s besides the shared part (FMI 3.0: its Model Exchange).
INCLUDED = {2: (), 3: (NATIVE_DIR / "model_exchange3.c",)}
CONFIG_NAME = "biplane_loader.cfg"
PLATFORM_DIR = "binaries/linux64"
#: The binary's folder in an FMU of each FMI version (FMI 3.0 names platforms by tuple).
PLATFORM_DIRS = {2: PLATFORM_DIR, 3: "binaries/x86_64-linux"}
FLAGS = ["-std=c11", "-O2", "-fPIC", "-shared", "-fvisibility=hidden", "-Wall", "-Wextra",
         "-Wno-format-truncation"]


class LoaderUnavailable(RuntimeError):
    """The binary cannot be compiled here (not Linux, no C compiler, or the compiler failed)."""


def source_digest(fmi: int = 2) -> str:
    """Digest of the binary's sources for FMI version ``fmi`` (part of the FMU's build stamp).

    Its front end, the shared ``python_slave.c`` and what the front end includes besides.
    """
    h = hashlib.sha256()
    for path in (SOURCES[fmi], COMMON_SOURCE, *INCLUDED[fmi]):
        h.update(path.read_bytes().replace(b"\r\n", b"\n"))
    return h.hexdigest()[:16]


def compile_loader(out_dir: Path, fmi: int = 2) -> Path:
    """Compile the binary for FMI version ``fmi`` into ``out_dir``.

    By :func:`orchestration.cosim.ccompile.compile_library`: the compiler is killed and waited for
    on an interruption, so nothing writes into ``out_dir`` while its owner removes it. Raises
    LoaderUnavailable with the reason.
    """
    if not sys.platform.startswith("linux"):
        raise LoaderUnavailable(f"the FMUs' binary is built on Linux only (this is "
                                f"{sys.platform})")
    try:
        return compile_library(SOURCES[fmi], Path(out_dir) / f"biplane_fmu{fmi}.so", FLAGS,
                               ["-ldl", "-lpthread"])
    except CompileError as e:
        raise LoaderUnavailable(str(e)) from e


def libpython() -> str:
    """The shared libpython of this interpreter ('' for a statically linked Python)."""
    libdir = sysconfig.get_config_var("LIBDIR") or ""
    multiarch = sysconfig.get_config_var("MULTIARCH") or ""
    for name in (sysconfig.get_config_var("INSTSONAME"), sysconfig.get_config_var("LDLIBRARY")):
        if not name or ".so" not in name:
            continue
        for folder in (libdir, os.path.join(libdir, multiarch), f"/usr/lib/{multiarch}"):
            path = os.path.join(folder, name)
            if os.path.isfile(path):
                return os.path.realpath(path)
    return ""


def config_text() -> str:
    """The binary's configuration for FMUs built by this interpreter."""
    lines = {"libpython": libpython(),
             "python_home": sys.base_prefix,
             "python_version": f"{sys.version_info.major}.{sys.version_info.minor}"}
    return "".join(f"{k}={v}\n" for k, v in lines.items())


def install(fmu: Path, binary: Path, fmi: int = 2,
            replace: dict[str, bytes] | None = None) -> None:
    """Rewrite the FMU file ``fmu``: ``binary`` as its one library, pythonfmu's left out.

    For ``fmi`` 3 the library goes to the FMI 3.0 platform folder. ``replace`` maps archive
    names to new contents (the FMI 3.0 model description, say).
    """
    fmu = Path(fmu)
    target_dir = PLATFORM_DIRS[fmi]
    replace = replace or {}
    tmp = fmu.with_suffix(".loader.tmp")
    with zipfile.ZipFile(fmu) as src, zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as dst:
        libraries = [n for n in src.namelist()
                     if n.startswith(PLATFORM_DIR + "/") and n.endswith(".so")]
        if len(libraries) != 1:
            raise LoaderUnavailable(f"{fmu}: expected one library in {PLATFORM_DIR}/, found "
                                    f"{libraries}")
        for item in src.infolist():
            if item.filename == libraries[0]:
                dst.writestr(f"{target_dir}/{CONFIG_NAME}", config_text())
                dst.write(binary, f"{target_dir}/{item.filename[len(PLATFORM_DIR) + 1:]}")
            elif item.filename in replace:
                dst.writestr(item, replace[item.filename])
            elif not item.filename.startswith("binaries/"):
                dst.writestr(item, src.read(item.filename))
    os.replace(tmp, fmu)
