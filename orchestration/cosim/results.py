"""Results of a run: signals streamed to CSV while the run goes, and a metadata JSON.

:class:`ResultsWriter` writes ``results.csv`` (a ``time`` column, then one column per recorded
signal named ``instance.variable``) row by row, flushing to disk periodically and when closed, so
a run that fails part-way keeps every row recorded before the failure. ``metadata.json`` holds the
scenario (file and content), the FMUs (names, GUIDs, versions), step sizes, algorithm, wall time,
steps per second, and the status with the error message if any; it is written when the run starts
(status "running") and again when it ends. It is strict JSON: non-finite numbers are written as
``null`` (:func:`json_safe`).

One run at a time owns a results folder: the writer holds an exclusive ``flock`` on the folder's
lock file ``.biplane-cosim.lock`` (which names the run's pid) while the run goes, so a second run
into the same folder is refused (:class:`FolderInUse`); a lock file left by a run that died is
taken over (the kernel released its ``flock``). A folder holding the results of an earlier run is
only replaced when asked (``overwrite=True``), else :class:`ResultsExist` is raised before
anything is written. Failures to create or write the files are :class:`OutputError` naming the
file and the system's reason (a full disk, a folder under a regular file, ...).

:func:`read_results` reads both back: time and signals as numpy arrays.

Speed (issue 11): ``repr`` of a float (Python's dtoa, shortest round-trip digits) costs some
7,000 instructions, about 400,000 for a row of the default scenario's 55 numbers, 8 % of a base
step. Given the native library's formatter (``formatter``, which the master passes:
:func:`orchestration.cosim.native_steps.row_formatter`), :meth:`ResultsWriter.write` and
:meth:`ResultsWriter.write_rows` write the lines from C instead (``bp_format_row``,
``bp_format_rows`` of ``orchestration/cosim/native/steps.c``): the same shortest digits (Ryu, which
like dtoa gives the shortest digit string that reads back as the same double, the nearest one
to it, ties to even) in the same layout as ``repr`` (``1e-05``, ``0.0001``, ``1e+16``,
``123.0``, ``-0.0``, ``inf``, ``nan``), about 8 times cheaper; tests compare the two byte for
byte. The CSV is opened in binary mode to take those bytes (the header is UTF-8 as before).
Without the formatter (no C compiler, the native code switched off) ``repr`` writes the same
bytes.

The metadata's ``"statistics"`` (written by the master when the run ends) describe the stepping
loop: its wall and CPU time, and per instance its steps and calls and, when the calls were timed
(``biplane-cosim run --stats``), the time in its ``fmi2SetReal``, ``fmi2DoStep`` and
``fmi2GetReal`` and their share of the loop, and the master's own time (the loop minus the
instances' calls: gathering inputs, NaN checks, recording). :func:`format_statistics` prints
them as a table, :func:`describe_results` a whole results folder (``biplane-cosim inspect
DIR``).
"""
from __future__ import annotations

import ctypes
import datetime
import errno
import json
import math
import os
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .names import suggest

try:
    import fcntl
except ImportError:          # Windows: the lock file names the run, but excludes nothing
    fcntl = None  # type: ignore[assignment]

CSV_NAME = "results.csv"
METADATA_NAME = "metadata.json"
LOCK_NAME = ".biplane-cosim.lock"
#: Bytes the lock file reserves on disk while a run goes: freed to write the final metadata when
#: the disk fills up.
RESERVE_BYTES = 128 * 1024
#: Most bytes of one number in ``results.csv`` and its separator (``-2.2250738585072014e-308,``).
NUMBER_BYTES = 25
#: The figures :mod:`orchestration.plots` draws into a results folder (replaced with the results).
FIGURES = ("tracking.png", "attitude.png", "controls.png", "observer.png", "disturbance.png",
           "adaptation.png")


class OutputError(OSError):
    """A results folder or file that cannot be created, claimed or written (the message names
    the path and the reason). ``OutputError(errno, message)``; ``str()`` is the message."""

    def __str__(self) -> str:
        return self.strerror if self.strerror else super().__str__()


