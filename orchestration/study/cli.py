"""``biplane-cosim sweep``: a parameter sweep or Monte Carlo study, locally or on Dask.

::

    biplane-cosim sweep SCENARIO --vary INSTANCE.PARAMETER=V1,V2,... [--vary ...] [--zip]
                        [--vary INSTANCE=MODEL1,MODEL2,...] [--use I=MODEL] [--step I=S]
                        [--seeds 1-10] [--seed-parameter wind.seed] [--stop S] [--out DIR]
                        [--workers N | --scheduler tcp://HOST:PORT] [--backend fmu|inprocess]
                        [--set I.P=V ...] [--retry-failed] [--keep-traces] [--quiet]
    biplane-cosim sweep STUDY.toml [--seeds ...] [--stop S] [--out DIR] [...]

Values: ``V1,V2,...``, ``A:B:N`` (N linearly spaced), ``log:A:B:N`` (log-spaced);
``--vary controller=BiplaneBSC,BiplaneHC`` varies an instance's model (as ``--use`` does).
Exit status 0 when every run is ok, 1 when a run failed, 2 for a bad study (values out of range,
unknown parameters, a scenario changed since the table in ``--out`` was made), 130 on Ctrl-C
(143 on SIGTERM).

Public API: :func:`add_parser` (adds ``sweep`` to the CLI's subparsers), :func:`main`.
"""
from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

from ..cosim.messages import printable
from ..cosim.scenario import ScenarioError
from ..options import add_instance_options, split_steps
from ..project import find_scenario
from .spec import StudyError, from_args, is_study_file, load_study, parse_seeds


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The options of ``biplane-cosim sweep``."""
    p.add_argument("study", type=Path, help="a scenario file (with --vary) or a study file")
    p.add_argument("--vary", action="append", default=[], metavar="INSTANCE.PARAMETER=VALUES",
                   help="values of one parameter: V1,V2,... or A:B:N (linear) or log:A:B:N; "
                        "INSTANCE=MODEL1,MODEL2,...: the instance's model; several --vary make "
                        "a grid")
    p.add_argument("--zip", action="store_true",
                   help="pair the --vary values (all of the same length) instead of a grid")
    p.add_argument("--seeds", default=None,
                   help="seeds: 1-10, 1,3,7 or a count N (1..N); each sets --seed-parameter")
    p.add_argument("--seed-parameter", default=None,
                   help="the parameter a seed sets (default wind.seed)")
    p.add_argument("--stop", type=float, default=None, help="stop time of every run, s")
    p.add_argument("--set", action="append", default=[], metavar="INSTANCE.PARAMETER=VALUE",
                   help="a fixed setting of every run")
    add_instance_options(p, base_step=False)
    p.add_argument("--out", type=Path, default=None,
                   help="study folder (default results/studies/NAME)")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, default=None,
                       help="local worker processes (default: the number of cores)")
    where.add_argument("--scheduler", default=None, metavar="tcp://HOST:PORT",
                       help="run on the workers of this Dask scheduler (one thread each)")
    p.add_argument("--allow-threads", action="store_true",
                   help="with --scheduler: accept workers with several threads (warn only)")
    p.add_argument("--backend", choices=("fmu", "inprocess"), default=None,
                   help="FMUs through FMI (default) or the components in-process")
    p.add_argument("--fmu-dir", type=Path, default=None,
                   help="folder of the FMUs (default fmus/build; with --scheduler a folder on "
                        "the workers)")
    p.add_argument("--retry-failed", action="store_true", help="rerun the runs that failed")
    p.add_argument("--keep-traces", action="store_true",
                   help="keep each run's results.csv and metadata.json in DIR/runs/")
    p.add_argument("--metrics", nargs="+", default=None,
                   help="metric keys of the table and summary (default: the paper study's)")
    p.add_argument("--quiet", action="store_true", help="no progress bar or lines")


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Add the ``sweep`` subcommand to the CLI's subparsers (its func is :func:`main`)."""
    p = subparsers.add_parser("sweep", help="a parameter sweep / Monte Carlo study over many "
                              "runs, locally or on a Dask cluster (resumable)")
    add_arguments(p)
    p.set_defaults(func=main)
    return p


