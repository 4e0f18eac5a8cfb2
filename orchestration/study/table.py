"""The results table of a study folder, and resuming.

Files in the study folder ``DIR``:

- ``runs.jsonl``: the record, one JSON line per finished run (its key, scenario and content
  hash, varied values, seed, ``set`` strings, status, message, wall time, worker, the
  ``components`` version and source digest the worker ran, and every flattened metric),
  appended and flushed to disk as each run finishes; the latest intact line of a key counts.
  A damaged line (cut short by a kill, not UTF-8, not JSON, a field of the wrong type:
  :mod:`.records`) is moved byte for byte to ``runs.rejected.jsonl`` on the next start, with a
  warning naming the file, the line and what is wrong; the run it recorded is done again.
- ``runs.csv``: one row per run (parameters, seed, status, message, wall time, the study's
  metrics), rewritten from the record after every run into a temporary file and renamed over
  the old one, so it is always whole (Ctrl-C, a kill, a full disk leave the previous version).
- ``runs.parquet``: the same table with every metric, when pyarrow is installed (at the end).

Resuming: a run whose key has an ``ok`` line is skipped; a ``failed`` one only reruns with
``retry_failed``. Records made from another version of a scenario (same name, another content
hash) make :meth:`RunTable.check_scenarios` refuse: the old and new results never share a table.
"""
from __future__ import annotations

import contextlib
import csv
import datetime
import io
import json
import math
import os
import signal
import threading
from collections.abc import Iterable, Iterator, Sequence
from pathlib import Path
from typing import Any

from ..cosim.results import json_safe
from ..cosim.safe_files import open_appending, read_regular, replace_file, replacing
from .plan import Plan, Run
from .records import REJECTED_NAME, read_lines
from .spec import StudyError

RECORD_NAME = "runs.jsonl"
CSV_NAME = "runs.csv"
PARQUET_NAME = "runs.parquet"
BASE_COLUMNS = ("key", "scenario", "seed", "status", "message", "wall_time_s", "worker",
                "scenario_hash")


