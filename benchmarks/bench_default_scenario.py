"""Benchmark: the default scenario through FMI, and the same components without FMI.

Runs ``orchestration/scenarios/default.toml`` (180 s at a 1 ms base step unless ``--stop`` is
given) twice with the same master loop, Gauss-Seidel order and recording:

1. through the FMUs (fmpy, ``fmi2SetReal`` / ``fmi2DoStep`` / ``fmi2GetReal`` per instance);
2. in-process: the same ``components`` blocks stepped by ``BlockStepper`` without FMI.

Prints each run's wall time (whole run: loading, instantiation, initialisation, stepping,
recording), CPU time and stepping time (wall and CPU), base steps per second, and the ratio of
the FMU run's wall time to the in-process one (the FMI overhead). On a shared machine use
``--repeat`` (the runs alternate and the fastest of each backend counts) and compare the CPU
times too.

A third run goes through the FMUs with every call timed (``biplane-cosim run --stats``): its
run statistics table (per instance the time per ``fmi2SetReal`` / ``fmi2DoStep`` /
``fmi2GetReal``, its share of the loop, the master's own share) is printed, and its stepping CPU
time against the untimed FMU run's gives the cost of the timing (``--no-stats`` skips it).

``--master`` measures instead the master's own cost per base step: the default scenario is
instantiated and initialised through the real FMUs, then every ``fmi2SetReal``,
``fmi2GetReal`` and ``fmi2DoStep`` of the stepping loop is a C function that returns
``fmi2OK`` (compiled with ``cc``), and 50,000 base steps (``--steps``) are timed in CPU time,
best of three: without recording, with the CSV row every 10 steps, and with the calls timed.

Usage::

    python benchmarks/bench_default_scenario.py [--stop 180] [--repeat 1] [--fmu-dir DIR]
        [--keep DIR] [--no-stats]
    python benchmarks/bench_default_scenario.py --master [--steps 50000] [--algorithm A]
"""
from __future__ import annotations

import argparse
import ctypes
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

from orchestration.api import load_scenario
from orchestration.cosim.master import Master
from orchestration.cosim.observers import CsvRecorder
from orchestration.cosim.run_statistics import format_statistics
from orchestration.cosim.scenario import Overrides
from orchestration.project import SCENARIO_DIR


def run(backend: str, stop: float | None, out: Path, fmu_dir: Path | None,
        order: list[str] | None = None, time_calls: bool = False) -> dict:
    """Load and run the default scenario once; wall and CPU times (s), summary, order."""
    w0, c0 = time.perf_counter(), time.process_time()
    sc = load_scenario(SCENARIO_DIR / "default.toml", Overrides(stop=stop, order=order),
                       fmu_dir=fmu_dir, backend=backend)
    master = Master(sc, [CsvRecorder(out)], time_calls=time_calls)
    summary = master.run()
    return {"wall": time.perf_counter() - w0, "cpu": time.process_time() - c0,
            "summary": summary, "order": master.order,
            "loop_cpu": summary.statistics["loop_cpu_s"],
            "models": {n: i.model_name for n, i in sc.instances.items()}}


_STUB = """
#include <stddef.h>
int fmi2SetReal(void *c, const unsigned *vr, size_t n, const double *v) { return 0; }
int fmi2GetReal(void *c, const unsigned *vr, size_t n, double *v) { return 0; }
int fmi2DoStep(void *c, double t, double h, int no_set_state_prior) { return 0; }
"""


def master_cost(steps: int, algorithm: str | None, fmu_dir: Path | None) -> int:
    """Print the master's own CPU time per base step, every FMI call of the loop a stub."""
    from orchestration.cosim.master import _Run
    from orchestration.cosim.observers import RunStart

    if shutil.which("cc") is None:
        print("--master needs a C compiler (cc) for the stub FMI functions")
        return 1
    sc = load_scenario(SCENARIO_DIR / "default.toml",
                       Overrides(stop=(steps + 1) * 0.001, algorithm=algorithm), fmu_dir=fmu_dir)
    with tempfile.TemporaryDirectory(prefix="bench_master_") as tmp_name:
        tmp = Path(tmp_name)
        (tmp / "stub.c").write_text(_STUB)
        subprocess.run(["cc", "-O2", "-shared", "-fPIC", "-o", str(tmp / "stub.so"),
                        str(tmp / "stub.c")], check=True)
        stub = ctypes.CDLL(str(tmp / "stub.so"))
        csv = CsvRecorder(tmp / "out")
        master = Master(sc, [csv])
        run = _Run()
        sims = run.sims
        master._make_simulators(tmp, sims)       # the master's own set-up, real FMUs
        try:
            master._initialise(run, None)
            dlls = {name: sim._fmu.dll for name, sim in sims.items()}
            for sim in sims.values():            # hot_calls() binds the stub's functions
                sim._fmu.dll = stub
            algo = master.algorithm
            plan = algo.plan()
            for sim, dll in zip(sims.values(), dlls.values()):
                sim._fmu.dll = dll
            csv.run_started(RunStart(sc, master.order, master.notes, {}, algo.row_formatter()))
            record, record_rows = master._recorders()
            print(f"the master's own CPU time per base step of the default scenario "
                  f"({sc.simulation.algorithm}, 5 instances, every FMI call of the loop a stub "
                  f"returning fmi2OK; best of 3 x {steps} steps):")
            for label, rec, timed in (("no recording", None, False),
                                      ("CSV row every 10 steps", record, False),
                                      ("CSV, calls timed (--stats)", record, True)):
                times = []
                for _ in range(3):
                    c0 = time.process_time()
                    algo.advance(0, steps, plan, [0], rec, timed,
                                 record_rows if rec else None)
                    times.append(time.process_time() - c0)
                print(f"  {label:<28} {1e6 * min(times) / steps:6.2f} us")
            assert csv.writer is not None
            csv.writer.close("ok")
        finally:
            master._cleanup(sims, tmp)
    return 0


