"""A validated scenario written back as a TOML scenario file (``biplane-cosim export --toml``).

The file is the scenario as the loader understood it, in the shape of the shipped scenarios:
connections and recorded signals regrouped into whole vectors and slices (:func:`connection_texts`,
:func:`signal_texts`: also used by the SSP exporter), parameters element-wise unless a whole vector
is set, ``step`` only where an instance steps slower than the base step. The text depends only on
the scenario, never on where it came from, so a scenario exported, re-imported and exported again
gives the same file.

FMUs: an instance named by model keeps its model name; an FMU file keeps its path (relative to the
new file where possible); an FMU that lives only in an extracted SSP archive is named by model
when it is one of the resolver's models (it carries a build stamp), and is
otherwise copied into ``resources/`` beside the new file.
"""
from __future__ import annotations

import os
import re
import shutil
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from .build import BuildError, modified_members, read_stamp
from .cosim.interface import Interface
from .cosim.scenario import Scenario, is_fmu_path
from .cosim.toml_text import key_text as _key
from .cosim.toml_text import string_text as _str
from .cosim.toml_text import value_text

_ELEMENT = re.compile(r"^(.*)\[(\d+)\]\Z")
#: Folder beside an exported TOML file that receives the FMUs copied out of an SSP archive.
RESOURCES = "resources"


class ExportError(ValueError):
    """A scenario that cannot be written (an FMU that cannot be referenced or copied)."""


# -- regrouping elements into vectors and slices ---------------------------------------------------
def _element(iface: Interface, name: str) -> tuple[str, int, int] | None:
    """``(vector, index, size)`` if ``name`` is element ``index`` (1-based) of a whole vector."""
    m = _ELEMENT.match(name)
    if not m:
        return None
    elems = iface.vectors.get(m.group(1))
    k = int(m.group(2))
    if elems is None or not 1 <= k <= len(elems) or elems[k - 1] != name:
        return None
    return m.group(1), k, len(elems)


def _side(inst: str, base: str, first: int, last: int, size: int) -> str:
    if first == 1 and last == size:
        return f"{inst}.{base}"
    if first == last:
        return f"{inst}.{base}[{first}]"
    return f"{inst}.{base}[{first}:{last}]"


def _runs(items: Iterable[tuple[Any, ...]], key: Any) -> list[list[Any]]:
    """Group consecutive items whose ``key(previous, item)`` is true."""
    runs: list[list[Any]] = []
    for item in items:
        if runs and key(runs[-1][-1], item):
            runs[-1].append(item)
        else:
            runs.append([item])
    return runs


def connection_texts(sc: Scenario) -> list[str]:
    """The connections as text, in the scenario's order.

    Consecutive elements of the same vectors are merged into one slice (a whole vector when it
    covers both vectors).
    """
    links = []
    for c in sc.connections:
        si, di = sc.instances[c.src].interface, sc.instances[c.dst].interface
        for s, d in zip(c.src_vars, c.dst_vars):
            links.append((c.src, s, _element(si, s), c.dst, d, _element(di, d)))

    def follows(a: tuple, b: tuple) -> bool:
        return (a[2] is not None and a[5] is not None and b[2] is not None and b[5] is not None
                and (a[0], a[2][0], a[3], a[5][0]) == (b[0], b[2][0], b[3], b[5][0])
                and b[2][1] == a[2][1] + 1 and b[5][1] == a[5][1] + 1)

    out = []
    for run in _runs(links, follows):
        first, last = run[0], run[-1]
        if first[2] is None or first[5] is None:
            out.append(f"{first[0]}.{first[1]} -> {first[3]}.{first[4]}")
            continue
        (sb, s0, sn), (db, d0, dn) = first[2], first[5]
        out.append(f"{_side(first[0], sb, s0, last[2][1], sn)} -> "
                   f"{_side(first[3], db, d0, last[5][1], dn)}")
    return out


def signal_texts(sc: Scenario) -> list[str]:
    """The recorded signals as text, consecutive elements of a vector merged (whole vectors)."""
    items = [(inst, var, _element(sc.instances[inst].interface, var))
             for inst, var in sc.recording.signals]

    def follows(a: tuple, b: tuple) -> bool:
        return (a[2] is not None and b[2] is not None and (a[0], a[2][0]) == (b[0], b[2][0])
                and b[2][1] == a[2][1] + 1)

    out = []
    for run in _runs(items, follows):
        inst, var, el = run[0]
        out.append(f"{inst}.{var}" if el is None
                   else _side(inst, el[0], el[1], run[-1][2][1], el[2]))
    return out


def parameter_items(inst: Any) -> list[tuple[str, Any]]:
    """An instance's parameter values as ``(name, value)``, in the order they were given.

    A whole vector as one list, else element by element.
    """
    params, iface = inst.parameters, inst.interface
    out, done = [], set()
    for name, value in params.items():
        if name in done:
            continue
        el = _element(iface, name)
        if el is not None:
            elems = iface.vectors[el[0]]
            if all(e in params for e in elems):
                out.append((el[0], [params[e] for e in elems]))
                done.update(elems)
                continue
        out.append((name, value))
    return out


# -- TOML text ----------------------------------------------------------------------------------
def _value(v: Any) -> str:
    try:
        return value_text(v)
    except ValueError:
        raise ExportError(f"cannot write {v!r} as a TOML value") from None


def _list(key: str, items: list[str]) -> list[str]:
    if not items:
        return [f"{key} = []"]
    return [f"{key} = ["] + [f"    {_str(i)}," for i in items] + ["]"]


