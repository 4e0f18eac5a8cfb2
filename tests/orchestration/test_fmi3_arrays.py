"""FMI 3.0 arrays through the master: a real C FMU with array variables, compiled here.

``fmus/fmi3_array_gain.c`` (ArrayGain: ``y[3] = k u[3]``, ``s = sum(u)``, a 2 x 2 parameter
``w`` read back in row-major order) is built with the system's C compiler into an FMI 3.0 FMU.
Its arrays are the master's ``u[1]`` .. ``u[3]``; connecting or setting some elements sets the
whole array with the others at their start (or set) values, and reading some elements gets the
whole array (docs/architecture.md, "FMI 3.0 in the engine").
"""
from __future__ import annotations

import shutil
import subprocess
import zipfile
from pathlib import Path

import numpy as np
import pytest

from orchestration.cosim.files import load_scenario
from orchestration.cosim.master import Master
from orchestration.cosim.observers import MemoryRecorder

SOURCE = Path(__file__).resolve().parent / "fmus" / "fmi3_array_gain.c"
REFERENCE = Path(__file__).resolve().parents[2].parent / "shared" / "tools" / "reference-fmus"

MODEL_DESCRIPTION = """<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="ArrayGain"
    instantiationToken="{8c4e810f-3df3-4a00-8276-176fa3c9f003}">
  <CoSimulation modelIdentifier="ArrayGain" canHandleVariableCommunicationStepSize="true"/>
  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous"/>
    <Float64 name="k" valueReference="1" causality="parameter" variability="fixed" start="2"/>
    <Float64 name="u" valueReference="2" causality="input" start="1 2 3" unit="m">
      <Dimension start="3"/>
    </Float64>
    <Float64 name="y" valueReference="3" causality="output">
      <Dimension start="3"/>
    </Float64>
    <Float64 name="s" valueReference="4" causality="output"/>
    <Float64 name="w" valueReference="5" causality="parameter" variability="fixed"
        start="1 2 3 4">
      <Dimension start="2"/><Dimension start="2"/>
    </Float64>
    <Float64 name="wsum" valueReference="6" causality="output"/>
    <Float64 name="steps" valueReference="7" causality="output" variability="discrete"/>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="3" dependencies="1 2"/>
    <Output valueReference="4" dependencies="2"/>
    <Output valueReference="6" dependencies="5"/>
    <Output valueReference="7" dependencies=""/>
  </ModelStructure>
</fmiModelDescription>
"""


@pytest.fixture(scope="module")
def array_fmu(tmp_path_factory) -> Path:
    """The ArrayGain FMU, compiled from its C source."""
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        pytest.skip("no C compiler")
    out = tmp_path_factory.mktemp("array_fmu")
    library = out / "ArrayGain.so"
    subprocess.run([cc, "-std=c99", "-O1", "-shared", "-fPIC", "-o", str(library), str(SOURCE)],
                   check=True, capture_output=True)
    fmu = out / "ArrayGain.fmu"
    with zipfile.ZipFile(fmu, "w") as zf:
        zf.writestr("modelDescription.xml", MODEL_DESCRIPTION)
        zf.write(library, "binaries/x86_64-linux/ArrayGain.so")
    return fmu


def run(tmp_path: Path, text: str):
    path = tmp_path / "arrays.toml"
    path.write_text(text, encoding="utf-8")
    master = Master(load_scenario(path), [MemoryRecorder()], handle_signals=False)
    master.run()
    return master.observers[0].results(), master.algorithm.stepping


@pytest.mark.skipif(not (REFERENCE / "3.0" / "Dahlquist.fmu").is_file(),
                    reason="no FMI 3.0 Reference FMUs")
def test_array_elements_connected_set_and_read(tmp_path, array_fmu):
    dahlquist = (REFERENCE / "3.0" / "Dahlquist.fmu").as_posix()
    r, stepping = run(tmp_path, f"""
connections = ["d.x -> a.u[2]", "a.y[3] -> b.u[1]"]
[simulation]
stop = 1.0
base_step = 0.1
[instances.d]
fmu = "{dahlquist}"
[instances.a]
fmu = "{array_fmu.as_posix()}"
parameters = {{ k = 0.5, "w[2]" = 10.0, "u[3]" = 7.0 }}
[instances.b]
fmu = "{array_fmu.as_posix()}"
[recording]
interval = 0.1
signals = ["d.x", "a.y", "a.s", "a.wsum", "a.steps", "b.y[1]", "b.s", "b.wsum"]
""")
    x = r["d.x"]
    assert x[0] == 1.0 and 0.3 < x[-1] < 0.4 and np.all(np.diff(x) < 0)     # x' = -x
    # u[1] keeps its start value 1, u[2] is driven by d.x, u[3] was set to 7
    assert np.array_equal(r["a.y[1]"], np.full(11, 0.5))
    assert np.array_equal(r["a.y[2]"], 0.5 * x)
    assert np.array_equal(r["a.y[3]"], np.full(11, 3.5))
    assert np.array_equal(r["a.s"], 1.0 + x + 7.0)
    assert np.array_equal(r["a.wsum"], np.full(11, 1 + 2 * 10 + 3 * 3 + 4 * 4))   # row-major
    assert np.array_equal(r["a.steps"], np.arange(11.0))
    # b.u[1] = a.y[3] = 3.5 (k = 2 by default), u[2], u[3] at their starts 2, 3
    assert np.array_equal(r["b.y[1]"], np.full(11, 7.0))
    assert np.array_equal(r["b.s"], np.full(11, 3.5 + 2 + 3))
    assert np.array_equal(r["b.wsum"], np.full(11, 1 + 2 * 2 + 3 * 3 + 4 * 4))
    assert stepping == "python"        # array elements are gathered in Python


def test_an_array_input_element_out_of_range_is_refused(tmp_path, array_fmu):
    path = tmp_path / "bad.toml"
    path.write_text(f"""
connections = ["a.y[1] -> b.u[4]"]
[simulation]
stop = 1.0
base_step = 0.1
[instances.a]
fmu = "{array_fmu.as_posix()}"
[instances.b]
fmu = "{array_fmu.as_posix()}"
""", encoding="utf-8")
    from orchestration.cosim.scenario import ScenarioError

    with pytest.raises(ScenarioError) as e:
        load_scenario(path)
    assert "'b.u[4]': elements outside 1..3 of 'b.u'" in str(e.value)
