"""The native stepping loop (``orchestration/cosim/native/steps.c``) gives the Python loop's runs
bit for bit: the same CSV, the same errors (message, time, rows kept, ``steps_done``), for
Gauss-Seidel and Jacobi, multi-rate cycles with shortened last steps, held and linear time
tables, failing and non-finite FMUs; it stops at the base step a signal arrives in; and it is
off with ``BIPLANE_NO_NATIVE_STEPS=1``, without a compiler (one warning), in-process and with
timed calls. Real FMUs built with pythonfmu, stepped through fmpy: the project's (their binary
is the project's loader: the GIL is held) and the test FMUs of ``fmus/`` (plain pythonfmu: the
GIL is released)."""
from __future__ import annotations

import functools
import json
import os
import signal
import subprocess
import sys
import threading
import warnings
from pathlib import Path

import pytest

from orchestration import load_scenario
from orchestration.build import build_fmus
from orchestration.cosim import algorithm, native_steps
from orchestration.cosim.master import Master, RunInterrupted, SimulationError
from orchestration.cosim.observers import CsvRecorder
from orchestration.cosim.overlay import read_tables
from orchestration.cosim.scenario import Overrides
from orchestration.project import SCENARIO_DIR

ROOT = Path(__file__).resolve().parents[2]
HELD, RELEASED, PYTHON = "native, GIL held", "native, GIL released", "python"
MODELS = ["BiplanePlant", "BiplaneWind", "BiplaneTrajectory", "BiplaneEstimator", "BiplaneHC",
          "BiplaneAHC"]


@pytest.fixture(scope="module")
def fmu_dir(tmp_path_factory) -> Path:
    """The project's FMUs of the default and mass-change scenarios, built once from this tree
    (not fmus/build/, which other runs may rebuild meanwhile)."""
    out = tmp_path_factory.mktemp("native_fmus")
    build_fmus(out, MODELS)
    return out


def outcome(path: Path, out: Path, native: bool, overrides: Overrides | None = None,
            **kw) -> dict:
    """One run: how it stepped, its CSV bytes, its metadata's outcome and its error text."""
    sc = load_scenario(path, overrides, **kw)
    master = Master(sc, [CsvRecorder(out)])
    master.algorithm.native = native
    error = None
    try:
        master.run()
    except SimulationError as e:
        error = (str(e), e.instance, e.function, e.time, e.status)
    meta = json.loads((out / "metadata.json").read_text())
    return {"stepping": master.algorithm.stepping, "csv": (out / "results.csv").read_bytes(),
            "error": error, "status": meta["status"], "rows": meta["rows"],
            "steps_done": meta["steps_done"], "failure": meta["failure"]}


def assert_same_run(path: Path, tmp_path: Path, stepping: str,
                    overrides: Overrides | None = None, **kw) -> dict:
    """The native and the Python loop's runs of ``path`` are the same, bit for bit."""
    native = outcome(path, tmp_path / "native", True, overrides, **kw)
    python = outcome(path, tmp_path / "python", False, overrides, **kw)
    assert (native["stepping"], python["stepping"]) == (stepping, PYTHON)
    for key in ("csv", "error", "status", "rows", "steps_done", "failure"):
        assert native[key] == python[key], key
    return native


def scenario(tmp_path: Path, name: str, *replace: tuple[str, str]) -> Path:
    """A shipped scenario (merged with its bases) with text replaced."""
    text = read_tables(SCENARIO_DIR / name).merged_text
    for old, new in replace:
        assert old in text
        text = text.replace(old, new)
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


@pytest.mark.parametrize("algo", ["gauss-seidel", "jacobi"])
def test_the_default_scenario_is_bit_identical_with_the_gil_held(fmu_dir, tmp_path, algo):
    r = assert_same_run(SCENARIO_DIR / "default.toml", tmp_path, HELD,
                        Overrides(stop=2.0, algorithm=algo), fmu_dir=fmu_dir, build=False)
    assert r["status"] == "ok" and r["steps_done"] == 2000 and r["rows"] == 201


MASS_TIMES = ("times = [0.0, 50.0, 80.0]", "times = [0.0, 0.5, 1.2]")