def _study_path(args: argparse.Namespace) -> Path:
    """The study or scenario file of the command line: a path or a shipped one's name."""
    try:
        return find_scenario(args.study)
    except ScenarioError as e:
        raise StudyError(f"sweep: {e}") from None


def _instance_changes(args: argparse.Namespace) -> tuple[list[str], list[str]]:
    """``--use`` and ``--step`` (only ``INSTANCE=S``: a sweep keeps the scenarios' base step)."""
    base, steps = split_steps(args.step)
    if base is not None:
        raise StudyError(f"sweep: --step {base:g}: a sweep keeps each scenario's base step; "
                         f"give an instance's communication step as --step INSTANCE=S")
    return list(args.use), steps


def spec_from_args(args: argparse.Namespace) -> Any:
    """The study of a command line."""
    study = _study_path(args)
    use, steps = _instance_changes(args)
    if is_study_file(study):
        if args.vary or args.zip:
            raise StudyError(f"{args.study} is a study file: put the values in its [[vary]] "
                             f"tables (--vary and --zip are for a scenario file)")
        spec = load_study(study)
        changes: dict[str, Any] = {"use": spec.use + tuple(use),
                                   "steps": spec.steps + tuple(steps)}
        if args.seeds is not None:
            try:
                changes["seeds"] = parse_seeds(args.seeds)
            except ValueError as e:
                raise StudyError(f"--{e}") from None
        if args.seed_parameter:
            changes["seed_parameter"] = args.seed_parameter
        if args.stop is not None:
            changes["stop"] = args.stop
        if args.set:
            changes["set"] = tuple(spec.set) + tuple(args.set)
        if args.metrics:
            changes["metrics"] = tuple(args.metrics)
        return replace(spec, **changes)
    if not args.vary and args.seeds is None:
        raise StudyError("sweep: give --vary INSTANCE.PARAMETER=V1,V2,... and/or --seeds, or "
                         "a study file")
    kw: dict[str, Any] = {}
    if args.seed_parameter:
        kw["seed_parameter"] = args.seed_parameter
    return from_args(study, args.vary, zip_values=args.zip, seeds=args.seeds,
                     stop=args.stop, set_=args.set, metrics=args.metrics, use=use, steps=steps,
                     **kw)


def main(args: argparse.Namespace | Sequence[str] | None = None) -> int:
    """The ``sweep`` subcommand."""
    # deferred: the engine loads the API and fmpy (0.1 s); --help runs no study
    from .engine import StudyInterrupted, run_study

    if args is None or not isinstance(args, argparse.Namespace):
        ap = argparse.ArgumentParser(prog="biplane-cosim sweep")
        add_arguments(ap)
        args = ap.parse_args(args)
    log = None if args.quiet else (lambda s: print(printable(s), file=sys.stderr, flush=True))
    try:
        spec = spec_from_args(args)
        out = args.out or Path("results") / "studies" / Path(args.study).stem
        res = run_study(spec, out, workers=args.workers, scheduler=args.scheduler,
                        backend=args.backend, fmu_dir=args.fmu_dir,
                        retry_failed=args.retry_failed, keep_traces=args.keep_traces,
                        allow_threads=args.allow_threads, progress=not args.quiet, log=log)
    except StudyError as e:
        print(printable(f"error: {e}"), file=sys.stderr)
        return 2
    except StudyInterrupted as e:
        print(printable(str(e)), file=sys.stderr)
        return 143 if e.sigterm else 130
    print(printable(f"Study: {res.out / 'runs.csv'}, {res.out / 'summary.md'} "
                    f"({len(res.plan.runs)} runs, {res.ran} run now, {res.n_failed} failed)"))
    return 1 if res.n_failed else 0
