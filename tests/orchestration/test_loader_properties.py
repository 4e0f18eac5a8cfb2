"""Property-based tests (hypothesis): whatever a scenario file or an endpoint string holds, the
scenario loader raises nothing but its own :class:`ScenarioError` (and a scenario it accepts
can be laid out by the master), and the endpoint parser nothing but its ``WiringError``.

Generated: random text; arbitrary TOML documents (nested tables, arrays and scalars of every
TOML type, non-finite floats and 64-bit extremes included); documents shaped like scenarios with
random values in every slot (real FMUs, the project's models in-process, parameters, bound
inputs, connections, time tables, recording, order, ``--set`` overrides); endpoint strings.

The examples are derandomised (the same in every run, so CI is reproducible) unless the
hypothesis profile ``explore`` is chosen: ``HYPOTHESIS_PROFILE=explore pytest ...`` draws new
examples, 10x as many.
"""
from __future__ import annotations

import datetime
import math
import os
from pathlib import Path

import pytest

hypothesis = pytest.importorskip("hypothesis", reason="hypothesis is a test dependency")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from orchestration import load_scenario  # noqa: E402
from orchestration.cosim.endpoints import WiringError, parse_connection, parse_endpoint  # noqa: E402
from orchestration.cosim.master import Master  # noqa: E402
from orchestration.cosim.scenario import Overrides, ScenarioError  # noqa: E402

settings.register_profile("ci", max_examples=120, deadline=None, derandomize=True,
                          suppress_health_check=[HealthCheck.too_slow,
                                                 HealthCheck.function_scoped_fixture])
settings.register_profile("explore", max_examples=1200, deadline=None,
                          suppress_health_check=[HealthCheck.too_slow,
                                                 HealthCheck.function_scoped_fixture])
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))

MODELS = ["BiplanePlant", "BiplaneWind", "BiplaneTrajectory", "BiplaneEstimator", "BiplaneHC",
          "BiplaneAHC"]
#: names that reach the loader's deeper checks
NAMES = ["plant", "wind", "estimator", "controller", "a", "b", "mass", "cmd", "state", "meas",
         "x", "u", "y", "k", "g", "pos", "force", "w0_position", "max_step", "thrust_max",
         "noise_seed", "applied", "inv_mass", "lambda_hat", "dhat"]


# -- TOML text from Python values ------------------------------------------------------------------
def toml_string(s: str) -> str:
    out = ['"']
    for ch in s:
        if ch == '"':
            out.append('\\"')
        elif ch == "\\":
            out.append("\\\\")
        elif ord(ch) < 0x20 or ord(ch) == 0x7F:
            out.append(f"\\u{ord(ch):04x}")
        else:
            out.append(ch)
    out.append('"')
    return "".join(out)


def toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return toml_string(v)
    if isinstance(v, (datetime.datetime, datetime.date, datetime.time)):
        return v.isoformat()
    if isinstance(v, list):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{toml_string(k)} = {toml_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(type(v))


def toml_document(doc: dict, sections: bool) -> str:
    """``doc`` as TOML: every key inline, or tables as ``[sections]`` (scalars first)."""
    if not sections:
        return "".join(f"{toml_string(k)} = {toml_value(v)}\n" for k, v in doc.items())
    lines = [f"{toml_string(k)} = {toml_value(v)}" for k, v in doc.items()
             if not isinstance(v, dict)]
    for k, v in doc.items():
        if isinstance(v, dict):
            lines.append(f"[{toml_string(k)}]")
            lines += [f"{toml_string(kk)} = {toml_value(vv)}" for kk, vv in v.items()]
    return "\n".join(lines) + "\n"


# -- strategies ------------------------------------------------------------------------------------
floats = st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                   st.sampled_from([0.0, -0.0, 1e-300, 1e300, 0.001, 0.01, 0.1, 1.0, 12.0, 180.0,
                                    1e12, -1.0, 5e-324]))
