"""Benchmark: each block stepped alone by ``BlockStepper``, in microseconds per 1 ms step.

Every block of ``components.catalog`` is built with its default parameters, given its default
(start) inputs, initialised, and stepped over ``--steps`` communication steps of ``--step`` s the
way the FMU slave and the in-process backend step it: ``step(t, h)`` (RK4 sub-steps, sampled
updates) followed by ``outputs()``, once with the default inputs held and once with the inputs
varied slightly at every step (1e-4 relative, slow sines), as in a loop where no cache of
identical inputs or states hits. Prints microseconds of CPU time (``time.process_time``: the
time a process waits for a core on a loaded machine is not counted) per step, the fastest of
``--repeat`` runs.

``--compare DIR`` compares this ``components`` with another copy (``DIR/components``, e.g.
extracted by ``git archive <commit> components | tar -x -C DIR``) in one run: each block is timed
in fresh subprocesses that alternate between the two copies, so that both see the same load,
and the table gives both times and their ratio.

``--instructions`` counts instead of timing: each block's varied-input run is executed under
valgrind's callgrind twice, with ``--steps`` steps (default 1000 here) and with none, and the
difference of the instruction counts per step is printed (with ``--compare``, for both copies;
both runs step a copy of the block once first, so that one-time work such as generating the
fused RK4 step is not counted, as in the timings).
Counts do not depend on the machine's load, so they compare two versions on a shared machine
where times scatter by 30 % (the count of one Python bytecode is the same from run to run; a
C function of libm or the allocator may take another path, so expect a few tenths of a percent).
A garbage collection of the older generations that falls inside the counted steps in one run
and not in the other adds its whole cost to them: ``--no-gc`` counts with the collector off
(``gc.disable()`` in both runs), the cost of the block's own code.

Usage::

    python benchmarks/bench_blocks.py [--steps 20000] [--repeat 5] [--step 0.001]
        [--only BiplanePlant,BiplaneHC] [--compare DIR] [--instructions [--no-gc]]
"""
from __future__ import annotations

import argparse
import copy
import gc
import json
import math
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import components
from components.catalog import MODELS, block_class
from components.stepping import BlockStepper


def varied_inputs(starts: list[float], steps: int) -> list[list[float]]:
    """One input vector per step: the start values plus a small slow wobble (1e-4 of each
    value, or 1e-4 for a zero one), so that no cache of identical inputs or states hits."""
    return [[v + 1e-4 * (abs(v) or 1.0) * math.sin(0.01 * n + j) for j, v in enumerate(starts)]
            for n in range(steps)]


def time_block(model: str, steps: int, h: float, with_outputs: bool, vary: bool,
               run: int | None = None) -> float:
    """CPU seconds per step of ``model`` (default parameters, default or varied inputs);
    ``run`` steps only that many of the ``steps`` prepared (for --instructions)."""
    stepper = BlockStepper(block_class(model)())
    inputs = varied_inputs(stepper.u, steps) if vary and stepper.u else None
    stepper.initialize()
    # one step of a copy first: one-time work (the RK4 step fused with the block's derivative,
    # generated on a block's first step) is not counted
    copy.deepcopy(stepper).step(0.0, h)
    step, outputs, set_inputs = stepper.step, stepper.outputs, stepper.set_inputs
    t0 = time.process_time()
    for n in range(steps if run is None else run):
        if inputs:
            set_inputs(inputs[n])
        step(n * h, h)
        if with_outputs:
            outputs()
    return (time.process_time() - t0) / steps


#: The two measurements of a block: default inputs, and inputs varied every step.
CASES = (("default inputs", False), ("varied inputs", True))


def measure(model: str, args: argparse.Namespace) -> list[float]:
    """Seconds per step + outputs of ``model``, one run per case of :data:`CASES`."""
    return [time_block(model, args.steps, args.step, True, vary) for _, vary in CASES]


def _subprocess_times(path: str | None, model: str, args: argparse.Namespace) -> list[float]:
    """:func:`measure` in a fresh Python whose ``components`` comes from ``path`` (None: this
    one)."""
    env = dict(os.environ)
    root = str(Path(__file__).resolve().parent.parent)
    env["PYTHONPATH"] = os.pathsep.join([p for p in (path, root) if p])
    out = subprocess.run([sys.executable, __file__, "--only", model, "--repeat", "1",
                          "--steps", str(args.steps), "--step", str(args.step), "--json"],
                         env=env, capture_output=True, text=True, check=True).stdout
    return json.loads(out)[model]


def _instructions(path: str | None, model: str, args: argparse.Namespace) -> float:
    """Instructions per step (step + outputs, varied inputs) of ``model`` under callgrind,
    ``components`` from ``path`` (None: this one): the count of a run of ``args.steps`` steps
    minus that of a run of none."""
    env = dict(os.environ)
    root = str(Path(__file__).resolve().parent.parent)
    env["PYTHONPATH"] = os.pathsep.join([p for p in (path, root) if p])
    counts = []
    for steps in (0, args.steps):        # the same inputs prepared, none or all stepped
        run = subprocess.run(["valgrind", "--tool=callgrind", "--callgrind-out-file=/dev/null",
                              sys.executable, __file__, "--only", model, "--steps",
                              str(args.steps), "--step", str(args.step), "--run", str(steps),
                              *(["--no-gc"] if args.no_gc else [])],
                             env=env, capture_output=True, text=True, check=True)
        line = next(ln for ln in run.stderr.splitlines() if "Collected" in ln)
        counts.append(int(line.split()[-1]))
    return (counts[1] - counts[0]) / args.steps


