"""The loader's problems placed back into the SSP: each at the file and line of its element.

The loader (:func:`orchestration.cosim.loader.from_tables`) names the scenario file; an SSP's
problems name the element they are about instead (``archive.ssp/SystemStructure.ssd:57: ...``),
found from the subject of each message (:func:`locate`) in the places the reader noted
(:attr:`orchestration.cosim.ssp_reader.SspReader.places`); :func:`messages` orders them by file
and line.
"""
from __future__ import annotations

import re
from pathlib import Path

from .scenario import Origin as Where
from .ssp_reader import SspReader


def locate(reader: SspReader, text: str) -> Where:
    """Where the subject of a loader problem (or warning) ``text`` is in the SSP."""
    places = reader.places
    m = re.match(r"^connection '(.+?)': ", text)
    if m:
        return places.get(("connection", m.group(1)), Where(reader.label))
    m = re.match(r"^input '(\w+)\.(.+?)' has two sources: .* and (.*)$", text)
    if m:
        second = m.group(3)
        c = re.match(r"^connection '(.+)'$", second)
        if c:
            return places.get(("last connection", c.group(1)), Where(reader.label))
        t = re.match(r"^time table of '(.+)'$", second)
        if t:
            return places.get(("table of", t.group(1)), Where(reader.label))
        return places.get(("parameter", m.group(1), m.group(2)),
                          places.get(("instance", m.group(1)), Where(reader.label)))
    m = re.match(r"^instance '(\w+)'", text)
    if m:
        return _locate_instance(reader, m.group(1), text)
    if text.startswith("[simulation]"):
        if "order" in text or "algorithm" in text:
            return places.get(("simulation", "algorithm"), places[("simulation", "time")])
        if ("base_step" in text or "base step" in text) and "stop - start" not in text:
            return places.get(("simulation", "base_step"), places[("simulation", "time")])
        return places[("simulation", "time")]
    if text.startswith("[recording]"):
        return places.get(("recording",), Where(reader.label))
    m = re.match(r"^time table of '(.+?)'", text)
    if m:
        return places.get(("table of", m.group(1)), Where(reader.label))
    m = re.match(r"^\[\[timetable\]\] #(\d+)", text)
    if m:
        return places.get(("timetable", int(m.group(1))), Where(reader.label))
    if text.startswith("no instances"):
        return places[("system",)]
    return Where(reader.label)

def _locate_instance(reader: SspReader, inst: str, text: str) -> Where:
    """Where the subject of a problem ``text`` about instance ``inst`` is.

    Its step, the parameter or connector named (or an element of it), else the component.
    """
    places = reader.places
    if text.startswith(f"instance '{inst}': step "):
        return places.get(("step", inst), places.get(("instance", inst), Where(reader.label)))
    v = re.match(r"^instance '\w+'[^']*'([^']+)'", text)
    if v:
        var = v.group(1)
        for key in (("parameter", inst, var), ("connector", inst, var)):
            if key in places:
                return places[key]
        for key, w in places.items():
            if key[0] in ("parameter", "connector") and key[1] == inst and \
                    key[2].startswith(f"{var}["):
                return w
    return places.get(("instance", inst), Where(reader.label))

def placed(reader: SspReader, messages: list[str], tmp: Path | None) -> list[tuple[Where, str]]:
    """Loader messages (``"<path>: text"``) with their place.

    Extraction paths are shown as members of the archive.
    """
    prefix = f"{reader.path}: "
    out = []
    for msg in messages:
        text = msg[len(prefix):] if msg.startswith(prefix) else msg
        if tmp is not None:
            text = text.replace(f"{tmp.resolve()}/", f"{reader.path}/")
            text = text.replace(f"{tmp}/", f"{reader.path}/")
        # a problem with a value an option gave names the option, not a place in the SSP
        out.append((Where("") if text.startswith("--") else locate(reader, text), text))
    return out


def placed_causes(found: list[str], here: list[tuple[Where, str]],
                  causes: dict[str, str]) -> dict[str, str]:
    """The causes of the loader's messages ``found``, for the same messages placed in the SSP.

    ``causes`` maps ``found`` to their causes; ``here`` is what :func:`placed` made of them.

    Parameters
    ----------
    found : list of str
        The loader's messages.
    here : list of tuple
        ``placed(reader, found, tmp)``.
    causes : dict
        The loader's message -> cause.

    Returns
    -------
    dict
        The placed message (as :func:`messages` writes it) -> cause.
    """
    return {_written(w, text): causes[m] for m, (w, text) in zip(found, here) if m in causes}


def _written(w: Where, text: str) -> str:
    return f"{w}: {text}" if w.file else text


def messages(items: list[tuple[Where, str]]) -> list[str]:
    """The messages as ``file:line: text``, ordered by file and line.

    File-level ones first; those an option gave, without a place, before them.
    """
    ordered = sorted(enumerate(items), key=lambda x: (x[1][0].file, x[1][0].line or 0, x[0]))
    return [_written(w, text) for _, (w, text) in ordered]
