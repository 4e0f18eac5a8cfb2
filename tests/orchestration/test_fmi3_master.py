"""FMI 3.0 in the master: the Modelica Association's Reference FMUs, alone and mixed with FMI 2.0.

Each FMI 3.0 Reference FMU run alone from a scenario file equals fmpy's own ``simulate_fmu`` of
the same FMU and step to the bit (both step from ``t0 + n h``, fmpy's co-simulation loop and ours
make the same FMI calls with the same doubles); a chain of FMI 2.0 and 3.0 FMUs passes values
through unchanged; an SSP archive of it runs to the same bytes; what the master cannot run is
refused with the reason. The FMUs are ``../shared/tools/reference-fmus/`` (skipped without them).
"""
from __future__ import annotations

import zipfile
from pathlib import Path

import numpy as np
import pytest

from orchestration.cosim.files import load_scenario
from orchestration.cosim.interface import InterfaceError, fmu_interface
from orchestration.cosim.master import Master
from orchestration.cosim.observers import CsvRecorder, MemoryRecorder
from orchestration.cosim.results import read_results
from orchestration.cosim.scenario import ScenarioError

REFERENCE = Path(__file__).resolve().parents[2].parent / "shared" / "tools" / "reference-fmus"
FMI3, FMI2 = REFERENCE / "3.0", REFERENCE / "2.0"

pytestmark = pytest.mark.skipif(not (FMI3 / "Feedthrough.fmu").is_file(),
                                reason=f"no Reference FMUs in {REFERENCE}")

#: (model, stop, step): Stair asks to terminate at t = 9 s (both versions), so it stops before.
ALONE = [("VanDerPol", 20.0, 0.1), ("BouncingBall", 3.0, 0.01), ("Dahlquist", 10.0, 0.1),
         ("Stair", 8.0, 0.2), ("Feedthrough", 2.0, 0.1)]


def alone_toml(tmp_path: Path, fmu: Path, stop: float, h: float) -> tuple[Path, list[str]]:
    """A scenario of ``fmu`` alone recording its Float64 outputs every step."""
    iface = fmu_interface(fmu)
    signals = [v.name for v in iface.of_causality("output") if v.type == "Real"]
    recorded = ", ".join(f'"m.{s}"' for s in signals)
    path = tmp_path / "alone.toml"
    path.write_text(f'[simulation]\nstop = {stop}\nbase_step = {h}\n'
                    f'[instances.m]\nfmu = "{fmu.as_posix()}"\n'
                    f'[recording]\ninterval = {h}\nsignals = [{recorded}]\n', encoding="utf-8")
    return path, signals


def run_memory(path: Path):
    memory = MemoryRecorder()
    Master(load_scenario(path), [memory], handle_signals=False).run()
    return memory.results()


@pytest.mark.parametrize(("model", "stop", "h"), ALONE)
def test_fmi3_alone_equals_fmpy_simulate_fmu(tmp_path, model, stop, h):
    from fmpy import simulate_fmu

    fmu = FMI3 / f"{model}.fmu"
    path, signals = alone_toml(tmp_path, fmu, stop, h)
    ours = run_memory(path)
    theirs = simulate_fmu(str(fmu), fmi_type="CoSimulation", stop_time=stop, step_size=h,
                          output_interval=h, output=signals)
    assert len(ours.time) == len(theirs) == round(stop / h) + 1
    assert np.array_equal(ours.time, theirs["time"])
    for s in signals:
        assert np.array_equal(ours[f"m.{s}"], theirs[s]), s


@pytest.mark.parametrize("model", ["VanDerPol", "BouncingBall", "Dahlquist"])
def test_fmi3_and_fmi2_reference_fmus_agree_to_the_bit(tmp_path, model):
    stop, h = next((s, h) for m, s, h in ALONE if m == model)
    runs = []
    for folder in (FMI2, FMI3):
        (tmp_path / folder.name).mkdir()
        path, signals = alone_toml(tmp_path / folder.name, folder / f"{model}.fmu", stop, h)
        runs.append(run_memory(path))
    for s in signals:
        if s in runs[0].columns:
            assert np.array_equal(runs[0][f"m.{s}"], runs[1][f"m.{s}"]), s


MIXED = """
title = "VanDerPol 3.0 -> Feedthrough 2.0 -> Feedthrough 3.0"
connections = [
    "vdp.x0 -> ft2.Float64_continuous_input",
    "ft2.Float64_continuous_output -> ft3.Float64_continuous_input",
]
[simulation]
stop = 2.0
base_step = 0.1
algorithm = "{algorithm}"
[instances.vdp]
fmu = "{fmi3}/VanDerPol.fmu"
[instances.ft2]
fmu = "{fmi2}/Feedthrough.fmu"
[instances.ft3]
fmu = "{fmi3}/Feedthrough.fmu"
parameters = {{ Int8_input = -5, UInt32_input = 4000000000, String_input = "hi", \
Boolean_input = true, Float32_continuous_input = 1.5, Enumeration_input = 2, \
Float64_tunable_parameter = 0.25 }}
[recording]
interval = 0.1
signals = ["vdp.x0", "ft2.Float64_continuous_output", "ft3.Float64_continuous_output"]
"""


