"""The results of a run as data: :class:`Results`, read back from a folder or kept in memory.

:func:`read_results` reads a results folder (``results.csv`` and ``metadata.json``, written by
:class:`~orchestration.cosim.results_writer.ResultsWriter`) back: time and signals as numpy
arrays, the same values a run kept in memory gives
(:class:`~orchestration.cosim.observers.MemoryRecorder`).
:func:`json_safe` and :func:`dumps_strict` make the strict JSON the metadata is written in
(non-finite numbers as ``null``).
"""
from __future__ import annotations

import errno
import json
import math
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .names import suggest
from .results_folder import CSV_NAME, METADATA_NAME, OutputError, ResultsMissing
from .safe_files import read_regular


def json_safe(obj: Any) -> Any:
    """``obj`` as what ``json.dumps(..., allow_nan=False)`` accepts.

    Every non-finite float replaced by None, tuples as lists, numpy scalars and arrays as Python
    numbers and lists, and anything else unknown as its ``str``.
    """
    if isinstance(obj, bool) or obj is None or isinstance(obj, (str, int)):
        return obj
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {str(k): json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_safe(v) for v in obj]
    if isinstance(obj, np.generic):
        return json_safe(obj.item())
    if isinstance(obj, np.ndarray):
        return json_safe(obj.tolist())
    return str(obj)


def dumps_strict(obj: Any) -> str:
    """Strict JSON text of ``obj`` (see :func:`json_safe`), indented."""
    return json.dumps(json_safe(obj), indent=2, allow_nan=False) + "\n"


@dataclass
class Results:
    """Recorded signals of one run: the same values in memory or from a results folder.

    From :func:`orchestration.api.simulate` (in memory) or :func:`read_results` (a results folder).

    Attributes
    ----------
    time : ndarray, shape (n,)
        s.
    signals : dict of str to ndarray, shape (n,)
        By column name (``"plant.state[9]"``), in the recording's order.
    metadata : dict
        What ``metadata.json`` holds (scenario, FMUs, steps, status, wall time).
    path : Path or None
        The results folder (None for a run kept only in memory).
    summary : RunSummary or None
        What the run did (:class:`orchestration.cosim.master.RunSummary`); None when read from a
        folder.
    problems : list of str
        Why the folder's metadata was left out (not JSON, ...); empty when it was read.
    """

    time: np.ndarray
    signals: dict[str, np.ndarray]
    metadata: dict[str, Any] = field(default_factory=dict)
    path: Path | None = None
    summary: Any = None
    problems: list[str] = field(default_factory=list)

    @property
    def metrics(self) -> dict[str, Any] | None:
        """How well the run went, as its caller computed it: ``metadata["metrics"]``.

        The engine computes none; :func:`orchestration.api.simulate` and ``biplane-cosim run``
        store the application's (:mod:`orchestration.metrics.flight`) there, and
        ``metadata.json`` keeps them.

        Returns
        -------
        dict or None
            None when the metadata holds no metrics.
        """
        m = self.metadata.get("metrics")
        return m if isinstance(m, dict) else None

    @property
    def columns(self) -> list[str]:
        """The recorded signal names, in order (without ``time``)."""
        return list(self.signals)

    def __getitem__(self, name: str) -> np.ndarray:
        if name == "time":
            return self.time
        try:
            return self.signals[name]
        except KeyError:
            hint = suggest(name, self.signals, list_known=False)
            raise KeyError(f"signal '{name}' was not recorded{hint}") from None

    def __contains__(self, name: str) -> bool:
        return name == "time" or name in self.signals

    def vector(self, base: str, n: int | None = None) -> np.ndarray | None:
        """Columns ``base[1]`` .. ``base[n]`` stacked as shape (len(time), n), None if absent."""
        cols = []
        i = 1
        while n is None or i <= n:
            name = f"{base}[{i}]"
            if name not in self.signals:
                break
            cols.append(self.signals[name])
            i += 1
        if not cols or (n is not None and len(cols) != n):
            return None
        return np.column_stack(cols)


def csv_header(names: list[str]) -> bytes:
    """The header line of ``results.csv``.

    The names separated by commas, a name holding a comma, a quote or a line break quoted as
    RFC 4180 says (``"a,b"``, ``"a""b"``).

    Parameters
    ----------
    names : list of str
        The column names, ``time`` first.

    Returns
    -------
    bytes
        The line, UTF-8, ending in a newline.
    """
    quoted = ['"' + n.replace('"', '""') + '"' if any(c in n for c in ',"\r\n') else n
              for n in names]
    return (",".join(quoted) + "\n").encode("utf-8")


