"""Running a study: plan, check, skip what is done, run the rest on an executor, record, sum up.

:func:`run_study` is the library call behind ``biplane-cosim sweep``. The executor is a local
pool of worker processes (:class:`orchestration.study.local.LocalExecutor`) or a Dask cluster
(:class:`orchestration.study.dask_backend.DaskExecutor`); every run is one task
(:func:`orchestration.study.worker.run_task`). A failing run is recorded with its message and
never stops the others; Ctrl-C stops the study with the finished runs recorded (the table stays
whole) and raises :class:`StudyInterrupted`.
"""
from __future__ import annotations

import json
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from tqdm import tqdm

from ..api import load_scenario
from ..cosim.overlay import merged_text
from ..cosim.results import json_safe
from ..cosim.safe_files import replace_file
from ..cosim.scenario import Overrides
from .dask_backend import make_executor
from .plan import Plan, Run, applicable, check, grid, make_plan, uses_of
from .spec import StudyError, StudySpec
from .summary import write_summary
from .table import RunTable, signals_deferred
from .worker import Task, run_task

STUDY_NAME = "study.json"


class StudyInterrupted(KeyboardInterrupt):
    """Ctrl-C stopped the study; the runs finished before are recorded."""

    def __init__(self, done: int, total: int, out: Path, sigterm: bool = False):
        self.done, self.total, self.out, self.sigterm = done, total, out, sigterm
        super().__init__(f"study interrupted: {done} of {total} run(s) of this pass recorded "
                         f"in {out}; rerun the same command to do the rest")


@dataclass
class StudyResult:
    """What :func:`run_study` did."""

    out: Path
    plan: Plan
    done_before: int
    skipped_failed: int
    ran: int
    failed: list[dict[str, Any]] = field(default_factory=list)
    wall_time: float = 0.0
    executor: str = ""
    files: list[Path] = field(default_factory=list)
    #: Runs of the plan whose latest record is not ok (this pass or before).
    n_failed: int = 0
    #: Damaged lines of ``runs.jsonl`` moved aside (:attr:`RunTable.problems`).
    problems: list[str] = field(default_factory=list)


def _tasks(plan: Plan, runs: list[Run], out: Path, backend: str, fmu_dir: str | None,
           build: bool, keep_traces: bool, log_start: bool) -> list[Task]:
    # what a worker without the files loads: an overlay with its bases merged, in full
    texts = {n: merged_text(p) or Path(p).read_text(encoding="utf-8")
             for n, p in plan.spec.scenarios.items()}
    return [Task(r.key, r.scenario, r.scenario_path, r.scenario_hash, texts[r.scenario], r.sets,
                 r.stop, backend, fmu_dir, build,
                 str(out / "runs" / r.scenario / r.key) if keep_traces else None, log_start,
                 r.uses, r.steps)
            for r in runs]


def prepare_fmus(spec: StudySpec, fmu_dir: str | Path | None) -> None:
    """Build missing or stale FMUs of the study's scenarios here, once, before a local pool."""
    choices = dict.fromkeys(uses_of(spec, point) for point in grid(spec))
    for path in spec.scenarios.values():
        for uses in choices:
            load_scenario(path, Overrides(stop=spec.stop, set=list(spec.set), use=list(uses),
                                          steps=list(spec.steps)),
                          backend="fmu", fmu_dir=fmu_dir, build=True)


def _write_study_json(out: Path, plan: Plan, executor: str, backend: str) -> None:
    spec = plan.spec
    info = {"title": spec.title, "description": spec.description,
            "study_file": str(spec.path) if spec.path else None,
            "scenarios": {n: {"path": str(p), "hash": plan.hashes[n],
                              "not_applied": plan.skipped.get(n, [])}
                          for n, p in spec.scenarios.items()},
            "groups": [{"parameters": list(g.parameters), "values": [list(v) for v in g.values]}
                       for g in spec.groups],
            "seeds": list(spec.seeds), "seed_parameter": spec.seed_parameter,
            "stop": spec.stop, "set": list(spec.set), "backend": backend,
            **({"use": list(spec.use)} if spec.use else {}),
            **({"steps": list(spec.steps)} if spec.steps else {}),
            "metrics": list(spec.metrics), "claims": spec.claims, "runs": len(plan.runs),
            "points": len(plan.points), "executor": executor}
    replace_file(out / STUDY_NAME, json.dumps(json_safe(info), indent=1) + "\n")


