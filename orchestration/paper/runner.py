"""``biplane-cosim paper``: every run of the paper manifest over N wind seeds, then the report.

After the runs come the figures, the metrics tables, the claims table and the report.

Steps:

1. read the manifest (:mod:`orchestration.paper.manifest`) and load every scenario once (this
   validates them all, and builds missing or stale FMUs: once, before any worker starts);
2. run each (run, seed) pair through :class:`orchestration.cosim.master.Master` on the study
   engine's executors (:mod:`orchestration.study`): a pool of local worker processes ('spawn'
   context: pythonfmu FMUs share one interpreter per process, so parallel runs are processes, never
   threads), or the workers of a Dask cluster with ``--scheduler`` (one thread each; the FMUs
   are built on each worker on first use, and ``--out`` must be on a file system the workers
   share). Seed k (1..N) sets ``wind.seed = k``,
   so seed 1 is the scenario file as shipped. Each run writes ``OUT/runs/RUN/seedK/``
   (results.csv, metadata.json from the master; metrics.json and traces.npz from the worker);
3. aggregate (mean and spread over the seeds), evaluate the claims, draw the figures from seed 1
   with the seed spread as a band, write ``metrics.md/json``, ``claims.md/json`` and
   ``paper-results.md`` (the report), and with ``--publish DIR`` copy the report and figures
   to ``DIR/paper-results.md`` and ``DIR/figures/``.

Public API: :func:`run_paper` (the library call), :func:`add_parser` (adds the ``paper``
subcommand to the CLI's subparsers), :func:`main` (the subcommand).
"""
from __future__ import annotations

import argparse
import json
import sys
import time
import traceback
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..cosim.results import json_safe, read_results
from ..cosim.scenario import Overrides
from ..study.dask_backend import make_executor
from ..study.local import LocalExecutor, default_workers
from ..study.plan import Plan, check, make_plan
from ..study.spec import StudyError, StudySpec
from .figures import panel_signals
from .manifest import Manifest, ManifestError, load_manifest

DEFAULT_SEEDS = 10
#: The record of the runs (outcomes, timing) in the output folder, read by :func:`rebuild`.
RUNS_NAME = "runs.json"
#: Signals kept per run for the seed bands of the figures (errors and estimates), in traces.npz.
TRACE_KEYS = ("x", "y", "altitude", "phi", "theta", "psi", "mass")


class PaperError(ValueError):
    """Bad arguments of the paper study (unknown runs, no seeds)."""


@dataclass
class Task:
    """One (run, seed) pair for a worker."""

    run: str
    seed: int
    scenario: str
    out_dir: str
    stop: float | None
    backend: str
    fmu_dir: str | None
    #: Build missing or stale FMUs first (on a Dask worker: its own, checked by build stamp).
    build: bool = False


@dataclass
class Outcome:
    """What a worker returns: status, timing, metrics (None on failure) and the error text."""

    run: str
    seed: int
    status: str
    wall_time: float
    metrics: dict[str, Any] | None = None
    error: str | None = None
    out_dir: str = ""


@dataclass
class PaperResult:
    """The outcome of :func:`run_paper`."""

    out: Path
    outcomes: list[Outcome]
    wall_time: float
    files: list[Path] = field(default_factory=list)
    claims: list[dict[str, Any]] = field(default_factory=list)

    @property
    def failed(self) -> list[Outcome]:
        """The outcomes of the runs that did not end ok."""
        return [o for o in self.outcomes if o.status != "ok"]


# -- the worker -----------------------------------------------------------------------------------
def traces(res: Any) -> dict[str, np.ndarray]:
    """The figure signals of one run: value, reference and error per panel (float32)."""
    out = {"time": res.time.astype(np.float32)}
    for key in TRACE_KEYS:
        sig = panel_signals(res, key)
        if sig is None:
            continue
        value, ref = sig
        out[f"{key}.value"] = value.astype(np.float32)
        out[f"{key}.error"] = (value - ref).astype(np.float32)
    return out


