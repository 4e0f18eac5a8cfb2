"""The Python API: build a system in code, simulate it, get the results in memory.

The same scenario a TOML or SSP file describes can be built with :class:`System` (the shape of
python-control's ``interconnect``: instances by name, connections as ``"src.var -> dst.var"``
strings) and run with :func:`simulate`, which returns :class:`~orchestration.cosim.results.Results`
in memory (the shape of FMPy's ``simulate_fmu``). :class:`System.build` validates through the
loader's own checks (:func:`orchestration.cosim.loader.from_tables`), so a system built in code gets
every problem at once, with the same messages as a file.

Examples
--------
A plant hovering at its start point, stepped in-process (no FMU is built):

>>> from orchestration import System, simulate
>>> system = System(stop=0.05, base_step=0.001, title="plant alone")
>>> system.add("plant", "BiplanePlant", parameters={"mass": 12.0})
>>> system.record(["plant.state"], interval=0.01)
>>> results = simulate(system.build(backend="inprocess"))
>>> results.time.tolist()
[0.0, 0.01, 0.02, 0.03, 0.04, 0.05]
>>> results["plant.state[7]"].shape
(6,)
>>> results.summary.status
'ok'
"""
from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

from . import api_args as args
from .cosim import files
from .cosim.checks import step_count
from .cosim.loader import from_tables
from .cosim.master import Master, RunInterrupted, SimulationError
from .cosim.names import suggest
from .cosim.observers import CsvRecorder, MemoryRecorder, Observer, RunMetadata
from .cosim.resolver import Resolver
from .cosim.results import Results, read_results
from .cosim.results_writer import add_to_metadata
from .cosim.scenario import Overrides, Scenario, ScenarioError
from .cosim.swaps import swap_line, titled
from .project import ProjectResolver, find_scenario

__all__ = ["System", "simulate", "load_scenario", "read_results", "Results", "Scenario",
           "ScenarioError", "SimulationError"]


