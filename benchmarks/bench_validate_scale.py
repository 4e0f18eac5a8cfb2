"""Benchmark: how validation scales with the number of instances and connections.

Generates scenarios of N instances of one small test FMU (``CosimGain``, y = g u + b, direct
feedthrough; built with pythonfmu from ``tests/orchestration/fmus/cosim_test_gain.py`` unless
``--fmu`` names one), wired as a chain declared in reverse order (the order from the connection
graph must then put every instance after the one feeding it) plus, with ``--ring``, a connection
from the last back to the first (an algebraic loop the ordering reports), and times what
``biplane-cosim validate`` does: loading and validating the scenario (the model description of
the FMU read, every value, connection and recorded signal checked) and laying out the run
(``Master(scenario)``: the Gauss-Seidel order, the data layout), without instantiating anything.

Prints one line per size: instances, connections, load time, layout time, total. Run it on the
machine's quietest moment and compare within one run.

Usage::

    python benchmarks/bench_validate_scale.py [--sizes 100,1000,10000] [--ring]
        [--algorithm jacobi|gauss-seidel] [--fmu PATH] [--cli]
"""
from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
GAIN_SCRIPT = ROOT / "tests" / "orchestration" / "fmus" / "cosim_test_gain.py"

_BUILD = """
import sys
from pythonfmu.builder import FmuBuilder
FmuBuilder.build_FMU(sys.argv[2], dest=sys.argv[1], needsExecutionTool=False)
"""


def build_gain(out: Path) -> Path:
    """The CosimGain test FMU, built into ``out``."""
    subprocess.run([sys.executable, "-c", _BUILD, str(out), str(GAIN_SCRIPT)], check=True,
                   capture_output=True)
    return out / "CosimGain.fmu"


def scenario_text(n: int, fmu: Path, ring: bool, algorithm: str) -> str:
    """A TOML scenario: ``n`` gains in a chain declared last first (and closed to a ring)."""
    links = [f'"g{i}.y -> g{i + 1}.u",' for i in range(n - 1)]
    if ring:
        links.append(f'"g{n - 1}.y -> g0.u",')
    lines = ["connections = [", *links, "]",
             "[simulation]", "stop = 1.0", "base_step = 0.01", f'algorithm = "{algorithm}"',
             "[recording]", "interval = 0.01", f'signals = ["g{n - 1}.y"]']
    for i in reversed(range(n)):
        lines += [f"[instances.g{i}]", f'fmu = "{fmu.as_posix()}"']
    if not ring:
        lines += ["[[timetable]]", 'target = "g0.u"', "times = [0.0]", "values = [1.0]"]
    return "\n".join(lines) + "\n"


def time_in_process(path: Path) -> tuple[float, float, int]:
    """Seconds to load and validate, seconds to lay out, and the number of connections."""
    from orchestration.cosim.files import load_scenario
    from orchestration.cosim.master import Master

    t0 = time.perf_counter()
    sc = load_scenario(path)
    t1 = time.perf_counter()
    master = Master(sc)
    t2 = time.perf_counter()
    assert len(master.order) == len(sc.instances)
    return t1 - t0, t2 - t1, len(sc.connections)


def main() -> None:
    """Time validation for every size asked for and print the table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="100,1000,10000")
    ap.add_argument("--ring", action="store_true", help="close the chain to an algebraic loop")
    ap.add_argument("--algorithm", default="jacobi", choices=("jacobi", "gauss-seidel"))
    ap.add_argument("--fmu", type=Path, help="the CosimGain FMU (default: built here)")
    ap.add_argument("--cli", action="store_true",
                    help="also time 'python -m orchestration validate' as a process")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        fmu = args.fmu or build_gain(Path(tmp))
        print(f"{'instances':>9} {'connections':>11} {'load s':>8} {'layout s':>8} "
              f"{'total s':>8}" + (f" {'cli s':>8}" if args.cli else ""))
        for n in (int(s) for s in args.sizes.split(",")):
            path = Path(tmp) / f"scale_{n}.toml"
            path.write_text(scenario_text(n, fmu, args.ring, args.algorithm), encoding="utf-8")
            load, layout, conns = time_in_process(path)
            line = f"{n:>9} {conns:>11} {load:>8.2f} {layout:>8.2f} {load + layout:>8.2f}"
            if args.cli:
                t0 = time.perf_counter()
                subprocess.run([sys.executable, "-m", "orchestration", "validate", str(path)],
                               check=True, capture_output=True, cwd=ROOT)
                line += f" {time.perf_counter() - t0:>8.2f}"
            print(line, flush=True)


if __name__ == "__main__":
    main()