@pytest.mark.parametrize("interpolation", ["hold", "linear"])
def test_the_mass_table_is_applied_at_the_same_steps(fmu_dir, tmp_path, interpolation):
    """Held: its changes are written by the C loop; linear: evaluated in Python before each
    base step, the C loop then called one step at a time."""
    path = scenario(tmp_path, "mass_change_ahc.toml", MASS_TIMES,
                    ('interpolation = "hold"', f'interpolation = "{interpolation}"'))
    r = assert_same_run(path, tmp_path, HELD, Overrides(stop=1.5), fmu_dir=fmu_dir,
                        build=False)
    assert r["status"] == "ok" and r["steps_done"] == 1500
    lines = r["csv"].decode().splitlines()
    col = lines[0].split(",").index("plant.mass")
    mass = [float(line.split(",")[col]) for line in lines[1:]]
    assert mass[0] == 18.0 and mass[-1] == 18.0 and min(mass) == pytest.approx(12.0, abs=0.02)
    assert (mass[25] == 18.0) == (interpolation == "hold")     # t = 0.25 s


@pytest.mark.parametrize("algo", ["gauss-seidel", "jacobi"])
def test_a_failing_plant_gives_the_same_error_and_rows(fmu_dir, tmp_path, algo):
    """A mass of 1e-12 kg from t = 0.5 s makes the plant's step fail (Gauss-Seidel:
    fmi2Error) or its outputs NaN (Jacobi)."""
    path = scenario(tmp_path, "mass_change_ahc.toml", MASS_TIMES,
                    ("values = [18.0, 12.0, 18.0]", "values = [18.0, 1e-12, 18.0]"))
    r = assert_same_run(path, tmp_path, HELD, Overrides(stop=2.0, algorithm=algo),
                        fmu_dir=fmu_dir, build=False)
    assert r["status"] == "failed" and r["failure"]["instance"] == "plant"
    assert r["error"][2] == ("fmi2DoStep" if algo == "gauss-seidel" else "fmi2GetReal")
    assert 500 <= r["steps_done"] < 2000
    assert r["rows"] == r["steps_done"] // 10 + 1


# a <-> b coupled (b every 2 base steps), c free-running (no inputs set, every 3 steps, its last
# step shortened: stop 0.97 s), g's input from a held time table and no output of g read (no
# get)
MULTI_RATE = """
connections = ["a.x -> b.u", "b.x -> a.u"]
[simulation]
stop = 0.97
base_step = 0.01
algorithm = "{algorithm}"
order = ["a", "b", "c", "g"]
[instances.a]
fmu = "{{CosimFirstOrder}}"
parameters = {{ a = 1.0, k = 0.5, x0 = 1.0 }}
[instances.b]
fmu = "{{CosimFirstOrder}}"
step = 0.02
parameters = {{ a = 2.0, k = 1.0 }}
[instances.c]
fmu = "{{CosimFirstOrder}}"
step = 0.03
parameters = {{ x0 = 1.0 }}
[instances.g]
fmu = "{{CosimGain}}"
parameters = {{ select = 0 }}
[[timetable]]
target = "g.u"
times = [0.0, 0.3]
values = [0.0, 1.0]
interpolation = "hold"
[recording]
signals = ["a.x", "b.x", "c.x", "b.steps", "b.last_h", "c.last_time", "g.u"]
interval = 0.03
"""


@pytest.mark.parametrize("algo", ["gauss-seidel", "jacobi"])
def test_a_multi_rate_cycle_is_bit_identical_with_the_gil_released(write_scenario, tmp_path,
                                                                   algo):
    path = write_scenario(MULTI_RATE.format(algorithm=algo))
    r = assert_same_run(path, tmp_path, RELEASED)
    assert r["status"] == "ok" and r["steps_done"] == 97


FAULTY = """
connections = ["f.y -> g.u"]
[simulation]
stop = 1.0
base_step = 0.1
algorithm = "{algorithm}"
[instances.f]
fmu = "{{CosimFaulty}}"
parameters = {{ mode = {mode}, fail_time = 0.5, u = 0.0 }}
[instances.g]
fmu = "{{CosimGain}}"
[recording]
signals = ["f.y", "g.y"]
"""


@pytest.mark.parametrize("algo", ["gauss-seidel", "jacobi"])
@pytest.mark.parametrize("mode, function, status", [(1, "fmi2DoStep", "Discard"),
                                                    (3, "fmi2GetReal", None)],
                         ids=["discard", "nan"])