def run_task(task: Task) -> Outcome:
    """Run one (run, seed): load the scenario with the seed, simulate, compute the metrics.

    Never raises: a failure is an :class:`Outcome` with status "failed" and the error text.
    """
    from orchestration.api import load_scenario  # deferred: loads fmpy (0.1 s), which --help skips
    from orchestration.cosim.master import Master, SimulationError  # deferred: fmpy (64 ms)
    from orchestration.cosim.observers import CsvRecorder  # deferred: fmpy (40 ms), as above

    from ..metrics.run import run_metrics  # deferred: the metrics (17 ms), which --help skips

    t0 = time.perf_counter()
    out = Path(task.out_dir)
    try:
        ov = Overrides(stop=task.stop, set=[f"wind.seed={task.seed}"])
        sc = load_scenario(task.scenario, ov, backend=task.backend, fmu_dir=task.fmu_dir,
                           build=task.build)
        try:
            Master(sc, [CsvRecorder(out)]).run()
        except SimulationError as e:
            return Outcome(task.run, task.seed, "failed", time.perf_counter() - t0, None, str(e),
                           str(out))
        res = read_results(out)
        m = run_metrics(res)
        (out / "metrics.json").write_text(json.dumps(json_safe(m), indent=1) + "\n")
        # numpy's stubs type **kwds against the allow_pickle keyword
        np.savez_compressed(out / "traces.npz", **traces(res))  # type: ignore[arg-type]
        return Outcome(task.run, task.seed, "ok", time.perf_counter() - t0, m, None, str(out))
    except Exception as e:   # reported, not raised: one bad run must not kill the pool
        text = "".join(traceback.format_exception(e))
        return Outcome(task.run, task.seed, "failed", time.perf_counter() - t0, None, text,
                       str(out))


#: Runs checked against the monolithic reference (seed 1), when they are part of the study.
VERIFY_RUNS = ("hc_do", "ahc_do")


def verify_task(item: tuple[str, str, str, float | None]) -> dict[str, Any]:
    """Compare a recorded run (seed 1) with its monolithic reference (same scenario and seed).

    ``item`` = (run, scenario file, results folder, stop). Returns the largest and RMS position
    difference (m), the bound h v_peak (m) of ``tests/paper/test_reference.py`` and the timing.
    Never raises (an error is returned in ``error``).
    """
    from components.trajectory import minimum_jerk_peaks  # deferred: 6 ms, which --help skips
    from orchestration.api import load_scenario  # deferred: loads fmpy (0.1 s), which --help skips

    from ..metrics.run import segments_of  # deferred: the metrics (17 ms), which --help skips
    from .reference import run_reference  # deferred: 14 ms, which --help skips

    run, scenario, folder, stop = item
    t0 = time.perf_counter()
    try:
        res = read_results(folder)
        sc = load_scenario(scenario, Overrides(stop=stop, set=["wind.seed=1"]),
                           backend="inprocess")
        t_ref, ref = run_reference(sc)
        cols = ("plant.state[9]", "plant.state[11]", "plant.state[7]")
        n = min(len(t_ref), len(res.time))
        p_ref = np.column_stack([ref[c][:n] for c in cols])
        p_cs = np.column_stack([res[c][:n] for c in cols])
        err = np.linalg.norm(p_cs - p_ref, axis=1)
        segs, start = segments_of(res.metadata)
        value = dict(start)
        v_peak = 0.0
        for seg in segs:
            if seg.axis != "psi":
                v_peak = max(v_peak, minimum_jerk_peaks(seg.target - value.get(seg.axis, 0.0),
                                                        seg.t_end - seg.t_start)[0])
            value[seg.axis] = seg.target
        h = sc.simulation.base_step
        return {"run": run, "seed": 1, "max_m": float(err.max()),
                "rms_m": float(np.sqrt(np.mean(err ** 2))), "t_max_s": float(t_ref[np.argmax(err)]),
                "step_s": h, "v_peak_m_s": v_peak, "bound_m": h * v_peak,
                "holds": bool(err.max() < h * v_peak), "backend": res.metadata.get("backend"),
                "wall_time_s": time.perf_counter() - t0, "error": None}
    except Exception as e:
        return {"run": run, "seed": 1, "error": f"{type(e).__name__}: {e}",
                "wall_time_s": time.perf_counter() - t0}


def _verify_items(man: Manifest, names: Sequence[str], outcomes: Sequence[Outcome],
                  stop: float | None) -> list[tuple[str, str, str, float | None]]:
    ok = {(o.run, o.seed): o for o in outcomes if o.status == "ok"}
    return [(r, str(man.runs[r].scenario), ok[(r, 1)].out_dir, stop) for r in VERIFY_RUNS
            if r in names and (r, 1) in ok]


