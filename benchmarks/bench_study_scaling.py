"""Scaling of a study: the same 8-run study on 1 and 2 local workers and on a 2-worker Dask
cluster on the loopback interface.

Usage::

    python benchmarks/bench_study_scaling.py [--stop 20] [--backend fmu|inprocess] [--runs 8]

The study is ``orchestration/scenarios/default.toml`` with ``estimator.L_position`` at --runs
values, each run ``--stop`` s long. Each configuration runs it into a fresh folder; the Dask
cluster (``dask scheduler`` and two ``dask worker --nthreads 1 --no-nanny`` subprocesses) is
started before its timing starts, as an existing cluster would be; it runs twice, with Dask's
statistical profiler on (Dask's default) and off (``DASK_DISTRIBUTED__WORKER__PROFILE__ENABLED=
False`` in the workers' environment). Printed per configuration:
wall time of the study (planning, checks and summary included), the sum of the runs' own wall
times, the speed-up over 1 worker, and the overhead per run:
(wall time x workers - sum of run times) / runs, the time per run a worker is not simulating
(process start and imports, scheduling, shipping the task and the result, the table).
The FMUs are built before the first timing.
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from orchestration.study.engine import run_study  # noqa: E402
from orchestration.study.spec import from_args  # noqa: E402
from orchestration.study.table import RunTable  # noqa: E402

BIN = Path(sys.executable).parent


def start_cluster(folder: Path, n: int, profile: bool = True
                  ) -> tuple[str, list[subprocess.Popen]]:
    """A loopback scheduler and ``n`` one-thread workers (``profile=False``: without Dask's
    statistical profiler, which samples the worker thread every 10 ms); returns (address,
    processes)."""
    env = dict(os.environ, DASK_DISTRIBUTED__WORKER__PROFILE__ENABLED=str(profile))
    sched_file = folder / "scheduler.json"
    procs = [subprocess.Popen([str(BIN / "dask"), "scheduler", "--host", "127.0.0.1", "--port",
                               "0", "--no-dashboard", "--scheduler-file", str(sched_file)],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                              start_new_session=True, cwd=folder)]
    while not sched_file.is_file():
        time.sleep(0.1)
    time.sleep(0.3)
    address = json.loads(sched_file.read_text())["address"]
    for i in range(n):
        procs.append(subprocess.Popen(
            [str(BIN / "dask"), "worker", address, "--nthreads", "1", "--no-nanny",
             "--no-dashboard", "--host", "127.0.0.1", "--local-directory", str(folder / f"w{i}")],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True,
            cwd=folder, env=env))
    from distributed import Client
    with Client(address, set_as_default=False) as c:
        c.wait_for_workers(n, timeout=120)
    return address, procs


def stop_cluster(procs: list[subprocess.Popen]) -> None:
    for p in reversed(procs):
        try:
            os.killpg(p.pid, signal.SIGTERM)
        except ProcessLookupError:
            pass
    for p in procs:
        try:
            p.wait(timeout=15)
        except subprocess.TimeoutExpired:      # a worker still trying to say goodbye
            os.killpg(p.pid, signal.SIGKILL)
            p.wait()


def one(spec, out: Path, workers: int, backend: str, scheduler: str | None = None) -> dict:
    shutil.rmtree(out, ignore_errors=True)
    t0 = time.perf_counter()
    run_study(spec, out, workers=None if scheduler else workers, scheduler=scheduler,
              backend=backend, progress=False, summary=False, log=None)
    wall = time.perf_counter() - t0
    recs = list(RunTable(out).records.values())
    assert len(recs) == len(spec.groups[0]) and all(r["status"] == "ok" for r in recs), recs
    busy = sum(r["wall_time_s"] for r in recs)
    return {"wall": wall, "busy": busy, "workers": workers,
            "overhead": (wall * workers - busy) / len(recs)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--stop", type=float, default=20.0)
    ap.add_argument("--backend", choices=("fmu", "inprocess"), default="fmu")
    ap.add_argument("--runs", type=int, default=8)
    args = ap.parse_args()
    values = ",".join(f"{2.0 + i:g}" for i in range(args.runs))
    spec = from_args(ROOT / "orchestration" / "scenarios" / "default.toml",
                     [f"estimator.L_position={values}"], stop=args.stop)
    if args.backend == "fmu":
        from orchestration.build import ensure_built
        ensure_built()
    print(f"{args.runs} runs of the default scenario, {args.stop:g} s each, backend "
          f"{args.backend}; {os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.2f}")
    rows = []
    with tempfile.TemporaryDirectory(prefix="bench_study_") as tmp:
        t = Path(tmp)
        rows.append(("1 local worker", one(spec, t / "w1", 1, args.backend)))
        rows.append(("2 local workers", one(spec, t / "w2", 2, args.backend)))
        for profile in (True, False):
            folder = t / f"cluster-{profile}"
            folder.mkdir()
            address, procs = start_cluster(folder, 2, profile)
            try:
                rows.append((f"Dask, 2 workers{'' if profile else ', no profiler'}",
                             one(spec, t / f"dask-{profile}", 2, args.backend,
                                 scheduler=address)))
            finally:
                stop_cluster(procs)
    base = rows[0][1]["wall"]
    print(f"{'configuration':<32} {'wall (s)':>9} {'runs (s)':>9} {'speed-up':>9} "
          f"{'overhead/run (s)':>17}")
    for name, r in rows:
        print(f"{name:<32} {r['wall']:>9.2f} {r['busy']:>9.2f} {base / r['wall']:>9.2f} "
              f"{r['overhead']:>17.3f}")
    print(f"load average after: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
