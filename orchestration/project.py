"""The project's resolver: the models of ``components.catalog`` and their FMUs.

:class:`ProjectResolver` is how the biplane models plug into the generic core
(:class:`orchestration.cosim.resolver.Resolver`): a model name (``BiplanePlant``) is the FMU built
by :mod:`orchestration.build` into ``fmu_dir`` (default ``fmus/build/``, built on demand when the
loader may build, else reported missing); in-process it is the block of ``components`` itself
(:func:`block_interface`, :class:`orchestration.block_instance.BlockInstance`). Values are
checked by the blocks' own rules (a parameter's declared range and choices, the block's set-up
checks such as the estimator's RK4 stability, an input signal's range), and a run's FMUs by their
build stamps: all from one build of ``components``, the one this process runs.
"""
from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import components
from components.catalog import MODELS, block_class
from components.parameters import ParameterError, describe, with_overrides

from . import build as builder
from .build import BuildError, check_same_build, modified_members, read_stamp
from .cosim.interface import Interface, InterfaceError, Variable
from .cosim.messages import short
from .cosim.names import suggest
from .cosim.resolver import VersionMismatch
from .cosim.scenario import Instance, ScenarioError, TimeTable
from .native_loader import CONFIG_NAME, PLATFORM_DIRS

#: FMI type of a parameter by the Python type of its default.
_PARAM_TYPES = {bool: "Boolean", int: "Integer", float: "Real", str: "String"}


def block_interface(model_name: str) -> Interface:
    """The interface of ``components`` block ``model_name`` as its FMU wrapper declares it.

    Inputs, outputs, then parameters; value references are positions in that order.
    """
    cls: Any = block_class(model_name)
    variables: dict[str, Variable] = {}

    def add(**kw: Any) -> None:
        variables[kw["name"]] = Variable(vr=len(variables), **kw)

    for causality, signals in (("input", cls.inputs), ("output", cls.outputs)):
        for sig in signals:
            starts = sig.starts()
            for i, name in enumerate(sig.element_names()):
                add(name=name, type="Real", causality=causality, start=starts[i],
                    unit=sig.element_unit(i), description=sig.description)
    for info in describe(cls.Params):
        type_ = _PARAM_TYPES[info.kind]
        defaults = info.default if info.size else (info.default,)
        for i, value in enumerate(defaults):
            name = f"{info.name}[{i + 1}]" if info.size else info.name
            add(name=name, type=type_, causality="parameter", variability="fixed", start=value,
                unit=info.unit, description=info.doc)
    feed = cls.feedthrough_signals()
    all_inputs = frozenset(v.name for v in variables.values() if v.causality == "input")
    depends: dict[str, frozenset[str] | None] = {}
    for sig in cls.outputs:
        for name in sig.element_names():
            depends[name] = all_inputs if sig.name in feed else frozenset()
    return Interface(model_name=model_name, variables=variables, depends=depends,
                     version=components.__version__)


#: The shipped scenarios (``orchestration/scenarios/``).
SCENARIO_DIR = Path(__file__).resolve().parent / "scenarios"


def shipped_scenarios() -> list[str]:
    """The names of the shipped scenarios and study files (``default``, ``paper/bsc_do``, ...).

    Returns
    -------
    list of str
        Their paths under ``orchestration/scenarios/`` without ``.toml``, sorted.
    """
    return sorted(p.relative_to(SCENARIO_DIR).with_suffix("").as_posix()
                  for p in SCENARIO_DIR.rglob("*.toml"))


def _shipped(arg: str) -> Path | None:
    """The shipped scenario ``arg`` names (``default``, ``default.toml``, ``paper/bsc_do``)."""
    if Path(arg).is_absolute() or ".." in Path(arg).parts:
        return None
    for candidate in (SCENARIO_DIR / arg, SCENARIO_DIR / f"{arg}.toml"):
        if candidate.is_file():
            return candidate
    return None


def scenario_file(arg: str) -> Path:
    """A scenario path, or a shipped scenario by name (``default``, ``default.toml``).

    Else ``arg`` as a path (for a caller that tries it as something else too).
    """
    p = Path(arg)
    if p.is_file():
        return p
    return _shipped(str(arg)) or p


