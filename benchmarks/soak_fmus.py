"""Soak test: nothing grows per instantiation, nothing crashes.

Two parts, each in its own process (so that each has a clean baseline):

1. ``fmus``: for each FMU, ``--cycles`` instantiate/step/free cycles in one process through
   fmpy's ``FMU2Slave`` (load the library, instantiate, set up, initialise, 10 steps with the
   inputs at their start values, read the outputs, terminate, free and unload), all FMUs one
   after another in the same process;
2. ``master``: ``--runs`` short runs (``--stop`` s) of the default loop
   (``orchestration/scenarios/default.toml``, five FMUs) in one process through
   :class:`orchestration.cosim.master.Master` on a scenario loaded once.

Printed per part (and per FMU): the resident set size (RSS, after ``gc.collect()``) after the
first cycle, after the first tenth of the cycles and at the end, the growth in percent of the
first, the growth per cycle over the last nine tenths, the cycles or runs done, the failures (an
exception or a status other than OK; a crash of the process is reported with its signal), and
what must not grow per instantiation: ``sys.path``, the reference count of each FMU script's
module dict, the number of live slave classes. The target is a growth under 10 % and no crash.

Memory a program frees only through Python's cyclic collector stays allocated until a full
collection comes (fmpy's ``FMU2Slave`` leaves its ctypes library object and a new ctypes
function type in reference cycles at every load): RSS first rises to that high-water mark, which
is reached within the first tenth of the cycles. ``--collect`` runs ``gc.collect()`` after every
cycle, which leaves only what is really kept.

The FMUs are built into a temporary folder first (``--fmu-dir``: use, or build into, that one),
so that a rebuild of ``fmus/build/`` by someone else cannot interfere.

Usage::

    python benchmarks/soak_fmus.py [--part all|fmus|master] [--cycles 1000] [--runs 1000]
        [--stop 0.05] [--models BiplanePlant ...] [--fmu-dir DIR] [--collect] [--json FILE]
"""
from __future__ import annotations

import argparse
import gc
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

PAGE = os.sysconf("SC_PAGE_SIZE")
#: The FMUs of the default scenario.
DEFAULT_LOOP = ["BiplanePlant", "BiplaneWind", "BiplaneTrajectory", "BiplaneEstimator",
                "BiplaneHC"]


def rss_mb() -> float:
    """Resident set size of this process in MB, after a full garbage collection."""
    gc.collect()
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * PAGE / 1e6


def _growth(first: float, last: float) -> float:
    return round(100.0 * (last - first) / first, 2)


def _slave_class(o: object) -> bool:
    """Is ``o`` a slave class of an FMU script, from any copy of ``biplane_fmu_support`` (the
    master forgets the copy of a run's extraction folder when it removes the folder)?"""
    if not isinstance(o, type):
        return False
    try:
        mro = type.mro(o)
    except TypeError:              # on Python 3.10 ``list[int]`` passes ``isinstance(o, type)``
        return False
    return any(c.__name__ == "BlockSlave" and c.__module__ == "biplane_fmu_support.slave"
               for c in mro[1:])


def _watched() -> dict[str, Any]:
    """What must not grow: sys.path, the script modules' dict reference counts, slave classes
    alive (all copies)."""
    classes = sum(1 for o in gc.get_objects() if _slave_class(o))
    refcounts = {name: sys.getrefcount(vars(m)) for name, m in sorted(sys.modules.items())
                 if name.startswith("biplane_") and name.count(".") == 0
                 and name != "biplane_fmu_support"}
    return {"sys_path": len(sys.path), "slave_classes": classes, "module_dict_refs": refcounts}


def _progress(event: dict[str, Any]) -> None:
    print(json.dumps(event), flush=True)


