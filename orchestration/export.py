"""The ``export`` subcommand: a scenario (TOML or SSP) written as an SSP archive or a TOML file.

``biplane-cosim export SCENARIO [--ssp FILE.ssp] [--toml FILE.toml] [--stop S] [--step H]
[--algorithm A] [--set inst.param=value ...] [--use inst=MODEL ...] [--step inst=S ...]
[--fmu-dir DIR]``: loads and validates ``SCENARIO``
(building missing or stale FMUs of this project), applies the overrides, then
:func:`orchestration.ssp_export.write_ssp` and/or :func:`orchestration.toml_export.write_toml`.
Exit status 0, 2 for an invalid scenario or command line, 1 when a file cannot be written.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from .cosim.messages import printable
from .cosim.overlay import read_tables
from .cosim.scenario import Overrides, ScenarioError
from .cosim.ssp import is_ssp
from .options import add_instance_options, split_steps
from .project import find_scenario


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Add the ``export`` subcommand to the CLI's subparsers."""
    p = subparsers.add_parser(
        "export", help="write a scenario as an SSP archive (.ssp) or a TOML scenario file",
        description="Load and validate a scenario (TOML, .ssp or .ssd), then write it as an SSP "
                    "1.0 archive (SystemStructure.ssd and its FMUs; docs/ssp.md) and/or as a "
                    "TOML scenario file (FMUs found only in an SSP are copied into resources/ "
                    "beside it).")
    p.add_argument("scenario", help="scenario file (.toml, .ssp, .ssd), or a shipped one's name")
    p.add_argument("--ssp", type=Path, metavar="FILE.ssp", help="write an SSP archive")
    p.add_argument("--toml", type=Path, metavar="FILE.toml", help="write a TOML scenario file")
    p.add_argument("--overwrite", action="store_true",
                   help="replace FILE.ssp / FILE.toml if they exist (never the scenario read)")
    p.add_argument("--stop", type=float, help="stop time, s (overrides the file)")
    p.add_argument("--algorithm", choices=("jacobi", "gauss-seidel"))
    p.add_argument("--set", action="append", metavar="INSTANCE.PARAM=VALUE",
                   help="set a parameter (or bind an input), repeatable; VALUE in TOML syntax")
    add_instance_options(p)
    p.add_argument("--fmu-dir", type=Path, default=None,
                   help="folder of the FMUs named by model (default fmus/build)")
    p.set_defaults(func=main)
    return p


def main(args: argparse.Namespace) -> int:
    """The ``export`` subcommand."""
    from .api import load_scenario  # deferred: loads fmpy (0.1 s), which --help skips

    if args.ssp is None and args.toml is None:
        _say("error: export: give --ssp FILE.ssp and/or --toml FILE.toml", file=sys.stderr)
        return 2
    source = find_scenario(args.scenario)
    refused = _refused_outputs(_read_files(source),
                               [t for t in (args.ssp, args.toml) if t is not None],
                               args.overwrite)
    if refused:
        _say(f"error: export: {refused}", file=sys.stderr)
        return 2
    base_step, steps = split_steps(args.step)
    overrides = Overrides(stop=args.stop, base_step=base_step, algorithm=args.algorithm,
                          set=list(args.set or []), use=list(args.use), steps=steps)
    sc = load_scenario(source, overrides, fmu_dir=args.fmu_dir)
    try:
        return _write(args, sc)
    finally:
        if sc.workdir is not None:      # an SSP's members: removed now, not by the collector
            sc.workdir.cleanup()


def _say(text: str, file: Any = None) -> None:
    print(printable(text), file=file)


def _same(a: Path, b: Path) -> bool:
    """Whether paths ``a`` and ``b`` name one file (through links, or as hard links)."""
    try:
        return a.resolve() == b.resolve() or (a.exists() and b.exists() and a.samefile(b))
    except OSError:
        return False


def _read_files(source: Path) -> list[Path]:
    """The files exporting ``source`` reads: the file, and a TOML overlay's bases."""
    if is_ssp(source):
        return [source]
    try:
        return list(read_tables(source).files)
    except ScenarioError:           # reported by the loader, with the rest
        return [source]


def _refused_outputs(sources: list[Path], targets: list[Path], overwrite: bool) -> str | None:
    """Why ``export`` must not write ``targets``, or None.

    Never a file the scenario is read from (``sources``: the file first, then its bases), nor
    one file twice; an existing file only with ``--overwrite``.
    """
    for t in targets:
        for n, source in enumerate(sources):
            if _same(t, source):
                what = f"the scenario being exported ({source})" if n == 0 else \
                    f"{source}, a base of the scenario being exported ({sources[0]})"
                return (f"{t} is {what}; writing it would replace the source: choose another "
                        f"file")
    if len(targets) == 2 and _same(*targets):
        return f"--ssp and --toml name the same file {targets[0]}"
    for t in targets:
        if (t.exists() or t.is_symlink()) and not overwrite:
            return (f"{t} exists; pass --overwrite to replace it, or choose "
                    f"another file")
    return None


def _write(args: argparse.Namespace, sc: Any) -> int:
    """Write the loaded scenario ``sc`` as ``args`` say; the exit status."""
    # deferred: the writers load lxml and fmpy (39 ms); --help writes nothing
    from .ssp_export import write_ssp
    from .toml_export import ExportError, modified_fmus, write_toml  # deferred: as above

    for w in sc.warnings:
        _say(f"warning: {w}", file=sys.stderr)
    try:
        if args.ssp is not None:
            _say(f"SSP: {write_ssp(sc, args.ssp)}")
        if args.toml is not None:
            for note in modified_fmus(sc):
                _say(f"note: {note}", file=sys.stderr)
            _say(f"TOML: {write_toml(sc, args.toml)}")
    except ExportError as e:
        _say(f"error: {e}", file=sys.stderr)
        return 2
    return 0