def run_study(spec: StudySpec, out: str | Path, *, workers: int | None = None,
              scheduler: str | None = None, backend: str | None = None,
              fmu_dir: str | Path | None = None, retry_failed: bool = False,
              keep_traces: bool = False, allow_threads: bool = False, progress: bool = True,
              summary: bool = True, log: Callable[[str], None] | None = print) -> StudyResult:
    """Run every run of ``spec`` not yet done in ``out``; write the table and the summary.

    Parameters
    ----------
    spec : StudySpec
        From :func:`orchestration.study.spec.load_study` or ``from_args``.
    out : path
        The study folder (``runs.csv``, ``runs.jsonl``, ``summary.md``, ``figures/``).
    workers : int, optional
        Local worker processes (default: the number of cores); 1 runs in this process.
    scheduler : str, optional
        ``tcp://HOST:PORT`` of a Dask scheduler: the runs go to its workers instead.
    backend : {"fmu", "inprocess"}, optional
        Default: the study's.
    retry_failed : bool
        Also rerun the runs recorded as failed.
    keep_traces : bool
        Keep each run's ``results.csv`` and ``metadata.json`` in ``out/runs/SCENARIO/KEY/`` (on
        a cluster: on the worker's file system, at that path).

    Raises
    ------
    StudyError
        Bad values (out of range, unknown parameters), a changed scenario, a bad cluster.
    StudyInterrupted
        Ctrl-C; the runs finished are recorded.
    """
    t0 = time.perf_counter()
    say = log or (lambda s: None)
    out = Path(out)
    backend = backend or spec.backend
    app = applicable(spec)
    if app.problems:
        raise StudyError(f"{len(app.problems)} problem(s) in the study:\n"
                         + "\n".join(f"  - {p}" for p in app.problems))
    plan = make_plan(spec, app)
    for name, params in plan.skipped.items():
        if params:
            say(f"study: scenario '{name}' has no {', '.join(params)}: not varied there")
    check(plan)
    table = RunTable(out)
    warn = log or (lambda s: print(s, file=sys.stderr, flush=True))
    for problem in table.problems:          # even with --quiet: a damaged record is news
        warn(f"warning: {problem}")
    table.check_scenarios(plan)
    todo, done_before, skipped_failed = table.todo(plan, retry_failed)
    say(f"study: {len(plan.runs)} run(s) ({len(plan.points)} point(s) x "
        f"{len(spec.scenarios)} scenario(s) x {max(1, len(spec.seeds))} seed(s), without "
        f"duplicates); {done_before} done before, {skipped_failed} failed before"
        + (" (skipped; --retry-failed reruns them)" if skipped_failed else "")
        + f", {len(todo)} to run")
    result = StudyResult(out, plan, done_before, skipped_failed, 0)
    result.problems = list(table.problems)
    fdir = str(fmu_dir) if fmu_dir is not None else None
    executor: Any = None
    if todo:
        if backend == "fmu" and not scheduler:
            say("study: building the FMUs if needed")
            prepare_fmus(spec, fmu_dir)
        executor = make_executor(workers, scheduler, allow_threads=allow_threads,
                                 warn=lambda s: say(f"warning: {s}"))
        result.executor = executor.description
    _write_study_json(out, plan, result.executor, backend)
    table.write_csv(plan, spec.metrics)
    if todo:
        say(f"study: running {len(todo)} run(s) on {executor.description}")
        tasks = _tasks(plan, todo, out, backend, fdir, build=bool(scheduler),
                       keep_traces=keep_traces, log_start=bool(scheduler))
        _execute(executor, tasks, {r.key: r for r in todo}, table, plan, result, progress, say)
    result.n_failed = sum(1 for r in plan.runs
                          if table.records.get(r.key, {}).get("status", "ok") != "ok")
    result.files.append(out / "runs.csv")
    pq = table.write_parquet(plan)
    if pq is not None:
        result.files.append(pq)
    result.wall_time = time.perf_counter() - t0
    if summary:
        result.files += write_summary(out, plan, table, wall_time=result.wall_time,
                                      executor=result.executor)
    return result


def _lost(task: Task, e: BaseException) -> dict[str, Any]:
    """The outcome of a run the cluster gave up on (its workers kept dying)."""
    return {"key": task.key, "status": "failed", "wall_time_s": None, "worker": "",
            "message": f"the cluster gave up on this run: {type(e).__name__}: {e}"}


def _execute(executor: Any, tasks: list[Task], runs: dict[str, Run], table: RunTable,
             plan: Plan, result: StudyResult, progress: bool,
             say: Callable[[str], None]) -> None:
    """Run ``tasks`` on ``executor``, recording each outcome as it comes (one progress bar)."""
    metrics = plan.spec.metrics
    bar = _bar(len(tasks), progress)
    try:
        with executor:
            for o in executor.imap_unordered(run_task, tasks, on_error=_lost):
                with signals_deferred():           # the record and runs.csv together
                    rec = table.add(runs[o["key"]], o)
                    table.write_csv(plan, metrics)
                result.ran += 1
                if rec["status"] != "ok":
                    result.failed.append(rec)
                    first = (rec["message"] or "").strip().splitlines()
                    msg = (f"study: run {rec['key']} ({rec['scenario']}, "
                           f"{_point_text(runs[o['key']])}) failed: "
                           f"{first[-1] if first else ''}")
                    if bar is not None:
                        bar.write(msg, file=sys.stderr)
                    else:
                        say(msg)
                if bar is not None:
                    bar.set_postfix(failed=len(result.failed), refresh=False)
                    bar.update(1)
    except KeyboardInterrupt as e:        # Ctrl-C, or the CLI's SIGTERM (its Terminated)
        table.write_csv(plan, metrics)
        raise StudyInterrupted(result.ran, len(tasks), table.out,
                               sigterm=type(e).__name__ == "Terminated") from None
    finally:
        if bar is not None:
            bar.close()


def _point_text(run: Run) -> str:
    parts = [f"{p}={v}" for p, v in run.point]
    if run.seed is not None:
        parts.append(f"seed {run.seed}")
    return ", ".join(parts) or "as is"


def _bar(total: int, show: bool) -> Any:
    if not show:
        return None
    return tqdm(total=total, unit="run", desc="study", file=sys.stderr, dynamic_ncols=True,
                smoothing=0.1)
