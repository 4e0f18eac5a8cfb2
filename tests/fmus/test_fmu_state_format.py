"""The serialised FMU state is data only: versioned JSON, bit-exact, the random
generators included, and bytes that are not a state of this FMU and build are rejected with
fmi2Error and a log line; a pickle is never executed. The format: ``state_format.py``."""
from __future__ import annotations

import hashlib
import json
import math
import os
import pickle
import random
import struct
import sys

import pytest

from fmu_host import ERROR, OK, script_module, slave_status, status_of, steps
from orchestration import build

sys.path.insert(0, str(build.FMUS_DIR))
from biplane_fmu_support import state_format  # noqa: E402
from biplane_fmu_support.state_format import StateFormatError  # noqa: E402

H = 0.01
IDENTITY = {"model": "M", "components_version": "1.0", "components_digest": "abc",
            "support_digest": "def"}


def bits(x: float) -> bytes:
    return struct.pack(">d", x)


def same(a, b) -> bool:
    """Equal, with floats compared by their bits and tuples kept apart from lists."""
    if type(a) is not type(b):
        return False
    if isinstance(a, float):
        return bits(a) == bits(b)
    if isinstance(a, (list, tuple)):
        return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b))
    if isinstance(a, dict):
        return list(a) == list(b) and all(same(a[k], b[k]) for k in a)
    return a == b


# -- the format itself ----------------------------------------------------------------------------
WEIRD_FLOATS = [0.0, -0.0, 5e-324, 1.7976931348623157e308, 0.1, 1 / 3, math.pi, math.inf,
                -math.inf, math.nan, -math.nan, struct.unpack(">d", b"\x7f\xf4\x00\x00\xde\xad"
                                                              b"\xbe\xef")[0]]


def test_plain_data_round_trips_bit_exactly():
    rng = random.Random(42)
    rng.gauss(0.0, 1.0)                        # gauss_next is set: a float in the state
    data = {"floats": WEIRD_FLOATS, "ints": [0, -1, 2**64 + 3, -(2**100)],
            "tuple": (1, (2.5, None), [True, False]), "rng": rng.getstate(),
            "text": "ünï\u2603 \"quoted\" $x", "$dollar key": 1, "none": None,
            "int keys": {1: "a", (2, 3): [math.nan]}, "nested": [[[{"x": -0.0}]]]}
    back = state_format.loads(state_format.dumps(IDENTITY, data), IDENTITY)
    assert same(back, data)
    again = random.Random()
    again.setstate(back["rng"])                 # a tuple again: setstate accepts it
    assert [again.random() for _ in range(5)] == [rng.random() for _ in range(5)]


def test_non_finite_floats_are_explicit_and_the_bytes_are_strict_json():
    blob = state_format.dumps(IDENTITY, [math.nan, math.inf, -0.0, 1e300])
    def refuse(name):
        raise AssertionError(name)
    doc = json.loads(blob, parse_constant=refuse)
    assert doc["state"] == [{"$float": "7ff8000000000000"}, {"$float": "7ff0000000000000"},
                            -0.0, 1e300]
    assert {k: doc[k] for k in ("format", "version")} == {"format": "biplane-cosim FMU state",
                                                          "version": 2}
    assert {k: doc[k] for k in state_format.IDENTITY_KEYS} == IDENTITY


@pytest.mark.parametrize("value,where", [
    ({"a": [1, object()]}, "state['a'][1] is a builtins.object"),
    ({"b": b"bytes"}, "state['b'] is a builtins.bytes"),
    ([{1, 2}], "state[0] is a builtins.set"),
    ({"c": 1 + 2j}, "builtins.complex"),
])
def test_data_that_is_not_plain_is_refused_naming_where(value, where):
    with pytest.raises(StateFormatError, match="not plain data") as info:
        state_format.dumps(IDENTITY, value)
    assert where in str(info.value)


def resealed(doc: dict) -> bytes:
    """``doc`` (a parsed state, edited) as a state's bytes again, with a matching checksum."""
    body = {k: v for k, v in doc.items() if k not in ("format", "version", "sha256")}
    text = json.dumps(body, separators=(",", ":"), ensure_ascii=False).encode()
    return state_format.seal(b'",' + text[1:])


def _doc(**changes) -> bytes:
    doc = json.loads(state_format.dumps(IDENTITY, {"x": 1.0}))
    doc.update(changes)
    if "version" in changes:
        return json.dumps(doc).encode()
    return resealed(doc)