ints = st.one_of(st.integers(min_value=-2 ** 63, max_value=2 ** 63 - 1),
                 st.sampled_from([0, 1, 2, -1, 2 ** 31, 2 ** 31 - 1, -2 ** 31 - 1]))
names = st.one_of(st.sampled_from(NAMES), st.text(max_size=12))
scalars = st.one_of(floats, ints, st.booleans(), st.text(max_size=20), st.sampled_from(NAMES),
                    st.datetimes(), st.dates(), st.times())


def nested(leaves):
    return st.recursive(leaves, lambda inner: st.one_of(
        st.lists(inner, max_size=5), st.dictionaries(names, inner, max_size=5)), max_leaves=25)


values = nested(scalars)
index = st.one_of(st.just(""), st.builds(lambda a: f"[{a}]", st.one_of(
    st.integers(-3, 30).map(str), st.text(max_size=6),
    st.builds(lambda a, b: f"{a}:{b}", st.integers(-3, 30), st.integers(-3, 30)),
    st.integers(0, 10).map(lambda n: "9" * (n * 1000)))))
endpoint_text = st.one_of(
    st.builds(lambda i, v, idx, pad: f"{pad}{i}.{v}{idx}{pad}", st.sampled_from(["a", "b"]),
              st.sampled_from(["u", "y", "offset", "g"]), index, st.sampled_from(["", " ", "\t"])),
    st.builds(lambda i, v, idx: f"{i}.{v}{idx}", st.sampled_from(NAMES + ["", "1x", "a b"]),
              st.sampled_from(NAMES + ["", "x.y", "v[1]"]), index),
    st.text(max_size=30))
connection_text = st.one_of(st.builds(lambda a, b: f"{a} -> {b}", endpoint_text, endpoint_text),
                            st.text(max_size=40))


def optional(d: dict) -> st.SearchStrategy:
    """A table with any subset of the keys of ``d`` (a value strategy each)."""
    return st.fixed_dictionaries({}, optional=d)


@st.composite
def scenario_docs(draw, fmu_paths: list[str]) -> dict:
    fmu = st.one_of(st.sampled_from(fmu_paths + MODELS), st.text(max_size=15), values)
    number = st.one_of(floats, ints, values)
    instance = optional({
        "fmu": fmu, "step": number, "description": values,
        "parameters": st.one_of(st.dictionaries(names, st.one_of(
            number, st.lists(floats, max_size=13), values), max_size=6), values)})
    table = optional({"target": st.one_of(endpoint_text, values),
                      "times": st.one_of(st.lists(floats, max_size=4), values),
                      "values": st.one_of(st.lists(floats, max_size=4), values),
                      "interpolation": st.one_of(st.sampled_from(["hold", "linear"]), values)})
    doc = draw(optional({
        "title": values,
        "connections": st.one_of(st.lists(connection_text, max_size=6), values),
        "simulation": st.one_of(optional({
            "start": number, "stop": number, "base_step": number,
            "algorithm": st.one_of(st.sampled_from(["jacobi", "gauss-seidel"]), values),
            "order": st.one_of(st.lists(names, max_size=5), values)}), values),
        "instances": st.one_of(st.dictionaries(names, st.one_of(instance, values),
                                               max_size=4), values),
        "timetable": st.one_of(st.lists(st.one_of(table, values), max_size=3), values),
        "recording": st.one_of(optional({
            "interval": number,
            "signals": st.one_of(st.lists(st.one_of(endpoint_text, names), max_size=4),
                                 values)}), values),
        "extra": values,
    }))
    return doc


def _default_doc() -> dict:
    import tomllib

    from orchestration.project import SCENARIO_DIR
    return tomllib.loads((SCENARIO_DIR / "default.toml").read_text(encoding="utf-8"))