def test_a_failing_or_non_finite_fmu_gives_the_same_error(write_scenario, tmp_path, algo, mode,
                                                          function, status):
    path = write_scenario(FAULTY.format(algorithm=algo, mode=mode))
    r = assert_same_run(path, tmp_path, RELEASED)
    message, instance, fn, _, st = r["error"]
    assert (instance, fn, st) == ("f", function, status)
    assert r["steps_done"] == 4 and r["rows"] == 5
    if mode == 3:
        assert "output 'y' is NaN at t = 0.5 s" in message


def test_a_fatal_fmu_gives_the_same_error_in_a_subprocess(write_scenario, tmp_path):
    """fmi2Fatal (a Python exception in the slave; in a subprocess, as the master's own test of
    it): the command's output and rows are the same with the native loop switched off."""
    path = write_scenario(FAULTY.format(algorithm="gauss-seidel", mode=2))
    runs = []
    for switch in ("0", "1"):
        out = tmp_path / f"out{switch}"
        env = dict(os.environ, PYTHONPATH=str(ROOT), BIPLANE_NO_NATIVE_STEPS=switch)
        proc = subprocess.run([sys.executable, "-m", "orchestration", "run", str(path),
                               "--out", str(out), "--quiet", "--no-plots"],
                              capture_output=True, text=True, env=env, timeout=120)
        assert proc.returncode == 1, proc.stderr
        meta = json.loads((out / "metadata.json").read_text())
        runs.append((proc.stderr.replace(str(out), "OUT"), (out / "results.csv").read_bytes(),
                     meta["steps_done"], meta["statistics"]["stepping"]))
    assert "fmi2DoStep returned Fatal at t = 0.4 s" in runs[0][0]
    assert runs[0][:3] == runs[1][:3]
    assert (runs[0][3], runs[1][3]) == (RELEASED, PYTHON)


TWO_FAULTY = """
connections = ["f1.y -> g.u"]
[simulation]
stop = 1.0
base_step = 0.1
algorithm = "{algorithm}"
order = ["f1", "f2", "g"]
[instances.f1]
fmu = "{{CosimFaulty}}"
parameters = {{ mode = 3, fail_time = 0.5 }}
[instances.f2]
fmu = "{{CosimFaulty}}"
parameters = {{ mode = 1, fail_time = 0.5 }}
[instances.g]
fmu = "{{CosimGain}}"
[recording]
signals = ["f1.y", "f2.y", "g.y"]
"""


@pytest.mark.parametrize("algo, first", [("gauss-seidel", ("f1", "fmi2GetReal")),
                                         ("jacobi", ("f2", "fmi2DoStep"))])
def test_the_first_of_two_failures_in_a_step_is_the_one_reported(write_scenario, tmp_path,
                                                                 algo, first):
    """f1's output turns NaN and f2's step fails in the same base step: Gauss-Seidel reads
    f1's output before stepping f2, Jacobi steps every instance before reading any."""
    r = assert_same_run(write_scenario(TWO_FAULTY.format(algorithm=algo)), tmp_path, RELEASED)
    assert r["error"][1:3] == first


def test_the_switch_turns_it_off(write_scenario, tmp_path, monkeypatch):
    path = write_scenario(MULTI_RATE.format(algorithm="gauss-seidel"))
    native = outcome(path, tmp_path / "native", True)
    monkeypatch.setenv("BIPLANE_NO_NATIVE_STEPS", "1")
    switched = outcome(path, tmp_path / "switched", True)
    assert (native["stepping"], switched["stepping"]) == (RELEASED, PYTHON)
    assert native["csv"] == switched["csv"]
    stats = json.loads((tmp_path / "switched" / "metadata.json").read_text())["statistics"]
    assert stats["stepping"] == PYTHON


def test_without_a_compiler_it_warns_once_and_steps_in_python(write_scenario, tmp_path,
                                                              monkeypatch):
    path = write_scenario(MULTI_RATE.format(algorithm="jacobi"))
    reference = outcome(path, tmp_path / "reference", False)
    monkeypatch.setattr(native_steps, "_native", None)       # not yet compiled in this process
    monkeypatch.setenv("BIPLANE_FMU_CACHE", str(tmp_path / "empty_cache"))
    monkeypatch.setenv("CC", str(tmp_path / "no-such-cc"))
    with pytest.warns(RuntimeWarning, match="native stepping loop is not available .*no C "
                                            "compiler"):
        first = outcome(path, tmp_path / "first", True)
    with warnings.catch_warnings():
        warnings.simplefilter("error")                       # no second warning
        second = outcome(path, tmp_path / "second", True)
    assert first["stepping"] == second["stepping"] == PYTHON
    assert first["csv"] == second["csv"] == reference["csv"]


