"""The ``biplane-cosim`` command line (also ``python -m orchestration``).

Each subcommand maps its arguments onto one library call:

- ``build [--out DIR] [--models M ...] [--fmi 2|3|2,3]``: :func:`orchestration.build.build_fmus`;
- ``run SCENARIO [--out DIR] [--stop S] [--step H] [--algorithm A] [--set inst.param=value ...]
  [--backend fmu|inprocess] [--fmu-dir DIR] [--quiet] [--no-plots] [--stats]``: load (building
  missing or stale FMUs), :class:`orchestration.cosim.master.Master`, then
  :func:`orchestration.plots.plot_results`; ``--stats`` times every call and prints the run
  statistics (:func:`orchestration.cosim.run_statistics.format_statistics`); it ends with how
  well the run flew (:mod:`orchestration.metrics.flight`, also into ``metadata.json``);
- ``plot RESULTS``: :func:`orchestration.plots.plot_results`;
- ``validate SCENARIO [...]``: :func:`orchestration.cosim.files.load_scenario` (nothing is built or
  run: an FMU named by model that is not built is reported, with ``biplane-cosim build``);
- ``inspect FMU``: the variables, units and start values of an FMU (a path or a model name);
  ``inspect SCENARIO.toml``: the scenario as the loader reads it, an overlay with its bases
  merged (:func:`orchestration.cosim.overlay.read_tables`; nothing is checked: ``validate`` checks);
  ``inspect RESULTS_DIR``: a results folder's metadata (scenario, status, timing, instances)
  and run statistics (:func:`orchestration.cosim.run_statistics.describe_results`), and how well
  it flew.

``SCENARIO`` is a path, or the name of a scenario shipped in ``orchestration/scenarios/``
(``default``, ``paper/bsc_do``: :func:`orchestration.project.find_scenario`, with the nearest
names for one that is neither). ``--use INSTANCE=MODEL`` and ``--step INSTANCE=S`` change an
instance's model and communication step (``run``, ``validate``, ``export``, ``sweep``;
:mod:`orchestration.options`). Exit status: 0 on success, 1 when a run or build fails, a file
cannot be written or a results file cannot be read, 2 for an invalid, missing or unreadable
scenario, an invalid FMU or command line (a results folder holding an earlier run's results
without ``--overwrite`` included), 128 + N after signal N (130 after Ctrl-C, 143 after SIGTERM,
129 after SIGHUP; :data:`orchestration.cosim.interruption.STOP_SIGNALS`), 141 (quietly) when the
reader of stdout went away.
Every error is one message on stderr, never a traceback (``--debug`` adds it).
"""
from __future__ import annotations

import argparse
import errno
import json
import os
import signal
import sys
import threading
import traceback
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from .build import BuildError, main_build, parse_fmi_versions, read_stamp
from .cosim import archives, interruption
from .cosim.interface import InterfaceError, fmu_interface
from .cosim.messages import printable, short
from .cosim.results import read_results
from .cosim.results_folder import (
    METADATA_NAME,
    FolderInUse,
    OutputError,
    ResultsExist,
    ResultsMissing,
    folder_holder,
    previous_results,
)
from .cosim.run_statistics import describe_results, format_statistics
from .cosim.scenario import Overrides, ScenarioError
from .export import add_parser as add_export_parser
from .options import add_instance_options, split_steps
from .paper.runner import add_parser as add_paper_parser
from .project import ProjectResolver, find_scenario, scenario_file
from .study.cli import add_parser as add_sweep_parser

DEFAULT_RESULTS = Path("results")


def _overrides(args: argparse.Namespace) -> Any:
    base_step, steps = split_steps(args.step)
    return Overrides(stop=args.stop, base_step=base_step, algorithm=args.algorithm,
                     set=list(args.set or []), force=args.force, use=list(args.use),
                     steps=steps)



def _say(*parts: Any, file: Any = None, end: str = "\n", flush: bool = False) -> None:
    """``print``, with the control characters of the text escaped (a title, a name or a path from
    a file must not move the terminal's cursor: :func:`orchestration.cosim.messages.printable`)."""
    print(printable(" ".join(str(p) for p in parts)), file=file, end=end, flush=flush)


#: The scenarios a command loaded: their temporary folders (an SSP's) removed when it ends.
_loaded: list[Any] = []