# -- part 1: instantiate/step/free cycles -------------------------------------------------------
def fmu_cycles(paths: list[Path], cycles: int, steps: int = 10,
               collect: bool = False) -> dict[str, Any]:
    """``cycles`` instantiate/step/free cycles of each FMU in ``paths``, one FMU after another."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    result: dict[str, Any] = {"part": "fmus", "models": {}, "failures": 0}
    first_overall = None
    for path in paths:
        md = read_model_description(str(path))
        folder = extract(str(path))
        ins = [v.valueReference for v in md.modelVariables if v.causality == "input"]
        starts = [float(v.start) for v in md.modelVariables if v.causality == "input"]
        outs = [v.valueReference for v in md.modelVariables if v.causality == "output"]
        model = md.coSimulation.modelIdentifier
        done = failures = 0
        first = None
        t0 = time.perf_counter()
        for k in range(cycles):
            try:
                fmu = FMU2Slave(guid=md.guid, unzipDirectory=folder, modelIdentifier=model,
                                instanceName=f"soak{k}")
                fmu.instantiate()
                try:
                    fmu.setupExperiment(startTime=0.0)
                    fmu.enterInitializationMode()
                    if ins:
                        fmu.setReal(ins, starts)
                    fmu.exitInitializationMode()
                    h = 1e-3
                    for i in range(steps):
                        if ins:
                            fmu.setReal(ins, starts)
                        fmu.doStep(i * h, h)
                        if not all(math.isfinite(y) for y in fmu.getReal(outs)):
                            raise ValueError("an output is not finite")
                    fmu.terminate()
                finally:
                    fmu.freeInstance()           # also unloads the library
            except Exception as e:              # FMICallException, a non-finite output, ...
                failures += 1
                if failures <= 3:
                    _progress({"model": model, "cycle": k, "failure": repr(e)})
            done += 1
            if collect:
                gc.collect()
            if k == 0:
                first = rss_mb()
                first_overall = first if first_overall is None else first_overall
                watched_first = _watched()
            if k + 1 == max(1, cycles // 10):
                tenth = rss_mb()
            if (k + 1) % 100 == 0:
                _progress({"model": model, "cycles": k + 1, "rss_mb": round(rss_mb(), 2)})
        last = rss_mb()
        watched = _watched()
        result["models"][model] = {
            "cycles": done, "failures": failures, "rss_first_mb": round(first, 2),
            "rss_tenth_mb": round(tenth, 2), "rss_last_mb": round(last, 2),
            "growth_percent": _growth(first, last),
            "kb_per_cycle": round((last - tenth) * 1e3 / max(1, done - max(1, cycles // 10)), 3),
            "seconds": round(time.perf_counter() - t0, 1),
            "watched_first": watched_first, "watched_last": watched}
        result["failures"] += failures
    last = rss_mb()
    result.update(collect=collect, rss_first_mb=round(first_overall, 2),
                  rss_last_mb=round(last, 2),
                  growth_percent=_growth(first_overall, last),
                  cycles=sum(m["cycles"] for m in result["models"].values()),
                  watched_last=_watched())
    return result


# -- part 2: short runs of the default loop through the master -----------------------------------
def master_runs(runs: int, stop: float, fmu_dir: Path | None,
                collect: bool = False) -> dict[str, Any]:
    """``runs`` runs of the default scenario shortened to ``stop`` s, one scenario loaded once."""
    from orchestration.api import load_scenario
    from orchestration.cosim.master import Master
    from orchestration.cosim.scenario import Overrides
    from orchestration.project import SCENARIO_DIR

    sc = load_scenario(SCENARIO_DIR / "default.toml", Overrides(stop=stop), fmu_dir=fmu_dir)
    done = failures = steps = 0
    first = None
    t0 = time.perf_counter()
    for k in range(runs):
        try:
            summary = Master(sc).run()
            if summary.status != "ok":
                raise RuntimeError(f"status {summary.status}: {summary.error}")
            steps = summary.steps
        except Exception as e:
            failures += 1
            if failures <= 3:
                _progress({"run": k, "failure": repr(e)})
        done += 1
        if collect:
            gc.collect()
        if k == 0:
            first = rss_mb()
            watched_first = _watched()
        if k + 1 == max(1, runs // 10):
            tenth = rss_mb()
        if (k + 1) % 100 == 0:
            _progress({"runs": k + 1, "rss_mb": round(rss_mb(), 2)})
    last = rss_mb()
    return {"part": "master", "runs": done, "failures": failures, "stop": stop,
            "steps_per_run": steps, "collect": collect,
            "rss_first_mb": round(first, 2), "rss_tenth_mb": round(tenth, 2),
            "rss_last_mb": round(last, 2), "growth_percent": _growth(first, last),
            "kb_per_run": round((last - tenth) * 1e3 / max(1, done - max(1, runs // 10)), 3),
            "seconds": round(time.perf_counter() - t0, 1),
            "watched_first": watched_first, "watched_last": _watched()}


# -- driver ----------------------------------------------------------------------------------------
def _child(args: argparse.Namespace) -> int:
    from orchestration.build import ensure_built
    if args.part == "fmus":
        paths = ensure_built(args.fmu_dir, args.models)
        result = fmu_cycles(paths, args.cycles, collect=args.collect)
    else:
        ensure_built(args.fmu_dir, DEFAULT_LOOP)
        result = master_runs(args.runs, args.stop, args.fmu_dir, collect=args.collect)
    _progress({"result": result})
    return 0


def _run_part(part: str, args: argparse.Namespace) -> dict[str, Any]:
    cmd = [sys.executable, str(Path(__file__).resolve()), "--child", "--part", part,
           "--cycles", str(args.cycles), "--runs", str(args.runs), "--stop", str(args.stop)]
    if args.collect:
        cmd.append("--collect")
    if args.models:
        cmd += ["--models", *args.models]
    if args.fmu_dir is not None:
        cmd += ["--fmu-dir", str(args.fmu_dir)]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True, cwd=ROOT)
    last: dict[str, Any] = {}
    for line in proc.stdout:
        try:
            event = json.loads(line)
        except ValueError:
            continue
        if "result" in event:
            last = event["result"]
        else:
            print(f"  [{part}] {json.dumps(event)}", file=sys.stderr, flush=True)
            last.setdefault("progress", []).append(event)
    proc.wait()
    if proc.returncode != 0 or "part" not in last:
        crash = (f"signal {-proc.returncode}" if proc.returncode < 0
                 else f"exit status {proc.returncode}")
        return {"part": part, "crashed": crash, "progress": last.get("progress", [])}
    last["crashed"] = None
    return last


def _report(r: dict[str, Any]) -> None:
    if r.get("crashed"):
        print(f"{r['part']}: CRASHED ({r['crashed']}); last progress: "
              f"{(r.get('progress') or [None])[-1]}")
        return
    gc_mode = "gc.collect() after every cycle" if r.get("collect") else "automatic gc"
    if r["part"] == "fmus":
        print(f"FMU cycles (instantiate / set up / 10 steps / terminate / free, fmpy FMU2Slave), "
              f"one process, {gc_mode}:")
        print(f"  {'model':<18} {'cycles':>6} {'fail':>4} {'RSS first':>10} {'at 1/10':>9} "
              f"{'RSS end':>9} {'growth':>7} {'kB/cycle':>8} {'s':>6}")
        for name, m in r["models"].items():
            print(f"  {name:<18} {m['cycles']:>6} {m['failures']:>4} {m['rss_first_mb']:>8.1f}MB "
                  f"{m['rss_tenth_mb']:>7.1f}MB {m['rss_last_mb']:>7.1f}MB "
                  f"{m['growth_percent']:>6.2f}% {m['kb_per_cycle']:>8.2f} {m['seconds']:>6.1f}")
        print(f"  all {r['cycles']} cycles: RSS {r['rss_first_mb']:.1f} MB after the first, "
              f"{r['rss_last_mb']:.1f} MB at the end: {r['growth_percent']:+.2f} %, "
              f"{r['failures']} failures, no crash")
        w = r["watched_last"]
        print(f"  at the end: sys.path {w['sys_path']} entries, {w['slave_classes']} slave "
              f"classes, module dict references {w['module_dict_refs']}")
    else:
        print(f"Master runs (default loop, {r['stop']} s = {r['steps_per_run']} base steps, five "
              f"FMUs), one process, {gc_mode}:")
        print(f"  {r['runs']} runs, {r['failures']} failures, no crash: RSS "
              f"{r['rss_first_mb']:.1f} MB after the first run, {r['rss_tenth_mb']:.1f} MB after "
              f"a tenth, {r['rss_last_mb']:.1f} MB at the end: {r['growth_percent']:+.2f} % "
              f"({r['kb_per_run']:.2f} kB per run after a tenth), {r['seconds']:.0f} s")
        w0, w = r["watched_first"], r["watched_last"]
        print(f"  sys.path {w0['sys_path']} -> {w['sys_path']} entries, slave classes "
              f"{w0['slave_classes']} -> {w['slave_classes']}, module dict references "
              f"{w0['module_dict_refs']} -> {w['module_dict_refs']}")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--part", choices=("all", "fmus", "master"), default="all")
    p.add_argument("--cycles", type=int, default=1000, help="cycles per FMU (default 1000)")
    p.add_argument("--runs", type=int, default=1000, help="master runs (default 1000)")
    p.add_argument("--stop", type=float, default=0.05, help="stop time of a run, s (0.05)")
    p.add_argument("--models", nargs="*", default=None, help="FMUs of part 1 (default: all)")
    p.add_argument("--fmu-dir", type=Path, default=None,
                   help="where the FMUs are (built if missing; default fmus/build/)")
    p.add_argument("--collect", action="store_true",
                   help="gc.collect() after every cycle or run (what is really kept)")
    p.add_argument("--json", type=Path, default=None, help="write the results as JSON")
    p.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if args.child:
        return _child(args)
    parts = ["fmus", "master"] if args.part == "all" else [args.part]
    with tempfile.TemporaryDirectory(prefix="biplane_soak_") as tmp:
        if args.fmu_dir is None:          # a private build: nobody rebuilds it during the soak
            from components.catalog import MODELS
            from orchestration.build import build_fmus
            needed = set(args.models or MODELS) if "fmus" in parts else set()
            needed |= set(DEFAULT_LOOP) if "master" in parts else set()
            args.fmu_dir = Path(tmp)
            build_fmus(args.fmu_dir, [m for m in MODELS if m in needed])
        results = [_run_part(part, args) for part in parts]
    for r in results:
        _report(r)
    if args.json is not None:
        args.json.write_text(json.dumps(results, indent=2))
    bad = [r for r in results if r.get("crashed") or r.get("failures")
           or r.get("growth_percent", 0) >= 10.0]
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
