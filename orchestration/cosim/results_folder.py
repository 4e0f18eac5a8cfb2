"""A results folder: its files' names, the claim of one run on it, the errors of writing it.

One run at a time owns a results folder: :class:`FolderLock` holds an exclusive ``flock`` on the
folder's lock file ``.biplane-cosim.lock`` (which names the run's pid) while the run goes, so a
second run into the same folder is refused (:class:`FolderInUse`); a lock file left by a run that
died is taken over (the kernel released its ``flock``). :func:`previous_results` says what an
earlier run left there (the writer replaces it only when asked, else :class:`ResultsExist`).
Failures to create or write the files are :class:`OutputError` naming the file and the system's
reason (a full disk, a folder under a regular file, ...).
"""
from __future__ import annotations

import datetime
import errno
import json
import os
import stat
from pathlib import Path
from typing import Any

_NOFOLLOW = getattr(os, "O_NOFOLLOW", 0)
_NONBLOCK = getattr(os, "O_NONBLOCK", 0)
_CLOEXEC = getattr(os, "O_CLOEXEC", 0)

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
#: The figures :mod:`orchestration.plots` draws into a results folder (replaced with the results).
FIGURES = ("tracking.png", "attitude.png", "controls.png", "observer.png", "disturbance.png",
           "adaptation.png")


class OutputError(OSError):
    """A results folder or file that cannot be created, claimed or written.

    The message names the path and the reason. ``OutputError(errno, message)``; ``str()`` is the
    message.
    """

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
    """Create folder ``path`` (and its parents) or raise :class:`OutputError` saying why not.

    The message names ``what`` the folder is for.
    """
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
    """An exclusive claim on a results folder.

    ``flock`` on its lock file, held until :meth:`release` (or the process's death).

    Raises
    ------
    FolderInUse
        Another open lock (another run, in this process or another) holds it.
    OutputError
        The lock file cannot be created (the folder is not writable, ...).
    """

    def __init__(self, folder: Path, reserve: int = RESERVE_BYTES):
        self.path = Path(folder) / LOCK_NAME
        self.taken_over: dict[str, Any] | None = None
        while True:
            fd = self._open()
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
        data = head + b" " * reserve
        try:
            written = os.pwrite(fd, data, 0)
        except OSError as e:
            self.release()
            raise OutputError(e.errno, f"cannot write the lock file {self.path}: "
                                       f"{describe_os_error(e)}") from None
        if written < len(data):
            self.release()
            raise OutputError(errno.ENOSPC, f"not enough free space in {self.path.parent}: a "
                                            f"run keeps {-(-reserve // 1024)} KiB for its final "
                                            f"metadata")

    def _open(self) -> int:
        """The lock file opened (created if missing), never through a link or waiting on a pipe.

        Refused unless it is a regular file with no other name (writing it would change the
        file a link or a second hard link points to).
        """
        flags = os.O_RDWR | os.O_CREAT | _NOFOLLOW | _NONBLOCK | _CLOEXEC
        try:
            fd = os.open(self.path, flags, 0o644)
        except OSError as e:
            if e.errno == errno.ELOOP:
                raise OutputError(e.errno, f"refusing to use the lock file {self.path}: it is "
                                           f"a symbolic link (the tool never writes through "
                                           f"links; remove it)") from None
            raise OutputError(e.errno, f"cannot create the lock file {self.path}: "
                                       f"{describe_os_error(e)}") from None
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode) or st.st_nlink > 1:
            os.close(fd)
            what = ("a regular file with another name (a hard link)" if stat.S_ISREG(st.st_mode)
                    else "not a regular file")
            raise OutputError(errno.EINVAL, f"refusing to use the lock file {self.path}: it is "
                                            f"{what}; remove it")
        return fd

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
    """What the lock file of a results folder says about the live run holding it.

    ``{}`` if it says nothing, None if no live run holds it. Only for messages: the writer's
    :class:`FolderLock` is what excludes a second run.
    """
    path = Path(folder) / LOCK_NAME
    try:
        fd = os.open(path, os.O_RDONLY | _NOFOLLOW | _NONBLOCK | _CLOEXEC)
    except OSError:
        return None
    try:
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            return None
        _flock(fd, "shared")
    except OSError:
        return FolderLock._read(fd)
    else:
        _flock(fd, "unlock")
        return None
    finally:
        os.close(fd)


def previous_results(folder: Path) -> dict[str, Any] | None:
    """What an earlier run left in ``folder``, None if nothing.

    Its metadata, or ``{}`` for a bare CSV.
    """
    folder = Path(folder)
    meta, csv = folder / METADATA_NAME, folder / CSV_NAME
    if not (meta.exists() or meta.is_symlink() or csv.exists() or csv.is_symlink()):
        return None
    try:   # not read_text: a named pipe there would block
        fd = os.open(meta, os.O_RDONLY | _NONBLOCK | _CLOEXEC)
    except OSError:
        return {}
    try:
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            return {}
        data = json.loads(os.read(fd, 1 << 24).decode("utf-8"))
        return data if isinstance(data, dict) else {}
    except (OSError, ValueError):
        return {}
    finally:
        os.close(fd)