# -- the study ------------------------------------------------------------------------------------
def prepare(manifest: Manifest, runs: Sequence[str], backend: str, fmu_dir: Any,
            stop: float | None) -> None:
    """Validate every scenario once and build missing or stale FMUs (before the pool starts)."""
    from orchestration.api import load_scenario  # deferred: loads fmpy (0.1 s), which --help skips

    for name in runs:
        load_scenario(manifest.runs[name].scenario, Overrides(stop=stop), backend=backend,
                      fmu_dir=fmu_dir, build=(backend == "fmu"))


def paper_study(man: Manifest, names: Sequence[str], seeds: int,
                stop: float | None) -> StudySpec:
    """The paper study as a study of the engine (:mod:`orchestration.study`).

    The manifest's runs as its scenarios, seeds 1..``seeds`` on ``wind.seed``, the claims evaluated
    (the same as ``orchestration/scenarios/studies/paper.toml`` for the shipped manifest).
    """
    return StudySpec(title=man.title, scenarios={r: man.runs[r].scenario for r in names},
                     seeds=tuple(range(1, seeds + 1)), seed_parameter="wind.seed", stop=stop,
                     claims=True, path=man.path)


def paper_plan(man: Manifest, names: Sequence[str], seeds: int, stop: float | None) -> Plan:
    """The runs of the paper study planned and checked by the study engine.

    Every run's settings validated, both extreme seeds; seed-major as the paper has always run them.
    """
    plan = make_plan(paper_study(man, names, seeds, stop))
    check(plan)
    plan.runs.sort(key=lambda r: (r.seed or 0, names.index(r.scenario)))
    return plan


def run_paper(out: str | Path, seeds: int = DEFAULT_SEEDS, workers: int | None = None,
              stop: float | None = None, manifest: str | Path | None = None,
              backend: str = "fmu", fmu_dir: str | Path | None = None,
              runs: Sequence[str] | None = None, publish: str | Path | None = None,
              log: Callable[[str], None] | None = print, verify: bool = True,
              scheduler: str | None = None, allow_threads: bool = False) -> PaperResult:
    """Run the study and write figures, tables, claims and the report into ``out``.

    Parameters
    ----------
    out : path
        Output folder.
    seeds : int
        Wind seeds 1..seeds per run.
    workers : int, optional
        Worker processes (default: the number of cores); 1 runs in this process.
    stop : float, optional
        Shortened stop time, s (tests); default the scenarios' own (180 s).
    manifest : path, optional
        The paper manifest (default the shipped ``paper.toml``).
    backend : {"fmu", "inprocess"}
    fmu_dir : path, optional
        FMU folder (default ``orchestration.build``'s).
    runs : sequence of str, optional
        A subset of the manifest's runs (default all).
    publish : path, optional
        Also copy the report to ``publish/paper-results.md`` and the figures to
        ``publish/figures/``.
    log : callable or None
        Progress lines.
    verify : bool
        Also compare seed 1 of :data:`VERIFY_RUNS` with the monolithic reference (in the pool,
        after the runs).
    scheduler : str, optional
        ``tcp://HOST:PORT`` of a Dask scheduler: the runs (and the reference check) go to its
        workers (one thread each; ``allow_threads`` only warns about more). The workers need the
        project installed and ``out`` on a file system they share.
    """
    from . import report  # deferred: report, metrics (42 ms): --help skips them

    wall0 = time.perf_counter()
    say = log or (lambda s: None)
    if seeds < 1:
        raise PaperError(f"paper: --seeds must be >= 1, got {seeds}")
    man = load_manifest(manifest)
    names = list(runs) if runs else list(man.runs)
    unknown = [r for r in names if r not in man.runs]
    if unknown:
        raise PaperError(f"paper: unknown run(s) {', '.join(unknown)}; runs: "
                         f"{', '.join(man.runs)}")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    say(f"paper: validating {len(names)} scenarios (building FMUs if needed)")
    prepare(man, names, backend, fmu_dir, stop)
    plan = paper_plan(man, names, seeds, stop)
    tasks = [Task(r.scenario, r.seed or 1, r.scenario_path,
                  str(out / "runs" / r.scenario / f"seed{r.seed}"), stop, backend,
                  str(fmu_dir) if fmu_dir is not None else None, bool(scheduler))
             for r in plan.runs]
    if scheduler:
        try:
            executor: Any = make_executor(None, scheduler, allow_threads=allow_threads,
                                          warn=lambda s: say(f"warning: {s}"))
        except StudyError as e:
            raise PaperError(f"paper: {e}") from None
    else:
        executor = LocalExecutor(max(1, min(workers or default_workers(), len(tasks))))
    n_workers = executor.workers
    say(f"paper: {len(tasks)} runs ({len(names)} scenarios x {seeds} seeds) on "
        f"{executor.description}")
    outcomes: list[Outcome] = []
    t_runs = time.perf_counter()

    def done(o: Outcome) -> None:
        outcomes.append(o)
        extra = "" if o.status == "ok" else f": {o.error.splitlines()[0] if o.error else ''}"
        say(f"  [{len(outcomes)}/{len(tasks)}] {o.run} seed {o.seed}: {o.status} in "
            f"{o.wall_time:.1f} s{extra}")

    def lost(task: Task, e: BaseException) -> Outcome:
        return Outcome(task.run, task.seed, "failed", 0.0, None,
                       f"the cluster gave up on this run: {type(e).__name__}: {e}", task.out_dir)

    verification: list[dict[str, Any]] = []
    with executor:
        for o in executor.imap_unordered(run_task, tasks, on_error=lost):
            done(o)
        if verify:
            items = _verify_items(man, names, outcomes, stop)
            if items and n_workers > 1:
                say("paper: checking seed 1 against the monolithic reference")
            verification = executor.map(verify_task, items)
    runs_time = time.perf_counter() - t_runs
    say(f"paper: runs done in {runs_time:.0f} s")
    outcomes.sort(key=lambda o: (names.index(o.run), o.seed))
    (out / RUNS_NAME).write_text(json.dumps(json_safe({
        "runs": names, "seeds": seeds, "stop": stop, "backend": backend, "workers": n_workers,
        "runs_time_s": runs_time, "verification": verification, "outcomes": [
            {"run": o.run, "seed": o.seed, "status": o.status, "wall_time_s": o.wall_time,
             "error": o.error, "out_dir": o.out_dir} for o in outcomes]}), indent=1) + "\n")
    result = PaperResult(out, outcomes, 0.0)
    files = report.write_all(man, names, outcomes, out, seeds=seeds, stop=stop, backend=backend,
                             workers=n_workers, runs_time=runs_time, wall0=wall0, say=say,
                             verification=verification)
    result.files = files["files"]
    result.claims = files["claims"]
    result.wall_time = time.perf_counter() - wall0
    report.finish_report(out, result.wall_time)
    info = json.loads((out / RUNS_NAME).read_text())
    info["wall_time_s"] = result.wall_time
    (out / RUNS_NAME).write_text(json.dumps(info, indent=1) + "\n")
    if publish is not None:
        result.files += report.publish(out, Path(publish))
    for o in result.failed:
        say(f"paper: FAILED {o.run} seed {o.seed}:\n{o.error}")
    say(f"paper: done in {result.wall_time:.0f} s; report {out / report.REPORT_NAME}")
    return result


