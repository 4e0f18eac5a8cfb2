"""Bounded extraction of ZIP archives (SSP files and FMUs), and what a process allows of them.

An archive from elsewhere may hold a member that decompresses to gigabytes (a 5 MB file can) or
millions of entries. Every extraction here is limited: the members extracted from one archive
may hold at most :attr:`ArchivePolicy.max_bytes` bytes uncompressed in all, and an archive may
have at most :attr:`ArchivePolicy.max_entries` entries; a member over the limit is refused
before anything is written, naming the archive, the member, the limit and how to raise it
(``--max-extract`` and ``--max-entries`` on the command line, :func:`set_policy` from Python).
A write that fails (a full or small ``TMPDIR``) raises :class:`ExtractionError`, an ``OSError``
(exit status 1 on the command line).

The policy is the process's (:func:`policy`, :func:`set_policy`): it also says whether an SSP
archive may name files outside itself (:attr:`ArchivePolicy.allow_outside`, ``file:`` URIs to
absolute paths; refused by default).
"""
from __future__ import annotations

import dataclasses
import re
import shutil
import zipfile
from pathlib import Path

#: Default most bytes extracted (uncompressed) from one archive: 512 MiB.
DEFAULT_MAX_BYTES = 512 * 1024 * 1024
#: Default most entries one archive may have.
DEFAULT_MAX_ENTRIES = 10_000

_UNITS = {"": 1, "K": 1024, "M": 1024 ** 2, "G": 1024 ** 3, "T": 1024 ** 4}


class ArchiveLimitError(ValueError):
    """An archive, or a member of it, over the extraction limits."""


class ExtractionError(OSError):
    """Writing an extracted member failed (no space left, a read-only folder, ...)."""


@dataclasses.dataclass(frozen=True)
class ArchivePolicy:
    """What this process extracts from archives and lets an SSP archive name.

    Parameters
    ----------
    max_bytes : int
        Most bytes (uncompressed) extracted from one archive.
    max_entries : int
        Most entries an archive may have.
    allow_outside : bool
        Whether an SSP archive's ``source`` may name a file outside the archive.
    """

    max_bytes: int = DEFAULT_MAX_BYTES
    max_entries: int = DEFAULT_MAX_ENTRIES
    allow_outside: bool = False


_policy = ArchivePolicy()


def policy() -> ArchivePolicy:
    """The process's archive policy.

    Returns
    -------
    ArchivePolicy
    """
    return _policy


def set_policy(new: ArchivePolicy) -> ArchivePolicy:
    """Make ``new`` the process's archive policy.

    Parameters
    ----------
    new : ArchivePolicy

    Returns
    -------
    ArchivePolicy
        The policy before.
    """
    global _policy
    old, _policy = _policy, new
    return old


def parse_size(text: str) -> int:
    """A size in bytes from ``"512M"``, ``"2G"``, ``"1000000"`` (binary units K, M, G, T).

    Parameters
    ----------
    text : str

    Returns
    -------
    int

    Raises
    ------
    ValueError
        If it is not a size.
    """
    m = re.fullmatch(r"\s*(\d+(?:\.\d+)?)\s*([KMGT]?)i?B?\s*", text, re.IGNORECASE)
    if m is None:
        raise ValueError(f"{text!r} is not a size (a number of bytes, or with K, M, G or T)")
    return int(float(m.group(1)) * _UNITS[m.group(2).upper()])


def size_text(n: int) -> str:
    """``n`` bytes as a short text: ``"512 MiB"``, ``"1.0 GiB"``, ``"300 bytes"``."""
    for unit, factor in (("GiB", 1024 ** 3), ("MiB", 1024 ** 2), ("KiB", 1024)):
        if n >= factor:
            value = n / factor
            return f"{value:.0f} {unit}" if value == int(value) else f"{value:.1f} {unit}"
    return f"{n} bytes"


