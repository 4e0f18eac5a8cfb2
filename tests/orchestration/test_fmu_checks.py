"""FMUs from elsewhere: checked against their build stamp before any code runs, and their model
descriptions against what FMI 2.0 allows. Real FMUs (this project's, built here, and a pythonfmu
test FMU), edited with zipfile; the real command line."""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from orchestration.build import build_fmus, modified_members
from orchestration.cli import main

ROOT = Path(__file__).resolve().parents[2]
DEFAULT_MODELS = ["BiplanePlant", "BiplaneWind", "BiplaneTrajectory", "BiplaneEstimator",
                  "BiplaneHC"]
GAIN = """
[simulation]
stop = 0.05
base_step = 0.01
[instances.a]
fmu = "{fmu}"
"""


@pytest.fixture(scope="module")
def built(tmp_path_factory) -> Path:
    """The default scenario's FMUs, built here."""
    out = tmp_path_factory.mktemp("checked_fmus")
    build_fmus(out, DEFAULT_MODELS)
    return out


def rewrite(src: Path, dest: Path, edit) -> Path:
    """A copy of the archive ``src`` at ``dest``, ``edit(name, data)`` -> new data or None."""
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dest, "w", zipfile.ZIP_DEFLATED) as zout:
        for info in zin.infolist():
            data = edit(info.filename, zin.read(info))
            if data is not None:
                zout.writestr(info, data)
    return dest


def cli(*args: str) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.run([sys.executable, "-m", "orchestration", *args], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=300)


def test_an_edited_fmu_is_refused_before_its_code_runs_or_run_with_trust_modified(built,
                                                                                  tmp_path):
    fmus = tmp_path / "fmus"
    shutil.copytree(built, fmus)
    marker = tmp_path / "the_edit_ran"
    plant = fmus / "BiplanePlant.fmu"
    code = f"\nimport pathlib\npathlib.Path({str(marker)!r}).write_text('ran')\n".encode()
    rewrite(built / "BiplanePlant.fmu", plant,
            lambda n, d: d + code if n == "resources/biplane_plant.py" else d)
    r = cli("validate", "default", "--fmu-dir", str(fmus))
    assert r.returncode == 0, r.stderr
    assert (f"instance 'plant': {plant} is not as its build left it (resources/biplane_plant.py: "
            f"digest ") in r.stdout
    assert "'run' refuses it without --trust-modified" in r.stdout and not marker.exists()
    out = tmp_path / "res"
    args = ("run", "default", "--fmu-dir", str(fmus), "--stop", "0.01", "--out", str(out),
            "--no-plots", "--quiet")
    r = cli(*args)
    assert r.returncode == 2, r.stderr
    assert f"error: {plant} is not as its build left it (resources/biplane_plant.py: digest " \
        in r.stderr
    assert ("refused before any of its code runs. Rebuild it ('biplane-cosim build'), or pass "
            "--trust-modified to run it anyway (recorded in metadata.json)") in r.stderr
    assert not marker.exists() and not (out / "results.csv").exists()
    r = cli(*args, "--trust-modified")
    assert r.returncode == 0, r.stderr
    assert marker.read_text() == "ran"                       # it was the edited code that ran
    meta = json.loads((out / "metadata.json").read_text())
    stamp = meta["instances"]["plant"]["stamp"]
    assert stamp["trusted_modified"] is True
    assert any(m.startswith("resources/biplane_plant.py") for m in stamp["modified"])
    assert "modified" not in meta["instances"]["wind"]["stamp"]


def test_the_build_records_every_member_and_any_change_is_named(built, tmp_path):
    original = built / "BiplaneWind.fmu"
    assert modified_members(original) == []
    edited = rewrite(original, tmp_path / "BiplaneWind.fmu",
                     lambda n, d: None if n == "documentation/index.html" else
                     d + b"#" if n == "binaries/linux64/biplane_loader.cfg" else d)
    with zipfile.ZipFile(edited, "a") as zf:
        zf.writestr("resources/sitecustomize.py", "print('hello')\n")
    assert modified_members(edited) == ["binaries/linux64/biplane_loader.cfg: changed",
                                        "resources/sitecustomize.py: added",
                                        "documentation/index.html: removed"]


