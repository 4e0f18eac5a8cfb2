"""Studies: parameter sweeps and Monte Carlo over many runs, locally or on a Dask cluster.

``biplane-cosim sweep`` (:mod:`orchestration.study.cli`): :mod:`~orchestration.study.spec` (the
study file and ``--vary``), :mod:`~orchestration.study.plan` (the grid, run keys, range checks),
:mod:`~orchestration.study.worker` (one run), :mod:`~orchestration.study.local` and
:mod:`~orchestration.study.dask_backend` (executors), :mod:`~orchestration.study.table`
(``runs.csv`` / ``runs.jsonl`` / Parquet, resuming), :mod:`~orchestration.study.summary`
(``summary.md``, figures, claims) and :mod:`~orchestration.study.engine` (:func:`run_study`).
See ``docs/studies.md``.
"""