def _load(args: argparse.Namespace, build: bool = True) -> Any:
    """Load the scenario with this project's resolver (``--fmu-dir``); ``build``: build the
    missing or stale FMUs it names by model (``run``), or report a missing one (``validate``)."""
    from .api import load_scenario  # deferred: loads fmpy (0.1 s), which --help skips
    sc = load_scenario(find_scenario(args.scenario), _overrides(args),
                       resolver=ProjectResolver(args.fmu_dir, getattr(args, "trust_modified",
                                                                      False),
                                                fmi=getattr(args, "fmi", 2)), build=build,
                       backend=args.backend)
    _loaded.append(sc)
    return sc


def _release() -> None:
    """Remove the temporary folders of the scenarios loaded (not left to the garbage collector,
    which warns: ``ResourceWarning: Implicitly cleaning up``)."""
    while _loaded:
        workdir = _loaded.pop().workdir
        if workdir is not None:
            workdir.cleanup()


def _print_warnings(sc_or_err: Any, quiet: bool) -> None:
    if quiet:
        return
    for w in getattr(sc_or_err, "warnings", []):
        _say(f"warning: {w}", file=sys.stderr)


def _warning_line(w: str) -> str:
    """A warning as printed; a folded count (``"and 7 more warnings ..."``) under the one
    before it."""
    return f"  {w}" if w.startswith("and ") else f"warning: {w}"


# -- subcommands ----------------------------------------------------------------------------------
def _fmi_versions(text: str) -> list[int]:
    """``--fmi 2|3|2,3``: the versions, or an argparse error (exit status 2)."""
    try:
        return parse_fmi_versions(text)
    except BuildError as e:
        raise argparse.ArgumentTypeError(str(e)) from None


def cmd_build(args: argparse.Namespace) -> int:
    return main_build(args)


def _check_out_folder(out: Path, overwrite: bool) -> None:
    """Refuse a results folder in use, or holding earlier results without ``--overwrite``: said
    before loading (which may build FMUs); the writer checks again under its lock."""
    holder = folder_holder(out) if out.is_dir() else None
    if holder is not None:
        raise FolderInUse(errno.EBUSY, f"{out} is in use by another run (pid {holder.get('pid')}, "
                              f"started {holder.get('started')}); wait for it to end or choose "
                              f"another --out")
    if not overwrite and out.is_dir() and previous_results(out) is not None:
        raise ResultsExist(errno.EEXIST, f"{out} holds the results of an earlier run; pass "
                                         f"--overwrite to replace them, or choose another --out")


def cmd_run(args: argparse.Namespace) -> int:
    # deferred: loads fmpy (64 ms), which --help skips
    from .cosim.master import Master, RunInterrupted, RunSummary, SimulationError, VersionMismatch
    from .cosim.observers import CsvRecorder  # deferred: loads fmpy (40 ms), which --help skips
    from .plots import plot_results  # deferred: plots, metrics (35 ms): --help skips them

    out = Path(args.out) if args.out else DEFAULT_RESULTS / find_scenario(args.scenario).stem
    _check_out_folder(out, args.overwrite)
    sc = _load(args)
    _print_warnings(sc, args.quiet)
    bar = None
    progress: Callable[[int, int], None] | None = None
    if not args.quiet:
        from tqdm import tqdm  # deferred: tqdm (20 ms); only a run shows progress
        name = printable(find_scenario(args.scenario).stem, lines=False)
        bar = shown = tqdm(total=sc.simulation.n_steps, unit="step", unit_scale=True,
                           mininterval=0.5, desc=name, file=sys.stderr)

        def progress(done: int, total: int) -> None:
            shown.update(done - shown.n)
    master = Master(sc, [CsvRecorder(out, overwrite=args.overwrite)], progress=progress,
                    time_calls=args.stats)
    failed: SimulationError | None = None
    summary: RunSummary | None
    try:
        summary = master.run()
    except SimulationError as e:
        failed = e
        summary = e.summary
    except RunInterrupted as e:
        if bar is not None:
            bar.close()
            bar = None
        whole = e.summary.steps == sc.simulation.n_steps      # in the clean-up after them
        where = (f"the results in {out} (results.csv, metadata.json); no figures drawn" if whole
                 else f"partial results in {out} (results.csv, metadata.json)")
        _say(f"interrupted by {e.signal_name} at t = {e.time:.9g} s ({e.summary.steps} of "
              f"{sc.simulation.n_steps} base steps{', in the clean-up' if whole else ''}): "
              f"{where}", file=sys.stderr)
        return e.exit_status
    except VersionMismatch as e:
        _say(f"error: {e}", file=sys.stderr)
        return 1
    finally:
        if bar is not None:
            bar.close()
    if failed is not None:
        _say(f"error: the run stopped: {failed}", file=sys.stderr)
    csv = out / "results.csv"
    results, flown = _flight_metrics(out)
    plots = []
    if not args.no_plots and results is not None:
        try:
            plots = plot_results(results)
        except Exception as e:   # a failed figure must not hide the run's outcome
            _say(f"warning: plotting failed: {type(e).__name__}: {e}", file=sys.stderr)
    if summary is not None:
        _report(args, sc, summary, csv, plots, failed is not None)
        _print_flight_metrics(flown, failed is not None)
    if failed is not None and failed.status == "Fatal":
        # A pythonfmu instance that returned Fatal has released its Python objects while the
        # shared library still refers to them; tearing the interpreter down can then corrupt the
        # heap (seen: "corrupted double-linked list", SIGABRT). Everything is written and
        # flushed by now, so leave without the teardown.
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(1)
    return 1 if failed is not None else 0


