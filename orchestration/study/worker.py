"""One run of a study, as a worker process (local pool or Dask worker) executes it.

:func:`run_task` never raises for a failed run: the outcome carries status ``failed`` and the
message. It loads the scenario (from its path when the file there has the same content hash, else
from the text shipped with the task: an overlay's with its bases merged), applies the run's ``set``
strings and stop time, simulates with the results in memory (``--keep-traces``: also
``results.csv`` and ``metadata.json`` in the run's folder) and computes the paper study's metrics
(:func:`orchestration.metrics.run.run_metrics`, flattened).

On a Dask worker the task asks the loader to build the FMUs on first use (``build=True``: missing
or stale FMUs, judged by their build stamp against the worker's own sources, are rebuilt into the
worker's FMU folder); locally they are built once before the pool starts.
"""
from __future__ import annotations

import functools
import os
import socket
import sys
import time
import traceback
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import components

from ..api import load_scenario, simulate
from ..cosim import interruption
from ..cosim.master import SimulationError
from ..cosim.scenario import Overrides, ScenarioError
from ..metrics.aggregate import add_derived
from ..metrics.run import flatten, run_metrics
from .plan import scenario_hash


@dataclass
class Task:
    """What a worker needs for one run (picklable, no open resources)."""

    key: str
    scenario: str
    scenario_path: str
    scenario_hash: str
    scenario_text: str
    sets: tuple[str, ...]
    stop: float | None
    backend: str = "fmu"
    fmu_dir: str | None = None
    build: bool = False
    trace_dir: str | None = None
    #: Print a line on the worker's stderr when the run starts (Dask: the workers' logs show
    #: which run each worker had when it was lost).
    log_start: bool = False
    #: ``INSTANCE=MODEL`` and ``INSTANCE=S`` of the run (``Overrides.use`` and ``steps``).
    uses: tuple[str, ...] = ()
    steps: tuple[str, ...] = ()


def worker_name() -> str:
    """``host:pid`` of this process."""
    return f"{socket.gethostname()}:{os.getpid()}"


@functools.lru_cache(maxsize=1)
def components_identity() -> str:
    """``VERSION DIGEST`` of the ``components`` this worker runs (recorded with every run)."""
    return f"{components.__version__} {components.source_digest()}"


def _scenario_file(task: Task, tmp: str) -> str:
    p = Path(task.scenario_path)
    try:
        if p.is_file() and scenario_hash(p) == task.scenario_hash:
            return str(p)
    except OSError:
        pass
    local = Path(tmp) / p.name
    local.write_text(task.scenario_text, encoding="utf-8")
    return str(local)


def metrics_of(res: Any) -> dict[str, float]:
    """The flattened metrics of a run (the paper study's, plus ``unsettled``)."""
    return add_derived(flatten(run_metrics(res)))


def run_task(task: Task) -> dict[str, Any]:
    """Run one study run.

    Returns ``{key, status, message, wall_time_s, worker, components, metrics}``.

    Status: ``ok``, or ``failed`` with the message (the master's error, a scenario problem, or
    the traceback of anything else). A ``KeyboardInterrupt`` (Ctrl-C, the CLI's SIGTERM: only
    where the run is in the study's own process; pool workers ignore SIGINT) is raised.
    """
    t0 = time.perf_counter()
    if task.log_start:
        print(f"study: run {task.key} started on {worker_name()}", file=sys.stderr, flush=True)
    out: dict[str, Any] = {"key": task.key, "status": "failed", "message": "",
                           "worker": worker_name(), "metrics": {}}
    try:
        out["components"] = components_identity()
    except Exception:          # noqa: BLE001 - provenance only
        out["components"] = ""
    try:
        with interruption.temporary_directory(prefix="biplane_study_") as tmp:
            path = _scenario_file(task, tmp)
            sc = load_scenario(path, Overrides(stop=task.stop, set=list(task.sets),
                                               use=list(task.uses), steps=list(task.steps)),
                               backend=task.backend, fmu_dir=task.fmu_dir, build=task.build)
            trace = Path(task.trace_dir) if task.trace_dir else None
            if trace is not None:
                trace.mkdir(parents=True, exist_ok=True)
            res = simulate(sc, out_dir=trace, overwrite=True, handle_signals=False)
        try:
            out["metrics"] = metrics_of(res)
            out["status"] = "ok"
        except Exception as e:       # a scenario that does not record what the metrics need
            out["status"] = "ok"
            out["message"] = f"no metrics: {type(e).__name__}: {e}"
    except SimulationError as e:
        out["message"] = str(e)
    except ScenarioError as e:
        out["message"] = str(e)
    except KeyboardInterrupt:       # Ctrl-C / SIGTERM of a study run in its own process
        raise
    except Exception as e:          # reported, not raised: one bad run must not stop the others
        out["message"] = "".join(traceback.format_exception(e)).strip()
    out["wall_time_s"] = time.perf_counter() - t0
    return out
