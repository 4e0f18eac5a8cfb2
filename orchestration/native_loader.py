"""The FMUs' binary on Linux (``fmus/native/biplane_fmu.c``), build side.

pythonfmu's builder writes its own library as ``binaries/linux64/<id>.so`` (and a Windows one).
The build compiles the project's binary once with the system's C compiler (``$CC``, else ``cc``;
:mod:`orchestration.cosim.ccompile`) and rewrites each FMU so that it is the FMU's only library:

* ``binaries/linux64/<id>.so``: the binary, which calls the Python slave in ``resources/``;
* ``binaries/linux64/biplane_loader.cfg``: ``key=value`` lines, the libpython and prefix of the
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

#: The binary's source.
SOURCE = Path(__file__).resolve().parent.parent / "fmus" / "native" / "biplane_fmu.c"
CONFIG_NAME = "biplane_loader.cfg"
PLATFORM_DIR = "binaries/linux64"
FLAGS = ["-std=c11", "-O2", "-fPIC", "-shared", "-fvisibility=hidden", "-Wall", "-Wextra",
         "-Wno-format-truncation"]


class LoaderUnavailable(RuntimeError):
    """The binary cannot be compiled here (not Linux, no C compiler, or the compiler failed)."""


def source_digest() -> str:
    """Digest of the binary's source (part of the FMU's build stamp)."""
    return hashlib.sha256(SOURCE.read_bytes().replace(b"\r\n", b"\n")).hexdigest()[:16]


def compile_loader(out_dir: Path) -> Path:
    """Compile the binary into ``out_dir``; raises LoaderUnavailable with the reason.

    By :func:`orchestration.cosim.ccompile.compile_library`: the compiler is killed and waited for
    on an interruption, so nothing writes into ``out_dir`` while its owner removes it.
    """
    if not sys.platform.startswith("linux"):
        raise LoaderUnavailable(f"the FMUs' binary is built on Linux only (this is "
                                f"{sys.platform})")
    try:
        return compile_library(SOURCE, Path(out_dir) / "biplane_fmu.so", FLAGS,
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


def install(fmu: Path, binary: Path) -> None:
    """Rewrite the FMU file ``fmu``: ``binary`` as its one library, pythonfmu's left out."""
    fmu = Path(fmu)
    tmp = fmu.with_suffix(".loader.tmp")
    with zipfile.ZipFile(fmu) as src, zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as dst:
        libraries = [n for n in src.namelist()
                     if n.startswith(PLATFORM_DIR + "/") and n.endswith(".so")]
        if len(libraries) != 1:
            raise LoaderUnavailable(f"{fmu}: expected one library in {PLATFORM_DIR}/, found "
                                    f"{libraries}")
        for item in src.infolist():
            if item.filename == libraries[0]:
                dst.writestr(f"{PLATFORM_DIR}/{CONFIG_NAME}", config_text())
                dst.write(binary, item.filename)
            elif not item.filename.startswith("binaries/"):
                dst.writestr(item, src.read(item.filename))
    os.replace(tmp, fmu)