def mixed(tmp_path: Path, algorithm: str) -> Path:
    path = tmp_path / f"mixed_{algorithm}.toml"
    path.write_text(MIXED.format(algorithm=algorithm, fmi3=FMI3.as_posix(),
                                 fmi2=FMI2.as_posix()), encoding="utf-8")
    return path


@pytest.mark.skipif(not (FMI2 / "Feedthrough.fmu").is_file(), reason="no FMI 2.0 Reference FMUs")
def test_mixed_fmi2_fmi3_chain_passes_values_through(tmp_path):
    gs = run_memory(mixed(tmp_path, "gauss-seidel"))
    x0 = gs["vdp.x0"]
    alone, _ = alone_toml(tmp_path, FMI3 / "VanDerPol.fmu", 2.0, 0.1)
    assert np.array_equal(x0, run_memory(alone)["m.x0"])
    # Gauss-Seidel in connection order: each feedthrough passes this step's value on
    assert np.array_equal(gs["ft2.Float64_continuous_output"], x0)
    assert np.array_equal(gs["ft3.Float64_continuous_output"], x0)
    # Jacobi: each hop is one step late (the initial values are propagated to a fixed point)
    jacobi = run_memory(mixed(tmp_path, "jacobi"))
    assert np.array_equal(jacobi["ft2.Float64_continuous_output"][1:], x0[:-1])
    assert np.array_equal(jacobi["ft3.Float64_continuous_output"][2:], x0[:-2])
    assert jacobi["ft3.Float64_continuous_output"][0] == x0[0]


@pytest.mark.skipif(not (FMI2 / "Feedthrough.fmu").is_file(), reason="no FMI 2.0 Reference FMUs")
def test_ssp_round_trip_of_a_mixed_system(tmp_path):
    from orchestration.ssp_export import write_ssp
    from orchestration.toml_export import ExportError

    toml = mixed(tmp_path, "gauss-seidel")
    ssp = tmp_path / "mixed.ssp"
    with pytest.raises(ExportError) as e:         # SSP 1.0's ssv:Integer is an xs:int
        write_ssp(load_scenario(toml), ssp)
    assert "UInt32 parameter 'UInt32_input' = 4000000000 does not fit" in str(e.value)
    toml.write_text(toml.read_text().replace("4000000000", "40000"))
    sc = load_scenario(toml)
    write_ssp(sc, ssp)
    with zipfile.ZipFile(ssp) as zf:
        fmus = sorted(n for n in zf.namelist() if n.endswith(".fmu"))
        ssd = zf.read("SystemStructure.ssd").decode()
    assert len(fmus) == 3                       # the two Feedthroughs kept apart
    assert "Float32" not in ssd.replace('name="Float32_', "")       # SSP 1.0 has no Float32
    from_ssp = load_scenario(ssp)
    assert from_ssp.instances["ft3"].interface.fmi_version == "3.0"
    assert from_ssp.instances["ft2"].interface.fmi_version == "2.0"
    assert from_ssp.instances["ft3"].parameters["UInt32_input"] == 40000
    assert from_ssp.instances["ft3"].parameters["Float32_continuous_input"] == 1.5
    for name, scenario in (("toml", sc), ("ssp", from_ssp)):
        Master(scenario, [CsvRecorder(tmp_path / name)], handle_signals=False).run()
    assert (tmp_path / "toml" / "results.csv").read_bytes() == \
        (tmp_path / "ssp" / "results.csv").read_bytes()
    assert read_results(tmp_path / "ssp")["ft3.Float64_continuous_output"][-1] == \
        read_results(tmp_path / "toml")["vdp.x0"][-1]


def test_fmi3_kinds_and_integer_ranges():
    iface = fmu_interface(FMI3 / "Feedthrough.fmu")
    v = iface.variables
    assert iface.fmi_version == "3.0" and iface.guid.startswith("{37B954F1")
    assert (v["Float64_continuous_input"].type, v["Float64_continuous_input"].fmi_type) == \
        ("Real", "Float64")
    assert v["Float32_continuous_input"].type == "Float32"
    assert (v["UInt8_input"].type, v["UInt8_input"].min, v["UInt8_input"].max) == \
        ("Integer", 0, 255)
    assert v["Int64_input"].max == 2 ** 63 - 1
    assert v["Binary_input"].type == "Binary"
    assert iface.depends_on("Float64_continuous_output") == {"Float64_continuous_input"}