class RunTable:
    """The record of the runs in ``out`` (created if needed)."""

    def __init__(self, out: str | Path):
        self.out = Path(out)
        self.out.mkdir(parents=True, exist_ok=True)
        self.records: dict[str, dict[str, Any]] = {}
        #: The damaged lines found in ``runs.jsonl`` and moved aside, one message each.
        self.problems: list[str] = []
        self._load()

    @property
    def record_path(self) -> Path:
        """The record file of the study folder (``runs.jsonl``)."""
        return self.out / RECORD_NAME

    def _load(self) -> None:
        p = self.record_path
        if not p.is_file():
            return
        data = read_regular(p)
        intact, damaged = read_lines(data)
        for _, rec in intact:
            self.records[rec["key"]] = rec
        if not damaged:
            return
        aside = self.out / REJECTED_NAME
        with open_appending(aside) as f:
            f.write(b"".join(d.raw + b"\n" for d in damaged))
            os.fsync(f.fileno())
        replace_file(p, b"".join(raw + b"\n" for raw, _ in intact))
        for d in damaged:
            self.problems.append(f"{p}: line {d.line} is not the record of a run: {d.why}; "
                                 f"moved to {aside}, and its run will be done again")

    # -- resuming ---------------------------------------------------------------------------
    def check_scenarios(self, plan: Plan) -> None:
        """Refuse when a scenario of ``plan`` has records made from other contents."""
        stale: dict[str, set[str]] = {}
        for rec in self.records.values():
            name = rec.get("scenario")
            if name in plan.hashes and rec.get("scenario_hash") != plan.hashes[name]:
                stale.setdefault(name, set()).add(str(rec.get("scenario_hash")))
        if stale:
            lines = [f"scenario '{n}': {len([r for r in self.records.values() if r.get('scenario') == n and r.get('scenario_hash') != plan.hashes[n]])} run(s) "  # noqa: E501
                     f"recorded with content hash {', '.join(sorted(h))}, the file now has "
                     f"{plan.hashes[n]}" for n, h in sorted(stale.items())]
            raise StudyError(
                f"{self.out} holds results of another version of the scenario(s); they must not "
                f"mix with new ones in one table:\n" + "\n".join(f"  - {x}" for x in lines)
                + "\nUse another --out folder (or remove "
                f"{self.out / RECORD_NAME} and {self.out / CSV_NAME} to start over).")

    def todo(self, plan: Plan, retry_failed: bool = False) -> tuple[list[Run], int, int]:
        """(runs to do, runs already ok, failed runs skipped)."""
        todo, ok, failed = [], 0, 0
        for r in plan.runs:
            rec = self.records.get(r.key)
            if rec is None:
                todo.append(r)
            elif rec.get("status") == "ok":
                ok += 1
            elif retry_failed:
                todo.append(r)
            else:
                failed += 1
        return todo, ok, failed

    # -- recording ------------------------------------------------------------------------------
    def add(self, run: Run, outcome: dict[str, Any]) -> dict[str, Any]:
        """Record a finished run (a line on disk, flushed) and return the record."""
        rec = {"key": run.key, "scenario": run.scenario, "scenario_hash": run.scenario_hash,
               "point": dict(run.point), "seed": run.seed, "set": list(run.sets),
               "stop": run.stop, "status": outcome.get("status", "failed"),
               "message": outcome.get("message", ""),
               "wall_time_s": outcome.get("wall_time_s"), "worker": outcome.get("worker", ""),
               "components": outcome.get("components", ""),
               "finished": datetime.datetime.now(datetime.timezone.utc).isoformat(
                   timespec="seconds"),
               "metrics": outcome.get("metrics") or {}}
        line = json.dumps(json_safe(rec), allow_nan=False) + "\n"
        with open_appending(self.record_path) as f:
            f.write(line.encode("utf-8"))
            os.fsync(f.fileno())
        self.records[run.key] = rec
        return rec

    # -- the tables -----------------------------------------------------------------------------
    def ordered(self, plan: Plan | None = None) -> list[dict[str, Any]]:
        """The records, the plan's runs first in plan order, then the others."""
        keys = [r.key for r in plan.runs if r.key in self.records] if plan else []
        rest = [k for k in self.records if k not in set(keys)]
        return [self.records[k] for k in keys + rest]

    def columns(self, plan: Plan | None, metrics: Sequence[str]) -> tuple[list[str], list[str]]:
        """(parameter columns, metric columns) of the CSV."""
        params = list(plan.spec.parameters) if plan else []
        for rec in self.records.values():
            for p in rec.get("point", {}):
                if p not in params:
                    params.append(p)
        return params, list(metrics)

    def write_csv(self, plan: Plan | None, metrics: Sequence[str]) -> Path:
        """``runs.csv`` from the record, written whole (temporary file, then renamed)."""
        params, mcols = self.columns(plan, metrics)
        path = self.out / CSV_NAME
        f = io.StringIO(newline="")
        w = csv.writer(f)
        w.writerow(["key", "scenario", *params, "seed", "status", "message", "wall_time_s",
                    "worker", "scenario_hash", *mcols])
        for rec in self.ordered(plan):
            point, m = rec.get("point", {}), rec.get("metrics", {})
            w.writerow([rec["key"], rec["scenario"], *(_cell(point.get(p)) for p in params),
                        _cell(rec.get("seed")), rec["status"], rec.get("message", ""),
                        _cell(rec.get("wall_time_s")), rec.get("worker", ""),
                        rec.get("scenario_hash", ""), *(_cell(m.get(c)) for c in mcols)])
        replace_file(path, f.getvalue())
        return path

    def write_parquet(self, plan: Plan | None) -> Path | None:
        """``runs.parquet`` with every metric (None without pyarrow)."""
        try:
            # deferred: pyarrow (0.24 s) is optional; it ships no type stubs
            import pyarrow as pa  # type: ignore[import-untyped]
            import pyarrow.parquet as pq  # type: ignore[import-untyped]  # deferred: as above
        except ImportError:
            return None
        records = self.ordered(plan)
        params, _ = self.columns(plan, ())
        mkeys = list(dict.fromkeys(k for r in records for k in r.get("metrics", {})))
        cols: dict[str, list[Any]] = {c: [] for c in ("key", "scenario", *params, "seed",
                                                      "status", "message", "wall_time_s",
                                                      "worker", "scenario_hash", *mkeys)}
        for rec in records:
            point, m = rec.get("point", {}), rec.get("metrics", {})
            cols["key"].append(rec["key"])
            cols["scenario"].append(rec["scenario"])
            for p in params:
                v = point.get(p)
                cols[p].append(None if v is None else str(v) if isinstance(v, str) else float(v))
            for c in ("seed", "status", "message", "wall_time_s", "worker", "scenario_hash"):
                cols[c].append(rec.get(c))
            for k in mkeys:
                v = m.get(k)
                cols[k].append(float(v) if v is not None else None)
        table = pa.table({k: pa.array(v) for k, v in cols.items()})
        path = self.out / PARQUET_NAME
        with replacing(path) as f:
            pq.write_table(table, f)
        return path


@contextlib.contextmanager
def signals_deferred() -> Iterator[None]:
    """SIGINT and SIGTERM held back while the record and ``runs.csv`` are updated.

    They are acted on (the previous handlers called, or the signal sent again) once both are
    written, so that Ctrl-C never leaves one without the other. Main thread only (elsewhere: no
    deferral).
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    got: list[int] = []

    def hold(signum: int, frame: Any) -> None:
        got.append(signum)

    old = {s: signal.signal(s, hold) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)
        for signum in dict.fromkeys(got):
            handler = old[signal.Signals(signum)]
            if callable(handler):
                handler(signum, None)      # default_int_handler raises KeyboardInterrupt
            elif handler != signal.SIG_IGN:
                os.kill(os.getpid(), signum)


def _cell(v: Any) -> Any:
    if v is None:
        return ""
    if isinstance(v, float) and not math.isfinite(v):
        return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf")
    return v


def read_records(out: str | Path) -> list[dict[str, Any]]:
    """The latest record of every run in a study folder (``runs.jsonl``)."""
    return list(RunTable(out).records.values()) if (Path(out) / RECORD_NAME).is_file() else []


def flat_rows(records: Iterable[dict[str, Any]]) -> list[dict[str, Any]]:
    """Records as flat dicts (point values and metrics as columns)."""
    out = []
    for rec in records:
        row = {k: v for k, v in rec.items() if k not in ("point", "metrics", "set")}
        row.update(rec.get("point", {}))
        row.update(rec.get("metrics", {}))
        out.append(row)
    return out
