"""The model descriptions tell other FMI tools the truth: a default experiment, the ranges of
inputs and parameters, which outputs are calculated and on what they depend, and input starts a
host can run the default loop with. Real FMUs built with pythonfmu, loaded through fmpy."""
from __future__ import annotations

import math
import random
import sys
import zipfile
from dataclasses import fields
from typing import Any

if sys.version_info >= (3, 11):
    import tomllib
else:                        # Python 3.10 (pyproject installs tomli there)
    import tomli as tomllib

import numpy as np
import pytest
from fmpy import read_model_description

from components.catalog import block_class
from components.parameters import in_range
from components.stepping import BlockStepper
from fmu_host import OK, Extracted, fmu_file, set_parameters, slave_status
from orchestration import build
from orchestration.cosim.endpoints import parse_connection

DEFAULT_SCENARIO = build.FMUS_DIR.parent / "orchestration" / "scenarios" / "default.toml"
#: What an FMU writes as min for a bound "> 0" (the smallest positive normal double).
SMALLEST_NORMAL = 2.2250738585072014e-308


def declared_ranges(cls: type) -> dict[str, dict[str, Any]]:
    """FMI variable name -> the range declared in components (signal or parameter field)."""
    out: dict[str, dict[str, Any]] = {}
    for sig in cls.inputs:
        for name in sig.element_names():
            out[name] = sig.bounds()
    for f in fields(cls.Params):
        names = ([f"{f.name}[{i + 1}]" for i in range(len(f.default))]
                 if isinstance(f.default, tuple) else [f.name])
        for name in names:
            out[name] = dict(f.metadata)
    return out


def expected_fmi_bounds(b: dict[str, Any], integer: bool) -> tuple[Any, Any]:
    """FMI's inclusive min and max for the range ``b`` (as documented in variables.py)."""
    def strict(v: float, up: bool) -> float:
        if integer:
            return math.floor(v) + 1 if up else math.ceil(v) - 1
        if v == 0.0:
            return SMALLEST_NORMAL if up else -SMALLEST_NORMAL
        return math.nextafter(v, math.inf if up else -math.inf)

    lo = strict(b["gt"], True) if b.get("gt") is not None else b.get("ge")
    hi = strict(b["lt"], False) if b.get("lt") is not None else b.get("le")
    return lo, hi


def _number(text: Any, kind: str) -> Any:
    if text is None:
        return None
    return int(text) if kind == "Integer" else float(text)


# -- default experiment and ranges -----------------------------------------------------------------
def test_default_experiment_is_the_default_scenario(fmu_dir, model):
    md = read_model_description(str(fmu_file(fmu_dir, model)))
    sim = tomllib.loads(DEFAULT_SCENARIO.read_text(encoding="utf-8"))["simulation"]
    de = md.defaultExperiment
    assert de is not None
    got = (float(de.startTime), float(de.stopTime), float(de.stepSize))
    assert got == (sim["start"], sim["stop"], sim["base_step"]) == (0.0, 180.0, 0.001)


def test_inputs_and_parameters_carry_the_ranges_declared_in_components(fmu_dir, model):
    md = read_model_description(str(fmu_file(fmu_dir, model)))
    declared = declared_ranges(block_class(model))
    n_bounded = 0
    for v in md.modelVariables:
        if v.causality == "output":
            assert v.min is None and v.max is None, v.name
            continue
        b = declared[v.name]
        if v.type not in ("Real", "Integer"):
            assert v.min is None and v.max is None, v.name
            continue
        lo, hi = _number(v.min, v.type), _number(v.max, v.type)
        assert (lo, hi) == expected_fmi_bounds(b, v.type == "Integer"), v.name
        start = _number(v.start, v.type)
        for bound in (lo, hi):       # the FMU accepts its own min and max, and its start
            if bound is not None:
                assert in_range(bound, b), (v.name, bound, b)
                n_bounded += 1
        assert (lo is None or lo <= start) and (hi is None or start <= hi), v.name
    assert n_bounded > 0


def test_the_mass_inputs_must_be_positive():
    for model, name in (("BiplanePlant", "mass"), ("BiplaneEstimator", "inv_mass")):
        [sig] = [s for s in block_class(model).inputs if s.name == name]
        assert sig.bounds() == {"gt": 0.0, "ge": None, "lt": None, "le": None}
        assert sig.range_text() == "(0.0, inf)"


