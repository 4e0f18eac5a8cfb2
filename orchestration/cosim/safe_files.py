"""Files in a results folder written without following links, read without blocking.

Everything the tool writes or replaces in a results folder is written to a new file of its own
(``O_CREAT | O_EXCL | O_NOFOLLOW``, a temporary name in the same folder) and renamed into place,
so a symbolic link or a hard link found there is replaced, never written through, and its target
is left as it was. Before that, what is in the file's place is looked at without following it
(``lstat``): a symbolic link, a named pipe, a device, a socket or a folder is refused with an
:class:`~orchestration.cosim.results_folder.OutputError` naming the path. Reading opens with
``O_NONBLOCK`` and reads only regular files, so a named pipe or a device in a file's place is an
error, never a wait.
"""
from __future__ import annotations

import contextlib
import errno
import os
import secrets
import stat
from collections.abc import Iterator
from pathlib import Path
from typing import IO

from .results_folder import OutputError, describe_os_error

_NOFOLLOW = getattr(os, "O_NOFOLLOW", 0)
_NONBLOCK = getattr(os, "O_NONBLOCK", 0)
_CLOEXEC = getattr(os, "O_CLOEXEC", 0)


def kind_of(mode: int) -> str:
    """What a file is, in words.

    Parameters
    ----------
    mode : int
        Its ``st_mode`` (from ``lstat`` or ``fstat``).

    Returns
    -------
    str
        "a symbolic link", "a named pipe", "a character device", ..., "not a regular file".
    """
    kinds = ((stat.S_ISLNK, "a symbolic link"), (stat.S_ISFIFO, "a named pipe"),
             (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
             (stat.S_ISSOCK, "a socket"), (stat.S_ISDIR, "a folder"))
    return next((what for test, what in kinds if test(mode)), "not a regular file")


def not_regular(path: Path, mode: int) -> OutputError:
    """The error of a file in a results folder that is not a regular file.

    Parameters
    ----------
    path : Path
        The file.
    mode : int
        Its ``st_mode``.

    Returns
    -------
    OutputError
        Naming ``path`` and what it is.
    """
    return OutputError(errno.ELOOP if stat.S_ISLNK(mode) else errno.EINVAL,
                       f"refusing to write {path}: it is {kind_of(mode)}, not a regular file "
                       f"(the tool never writes through links or into pipes and devices; "
                       f"remove it, or choose another results folder)")


def check_replaceable(path: str | Path) -> None:
    """Raise unless ``path`` is missing or a regular file (looked at without following it).

    Parameters
    ----------
    path : path
        A file the tool is about to write or replace.

    Raises
    ------
    OutputError
        ``path`` is a symbolic link, a named pipe, a device, a socket or a folder.
    """
    path = Path(path)
    try:
        mode = os.lstat(path).st_mode
    except FileNotFoundError:
        return
    except OSError as e:
        raise OutputError(e.errno, f"cannot write {path}: {describe_os_error(e)}") from None
    if not stat.S_ISREG(mode):
        raise not_regular(path, mode)


def _create_beside(path: Path) -> tuple[int, Path]:
    """A new file beside ``path`` under a temporary name: (its descriptor, its path)."""
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | _NOFOLLOW | _CLOEXEC
    while True:
        tmp = path.with_name(f".{path.name}.{secrets.token_hex(4)}.tmp")
        try:
            return os.open(tmp, flags, 0o666), tmp
        except FileExistsError:
            continue
        except OSError as e:
            raise OutputError(e.errno, f"cannot write {path}: {describe_os_error(e)}") from None


def open_replacing(path: str | Path) -> IO[bytes]:
    """A new, empty file put in the place of ``path`` at once, open for writing.

    Binary and buffered: for a file written as it grows (``results.csv``).

    Parameters
    ----------
    path : path
        The file to replace (missing, or a regular file).

    Returns
    -------
    file object
        The new file, already named ``path``.

    Raises
    ------
    OutputError
        ``path`` is not a regular file (:func:`check_replaceable`), or it cannot be created.
    """
    path = Path(path)
    check_replaceable(path)
    fd, tmp = _create_beside(path)
    try:
        os.replace(tmp, path)
    except OSError as e:
        os.close(fd)
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise OutputError(e.errno, f"cannot write {path}: {describe_os_error(e)}") from None
    return os.fdopen(fd, "wb")


@contextlib.contextmanager
def replacing(path: str | Path) -> Iterator[IO[bytes]]:
    """Write a file whole, then rename it into the place of ``path``.

    Only if the block ends without an exception; else the temporary file is removed and
    ``path`` left as it was.

    Parameters
    ----------
    path : path
        The file to write or replace (missing, or a regular file).

    Returns
    -------
    context manager of a binary file object
        The temporary file to write into.

    Raises
    ------
    OutputError
        ``path`` is not a regular file, or it cannot be written (naming ``path``).
    """
    path = Path(path)
    check_replaceable(path)
    fd, tmp = _create_beside(path)
    try:
        with os.fdopen(fd, "wb") as f:
            yield f
        os.replace(tmp, path)
    except BaseException as e:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        if isinstance(e, OSError) and not isinstance(e, OutputError):
            raise OutputError(e.errno, f"cannot write {path}: {describe_os_error(e)}") from None
        raise


def replace_file(path: str | Path, data: bytes | str) -> None:
    """Write ``data`` (text as UTF-8) as the file ``path``, replacing it atomically.

    Parameters
    ----------
    path : path
        The file to write or replace (missing, or a regular file).
    data : bytes or str
        Its content.

    Raises
    ------
    OutputError
        As :func:`replacing`.
    """
    with replacing(path) as f:
        f.write(data.encode("utf-8") if isinstance(data, str) else data)


def read_regular(path: str | Path) -> bytes:
    """The bytes of the regular file ``path``, never blocking on a pipe or a device.

    Parameters
    ----------
    path : path
        The file to read (a symbolic link to a regular file is followed).

    Returns
    -------
    bytes

    Raises
    ------
    OSError
        ``path`` cannot be opened (``FileNotFoundError`` and the like).
    OutputError
        ``path`` is a named pipe, a device, a socket or a folder.
    """
    path = Path(path)
    fd = os.open(path, os.O_RDONLY | _NONBLOCK | _CLOEXEC)
    try:
        mode = os.fstat(fd).st_mode
        if not stat.S_ISREG(mode):
            raise OutputError(errno.EINVAL, f"cannot read {path}: it is {kind_of(mode)}, not "
                                            f"a regular file")
        chunks = []
        while chunk := os.read(fd, 1 << 20):
            chunks.append(chunk)
        return b"".join(chunks)
    finally:
        os.close(fd)


def open_appending(path: str | Path) -> IO[bytes]:
    """``path`` opened for appending (created if missing), never through a link or a pipe.

    For a record that grows line by line.

    Parameters
    ----------
    path : path
        The file (missing, or a regular file with no other name).

    Returns
    -------
    file object
        Binary, unbuffered writes go to the end.

    Raises
    ------
    OutputError
        ``path`` is a link, not a regular file, or cannot be opened.
    """
    path = Path(path)
    flags = os.O_WRONLY | os.O_APPEND | os.O_CREAT | _NOFOLLOW | _NONBLOCK | _CLOEXEC
    try:
        fd = os.open(path, flags, 0o666)
    except OSError as e:
        if e.errno == errno.ELOOP:
            raise not_regular(path, stat.S_IFLNK) from None
        raise OutputError(e.errno, f"cannot write {path}: {describe_os_error(e)}") from None
    st = os.fstat(fd)
    if not stat.S_ISREG(st.st_mode) or st.st_nlink > 1:
        os.close(fd)
        if stat.S_ISREG(st.st_mode):
            raise OutputError(errno.EINVAL, f"refusing to write {path}: it has another name (a "
                                            f"hard link); remove it")
        raise not_regular(path, st.st_mode)
    return os.fdopen(fd, "ab", buffering=0)
