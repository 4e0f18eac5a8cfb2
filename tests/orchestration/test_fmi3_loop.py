"""The default loop with this project's FMI 3.0 FMUs equals it with the FMI 2.0 ones, to the bit.

The five FMUs of ``orchestration/scenarios/default.toml`` built for both versions
(``biplane-cosim build --fmi 2,3``) and swapped in with ``use``: the same scenario file, the
master reading each FMU's version; results.csv byte for byte, and both stepped by the native
loop with the GIL held (docs/performance.md, "FMI 3.0 in the native loop").
"""
from __future__ import annotations

import json

import pytest

from orchestration.api import load_scenario, simulate
from orchestration.build import build_fmus, fmu_path
from orchestration.cosim import native_steps

MODELS = {"trajectory": "BiplaneTrajectory", "plant": "BiplanePlant", "wind": "BiplaneWind",
          "estimator": "BiplaneEstimator", "controller": "BiplaneHC"}


@pytest.mark.slow
def test_default_loop_fmi3_equals_fmi2_to_the_bit(tmp_path):
    fmus = tmp_path / "fmus"
    build_fmus(fmus, list(MODELS.values()), fmi=(2, 3))
    stepping = {}
    for fmi in (2, 3):
        use = {inst: str(fmu_path(model, fmus, fmi=fmi)) for inst, model in MODELS.items()}
        sc = load_scenario("default", use=use)
        assert {i.interface.fmi_version for i in sc.instances.values()} == {f"{fmi}.0"}
        simulate(sc, stop=2.0, out_dir=tmp_path / f"fmi{fmi}")
        stepping[fmi] = json.loads((tmp_path / f"fmi{fmi}" / "metadata.json").read_text())[
            "statistics"]["stepping"]
    assert (tmp_path / "fmi2" / "results.csv").read_bytes() == \
        (tmp_path / "fmi3" / "results.csv").read_bytes()
    if native_steps.library(warn=False) is not None:
        assert stepping == {2: "native, GIL held", 3: "native, GIL held"}
