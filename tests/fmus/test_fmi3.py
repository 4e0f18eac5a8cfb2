"""The FMI 3.0 FMUs (``biplane-cosim build --fmi 3``): built, validated, the same bits as FMI 2.0.

Every FMU is built for both versions from this tree; fmpy's FMU2Slave and FMU3Slave run the two
with the same inputs and parameters, and every output of every step must be the same double
(compared as bit patterns). The model descriptions must declare the same variables, and the FMI
3.0 one passes ``fmpy.validation.validate_fmu`` with no problem, as the Reference FMUs do.
"""
from __future__ import annotations

import json
import zipfile
from pathlib import Path
from xml.etree import ElementTree

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu

from components.catalog import MODELS, block_class
from fmu3_host import Extracted3, Logger3, run_fmu3, set_parameters3
from fmu_host import Extracted, Logger, input_sequence, run_fmu
from orchestration.build import BuildError, build_fmus, fmu_path, parse_fmi_versions

REPO = Path(__file__).resolve().parents[2]
REFERENCE_FMUS = REPO.parent / "shared" / "tools" / "reference-fmus" / "3.0"
N_STEPS = 300
H = 1e-3


@pytest.fixture(scope="module")
def both_dir(tmp_path_factory) -> Path:
    """Every model built for FMI 2.0 and 3.0 into one folder, by one call."""
    out = tmp_path_factory.mktemp("fmi23")
    paths = build_fmus(out, list(MODELS), fmi=(2, 3))
    assert [p.name for p in paths] == ([f"{m}.fmu" for m in MODELS]
                                       + [f"{m}_fmi3.fmu" for m in MODELS])
    return out


@pytest.fixture(scope="module")
def ex23(both_dir):
    cache: dict[tuple[str, int], object] = {}

    def get(model: str, fmi: int):
        if (model, fmi) not in cache:
            cache[model, fmi] = (Extracted3.of(both_dir, model) if fmi == 3
                                 else Extracted.of(fmu_path(model, both_dir)))
        return cache[model, fmi]

    return get


def bits(a: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=np.float64).view(np.uint64)


@pytest.mark.parametrize("model", list(MODELS))
def test_fmi3_fmu_validates_and_declares_what_fmi2_declares(model, both_dir):
    path = fmu_path(model, both_dir, fmi=3)
    assert validate_fmu(str(path)) == []
    md3 = read_model_description(str(path))
    md2 = read_model_description(str(fmu_path(model, both_dir)))
    assert md3.fmiVersion == "3.0"
    assert md3.coSimulation.modelIdentifier == model
    with zipfile.ZipFile(path) as zf:
        root = ElementTree.fromstring(zf.read("modelDescription.xml"))
    assert root.get("instantiationToken") == md3.guid
    cs = root.find("CoSimulation").attrib
    assert (cs["canGetAndSetFMUState"], cs["canSerializeFMUState"], cs["needsExecutionTool"],
            cs["hasEventMode"]) == ("true", "true", "false", "false")
    de2, de3 = md2.defaultExperiment, md3.defaultExperiment
    assert (de3.startTime, de3.stopTime, de3.stepSize) == (de2.startTime, de2.stopTime,
                                                           de2.stepSize)
    types = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean", "String": "String"}
    [time] = [v for v in md3.modelVariables if v.causality == "independent"]
    assert (time.name, time.type, time.valueReference) == ("time", "Float64",
                                                           len(md2.modelVariables))
    rest = [v for v in md3.modelVariables if v is not time]
    assert len(rest) == len(md2.modelVariables)
    for v2, v3 in zip(md2.modelVariables, rest):
        assert (v3.name, v3.valueReference, v3.causality, v3.variability, v3.initial,
                v3.unit, v3.min, v3.max, v3.start, v3.description) == (
            v2.name, v2.valueReference, v2.causality, v2.variability, v2.initial, v2.unit,
            v2.min, v2.max, v2.start, v2.description)
        assert v3.type == types[v2.type]
    assert [u.variable.name for u in md3.outputs] == [u.variable.name for u in md2.outputs]
    assert ([sorted(d.name for d in u.dependencies or []) for u in md3.initialUnknowns]
            == [sorted(d.name for d in u.dependencies or []) for u in md2.initialUnknowns])
    with zipfile.ZipFile(path) as zf:
        names = set(zf.namelist())
        stamp = json.loads(zf.read("resources/build_stamp.json"))
        token = zf.read("resources/fmu_guid.txt").decode().strip()
        page = zf.read("documentation/index.html").decode()
    assert f"binaries/x86_64-linux/{model}.so" in names
    assert not any(n.startswith("binaries/linux64/") for n in names)
    assert stamp["fmi_version"] == "3.0" and stamp["model_name"] == model
    assert token == md3.guid != md2.guid
    assert "fmi2" not in page and model in page


