"""Scenario overlays: a TOML scenario that ``extends`` another and states only what differs.

::

    extends = "base.toml"                  # relative to this file; the base may extend another
    remove = ["instances.plant.parameters.mass"]    # keys of the base to drop (optional)
    title = "ESO + BSC without DO"

    [instances.controller]
    fmu = "BiplaneBSC"                     # only this key of the base's controller changes

    [instances.estimator]
    parameters = { do_enabled = false }    # merged into the base's parameters, key by key

:func:`read_tables` reads a file and, when it says ``extends``, its base (and the base's base,
...): the base's tables with the keys of ``remove`` taken out, then the file's tables merged in.
Tables merge key by key, at every depth (``[instances.NAME]``, an instance's ``parameters``,
``[simulation]``, ``[recording]``); any other value replaces the base's whole: a string, a
number, and every array (``connections``, ``recording.signals``, ``simulation.order``, the
``[[timetable]]`` array, a vector parameter's list). ``remove`` names keys in TOML's dotted-key
syntax (``'instances.a.parameters."gain[2]"'``); each must be a key of the base, and a removed
table may be stated again by the same file. An ``fmu`` path written in a base in another folder
is rewritten relative to the file that extends it, so the merged tables mean what the base meant.

Every value of the merged tables keeps its :class:`Origin`, the file and line that wrote it
(:class:`Origins`): the loader names that place in each problem, the base's file and line for a
value the base gave, the overlay's for one the overlay gave.
"""
from __future__ import annotations

import copy
import os
import re
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

if sys.version_info >= (3, 11):
    import tomllib
else:                        # Python 3.10 (pyproject installs tomli there)
    import tomli as tomllib

from .names import suggest
from .scenario import Origin, ScenarioError, UnreadableScenario, is_fmu_path
from .toml_text import KeyPath, dumps, key_lines

_KEY_PART = r"""\s*(?:[A-Za-z0-9_-]+|"(?:[^"\\\n]|\\.)*"|'[^'\n]*')\s*"""
_DOTTED = re.compile(rf"{_KEY_PART}(?:\.{_KEY_PART})*")
#: The keys an overlay may give besides the scenario's own (top level, before any table).
OVERLAY_KEYS = ("extends", "remove")


class Origins:
    """Where each value of a scenario's tables was written, by its path in the tables.

    Parameters
    ----------
    file : str
        The scenario file (the place of a value no file wrote, such as a missing key).
    places : dict, optional
        ``path -> Origin``; paths as :func:`orchestration.cosim.toml_text.key_lines` gives them.
    """

    def __init__(self, file: str, places: dict[KeyPath, Origin] | None = None):
        self.file = file
        self.places = dict(places or {})

    def of(self, path: KeyPath) -> Origin:
        """The origin of the value at ``path``.

        Else of the nearest table holding it, else the file's.
        """
        for n in range(len(path), 0, -1):
            found = self.places.get(path[:n])
            if found is not None:
                return found
        return Origin(self.file)

    def given(self, path: KeyPath, by: str | None = None) -> None:
        """Record that the value at ``path`` was given with the file, not in it.

        A command-line override: problems with it name ``by``, the option that gave it
        (``"--set 'a.k=1'"``), else the file alone.
        """
        self.drop(path)
        self.places[path] = Origin(by if by is not None else self.file)

    def replace(self, path: KeyPath, other: Origins) -> None:
        """The value at ``path`` (and everything in it) now comes from ``other``."""
        self.drop(path)
        n = len(path)
        self.places.update({p: o for p, o in other.places.items() if p[:n] == path})

    def drop(self, path: KeyPath) -> None:
        """Forget the value at ``path`` and everything in it."""
        n = len(path)
        for p in [p for p in self.places if p[:n] == path]:
            del self.places[p]


@dataclass
class Tables:
    """A scenario file's tables with its bases merged in (what :func:`read_tables` gives)."""

    #: The merged tables, as ``tomllib`` reads a file (without ``extends`` and ``remove``).
    raw: dict[str, Any]
    #: Where each value was written.
    origins: Origins
    #: The file and its bases, the file first.
    files: list[Path]
    #: The file's own text.
    text: str
    #: Problems with ``remove`` (``file:line: ...``), reported with the loader's.
    problems: list[str] = field(default_factory=list)

    @property
    def merged_text(self) -> str:
        """The file's text; for an overlay, the merged scenario written out in full."""
        if len(self.files) == 1:
            return self.text
        chain = " <- ".join(p.name for p in reversed(self.files))
        return dumps(self.raw, (f"{self.files[0].name} with its bases merged ({chain}), "
                                f"written by biplane-cosim",))


