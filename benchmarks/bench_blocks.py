"""Benchmark: each block stepped alone by ``BlockStepper``, in microseconds per 1 ms step.

Every block of ``components.catalog`` is built with its default parameters, given its default
(start) inputs, initialised, and stepped over ``--steps`` communication steps of ``--step`` s the
way the FMU slave and the in-process backend step it: ``step(t, h)`` (RK4 sub-steps, sampled
updates) followed by ``outputs()``. Prints the time per step of ``step`` alone and of ``step`` +
``outputs``, the fastest of ``--repeat`` runs (on a shared machine the fastest is the least
disturbed one).

To compare two versions of ``components`` in one run on the same machine, put the other copy
first on the path, e.g. ``PYTHONPATH=/tmp/old python benchmarks/bench_blocks.py`` with
``/tmp/old/components`` extracted by ``git archive <commit> components | tar -x -C /tmp/old``.

Usage::

    python benchmarks/bench_blocks.py [--steps 20000] [--repeat 5] [--step 0.001]
        [--only BiplanePlant,BiplaneHC]
"""
from __future__ import annotations

import argparse
import time
from pathlib import Path

import components
from components.catalog import MODELS, block_class
from components.stepping import BlockStepper


def time_block(model: str, steps: int, h: float, with_outputs: bool) -> float:
    """Seconds per step of ``model`` (default parameters and inputs) over ``steps`` steps."""
    stepper = BlockStepper(block_class(model)())
    stepper.initialize()
    step, outputs = stepper.step, stepper.outputs
    t0 = time.perf_counter()
    if with_outputs:
        for n in range(steps):
            step(n * h, h)
            outputs()
    else:
        for n in range(steps):
            step(n * h, h)
    return (time.perf_counter() - t0) / steps


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--steps", type=int, default=20000, help="communication steps per run")
    ap.add_argument("--repeat", type=int, default=5, help="runs per block; the fastest counts")
    ap.add_argument("--step", type=float, default=0.001, help="communication step, s")
    ap.add_argument("--only", default="", help="comma-separated model names (default: all)")
    args = ap.parse_args(argv)
    models = [m for m in MODELS if not args.only or m in args.only.split(",")]
    print(f"components from {Path(components.__file__).parent} (digest "
          f"{components.source_digest()}); {args.steps} steps of {args.step * 1e3:g} ms, best of "
          f"{args.repeat}")
    print(f"  {'block':<20} {'step us':>9} {'step+outputs us':>16}")
    total = {False: 0.0, True: 0.0}
    for model in models:
        best = {}
        for with_outputs in (False, True):
            best[with_outputs] = min(time_block(model, args.steps, args.step, with_outputs)
                                     for _ in range(max(1, args.repeat)))
            total[with_outputs] += best[with_outputs]
        print(f"  {model:<20} {1e6 * best[False]:9.2f} {1e6 * best[True]:16.2f}")
    print(f"  {'sum':<20} {1e6 * total[False]:9.2f} {1e6 * total[True]:16.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