def _flight_metrics(out: Path) -> tuple[Any, dict[str, Any] | None]:
    """The run's results read back and how well it flew (also into its ``metadata.json``).

    A problem is a warning: it must not hide the run's outcome.
    """
    from .api import add_metrics  # deferred: loads fmpy (0.1 s), which --help skips

    if not (out / "results.csv").is_file():     # the run stopped before its first row
        return None, None
    try:
        results = read_results(out)
    except Exception as e:      # noqa: BLE001 - the run's own message says what went wrong
        _say(f"warning: cannot read the results back: {e}", file=sys.stderr)
        return None, None
    try:
        return results, add_metrics(results, out)
    except Exception as e:      # noqa: BLE001
        _say(f"warning: the metrics were not computed: {type(e).__name__}: {e}",
              file=sys.stderr)
        return results, None


def _print_flight_metrics(flown: dict[str, Any] | None, failed: bool) -> None:
    # deferred: the metrics (37 ms), which --help skips
    from .metrics.flight import format_flight_metrics

    for line in format_flight_metrics(flown, failed):
        _say(line)


def _report(args: argparse.Namespace, sc: Any, summary: Any, csv: Path, plots: list[Path],
            failed: bool) -> None:
    """Where a run's results are, its timing and (``--stats``) its run statistics."""
    _say(f"Results: {csv}{' (rows up to the failure)' if failed else ''}")
    _say(f"Metadata: {csv.parent / 'metadata.json'}")
    if plots:
        _say("Plots: " + ", ".join(str(p) for p in plots))
    if not args.quiet:
        _say(f"{summary.steps} base steps in {summary.loop_time:.2f} s "
              f"({summary.steps_per_second:.0f} steps/s), wall time {summary.wall_time:.2f} s",
              file=sys.stderr)
    if args.stats and summary.statistics is not None:
        _say(format_statistics(summary.statistics,
                                {n: i.model_name for n, i in sc.instances.items()}))


def cmd_validate(args: argparse.Namespace) -> int:
    from .cosim.master import Master  # deferred: loads fmpy (64 ms), which --help skips

    sc = _load(args, build=False)      # validate never builds: a missing FMU is a problem
    for w in sc.warnings:
        _say(f"warning: {w}")
    sim = sc.simulation
    master = Master(sc)   # lays out the run (nothing is instantiated)
    _say(f"{sc.path}: OK: {len(sc.instances)} instances, {len(sc.connections)} connections, "
          f"{len(sc.timetables)} time tables, {len(sc.recording.signals)} recorded signals")
    _say(f"  {short(sim.start)} s to {short(sim.stop)} s, base step {short(sim.base_step)} s "
          f"({sim.n_steps} steps), {sim.algorithm}, order: {' -> '.join(master.order)}")
    for inst in sc.instances.values():
        where = inst.path if inst.path is not None else "(in-process)"
        _say(f"  {inst.name}: {inst.model_name}, step {short(inst.step)} s, {where}")
    for note in master.notes:
        _say(f"  note: {note}")
    return 0


def cmd_plot(args: argparse.Namespace) -> int:
    from .plots import plot_results  # deferred: plots, metrics (35 ms): --help skips them

    files = plot_results(args.results)
    if not files:
        _say(f"{args.results}: no figure: none of the signals the plots need was recorded",
              file=sys.stderr)
        return 1
    for f in files:
        _say(f)
    return 0


