"""A generic co-simulation engine for FMI 2.0 and 3.0 co-simulation FMUs.

It reads, validates and runs any system of FMUs and knows nothing of the project above it
(``lint-imports`` checks that: ``pyproject.toml``). Modules, from the system description to the
run:

- :mod:`.scenario`: the system as data (instances, connections, time tables, recording,
  simulation settings); :mod:`.endpoints`: the ``inst.var[i:j]`` syntax;
- :mod:`.files`: reading a TOML scenario (:mod:`.overlay`, :mod:`.toml_text`) or an SSP
  (:mod:`.ssp_import` over :mod:`.ssp_reader`, :mod:`.ssp_tables`, :mod:`.ssp_places`;
  :mod:`.ssp`) into it; :mod:`.loader`: validating the tables, every problem at once, in stages
  (:mod:`.structure`, :mod:`.resolution`, :mod:`.semantics` over :mod:`.checks`, into
  :mod:`.problems`);
- :mod:`.interface`: a model's variables, from its model description (FMI 3.0:
  :mod:`.interface_fmi3`);
- :mod:`.resolver`: how a project plugs its models in (model names, in-process blocks, checks);
- :mod:`.layout`, :mod:`.plan`, :mod:`.coupling` (Jacobi, Gauss-Seidel), :mod:`.algorithm`,
  :mod:`.ordering`, :mod:`.native_steps` (and ``native/steps.c``): the stepping, multi-rate;
- :mod:`.simulator`, :mod:`.fmu_instance`: what is stepped, one instance through FMI
  (:mod:`.fmu_instance3`, its FMI 3.0 adapter; :mod:`.fmu_open`, the one for a version);
  :mod:`.master`: the life cycle of a run, :mod:`.run_outcome`: how it ends;
- :mod:`.observers`: what the master tells, and the recorders attached to it (CSV, memory,
  metadata); :mod:`.results`, :mod:`.results_writer`, :mod:`.results_folder`,
  :mod:`.run_statistics`: the results, their files and statistics; :mod:`.names`,
  :mod:`.interruption`, :mod:`.ccompile`: small shared helpers.

Importing it installs nothing and imports no project module.
"""
