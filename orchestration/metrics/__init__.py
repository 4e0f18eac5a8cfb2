"""How well a flight went: the metrics' definitions, a run's metrics, their aggregation.

- :mod:`.definitions`: RMSE, maximum error, settling time, overshoot, the saturation share
  (plain functions over sampled signals);
- :mod:`.run`: the metrics of one run from its recorded signals (:class:`Results`);
- :mod:`.aggregate`: across seeds and runs (mean, spread, derived quantities);
- :mod:`.flight`: the tracking summary every run prints and keeps (``Results.metrics``);
- :mod:`.roles`: which instance plays which role, from the model registry.

Used by the paper study, the sweeps (:mod:`orchestration.study`) and single runs alike.
"""
