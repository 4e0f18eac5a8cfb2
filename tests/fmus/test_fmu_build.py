"""The built FMUs as files: model description, documentation, stamp; and the build API."""
from __future__ import annotations

import json
import re
import shutil
import zipfile
from pathlib import Path

import pytest
from fmpy import read_model_description
from fmpy.validation import validate_fmu

import components
from components.catalog import MODELS, block_class
from components.parameters import describe
from fmu_host import fmu_file
from orchestration import build

NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*(\[[1-9][0-9]*\])?$")


def test_validates_without_problems(fmu_dir, model):
    path = fmu_file(fmu_dir, model)
    assert validate_fmu(str(path)) == []
    md = read_model_description(str(path))
    assert md.modelName == model
    assert md.coSimulation.modelIdentifier == model
    assert md.coSimulation.needsExecutionTool is False
    assert md.coSimulation.canGetAndSetFMUstate is True
    assert md.coSimulation.canSerializeFMUstate is True
    assert md.author == "biplane-cosim"
    assert md.version == components.__version__
    assert md.description


def test_structured_names_and_vectors(fmu_dir, model):
    md = read_model_description(str(fmu_file(fmu_dir, model)))
    assert md.variableNamingConvention == "structured"
    names = [v.name for v in md.modelVariables]
    assert len(names) == len(set(names))
    for n in names:
        assert NAME.match(n), n
    cls = block_class(model)
    for sig in cls.inputs + cls.outputs:
        expected = sig.element_names()
        assert expected == ([sig.name] if sig.size == 1
                            else [f"{sig.name}[{i}]" for i in range(1, sig.size + 1)])
        assert [n for n in names if n == sig.name or n.startswith(sig.name + "[")] == expected


def test_every_variable_has_a_description_with_its_unit(fmu_dir, model):
    md = read_model_description(str(fmu_file(fmu_dir, model)))
    units = {u.name for u in md.unitDefinitions}
    cls = block_class(model)
    declared = {}
    for sig in cls.inputs + cls.outputs:
        for i, n in enumerate(sig.element_names()):
            declared[n] = sig.element_unit(i)
    for info in describe(cls.Params):
        elements = [f"{info.name}[{i + 1}]" for i in range(info.size)] if info.size else [info.name]
        for n in elements:
            declared[n] = info.unit
    for v in md.modelVariables:
        unit = declared[v.name]
        assert v.description, v.name
        assert f"[{unit or '1'}]" in v.description, (v.name, v.description)
        if v.type == "Real" and unit and unit != "-":
            assert v.unit == unit, v.name
            assert unit in units


def test_parameter_starts_are_the_documented_defaults(fmu_dir, model):
    md = read_model_description(str(fmu_file(fmu_dir, model)))
    by_name = {v.name: v for v in md.modelVariables}
    infos = describe(block_class(model).Params)
    n_params = 0
    for info in infos:
        values = info.default if info.size else (info.default,)
        for i, default in enumerate(values):
            v = by_name[f"{info.name}[{i + 1}]" if info.size else info.name]
            assert v.causality == "parameter" and v.variability == "fixed"
            start = {"Real": float, "Integer": int, "String": str,
                     "Boolean": lambda s: s in ("true", "1")}[v.type](v.start)
            assert start == default and type(start) is type(default), (v.name, v.start, default)
            n_params += 1
    assert n_params == sum(1 for v in md.modelVariables if v.causality == "parameter")


def test_causality_and_output_dependencies(fmu_dir, model):
    md = read_model_description(str(fmu_file(fmu_dir, model)))
    cls = block_class(model)
    inputs = [v for v in md.modelVariables if v.causality == "input"]
    outputs = [v for v in md.modelVariables if v.causality == "output"]
    assert len(inputs) == sum(s.size for s in cls.inputs)
    assert len(outputs) == sum(s.size for s in cls.outputs)
    assert all(v.variability == "continuous" and v.start is not None for v in inputs)
    # exact outputs carry their start value, calculated ones none (FMI 2.0) and are exactly the
    # initial unknowns (test_model_description.py checks which and why)
    for v in outputs:
        assert v.initial in ("exact", "calculated"), v.name
        assert (v.start is not None) == (v.initial == "exact"), v.name
    assert ([u.variable.name for u in md.initialUnknowns]
            == [v.name for v in outputs if v.initial == "calculated"])
    feed = cls.feedthrough_signals()
    assert [u.variable.name for u in md.outputs] == [v.name for v in outputs]
    for u in md.outputs:
        signal = u.variable.name.split("[")[0]
        if signal in feed:
            assert u.dependencies is None          # depends on all inputs
        else:
            assert u.dependencies == []


