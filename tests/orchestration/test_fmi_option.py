"""``--fmi 3``: a scenario's FMUs named by model taken as FMI 3.0 (``<Model>_fmi3.fmu``), the
same run to the byte as with the FMI 2.0 ones."""
from __future__ import annotations

import json

import pytest

from orchestration.cli import main
from orchestration.project import ProjectResolver


def test_a_run_with_fmi_3_is_the_fmi_2_run_through_the_fmi_3_fmus(tmp_path, capsys):
    for fmi in ("2", "3"):
        assert main(["run", "default", "--stop", "0.3", "--fmi", fmi, "--quiet", "--no-plots",
                     "--out", str(tmp_path / fmi)]) == 0
    capsys.readouterr()
    assert (tmp_path / "3" / "results.csv").read_bytes() == \
        (tmp_path / "2" / "results.csv").read_bytes()
    meta = json.loads((tmp_path / "3" / "metadata.json").read_text())
    fmus = [inst["fmu"] for inst in meta["instances"].values()]
    assert len(fmus) == 5 and all(f.endswith("_fmi3.fmu") for f in fmus), fmus


def test_validate_with_fmi_3_names_the_fmi_3_files_and_how_to_build_them(tmp_path, capsys):
    assert main(["validate", "default", "--fmi", "3", "--fmu-dir", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert f"not found at {tmp_path / 'BiplanePlant_fmi3.fmu'} (not built yet)" in err
    assert f"'biplane-cosim build --out {tmp_path} --fmi 3' builds them all now" in err


def test_the_resolver_refuses_another_fmi_version():
    with pytest.raises(ValueError, match=r"FMI version 4; expected 2 or 3"):
        ProjectResolver(fmi=4)