def cmd_inspect(args: argparse.Namespace) -> int:
    path = Path(args.fmu)
    if path.is_file() and path.suffix.lower() in (".ssp", ".ssd"):
        # deferred: the SSP reader (11 ms); only for an SSP file
        from .cosim.ssp_import import inspect_ssp
        return inspect_ssp(path)
    toml = scenario_file(args.fmu)
    if toml.is_file() and toml.suffix.lower() == ".toml":
        # deferred: the TOML overlay reader (2 ms); only inspect of a TOML file
        from .cosim.overlay import read_tables
        tables = read_tables(toml)
        _say(tables.merged_text, end="")
        for p in tables.problems:
            _say(f"problem: {p}", file=sys.stderr)
        return 2 if tables.problems else 0
    if (path.is_dir() and (path / METADATA_NAME).is_file()) or \
            (path.is_file() and path.name == METADATA_NAME):
        _say(describe_results(path))
        _print_flight_metrics(_recorded_metrics(path), False)
        return 0
    if not path.is_file():
        resolver = ProjectResolver(args.fmu_dir)
        models = resolver.models()
        if args.fmu in models:
            path = resolver.fmus([args.fmu], build=True)[0][args.fmu]
        else:
            candidate = resolver.find_fmu(args.fmu)
            if candidate is None:
                folder = (f"; a folder without {METADATA_NAME}, so not a results folder "
                          f"either" if path.is_dir() else "")
                _say(f"error: {args.fmu} is neither an FMU file nor a model name "
                      f"({', '.join(models)}){folder}", file=sys.stderr)
                return 2
            path = candidate
    iface = fmu_interface(path)
    _say(f"{iface.model_name}  ({path})")
    _say(f"  FMI {iface.fmi_version} co-simulation, GUID {iface.guid}, version "
          f"{iface.version or '-'}, generated by {iface.generation_tool or '-'}")
    try:
        stamp = read_stamp(path)
        _say(f"  built from components {stamp.get('components_version')} (digest "
              f"{stamp.get('components_digest')}) at {stamp.get('build_time')}")
    except BuildError:
        pass
    groups = (("inputs", ("input",)), ("outputs", ("output",)),
              ("parameters", ("parameter", "calculatedParameter")),
              ("other", ("local", "independent")))
    for title, causalities in groups:
        vs = iface.of_causality(*causalities)
        if not vs:
            continue
        _say(f"\n{title}:")
        width = max(len(v.name) for v in vs)
        for v in vs:
            start = "" if v.start is None else repr(v.start)
            dep = ""
            if v.causality == "output" and iface.depends.get(v.name) == frozenset():
                dep = "  (no direct feedthrough)"
            _say(f"  {v.name:<{width}}  {v.type:<8} {v.unit or '-':<8} start {start or '-':<10} "
                  f"{v.description}{dep}")
    return 0


def _recorded_metrics(path: Path) -> dict[str, Any] | None:
    """How well the run in a results folder flew, None if that cannot be said.

    As its ``metadata.json`` keeps it, else computed from its ``results.csv`` (a folder of an
    earlier version).
    """
    from .metrics.flight import flight_metrics  # deferred: the metrics (37 ms), which --help skips

    folder = path if path.is_dir() else path.parent
    try:
        meta = json.loads((folder / "metadata.json").read_text(encoding="utf-8"))
        if isinstance(meta, dict) and isinstance(meta.get("metrics"), dict):
            return meta["metrics"]
        return flight_metrics(read_results(folder))
    except Exception:           # noqa: BLE001 - inspect shows what there is
        return None


# -- parser ---------------------------------------------------------------------------------------
def _debug_option(p: argparse.ArgumentParser) -> None:
    # on the main parser and on every subcommand (SUPPRESS: a subcommand's default does not
    # reset a --debug given before it)
    p.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                   help="show the traceback of an error")


