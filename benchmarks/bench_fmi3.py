"""The cost of a base step with FMI 3.0 FMUs beside the same FMUs in FMI 2.0.

A chain of the Modelica Association's Reference FMUs, VanDerPol -> Feedthrough -> Feedthrough
(three instances, two connections, Gauss-Seidel, nothing recorded), stepped ``--steps`` base steps
of 1 ms by our master, with the FMUs of one version:

==============  ==================================================================
``fmi2``        the FMI 2.0 FMUs, the native stepping loop (the default)
``fmi2-python`` the FMI 2.0 FMUs, the Python loop (``BIPLANE_NO_NATIVE_STEPS=1``)
``fmi3``        the FMI 3.0 FMUs, the native loop (through ``steps.c``'s FMI 3.0 shims)
``fmi3-python`` the FMI 3.0 FMUs, the Python loop (``BIPLANE_NO_NATIVE_STEPS=1``: the
                calls bound in Python, ``fmi3DoStep``'s flags read by a closure)
``mixed``       VanDerPol 3.0 -> Feedthrough 2.0 -> Feedthrough 3.0
==============  ==================================================================

Each is run ``--repeat`` times in this process, alternating; the best time of each is reported
(the shared cores make the others noise), in microseconds per base step, and how the loop
stepped (``Algorithm.stepping``).

    python benchmarks/bench_fmi3.py --steps 100000 --repeat 5
"""
from __future__ import annotations

import argparse
import os
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent.parent
REFERENCE = HERE.parent / "shared" / "tools" / "reference-fmus"

CHAIN = """
connections = [
    "vdp.x0 -> a.Float64_continuous_input",
    "a.Float64_continuous_output -> b.Float64_continuous_input",
]
[simulation]
stop = {stop}
base_step = 0.001
algorithm = "gauss-seidel"
[instances.vdp]
fmu = "{vdp}/VanDerPol.fmu"
[instances.a]
fmu = "{a}/Feedthrough.fmu"
[instances.b]
fmu = "{b}/Feedthrough.fmu"
"""

CASES = {"fmi2": ("2.0", "2.0", "2.0", False), "fmi2-python": ("2.0", "2.0", "2.0", True),
         "fmi3": ("3.0", "3.0", "3.0", False), "fmi3-python": ("3.0", "3.0", "3.0", True),
         "mixed": ("3.0", "2.0", "3.0", False)}


def run(case: str, steps: int, folder: Path) -> tuple[float, str]:
    """Seconds of the loop of one run (``RunSummary.loop_time``), and how it stepped."""
    from orchestration.cosim.files import load_scenario
    from orchestration.cosim.master import Master

    vdp, a, b, python = CASES[case]
    path = folder / f"{case}.toml"
    path.write_text(CHAIN.format(stop=steps / 1000, vdp=(REFERENCE / vdp).as_posix(),
                                 a=(REFERENCE / a).as_posix(), b=(REFERENCE / b).as_posix()))
    os.environ["BIPLANE_NO_NATIVE_STEPS"] = "1" if python else "0"
    master = Master(load_scenario(path), [], handle_signals=False)
    summary = master.run()
    return summary.loop_time, master.algorithm.stepping


def main() -> None:
    """Run every case ``--repeat`` times and print the best microseconds per base step."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=100_000)
    p.add_argument("--repeat", type=int, default=5)
    args = p.parse_args()
    best: dict[str, float] = {}
    how: dict[str, str] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(args.repeat):
            for case in CASES:
                seconds, stepping = run(case, args.steps, Path(tmp))
                best[case] = min(best.get(case, seconds), seconds)
                how[case] = stepping
    base = best["fmi2"]
    print(f"{args.steps} base steps, best of {args.repeat}")
    for case, seconds in best.items():
        print(f"{case:12s} {1e6 * seconds / args.steps:8.3f} us/step  x{seconds / base:5.2f}  "
              f"{how[case]}")


if __name__ == "__main__":
    main()
