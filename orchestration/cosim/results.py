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
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .names import suggest
from .results_folder import CSV_NAME, METADATA_NAME, OutputError, ResultsMissing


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
    """

    time: np.ndarray
    signals: dict[str, np.ndarray]
    metadata: dict[str, Any] = field(default_factory=dict)
    path: Path | None = None
    summary: Any = None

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


def read_results(path: str | Path) -> Results:
    """Read a results folder (or its ``results.csv``).

    A last line cut short by a crash is ignored; everything before it is returned.

    Raises
    ------
    ResultsMissing
        ``path`` does not exist, or the folder has no ``results.csv``.
    OutputError
        The files cannot be read or are not results of this tool.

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
    meta_path = folder / METADATA_NAME
    try:
        metadata = json.loads(meta_path.read_text(encoding="utf-8")) if meta_path.is_file() else {}
    except (OSError, ValueError) as e:
        raise OutputError(errno.EINVAL, f"cannot read {meta_path}: {e}") from None
    if not isinstance(metadata, dict):
        metadata = {}
    try:
        with open(csv_path, encoding="utf-8") as f:
            header = f.readline().rstrip("\n").split(",")
            text = f.read()
    except (OSError, UnicodeDecodeError) as e:
        raise OutputError(errno.EIO, f"cannot read {csv_path}: {e}") from None
    if not header or header[0] != "time":
        raise OutputError(errno.EINVAL, f"{csv_path} is not a results file of this tool (its "
                                        f"first column is not 'time')")
    lines = text.split("\n")
    if lines and lines[-1] == "":
        lines.pop()
    elif lines:
        lines.pop()                   # no newline at the end: cut short
    n_cols = len(header)
    rows = [ln.split(",") for ln in lines]
    rows = [r for r in rows if len(r) == n_cols]
    try:
        data = np.array(rows, dtype=float).reshape(len(rows), n_cols)
    except ValueError as e:
        raise OutputError(errno.EINVAL, f"{csv_path}: a row is not numbers: {e}") from None
    signals = {name: data[:, j].copy() for j, name in enumerate(header) if j > 0}
    return Results(time=data[:, 0].copy(), signals=signals, metadata=metadata, path=folder)

