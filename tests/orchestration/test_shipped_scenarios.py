"""Every scenario shipped in orchestration/scenarios/ is valid, with no unconnected input."""
from __future__ import annotations

import pytest

from orchestration import load_scenario
from orchestration.project import SCENARIO_DIR

SCENARIOS = sorted(SCENARIO_DIR.glob("*.toml"))


def test_the_default_scenario_ships():
    assert SCENARIO_DIR / "default.toml" in SCENARIOS


@pytest.mark.parametrize("path", SCENARIOS, ids=lambda p: p.stem)
def test_shipped_scenario_is_valid_and_fully_wired(path):
    sc = load_scenario(path, backend="inprocess")      # the components' interfaces: no build
    assert sc.warnings == []
    assert sc.simulation.base_step == 0.001 and sc.simulation.stop == 180.0
    models = {i.model_name for i in sc.instances.values()}
    assert {"BiplanePlant", "BiplaneWind", "BiplaneTrajectory", "BiplaneEstimator"} <= models