class Extractor:
    """Members of one archive extracted on demand into a folder, within the limits.

    Parameters
    ----------
    archive : Path
        The ZIP file.
    dest : Path
        The folder the members go into (kept inside it).
    limits : ArchivePolicy, optional
        The limits (default: the process's :func:`policy`).

    Raises
    ------
    ArchiveLimitError
        If the archive has more entries than the limit.
    """

    def __init__(self, archive: Path, dest: Path, limits: ArchivePolicy | None = None):
        self.archive = Path(archive)
        self.dest = Path(dest)
        self.limits = limits or policy()
        with zipfile.ZipFile(self.archive) as zf:
            infos = zf.infolist()
        if len(infos) > self.limits.max_entries:
            raise ArchiveLimitError(
                f"{self.archive}: {len(infos)} entries, more than the limit of "
                f"{self.limits.max_entries} entries an archive may have (--max-entries N "
                f"raises it)")
        self.members = {i.filename: i for i in infos}
        #: names given to more than one entry -> their entries' positions (1-based) and sizes
        self.duplicates: dict[str, list[tuple[int, int]]] = {}
        if len(self.members) < len(infos):
            for n, i in enumerate(infos, start=1):
                self.duplicates.setdefault(i.filename, []).append((n, i.file_size))
            self.duplicates = {k: v for k, v in self.duplicates.items() if len(v) > 1}
        #: bytes extracted so far
        self.written = 0
        self.extracted: dict[str, Path] = {}

    def twice(self, member: str) -> str | None:
        """Why ``member`` cannot be read (more than one entry has its name), or None.

        Parameters
        ----------
        member : str
            A name in the archive.

        Returns
        -------
        str or None
            ``"2 entries are named M (entry 1, 210 bytes; entry 7, 96 bytes): which one is
            meant is ambiguous; remove all but one"``, or None if one entry has the name.
        """
        entries = self.duplicates.get(member)
        if not entries:
            return None
        listed = "; ".join(f"entry {n}, {size} bytes" for n, size in entries)
        return (f"{len(entries)} entries are named {member} ({listed}): which one is meant is "
                f"ambiguous; remove all but one")

    def __contains__(self, member: str) -> bool:
        return member in self.members

    def extract(self, member: str, zf: zipfile.ZipFile | None = None) -> Path:
        """Extract ``member`` (once) and return its path.

        Parameters
        ----------
        member : str
            Its name in the archive.
        zf : zipfile.ZipFile, optional
            The archive, open (:meth:`extract_all` opens it once for all members).

        Returns
        -------
        Path

        Raises
        ------
        ArchiveLimitError
            If it would take the bytes extracted over the limit (nothing written).
        ExtractionError
            If writing it failed (the partial file removed).
        """
        if member in self.extracted:
            return self.extracted[member]
        if zf is None:
            with zipfile.ZipFile(self.archive) as own:
                return self.extract(member, own)
        info = self.members[member]
        if self.written + info.file_size > self.limits.max_bytes:
            raise ArchiveLimitError(
                f"{self.archive}: member '{member}' is {size_text(info.file_size)} uncompressed"
                f", over the limit of {size_text(self.limits.max_bytes)} extracted from one "
                f"archive (--max-extract SIZE raises it)")
        target = self.dest.joinpath(*[p for p in member.split("/") if p not in ("", ".")])
        if not target.resolve().is_relative_to(self.dest.resolve()):
            raise ArchiveLimitError(f"{self.archive}: member '{member}' would be extracted "
                                    f"outside its folder")
        try:
            target.parent.mkdir(parents=True, exist_ok=True)
            with zf.open(info) as src, open(target, "wb") as out:
                shutil.copyfileobj(src, out, 1024 * 1024)
        except (zipfile.BadZipFile, EOFError) as e:
            target.unlink(missing_ok=True)
            raise ArchiveLimitError(f"{self.archive}: member '{member}' cannot be read: {e}") \
                from None
        except OSError as e:
            target.unlink(missing_ok=True)
            raise ExtractionError(e.errno, f"cannot extract '{member}' of {self.archive} into "
                                           f"{self.dest}: {e.strerror or e}") from None
        self.written += info.file_size
        self.extracted[member] = target
        return target

    def extract_all(self) -> None:
        """Extract every member (a whole FMU), within the limits.

        Raises
        ------
        ArchiveLimitError
            If the members hold more than the limit in all (checked before anything is written).
        ExtractionError
            If writing failed.
        """
        total = sum(i.file_size for i in self.members.values())
        if total > self.limits.max_bytes:
            big = max(self.members.values(), key=lambda i: i.file_size)
            raise ArchiveLimitError(
                f"{self.archive}: {size_text(total)} uncompressed in all (the largest member: "
                f"'{big.filename}', {size_text(big.file_size)}), over the limit of "
                f"{size_text(self.limits.max_bytes)} extracted from one archive (--max-extract "
                f"SIZE raises it)")
        with zipfile.ZipFile(self.archive) as zf:
            for name, info in self.members.items():
                if info.is_dir():
                    self.dest.joinpath(*[p for p in name.split("/") if p]).mkdir(
                        parents=True, exist_ok=True)
                else:
                    self.extract(name, zf)


def extract_fmu(path: Path, dest: Path) -> Path:
    """Extract the FMU ``path`` into the new folder ``dest``, within the process's limits.

    Parameters
    ----------
    path : Path
        The FMU (its entries checked already by
        :func:`~orchestration.cosim.interface.check_archive`).
    dest : Path
        The folder to make.

    Returns
    -------
    Path
        ``dest``.
    """
    dest.mkdir(parents=True)
    Extractor(path, dest).extract_all()
    return dest
