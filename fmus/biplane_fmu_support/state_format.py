"""The serialised FMU state: versioned JSON holding plain data only.

``fmi2SerializeFMUstate`` writes one UTF-8 JSON object, without spaces, its header first::

    {"format":"biplane-cosim FMU state","version":2,"sha256":"<64 hex digits>",
     "model":"BiplanePlant","components_version":"1.0.0","components_digest":"...",
     "support_digest":"...","state":{...}}

``sha256`` is the SHA-256 (lower-case hex) of every byte after its 64 digits: the closing
quote, the build's identity and the state. :func:`loads` reads a state only if it starts with
exactly the header :data:`HEADER` and the checksum matches, so any change to the bytes (a
flipped bit, a cut, an edit) is refused before anything in them is used; a document of another
layout is refused too, with what it is (another version, another format) when that can be said.

``state`` is the slave's state (variable values, start time, life-cycle state, the stepper's
state with the blocks' discrete states and random generators) encoded by :func:`encode`:
``None``, booleans, integers of any size, strings, lists and dicts with string keys are JSON as
they are; finite floats are written with ``repr`` (which reads back bit-exactly, ``-0.0``
included); everything JSON cannot say is a one-key object::

    {"$float": "7ff8000000000000"}   a non-finite float: its IEEE 754 bits (NaN payload and sign)
    {"$tuple": [...]}                a tuple (``random.Random.getstate()`` needs tuples back)
    {"$dict": [[key, value], ...]}   a dict with a key that is not a string or starts with "$"

Anything else (an object, bytes, a numpy array) is not plain data: :func:`encode` refuses it,
naming where in the state it is. :func:`loads` reads only this format: it never imports or calls
anything named by the bytes (no ``pickle``), and it rejects with :class:`StateFormatError` (a
message saying what the bytes are and what was expected) bytes whose checksum does not
match, that are not JSON, not this format, another format version, or a state of another
model or another build (components version and digest, support package digest).
"""
from __future__ import annotations

import hashlib
import json
import math
import struct
from collections.abc import Mapping
from typing import Any

#: The ``format`` field of every serialised state.
FORMAT = "biplane-cosim FMU state"
#: The version of the format this code writes and reads (1 had no checksum).
VERSION = 2
#: The bytes every serialised state starts with; the 64 hex digits of its checksum follow.
HEADER = f'{{"format":"{FORMAT}","version":{VERSION},"sha256":"'.encode("ascii")
_DIGITS = 64
_HEX = frozenset(b"0123456789abcdef")
#: Fields naming the build that wrote a state; a state is read only by the same build.
IDENTITY_KEYS = ("model", "components_version", "components_digest", "support_digest")

_FLOAT, _TUPLE, _DICT = "$float", "$tuple", "$dict"


class StateFormatError(ValueError):
    """The bytes or the data are not an FMU state of this format, model and build."""


def encode(value: Any, where: str = "state") -> Any:
    """``value`` as JSON-ready plain data (see the module docstring).

    Raises StateFormatError for anything that is not plain data, naming its place (``where``).
    """
    if value is None or value is True or value is False or type(value) is str:
        return value
    if isinstance(value, int) and not isinstance(value, bool):
        return int(value)
    if isinstance(value, float):
        value = float(value)
        if math.isfinite(value):
            return value
        return {_FLOAT: struct.pack(">d", value).hex()}
    if isinstance(value, list):
        return [encode(v, f"{where}[{i}]") for i, v in enumerate(value)]
    if isinstance(value, tuple):
        return {_TUPLE: [encode(v, f"{where}[{i}]") for i, v in enumerate(value)]}
    if isinstance(value, dict):
        if all(type(k) is str and not k.startswith("$") for k in value):
            return {k: encode(v, f"{where}[{k!r}]") for k, v in value.items()}
        return {_DICT: [[encode(k, f"{where} key {k!r}"), encode(v, f"{where}[{k!r}]")]
                        for k, v in value.items()]}
    kind = type(value)
    raise StateFormatError(f"{where} is a {kind.__module__}.{kind.__qualname__}, which is not "
                           f"plain data (None, bool, int, float, str, list, tuple, dict)")


def decode(value: Any, where: str = "state") -> Any:
    """The inverse of :func:`encode` on parsed JSON.

    Raises StateFormatError for an object that is not one of the encodings.
    """
    if isinstance(value, list):
        return [decode(v, f"{where}[{i}]") for i, v in enumerate(value)]
    if not isinstance(value, dict):
        return value
    special = [k for k in value if k.startswith("$")]
    if not special:
        return {k: decode(v, f"{where}[{k!r}]") for k, v in value.items()}
    if len(value) != 1 or special[0] not in (_FLOAT, _TUPLE, _DICT):
        raise StateFormatError(f"{where} is an object with the keys {sorted(value)}, which is "
                               f"not an encoding of this format")
    [(key, body)] = value.items()
    if key == _FLOAT:
        try:
            raw = bytes.fromhex(body)
            if len(raw) != 8:
                raise ValueError
        except (TypeError, ValueError):
            raise StateFormatError(f"{where}: {body!r} is not the 16 hex digits of a "
                                   f"double") from None
        return struct.unpack(">d", raw)[0]
    if not isinstance(body, list):
        raise StateFormatError(f"{where}: {key} holds a {type(body).__name__}, not a list")
    if key == _TUPLE:
        return tuple(decode(v, f"{where}[{i}]") for i, v in enumerate(body))
    out = {}
    for i, pair in enumerate(body):
        if not (isinstance(pair, list) and len(pair) == 2):
            raise StateFormatError(f"{where}: entry {i} of {key} is not a [key, value] pair")
        k = decode(pair[0], f"{where} key {i}")
        try:
            out[k] = decode(pair[1], f"{where}[{k!r}]")
        except TypeError:
            raise StateFormatError(f"{where}: the key {k!r} cannot be a dict key") from None
    return out