def test_reference_fmus_validate_as_the_control():
    fmus = sorted(REFERENCE_FMUS.glob("*.fmu"))
    if not fmus:
        pytest.skip(f"no Reference FMUs in {REFERENCE_FMUS}")
    assert {f.name: validate_fmu(str(f)) for f in fmus} == {f.name: [] for f in fmus}


@pytest.mark.parametrize("model", list(MODELS))
def test_fmi3_outputs_equal_fmi2_outputs_to_the_bit(model, ex23):
    cls = block_class(model)
    u = input_sequence(cls, N_STEPS)
    y2 = run_fmu(ex23(model, 2), Logger(), u, H)
    y3 = run_fmu3(ex23(model, 3), Logger3(), u, H)
    assert y2.shape == y3.shape == (N_STEPS + 1, sum(s.size for s in cls.outputs))
    assert np.isfinite(y2).all()
    assert np.ptp(y2, axis=0).any(), "the outputs must move for the comparison to mean much"
    np.testing.assert_array_equal(bits(y3), bits(y2))


@pytest.mark.parametrize("model", ["BiplanePlant", "BiplaneWind", "BiplaneAHC"])
def test_fmi3_equals_fmi2_with_other_parameters_and_start_time(model, ex23):
    params = {"BiplanePlant": {"Ixz": 0.1, "torque_max[3]": 6.0},
              "BiplaneWind": {"intensity": "moderate", "seed": 7, "mean_speed": 5.0},
              "BiplaneAHC": {"k1": 3.0}}[model]
    u = input_sequence(block_class(model), 120, seed=3)
    y2 = run_fmu(ex23(model, 2), Logger(), u, 0.02, params=params, t0=1.5)
    y3 = run_fmu3(ex23(model, 3), Logger3(), u, 0.02, params=params, t0=1.5)
    np.testing.assert_array_equal(bits(y3), bits(y2))


def test_fmi3_state_restored_from_bytes_continues_to_the_bit(ex23):
    """A state saved at step 100, serialised, read into a second instance and restored there:
    the next 100 steps give the first instance's outputs exactly, random generators included."""
    model = "BiplaneWind"
    ex = ex23(model, 3)
    u = input_sequence(block_class(model), 200, seed=5)
    ins = [ex.vr[n] for n in ex.names("input")]
    outs = [ex.vr[n] for n in ex.names("output")]
    logger = Logger3()
    a, b = ex.instantiate("a", logger), ex.instantiate("b", logger)
    try:
        for fmu in (a, b):
            set_parameters3(fmu, ex, {"intensity": "severe"})
            fmu.enterInitializationMode(startTime=0.0)
            fmu.exitInitializationMode()
        for k in range(100):
            a.setFloat64(ins, list(u[k]))
            a.doStep(k * H, H)
        state = a.getFMUState()
        blob = a.serializeFMUState(state)
        restored = b.deserializeFMUState(blob)
        b.setFMUState(restored)
        ya, yb = [], []
        for k in range(100, 200):
            for fmu, ys in ((a, ya), (b, yb)):
                fmu.setFloat64(ins, list(u[k]))
                fmu.doStep(k * H, H)
                ys.append(fmu.getFloat64(outs + [ex.vr["time"]]))
        a.freeFMUState(state)
        b.freeFMUState(restored)
    finally:
        a.freeInstance()
        b.freeInstance()
    ya_, yb_ = np.array(ya), np.array(yb)
    assert abs(ya_[-1, -1] - 200 * H) < 1e-12       # the independent variable, time
    assert np.ptp(ya_[:, :-1], axis=0).any()
    np.testing.assert_array_equal(bits(yb_), bits(ya_))
    assert logger.errors() == []