class System:
    """A co-simulated system built in Python.

    :meth:`build` validates it into a :class:`~orchestration.cosim.scenario.Scenario`.

    Parameters
    ----------
    start, stop : float
        Start and stop time, s.
    base_step : float
        The master's base step, s; every instance step is a whole multiple of it.
    algorithm : {"gauss-seidel", "jacobi"}
    title, description : str
    order : sequence of str, optional
        Gauss-Seidel order (default: from the connection graph).

    Examples
    --------
    Two instances, a connection and a recorded signal; a problem is reported at build:

    >>> s = System(stop=1.0, base_step=0.001)
    >>> s.add("trajectory", "BiplaneTrajectory")
    >>> s.add("controller", "BiplaneHC", step=0.002)
    >>> s.connect("trajectory.pos", "controller.poss")
    >>> s.record(["trajectory.pos"])
    >>> s.build(backend="inprocess")
    Traceback (most recent call last):
    ...
    orchestration.cosim.scenario.ScenarioError: 1 problem in the scenario:
      - <System>: connection 'trajectory.pos -> controller.poss': instance 'controller' ...
      has no variable 'poss'; did you mean 'pos', ...?
    """

    def __init__(self, start: float = 0.0, stop: float = 1.0, base_step: float = 0.001,
                 algorithm: str = "gauss-seidel", title: str = "", description: str = "",
                 order: Sequence[str] | None = None):
        self._problems: list[str] = []
        self._changes: list[str] = []
        self._simulation: dict[str, Any] = {"start": start, "stop": stop,
                                            "base_step": base_step, "algorithm": algorithm}
        order = args.as_list(order)
        if order is not None and self._fine(args.names_problem("System", "order", order,
                                                                "instance names")):
            self._simulation["order"] = list(order)
        for key, text in (("title", title), ("description", description)):
            self._fine(args.text_problem("System", key, text))
        self.title = title if isinstance(title, str) else ""
        self.description = description if isinstance(description, str) else ""
        self._instances: dict[str, dict[str, Any]] = {}
        self._connections: list[str] = []
        self._timetables: list[dict[str, Any]] = []
        self._recording: dict[str, Any] | None = None

    def _fine(self, *problems: str | None) -> bool:
        """Keep ``problems`` (for :meth:`build`); True when there are none."""
        found = [p for p in problems if p]
        self._problems += found
        return not found

    def _instance_args(self, call: str, name: Any, fmu: Any, parameters: Any) -> bool:
        return self._fine(args.text_problem(call, "name", name),
                          args.path_problem(call, "fmu", fmu),
                          args.mapping_problem(call, "parameters", parameters))

    def add(self, name: str, fmu: str | Path, parameters: dict[str, Any] | None = None,
            step: float | None = None) -> None:
        """Add instance ``name`` of ``fmu``: a model name (``"BiplanePlant"``) or a ``.fmu`` path.

        ``parameters`` maps a parameter or input name (``"mass"``, ``"torque_max[3]"``, or a
        vector with a list) to its value; ``step`` is its communication step, s (default: the
        base step).
        """
        if not self._instance_args("System.add", name, fmu, parameters):
            return
        if name in self._instances:
            self._problems.append(f"instance '{name}' is added twice (System.replace(name, "
                                  f"model) gives an instance another model)")
            return
        entry: dict[str, Any] = {"fmu": str(fmu)}
        if step is not None:
            entry["step"] = step
        if parameters:
            entry["parameters"] = dict(parameters)
        self._instances[name] = entry

    def replace(self, name: str, fmu: str | Path, parameters: dict[str, Any] | None = None,
                step: float | None = None) -> None:
        """Give instance ``name`` another model, keeping its connections (as ``--use``).

        The connections and recorded signals are checked against the new model at
        :meth:`build`, every problem at once; the title of the built scenario and its
        ``changes`` say what was replaced.

        Parameters
        ----------
        name : str
            An instance already added.
        fmu : str or Path
            The new model name (``"BiplaneBSC"``) or ``.fmu`` path.
        parameters : dict, optional
            Its parameters; without them the new model's defaults (the old ones are dropped).
        step : float, optional
            Its communication step, s (default: the one it had).
        """
        if not self._instance_args("System.replace", name, fmu, parameters):
            return
        if name not in self._instances:
            self._problems.append(f"replace('{name}', ...): unknown instance '{name}'"
                                  f"{suggest(name, self._instances)}")
            return
        entry = self._instances[name]
        old = entry["fmu"]
        entry["fmu"] = str(fmu)
        entry.pop("parameters", None)
        if parameters:
            entry["parameters"] = dict(parameters)
        if step is not None:
            entry["step"] = step
        if str(fmu) != old:
            self._changes.append(swap_line(name, old, fmu))

    def connect(self, src: str, dst: str) -> None:
        """Connect output ``src`` to input ``dst``, named as in the files.

        ``"plant.meas"``, ``"plant.state[9]"``, ``"plant.meas[1:6]"`` (1-based, inclusive).
        """
        if self._fine(args.text_problem("System.connect", "src", src),
                      args.text_problem("System.connect", "dst", dst)):
            self._connections.append(f"{src} -> {dst}")

    def timetable(self, target: str, times: Iterable[float], values: Iterable[float],
                  interpolation: str = "hold") -> None:
        """Drive the scalar Real input ``target`` (``"plant.mass"``) with ``values`` over ``times``.

        ``times`` in s; held (``"hold"``) or interpolated (``"linear"``).
        """
        call = "System.timetable"
        times, values = args.as_list(times), args.as_list(values)
        if not self._fine(args.text_problem(call, "target", target),
                          args.numbers_problem(call, "times", times),
                          args.numbers_problem(call, "values", values),
                          args.text_problem(call, "interpolation", interpolation)):
            return
        self._timetables.append({"target": target, "times": list(times),
                                 "values": list(values), "interpolation": interpolation})

    def record(self, signals: Iterable[str], interval: float | None = None) -> None:
        """Record ``signals`` (variables, vectors, slices or whole instances) every ``interval`` s.

        The interval defaults to the base step. Without a call every instance's outputs are
        recorded.
        """
        signals = args.as_list(signals)
        if not self._fine(args.names_problem("System.record", "signals", signals,
                                             "signal names")):
            return
        self._recording = {"signals": list(signals)}
        if interval is not None:
            self._recording["interval"] = interval

    def tables(self) -> dict[str, Any]:
        """The system as a scenario file's tables (what ``tomllib`` reads from a TOML file)."""
        raw: dict[str, Any] = {"simulation": dict(self._simulation),
                               "instances": {n: dict(e) for n, e in self._instances.items()}}
        if self.title:
            raw["title"] = self.title
        if self.description:
            raw["description"] = self.description
        if self._connections:
            raw["connections"] = list(self._connections)
        if self._timetables:
            raw["timetable"] = [dict(t) for t in self._timetables]
        if self._recording is not None:
            raw["recording"] = dict(self._recording)
        return raw

    def build(self, *, backend: str = "fmu", resolver: Resolver | None = None,
              fmu_dir: str | Path | None = None, build: bool = True,
              force: bool = False) -> Scenario:
        """Validate the system into a :class:`~orchestration.cosim.scenario.Scenario`.

        Parameters
        ----------
        backend : {"fmu", "inprocess"}
            Through the FMUs, or the resolver's blocks in-process.
        resolver : Resolver, optional
            Resolves model names (default: this project's models,
            :class:`~orchestration.project.ProjectResolver` of ``fmu_dir``).
        fmu_dir : path, optional
            Where the default resolver keeps the FMUs given by model name (``fmus/build``).
        build : bool
            Let the resolver build missing or stale FMUs of its models.
        force : bool
            Allow more than :data:`~orchestration.cosim.scenario.MAX_STEPS` base steps.

        Raises
        ------
        ScenarioError
            Listing every problem (relative FMU paths are relative to the current folder).
        """
        args.check_backend("System.build", backend)
        args.check_path("System.build", "fmu_dir", fmu_dir)
        for flag, value in (("build", build), ("force", force)):
            args.check_flag("System.build", flag, value)
        where = Path("<System>")
        try:
            sc = from_tables(self.tables(), where, "", Overrides(force=force),
                             resolver=resolver or ProjectResolver(fmu_dir), backend=backend,
                             build=build)
        except ScenarioError as e:
            if not self._problems:
                raise
            raise ScenarioError([f"{where}: {p}" for p in self._problems] + e.problems,
                                e.warnings) from None
        if self._problems:
            raise ScenarioError([f"{where}: {p}" for p in self._problems], sc.warnings)
        sc.path = None
        sc.changes = list(self._changes)
        sc.title = titled(sc.title, sc.changes)
        from .toml_export import scenario_toml  # deferred: 4 ms; only a System needs it
        sc.text = scenario_toml(sc, {n: i.fmu for n, i in sc.instances.items()})
        return sc