def test_documentation_page(fmu_dir, model):
    cls = block_class(model)
    with zipfile.ZipFile(fmu_file(fmu_dir, model)) as zf:
        index = zf.read("documentation/index.html").decode()
        readme = zf.read("documentation/README.md").decode()
        md_names = {v.name for v in read_model_description(zf.filename).modelVariables}
    for name in md_names:
        assert f"`{name}`" in readme
        assert f"<code>{name}</code>" in index
    first_equation_line = next(line.strip() for line in (cls.equations or cls.__doc__).splitlines()
                               if line.strip())
    assert first_equation_line in readme
    for info in describe(cls.Params):
        assert info.range_text in readme


def test_bundles_components_without_pycache_and_a_matching_stamp(fmu_dir, model):
    path = fmu_file(fmu_dir, model)
    with zipfile.ZipFile(path) as zf:
        names = zf.namelist()
    assert "resources/components/__init__.py" in names
    assert "resources/biplane_fmu_support/slave.py" in names
    assert f"resources/{build.script(model)[0]}" in names
    assert not [n for n in names if "__pycache__" in n or n.endswith(".pyc")]
    stamp = build.read_stamp(path)
    assert stamp["components_version"] == components.__version__
    assert stamp["components_digest"] == components.source_digest()
    assert stamp["model_name"] == model
    assert stamp["build_time"]


def test_components_identity_is_the_packages_own_digest():
    assert build.components_identity() == (components.__version__, components.source_digest())
    from biplane_fmu_support import tree_digest
    assert tree_digest(build.COMPONENTS_DIR) == components.source_digest()


def test_check_same_build_accepts_one_build_and_rejects_a_mix(fmu_dir, tmp_path):
    paths = sorted(fmu_dir.glob("*.fmu"))
    assert build.check_same_build(paths)["components_digest"] == components.source_digest()
    odd = tmp_path / paths[0].name
    with zipfile.ZipFile(paths[0]) as src, zipfile.ZipFile(odd, "w") as dst:
        for item in src.infolist():
            data = src.read(item)
            if item.filename == build.STAMP_ARCNAME:
                stamp = json.loads(data)
                stamp["components_digest"] = "0" * 16
                data = json.dumps(stamp).encode()
            dst.writestr(item, data)
    with pytest.raises(build.BuildError, match="different code"):
        build.check_same_build(paths[1:] + [odd])


def test_unknown_model_names_are_rejected(tmp_path):
    with pytest.raises(build.BuildError, match="unknown model.*BiplanePlane.*BiplanePlant"):
        build.build_fmus(tmp_path, ["BiplanePlane"])


def _rewrite_stamp(path: Path, **changes) -> None:
    tmp = path.with_suffix(".rewrite")
    with zipfile.ZipFile(path) as src, zipfile.ZipFile(tmp, "w") as dst:
        for item in src.infolist():
            data = src.read(item)
            if item.filename == build.STAMP_ARCNAME:
                data = json.dumps({**json.loads(data), **changes}).encode()
            dst.writestr(item, data)
    tmp.replace(path)


