"""The problems and warnings of one pass over a scenario, each placed where its value was written.

Every stage of the loader (:mod:`orchestration.cosim.loader`) reports into one :class:`Problems`;
a problem names the file and line of the value it is about (:class:`~orchestration.cosim.overlay.
Origins`: for an overlay, the overlay's or its base's), so that all of them are raised at once.
"""
from __future__ import annotations

from pathlib import Path

from .overlay import Origins
from .scenario import ScenarioError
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
        #: message -> the cause it only follows from (see :func:`.messages.fold`)
        self.causes: dict[str, str] = {}

    def _place(self, text: str, at: KeyPath, by: str | None, cause: str | None) -> str:
        message = f"{by if by is not None else self.origins.of(at)}: {text}"
        if cause is not None:
            self.causes[message] = cause
        return message

    def problem(self, text: str, at: KeyPath = (), *, by: str | None = None,
                cause: str | None = None) -> None:
        """Report ``text`` at the place that wrote the value at ``at`` (its path in the tables).

        Parameters
        ----------
        text : str
            What is wrong.
        at : tuple
            The path of the value in the tables; its file and line are named.
        by : str, optional
            The option that gave the value (``"--set 'a.k=1'"``), named instead of a place.
        cause : str, optional
            The cause this problem only follows from (``"the unknown instance 'a'"``): the
            problems of one cause are shown as the first and a count.
        """
        self.problems.append(self._place(text, at, by, cause))

    def warn(self, text: str, at: KeyPath = (), *, cause: str | None = None) -> None:
        """Warn ``text`` at the place that wrote the value at ``at``.

        ``cause`` as for :meth:`problem`.
        """
        self.warnings.append(self._place(text, at, None, cause))

    def error(self) -> ScenarioError:
        """The :class:`~orchestration.cosim.scenario.ScenarioError` of the problems so far.

        Returns
        -------
        ScenarioError
            Every problem and warning, with their causes.
        """
        return ScenarioError(self.problems, self.warnings, self.causes)
