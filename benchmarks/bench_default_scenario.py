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

Usage::

    python benchmarks/bench_default_scenario.py [--stop 180] [--repeat 1] [--fmu-dir DIR]
        [--keep DIR] [--no-stats]
"""
from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from orchestration.cli import SCENARIO_DIR
from orchestration.master import Master
from orchestration.results import format_statistics
from orchestration.scenario import Overrides, load_scenario


def run(backend: str, stop: float | None, out: Path, fmu_dir: Path | None,
        order: list[str] | None = None, time_calls: bool = False) -> dict:
    """Load and run the default scenario once; wall and CPU times (s), summary, order."""
    w0, c0 = time.perf_counter(), time.process_time()
    sc = load_scenario(SCENARIO_DIR / "default.toml", Overrides(stop=stop, order=order),
                       fmu_dir=fmu_dir, backend=backend)
    master = Master(sc, out, time_calls=time_calls)
    summary = master.run()
    return {"wall": time.perf_counter() - w0, "cpu": time.process_time() - c0,
            "summary": summary, "order": master.order,
            "loop_cpu": summary.statistics["loop_cpu_s"],
            "models": {n: i.model_name for n, i in sc.instances.items()}}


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
    args = ap.parse_args(argv)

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
