"""A generic co-simulation engine for FMI 2.0 co-simulation FMUs.

It reads, validates and runs any system of FMUs and knows nothing of the project above it
(``lint-imports`` checks that: ``pyproject.toml``). Modules, from the system description to the
run:

- :mod:`.scenario`: the system as data (instances, connections, time tables, recording,
  simulation settings); :mod:`.endpoints`: the ``inst.var[i:j]`` syntax;
- :mod:`.files`: reading a TOML scenario (:mod:`.overlay`, :mod:`.toml_text`) or an SSP
  (:mod:`.ssp_import`, :mod:`.ssp`) into it; :mod:`.loader`: validating the tables, every
  problem at once;
- :mod:`.interface`: a model's variables, from its model description;
- :mod:`.resolver`: how a project plugs its models in (model names, in-process blocks, checks);
- :mod:`.ordering`, :mod:`.algorithm`, :mod:`.native_steps` (and ``native/steps.c``): the
  stepping, Jacobi or Gauss-Seidel, multi-rate;
- :mod:`.fmu_instance`: one instance through FMI; :mod:`.master`: the life cycle of a run;
- :mod:`.results`: CSV, metadata, in-memory recording; :mod:`.names`, :mod:`.interruption`,
  :mod:`.ccompile`: small shared helpers.

Importing it installs nothing and imports no project module.
"""