class ScenarioNotFound(ScenarioError):
    """A scenario argument that is neither a file nor the name of a shipped scenario."""

    def __init__(self, arg: str):
        name = str(arg)[:-5] if str(arg).endswith(".toml") else str(arg)
        near = suggest(name, shipped_scenarios(), list_known=False)
        top = ", ".join(n for n in shipped_scenarios() if "/" not in n)
        message = (f"scenario '{arg}' not found: it is neither a file nor a shipped "
                   f"scenario{near} (shipped: {top}, paper/..., studies/...; see "
                   f"orchestration/scenarios/)")
        super().__init__([message])
        self.args = (message,)
        self._arg = arg

    def __reduce__(self) -> tuple[Any, ...]:
        return ScenarioNotFound, (self._arg,)

    def __str__(self) -> str:
        return str(self.args[0])


def find_scenario(arg: str | Path) -> Path:
    """The scenario file ``arg`` names: a path, or a shipped scenario by name.

    Every command resolves its scenario argument with this: ``default``, ``default.toml``,
    ``mass_change_ahc``, ``paper/bsc_do`` (``orchestration/scenarios/``), or any path to a
    TOML, ``.ssp`` or ``.ssd`` file (a file of that name in the current folder comes first).

    Parameters
    ----------
    arg : str or Path
        The argument as given.

    Returns
    -------
    Path
        The file.

    Raises
    ------
    ScenarioNotFound
        A relative path that is neither a file nor a shipped scenario; the message names the
        nearest shipped ones. An absolute path is returned as it is, for the loader to say
        why it cannot be read.
    """
    p = Path(arg)
    if p.is_file():
        return p
    shipped = _shipped(str(arg))
    if shipped is not None:
        return shipped
    if p.exists() or p.is_absolute():
        return p              # a folder, a missing file: the loader says why it cannot be read
    raise ScenarioNotFound(str(arg))


