"""Writing a results folder: ``results.csv`` streamed row by row and ``metadata.json``.

:class:`ResultsWriter` writes ``results.csv`` (a ``time`` column, then one column per recorded
signal named ``instance.variable``) row by row, flushing to disk periodically and when closed, so
a run that fails part-way keeps every row recorded before the failure. ``metadata.json`` holds the
scenario (file and content), the FMUs (names, GUIDs, versions), step sizes, algorithm, wall time,
steps per second, and the status with the error message if any; it is written when the run starts
(status "running") and again when it ends. It is strict JSON: non-finite numbers are written as
``null`` (:func:`~orchestration.cosim.results.json_safe`). The writer claims the folder for its run
(:class:`~orchestration.cosim.results_folder.FolderLock`) and replaces an earlier run's results
only when asked (``overwrite``).

Speed: given the native library's formatter (``formatter``:
:func:`orchestration.cosim.native_steps.row_formatter`), :meth:`ResultsWriter.write` and
:meth:`ResultsWriter.write_rows` write the lines from C instead (``bp_format_row``,
``bp_format_rows`` of ``orchestration/cosim/native/steps.c``): the same shortest digits (Ryu, which
like dtoa gives the shortest digit string that reads back as the same double, the nearest one
to it, ties to even) in the same layout as ``repr`` (``1e-05``, ``0.0001``, ``1e+16``,
``123.0``, ``-0.0``, ``inf``, ``nan``); tests compare the two byte for byte, and
``docs/performance.md`` ('The native stepping loop') has what each costs. The CSV is opened in
binary mode to take those bytes (the header is UTF-8 as before). Without the formatter (no C
compiler, the native code switched off) ``repr`` writes the same bytes.
"""
from __future__ import annotations

import ctypes
import errno
import json
import os
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .results import csv_header, dumps_strict
from .results_folder import (
    CSV_NAME,
    FIGURES,
    METADATA_NAME,
    RESERVE_BYTES,
    FolderLock,
    OutputError,
    ResultsExist,
    describe_os_error,
    make_folder,
    previous_results,
)
from .safe_files import check_replaceable, open_replacing, replace_file

#: Most bytes of one number in ``results.csv`` and its separator (``-2.2250738585072014e-308,``).
NUMBER_BYTES = 25


def _no_block(path: str, flags: int) -> int:
    """``open``'s opener for reading back a file of the run.

    It never waits on a named pipe put in its place, nor follows a link.
    """
    return os.open(path, flags | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_NOFOLLOW", 0))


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
        ``repr`` writes them (the same bytes, slower: ``docs/performance.md``).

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
        # room for the final metadata on a full disk: the metadata as it starts (the scenario
        # it embeds has no size limit) and as much again for the outcome
        reserve = RESERVE_BYTES + len(dumps_strict(self.metadata).encode("utf-8"))
        self.lock = FolderLock(self.dir, reserve)
        try:
            for name in (CSV_NAME, METADATA_NAME, *FIGURES):
                check_replaceable(self.dir / name)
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
                    if p.is_file():      # a regular file (checked above)
                        p.unlink()
            self.metadata["replaced_earlier_results"] = earlier is not None
            if self.lock.taken_over:
                self.metadata["lock_taken_over"] = self.lock.taken_over
            self._f = open_replacing(self.csv_path)
            self._guard(lambda: self._f.write(csv_header(["time", *columns])), self.csv_path)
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
        """Append rows, as :meth:`write` writes them.

        ``rows[i]`` is (time in s, then the values in column order).
        """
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
        """Flush and close the CSV, write the final metadata and release the folder.

        The final metadata is ``status``, ``error`` and ``extra``.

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
        if problems:
            self.metadata["problems"] = list(problems)
        try:
            self._write_metadata()
        except OutputError:
            self.lock.free_reserve()        # a full disk: the space kept for this moment
            try:
                self._write_metadata()
            except OutputError as e:
                problems.append(str(e))
                problems += self._write_short_metadata(str(e))
        self.lock.release()
        return problems

    def _write_short_metadata(self, why: str) -> list[str]:
        """The final metadata without the bulky parts (the scenario's text, the FMUs' logs).

        For when the whole does not fit on the disk: the status stays true. Returns the
        problems met.
        """
        short = dict(self.metadata, fmu_log={}, problems=[*self.metadata.get("problems", []),
                                                         why])
        short["scenario"] = {k: v for k, v in dict(self.metadata.get("scenario") or {}).items()
                             if k != "content"}
        if isinstance(short.get("failure"), dict):
            short["failure"] = dict(short["failure"], log=short["failure"].get("log", [])[-20:])
        short["shortened"] = "the scenario's content and the FMUs' logs left out: the disk is full"
        try:
            replace_file(self.metadata_path, dumps_strict(short))
        except OutputError as e:
            return [str(e)]
        return [f"{self.metadata_path} was written without the scenario's content and the FMUs' "
                f"logs"]

    def _rows_on_disk(self) -> int:
        """Complete rows in the CSV (after a failed write the buffer's rows are lost)."""
        try:
            with open(self.csv_path, "rb", opener=_no_block) as f:
                lines = sum(chunk.count(b"\n") for chunk in iter(lambda: f.read(1 << 20), b""))
        except OSError:
            return 0
        return max(0, lines - 1)

    def _write_metadata(self) -> None:
        replace_file(self.metadata_path, dumps_strict(self.metadata))



def add_to_metadata(out_dir: str | Path, entries: dict[str, Any]) -> None:
    """Add ``entries`` to the ``metadata.json`` of a finished run (under the folder's lock).

    Parameters
    ----------
    out_dir : path
        The results folder.
    entries : dict
        Top-level keys to set (strict JSON, :func:`~orchestration.cosim.results.json_safe`).

    Raises
    ------
    FolderInUse
        Another run holds the folder now.
    OutputError
        ``metadata.json`` cannot be read or written.
    """
    folder = Path(out_dir)
    path = folder / METADATA_NAME
    lock = FolderLock(folder)
    try:
        try:
            metadata = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError) as e:
            raise OutputError(errno.EIO, f"cannot read {path}: {e}") from None
        metadata.update(entries)
        tmp = path.with_suffix(".json.tmp")
        try:
            tmp.write_text(dumps_strict(metadata), encoding="utf-8")
            tmp.replace(path)
        except OSError as e:
            tmp.unlink(missing_ok=True)
            raise OutputError(e.errno, f"cannot write {path}: {describe_os_error(e)}") from None
    finally:
        lock.release()
