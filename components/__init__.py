"""Pure-Python models of the biplane quadrotor co-simulation (no FMI in here).

Every simulation component of the paper (Dalwadi, Deb, Rathore, "Dual Observer Based Adaptive
Controller for Hybrid Drones", Drones 2023, 7, 48) lives here once, as a
:class:`~components.block.Block`:
a continuous-time system ``x' = f(t, x, u)``, ``y = g(t, x, u)`` with optional sampled (discrete)
updates. The FMUs in ``fmus/`` are thin pythonfmu wrappers over these blocks, and the in-process
reference of ``orchestration`` runs them without FMI.

This package never imports pythonfmu or fmpy.
"""
from __future__ import annotations

import hashlib
from functools import cache
from pathlib import Path

#: The project version, once: pyproject.toml reads it (setuptools dynamic attr); FMU build stamps
#: record it.
__version__ = "0.1.0"


def tree_digest(root: Path) -> str:
    """Digest of the ``*.py`` files under ``root``: SHA-256, hex, first 16 characters.

    It hashes, for each file in sorted order, its relative posix path, NUL, its contents with LF
    line ends and NUL; ``__pycache__`` is skipped.
    """
    root = Path(root).resolve()
    h = hashlib.sha256()
    for f in sorted(root.rglob("*.py")):
        if "__pycache__" in f.parts:
            continue
        h.update(f.relative_to(root).as_posix().encode())
        h.update(b"\0")
        h.update(f.read_bytes().replace(b"\r\n", b"\n"))
        h.update(b"\0")
    return h.hexdigest()[:16]


@cache
def source_digest() -> str:
    """:func:`tree_digest` of this package as loaded.

    FMUs are stamped with the digest of the ``components`` they bundle; all pythonfmu FMUs in one
    process share one interpreter and one ``sys.modules``, so an FMU compares its stamp with the
    digest of the ``components`` actually imported and refuses to run other code.
    """
    return tree_digest(Path(__file__).parent)
