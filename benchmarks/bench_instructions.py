"""Instructions per base step of the default scenario, counted by valgrind's callgrind.

Instruction counts do not depend on what else the shared cores are doing, so two trees can be
compared in one sitting: the scenario is run to ``--short`` and to ``--long`` seconds under
callgrind (``biplane-cosim run ... --no-plots --quiet``, ``PYTHONHASHSEED=0``), and the
difference divided by the base steps between them is the cost of one base step, recording
included. ``--tree DIR`` runs another checkout's code (its FMUs are built first, outside
valgrind); ``--backend inprocess`` counts the same loop without FMI.

    python benchmarks/bench_instructions.py                      # this tree
    python benchmarks/bench_instructions.py --tree ../wt-base    # another checkout
"""
from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent.parent


def run(tree: Path, stop: float, out: Path, backend: str, valgrind: bool,
        no_gc: Path | None = None) -> int:
    """Instructions of one run (0 without valgrind); ``no_gc``: a folder whose
    ``sitecustomize.py`` turns the garbage collector off."""
    path = str(tree) if no_gc is None else f"{tree}{os.pathsep}{no_gc}"
    env = dict(os.environ, PYTHONPATH=path, PYTHONHASHSEED="0")
    cmd = [sys.executable, "-m", "orchestration", "run",
           str(tree / "orchestration" / "scenarios" / "default.toml"), "--stop", str(stop),
           "--out", str(out), "--overwrite", "--no-plots", "--quiet", "--backend", backend]
    if valgrind:
        cmd = ["valgrind", "--tool=callgrind", "--callgrind-out-file=/dev/null", *cmd]
    done = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=tree)
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed:\n{done.stderr[-3000:]}")
    found = re.search(r"Collected\s*:\s*(\d+)", done.stderr)
    return int(found.group(1)) if found else 0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tree", type=Path, default=HERE, help="checkout to measure (default: this)")
    ap.add_argument("--short", type=float, default=1.0, help="shorter run, s")
    ap.add_argument("--long", type=float, default=3.0, help="longer run, s")
    ap.add_argument("--base-step", type=float, default=0.001, help="the scenario's base step, s")
    ap.add_argument("--backend", choices=("fmu", "inprocess"), default="fmu")
    ap.add_argument("--no-gc", action="store_true",
                    help="count with the garbage collector off: a collection of the older "
                         "generations that falls in one run's counted steps and not the "
                         "other's moves the count by 10-20k per step")
    args = ap.parse_args()
    if shutil.which("valgrind") is None:
        raise SystemExit("valgrind is not installed (apt-get install valgrind)")
    tree = args.tree.resolve()
    with tempfile.TemporaryDirectory() as tmp:
        no_gc = None
        if args.no_gc:
            no_gc = Path(tmp) / "no_gc"
            no_gc.mkdir()
            (no_gc / "sitecustomize.py").write_text("import gc\ngc.disable()\n")
        run(tree, 0.01, Path(tmp) / "warm", args.backend, False)     # builds the FMUs
        short = run(tree, args.short, Path(tmp) / "short", args.backend, True, no_gc)
        long = run(tree, args.long, Path(tmp) / "long", args.backend, True, no_gc)
    steps = round((args.long - args.short) / args.base_step)
    gc_note = ", collector off" if args.no_gc else ""
    print(f"{tree} ({args.backend}{gc_note}): {short:,} instructions to {args.short} s, "
          f"{long:,} to {args.long} s; {(long - short) / steps / 1000:.1f} k instructions per "
          f"base step")


if __name__ == "__main__":
    main()
