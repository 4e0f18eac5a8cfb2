"""The build stamp of an FMU and its check against the code actually loaded.

All pythonfmu FMUs in one process share one interpreter and one ``sys.modules``: whichever copy of
``components`` (and of this package) was imported first is the one every FMU runs. The build
writes ``resources/build_stamp.json`` with the version and digest of the bundled ``components``
and of this support package; at instantiation :func:`check_stamp` compares them with the modules
loaded in this process and raises :class:`StampMismatch` naming the FMU and both versions.
"""
from __future__ import annotations

import importlib
import json
import pkgutil
from pathlib import Path
from typing import Any

import components
from components import tree_digest

#: File name of the stamp inside the FMU's ``resources/`` folder.
STAMP_NAME = "build_stamp.json"


class StampMismatch(RuntimeError):
    """The FMU was built from other code than the ``components`` loaded in this process."""


#: Digest of this support package, taken when it is imported: hosts may delete an FMU's
#: extracted folder while its modules stay loaded (fmpy's ``simulate_fmu`` does).
_SUPPORT_DIGEST = tree_digest(Path(__file__).resolve().parent)
_LOADED: dict[str, str] | None = None


def _import_whole_package(package: Any) -> None:
    for info in pkgutil.walk_packages(package.__path__, package.__name__ + "."):
        importlib.import_module(info.name)


def loaded_versions() -> dict[str, str]:
    """Version and digests of the ``components`` and support package loaded in this process.

    The first call imports every module of ``components`` from the folder it digests. Otherwise a
    submodule first needed by a later FMU would be looked up when the first FMU's extracted
    folder may be gone (fmpy's ``simulate_fmu`` deletes it after each run), and found elsewhere
    on ``sys.path`` (measured: an editable install supplied it from the source tree), mixing code
    of two origins behind one digest.
    """
    global _LOADED
    if _LOADED is None:
        _import_whole_package(components)
        _LOADED = {"components_version": components.__version__,
                   "components_digest": components.source_digest(),
                   "support_digest": _SUPPORT_DIGEST,
                   "components_folder": str(Path(components.__file__).resolve().parent)}
    return dict(_LOADED)


def read_stamp_file(path: Path) -> dict[str, Any]:
    """Read a stamp file; raises StampMismatch if it is missing or unreadable."""
    try:
        return json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, ValueError) as e:
        raise StampMismatch(f"cannot read the build stamp {path}: {e}") from None


def check_stamp(stamp: dict[str, Any], fmu_name: str) -> None:
    """Raise :class:`StampMismatch` unless ``stamp`` matches the code loaded in this process."""
    loaded = loaded_versions()
    bad = [k for k in ("components_version", "components_digest", "support_digest")
           if stamp.get(k) != loaded[k]]
    if not bad:
        return
    raise StampMismatch(
        f"{fmu_name}: this FMU was built from components {stamp.get('components_version')} "
        f"(digest {stamp.get('components_digest')}, support digest {stamp.get('support_digest')}, "
        f"built {stamp.get('build_time')}), but this process has already loaded components "
        f"{loaded['components_version']} (digest {loaded['components_digest']}, support digest "
        f"{loaded['support_digest']}) from {loaded['components_folder']}. "
        f"All pythonfmu FMUs in one process share one interpreter, so this FMU would run code it "
        f"was not built from. Rebuild all FMUs from one source (biplane-cosim build) or run this "
        f"FMU in a separate process.")