def _gain(test_fmus, tmp_path: Path, edit) -> Path:
    """A scenario of one CosimGain whose model description is ``edit(text)``."""
    fmu = rewrite(test_fmus["CosimGain"], tmp_path / "Edited.fmu",
                  lambda n, d: edit(d.decode()).encode() if n == "modelDescription.xml" else d)
    path = tmp_path / "s.toml"
    path.write_text(GAIN.format(fmu=fmu.as_posix()), encoding="utf-8")
    return path


@pytest.mark.parametrize("edit, message", [
    (lambda t: t.replace('modelIdentifier="CosimGain"', 'modelIdentifier="../../../tmp/x/evil"'),
     "modelIdentifier '../../../tmp/x/evil' is not a plain file name; it names the FMU's library "
     "(binaries/<platform>/<modelIdentifier>.so), which must be inside the FMU"),
    (lambda t: t.replace('name="steps" valueReference="6"',
                         'name="steps" valueReference="1099511627776"'),
     "variable 'steps': valueReference 1099511627776 is outside 0 .. 4294967295 (an FMI value "
     "reference is an unsigned 32-bit int)"),
    (lambda t: t.replace('name="b" valueReference="1"', 'name="g" valueReference="1"'),
     "variable name 'g' is declared twice (valueReferences 0 and 1); names must be unique"),
    (lambda t: t.replace('fmiVersion="2.0"', 'fmiVersion="1.0"'),
     "FMI version '1.0' (modelDescription.xml, fmiVersion); the master runs FMI 2.0 and 3.0 "
     "FMUs"),
    (lambda t: t.replace('fmiVersion="2.0"', 'fmiVersion="3.0"'),
     "cannot read the model description (FMI 3.0): 'ScalarVariable'"),
], ids=["model-identifier-path", "value-reference-2**40", "duplicate-name", "fmi-1.0",
        "fmi-2.0-labelled-3.0"])
def test_a_model_description_fmi_2_0_does_not_allow_is_refused(test_fmus, tmp_path, capsys,
                                                               edit, message):
    path = _gain(test_fmus, tmp_path, edit)
    assert main(["validate", str(path)]) == 2
    err = capsys.readouterr().err
    assert f"instance 'a': {tmp_path / 'Edited.fmu'}: {message}" in err
    assert main(["inspect", str(tmp_path / "Edited.fmu")]) == 2
    assert message in capsys.readouterr().err


@pytest.mark.parametrize("target, what", [("/dev/zero", "a character device"),
                                          ("folder.fmu", "a folder")])
def test_an_fmu_path_that_is_not_a_file_says_what_it_is(tmp_path, capsys, target, what):
    (tmp_path / "folder.fmu").mkdir()
    path = tmp_path / "s.toml"
    path.write_text(GAIN.format(fmu=target), encoding="utf-8")
    assert main(["validate", str(path)]) == 2
    full = target if target.startswith("/") else tmp_path / target
    assert f"instance 'a': FMU file {full} is {what}, not an FMU file" in capsys.readouterr().err


def test_export_to_toml_keeps_an_edited_fmu_and_says_so(built, tmp_path, capsys):
    ssp = tmp_path / "default.ssp"
    assert main(["export", "default", "--fmu-dir", str(built), "--stop", "0.1",
                 "--ssp", str(ssp)]) == 0
    trojan = rewrite(ssp, tmp_path / "trojan.ssp", lambda n, d: d)
    with zipfile.ZipFile(ssp) as zf:
        plant = zf.read("resources/BiplanePlant.fmu")
    (tmp_path / "plant.fmu").write_bytes(plant)
    rewrite(tmp_path / "plant.fmu", tmp_path / "edited.fmu",
            lambda n, d: d + b"\nprint('trojan')\n" if n == "resources/biplane_plant.py" else d)
    edited = (tmp_path / "edited.fmu").read_bytes()
    rewrite(ssp, trojan, lambda n, d: edited if n == "resources/BiplanePlant.fmu" else d)
    capsys.readouterr()
    out = tmp_path / "out" / "trojan.toml"
    assert main(["export", str(trojan), "--fmu-dir", str(built), "--toml", str(out)]) == 0
    err = capsys.readouterr().err
    assert ("note: instance 'plant': BiplanePlant.fmu carries the build stamp of model "
            "'BiplanePlant' but is not as its build left it (resources/biplane_plant.py: "
            "digest ") in err
    assert "kept as the FMU file, not named by its model" in err
    text = out.read_text()
    assert 'fmu = "resources/BiplanePlant.fmu"' in text and 'fmu = "BiplaneWind"' in text
    assert (out.parent / "resources" / "BiplanePlant.fmu").read_bytes() == edited