class FolderInUse(OutputError):
    """Another live run holds the results folder."""


class ResultsExist(OutputError):
    """The folder holds an earlier run's results and ``overwrite`` was not given."""


class ResultsMissing(OutputError):
    """No results where results were expected (a missing folder, no ``results.csv``)."""


def describe_os_error(e: OSError) -> str:
    """``"No space left on device"`` and the like: the system's reason without the errno."""
    return e.strerror or str(e)


def make_folder(path: Path, what: str) -> None:
    """Create folder ``path`` (and its parents) or raise :class:`OutputError` saying why not,
    naming ``what`` it is for."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise OutputError(errno.ENOTDIR, f"cannot use {path} as {what}: it is a file, not a folder")
    try:
        path.mkdir(parents=True, exist_ok=True)
    except NotADirectoryError:
        parent = next((p for p in path.parents if p.exists()), None)
        raise OutputError(errno.ENOTDIR, f"cannot create {what} {path}: {parent} is a file, not "
                                         f"a folder") from None
    except OSError as e:
        raise OutputError(e.errno, f"cannot create {what} {path}: "
                                   f"{describe_os_error(e)}") from None


def json_safe(obj: Any) -> Any:
    """``obj`` with every non-finite float replaced by None, tuples as lists, numpy scalars and
    arrays as Python numbers and lists, and anything else unknown as its ``str``: what
    ``json.dumps(..., allow_nan=False)`` accepts."""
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


def _process_start(pid: int) -> str | None:
    """The start time of process ``pid`` (clock ticks since boot, /proc), None if unknown."""
    try:
        with open(f"/proc/{pid}/stat", encoding="ascii", errors="replace") as f:
            return f.read().rsplit(")", 1)[1].split()[19]
    except (OSError, IndexError):
        return None



def _flock(fd: int, how: str) -> None:
    """``flock(2)`` without blocking, where it exists (POSIX)."""
    if fcntl is not None:
        fcntl.flock(fd, {"exclusive": fcntl.LOCK_EX | fcntl.LOCK_NB,
                         "shared": fcntl.LOCK_SH | fcntl.LOCK_NB, "unlock": fcntl.LOCK_UN}[how])

class FolderLock:
    """An exclusive claim on a results folder: ``flock`` on its lock file, held until
    :meth:`release` (or the process's death).

    Raises
    ------
    FolderInUse
        Another open lock (another run, in this process or another) holds it.
    OutputError
        The lock file cannot be created (the folder is not writable, ...).
    """

    def __init__(self, folder: Path):
        self.path = Path(folder) / LOCK_NAME
        self.taken_over: dict[str, Any] | None = None
        while True:
            try:
                fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
            except OSError as e:
                raise OutputError(e.errno, f"cannot create the lock file {self.path}: "
                                           f"{describe_os_error(e)}") from None
            try:
                _flock(fd, "exclusive")
            except OSError as e:
                holder = self._read(fd)
                os.close(fd)
                if e.errno in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                    who = (f"pid {holder.get('pid')}, started {holder.get('started')}"
                           if holder else "another process")
                    raise FolderInUse(errno.EBUSY,
                                      f"{self.path.parent} is in use by another run ({who}); "
                                      f"wait for it to end or choose another --out") from None
                raise OutputError(e.errno, f"cannot lock {self.path}: "
                                           f"{describe_os_error(e)}") from None
            try:   # the file may have been removed by its releasing holder meanwhile: retry
                same = os.fstat(fd).st_ino == os.stat(self.path).st_ino
            except FileNotFoundError:
                same = False
            if same:
                break
            os.close(fd)
        self.fd: int | None = fd
        previous = self._read(fd)
        if previous:
            self.taken_over = previous   # a lock file whose holder died (its flock is gone)
        pid = os.getpid()
        info = {"pid": pid, "process_start": _process_start(pid),
                "started": datetime.datetime.now().astimezone().isoformat(timespec="seconds")}
        os.ftruncate(fd, 0)
        head = (json.dumps(info) + "\n").encode("ascii")
        self._head = len(head)
        data = head + b" " * RESERVE_BYTES
        try:
            written = os.pwrite(fd, data, 0)
        except OSError as e:
            self.release()
            raise OutputError(e.errno, f"cannot write the lock file {self.path}: "
                                       f"{describe_os_error(e)}") from None
        if written < len(data):
            self.release()
            raise OutputError(errno.ENOSPC, f"not enough free space in {self.path.parent}: a "
                                            f"run keeps {RESERVE_BYTES // 1024} KiB for its final "
                                            f"metadata")

    def free_reserve(self) -> None:
        """Give the reserved disk space back (to write the final metadata on a full disk)."""
        if self.fd is not None:
            os.ftruncate(self.fd, self._head)

    @staticmethod
    def _read(fd: int) -> dict[str, Any]:
        try:
            data = json.loads(os.pread(fd, 4096, 0).decode("utf-8", "replace") or "{}")
            return data if isinstance(data, dict) else {}
        except (OSError, ValueError):
            return {}

    def release(self) -> None:
        """Remove the lock file and release the claim (idempotent)."""
        if self.fd is None:
            return
        try:
            os.unlink(self.path)
        except OSError:
            pass
        os.close(self.fd)
        self.fd = None


def folder_holder(folder: Path) -> dict[str, Any] | None:
    """What the lock file of a results folder says about the live run holding it (``{}`` if it
    says nothing), None if no live run holds it. Only for messages: the writer's
    :class:`FolderLock` is what excludes a second run."""
    path = Path(folder) / LOCK_NAME
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return None
    try:
        _flock(fd, "shared")
    except OSError:
        return FolderLock._read(fd)
    else:
        _flock(fd, "unlock")
        return None
    finally:
        os.close(fd)


def previous_results(folder: Path) -> dict[str, Any] | None:
    """What an earlier run left in ``folder`` (its metadata, or ``{}`` for a bare CSV), None if
    nothing."""
    folder = Path(folder)
    meta, csv = folder / METADATA_NAME, folder / CSV_NAME
    if not (meta.exists() or meta.is_symlink() or csv.exists() or csv.is_symlink()):
        return None
    try:
        data = json.loads(meta.read_text(encoding="utf-8"))
        return data if isinstance(data, dict) else {}
    except (OSError, ValueError):
        return {}


class ResultsWriter:
    """Stream rows to ``out_dir/results.csv`` and keep ``out_dir/metadata.json`` up to date.

    Parameters
    ----------
    out_dir : path
        Created if missing, and claimed for this run (:class:`FolderLock`).
    columns : sequence of str
        Signal names (the ``time`` column comes first and is added here).
    metadata : dict
        Written now, with ``status = "running"``; :meth:`close` adds the outcome.
    flush_seconds : float
        Longest wall time between two flushes to disk.
    overwrite : bool
        Replace the results of an earlier run in the folder (its CSV, metadata and
        :data:`FIGURES`); if False such a folder raises :class:`ResultsExist`.
    formatter : (format_row, format_rows), optional
        C functions writing the lines, each number as ``repr`` writes it
        (:func:`orchestration.cosim.native_steps.row_formatter`, which the master passes); None:
        ``repr`` writes them (the same bytes, about 10 times the instructions).

    Raises
    ------
    FolderInUse, ResultsExist, OutputError
        Before anything is written.
    """

    def __init__(self, out_dir: str | Path, columns: Sequence[str], metadata: dict[str, Any],
                 flush_seconds: float = 1.0, overwrite: bool = True,
                 formatter: tuple[Any, Any] | None = None):
        self.dir = Path(out_dir)
        self.csv_path = self.dir / CSV_NAME
        self.metadata_path = self.dir / METADATA_NAME
        self.metadata = dict(metadata, status="running", columns=["time", *columns])
        self.rows = 0
        self.flush_seconds = flush_seconds
        self.write_error: OutputError | None = None
        self._last_flush = time.monotonic()
        self._format: Any = None
        self._format_rows: Any = None
        if formatter is not None:
            self._format, self._format_rows = formatter
        self._row: np.ndarray | None = None
        self._held: np.ndarray | None = None
        self._block_buffer = ctypes.create_string_buffer(0)
        self._block = memoryview(self._block_buffer).cast("B")
        self._row_address = self._n = 0
        self._buffer = ctypes.create_string_buffer(NUMBER_BYTES * (len(columns) + 1))
        self._text = memoryview(self._buffer).cast("B")
        self._text_address = ctypes.addressof(self._buffer)
        make_folder(self.dir, "the results folder")
        self.lock = FolderLock(self.dir)
        try:
            earlier = previous_results(self.dir)
            if earlier is not None and not overwrite:
                what = (f" (status {earlier.get('status')}, started {earlier.get('started')})"
                        if earlier.get("status") else "")
                raise ResultsExist(errno.EEXIST,
                                   f"{self.dir} holds the results of an earlier run{what}; pass "
                                   f"--overwrite to replace them, or choose another --out")
            if earlier is not None:     # the CSV is truncated and the metadata replaced below
                for name in FIGURES:
                    p = self.dir / name
                    if p.is_file() or p.is_symlink():
                        p.unlink()
            self.metadata["replaced_earlier_results"] = earlier is not None
            if self.lock.taken_over:
                self.metadata["lock_taken_over"] = self.lock.taken_over
            self._f = self._guard(lambda: open(self.csv_path, "wb"), self.csv_path)
            self._guard(lambda: self._f.write((",".join(["time", *columns]) + "\n")
                                              .encode("utf-8")), self.csv_path)
            self._guard(self._f.flush, self.csv_path)
            self._write_metadata()
        except BaseException:
            f = getattr(self, "_f", None)
            if f is not None:
                try:
                    f.close()
                except OSError:
                    pass
            self.lock.release()
            raise

    @staticmethod
    def _guard(call: Any, path: Path) -> Any:
        """``call()``, its OSError turned into an :class:`OutputError` naming ``path``."""
        try:
            return call()
        except OSError as e:
            raise OutputError(e.errno, f"cannot write {path}: {describe_os_error(e)}") from None

    def write(self, t: float, row: np.ndarray) -> None:
        """Append one row (time ``t`` in s, then the values in column order)."""
        try:
            if self._format is not None:
                if row is not self._row:
                    self._bind(row)
                self._f.write(self._text[:self._format(t, self._row_address, self._n,
                                                       self._text_address)])
            else:
                self._f.write((repr(t) + "," + ",".join(map(repr, row.tolist())) + "\n")
                              .encode("ascii"))
        except OSError as e:
            raise self._failed(e) from None
        self.rows += 1

    def write_rows(self, rows: np.ndarray) -> None:
        """Append rows: ``rows[i]`` is (time in s, then the values in column order), as
        :meth:`write` writes them."""
        rows = np.ascontiguousarray(rows, dtype=np.float64)
        try:
            if self._format is not None and rows.size:
                n_rows, n_cols = rows.shape
                if len(self._block) < NUMBER_BYTES * rows.size:
                    self._block_buffer = ctypes.create_string_buffer(NUMBER_BYTES * rows.size)
                    self._block = memoryview(self._block_buffer).cast("B")
                end = self._format_rows(rows.ctypes.data, n_rows, n_cols,
                                        ctypes.addressof(self._block_buffer))
                self._f.write(self._block[:end])
            else:
                for r in rows.tolist():
                    self._f.write((",".join(map(repr, r)) + "\n").encode("ascii"))
        except OSError as e:
            raise self._failed(e) from None
        self.rows += len(rows)

    def _bind(self, row: np.ndarray) -> None:
        """Let :meth:`write` format ``row`` (held, so its address stays valid) from C."""
        if not (isinstance(row, np.ndarray) and row.dtype == np.float64 and row.ndim == 1
                and row.flags.c_contiguous):
            row = np.ascontiguousarray(row, dtype=np.float64).reshape(-1)
            self._row = None          # a copy: made again at the next call
        else:
            self._row = row
        self._row_address, self._n = row.ctypes.data, len(row)
        self._held = row
        if len(self._text) < NUMBER_BYTES * (len(row) + 1):
            self._buffer = ctypes.create_string_buffer(NUMBER_BYTES * (len(row) + 1))
            self._text = memoryview(self._buffer).cast("B")
            self._text_address = ctypes.addressof(self._buffer)

    def _failed(self, e: OSError) -> OutputError:
        self.write_error = OutputError(e.errno, f"cannot write {self.csv_path}: "
                                                f"{describe_os_error(e)}")
        return self.write_error

    def flush(self, force: bool = False) -> None:
        """Write buffered rows to disk (at most every ``flush_seconds`` unless ``force``)."""
        now = time.monotonic()
        if force or now - self._last_flush >= self.flush_seconds:
            try:
                self._f.flush()
            except OSError as e:
                raise self._failed(e) from None
            self._last_flush = now

    def close(self, status: str, error: str | None = None, **extra: Any) -> list[str]:
        """Flush and close the CSV, write the final metadata (``status``, ``error``, ``extra``)
        and release the folder.

        Never raises: returns the problems met (a full disk, ...), one text each.
        """
        problems = []
        if not self._f.closed:
            try:
                self._f.flush()
            except OSError as e:
                if self.write_error is None:
                    problems.append(str(self._failed(e)))
            try:
                self._f.close()
            except OSError:
                pass   # the buffer that could not be flushed above
        rows = self.rows if self.write_error is None else self._rows_on_disk()
        self.metadata.update(extra, status=status, error=error, rows=rows)
        try:
            self._write_metadata()
        except OutputError:
            self.lock.free_reserve()        # a full disk: the space kept for this moment
            try:
                self._write_metadata()
            except OutputError as e:
                problems.append(str(e))
        self.lock.release()
        return problems

    def _rows_on_disk(self) -> int:
        """Complete rows in the CSV (after a failed write the buffer's rows are lost)."""
        try:
            with open(self.csv_path, "rb") as f:
                lines = sum(chunk.count(b"\n") for chunk in iter(lambda: f.read(1 << 20), b""))
        except OSError:
            return 0
        return max(0, lines - 1)

    def _write_metadata(self) -> None:
        tmp = self.metadata_path.with_suffix(".json.tmp")
        try:
            tmp.write_text(dumps_strict(self.metadata), encoding="utf-8")
            tmp.replace(self.metadata_path)
        except OSError as e:
            try:
                tmp.unlink()
            except OSError:
                pass
            raise OutputError(e.errno, f"cannot write {self.metadata_path}: "
                                       f"{describe_os_error(e)}") from None


class MemoryRecorder:
    """Recorded rows kept in memory: one float64 array preallocated for ``rows`` rows.

    The master calls :meth:`write` as it calls :meth:`ResultsWriter.write`; :meth:`results`
    gives the rows written so far (all of them, or those before a failure) as :class:`Results`.

    Parameters
    ----------
    columns : sequence of str
        Signal names (without ``time``).
    rows : int
        Rows to preallocate: ``1 + n_steps // recording_ratio`` for a whole run.
    """

    def __init__(self, columns: Sequence[str], rows: int):
        self.columns = list(columns)
        self.time = np.empty(rows)
        self.data = np.empty((rows, len(self.columns)))
        self.rows = 0

    def write(self, t: float, row: np.ndarray) -> None:
        """Store one row (time ``t`` in s, then the values in column order)."""
        i = self.rows
        if i == len(self.time):         # more rows than planned (never in a run): grow
            self.time = np.resize(self.time, 2 * i + 1)
            self.data = np.resize(self.data, (2 * i + 1, len(self.columns)))
        self.time[i] = t
        self.data[i] = row
        self.rows = i + 1

    def write_rows(self, rows: np.ndarray) -> None:
        """Store rows: ``rows[i]`` is (time in s, then the values in column order)."""
        i, k = self.rows, len(rows)
        while i + k > len(self.time):   # more rows than planned (never in a run): grow
            self.time = np.resize(self.time, 2 * len(self.time) + 1)
            self.data = np.resize(self.data, (len(self.time), len(self.columns)))
        self.time[i:i + k] = rows[:, 0]
        self.data[i:i + k] = rows[:, 1:]
        self.rows = i + k

    def results(self, metadata: dict[str, Any] | None = None, path: Path | None = None,
                summary: Any = None) -> Results:
        """The rows written so far as :class:`Results` (each signal a column view)."""
        n = self.rows
        data = self.data[:n]
        signals = {name: data[:, j] for j, name in enumerate(self.columns)}
        return Results(time=self.time[:n], signals=signals, metadata=dict(metadata or {}),
                       path=path, summary=summary)


@dataclass
class Results:
    """Recorded signals of one run, from :func:`orchestration.api.simulate` (in memory) or
    :func:`read_results` (a results folder): the same values either way.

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


def _num(x: Any, fmt: str, none: str = "-") -> str:
    return format(x, fmt) if isinstance(x, (int, float)) and not isinstance(x, bool) \
        and math.isfinite(x) else none


def format_statistics(stats: dict[str, Any], models: dict[str, str] | None = None) -> str:
    """The run statistics of ``metadata.json`` (``"statistics"``) as a text table: a line on
    the loop, then per instance its steps, the mean time per call of ``fmi2SetReal``,
    ``fmi2DoStep`` and ``fmi2GetReal`` (us), their total (s) and share of the loop, then the
    master's own time and share; ``models``: model name by instance, shown beside it."""
    models = models or {}
    steps, loop = stats.get("steps"), stats.get("loop_time_s")
    timed = bool(stats.get("timed_calls"))
    head = f"stepping loop: {_num(steps, 'd')} base steps in {_num(loop, '.3f')} s"
    if isinstance(steps, int) and steps > 0 and isinstance(loop, (int, float)) and loop > 0:
        head += f" ({steps / loop:,.0f} steps/s, {1e6 * loop / steps:.1f} us per base step)"
    cpu = stats.get("loop_cpu_s")
    if cpu is not None:
        head += f", CPU {_num(cpu, '.3f')} s"
    insts: dict[str, Any] = stats.get("instances") or {}
    if not isinstance(insts, dict):
        insts = {}
    names = [f"{n} ({models[n]})" if models.get(n) else n for n in insts]
    width = max([len("master (loop minus the instances)"), *map(len, names)])
    lines = [head, f"  {'instance':<{width}}  {'steps':>8}  {'set us':>8}  {'step us':>8}  "
                   f"{'get us':>8}  {'total s':>8}  {'share':>7}"]
    for label, row in zip(names, insts.values()):
        row = row if isinstance(row, dict) else {}
        calls, times = row.get("calls") or {}, row.get("time_s") or {}
        per = []
        for kind in ("set_inputs", "do_step", "get_outputs"):
            n, t = calls.get(kind), times.get(kind)
            per.append(_num(1e6 * t / n, ".2f") if n and isinstance(t, (int, float)) else "-")
        share = row.get("share")
        lines.append(f"  {label:<{width}}  {_num(row.get('steps'), 'd'):>8}  {per[0]:>8}  "
                     f"{per[1]:>8}  {per[2]:>8}  {_num(times.get('total'), '.3f'):>8}  "
                     f"{_num(100 * share if share is not None else None, '.1f') + ' %':>7}")
    master = stats.get("master")
    if timed and master:
        share = master.get("share")
        lines.append(f"  {'master (loop minus the instances)':<{width}}  {'':>8}  {'':>8}  "
                     f"{'':>8}  {'':>8}  {_num(master.get('time_s'), '.3f'):>8}  "
                     f"{_num(100 * share if share is not None else None, '.1f') + ' %':>7}")
        rec = master.get("recording_time_s")
        if rec is not None and isinstance(loop, (int, float)) and loop > 0:
            lines.append(f"  {'  of which recording':<{width}}  {'':>8}  {'':>8}  {'':>8}  "
                         f"{'':>8}  {_num(rec, '.3f'):>8}  {_num(100 * rec / loop, '.1f'):>5} %")
        own = master.get("time_s")
        if isinstance(steps, int) and steps > 0 and isinstance(own, (int, float)):
            lines.append(f"  the master's own time: {1e6 * own / steps:.2f} us per base step"
                         + (f" ({1e6 * rec / steps:.2f} us recording)"
                            if isinstance(rec, (int, float)) else ""))
    else:
        lines.append("  (calls not timed: run with --stats for the time of each call)")
    return "\n".join(lines)


def describe_results(path: str | Path) -> str:
    """What a results folder holds, from its ``metadata.json``: the scenario, status, timing,
    the instances and the run statistics (``biplane-cosim inspect DIR``).

    Raises
    ------
    ResultsMissing
        No ``metadata.json`` in the folder.
    OutputError
        It cannot be read or is not JSON.
    """
    folder = Path(path)
    meta_path = folder / METADATA_NAME if folder.is_dir() else folder
    folder = meta_path.parent
    if not meta_path.is_file():
        raise ResultsMissing(errno.ENOENT, f"{folder} holds no results ({METADATA_NAME} is "
                                           f"missing)")
    try:
        meta = json.loads(meta_path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as e:
        raise OutputError(errno.EINVAL, f"cannot read {meta_path}: {e}") from None
    if not isinstance(meta, dict):
        raise OutputError(errno.EINVAL, f"{meta_path} is not the metadata of a run")
    def part(key: str, kind: type) -> Any:
        value = meta.get(key)
        return value if isinstance(value, kind) else kind()

    scenario = part("scenario", dict)
    lines = [f"{folder}  (results of a run: {METADATA_NAME})"]
    if scenario.get("title") or scenario.get("file"):
        lines.append(f"  {scenario.get('title') or '-'}  (scenario {scenario.get('file') or '-'})")
    lines.append(f"  status {meta.get('status')}; backend {meta.get('backend')}, "
                 f"{meta.get('algorithm')}; {meta.get('start')} s to {meta.get('stop')} s, base "
                 f"step {meta.get('base_step')} s ({meta.get('n_steps')} steps)")
    done = f"  started {meta.get('started')}"
    if meta.get("wall_time_s") is not None:
        done += (f", wall time {_num(meta.get('wall_time_s'), '.2f')} s; "
                 f"{meta.get('steps_done')} base steps done in "
                 f"{_num(meta.get('loop_time_s'), '.2f')} s "
                 f"({_num(meta.get('steps_per_second'), ',.0f')} steps/s)")
    if meta.get("rows") is not None:
        done += f"; {meta.get('rows')} rows in {CSV_NAME}"
    lines.append(done)
    if meta.get("error"):
        lines.append("  error: " + str(meta["error"]).split("\n")[0])
    instances = part("instances", dict)
    if instances:
        lines.append("\ninstances (in stepping order: "
                     + " -> ".join(map(str, part("order", list))) + "):")
        width = max(map(len, instances))
        for name, info in instances.items():
            info = info if isinstance(info, dict) else {}
            lines.append(f"  {name:<{width}}  {info.get('model') or '-'}, step "
                         f"{info.get('step')} s, {info.get('fmu') or '(in-process)'}")
    stats = meta.get("statistics")
    lines.append("")
    if isinstance(stats, dict):
        models = {n: str(i["model"]) for n, i in instances.items()
                  if isinstance(i, dict) and i.get("model")}
        lines.append(format_statistics(stats, models))
    else:
        lines.append("no run statistics (the run ended before stepping, or was made by a "
                     "version without them)")
    return "\n".join(lines)
