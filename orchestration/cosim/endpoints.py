"""Connection strings between FMU instances: ``"plant.meas[1:6] -> estimator.meas"``.

An endpoint is ``instance.variable`` with an optional 1-based, inclusive element range ``[i]`` or
``[i:j]`` (as in Modelica and MATLAB). A whole vector signal is written without brackets.

The one parser of this syntax: the loader, the SSP importer and the monolithic reference
(:mod:`orchestration.paper.closed_loop`) use it.
"""
from __future__ import annotations

import re
from dataclasses import dataclass

_ENDPOINT = re.compile(r"^\s*([A-Za-z_]\w*)\.([A-Za-z_][\w.]*?)(?:\[(\d+)(?::(\d+))?\])?\s*\Z")


class WiringError(ValueError):
    """A connection string that cannot be parsed or resolved."""


@dataclass(frozen=True)
class Endpoint:
    """``instance.variable[first:last]`` with 1-based inclusive bounds (None: the whole signal)."""

    instance: str
    variable: str
    first: int | None = None
    last: int | None = None

    def indices(self, size: int) -> list[int]:
        """0-based element indices into a signal of ``size`` elements."""
        if self.first is None:
            return list(range(size))
        last = self.last if self.last is not None else self.first
        if not 1 <= self.first <= last <= size:
            raise WiringError(f"'{self}': range [{self.first}:{last}] outside 1..{size}")
        return list(range(self.first - 1, last))

    def __str__(self) -> str:
        if self.first is None:
            return f"{self.instance}.{self.variable}"
        if self.last is None or self.last == self.first:
            return f"{self.instance}.{self.variable}[{self.first}]"
        return f"{self.instance}.{self.variable}[{self.first}:{self.last}]"


def parse_endpoint(text: str) -> Endpoint:
    """Parse ``instance.variable``, ``instance.variable[i]`` or ``instance.variable[i:j]``."""
    m = _ENDPOINT.match(text)
    if not m:
        raise WiringError(f"'{text.strip()}' is not an endpoint; expected instance.variable, "
                          f"instance.variable[i] or instance.variable[i:j] (1-based, inclusive)")
    inst, var, first, last = m.groups()
    if max(len(first or ""), len(last or "")) > 9:
        raise WiringError(f"'{text.strip()}': element index too large (at most 9 digits)")
    return Endpoint(inst, var, int(first) if first else None, int(last) if last else None)


def parse_connection(text: str) -> tuple[Endpoint, Endpoint]:
    """Parse ``"src -> dst"`` into two endpoints."""
    parts = text.split("->")
    if len(parts) != 2:
        raise WiringError(f"'{text}' is not a connection; expected 'source -> destination'")
    return parse_endpoint(parts[0]), parse_endpoint(parts[1])