def _settable() -> dict[str, list[str]]:
    from orchestration.project import block_interface
    doc = _default_doc()
    out = {}
    for name, inst in doc["instances"].items():
        iface = block_interface(inst["fmu"])
        out[name] = [n for n in iface.names()
                     if iface.variables[iface.vector(n)[0]].causality in ("parameter", "input")]
    return out


DEFAULT_DOC = _default_doc()
SETTABLE = _settable()


@st.composite
def mutated_default(draw) -> dict:
    """The shipped default scenario with one to three values replaced by random ones: most of
    the file stays valid, so the checks behind the first ones are reached (and some documents
    are accepted)."""
    import copy
    doc = copy.deepcopy(DEFAULT_DOC)
    number = st.one_of(floats, ints, values)
    for _ in range(draw(st.integers(1, 3))):
        where = draw(st.sampled_from(["simulation", "parameter", "step", "connection",
                                      "timetable", "recording", "signal", "fmu", "order"]))
        inst = draw(st.sampled_from(sorted(SETTABLE)))
        if where == "simulation":
            key = draw(st.sampled_from(["start", "stop", "base_step", "algorithm"]))
            doc["simulation"][key] = draw(st.one_of(number, st.sampled_from(
                [0.0, 0.5, 1.0, 0.002, "jacobi"])))
        elif where == "parameter":
            key = draw(st.one_of(st.sampled_from(SETTABLE[inst]), names))
            doc["instances"][inst].setdefault("parameters", {})[key] = draw(st.one_of(
                number, st.lists(floats, min_size=1, max_size=13)))
        elif where == "step":
            doc["instances"][inst]["step"] = draw(st.one_of(number, st.sampled_from(
                [0.001, 0.002, 0.0015, 0.01])))
        elif where == "connection":
            i = draw(st.integers(0, len(doc["connections"]) - 1))
            doc["connections"][i] = draw(connection_text)
        elif where == "timetable":
            n = draw(st.integers(1, 4))
            doc.setdefault("timetable", []).append({
                "target": draw(st.one_of(st.sampled_from(["plant.mass", "plant.force[1]",
                                                           "wind.position[1]"]), endpoint_text)),
                "times": sorted(draw(st.lists(st.floats(0, 200), min_size=n, max_size=n)))
                if draw(st.booleans()) else draw(st.lists(floats, min_size=1, max_size=4)),
                "values": draw(st.lists(st.one_of(st.floats(1, 30), floats), min_size=n,
                                        max_size=n)),
                "interpolation": draw(st.sampled_from(["hold", "linear", "spline"]))})
            doc["instances"]["plant"].get("parameters", {}).pop("mass", None)
        elif where == "recording":
            doc["recording"]["interval"] = draw(st.one_of(number, st.sampled_from(
                [0.001, 0.02, 0.0025])))
        elif where == "signal":
            doc["recording"]["signals"].append(draw(st.one_of(endpoint_text, names)))
        elif where == "fmu":
            doc["instances"][inst]["fmu"] = draw(st.one_of(st.sampled_from(MODELS), names))
        else:
            doc["simulation"]["order"] = draw(st.one_of(
                st.permutations(sorted(SETTABLE)), st.lists(names, max_size=6)))
    return doc


overrides = st.builds(
    Overrides, stop=st.one_of(st.none(), floats), base_step=st.one_of(st.none(), floats),
    algorithm=st.one_of(st.none(), st.text(max_size=12)),
    set=st.lists(st.one_of(st.builds(lambda i, p, v: f"{i}.{p}={v}", names, names,
                                     st.one_of(floats.map(repr), st.text(max_size=10))),
                           st.text(max_size=20)), max_size=3),
    force=st.booleans())


# -- the properties --------------------------------------------------------------------------------
def load_only_scenario_error(path: Path, ov: Overrides, backend: str, fmu_dir: Path) -> None:
    try:
        sc = load_scenario(path, ov, backend=backend, fmu_dir=fmu_dir, build=False)
    except ScenarioError as e:
        assert e.problems and all(isinstance(p, str) and p for p in e.problems)
        hypothesis.event(f"refused, {min(len(e.problems), 5)}+ problems")
        return
    hypothesis.event(f"accepted, {len(sc.instances)} instances, {len(sc.connections)} links")
    Master(sc)          # what validate does with an accepted scenario: lay the run out