@pytest.mark.parametrize("blob,text", [
    (b"", "the serialised state is empty"),
    (pickle.dumps({"x": 1.0}), "not a biplane-cosim FMU state (28 bytes starting b'\\x80\\x04"),
    (b"\xff\xfe{}", "not UTF-8 text"),
    (b"{not json", "not JSON"),
    (b"[1, 2]", "its 'format' is 'list'"),
    (b'{"format": "something else"}', "its 'format' is 'something else'"),
    (b'{"format": "biplane-cosim FMU state", "version": 2, "x": NaN}', "the literal NaN"),
    (_doc(version=1), "of format version 1; this FMU reads version 2 only"),
    (_doc(model="BiplaneWind"), "a state of the model 'BiplaneWind', not of 'M'"),
    (_doc(components_digest="000"), "a state saved by another build of M (components_version "
     "'1.0', components_digest '000', support_digest 'def'); this FMU runs components_version "
     "'1.0', components_digest 'abc'"),
    (_doc(state={"$float": "12"}), "'12' is not the 16 hex digits of a double"),
    (_doc(state={"$object": "os.system"}), "not an encoding of this format"),
    (_doc(state={"$tuple": 3}), "$tuple holds a int, not a list"),
    (b"[" * 100000 + b"]" * 100000, "not"),
], ids=["empty", "pickle", "not-utf8", "not-json", "not-an-object", "other-format", "nan-literal",
        "other-version", "other-model", "other-build", "bad-float", "unknown-encoding",
        "bad-tuple", "nested-too-deep"])
def test_bytes_that_are_not_a_state_of_this_build_are_rejected(blob, text):
    with pytest.raises(StateFormatError) as info:
        state_format.loads(blob, IDENTITY)
    assert text in str(info.value), str(info.value)