def with_stop(scenario: Scenario, stop: float, force: bool = False) -> Scenario:
    """``scenario`` with another stop time, s (checked as the loader checks it)."""
    problem = args.number_problem("with_stop", "stop", stop)
    if problem:
        raise ScenarioError([problem])
    sim = scenario.simulation
    if not stop > sim.start:
        raise ScenarioError([f"stop time {stop} s is not after the start time {sim.start} s"])
    n_steps, problem = step_count(sim.start, stop, sim.base_step, force)
    if problem:
        raise ScenarioError([problem])
    return replace(scenario, simulation=replace(sim, stop=float(stop), n_steps=n_steps))



def load_scenario(path: str | Path, overrides: Overrides | None = None, *,
                  resolver: Resolver | None = None, fmu_dir: str | Path | None = None,
                  backend: str = "fmu", build: bool = True, use: dict[str, str] | None = None,
                  steps: dict[str, float] | None = None) -> Scenario:
    """Read and validate a scenario file, this project's models resolved.

    :func:`orchestration.cosim.files.load_scenario` with ``resolver`` defaulting to
    :class:`~orchestration.project.ProjectResolver` of ``fmu_dir`` (the FMUs of ``fmus/build/``,
    built on demand when ``build``).

    Parameters
    ----------
    path : str or Path
        A TOML scenario, an ``.ssp`` archive or an ``.ssd`` file, or a shipped scenario's name
        (``"default"``, ``"paper/bsc_do"``: :func:`orchestration.project.find_scenario`).
    overrides : Overrides, optional
        Command-line changes, applied before validation.
    use : dict, optional
        Instance -> another model name or ``.fmu`` path, as ``--use``: its connections are
        kept and checked against the new model, its parameters are the new model's defaults.
    steps : dict, optional
        Instance -> its communication step, s, as ``--step INSTANCE=S``.
    resolver : Resolver, optional
        Resolves model names; default this project's.
    fmu_dir : path, optional
        Where the project's FMUs are (only without ``resolver``).
    backend : {"fmu", "inprocess"}
        Validate against the FMUs or the in-process blocks.
    build : bool
        Let the resolver build missing or stale FMUs.

    Raises
    ------
    ScenarioError
        Listing every problem found.
    """
    _check_load_args(path, overrides, fmu_dir, backend, build, use, steps)
    if resolver is not None and fmu_dir is not None:
        raise ValueError("fmu_dir is for the default resolver; give it to your resolver instead")
    if use or steps:
        overrides = replace(overrides or Overrides(), use={**_as_dict(overrides, "use"),
                                                          **(use or {})},
                            steps={**_as_dict(overrides, "steps"), **(steps or {})})
    path = find_scenario(path)
    return files.load_scenario(path, overrides, resolver=resolver or ProjectResolver(fmu_dir),
                                backend=backend, build=build)


