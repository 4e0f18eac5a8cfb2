"""The problems and warnings of one pass over a scenario, each placed where its value was written.

Every stage of the loader (:mod:`orchestration.cosim.loader`) reports into one :class:`Problems`;
a problem names the file and line of the value it is about (:class:`~orchestration.cosim.overlay.
Origins`: for an overlay, the overlay's or its base's), so that all of them are raised at once.
"""
from __future__ import annotations

from pathlib import Path

from .overlay import Origins
from .toml_text import KeyPath


class Problems:
    """The problems and warnings found so far, as ``"file:line: text"``.

    Parameters
    ----------
    path : Path
        The scenario file (named when a value's place is not known).
    origins : Origins, optional
        Where each value was written; copied (the overrides change it).
    """

    def __init__(self, path: Path, origins: Origins | None = None):
        #: where each value was written (the file and line a problem names)
        self.origins = Origins(str(path), origins.places if origins is not None else None)
        self.problems: list[str] = []
        self.warnings: list[str] = []

    def problem(self, text: str, at: KeyPath = ()) -> None:
        """Report ``text`` at the place that wrote the value at ``at`` (its path in the tables)."""
        self.problems.append(f"{self.origins.of(at)}: {text}")

    def warn(self, text: str, at: KeyPath = ()) -> None:
        """Warn ``text`` at the place that wrote the value at ``at``."""
        self.warnings.append(f"{self.origins.of(at)}: {text}")
