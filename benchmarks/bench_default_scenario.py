"""Benchmark: the default scenario through FMI, and the same components without FMI.

Runs ``orchestration/scenarios/default.toml`` (180 s at a 1 ms base step unless ``--stop`` is
given) twice with the same master loop, Gauss-Seidel order and recording:

1. through the FMUs (fmpy, ``fmi2SetReal`` / ``fmi2DoStep`` / ``fmi2GetReal`` per instance);
2. in-process: the same ``components`` blocks stepped by ``BlockStepper`` without FMI.

Prints each run's wall time (whole run: loading, instantiation, initialisation, stepping,
recording), CPU time and stepping time, base steps per second, and the ratio of the FMU run's
wall time to the in-process one (the FMI overhead). On a shared machine use ``--repeat`` (the
runs alternate and the fastest of each backend counts) and compare the CPU times too.

Usage::

    python benchmarks/bench_default_scenario.py [--stop 180] [--repeat 1] [--fmu-dir DIR]
        [--keep DIR]
"""
from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from orchestration.cli import SCENARIO_DIR
from orchestration.master import Master
from orchestration.scenario import Overrides, load_scenario


def run(backend: str, stop: float | None, out: Path, fmu_dir: Path | None,
        order: list[str] | None = None) -> dict:
    """Load and run the default scenario once; wall and CPU times (s), summary, order."""
    w0, c0 = time.perf_counter(), time.process_time()
    sc = load_scenario(SCENARIO_DIR / "default.toml", Overrides(stop=stop, order=order),
                       fmu_dir=fmu_dir, backend=backend)
    master = Master(sc, out)
    summary = master.run()
    return {"wall": time.perf_counter() - w0, "cpu": time.process_time() - c0,
            "summary": summary, "order": master.order}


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
    args = ap.parse_args(argv)

    # build missing or stale FMUs outside the timed runs
    load_scenario(SCENARIO_DIR / "default.toml", Overrides(stop=args.stop), fmu_dir=args.fmu_dir)
    fmu_runs, ip_runs = [], []
    with tempfile.TemporaryDirectory(prefix="bench_default_") as tmp:
        root = args.keep or Path(tmp)
        for i in range(max(1, args.repeat)):
            fmu_runs.append(run("fmu", args.stop, root / f"fmu{i}", args.fmu_dir))
            ip_runs.append(run("inprocess", args.stop, root / f"inprocess{i}", args.fmu_dir,
                               fmu_runs[0]["order"]))
    f, p = best(fmu_runs), best(ip_runs)
    n = f["summary"].steps
    print(f"default scenario: {n} base steps of 1 ms ({n / 1000:g} s simulated), 5 instances, "
          f"Gauss-Seidel order {' -> '.join(f['order'])}; best of {len(fmu_runs)}")
    for label, r in (("FMUs (fmpy, FMI 2.0)", f), ("in-process (no FMI)", p)):
        s = r["summary"]
        print(f"  {label:<22} wall {r['wall']:7.2f} s   CPU {r['cpu']:7.2f} s   stepping "
              f"{s.loop_time:7.2f} s   {s.steps_per_second:6.0f} steps/s   "
              f"{1e6 * s.loop_time / n:6.1f} us/step")
    print(f"  FMU / in-process ratio: wall time {f['wall'] / p['wall']:.2f}, CPU time "
          f"{f['cpu'] / p['cpu']:.2f}, stepping "
          f"{f['summary'].loop_time / p['summary'].loop_time:.2f}"
          f"; FMI overhead {1e6 * (f['summary'].loop_time - p['summary'].loop_time) / n:.1f} us "
          f"per base step")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