def _check_load_args(path: Any, overrides: Any, fmu_dir: Any, backend: Any, build: Any,
                     use: Any, steps: Any) -> None:
    call = "load_scenario"
    args.check_path(call, "path", path, optional=False)
    if overrides is not None and not isinstance(overrides, Overrides):
        raise TypeError(f"{call}(overrides=...): overrides must be an Overrides or None; got "
                        f"{type(overrides).__name__}")
    args.check_path(call, "fmu_dir", fmu_dir)
    args.check_backend(call, backend)
    args.check_flag(call, "build", build)
    problems = [args.mapping_problem(call, "use", use), args.mapping_problem(call, "steps", steps)]
    if use and not problems[0]:
        problems += [args.path_problem(call, f"use[{k!r}]", v) for k, v in use.items()]
    if steps and not problems[1]:
        problems += [args.number_problem(call, f"steps[{k!r}]", v) for k, v in steps.items()]
    if any(problems):
        raise ScenarioError([p for p in problems if p])


def _as_dict(overrides: Overrides | None, field: str) -> dict[str, Any]:
    """``overrides.use`` or ``.steps`` as a mapping (its ``INSTANCE=VALUE`` strings split)."""
    items = getattr(overrides, field, None) or {}
    if isinstance(items, dict):
        return dict(items)
    return dict(str(i).partition("=")[::2] for i in items)