def instructions(args: argparse.Namespace, models: list[str]) -> int:
    """The table of instructions per step (this ``components``, and the copy in
    ``args.compare`` if given)."""
    if shutil.which("valgrind") is None:
        print("--instructions needs valgrind (Debian package valgrind)", file=sys.stderr)
        return 1
    other = str(Path(args.compare).resolve()) if args.compare else None
    print(f"instructions per {args.step * 1e3:g} ms step (step + outputs, varied inputs), "
          f"callgrind, {args.steps} steps" + (", garbage collector off" if args.no_gc else "")
          + (f"; before = {other}/components" if other else ""))
    print(f"  {'block':<18}" + (f" {'before':>12} {'after':>12} {'ratio':>6}" if other
                                 else f" {'instructions':>12}"))
    sums = [0.0, 0.0]
    for model in models:
        after = _instructions(None, model, args)
        sums[1] += after
        if other is None:
            print(f"  {model:<18} {after:12,.0f}")
            continue
        before = _instructions(other, model, args)
        sums[0] += before
        print(f"  {model:<18} {before:12,.0f} {after:12,.0f} {before / after:6.2f}")
    if other is None:
        print(f"  {'sum':<18} {sums[1]:12,.0f}")
    else:
        print(f"  {'sum':<18} {sums[0]:12,.0f} {sums[1]:12,.0f} {sums[0] / sums[1]:6.2f}")
    return 0


def compare(args: argparse.Namespace, models: list[str]) -> int:
    """The table of this ``components`` against the copy in ``args.compare``."""
    other = str(Path(args.compare).resolve())
    print(f"us per {args.step * 1e3:g} ms step (step + outputs), best of {args.repeat} "
          f"alternating runs of {args.steps} steps:\n  before = {other}/components, after = "
          f"{Path(components.__file__).parent}")
    head = "".join(f"   {label + ': before':>23} {'after':>7} {'ratio':>6}" for label, _ in CASES)
    print(f"  {'block':<18}{head}")
    sums = [[0.0, 0.0] for _ in CASES]
    for model in models:
        before, after = [float("inf")] * len(CASES), [float("inf")] * len(CASES)
        for _ in range(max(1, args.repeat)):
            before = [min(a, b) for a, b in zip(before, _subprocess_times(other, model, args))]
            after = [min(a, b) for a, b in zip(after, _subprocess_times(None, model, args))]
        row = ""
        for i, (b, a) in enumerate(zip(before, after)):
            sums[i][0] += b
            sums[i][1] += a
            row += f"   {1e6 * b:23.2f} {1e6 * a:7.2f} {b / a:6.2f}"
        print(f"  {model:<18}{row}")
    print(f"  {'sum':<18}" + "".join(f"   {1e6 * b:23.2f} {1e6 * a:7.2f} {b / a:6.2f}"
                                     for b, a in sums))
    return 0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--steps", type=int, default=20000, help="communication steps per run")
    ap.add_argument("--repeat", type=int, default=5, help="runs per block; the fastest counts")
    ap.add_argument("--step", type=float, default=0.001, help="communication step, s")
    ap.add_argument("--only", default="", help="comma-separated model names (default: all)")
    ap.add_argument("--compare", metavar="DIR", default=None,
                    help="compare with the components package in DIR (DIR/components)")
    ap.add_argument("--instructions", action="store_true",
                    help="count instructions per step under valgrind's callgrind instead of "
                    "timing (default --steps 1000)")
    ap.add_argument("--no-gc", action="store_true",
                    help="with --instructions: count with the garbage collector off")
    ap.add_argument("--json", action="store_true", help=argparse.SUPPRESS)  # for --compare
    ap.add_argument("--run", type=int, default=None, help=argparse.SUPPRESS)  # --instructions
    args = ap.parse_args(argv)
    models = [m for m in MODELS if not args.only or m in args.only.split(",")]
    if args.instructions:
        if args.steps == ap.get_default("steps"):
            args.steps = 1000
        return instructions(args, models)
    if args.compare:
        return compare(args, models)
    if args.run is not None:             # one varied-input run, for --instructions
        if args.no_gc:
            gc.disable()
        for m in models:
            time_block(m, args.steps, args.step, True, True, args.run)
        return 0
    if args.json:
        print(json.dumps({m: measure(m, args) for m in models}))
        return 0
    print(f"components from {Path(components.__file__).parent} (digest "
          f"{components.source_digest()}); us per {args.step * 1e3:g} ms step (step + "
          f"outputs), best of {args.repeat} runs of {args.steps} steps")
    print(f"  {'block':<18}" + "".join(f" {label:>15}" for label, _ in CASES))
    sums = [0.0] * len(CASES)
    for model in models:
        best = [float("inf")] * len(CASES)
        for _ in range(max(1, args.repeat)):
            best = [min(a, b) for a, b in zip(best, measure(model, args))]
        sums = [a + b for a, b in zip(sums, best)]
        print(f"  {model:<18}" + "".join(f" {1e6 * v:15.2f}" for v in best))
    print(f"  {'sum':<18}" + "".join(f" {1e6 * v:15.2f}" for v in sums))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