def _archive_options(p: argparse.ArgumentParser) -> None:
    # on the main parser and on every subcommand, as --debug
    from .cosim.archives import DEFAULT_MAX_BYTES, DEFAULT_MAX_ENTRIES, parse_size, size_text
    p.add_argument("--max-extract", type=parse_size, metavar="SIZE", default=argparse.SUPPRESS,
                   help=f"most bytes extracted from one archive, SSP or FMU (default "
                        f"{size_text(DEFAULT_MAX_BYTES).replace(' ', '')}; K, M, G suffixes)")
    p.add_argument("--max-entries", type=int, metavar="N", default=argparse.SUPPRESS,
                   help=f"most entries an archive may have (default {DEFAULT_MAX_ENTRIES})")
    p.add_argument("--allow-outside-sources", action="store_true", default=argparse.SUPPRESS,
                   help="let an SSP archive name FMUs and files outside itself (file: URIs)")


def _set_archive_policy(args: argparse.Namespace) -> Any:
    """The process's archive policy from the options; returns the one before."""
    default = archives.ArchivePolicy()
    return archives.set_policy(archives.ArchivePolicy(
        max_bytes=getattr(args, "max_extract", default.max_bytes),
        max_entries=getattr(args, "max_entries", default.max_entries),
        allow_outside=getattr(args, "allow_outside_sources", False)))


def _scenario_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("scenario", help="scenario file, or the name of a shipped one (default)")
    p.add_argument("--stop", type=float, help="stop time, s (overrides the file)")
    p.add_argument("--algorithm", choices=("jacobi", "gauss-seidel"))
    p.add_argument("--set", action="append", metavar="INSTANCE.PARAM=VALUE",
                   help="set a parameter (or bind an input), repeatable; VALUE in TOML syntax")
    add_instance_options(p)
    p.add_argument("--backend", choices=("fmu", "inprocess"), default="fmu",
                   help="FMUs through FMI (default) or the components in-process, without FMI")
    p.add_argument("--fmu-dir", type=Path, default=None,
                   help="folder of the FMUs named by model (default fmus/build)")
    p.add_argument("--fmi", type=int, choices=(2, 3), default=2,
                   help="FMI version of the FMUs named by model: 2 (<Model>.fmu, default) or "
                        "3 (<Model>_fmi3.fmu); built on the way when missing")
    p.add_argument("--force", action="store_true",
                   help="allow a run of more than 1e9 base steps")


def parser() -> argparse.ArgumentParser:
    """The argument parser of ``biplane-cosim``."""
    ap = argparse.ArgumentParser(prog="biplane-cosim",
                                 description="Co-simulate the biplane quadrotor FMUs.")
    sub = ap.add_subparsers(dest="command", required=True)

    p = sub.add_parser("build", help="build the FMUs")
    p.add_argument("--out", type=Path, default=None, help="output folder (default fmus/build)")
    p.add_argument("--models", nargs="*", help="model names (default: all)")
    p.add_argument("--fmi", type=_fmi_versions, default=[2], metavar="2|3|2,3",
                   help="FMI version(s) to build: 2 (default), 3 (<Model>_fmi3.fmu) or 2,3")
    p.set_defaults(func=cmd_build)

    p = sub.add_parser(
        "run", help="run a scenario (building missing FMUs first)",
        description="Run a scenario. The results folder is claimed while the run goes (a second "
                    "run into it is refused); a folder that holds an earlier run's results is "
                    "only replaced with --overwrite. Ctrl-C, SIGTERM, SIGHUP, SIGQUIT, SIGUSR1/2 "
                    "or SIGALRM stops the run at the next step, keeping the rows so far (exit "
                    "status 128 + the signal's number: 130 for Ctrl-C, 143 for SIGTERM).")
    _scenario_options(p)
    p.add_argument("--out", type=Path, help="results folder (default results/<scenario name>)")
    p.add_argument("--overwrite", action="store_true",
                   help="replace the results of an earlier run in the results folder (its CSV, "
                        "metadata and figures); without it such a folder is refused")
    p.add_argument("--quiet", action="store_true", help="no progress bar, warnings or timing")
    p.add_argument("--no-plots", action="store_true", help="do not draw the figures")
    p.add_argument("--trust-modified", action="store_true",
                   help="run an FMU of this project whose contents differ from its build stamp "
                        "(refused otherwise); recorded in metadata.json")
    p.add_argument("--stats", action="store_true",
                   help="time every instance's set, doStep and get calls and print the run "
                        "statistics (per instance: steps, time per call, share of the stepping "
                        "loop; the master's own share); also in metadata.json")
    p.set_defaults(func=cmd_run)

    p = sub.add_parser("validate", help="check a scenario without running it")
    _scenario_options(p)
    p.set_defaults(func=cmd_validate)

    p = sub.add_parser("plot", help="draw the figures of a results folder")
    p.add_argument("results", type=Path, help="results folder or its results.csv")
    p.set_defaults(func=cmd_plot)

    p = sub.add_parser("inspect", help="list an FMU's variables, units and start values, "
                                       "print a scenario file with its bases merged, or what a "
                                       "results folder holds (with its run statistics)")
    p.add_argument("fmu", help="an .fmu file, a model name (BiplanePlant, ...), an SSP file, a "
                               "TOML scenario file (or a shipped one's name), or a results "
                               "folder (holding metadata.json)")
    p.add_argument("--fmu-dir", type=Path, default=None)
    p.set_defaults(func=cmd_inspect)

    add_paper_parser(sub)
    add_sweep_parser(sub)
    add_export_parser(sub)
    _debug_option(ap)
    _archive_options(ap)
    for p in sub.choices.values():
        _debug_option(p)
        _archive_options(p)
    return ap


