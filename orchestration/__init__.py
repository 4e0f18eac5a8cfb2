"""The biplane co-simulation application: its FMUs' models, the API, plots, studies and the CLI.

Two layers (``lint-imports`` checks them: ``pyproject.toml``):

- :mod:`orchestration.cosim`: the generic co-simulation engine for any FMI 2.0 co-simulation
  system (scenario files, validation, the master, results), knowing nothing of this project;
- the application above it: :mod:`~orchestration.project` (this project's models as a
  resolver, the shipped scenarios), :mod:`~orchestration.build` (the FMUs),
  :mod:`~orchestration.block_instance` (a model in-process), :mod:`~orchestration.api` (the
  Python API), :mod:`~orchestration.metrics` (how well a flight went),
  :mod:`~orchestration.plots`, :mod:`~orchestration.study` (sweeps),
  :mod:`~orchestration.paper` (Section 5 of the paper), :mod:`~orchestration.export` and
  :mod:`~orchestration.cli` (``biplane-cosim``, ``python -m orchestration``).

The Python API is re-exported here, imported on first use (importing the engine alone loads
none of the application): :class:`System`, :func:`simulate`, :func:`load_scenario`,
:func:`read_results`, :class:`Results`, :class:`Scenario`, :class:`ScenarioError`,
:class:`SimulationError` and :class:`ProjectResolver`.
"""
from __future__ import annotations

import importlib
from typing import Any

__all__ = ["System", "simulate", "load_scenario", "read_results", "Results", "Scenario",
           "ScenarioError", "SimulationError", "ProjectResolver"]


def __getattr__(name: str) -> Any:
    """The API's names, imported when first asked for (PEP 562)."""
    if name in __all__:
        module = "project" if name == "ProjectResolver" else "api"
        value = getattr(importlib.import_module(f".{module}", __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