@pytest.mark.parametrize("value", [0.0, -1.0, -1000.0, 1000.0])
def test_every_input_value_a_block_rejects_is_outside_its_declared_range(model, value):
    """An input element set to ``value`` (the others at their starts): the block either runs
    (initialisation, outputs, a step), or the value is outside the signal's declared range."""
    cls = block_class(model)
    flat = 0
    for sig in cls.inputs:
        for i in range(sig.size):
            st = BlockStepper(cls(), 0.0)
            st.u[flat + i] = value
            try:
                st.initialize()
                st.outputs()
                st.step(0.0, 0.01)
                rejected = None
            except Exception as e:  # noqa: BLE001 (any failure counts)
                rejected = e
            name = sig.element_names()[i]
            inside = in_range(value, sig.bounds())
            assert rejected is None or not inside, (f"{model}.{name} = {value} is rejected "
                                                    f"({rejected!r}) but inside its range "
                                                    f"{sig.range_text() or '(-inf, inf)'}")
        flat += sig.size


# -- initial values ------------------------------------------------------------------------------
def _variables(md) -> dict[str, Any]:
    return {v.name: v for v in md.modelVariables}


def initial_dependencies(md) -> dict[str, set[str]]:
    """Initial unknown -> the names it is declared to depend on (every known when the
    ``dependencies`` attribute is absent)."""
    knowns = {v.name for v in md.modelVariables if v.causality in ("input", "parameter")}
    return {u.variable.name: knowns if u.dependencies is None
            else {d.name for d in u.dependencies} for u in md.initialUnknowns}


@pytest.mark.parametrize("model,params,output,expected", [
    ("BiplanePlant", {"initial_position[1]": 3.0}, "state[9]", 3.0),
    ("BiplanePlant", {"initial_attitude[3]": 0.4}, "meas[3]", 0.4),
    ("BiplaneHC", {"mass": 14.0}, "cmd[1]", 14.0 * 9.8),
    ("BiplaneHC", {"mass": 14.0}, "lambda_hat", 1.0 / 14.0),
    ("BiplaneAHC", {"lambda0": 1.0 / 16.0}, "cmd[1]", 16.0 * 9.8),
    ("BiplaneTrajectory", {"shape": "hover", "hover_position[3]": -4.0}, "pos[3]", -4.0),
])
def test_calculated_outputs_follow_parameters_from_instantiation_on(extracted, logger, model,
                                                                     params, output, expected):
    """Outputs once wrongly declared exact: these were declared exact with the default's value."""
    ex = extracted(model)
    v = _variables(ex.md)[output]
    assert v.initial == "calculated" and v.start is None
    assert set(params) <= initial_dependencies(ex.md)[output]
    fmu = ex.instantiate("calc", logger)
    try:
        fmu.setupExperiment(startTime=0.0)
        set_parameters(fmu, ex, params)
        fmu.enterInitializationMode()       # (FMI 2.0: no fmi2GetReal before it)
        in_initialisation = fmu.getReal([v.valueReference])
        fmu.exitInitializationMode()
        after = fmu.getReal([v.valueReference])
        fmu.terminate()
    finally:
        fmu.freeInstance()
    assert in_initialisation == after
    assert in_initialisation[0] == pytest.approx(expected, rel=1e-12, abs=1e-15)
    assert logger.errors() == []


def test_initial_unknowns_declare_the_inputs_they_depend_on_and_every_parameter(fmu_dir):
    """Inputs: every one for a direct-feedthrough output (no dependencies attribute), the ones
    initialisation reads for the others; parameters: all of them (see initial.py why)."""
    for model, output, inputs in [
        ("BiplanePlant", "state[9]", set()),
        ("BiplanePlant", "meas[5]", set()),
        ("BiplanePlant", "applied[1]", None),
        ("BiplaneEstimator", "zeta1[2]", {"meas[2]"}),
        ("BiplaneHC", "lambda_hat", set()),
        ("BiplaneHC", "cmd[1]", None),
        ("BiplaneWind", "gust[1]", None),
        ("BiplaneTrajectory", "pos[1]", set()),
    ]:
        md = read_model_description(str(fmu_file(fmu_dir, model)))
        variables = _variables(md)
        params = {v.name for v in md.modelVariables if v.causality == "parameter"}
        [unknown] = [u for u in md.initialUnknowns if u.variable.name == output]
        assert variables[output].initial == "calculated"
        if inputs is None or (not inputs and not any(v.causality == "input"
                                                     for v in md.modelVariables)):
            assert unknown.dependencies is None, (model, output)
        else:
            assert {d.name for d in unknown.dependencies} == inputs | params, (model, output)
    plant = _variables(read_model_description(str(fmu_file(fmu_dir, "BiplanePlant"))))
    assert plant["state[2]"].initial == "exact"   # the rates start at rest whatever is set


