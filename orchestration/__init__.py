"""Co-simulation master, scenario files, results, plots and the ``biplane-cosim`` CLI.

Modules, from the system description to the command line (the layering of FMPy):

- :mod:`~orchestration.scenario`: the scenario model (instances, connections, time tables,
  recording, simulation settings) and :func:`~orchestration.scenario.load_scenario`;
- :mod:`~orchestration.loader`: reading and validating a scenario file, every problem at once;
- :mod:`~orchestration.interface`: a model's variables, from an FMU or a ``components`` block;
- :mod:`~orchestration.ordering`: the Gauss-Seidel order from the connection graph;
- :mod:`~orchestration.fmu_unit` / :mod:`~orchestration.block_unit`: one instance through FMI
  (fmpy's low-level calls) or in-process (the same block without FMI);
- :mod:`~orchestration.master`: the master algorithm (Jacobi / Gauss-Seidel, multi-rate);
- :mod:`~orchestration.results` and :mod:`~orchestration.plots`: CSV + metadata, figures;
- :mod:`~orchestration.build`: building the project's FMUs;
- :mod:`~orchestration.cli`: ``biplane-cosim`` (``python -m orchestration``).

The Python API (:mod:`~orchestration.api`) is re-exported here: :class:`System`,
:func:`simulate`, :func:`load_scenario`, :func:`read_results`, :class:`Results`,
:class:`Scenario`, :class:`ScenarioError` and :class:`SimulationError`.
"""
from .api import (Results, Scenario, ScenarioError, SimulationError, System, load_scenario,
                  read_results, simulate)

__all__ = ["System", "simulate", "load_scenario", "read_results", "Results", "Scenario",
           "ScenarioError", "SimulationError"]