def scenario_toml(sc: Scenario, fmus: dict[str, str]) -> str:
    """The TOML text of ``sc``, with ``fmus[instance]`` as each instance's ``fmu``."""
    sim = sc.simulation
    lines = ["# Written by biplane-cosim export: the scenario as loaded and validated.",
             "# docs/ssp.md describes the export."]
    if sc.title:
        lines.append(f"title = {_str(sc.title)}")
    if sc.description:
        lines.append(f"description = {_str(sc.description)}")
    lines += _list("connections", connection_texts(sc))
    lines += ["", "[simulation]", f"start = {_value(sim.start)}", f"stop = {_value(sim.stop)}",
              f"base_step = {_value(sim.base_step)}", f"algorithm = {_str(sim.algorithm)}"]
    if sim.order is not None:
        lines.append(f"order = {_value(list(sim.order))}")
    for name, inst in sc.instances.items():
        lines += ["", f"[instances.{_key(name)}]", f"fmu = {_str(fmus[name])}"]
        if inst.ratio != 1:
            lines.append(f"step = {_value(inst.step)}")
        items = parameter_items(inst)
        inline = "parameters = { " + ", ".join(f"{_key(k)} = {_value(v)}" for k, v in items) + " }"
        if items and len(inline) <= 99:
            lines.append(inline)
        elif items:
            lines += ["", f"[instances.{_key(name)}.parameters]"]
            lines += [f"{_key(k)} = {_value(v)}" for k, v in items]
    for tt in sc.timetables:
        lines += ["", "[[timetable]]", f"target = {_str(f'{tt.target}.{tt.variable}')}",
                  f"times = {_value(list(tt.times))}", f"values = {_value(list(tt.values))}",
                  f"interpolation = {_str(tt.interpolation)}"]
    lines += ["", "[recording]", f"interval = {_value(sc.recording.interval)}"]
    lines += _list("signals", signal_texts(sc))
    return "\n".join(lines) + "\n"


# -- FMU references -----------------------------------------------------------------------------
def _inside(path: Path, folder: Path) -> bool:
    try:
        path.resolve().relative_to(folder.resolve())
        return True
    except ValueError:
        return False


def _project_model(sc: Scenario, inst: Any) -> bool:
    """Whether the instance's FMU is one of the resolver's models (by name, with a build stamp).

    An FMU whose contents differ from its stamp's digests is not: it is kept as a file, never
    swapped for the model's own FMU (:func:`modified_fmus` says so).
    """
    if inst.model_name not in sc.resolver.models():
        return False
    try:
        read_stamp(inst.path)
        return not modified_members(inst.path)
    except BuildError:
        return False


def modified_fmus(sc: Scenario) -> list[str]:
    """One note per instance whose FMU carries this project's stamp but differs from it.

    Parameters
    ----------
    sc : Scenario

    Returns
    -------
    list of str
        Notes naming the instance, the FMU and what differs: the export keeps such an FMU as a
        file instead of naming its model.
    """
    out = []
    for name, inst in sc.instances.items():
        if inst.path is None or inst.model_name not in sc.resolver.models():
            continue
        try:
            changed = modified_members(inst.path)
        except BuildError:
            continue
        if changed:
            out.append(f"instance '{name}': {inst.path.name} carries the build stamp of model "
                       f"'{inst.model_name}' but is not as its build left it ({changed[0]}"
                       f"{f'; and {len(changed) - 1} more' if len(changed) > 1 else ''}): kept "
                       f"as the FMU file, not named by its model ('run' refuses it without "
                       f"--trust-modified)")
    return out


def fmu_references(sc: Scenario, dest_dir: Path) -> tuple[dict[str, str], dict[Path, Path]]:
    """Each instance's ``fmu`` text for a file in ``dest_dir``, and the FMUs to copy there.

    The FMUs to copy are source -> destination.
    """
    workdir = Path(sc.workdir.name) if sc.workdir is not None else None
    refs: dict[str, str] = {}
    copies: dict[Path, Path] = {}
    sources: dict[Path, Path] = {}
    for name, inst in sc.instances.items():
        if not is_fmu_path(inst.fmu):
            refs[name] = inst.fmu                  # a model name, as written
            continue
        if inst.path is None:
            raise ExportError(f"instance '{name}': FMU {inst.fmu} not resolved (load the "
                              f"scenario with the fmu backend)")
        if workdir is not None and _inside(inst.path, workdir):
            if _project_model(sc, inst):
                refs[name] = inst.model_name
                continue
            target = dest_dir / RESOURCES / inst.path.name
            if sources.setdefault(target, inst.path) != inst.path:
                raise ExportError(f"instance '{name}': two different FMUs named "
                                  f"{inst.path.name} would be copied to {target}")
            copies[inst.path] = target
            refs[name] = f"{RESOURCES}/{inst.path.name}"
            continue
        try:
            refs[name] = Path(os.path.relpath(inst.path, dest_dir)).as_posix()
        except ValueError:              # another drive (Windows)
            refs[name] = inst.path.as_posix()
    return refs, copies


def write_toml(sc: Scenario, dest: str | Path) -> Path:
    """Write ``sc`` as a TOML scenario file at ``dest`` (FMUs copied beside it as needed)."""
    dest = Path(dest)
    dest_dir = dest.parent.resolve()
    refs, copies = fmu_references(sc, dest_dir)
    for src, target in copies.items():
        if target.is_file() and target.read_bytes() != src.read_bytes():
            raise ExportError(f"{target} exists and differs from the FMU to copy there "
                              f"({sc.path}: {src.name}); remove it or export to another folder")
    text = scenario_toml(sc, refs)
    dest_dir.mkdir(parents=True, exist_ok=True)
    for src, target in copies.items():
        target.parent.mkdir(parents=True, exist_ok=True)
        if not target.is_file():
            shutil.copyfile(src, target)
    dest.write_text(text, encoding="utf-8")
    return dest