def _text(path: Path) -> tuple[str | None, str]:
    """``(text, "")`` of the file ``path``, or ``(None, why it cannot be read)``."""
    if path.exists() and not path.is_file() and not path.is_dir():
        return None, "not a regular file"     # a named pipe or a device would block or never end
    try:
        return path.read_text(encoding="utf-8"), ""
    except OSError as e:
        return None, str(e.strerror or e)
    except UnicodeDecodeError as e:
        return None, (f"not UTF-8 text (byte {e.object[e.start]:#04x} at offset {e.start})")


def read_tables(path: str | Path) -> Tables:
    """Read the TOML scenario file ``path`` and, if it ``extends`` a base, merge it over that.

    Parameters
    ----------
    path : str or Path
        A TOML scenario file.

    Returns
    -------
    Tables
        The merged tables and where each value was written.

    Raises
    ------
    ScenarioError
        When the file or a base cannot be read or is not TOML, ``extends`` is not a string, or
        the bases form a cycle; each problem names the file, and the line where it can: a base
        that cannot be read, the line of the ``extends`` that names it, and the path tried.
    """
    path = Path(path)
    text, why = _text(path)
    if text is None:
        raise UnreadableScenario(path, why)
    return _read(path, text, [])


#: The deepest nesting of tables and arrays a scenario file may have (deeper ones are refused
#: before anything walks them recursively).
MAX_DEPTH = 64
#: The deepest a scenario needs: instances.NAME.parameters.KEY = [values].
_NEEDED_DEPTH = 5


def _too_deep(raw: dict) -> str | None:
    """The first keys (dotted) under which ``raw`` nests deeper than :data:`MAX_DEPTH`, or None."""
    stack: list[tuple[Any, int, tuple[str, ...]]] = [(raw, 0, ())]
    while stack:
        value, depth, keys = stack.pop()
        if depth > MAX_DEPTH:
            shown = ".".join(keys[:3]) + (" ..." if len(keys) > 3 else "")
            return shown or "the top level"
        if isinstance(value, dict):
            stack.extend((v, depth + 1, keys + (str(k),)) for k, v in value.items())
        elif isinstance(value, list):
            stack.extend((v, depth + 1, keys) for v in value)
    return None


def _read(path: Path, text: str, chain: list[Path]) -> Tables:
    """The tables of ``path`` (its ``text``) merged over its bases.

    ``chain``: the files (resolved) that extend it, the outermost first.
    """
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ScenarioError([f"{path}: not valid TOML: {e}"]) from None
    except RecursionError:      # tomllib recurses once per level of arrays and inline tables
        raise ScenarioError([f"{path}: cannot be read: its arrays or inline tables are nested "
                             f"too deeply (hundreds of levels; a scenario needs at most "
                             f"{_NEEDED_DEPTH})"]) from None
    deep = _too_deep(raw)
    if deep is not None:
        raise ScenarioError([f"{path}: cannot be read: its tables and arrays are nested more "
                             f"than {MAX_DEPTH} levels deep (under '{deep}'; a scenario needs at "
                             f"most {_NEEDED_DEPTH})"])
    file = str(path)
    origins = Origins(file, {p: Origin(file, n) for p, n in key_lines(text).items()})
    extends, remove = raw.pop("extends", None), raw.pop("remove", None)
    if extends is None:
        problems = [] if remove is None else [
            f"{origins.of(('remove',))}: 'remove' takes keys out of a base, and this file "
            f"extends none"]
        return Tables(raw, origins, [path], text, problems)
    here = f"{origins.of(('extends',))}: extends = {extends!r}"
    if not isinstance(extends, str) or not extends:
        raise ScenarioError([f"{here}: expected the path of the base scenario file (a string, "
                             f"relative to this file)"])
    base_path = path.parent / extends
    seen = chain + [path.resolve()]
    if base_path.resolve() in seen:
        cycle = seen[seen.index(base_path.resolve()):] + [base_path.resolve()]
        raise ScenarioError([f"{here}: the bases make a cycle: "
                             f"{' -> '.join(str(p) for p in cycle)}"])
    base_text, why = _text(base_path)
    if base_text is None:
        raise ScenarioError([f"{here}: cannot read the base scenario {base_path}: "
                             f"{why if base_path.exists() else 'no such file'}"])
    base = _read(base_path, base_text, seen)
    merged, merged_origins = base.raw, base.origins
    merged_origins.file = file
    problems = base.problems + _remove(merged, merged_origins, remove, origins, base_path)
    _rebase_fmu_paths(merged, base_path.parent, path.parent)
    _merge(merged, raw, merged_origins, origins, ())
    return Tables(merged, merged_origins, [path] + base.files, text, problems)