def rebuild(out: str | Path, manifest: str | Path | None = None,
            publish: str | Path | None = None,
            log: Callable[[str], None] | None = print, verify: bool = True) -> PaperResult:
    """Recompute metrics, claims, figures and the report from the runs already in ``out``.

    No simulation; the report keeps the recorded run times and adds this pass's time. The reference
    check is recomputed only if the recorded runs have none.
    """
    from ..metrics.run import run_metrics  # deferred: the metrics (17 ms), which --help skips
    from . import report  # deferred: report, metrics (42 ms): --help skips them

    wall0 = time.perf_counter()
    say = log or (lambda s: None)
    out = Path(out)
    info = json.loads((out / RUNS_NAME).read_text())
    man = load_manifest(manifest)
    outcomes = []
    for e in info["outcomes"]:
        o = Outcome(e["run"], e["seed"], e["status"], e["wall_time_s"] or 0.0, None, e["error"],
                    e["out_dir"])
        if o.status == "ok":
            res = read_results(o.out_dir)
            o.metrics = run_metrics(res)
            (Path(o.out_dir) / "metrics.json").write_text(json.dumps(json_safe(o.metrics), indent=1)
                                                          + "\n")
            # numpy's stubs type **kwds against the allow_pickle keyword
            np.savez_compressed(Path(o.out_dir) / "traces.npz",
                                **traces(res))  # type: ignore[arg-type]
        outcomes.append(o)
    say(f"paper: metrics of {len(outcomes)} runs recomputed")
    verification = info.get("verification") or []
    if verify and not verification:
        items = _verify_items(man, info["runs"], outcomes, info["stop"])
        say(f"paper: checking {len(items)} run(s) against the monolithic reference")
        with LocalExecutor(min(len(items), default_workers()) or 1) as executor:
            verification = executor.map(verify_task, items)
        info["verification"] = verification
        (out / RUNS_NAME).write_text(json.dumps(json_safe(info), indent=1) + "\n")
    files = report.write_all(man, info["runs"], outcomes, out, seeds=info["seeds"],
                             stop=info["stop"], backend=info["backend"], workers=info["workers"],
                             runs_time=info["runs_time_s"], wall0=wall0, say=say,
                             verification=verification)
    result = PaperResult(out, outcomes, time.perf_counter() - wall0, files["files"],
                         files["claims"])
    total = info.get("wall_time_s")
    report.finish_report(out, total if total is not None else result.wall_time,
                         note=f"report regenerated from the recorded runs in "
                              f"{result.wall_time:.0f} s")
    if publish is not None:
        result.files += report.publish(out, Path(publish))
    return result