def _random_value(rng: random.Random, v: Any, b: dict[str, Any], default: Any) -> Any:
    """A value for variable ``v`` near ``default`` inside the range ``b`` (None if none)."""
    if v.type == "Boolean":
        return not default
    if v.type == "String":
        options = [c for c in (b.get("choices") or ()) if c != default]
        return rng.choice(options) if options else None
    for _ in range(20):
        if v.type == "Integer":
            c = default + rng.choice((-1, 1)) * rng.randint(1, 3)
        else:
            c = default + rng.choice((-1.0, 1.0)) * (abs(default) + 1.0) * rng.uniform(0.2, 3.0)
        if in_range(c, b):
            return c
    return None


def _typed_default(v: Any) -> Any:
    if v.type == "Real":
        return float(v.start)
    if v.type == "Integer":
        return int(v.start)
    if v.type == "Boolean":
        return v.start in ("true", "1")
    return v.start


def _random_point(rng: random.Random, knowns: list[Any], ranges: dict[str, Any],
                  p_move: float) -> dict[str, Any]:
    point = {}
    for v in knowns:
        default = _typed_default(v)
        point[v.name] = default
        if rng.random() < p_move:
            c = _random_value(rng, v, ranges[v.name], default)
            if c is not None:
                point[v.name] = c
    return point


def _set(fmu, ex: Extracted, values: dict[str, Any]) -> None:
    set_parameters(fmu, ex, values)      # inputs are Real: set_parameters sets them too


def test_initial_unknowns_list_every_known_that_moves_an_output(extracted, logger, model):
    """An independent check of the build's perturbation analysis, through the FMU, at other
    random points (other seed, other values): whatever moves an output in initialisation mode
    is listed in its dependencies, and exact outputs do not move at all."""
    ex = extracted(model)
    ranges = declared_ranges(block_class(model))
    knowns = [v for v in ex.md.modelVariables if v.causality in ("input", "parameter")]
    outputs = [v for v in ex.md.modelVariables if v.causality == "output"]
    deps = initial_dependencies(ex.md)
    rng = random.Random(sum(map(ord, model)))
    fmu = ex.instantiate("deps", logger)
    n_checked = 0
    try:
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        points = [_random_point(rng, knowns, ranges, 0.0)]
        points += [_random_point(rng, knowns, ranges, p) for p in (0.3, 0.3, 0.8)]
        for point in points:
            _set(fmu, ex, point)
            if slave_status(fmu) != OK:         # a combination the block rejects
                continue
            base = fmu.getReal([v.valueReference for v in outputs])
            for k in knowns:
                for _ in range(2):
                    c = _random_value(rng, k, ranges[k.name], point[k.name])
                    if c is None:
                        continue
                    _set(fmu, ex, {k.name: c})
                    y = fmu.getReal([v.valueReference for v in outputs])
                    valid = slave_status(fmu) == OK
                    _set(fmu, ex, {k.name: point[k.name]})
                    if not valid:
                        continue
                    n_checked += 1
                    for out, a, b in zip(outputs, base, y):
                        if a != b and not (math.isnan(a) and math.isnan(b)):
                            assert out.initial == "calculated", (
                                f"{model}: exact output {out.name} = {out.start} moved to {b} "
                                f"with {k.name} = {c!r} at {point}")
                            assert k.name in deps[out.name], (
                                f"{model}: {out.name} moved ({a} -> {b}) with {k.name} = {c!r} "
                                f"but does not list it")
    finally:
        fmu.freeInstance()
    assert n_checked > len(knowns)


def test_exact_outputs_hold_whatever_the_start_time(extracted, logger, model):
    ex = extracted(model)
    outputs = [v for v in ex.md.modelVariables if v.causality == "output"]
    exact = [v for v in outputs if v.initial == "exact"]
    if not exact:
        # every output depends on something: each is calculated and an initial unknown
        listed = {u.variable.name for u in ex.md.initialUnknowns}
        assert outputs and all(v.initial == "calculated" and v.name in listed for v in outputs)
        return
    for t0 in (0.0, 2.5, 33.3, 150.0):
        fmu = ex.instantiate(f"t{t0}", logger)
        try:
            fmu.setupExperiment(startTime=t0)
            fmu.enterInitializationMode()
            got = fmu.getReal([v.valueReference for v in exact])
            fmu.exitInitializationMode()
            fmu.terminate()
        finally:
            fmu.freeInstance()
        assert got == [float(v.start) for v in exact], t0