def _merge(base: dict[str, Any], over: dict[str, Any], origins: Origins, over_origins: Origins,
           path: KeyPath) -> None:
    """Merge ``over`` into ``base`` (changed in place): tables key by key, the rest replaced."""
    for key, value in over.items():
        p = path + (key,)
        if isinstance(value, dict) and isinstance(base.get(key), dict):
            if p in over_origins.places:
                origins.places[p] = over_origins.places[p]
            _merge(base[key], value, origins, over_origins, p)
        else:
            base[key] = copy.deepcopy(value)
            origins.replace(p, over_origins)


def _remove(tables: dict[str, Any], origins: Origins, remove: Any, here: Origins,
            base_path: Path) -> list[str]:
    """Take the keys ``remove`` names out of ``tables`` (the base's); the problems."""
    if not isinstance(remove, list) or not all(isinstance(k, str) for k in remove):
        if remove is None:
            return []
        return [f"{here.of(('remove',))}: remove = {remove!r}: expected a list of dotted keys "
                f"like 'instances.plant.parameters.mass'"]
    problems = []
    for i, text in enumerate(remove):
        where = f"{here.of(('remove', i))}: remove '{text}'"
        key = _dotted_key(text)
        if key is None:
            problems.append(f"{where}: not a dotted key like 'instances.plant.parameters.mass' "
                            f"(quote a part that holds dots: 'a.\"gain.k[1]\"')")
            continue
        table: Any = tables
        for n, part in enumerate(key):
            if not isinstance(table, dict) or part not in table:
                inside = ".".join(str(k) for k in key[:n]) or "the top level"
                known = list(table) if isinstance(table, dict) else []
                problems.append(f"{where}: the base ({base_path}) has no key '{part}' in "
                                f"{inside}{suggest(str(part), known)}")
                break
            if n == len(key) - 1:
                del table[part]
                origins.drop(key)
            else:
                table = table[part]
    return problems


def _dotted_key(text: str) -> tuple[str, ...] | None:
    """The parts of the TOML dotted key ``text`` (``a."b.c"`` -> ``("a", "b.c")``), or None."""
    if not _DOTTED.fullmatch(text):
        return None
    try:
        table: Any = tomllib.loads(f"{text} = 0")
    except tomllib.TOMLDecodeError:          # a quoted part with a bad escape
        return None
    parts = []
    while isinstance(table, dict):
        (part, table), = table.items()
        parts.append(part)
    return tuple(parts)


def _rebase_fmu_paths(tables: dict[str, Any], base_dir: Path, own_dir: Path) -> None:
    """Rewrite the instances' relative ``fmu`` paths of a base in ``base_dir``.

    They become relative to ``own_dir``, the folder of the file that extends it.
    """
    if base_dir.resolve() == own_dir.resolve():
        return
    instances = tables.get("instances")
    for entry in instances.values() if isinstance(instances, dict) else ():
        fmu = entry.get("fmu") if isinstance(entry, dict) else None
        if isinstance(fmu, str) and is_fmu_path(fmu) and not Path(fmu).is_absolute():
            target = (base_dir / fmu).resolve()
            try:
                entry["fmu"] = Path(os.path.relpath(target, own_dir.resolve())).as_posix()
            except ValueError:          # another drive (Windows)
                entry["fmu"] = target.as_posix()


def merged_text(path: str | Path) -> str | None:
    """The merged scenario of the overlay ``path`` written out in full, or None.

    None when ``path`` is not an overlay (it extends nothing, or cannot be read: the loader says
    why).
    """
    try:
        tables = read_tables(path)
    except ScenarioError:
        return None
    return tables.merged_text if len(tables.files) > 1 else None