def flipped(blob: bytes, bit: int) -> bytes:
    damaged = bytearray(blob)
    damaged[bit // 8] ^= 1 << (bit % 8)
    return bytes(damaged)


def test_the_checksum_covers_every_byte_after_the_header():
    """The documented layout: the header, the SHA-256 of the rest, the rest."""
    blob = state_format.dumps(IDENTITY, {"x": 1.0, "t": (1, "ü")})
    head = b'{"format":"biplane-cosim FMU state","version":2,"sha256":"'
    assert blob.startswith(head)
    digits, rest = blob[len(head):len(head) + 64], blob[len(head) + 64:]
    assert digits.decode() == hashlib.sha256(rest).hexdigest() and rest.startswith(b'","model"')


def test_every_single_bit_flip_of_a_small_state_is_refused():
    blob = state_format.dumps(IDENTITY, {"x": 1.0, "n": [2, None, True], "f": math.nan})
    accepted = []
    for bit in range(len(blob) * 8):
        try:
            state_format.loads(flipped(blob, bit), IDENTITY)
        except StateFormatError:
            continue
        accepted.append(bit)
    assert accepted == [], f"{len(accepted)} of {len(blob) * 8} flips accepted"
    assert same(state_format.loads(blob, IDENTITY), {"x": 1.0, "n": [2, None, True],
                                                     "f": math.nan})


@pytest.mark.parametrize("change,text", [
    (lambda b: b[:-2] + b"2}", "its SHA-256 checksum does not match"),
    (lambda b: b[:-1], "its SHA-256 checksum does not match"),
    (lambda b: b.replace(b'"sha256":"', b'"sha256":"' + b"0" * 64)[:len(b)], "checksum does "
     "not match"),
    (lambda b: b[:60] + b[60:124].upper() + b[124:], "is not 64 lower-case hex digits"),
    (lambda b: b[:59], "is not 64 lower-case hex digits"),
    (lambda b: json.dumps(json.loads(b)).encode(), "does not start with its header"),
], ids=["payload-edited", "cut", "checksum-zero", "checksum-upper-case", "checksum-cut",
        "re-spaced"])
def test_a_state_changed_after_it_was_written_is_refused(change, text):
    blob = state_format.dumps(IDENTITY, {"x": 1.0})
    with pytest.raises(StateFormatError) as info:
        state_format.loads(change(blob), IDENTITY)
    assert text in str(info.value), str(info.value)


# -- through the FMUs ------------------------------------------------------------------------------
@pytest.fixture
def wind(extracted):
    return extracted("BiplaneWind")


def running(ex, logger, name: str, n_steps: int = 5):
    fmu = ex.instantiate(name, logger)
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    for k in range(n_steps):
        fmu.doStep(k * H, H)
    return fmu


def test_the_serialised_state_is_json_with_the_build_and_the_generator(wind, logger):
    fmu = running(wind, logger, "json", 30)       # noise samples drawn
    try:
        state = fmu.getFMUstate()
        doc = json.loads(bytes(fmu.serializeFMUstate(state)))
        fmu.freeFMUstate(state)
    finally:
        fmu.freeInstance()
    from orchestration.build import read_stamp
    stamp = read_stamp(wind.path)
    assert doc["format"] == "biplane-cosim FMU state" and doc["version"] == 2
    assert doc["model"] == "BiplaneWind"
    assert {k: doc[k] for k in ("components_version", "components_digest", "support_digest")} \
        == {k: stamp[k] for k in ("components_version", "components_digest", "support_digest")}
    s = doc["state"]
    assert s["mode"] == "stepComplete" and s["stepper"]["t"] == pytest.approx(0.3)
    assert "rng" in json.dumps(s["stepper"]["discrete"])         # the generator is in it


def test_a_pickle_given_to_deserialize_is_rejected_and_never_executed(wind, logger, tmp_path):
    marker = tmp_path / "executed"

    class Payload:
        def __reduce__(self):
            return (os.system, (f"touch '{marker}'",))

    blob = pickle.dumps(Payload())
    assert b"system" in blob
    fmu = running(wind, logger, "pickle")
    try:
        assert status_of(fmu.deSerializeFMUstate, blob) == ERROR
        [line] = logger.errors("pickle")
        assert line.startswith("BiplaneWind (instance 'pickle'): fmi2DeSerializeFMUstate "
                               "refused: not a biplane-cosim FMU state (")
        assert slave_status(fmu) == ERROR
    finally:
        fmu.freeInstance()
    assert not marker.exists()
    # nothing in the FMU's support package unpickles
    for path in (build.FMUS_DIR / "biplane_fmu_support").glob("*.py"):
        text = path.read_text()
        assert "import pickle" not in text and "pickle.load" not in text, path


@pytest.mark.parametrize("mutate,text", [
    (lambda d: d.update(model="BiplanePlant"), "a state of the model 'BiplanePlant', not of "
     "'BiplaneWind'"),
    (lambda d: d.update(components_version="0.0.1"), "a state saved by another build of "
     "BiplaneWind"),
    (lambda d: d.update(version=7), "format version 7"),
    (lambda d: d["state"]["values"].pop(), "the state has {n_less} variable values; BiplaneWind "
     "has {n}"),
    (lambda d: d["state"].update(mode="flying"), "life-cycle state 'flying' is not one of"),
    (lambda d: d["state"]["values"].__setitem__(0, "x"), "the state's value of 'position[1]' is "
     "'x', not of type Real"),
    (lambda d: d["state"].pop("stepper"), "not the fields"),
    (lambda d: d["state"]["stepper"]["discrete"].clear(), "the state does not fit this "
     "instance"),
], ids=["other-model", "other-version", "other-format-version", "values-missing", "bad-mode",
        "bad-value-type", "field-missing", "discrete-state-missing"])
def test_a_state_of_another_model_build_or_shape_is_rejected(wind, logger, mutate, text):
    fmu = running(wind, logger, "foreign")
    try:
        state = fmu.getFMUstate()
        doc = json.loads(bytes(fmu.serializeFMUstate(state)))
        fmu.freeFMUstate(state)
        mutate(doc)
        blob = json.dumps(doc).encode() if doc["version"] != 2 else resealed(doc)
        status = status_of(fmu.deSerializeFMUstate, blob)
        if "does not fit" in text:            # readable, but it does not fit: SetFMUstate says
            assert status == OK
            restored = fmu.deSerializeFMUstate(blob)
            assert status_of(fmu.setFMUstate, restored) == ERROR
            fmu.freeFMUstate(restored)
        else:
            assert status == ERROR
        line = logger.errors("foreign")[-1]
        n = len(wind.md.modelVariables)
        text = text.format(n=n, n_less=n - 1)
        assert "refused" in line and text in line, line
    finally:
        fmu.freeInstance()


def test_a_rejected_state_leaves_the_instance_restorable(wind, logger):
    fmu = running(wind, logger, "recover")
    try:
        saved = fmu.getFMUstate()
        good = bytes(fmu.serializeFMUstate(saved))
        assert status_of(fmu.deSerializeFMUstate, b"garbage") == ERROR
        assert status_of(fmu.doStep, 5 * H, H) == ERROR          # in error now
        restored = fmu.deSerializeFMUstate(good)                 # allowed in error
        fmu.setFMUstate(restored)
        assert slave_status(fmu) == OK
        fmu.doStep(5 * H, H)
        fmu.freeFMUstate(restored)
        fmu.freeFMUstate(saved)
    finally:
        fmu.freeInstance()


def test_the_state_of_another_fmu_is_refused_by_set_fmu_state(extracted, wind, logger):
    plant = extracted("BiplanePlant")
    p = running(plant, logger, "p")
    w = running(wind, logger, "w")
    try:
        blob = bytes(p.serializeFMUstate(p.getFMUstate()))
        assert status_of(w.deSerializeFMUstate, blob) == ERROR
        assert "a state of the model 'BiplanePlant', not of 'BiplaneWind'" in \
            logger.errors("w")[-1]
    finally:
        p.freeInstance()
        w.freeInstance()


def test_restoring_a_deserialised_state_continues_bit_exactly(wind, logger):
    """The wind draws random samples every 10 ms: the generator's state must survive JSON."""
    ins = [wind.vr[n] for n in wind.names("input")]
    outs = [wind.vr[n] for n in wind.names("output")]
    import numpy as np
    u = np.tile(np.array([0.0, 0.0, -10.0, 3.0, 0.0, 0.0, 0.0, 0.0, 0.0])[:len(ins)], (80, 1))
    a = running(wind, logger, "a", 0)
    b = running(wind, logger, "b", 0)
    try:
        steps(a, ins, outs, u, 0, 40, H)
        blob = bytes(a.serializeFMUstate(a.getFMUstate()))
        first = steps(a, ins, outs, u, 40, 40, H)
        b.setFMUstate(b.deSerializeFMUstate(blob))
        second = steps(b, ins, outs, u, 40, 40, H)
        assert first.tobytes() == second.tobytes()
        assert np.ptp(first, axis=0).max() > 0                   # the gusts move
    finally:
        a.freeInstance()
        b.freeInstance()
    assert logger.errors() == []


def test_a_state_that_cannot_be_serialised_is_an_error_of_serialize(tmp_path):
    """In-process (no FMU build): a block whose discrete state is not plain data makes
    fmi2SerializeFMUstate an error naming where, instead of writing something unreadable."""
    from biplane_fmu_support import STAMP_NAME, stamp
    BiplanePlant = script_module("BiplanePlant").BiplanePlant
    (tmp_path / STAMP_NAME).write_text(json.dumps({**stamp.loaded_versions(), "build_time": "t"}))
    s = BiplanePlant(instance_name="odd", resources=str(tmp_path))
    s._stepper.block.get_discrete_state = lambda: {"rng": object()}
    state = s._get_fmu_state()
    assert BiplanePlant._fmu_state_to_bytes(state) == b""
    [message] = [m.msg for m in s.log_queue]
    assert message.startswith("BiplanePlant (instance 'odd'): fmi2SerializeFMUstate refused: the "
                              "state cannot be serialised: state['stepper']['discrete']['rng'] "
                              "is a builtins.object, which is not plain data")


def test_every_bit_flip_of_a_serialised_state_is_refused_and_the_intact_one_restores(wind,
                                                                                      logger):
    """200 single-bit flips of a real FMU's state through fmpy: each refused with fmi2Error and
    a log line; the intact bytes restore a state that serialises to the same bytes."""
    fmu = running(wind, logger, "flips", 30)
    try:
        saved = fmu.getFMUstate()
        blob = bytes(fmu.serializeFMUstate(saved))
        bits = sorted(random.Random(2026).sample(range(len(blob) * 8), 200))
        accepted = []
        for bit in bits:
            if status_of(fmu.deSerializeFMUstate, flipped(blob, bit)) != ERROR:
                accepted.append(bit)
                continue
            line = logger.errors("flips")[-1]
            assert line.startswith("BiplaneWind (instance 'flips'): fmi2DeSerializeFMUstate "
                                   "refused: "), line
        assert accepted == [], f"{len(accepted)} of 200 flips accepted"
        damaged = logger.errors("flips")
        assert sum("its SHA-256 checksum does not match" in m for m in damaged) > 150
        restored = fmu.deSerializeFMUstate(blob)
        fmu.setFMUstate(restored)
        assert slave_status(fmu) == OK                  # the state was saved before the errors
        again = fmu.getFMUstate()
        assert bytes(fmu.serializeFMUstate(again)) == blob
        fmu.doStep(30 * H, H)
        for st in (saved, restored, again):
            fmu.freeFMUstate(st)
    finally:
        fmu.freeInstance()