def _parse_header(text: str, csv_path: Path) -> tuple[list[str], int]:
    """The names of the header line at the start of ``text`` and where the rows start."""
    names, i, n = [], 0, len(text)
    while True:
        if i < n and text[i] == '"':
            j, parts = i + 1, []
            while True:
                k = text.find('"', j)
                if k < 0:
                    raise _malformed(csv_path, "a quoted name in the header is not closed")
                parts.append(text[j:k])
                if text.startswith('""', k):
                    parts.append('"')
                    j = k + 2
                    continue
                i = k + 1
                break
            names.append("".join(parts))
        else:
            k = min((m for m in (text.find(",", i), text.find("\n", i)) if m >= 0), default=n)
            names.append(text[i:k])
            i = k
        if i >= n:
            raise _malformed(csv_path, "the header line has no end (no line break)")
        if text[i] == "\n":
            return names, i + 1
        if text[i] != ",":
            raise _malformed(csv_path, "a quoted name in the header is followed by text")
        i += 1


def _malformed(csv_path: Path, why: str) -> OutputError:
    return OutputError(errno.EINVAL, f"{csv_path} is not a well-formed results file: {why}")


#: Keys of ``metadata.json`` this package reads, and the JSON types each may have.
_METADATA_TYPES: dict[str, tuple[type, ...]] = {
    "status": (str,), "rows": (int,), "columns": (list,), "instances": (dict,),
    "scenario": (dict,), "n_steps": (int,), "steps_done": (int,), "error": (str, type(None)),
    "start": (int, float, type(None)), "stop": (int, float, type(None)),
    "base_step": (int, float, type(None))}
_JSON_NAMES = {str: "a string", int: "an integer", float: "a number", list: "a list",
               dict: "an object", type(None): "null", bool: "true or false"}


def _read_metadata(meta_path: Path) -> tuple[dict[str, Any], list[str]]:
    """The metadata of a results folder ({} without the file), and why it is unusable.

    Metadata that cannot be read or is not a JSON object is {} (the rows are read without it)
    with the problem said; a value of a wrong type raises.
    """
    try:
        data = read_regular(meta_path)
    except FileNotFoundError:
        return {}, []
    except OSError as e:
        return {}, [f"cannot read {meta_path} ({e}); the rows are read without it"]
    try:
        metadata = json.loads(data.decode("utf-8"))
    except (ValueError, RecursionError) as e:
        return {}, [f"{meta_path} is not valid JSON ({e}); the rows are read without it"]
    if not isinstance(metadata, dict):
        return {}, [f"{meta_path} is not a JSON object; the rows are read without it"]
    for key, types in _METADATA_TYPES.items():
        value = metadata.get(key)
        if key in metadata and (not isinstance(value, types) or isinstance(value, bool)):
            expected = " or ".join(_JSON_NAMES[t] for t in types)
            raise OutputError(errno.EINVAL, f"{meta_path}: '{key}' is "
                                            f"{_JSON_NAMES.get(type(value), type(value).__name__)}"
                                            f", expected {expected}")
    for name, info in dict(metadata.get("instances") or {}).items():
        if not isinstance(info, dict):
            raise OutputError(errno.EINVAL, f"{meta_path}: 'instances.{name}' is "
                                            f"{_JSON_NAMES.get(type(info), 'not an object')}, "
                                            f"expected an object")
    return metadata, []


def _check_header(header: list[str], metadata: dict[str, Any], csv_path: Path) -> None:
    if not header or header[0] != "time":
        raise OutputError(errno.EINVAL, f"{csv_path} is not a results file of this tool (its "
                                        f"first column is not 'time')")
    twice = sorted(n for n, k in Counter(header).items() if k > 1)
    if twice:
        raise _malformed(csv_path, f"the header names {', '.join(map(repr, twice))} more "
                                   f"than once")
    columns = metadata.get("columns")
    if columns is not None and list(columns) != header:
        raise OutputError(errno.EINVAL, f"{csv_path}: its header ({len(header)} columns) is not "
                                        f"the columns metadata.json lists ({len(columns)}); the "
                                        f"files are not of one run")