def problems_of(tmp_path: Path, text: str) -> str:
    path = tmp_path / "bad.toml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(ScenarioError) as e:
        load_scenario(path)
    return str(e.value)


def test_fmi3_values_out_of_their_type_are_refused(tmp_path):
    text = problems_of(tmp_path, f"""
[simulation]
stop = 1.0
base_step = 0.1
[instances.ft]
fmu = "{(FMI3 / "Feedthrough.fmu").as_posix()}"
parameters = {{ Int8_input = 300, UInt16_input = -1, Binary_input = "00" }}
""")
    assert "300 is not an Int8 value in [-128, 127]" in text
    assert "-1 is not an UInt16 value in [0, 65535]" in text
    assert "'Binary_input' is Binary" in text


def test_a_float32_is_not_connected(tmp_path):
    text = problems_of(tmp_path, f"""
connections = ["a.Float32_continuous_output -> b.Float32_continuous_input"]
[simulation]
stop = 1.0
base_step = 0.1
[instances.a]
fmu = "{(FMI3 / "Feedthrough.fmu").as_posix()}"
[instances.b]
fmu = "{(FMI3 / "Feedthrough.fmu").as_posix()}"
""")
    assert "'a.Float32_continuous_output' is Float32; the master connects Real variables" in text


def rewritten(tmp_path: Path, model: str, edit) -> Path:
    """A copy of a Reference FMU 3.0 whose modelDescription.xml is ``edit(text)``."""
    out = tmp_path / f"{model}_edited.fmu"
    with zipfile.ZipFile(FMI3 / f"{model}.fmu") as src, zipfile.ZipFile(out, "w") as dst:
        for item in src.infolist():
            data = src.read(item)
            if item.filename == "modelDescription.xml":
                data = edit(data.decode()).encode()
            dst.writestr(item, data)
    return out


def test_model_exchange_only_fmi3_fmu_is_refused(tmp_path):
    def drop_cs(text: str) -> str:
        start = text.index("<CoSimulation")
        return text[:start] + text[text.index("/>", start) + 2:]
    fmu = rewritten(tmp_path, "BouncingBall", drop_cs)
    with pytest.raises(InterfaceError) as e:
        fmu_interface(fmu)
    assert "has no co-simulation interface (Model Exchange only)" in str(e.value)
    assert "FMI 3.0" in str(e.value)
    text = problems_of(tmp_path, f"""
[simulation]
stop = 1.0
base_step = 0.1
[instances.ball]
fmu = "{fmu.as_posix()}"
""")
    assert "Model Exchange only" in text


def test_fmi3_clocks_are_refused(tmp_path):
    def add_clock(text: str) -> str:
        return text.replace("</ModelVariables>", '<Clock name="tick" valueReference="99" '
                            'causality="input" intervalVariability="triggered"/>'
                            "</ModelVariables>")
    with pytest.raises(InterfaceError) as e:
        fmu_interface(rewritten(tmp_path, "Dahlquist", add_clock))
    assert "clocks or clocked variables (tick)" in str(e.value)
    assert "does not support FMI 3.0 clocks" in str(e.value)


def test_fmi3_arrays_become_flat_elements(tmp_path):
    def add_arrays(text: str) -> str:
        return text.replace("</ModelVariables>", """
    <UInt64 name="n" valueReference="50" causality="structuralParameter" variability="fixed"
        start="3"/>
    <Float64 name="u" valueReference="51" causality="input" start="1 2 3" unit="m">
      <Dimension valueReference="50"/>
    </Float64>
    <Float64 name="A" valueReference="52" causality="parameter" variability="fixed"
        start="1 2 3 4 5 6">
      <Dimension start="2"/><Dimension start="3"/>
    </Float64>
  </ModelVariables>""")
    iface = fmu_interface(rewritten(tmp_path, "Dahlquist", add_arrays))
    assert iface.vector("u") == ["u[1]", "u[2]", "u[3]"]
    assert [iface.variables[f"u[{i}]"].start for i in (1, 2, 3)] == [1.0, 2.0, 3.0]
    assert iface.variables["u[2]"].unit == "m"
    assert iface.vector("A") == [f"A[{i}]" for i in range(1, 7)]
    keys = [iface.variables[f"A[{i}]"].vr for i in range(1, 7)]
    assert min(keys) > 52 and len(set(keys)) == 6
    assert [iface.elements[k] for k in keys] == [(52, i, 6) for i in range(6)]
    assert iface.elements[iface.variables["u[3]"].vr] == (51, 2, 3)