def test_documentation_shows_input_ranges_and_calculated_outputs(fmu_dir, model):
    cls = block_class(model)
    with zipfile.ZipFile(fmu_file(fmu_dir, model)) as zf:
        readme = zf.read("documentation/README.md").decode()
        md = read_model_description(zf.filename)
    rows = {line.split("|")[1].strip(" `"): line for line in readme.splitlines()
            if line.startswith("| `")}
    for sig in cls.inputs:
        for name in sig.element_names():
            if sig.bounded():
                assert sig.range_text() in rows[name], rows[name]
    for v in md.modelVariables:
        if v.causality == "output":
            assert ("(calculated)" in rows[v.name]) == (v.initial == "calculated"), rows[v.name]
    if model == "BiplanePlant":
        assert f"min = {SMALLEST_NORMAL!r}" in rows["mass"]
    assert "Default experiment: 0.0 s to 180.0 s, step 0.001 s" in readme


# -- a host that starts every input at its declared start ---------------------------------------
def _element_names(ex: Extracted, endpoint: Any) -> list[str]:
    names = [v.name for v in ex.md.modelVariables]
    if endpoint.variable in names:
        return [endpoint.variable]
    vector = [n for n in names if n.startswith(endpoint.variable + "[")]
    if endpoint.first is None:
        return vector
    return vector[endpoint.first - 1:(endpoint.last or endpoint.first)]


#: Inputs whose start is not their source's initial value in the default loop: the wind's drag
#: at the start (3 m/s mean wind and the turbulence at t = 0) enters the plant after the first
#: exchange. Everything else a host can start at the declared starts.
NOT_AT_START = {("plant", "force"), ("plant", "moment")}


def test_a_host_starting_every_input_at_its_start_runs_the_default_loop(extracted, logger):
    """A Jacobi host that never sets an input before the first step (every input at its declared
    start, the outputs read after initialisation) runs 2 s of the default loop at 1 ms without
    any Discard or error, and the starts agree with the sources' initial values."""
    sc = tomllib.loads(DEFAULT_SCENARIO.read_text(encoding="utf-8"))
    exs = {n: extracted(i["fmu"]) for n, i in sc["instances"].items()}
    links = []
    for text in sc["connections"]:
        src, dst = parse_connection(text)
        for a, b in zip(_element_names(exs[src.instance], src),
                        _element_names(exs[dst.instance], dst), strict=True):
            links.append((src.instance, exs[src.instance].vr[a], dst.instance,
                          exs[dst.instance].vr[b], dst.variable))
    starts = {n: {v.valueReference: float(v.start) for v in ex.md.modelVariables
                  if v.causality == "input"} for n, ex in exs.items()}
    fmus = {}
    h, n_steps = 0.001, 2000
    try:
        for name, ex in exs.items():
            fmus[name] = fmu = ex.instantiate(name, logger)
            fmu.setupExperiment(startTime=0.0, stopTime=180.0)
            # the scenario's only bound input (plant.mass = 12) is its start: nothing to set
            for key, value in sc["instances"][name].get("parameters", {}).items():
                assert float(value) == starts[name][ex.vr[key]], (name, key)
            fmu.enterInitializationMode()
        for fmu in fmus.values():
            fmu.exitInitializationMode()
        for s, svr, d, dvr, dvar in links:
            [y0] = fmus[s].getReal([svr])
            if (d, dvar) not in NOT_AT_START:
                assert y0 == pytest.approx(starts[d][dvr], rel=1e-12, abs=1e-12), (s, d, dvar)
        for name, fmu in fmus.items():
            assert slave_status(fmu) == OK, name
        for k in range(n_steps):
            values = [fmus[s].getReal([svr])[0] for s, svr, _, _, _ in links]
            for (_, _, d, dvr, _), value in zip(links, values):
                fmus[d].setReal([dvr], [value])
            for fmu in fmus.values():
                fmu.doStep(k * h, h)           # raises on Discard, Error, Fatal
        state = np.array(fmus["plant"].getReal(
            [exs["plant"].vr[f"state[{i}]"] for i in range(1, 13)]))
        reference = np.array(fmus["trajectory"].getReal(
            [exs["trajectory"].vr[f"pos[{i}]"] for i in (1, 2, 3)]))
        for name, fmu in fmus.items():
            assert slave_status(fmu) == OK, name
            fmu.terminate()
    finally:
        for fmu in fmus.values():
            fmu.freeInstance()
    assert np.all(np.isfinite(state))
    # it flies: x, y, z follow the reference (0.58 m climb in 2 s) to a few centimetres
    assert np.max(np.abs(state[[8, 10, 6]] - reference)) < 0.05, (state, reference)
    assert logger.errors() == []