# -- command line ---------------------------------------------------------------------------------
def add_arguments(p: argparse.ArgumentParser) -> None:
    """The options of ``biplane-cosim paper``."""
    p.add_argument("--out", type=Path, default=Path("results") / "paper",
                   help="output folder (default results/paper)")
    p.add_argument("--seeds", type=int, default=DEFAULT_SEEDS,
                   help=f"wind seeds per run (default {DEFAULT_SEEDS})")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, default=None,
                       help="worker processes (default: the number of CPUs)")
    where.add_argument("--scheduler", default=None, metavar="tcp://HOST:PORT",
                       help="run on the workers of this Dask scheduler (one thread each; --out "
                            "on a file system they share)")
    p.add_argument("--allow-threads", action="store_true",
                   help="with --scheduler: accept workers with several threads (warn only)")
    p.add_argument("--stop", type=float, default=None,
                   help="shortened stop time, s (default: the scenarios' 180 s)")
    p.add_argument("--runs", nargs="*", default=None,
                   help="a subset of the manifest's runs (default: all)")
    p.add_argument("--manifest", type=Path, default=None,
                   help="paper manifest (default orchestration/scenarios/paper/paper.toml)")
    p.add_argument("--backend", choices=("fmu", "inprocess"), default="fmu",
                   help="FMUs through FMI (default) or the components in-process")
    p.add_argument("--fmu-dir", type=Path, default=None,
                   help="folder of the FMUs (default fmus/build)")
    p.add_argument("--publish", type=Path, default=None,
                   help="also copy the report and figures into this folder (e.g. docs)")
    p.add_argument("--report-only", action="store_true",
                   help="do not simulate: recompute metrics, claims, figures and the report from "
                        "the runs already in --out")
    p.add_argument("--no-verify", action="store_true",
                   help="skip the comparison of seed 1 with the monolithic reference")
    p.add_argument("--quiet", action="store_true", help="no progress lines")


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Add the ``paper`` subcommand to the CLI's subparsers (its func is :func:`main`)."""
    p = subparsers.add_parser("paper", help="reproduce the paper's Section 5 (figures, metrics, "
                              "claims) over several wind seeds")
    add_arguments(p)
    p.set_defaults(func=main)
    return p


def main(args: argparse.Namespace | Sequence[str] | None = None) -> int:
    """The ``paper`` subcommand; exit status 0, or 1 when a run failed."""
    if args is None or not isinstance(args, argparse.Namespace):
        ap = argparse.ArgumentParser(prog="biplane-cosim paper")
        add_arguments(ap)
        args = ap.parse_args(args)
    log = None if args.quiet else (lambda s: print(s, file=sys.stderr, flush=True))
    try:
        if args.report_only:
            res = rebuild(args.out, args.manifest, args.publish, log, not args.no_verify)
        else:
            res = run_paper(args.out, seeds=args.seeds, workers=args.workers, stop=args.stop,
                            manifest=args.manifest, backend=args.backend, fmu_dir=args.fmu_dir,
                            runs=args.runs, publish=args.publish, log=log,
                            verify=not args.no_verify, scheduler=args.scheduler,
                            allow_threads=args.allow_threads)
    except (PaperError, ManifestError, StudyError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    except FileNotFoundError as e:
        if not args.report_only:
            raise
        print(f"error: --report-only: no recorded runs in {args.out} ({e.filename})",
              file=sys.stderr)
        return 2
    print(f"Report: {args.out / 'paper-results.md'}")
    return 1 if res.failed else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