@pytest.fixture(scope="module")
def places(tmp_path_factory, test_fmus):
    d = tmp_path_factory.mktemp("properties")
    (d / "fmus").mkdir()
    return d, [p.as_posix() for p in test_fmus.values()]


@given(text=st.text(max_size=300))
def test_any_text_is_a_scenario_or_a_scenario_error(places, text):
    d, _ = places
    path = d / "text.toml"
    path.write_text(text, encoding="utf-8")
    load_only_scenario_error(path, Overrides(), "fmu", d / "fmus")


@given(doc=st.dictionaries(names, values, max_size=8), sections=st.booleans(),
       backend=st.sampled_from(["fmu", "inprocess"]))
def test_any_toml_document_is_a_scenario_or_a_scenario_error(places, doc, sections, backend):
    d, _ = places
    path = d / "doc.toml"
    path.write_text(toml_document(doc, sections), encoding="utf-8")
    load_only_scenario_error(path, Overrides(), backend, d / "fmus")


@given(data=st.data(), sections=st.booleans(), backend=st.sampled_from(["fmu", "inprocess"]),
       ov=overrides)
def test_any_scenario_shaped_document_is_a_scenario_or_a_scenario_error(places, data, sections,
                                                                        backend, ov):
    d, fmu_paths = places
    doc = data.draw(scenario_docs(fmu_paths))
    path = d / "scenario.toml"
    path.write_text(toml_document(doc, sections), encoding="utf-8")
    load_only_scenario_error(path, ov, backend, d / "fmus")


@given(doc=mutated_default(), sections=st.booleans(),
       ov=st.one_of(st.just(Overrides()), overrides))
def test_a_mutated_default_scenario_is_a_scenario_or_a_scenario_error(places, doc, sections, ov):
    d, _ = places
    path = d / "mutated.toml"
    path.write_text(toml_document(doc, sections), encoding="utf-8")
    load_only_scenario_error(path, ov, "inprocess", d / "fmus")


@given(text=endpoint_text, role=st.sampled_from(["source", "destination", "table", "signal"]))
def test_the_loader_reports_any_endpoint_string_as_a_problem_or_accepts_it(places, text, role):
    """One endpoint slot of a valid scenario gets the string."""
    d, fmu_paths = places
    vector = next(p for p in fmu_paths if p.endswith("CosimVector.fmu"))
    connection = {"source": f"{text} -> b.u", "destination": f"a.y -> {text}"}
    doc = {"connections": [connection.get(role, "a.y -> b.u")],
           "simulation": {"stop": 1.0, "base_step": 0.1},
           "instances": {"a": {"fmu": vector, "parameters": {"u": [1.0, 2.0, 3.0]}},
                         "b": {"fmu": vector}},
           "timetable": [{"target": text, "times": [0.0], "values": [1.0]}]
           if role == "table" else [],
           "recording": {"signals": [text if role == "signal" else "b.y"]}}
    path = d / "endpoints.toml"
    path.write_text(toml_document(doc, True), encoding="utf-8")
    load_only_scenario_error(path, Overrides(), "fmu", d / "fmus")


@given(text=st.one_of(endpoint_text, st.text()))
def test_the_endpoint_parser_raises_only_wiring_error(text):
    try:
        ep = parse_endpoint(text)
    except WiringError:
        return
    for size in (0, 1, 5):
        try:
            ep.indices(size)
        except WiringError:
            pass
    try:
        parse_connection(f"{text} -> {text}")
    except WiringError:
        pass


def test_an_index_of_5000_digits_is_a_wiring_error():
    with pytest.raises(WiringError):
        parse_endpoint("a.b[" + "9" * 5000 + "]")