def test_in_process_blocks_and_timed_calls_step_in_python(fmu_dir, tmp_path):
    sc = load_scenario(SCENARIO_DIR / "default.toml", Overrides(stop=0.05), fmu_dir=fmu_dir,
                       build=False, backend="inprocess")
    assert Master(sc, [CsvRecorder(tmp_path / "inprocess")]).run().statistics["stepping"] == PYTHON
    sc = load_scenario(SCENARIO_DIR / "default.toml", Overrides(stop=0.05), fmu_dir=fmu_dir,
                       build=False)
    timed = Master(sc, [CsvRecorder(tmp_path / "timed")], time_calls=True).run().statistics
    assert timed["stepping"] == PYTHON and timed["timed_calls"] is True


def test_a_signal_stops_it_at_the_next_base_step_inside_a_chunk(write_scenario):
    """Nothing recorded: a chunk is NATIVE_CHUNK base steps, and the C loop reads the master's
    stop flag (set by its SIGTERM handler, which runs inside the FMUs' Python) before each
    step; a run that only looked between chunks would stop on a multiple of NATIVE_CHUNK."""
    path = write_scenario("""
        connections = ["a.x -> b.u", "b.x -> a.u"]
        [simulation]
        stop = 1000.0
        base_step = 0.001
        [instances.a]
        fmu = "{CosimFirstOrder}"
        [instances.b]
        fmu = "{CosimFirstOrder}"
        """)
    done = []
    for _ in range(3):          # 1 in NATIVE_CHUNK stops on a chunk boundary by chance
        master = Master(load_scenario(path))
        timer = threading.Timer(0.5, os.kill, (os.getpid(), signal.SIGTERM))
        timer.start()
        try:
            with pytest.raises(RunInterrupted) as info:
                master.run()
        finally:
            timer.cancel()
        assert master.algorithm.stepping == RELEASED
        done.append(info.value.summary.steps)
        if done[-1] % algorithm.NATIVE_CHUNK:
            break
    assert done[-1] % algorithm.NATIVE_CHUNK, done


def test_it_makes_exactly_the_hot_calls_one_per_instance_and_step(write_scenario, tmp_path,
                                                                  monkeypatch):
    """The C loop calls what FmuInstance.hot_calls bound: here each C function wrapped in a
    counting C callback (still a bound C function, so the native loop runs it)."""
    import ctypes
    from collections import Counter

    from orchestration.cosim.fmu_instance import FmuInstance

    calls: Counter = Counter()
    c = ctypes
    types = {"set": (c.c_void_p, c.c_void_p, c.c_size_t, c.c_void_p),
             "do": (c.c_void_p, c.c_double, c.c_double, c.c_int),
             "get": (c.c_void_p, c.c_void_p, c.c_size_t, c.c_void_p)}
    keep = []       # the callbacks, alive while the run goes
    hot_calls = FmuInstance.hot_calls

    def counting(name, kind, bound):
        if bound is None:
            return None
        real = bound.func

        def forward(*args):
            calls[(name, kind)] += 1
            return real(*(t(a) for t, a in zip(types[kind], args)))
        keep.append(c.CFUNCTYPE(c.c_int, *types[kind])(forward))
        return functools.partial(keep[-1], *bound.args)

    def counting_hot_calls(self, clock):
        set_in, step_over, get = hot_calls(self, clock)
        return (counting(self.name, "set", set_in),
                lambda h: counting(self.name, "do", step_over(h)),
                counting(self.name, "get", get))

    path = write_scenario(MULTI_RATE.format(algorithm="gauss-seidel"))
    reference = outcome(path, tmp_path / "reference", False)
    monkeypatch.setattr(FmuInstance, "hot_calls", counting_hot_calls)
    counted = outcome(path, tmp_path / "counted", True)
    assert counted["stepping"] == RELEASED and counted["csv"] == reference["csv"]
    # 97 base steps: b every 2nd, c every 3rd (no inputs), g no output read; the last steps
    # (the tail, from step 95 on) in Python through the same calls
    expected = {"a": (97, 97, 97), "b": (49, 49, 49), "c": (0, 33, 33), "g": (97, 97, 0)}
    for name, (n_set, n_do, n_get) in expected.items():
        assert (calls[(name, "set")], calls[(name, "do")], calls[(name, "get")]) == \
            (n_set, n_do, n_get), name