def best(runs: list[dict]) -> dict:
    """The run with the least wall time (the least disturbed by other processes)."""
    return min(runs, key=lambda r: r["wall"])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--stop", type=float, default=None, help="stop time, s (default: the file's)")
    ap.add_argument("--repeat", type=int, default=1,
                    help="runs of each backend, alternated; the fastest of each is reported")
    ap.add_argument("--fmu-dir", type=Path, default=None)
    ap.add_argument("--keep", type=Path, default=None, help="keep the results in this folder")
    ap.add_argument("--no-stats", action="store_true",
                    help="no third run with every call timed (no statistics table)")
    ap.add_argument("--master", action="store_true",
                    help="only the master's own cost per base step (stub FMI calls)")
    ap.add_argument("--steps", type=int, default=50000, help="base steps of --master")
    ap.add_argument("--algorithm", choices=("jacobi", "gauss-seidel"), default=None,
                    help="--master: the algorithm (default: the file's)")
    args = ap.parse_args(argv)
    if args.master:
        return master_cost(args.steps, args.algorithm, args.fmu_dir)

    # build missing or stale FMUs outside the timed runs
    load_scenario(SCENARIO_DIR / "default.toml", Overrides(stop=args.stop), fmu_dir=args.fmu_dir)
    fmu_runs, ip_runs, timed_runs = [], [], []
    with tempfile.TemporaryDirectory(prefix="bench_default_") as tmp:
        root = args.keep or Path(tmp)
        for i in range(max(1, args.repeat)):
            fmu_runs.append(run("fmu", args.stop, root / f"fmu{i}", args.fmu_dir))
            ip_runs.append(run("inprocess", args.stop, root / f"inprocess{i}", args.fmu_dir,
                               fmu_runs[0]["order"]))
            if not args.no_stats:
                timed_runs.append(run("fmu", args.stop, root / f"fmu_timed{i}", args.fmu_dir,
                                      time_calls=True))
    f, p = best(fmu_runs), best(ip_runs)
    n = f["summary"].steps
    print(f"default scenario: {n} base steps of 1 ms ({n / 1000:g} s simulated), 5 instances, "
          f"Gauss-Seidel order {' -> '.join(f['order'])}; best of {len(fmu_runs)}")
    rows = [("FMUs (fmpy, FMI 2.0)", f), ("in-process (no FMI)", p)]
    if timed_runs:
        rows.append(("FMUs, calls timed", best(timed_runs)))
    for label, r in rows:
        s = r["summary"]
        print(f"  {label:<22} wall {r['wall']:7.2f} s   CPU {r['cpu']:7.2f} s   stepping "
              f"{s.loop_time:7.2f} s (CPU {r['loop_cpu']:7.2f} s)   {s.steps_per_second:6.0f} "
              f"steps/s   {1e6 * s.loop_time / n:6.1f} us/step")
    print(f"  FMU / in-process ratio: wall time {f['wall'] / p['wall']:.2f}, CPU time "
          f"{f['cpu'] / p['cpu']:.2f}, stepping "
          f"{f['summary'].loop_time / p['summary'].loop_time:.2f} (CPU "
          f"{f['loop_cpu'] / p['loop_cpu']:.2f})"
          f"; FMI overhead {1e6 * (f['summary'].loop_time - p['summary'].loop_time) / n:.1f} us "
          f"per base step")
    if timed_runs:
        t = best(timed_runs)
        # the least stepping CPU of each: the least disturbed runs
        untimed = min(r["loop_cpu"] for r in fmu_runs)
        timed = min(r["loop_cpu"] for r in timed_runs)
        print(f"  cost of timing every call: stepping CPU {timed:.2f} s against {untimed:.2f} s "
              f"untimed ({100 * (timed / untimed - 1):+.1f} %, "
              f"{1e6 * (timed - untimed) / n:+.1f} us per base step)")
        print()
        print("run statistics of the timed FMU run (biplane-cosim run --stats):")
        print(format_statistics(t["summary"].statistics, t["models"]))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