def test_ensure_built_rebuilds_stale_and_skips_fresh(fmu_dir, tmp_path, monkeypatch):
    out = tmp_path / "out"
    out.mkdir()
    for m in ("BiplanePlant", "BiplaneTrajectory"):
        shutil.copy2(fmu_file(fmu_dir, m), out)
    assert build.stale_or_missing(out, ["BiplanePlant", "BiplaneTrajectory"]) == []
    calls = []
    real_build = build.build_fmus
    monkeypatch.setattr(build, "build_fmus",
                        lambda o, ms: calls.append(list(ms)) or real_build(o, ms))

    paths = build.ensure_built(out, ["BiplanePlant", "BiplaneTrajectory"])
    assert calls == [] and paths == [out / "BiplanePlant.fmu", out / "BiplaneTrajectory.fmu"]

    _rewrite_stamp(out / "BiplanePlant.fmu", components_digest="0123456789abcdef")
    assert build.stale_or_missing(out, ["BiplanePlant", "BiplaneTrajectory"]) == ["BiplanePlant"]
    build.ensure_built(out, ["BiplanePlant", "BiplaneTrajectory"])
    assert calls == [["BiplanePlant"]]
    stamp = build.read_stamp(out / "BiplanePlant.fmu")
    assert stamp["components_digest"] == components.source_digest()
    assert build.stale_or_missing(out, ["BiplanePlant", "BiplaneTrajectory"]) == []

    (out / "BiplaneTrajectory.fmu").unlink()
    build.ensure_built(out, ["BiplanePlant", "BiplaneTrajectory"])
    assert calls[-1] == ["BiplaneTrajectory"] and (out / "BiplaneTrajectory.fmu").is_file()


def test_fmu_path_and_scripts_follow_the_registry():
    """Each model's FMU script is generated from its registry entry: a thin slave over the
    block, a unique module name, importing modules (not classes)."""
    for m in MODELS:
        name, text = build.script(m)
        assert name == f"{MODELS[m].script_name}.py"
        assert f"class {m}(biplane_fmu_support.BlockSlave):" in text
        module, cls = MODELS[m].block.split(":")
        assert f"import {module}\n" in text and f"block_class = {module}.{cls}\n" in text
        assert "from " not in text.split('"""')[-1]
        namespace: dict = {}
        with build._project_on_path():                       # it runs: the slave is its block's
            exec(compile(text, name, "exec"), namespace)
        assert namespace[m].block_class is MODELS[m].block_class()
    assert build.fmu_path("BiplaneWind", "/x") == Path("/x/BiplaneWind.fmu")
    assert build.fmu_path("BiplaneWind") == build.DEFAULT_OUT / "BiplaneWind.fmu"
    assert len({build.script(m)[0] for m in MODELS}) == len(MODELS)
    with pytest.raises(build.BuildError, match="unknown model 'BiplaneNope'"):
        build.script("BiplaneNope")


def test_the_registry_is_consistent():
    from components import catalog
    assert catalog.check() == []
    assert [m.label for m in catalog.of_role("controller")] == ["BSC", "ITSMC", "HC", "ABSC",
                                                               "AHC"]
    assert {m.name for m in catalog.MODELS.values() if m.adaptive} == {"BiplaneABSC",
                                                                      "BiplaneAHC"}


def test_the_guid_is_the_build_stamps_so_a_rebuild_of_the_same_code_keeps_it(fmu_dir, tmp_path):
    """A host reading modelDescription.xml while another process rebuilds the file (two test
    workers, two shells) still instantiates: same code, same GUID; other code, another GUID."""
    from biplane_fmu_support.model_description import stamp_guid

    first = fmu_file(fmu_dir, "BiplaneTrajectory")
    again = build.build_fmus(tmp_path, models=["BiplaneTrajectory"])[0]
    guids = []
    for path in (first, again):
        with zipfile.ZipFile(path) as z:
            own = z.read("resources/fmu_guid.txt").decode().strip()
            stamp = json.loads(z.read(build.STAMP_ARCNAME))
        assert read_model_description(str(path)).guid == own
        guids.append(own)
    assert guids[0] == guids[1]
    assert stamp["build_time"]                 # the build time is not part of the identity
    changed = {**stamp, "components_digest": "0" * 16}
    (tmp_path / "a.json").write_text(json.dumps({**stamp, "build_time": "later"}))
    (tmp_path / "b.json").write_text(json.dumps(changed))
    assert stamp_guid(tmp_path / "a.json") == guids[0]
    assert stamp_guid(tmp_path / "b.json") not in (None, guids[0])
    assert stamp_guid(tmp_path / "missing.json") is None
