"""Co-simulation master, scenario files, results, plots and the ``biplane-cosim`` CLI.

Modules, from the system description to the command line (the layering of FMPy):

- :mod:`~orchestration.scenario`: the scenario model (instances, connections, time tables,
  recording, simulation settings), data only;
- :mod:`~orchestration.loader`: :func:`~orchestration.loader.load_scenario`, reading and
  validating a scenario, every problem at once;
- :mod:`~orchestration.resolver`: how a project plugs its models into the generic core, and
  :mod:`~orchestration.project`: this project's (the ``components`` models, built on demand);
- :mod:`~orchestration.interface`: a model's variables, from an FMU's model description;
- :mod:`~orchestration.ordering`: the Gauss-Seidel order from the connection graph;
- :mod:`~orchestration.fmu_instance` / :mod:`~orchestration.block_instance`: one instance
  through FMI (fmpy's low-level calls) or in-process (the same block without FMI);
- :mod:`~orchestration.master`: the master algorithm (Jacobi / Gauss-Seidel, multi-rate);
- :mod:`~orchestration.results` and :mod:`~orchestration.plots`: CSV + metadata, figures;
- :mod:`~orchestration.build`: building the project's FMUs;
- :mod:`~orchestration.cli`: ``biplane-cosim`` (``python -m orchestration``).

The Python API (:mod:`~orchestration.api`) is re-exported here: :class:`System`,
:func:`simulate`, :func:`load_scenario`, :func:`read_results`, :class:`Results`,
:class:`Scenario`, :class:`ScenarioError` and :class:`SimulationError`.
"""
from .api import (
                  Results,
                  Scenario,
                  ScenarioError,
                  SimulationError,
                  System,
                  load_scenario,
                  read_results,
                  simulate,
)
from .project import ProjectResolver
from .resolver import set_default_resolver

# The generic core resolves model names with the default resolver: this project's models.
set_default_resolver(ProjectResolver)

__all__ = ["System", "simulate", "load_scenario", "read_results", "Results", "Scenario",
           "ScenarioError", "SimulationError", "ProjectResolver"]