def test_fmi3_error_reaches_the_log_message_callback_with_fmi3_names(ex23):
    """A parameter out of range: fmi3EnterInitializationMode returns Error, and logMessage gets
    one message naming the parameter and its range, with FMI 3.0 names only."""
    ex = ex23("BiplanePlant", 3)
    logger = Logger3()
    fmu = ex.instantiate("bad", logger)
    try:
        set_parameters3(fmu, ex, {"Ixx": -1.0})
        with pytest.raises(FMICallException) as e:
            fmu.enterInitializationMode(startTime=0.0)
        assert e.value.status == 3
        with pytest.raises(FMICallException) as e:
            fmu.doStep(0.0, H)
        assert e.value.status == 3
    finally:
        fmu.freeInstance()
    errors = logger.errors()
    assert any("'Ixx' = -1.0" in m and "out of range" in m for m in errors), errors
    assert any(m.startswith("BiplanePlant (instance 'bad'): fmi3DoStep refused: ")
               for m in errors), errors
    assert not any("fmi2" in r.message for r in logger.records), logger.records


def test_fmi3_wrong_token_is_refused_with_the_reason(ex23):
    ex = ex23("BiplaneHC", 3)
    logger = Logger3()
    from fmpy.fmi3 import FMU3Slave
    fmu = FMU3Slave(guid="not-the-token", unzipDirectory=ex.directory,
                    modelIdentifier="BiplaneHC", instanceName="x")
    with pytest.raises(Exception, match="Failed to instantiate"):
        fmu.instantiate(loggingOn=True, logMessage=logger.callback)
    [message] = logger.errors()
    assert "fmi3InstantiateCoSimulation refused: the GUID 'not-the-token'" in message


def test_fmi_versions_of_the_command_line():
    assert parse_fmi_versions("3") == [3]
    assert parse_fmi_versions("2,3") == [2, 3]
    assert parse_fmi_versions(" 3 , 2,3") == [3, 2]
    with pytest.raises(BuildError, match="FMI version 4 is not built"):
        parse_fmi_versions("2,4")
    with pytest.raises(BuildError, match="'x' is not an FMI version"):
        parse_fmi_versions("x")


def test_fmi3_fmu_runs_from_an_odd_path_and_again_after_re_extraction(ex23, tmp_path):
    """The file copied under a folder named with space, ``+``, ``(``, ``#``, ``%`` and ``ü``,
    extracted there, run, extracted again into the same folder and run again in this process:
    both runs give the bits of the FMU run from its build folder."""
    import shutil

    from fmpy import extract

    ex = ex23("BiplaneTrajectory", 3)
    odd = tmp_path / "odd dir +(1)#2%3 ü"
    odd.mkdir()
    copy = odd / "BiplaneTrajectory(copy)+ü_fmi3.fmu"
    shutil.copy2(ex.path, copy)
    u = np.zeros((101, 0))
    reference = run_fmu3(ex, Logger3(), u, H)
    runs = []
    for _ in range(2):
        directory = extract(str(copy), unzipdir=str(odd / "x"))
        moved = Extracted3(copy, directory, ex.md, ex.vr)
        runs.append(run_fmu3(moved, Logger3(), u, H))
    assert np.ptp(reference, axis=0).any()
    for y in runs:
        np.testing.assert_array_equal(bits(y), bits(reference))


def test_fmi3_fmus_are_stale_or_fresh_by_their_own_stamp(both_dir, tmp_path):
    """An FMI 3.0 FMU is up to date for FMI 3.0 only; the FMI 2.0 file beside it is another."""
    import shutil

    from orchestration import build

    shutil.copy2(fmu_path("BiplaneHC", both_dir, fmi=3), tmp_path)
    assert build.stale_or_missing(tmp_path, ["BiplaneHC"], fmi=3) == []
    assert build.stale_or_missing(tmp_path, ["BiplaneHC"]) == ["BiplaneHC"]
    assert build.ensure_built(tmp_path, ["BiplaneHC"], fmi=3) == [tmp_path / "BiplaneHC_fmi3.fmu"]
    assert build.read_stamp(tmp_path / "BiplaneHC_fmi3.fmu") == build.read_stamp(
        fmu_path("BiplaneHC", both_dir, fmi=3))         # not rebuilt
    assert not (tmp_path / "BiplaneHC.fmu").exists()