def simulate(scenario: Scenario | str | Path, stop: float | None = None,
             out_dir: str | Path | None = None,
             progress: Callable[[int, int], None] | None = None, *, overwrite: bool = False,
             handle_signals: bool = True, time_calls: bool = False) -> Results:
    """Run a scenario and return its recorded signals in memory.

    Parameters
    ----------
    scenario : Scenario or path
        A validated scenario (:meth:`System.build`, :func:`load_scenario`), or a scenario
        file (TOML or SSP), loaded with the defaults.
    stop : float, optional
        Another stop time, s (a whole number of base steps after the start).
    out_dir : path, optional
        Also stream the rows to ``out_dir/results.csv`` and write ``metadata.json``, as
        ``biplane-cosim run`` does.
    progress : callable, optional
        ``progress(steps_done, steps_total)``, every thousand base steps.
    overwrite : bool
        Replace the results of an earlier run in ``out_dir``.
    handle_signals : bool
        Stop at a step boundary on Ctrl-C / SIGTERM (raising ``RunInterrupted`` with
        ``results``) instead of inside an FMU call.
    time_calls : bool
        Time every instance's calls in the stepping loop: the run statistics
        (``results.metadata["statistics"]``, ``results.summary.statistics``) then give each
        instance's time and share of the loop and the master's own (as ``run --stats``).

    Returns
    -------
    Results
        ``results.time`` (s), ``results["plant.state[9]"]`` (a numpy array per column),
        ``results.summary`` (status, steps, timing), ``results.metadata``, and
        ``results.metrics``: how well it flew (:func:`orchestration.metrics.flight.
        flight_metrics`: RMSE, largest errors, attitude RMSE, time at the limits; None when
        the plant's state or the reference was not recorded), also in ``metadata.json``.

    Raises
    ------
    ScenarioError
        A bad ``stop``, or a scenario file with problems.
    SimulationError
        An instance failed; ``.results`` holds the rows recorded before.

    Examples
    --------
    >>> from orchestration import System, simulate
    >>> s = System(stop=1.0, base_step=0.01)
    >>> s.add("trajectory", "BiplaneTrajectory")
    >>> s.record(["trajectory.pos[3]"], interval=0.5)
    >>> r = simulate(s.build(backend="inprocess"), stop=0.5)
    >>> r.time.tolist(), r.columns
    ([0.0, 0.5], ['trajectory.pos[3]'])
    """
    _check_simulate_args(scenario, stop, out_dir, progress, overwrite, handle_signals,
                         time_calls)
    if not isinstance(scenario, Scenario):
        scenario = load_scenario(scenario)
    if stop is not None and stop != scenario.simulation.stop:
        scenario = with_stop(scenario, stop)
    memory, metadata = MemoryRecorder(), RunMetadata()
    observers: list[Observer] = [memory, metadata]
    if out_dir is not None:   # first: a row it cannot write is not kept in memory either
        observers.insert(0, CsvRecorder(out_dir, overwrite=overwrite))
    master = Master(scenario, observers, progress=progress, handle_signals=handle_signals,
                    time_calls=time_calls)
    out = Path(out_dir) if out_dir is not None else None
    try:
        summary = master.run()
    except RunInterrupted as e:
        e.results = memory.results(metadata.metadata, out, e.summary)
        raise
    except SimulationError as e:
        e.results = memory.results(metadata.metadata, out, e.summary)
        try:        # the rows up to the failure; the failure stays the error raised
            add_metrics(e.results, out)
        except Exception:           # noqa: BLE001
            pass
        raise
    results = memory.results(metadata.metadata, out, summary)
    add_metrics(results, out)
    return results


def _check_simulate_args(scenario: Any, stop: Any, out_dir: Any, progress: Any, overwrite: Any,
                         handle_signals: Any, time_calls: Any) -> None:
    call = "simulate"
    if not isinstance(scenario, Scenario):
        problem = args.path_problem(call, "scenario", scenario)
        if problem:
            raise TypeError(problem.replace("a path or a name", "a Scenario, a path or a name"))
    args.check_path(call, "out_dir", out_dir)
    args.check_callable(call, "progress", progress)
    for flag, value in (("overwrite", overwrite), ("handle_signals", handle_signals),
                        ("time_calls", time_calls)):
        args.check_flag(call, flag, value)
    problem = args.number_problem(call, "stop", stop) if stop is not None else None
    if problem:
        raise ScenarioError([problem])


def add_metrics(results: Results, out_dir: str | Path | None = None) -> dict[str, Any] | None:
    """Compute how well a run flew and keep it in its metadata (and ``metadata.json``).

    Parameters
    ----------
    results : Results
        A run's results; ``results.metadata["metrics"]`` is set (:attr:`Results.metrics`).
    out_dir : path, optional
        The run's results folder: its ``metadata.json`` gets the metrics too.

    Returns
    -------
    dict or None
        :func:`orchestration.metrics.flight.flight_metrics`; None (and nothing stored) when
        the run recorded no plant state and reference.
    """
    from .metrics.flight import flight_metrics  # deferred: 37 ms, which validate skips

    if not isinstance(results, Results):
        raise TypeError(f"add_metrics(results=...): results must be a Results; got "
                        f"{type(results).__name__}")
    args.check_path("add_metrics", "out_dir", out_dir)

    m = flight_metrics(results)
    if m is None:
        return None
    results.metadata["metrics"] = m
    if out_dir is not None:
        add_to_metadata(out_dir, {"metrics": m})
    return m