def _data_lines(text: str, metadata: dict[str, Any], csv_path: Path) -> list[str]:
    """The complete lines of rows.

    A line cut short at the end is dropped only if the run was killed or failed while writing
    (the metadata says "running" or "failed").
    """
    lines = text.split("\n")
    last = lines.pop()                     # "" when the file ends with a line break
    if last and metadata.get("status") not in ("running", "failed"):
        raise _malformed(csv_path, f"its last line is cut short (no line break after "
                                   f"{last[-40:]!r})")
    rows = metadata.get("rows")
    if rows is not None and metadata.get("status") != "running" and rows != len(lines):
        raise _malformed(csv_path, f"it has {len(lines)} complete rows, but metadata.json says "
                                   f"the run wrote {rows}")
    return lines


def read_results(path: str | Path) -> Results:
    """Read a results folder (or its ``results.csv``), exactly as it was written, or refuse.

    A last line cut short is dropped only where the metadata says the run was killed while it
    wrote (status "running") or failed writing (status "failed"); any other malformed file is
    an error. Metadata that is not JSON does not keep the rows from being read
    (:attr:`Results.problems` says why it was left out).

    Parameters
    ----------
    path : str or Path
        The results folder, or its ``results.csv``.

    Returns
    -------
    Results
        The time column and the signals, with the metadata.

    Raises
    ------
    ResultsMissing
        ``path`` does not exist, or the folder has no ``results.csv``.
    OutputError
        The files cannot be read or are not results of this tool: a byte order mark, not
        UTF-8, a header without ``time`` first, a name twice, a row with another number of
        fields than the header or not numbers, a line cut short, rows or columns that are not
        the metadata's, a metadata value of the wrong type.

    Examples
    --------
    A run streamed to a folder reads back as the same numbers it returned in memory:

    >>> import shutil, tempfile
    >>> from orchestration import System, simulate, read_results
    >>> s = System(stop=0.1, base_step=0.01)
    >>> s.add("trajectory", "BiplaneTrajectory")
    >>> folder = tempfile.mkdtemp()
    >>> in_memory = simulate(s.build(backend="inprocess"), out_dir=folder)
    >>> from_disk = read_results(folder)
    >>> from_disk.columns == in_memory.columns
    True
    >>> all((from_disk[c] == in_memory[c]).all() for c in ["time", *in_memory.columns])
    True
    >>> shutil.rmtree(folder)
    """
    path = Path(path)
    if not path.exists():
        raise ResultsMissing(errno.ENOENT, f"{path} does not exist")
    folder = path if path.is_dir() else path.parent
    csv_path = path if not path.is_dir() else folder / CSV_NAME
    if not csv_path.is_file():
        raise ResultsMissing(errno.ENOENT, f"{folder} holds no results ({CSV_NAME} is missing)")
    metadata, problems = _read_metadata(folder / METADATA_NAME)
    try:
        data_bytes = read_regular(csv_path)
    except OSError as e:
        raise OutputError(errno.EIO, f"cannot read {csv_path}: {e}") from None
    if data_bytes.startswith(b"\xef\xbb\xbf"):
        raise _malformed(csv_path, "it starts with a UTF-8 byte order mark (saved by an editor?); "
                                   "this tool writes none")
    try:
        text = data_bytes.decode("utf-8")
    except UnicodeDecodeError as e:
        raise OutputError(errno.EIO, f"cannot read {csv_path}: {e}") from None
    header, start = _parse_header(text, csv_path)
    _check_header(header, metadata, csv_path)
    lines = _data_lines(text[start:], metadata, csv_path)
    n_cols = len(header)
    for i, ln in enumerate(lines):
        if ln.count(",") != n_cols - 1:
            raise _malformed(csv_path, f"line {i + 2} has {len(ln.split(','))} fields, the "
                                       f"header {n_cols}")
    try:      # numpy's C parser: the doubles float() gives, in half the time of float() per field
        data = (np.loadtxt(lines, delimiter=",", dtype=float, ndmin=2, comments=None)
                if lines else np.empty((0, n_cols)))
    except ValueError as e:
        raise OutputError(errno.EINVAL, f"{csv_path}: a row is not numbers: {e}") from None
    signals = {name: data[:, j].copy() for j, name in enumerate(header) if j > 0}
    return Results(time=data[:, 0].copy(), signals=signals, metadata=metadata, path=folder,
                   problems=problems)
