"""The native loader of the FMUs on Linux (``fmus/native/biplane_fmu_loader.c``), build side.

pythonfmu writes its own library as ``binaries/linux64/<id>.so``. The build compiles the loader
once with the system's C compiler (``$CC``, else ``cc``; :mod:`orchestration.ccompile`) and
rewrites each FMU:

* ``binaries/linux64/<id>.so``: the loader (what every host loads);
* ``binaries/linux64/pythonfmu-export.so``: pythonfmu's library, loaded by the loader;
* ``binaries/linux64/biplane_loader.cfg``: ``key=value`` lines, the libpython and Python prefix of
  the interpreter that built the FMU, and the digest of pythonfmu's library (its cache name).

Without a compiler, or when it fails, the FMU keeps pythonfmu's library as ``<id>.so`` and the
build says why (such an FMU needs ``LD_PRELOAD`` of libpython in a non-Python host). The design
and the measurements are in ``docs/fmu-loader.md``.
"""
from __future__ import annotations

import hashlib
import os
import sys
import sysconfig
import zipfile
from pathlib import Path

from .ccompile import CompileError, compile_library

#: The loader's source.
SOURCE = Path(__file__).resolve().parent.parent / "fmus" / "native" / "biplane_fmu_loader.c"
#: Where pythonfmu's own library goes inside the FMU, beside the loader.
PYTHONFMU_NAME = "pythonfmu-export.so"
CONFIG_NAME = "biplane_loader.cfg"
PLATFORM_DIR = "binaries/linux64"
FLAGS = ["-std=c11", "-O2", "-fPIC", "-shared", "-fvisibility=hidden", "-Wall", "-Wextra",
         "-Wno-format-truncation"]


class LoaderUnavailable(RuntimeError):
    """The loader cannot be compiled here (no C compiler, or the compiler failed)."""


def source_digest() -> str:
    """Digest of the loader's source (part of the FMU's build stamp)."""
    return hashlib.sha256(SOURCE.read_bytes().replace(b"\r\n", b"\n")).hexdigest()[:16]


def compile_loader(out_dir: Path) -> Path:
    """Compile the loader into ``out_dir`` (:func:`orchestration.ccompile.compile_library`: the
    compiler killed and waited for on an interruption, so nothing writes into ``out_dir`` while
    its owner removes it); raises LoaderUnavailable with the reason."""
    if not sys.platform.startswith("linux"):
        raise LoaderUnavailable(f"the native loader is built on Linux only (this is "
                                f"{sys.platform})")
    try:
        return compile_library(SOURCE, Path(out_dir) / "biplane_fmu_loader.so", FLAGS,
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


def config_text(pythonfmu_library: bytes) -> str:
    """The loader's configuration for FMUs built by this interpreter."""
    lines = {"libpython": libpython(),
             "python_home": sys.base_prefix,
             "python_version": f"{sys.version_info.major}.{sys.version_info.minor}",
             "pythonfmu": PYTHONFMU_NAME,
             "pythonfmu_digest": hashlib.sha256(pythonfmu_library).hexdigest()[:16]}
    return "".join(f"{k}={v}\n" for k, v in lines.items())


def install(fmu: Path, loader: Path) -> None:
    """Rewrite the FMU file ``fmu``: the loader as ``<id>.so``, pythonfmu's library beside it."""
    fmu = Path(fmu)
    tmp = fmu.with_suffix(".loader.tmp")
    with zipfile.ZipFile(fmu) as src, zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as dst:
        libraries = [n for n in src.namelist()
                     if n.startswith(PLATFORM_DIR + "/") and n.endswith(".so")]
        if len(libraries) != 1:
            raise LoaderUnavailable(f"{fmu}: expected one library in {PLATFORM_DIR}/, found "
                                    f"{libraries}")
        for item in src.infolist():
            data = src.read(item.filename)
            if item.filename == libraries[0]:
                dst.writestr(f"{PLATFORM_DIR}/{PYTHONFMU_NAME}", data)
                dst.writestr(f"{PLATFORM_DIR}/{CONFIG_NAME}", config_text(data))
                dst.write(loader, item.filename)
            else:
                dst.writestr(item, data)
    os.replace(tmp, fmu)