class ProjectResolver:
    """The biplane models: FMUs in ``fmu_dir`` (built on demand), blocks in-process.

    Parameters
    ----------
    fmu_dir : path, optional
        Where the FMUs named by model are built (default ``fmus/build/``).
    trust_modified : bool, optional
        Run an FMU of this project whose contents are not as its build left it (its members
        against its build stamp's digests); recorded in its stamp in the metadata. Default
        False: such an FMU is refused before any of its code runs.
    fmi : int, optional
        The FMI version of the FMUs named by model: 2 (``<Model>.fmu``, the default) or 3
        (``<Model>_fmi3.fmu``).
    """

    def __init__(self, fmu_dir: str | Path | None = None, trust_modified: bool = False,
                 fmi: int = 2):
        if fmi not in (2, 3):
            raise ValueError(f"ProjectResolver(fmi=...): FMI version {fmi!r}; expected 2 or 3")
        self.fmu_dir = Path(fmu_dir) if fmu_dir is not None else None
        self.trust_modified = trust_modified
        self.fmi = fmi

    def models(self) -> Sequence[str]:
        """The model names of the registry (:data:`components.catalog.MODELS`)."""
        return tuple(MODELS)

    def fmus(self, models: Sequence[str], build: bool) -> tuple[dict[str, Path], list[str]]:
        """The FMU file of each model (built first when ``build``), and the problems."""
        if build:
            paths = builder.ensure_built(self.fmu_dir, models, fmi=self.fmi)
            return dict(zip(models, (Path(p) for p in paths), strict=False)), []
        out, problems = {}, []
        for m in models:
            p = Path(builder.fmu_path(m, self.fmu_dir, self.fmi))
            if p.is_file():
                out[m] = p
            else:
                out_dir = f" --out {self.fmu_dir}" if self.fmu_dir is not None else ""
                out_dir += " --fmi 3" if self.fmi == 3 else ""
                problems.append(f"FMU of model '{m}' not found at {p} (not built yet): "
                                f"'biplane-cosim run' builds it on the way, or "
                                f"'biplane-cosim build{out_dir}' builds them all now")
        return out, problems

    def find_fmu(self, name: str) -> Path | None:
        """The built FMU of model ``name`` in ``fmu_dir``, if there is one."""
        p = Path(builder.fmu_path(name, self.fmu_dir, self.fmi))
        return p if p.is_file() else None

    def block_interface(self, model: str) -> Interface:
        """The interface of the block of ``model`` (:func:`block_interface`)."""
        return block_interface(model)

    def block_instance(self, name: str, interface: Interface) -> Any:
        """The block of ``model`` run in-process as instance ``name``."""
        # deferred: block_instance loads fmpy (76 ms); --help needs no block
        from .block_instance import BlockInstance
        return BlockInstance(name, interface)

    def input_range_problem(self, owner: str, model: str, variable: str,
                            value: float) -> str | None:
        """The block's declared range of the input (the same rule and wording as the FMU's)."""
        cls: Any = block_class(model)
        for sig in cls.inputs:
            names = sig.element_names()
            if variable in names:
                return sig.check(f"{owner} ({model})", names.index(variable), value)
        return None

    def parameter_problems(self, owner: str, model: str, values: Mapping[str, Any]) -> list[str]:
        """The values checked by the block's own parameter rules and its set-up checks.

        The rules are ranges and choices, the set-up checks the ESO and RK4 stability of the
        estimator and the inertia, as the FMU checks them at initialisation.
        """
        who = f"{owner} ({model})"
        cls: Any = block_class(model)
        try:
            checked = with_overrides(cls.Params, dict(values), who)
        except ParameterError as e:
            parts = str(e).split(f"; {who}")
            return [p if i == 0 else who + p for i, p in enumerate(parts)]
        try:
            cls(checked)
        except ParameterError as e:
            text = str(e)
            if text.startswith(f"{model}: "):
                text = text[len(model) + 2:]
            return [f"{who}: {text}"]
        except Exception as e:   # noqa: BLE001 - whatever the set-up makes of extreme values
            return [f"{who}: these parameter values cannot be used: {type(e).__name__}: {e}"]
        return []

    def warnings(self, instances: Mapping[str, Instance], timetables: Sequence[TimeTable],
                 driven: Mapping[tuple[str, str], str]) -> list[str]:
        """A warning for every mass given to a ``BiplanePlant`` that its thrust cannot hold up.

        A mass is bound, given by a time table, or its start value; the warning is for a weight m g
        that exceeds the plant's thrust limit ``thrust_max``: the vehicle cannot hold its altitude.
        (Masses from a connection are not known here.) And one for every FMU of this project that
        is not as its build left it (``run`` refuses it without ``--trust-modified``).
        """
        return self._weight_warnings(instances, timetables, driven) + \
            self._modified_warnings(instances)

    def _modified_warnings(self, instances: Mapping[str, Instance]) -> list[str]:
        out, seen = [], set()
        for inst in instances.values():
            if inst.path is None or inst.path in seen or self.trust_modified:
                continue
            seen.add(inst.path)
            try:
                changed = modified_members(inst.path)
            except BuildError:          # not one of this project's FMUs
                continue
            if changed:
                more = f"; and {len(changed) - 1} more" if len(changed) > 1 else ""
                out.append(f"instance '{inst.name}': {inst.path} is not as its build left it "
                           f"({changed[0]}{more}): 'run' refuses it without --trust-modified")
        return out

    def _weight_warnings(self, instances: Mapping[str, Instance],
                         timetables: Sequence[TimeTable],
                         driven: Mapping[tuple[str, str], str]) -> list[str]:
        out = []
        for inst in instances.values():
            if inst.model_name != "BiplanePlant":
                continue
            iface = inst.interface
            params = {k: v for k, v in inst.parameters.items()
                      if iface.variables[k].causality == "parameter"}
            try:
                plant: Any = block_class("BiplanePlant")
                p = with_overrides(plant.Params, params, inst.name)
            except Exception:      # noqa: BLE001 - already reported
                continue
            masses: list[tuple[float, float | None]] = []
            if "mass" in inst.parameters:
                masses.append((float(inst.parameters["mass"]), None))
            masses += [(m, t) for tt in timetables
                       if (tt.target, tt.variable) == (inst.name, "mass")
                       for t, m in zip(tt.times, tt.values, strict=False)]
            if not masses and (inst.name, "mass") not in driven and "mass" in iface.variables:
                start = iface.variables["mass"].start
                if start is not None:
                    masses.append((float(start), None))
            for m, t in masses:
                weight = m * p.g
                if weight > p.thrust_max:
                    when = f" (time table, from t = {short(t)} s)" if t is not None else ""
                    out.append(f"instance '{inst.name}': mass {short(m)} kg{when} weighs m g = "
                               f"{weight:.4g} N, more than the thrust limit thrust_max = "
                               f"{short(p.thrust_max)} N: the vehicle cannot hold its altitude")
                    break     # one warning per plant
        return out

    def check_fmus(self, paths: Sequence[Path]) -> dict[str, Any]:
        """Build stamps of the project's FMUs (those with one), checked to come from one build.

        All must come from one build of ``components``, and from the ``components`` this process
        runs (pythonfmu FMUs share one interpreter, so they all use the copy imported first);
        and each must hold what its build put in it (:func:`orchestration.build.modified_members`),
        unless :attr:`trust_modified`.
        """
        stamps: dict[str, Any] = {}
        for path in paths:
            if str(path) in stamps:
                continue
            try:
                stamps[str(path)] = read_stamp(path)
            except BuildError:
                stamps[str(path)] = None          # not one of this project's FMUs
        ours = [p for p, s in stamps.items() if s]
        try:
            check_same_build(ours)
        except BuildError as e:
            raise VersionMismatch(str(e)) from None
        loaded = components.source_digest()
        for p in ours:
            s = stamps[p]
            if s.get("components_digest") != loaded:
                raise VersionMismatch(
                    f"{p} was built from components {s.get('components_version')} (digest "
                    f"{s.get('components_digest')}), but this process runs components "
                    f"{components.__version__} (digest {loaded}) from "
                    f"{Path(components.__file__).resolve().parent}; pythonfmu FMUs use the "
                    f"components already imported. Rebuild the FMUs: biplane-cosim build")
        for p in ours:
            self._check_contents(p, stamps)
        return stamps

    def _check_contents(self, path: str, stamps: dict[str, Any]) -> None:
        changed = modified_members(path)
        if not changed:
            return
        if self.trust_modified:
            stamps[path] = {**stamps[path], "modified": changed, "trusted_modified": True}
            return
        shown = "; ".join(changed[:4]) + (f"; and {len(changed) - 4} more" if len(changed) > 4
                                          else "")
        raise InterfaceError(f"{path} is not as its build left it ({shown}): refused before any "
                             f"of its code runs. Rebuild it ('biplane-cosim build'), or pass "
                             f"--trust-modified to run it anyway (recorded in metadata.json)")

    def versions(self) -> dict[str, str]:
        """The version of ``components``, for the metadata."""
        return {"components": components.__version__}

    def prepare_process(self) -> None:
        """Import the installed pythonfmu before any FMU runs.

        A pythonfmu FMU carries its own copy of the package in its resources, and the first one
        imported would otherwise be the process's, from a temporary extraction folder removed after
        the run (seen: a later in-process build then made FMUs without a binary).
        """
        try:
            # deferred on purpose: this import is the method's job (the docstring says why)
            import pythonfmu  # noqa: F401
        except ImportError:
            pass

    def gil_safe(self, unzip_dir: Path) -> bool:
        """True for this project's FMUs, which call back only from the calling thread.

        Their binary, ``fmus/native/biplane_fmu.c``, writes ``biplane_loader.cfg`` beside it (in
        FMI 2.0's ``binaries/linux64`` or FMI 3.0's ``binaries/x86_64-linux``): they
        call the logger only from the calling thread and take the GIL with ``PyGILState_Ensure``, a
        cheap re-entry when it is held.
        """
        return any((Path(unzip_dir) / platform / CONFIG_NAME).is_file()
                   for platform in PLATFORM_DIRS.values())