def dumps(identity: Mapping[str, str], state: Any) -> bytes:
    """The serialised state: ``identity`` (the :data:`IDENTITY_KEYS`) and the encoded state."""
    doc = {**{k: identity[k] for k in IDENTITY_KEYS}, "state": encode(state)}
    body = json.dumps(doc, separators=(",", ":"), allow_nan=False,
                      ensure_ascii=False).encode("utf-8")
    return seal(b'",' + body[1:])


def seal(rest: bytes) -> bytes:
    """:data:`HEADER`, the SHA-256 of ``rest`` and ``rest``: the bytes of a state.

    ``rest`` is what follows the checksum's digits (``b'","model":...}'``).
    """
    return HEADER + hashlib.sha256(rest).hexdigest().encode("ascii") + rest


def _check_sum(blob: bytes) -> None:
    """Raise StateFormatError unless ``blob`` (starting with HEADER) carries its own checksum."""
    start = len(HEADER)
    digits, rest = blob[start:start + _DIGITS], blob[start + _DIGITS:]
    if len(digits) < _DIGITS or not set(digits) <= _HEX:
        raise StateFormatError(f"a damaged {FORMAT} ({len(blob)} bytes): its checksum field "
                               f"{digits[:_DIGITS]!r} is not 64 lower-case hex digits")
    actual = hashlib.sha256(rest).hexdigest()
    if actual != digits.decode("ascii"):
        raise StateFormatError(f"a damaged {FORMAT} ({len(blob)} bytes): its SHA-256 checksum "
                               f"does not match (the header says {digits[:16].decode()}..., "
                               f"the {len(rest)} bytes after it hash to {actual[:16]}...); the "
                               f"state is not used")


def _no_constants(name: str) -> Any:
    raise StateFormatError(f"the JSON holds the literal {name}, which this format never writes")


def _describe(blob: bytes) -> str:
    head = bytes(blob[:16])
    return f"{len(blob)} bytes starting {head!r}"


def loads(blob: bytes, identity: Mapping[str, str]) -> Any:
    """The state in ``blob`` if it is a state of this format written by the build ``identity``.

    Raises StateFormatError saying what is wrong.
    """
    if not isinstance(blob, (bytes, bytearray, memoryview)):
        raise StateFormatError(f"the serialised state is a {type(blob).__name__}, not bytes")
    blob = bytes(blob)
    if not blob:
        raise StateFormatError("the serialised state is empty (0 bytes)")
    if blob.startswith(HEADER):
        _check_sum(blob)
    what = f"not a {FORMAT} ({_describe(blob)})"
    try:
        text = blob.decode("utf-8")
    except UnicodeDecodeError as e:
        raise StateFormatError(f"{what}: not UTF-8 text ({e.reason} at byte {e.start})") from None
    try:
        doc = json.loads(text, parse_constant=_no_constants)
    except StateFormatError as e:
        raise StateFormatError(f"{what}: {e}") from None
    except (ValueError, RecursionError) as e:
        raise StateFormatError(f"{what}: not JSON ({e})") from None
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        found = doc.get("format") if isinstance(doc, dict) else type(doc).__name__
        raise StateFormatError(f"{what}: its 'format' is {found!r}")
    if doc.get("version") != VERSION:
        raise StateFormatError(f"a {FORMAT} of format version {doc.get('version')!r}; this FMU "
                               f"reads version {VERSION} only")
    if not blob.startswith(HEADER):
        raise StateFormatError(f"{what}: a {FORMAT} of version {VERSION} that does not start "
                               f"with its header {HEADER.decode()!r}, so its checksum cannot "
                               f"be checked")
    if doc.get("model") != identity["model"]:
        raise StateFormatError(f"a state of the model {doc.get('model')!r}, not of "
                               f"{identity['model']!r}")
    differ = [k for k in IDENTITY_KEYS[1:] if doc.get(k) != identity[k]]
    if differ:
        saved = ", ".join(f"{k} {doc.get(k)!r}" for k in IDENTITY_KEYS[1:])
        mine = ", ".join(f"{k} {identity[k]!r}" for k in IDENTITY_KEYS[1:])
        raise StateFormatError(f"a state saved by another build of {identity['model']} ({saved}); "
                               f"this FMU runs {mine}")
    if "state" not in doc:
        raise StateFormatError(f"a {FORMAT} without its 'state' field")
    try:
        return decode(doc["state"])
    except RecursionError:
        raise StateFormatError("the state is nested too deeply") from None