def test_cli_runs_an_fmi3_scenario(tmp_path):
    import subprocess
    import sys

    path, _ = alone_toml(tmp_path, FMI3 / "Dahlquist.fmu", 1.0, 0.1)
    done = subprocess.run([sys.executable, "-m", "orchestration", "run", str(path), "--out",
                           str(tmp_path / "out"), "--no-plots", "--quiet"],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    r = read_results(tmp_path / "out")
    assert r["m.x"][-1] == pytest.approx(0.9 ** 10, rel=1e-12)     # x' = -k x, explicit Euler


def test_fmi3_instance_sets_every_type_and_reports_failures(tmp_path):
    from fmpy import extract

    from orchestration.cosim.fmu_instance import InstanceError
    from orchestration.cosim.fmu_instance3 import Fmu3Instance
    from orchestration.cosim.fmu_open import open_instance

    fmu = FMI3 / "Feedthrough.fmu"
    iface = fmu_interface(fmu)
    inst = open_instance("ft", iface, extract(str(fmu), unzipdir=tmp_path / "ft"))
    assert isinstance(inst, Fmu3Instance)
    values = {"Int8_input": -5, "UInt64_input": 2 ** 64 - 1, "Boolean_input": True,
              "String_input": "hi", "Float32_continuous_input": 1.5, "Enumeration_input": 2,
              "Float64_continuous_input": 0.125}
    inst.instantiate(0.0, 1.0)
    inst.set_values(values)
    inst.enter_initialization()
    inst.exit_initialization()
    out = {n: iface.variables[n.replace("input", "output")].vr for n in values}
    f = inst._fmu
    assert f.getInt8([out["Int8_input"]]) == [-5]
    assert f.getUInt64([out["UInt64_input"]]) == [2 ** 64 - 1]
    assert f.getBoolean([out["Boolean_input"]]) == [True]
    assert f.getString([out["String_input"]]) == ["hi"]
    assert f.getFloat32([out["Float32_continuous_input"]]) == [1.5]
    assert f.getInt64([out["Enumeration_input"]]) == [2]
    # the bound per-step calls, as the stepping loop makes them
    in_buf, out_buf = np.array([0.75]), np.zeros(1)
    inst.bind([iface.variables["Float64_continuous_input"].vr], in_buf,
              [iface.variables["Float64_continuous_output"].vr], out_buf)
    import ctypes
    set_in, step_over, get_out = inst.hot_calls(ctypes.c_double(0.0))
    assert set_in() == 0 and step_over(0.1)() == 0 and get_out() == 0
    assert out_buf[0] == 0.75
    with pytest.raises(InstanceError) as e:          # a step of negative size: Error
        inst.do_step(0.1, -1.0)
    assert "instance 'ft': fmi3DoStep returned Error" in str(e.value)
    assert inst.errored
    inst.terminate()                                 # after Error: only freed
    assert not inst.terminated
    inst.free()


@pytest.mark.skipif(not (FMI2 / "Feedthrough.fmu").is_file(), reason="no FMI 2.0 Reference FMUs")
def test_native_loop_steps_fmi3_as_the_python_loop_does(tmp_path, monkeypatch):
    from orchestration.cosim import native_steps

    if native_steps.library(warn=False) is None:
        pytest.skip("the native stepping loop cannot be built here")
    rows = {}
    for mode in ("0", "1"):
        monkeypatch.setenv(native_steps.NO_NATIVE_ENV, mode)
        master = Master(load_scenario(mixed(tmp_path, "jacobi")), [MemoryRecorder()],
                        handle_signals=False)
        master.run()
        rows[master.algorithm.stepping] = master.observers[0].results()
    assert set(rows) == {"native, GIL released", "python"}
    native, python = rows.values()
    for column in native.columns:
        assert np.array_equal(native[column], python[column]), column


@pytest.mark.parametrize("native", ["0", "1"])
def test_terminate_simulation_stops_the_run_with_the_reason(tmp_path, monkeypatch, native):
    from orchestration.cosim.run_outcome import SimulationError

    monkeypatch.setenv("BIPLANE_NO_NATIVE_STEPS", native)
    path, _ = alone_toml(tmp_path, FMI3 / "Stair.fmu", 10.0, 0.2)
    with pytest.raises(SimulationError) as e:
        run_memory(path)
    text = str(e.value)
    assert "instance 'm' (model Stair): fmi3DoStep returned Discard at t = 8.8 s" in text
    assert "the FMU set terminateSimulation" in text


def test_a_non_finite_fmi3_output_names_the_fmi3_calls(tmp_path):
    from orchestration.cosim.run_outcome import SimulationError

    path, _ = alone_toml(tmp_path, FMI3 / "VanDerPol.fmu", 20.0, 0.1)
    path.write_text(path.read_text().replace('fmu = "', 'parameters = { mu = 1e300 }\nfmu = "'))
    with pytest.raises(SimulationError) as e:
        run_memory(path)
    assert e.value.function == "fmi3GetFloat64"
    assert "(read by fmi3GetFloat64 after fmi3DoStep from t = " in str(e.value)