class Terminated(KeyboardInterrupt):
    """SIGTERM (or SIGHUP, SIGQUIT, SIGUSR1/2, SIGALRM) outside a run's stepping loop (which
    handles them itself): unwinds like Ctrl-C, so that temporary folders are removed on the way
    out; ``signum`` is the signal."""

    def __init__(self, signum: int = signal.SIGTERM):
        super().__init__(signum)
        self.signum = signum


def _on_sigterm(signum: int, frame: Any) -> None:
    interruption.note(signum)
    raise Terminated(signum)


def _on_sigint(signum: int, frame: Any) -> None:
    interruption.note(signum)
    raise KeyboardInterrupt


def _error_status(e: BaseException) -> tuple[int, str]:
    """Exit status and message of an error that ended a subcommand."""
    if isinstance(e, ScenarioError):
        # the problems first (those that follow from one cause folded), then the warnings
        return 2, f"error: {e}" + "".join(f"\n{_warning_line(w)}" for w in e.shown_warnings())
    if isinstance(e, BuildError):
        return 1, f"error: building the FMUs failed: {e}"
    if isinstance(e, (ResultsExist, ResultsMissing)):
        return 2, f"error: {e}"
    if isinstance(e, InterfaceError):
        return 2, f"error: {e}"
    if isinstance(e, OutputError):
        return 1, f"error: {e}"
    if isinstance(e, OSError):
        where = f"{e.filename}: " if e.filename else ""
        return 1, f"error: {where}{e.strerror or e}"
    if isinstance(e, KeyboardInterrupt):
        if isinstance(e, Terminated):
            return 128 + e.signum, f"interrupted by {interruption.name(e.signum)}"
        return 130, "interrupted by SIGINT"
    return 1, (f"error: internal error: {type(e).__name__}: {e} (run with --debug for the "
               f"traceback)")


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``biplane-cosim``; returns the exit status."""
    args = parser().parse_args(argv)
    debug = getattr(args, "debug", False)
    installed = threading.current_thread() is threading.main_thread()
    previous: dict[int, Any] = {}
    if installed:
        interruption.clear()
        previous[signal.SIGTERM] = signal.signal(signal.SIGTERM, _on_sigterm)
        if signal.getsignal(signal.SIGINT) is signal.default_int_handler:
            previous[signal.SIGINT] = signal.signal(signal.SIGINT, _on_sigint)
        for sig in interruption.STOP_SIGNALS:   # those left to the default (not nohup's)
            if sig not in previous and signal.getsignal(sig) is signal.SIG_DFL:
                previous[sig] = signal.signal(sig, _on_sigterm)
    policy_before = _set_archive_policy(args)
    try:
        status = args.func(args)
        lost = interruption.take()
        if lost:        # a library swallowed the KeyboardInterrupt, and no run stopped for it
            _say(f"interrupted by {interruption.name(lost)}", file=sys.stderr)
            return 128 + lost          # as shells report it: 130, 143
        return status
    except BrokenPipeError:
        # stdout closed by the reader (``| head``): stop quietly, as a shell tool does
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 141
    except (Exception, KeyboardInterrupt) as e:
        interruption.clear()
        status, message = _error_status(e)
        if debug:
            traceback.print_exc()
        _say(message, file=sys.stderr)
        return status
    finally:
        _release()
        archives.set_policy(policy_before)
        for sig, handler in previous.items():
            signal.signal(sig, handler if handler is not None else signal.SIG_DFL)