def _reprs_of(values) -> tuple[str, str]:
    """The C formatter's text of ``values`` (one row) and ``repr``'s."""
    import ctypes

    import numpy as np

    format_row, format_rows = native_steps.row_formatter()
    values = np.ascontiguousarray(values, dtype=np.float64)
    out = ctypes.create_string_buffer(25 * (len(values) + 1))
    n = format_rows(values.ctypes.data, 1, len(values), ctypes.addressof(out))
    return out.raw[:n].decode("ascii"), ",".join(map(repr, values.tolist())) + "\n"


def _diff(got: str, want: str) -> list[tuple[str, str]]:
    return [(g, w) for g, w in zip(got.split(","), want.split(",")) if g != w][:5]


def test_its_numbers_are_what_repr_writes_for_doubles_of_every_kind():
    """The shortest round-trip digits and Python's layout, compared with ``repr`` on random
    bit patterns (every exponent, subnormals), powers of 2 and 10 and their neighbours,
    integers, short decimals at every exponent, binary fractions and the special values.
    (Once, at the change: 40 million random bit patterns and 7 million of the others.)"""
    import numpy as np

    rng = np.random.default_rng(11)
    bits = rng.integers(0, 2**64 - 1, 400_000, dtype=np.uint64, endpoint=True)
    sub = rng.integers(0, 2**52, 20_000, dtype=np.uint64)           # subnormals
    p2 = np.array([2.0 ** e for e in range(-1074, 1024)])
    p10 = np.array([float(f"1e{e}") for e in range(-323, 309)])
    short = [float(f"{i}e{e}") for i in rng.integers(1, 10**6, 200).tolist()
             for e in range(-330, 310, 3)]
    groups = [bits.view(np.float64), sub.view(np.float64), -sub.view(np.float64),
              p2, np.nextafter(p2, np.inf), np.nextafter(p2, 0.0),
              p10, np.nextafter(p10, np.inf), np.nextafter(p10, 0.0),
              np.arange(-20_000.0, 20_000.0), np.array(short),
              np.array([k / 2.0 ** j for j in range(60) for k in range(1, 64)]),
              np.array([float(2**e + k) for e in range(50, 70) for k in range(-300, 300, 7)]),
              np.array([0.0, -0.0, np.inf, -np.inf, np.nan, 5e-324, -5e-324, 1e16, 1e-4, 1e-5,
                        9999999999999998.0, 0.1, 0.3, 1 / 3, 1.7976931348623157e308,
                        2.2250738585072014e-308, 2.225073858507201e-308, 123.0, -0.00011])]
    for values in groups:
        got, want = _reprs_of(values)
        assert got == want, _diff(got, want)


def test_a_row_is_written_as_repr_writes_it():
    import ctypes

    import numpy as np

    format_row, _ = native_steps.row_formatter()
    row = np.array([1.5, -2e-7, 1e22, 0.0])
    out = ctypes.create_string_buffer(25 * 5)
    n = format_row(0.1 * 3, row.ctypes.data, len(row), ctypes.addressof(out))
    assert out.raw[:n] == b"0.30000000000000004,1.5,-2e-07,1e+22,0.0\n"


@pytest.mark.parametrize("capacity", [1, 2])
def test_rows_the_c_loop_has_no_room_for_are_recorded_the_same(write_scenario, tmp_path,
                                                               monkeypatch, capacity):
    """The C loop copies a chunk's rows (recorded after the chunk); with room for fewer rows
    than a chunk holds it stops at the first row it cannot keep (BP_FULL), that row is
    recorded in Python, and the run goes on: the same CSV, and the same as failures inside a
    chunk with rows before them."""
    recording = algorithm.Algorithm._native_recording

    def little_room(self, every):
        every, sources, room = recording(self, every)
        return every, sources, min(room, capacity)

    path = write_scenario(MULTI_RATE.format(algorithm="gauss-seidel"))
    reference = outcome(path, tmp_path / "reference", False)
    monkeypatch.setattr(algorithm.Algorithm, "_native_recording", little_room)
    r = outcome(path, tmp_path / "little", True)
    assert r["stepping"] == RELEASED and r["csv"] == reference["csv"]
    assert r["rows"] == reference["rows"] == 33
