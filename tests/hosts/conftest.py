"""Fixtures of the other-host tests: the FMUs built once, our own reference runs, once each.

The reference for a single FMU is our fmpy test host (``tests/fmus/fmu_host.py``); for the
default loop, our master with ``--algorithm jacobi`` (libcosim and ecos are Jacobi masters).
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

import host_common as hc
from components.catalog import MODELS, block_class
from orchestration.build import build_fmus

sys.path.insert(0, str(hc.REPO / "tests" / "fmus"))
import fmu_host  # noqa: E402  (tests/fmus/fmu_host.py: our fmpy host)

#: A variant of the default loop whose parameter bindings differ from the FMUs' defaults (Real,
#: Integer, Boolean and String ones) and whose plant mass is driven by a time table inside the
#: 20 s flown: a host that ignores either gives a different flight.
VARIANT_BINDING = 'parameters = { mass = 12.0 }'
VARIANT_PLANT = 'parameters = { Ixz = 0.2, "torque_max[3]" = 6.0 }'
VARIANT_WIND_AT = 'fmu = "BiplaneWind"'
VARIANT_WIND = ('fmu = "BiplaneWind"\nparameters = { intensity = "moderate", seed = 7, '
                'start_stationary = false, mean_speed = 5.0 }')
VARIANT_TABLE = """
[[timetable]]
target = "plant.mass"
times = [0.0, 4.0, 12.0]
values = [13.0, 15.5, 11.0]
interpolation = "hold"
"""


@pytest.fixture(scope="session")
def host_fmu_dir(tmp_path_factory) -> Path:
    """Every FMU of the catalog, built once from this tree."""
    out = tmp_path_factory.mktemp("host_fmus")
    build_fmus(out, list(MODELS))
    return out


@pytest.fixture(scope="session")
def host_fmu3_dir(tmp_path_factory) -> Path:
    """Every FMU of the catalog as an FMI 3.0 FMU (``<Model>_fmi3.fmu``), built once from this
    tree (the same source digest as :func:`host_fmu_dir`'s, so both load in one process)."""
    out = tmp_path_factory.mktemp("host_fmus3")
    build_fmus(out, list(MODELS), fmi=3)
    return out


@pytest.fixture(scope="session")
def variant_scenario(tmp_path_factory) -> Path:
    """default.toml with non-default plant and wind parameters and a mass time table."""
    text = hc.DEFAULT_SCENARIO.read_text(encoding="utf-8")
    for anchor in (VARIANT_BINDING, VARIANT_WIND_AT):
        assert text.count(anchor) == 1, f"default.toml changed: no single '{anchor}'"
    text = (text.replace(VARIANT_BINDING, VARIANT_PLANT).replace(VARIANT_WIND_AT, VARIANT_WIND)
            + VARIANT_TABLE)
    path = tmp_path_factory.mktemp("variant") / "variant.toml"
    path.write_text(text, encoding="utf-8")
    return path


@pytest.fixture(scope="session")
def loop_scenarios(host_fmu_dir, variant_scenario):
    """``name -> loaded scenario`` (20 s, Jacobi) for "default" and "variant"."""
    return {name: hc.load(path, host_fmu_dir, stop=hc.LOOP_STOP, algorithm="jacobi")
            for name, path in (("default", hc.DEFAULT_SCENARIO), ("variant", variant_scenario))}


@pytest.fixture(scope="session")
def jacobi_reference(loop_scenarios, tmp_path_factory):
    """``name -> rows`` of our own Jacobi run of each loop scenario (computed when first asked)."""
    cache: dict[str, dict] = {}

    def get(name: str) -> dict:
        if name not in cache:
            cache[name] = hc.our_run(loop_scenarios[name], tmp_path_factory.mktemp(f"ours_{name}"))
        return cache[name]

    return get


@pytest.fixture(scope="session")
def fmpy_reference(host_fmu_dir):
    """``reference(model, h, n) -> (inputs, {output: value after n steps})``: the FMU run by our
    fmpy host for ``n`` steps of ``h`` with its inputs held at one excitation sample."""
    cache: dict[tuple, tuple] = {}

    def get(model: str, h: float, n: int):
        key = (model, h, n)
        if key not in cache:
            ex = fmu_host.Extracted.of(host_fmu_dir / f"{model}.fmu")
            u0 = fmu_host.input_sequence(block_class(model), 0)[0]
            u = np.tile(u0, (n + 1, 1))
            ys = fmu_host.run_fmu(ex, fmu_host.Logger(), u, h, name=f"ref_{model}")
            inputs = dict(zip(ex.names("input"), u0.tolist()))
            cache[key] = (inputs, dict(zip(ex.names("output"), ys[-1].tolist())))
        return cache[key]

    return get

