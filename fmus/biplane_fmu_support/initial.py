"""The initial outputs of a block and what they depend on, for ``ModelStructure/InitialUnknowns``.

FMI 2.0 (section 2.2.8): an output whose value at initialisation depends on parameters or inputs
is ``initial="calculated"``, has no start value (the host reads it with ``fmi2GetReal`` in
initialisation mode) and is listed in ``ModelStructure/InitialUnknowns``, whose ``dependencies``
name the knowns (inputs, parameters) it may depend on (absent: all of them). An output that
depends on nothing may stay ``initial="exact"`` with its start value. :func:`initial_analysis`
decides this for every output of a block, at build time only.

What is published, and how it is known:

* **exact or calculated**: found by perturbation (below). An output is exact only if nothing
  tried moves it: no parameter, no input, no start time. Only outputs that are constant by
  construction are left (the plant's initial rates, the estimator's zeta2, zeta3 and dhat).
* **inputs**: an output of a direct-feedthrough signal (``Block.feedthrough_signals``) depends on
  every input, as ``ModelStructure/Outputs`` declares it (structural). Other outputs see the
  inputs only through ``Block.initialize`` and the first sample; which inputs they see is found
  by perturbation (the estimator's ``zeta1[i]`` starts at ``meas[i]``; nothing else).
* **parameters**: every calculated output is listed as depending on every parameter. This is not
  a measured dependency but the honest "may depend" FMI allows (parameters are all known before
  initialisation, so it costs a host nothing): perturbation finds most parameter dependencies
  but misses interactions (a random check at other points found the HC's ``cmd[2]`` moving with
  ``k5``, the BSC's ``cmd[3]`` with ``tilt_max``, the trajectory's ``yaw[1]`` with ``omega``,
  none of which the build's points had shown), and a short list would be a lie. So a
  feedthrough output, which depends on every input and every parameter, carries no
  ``dependencies`` attribute at all; a non-feedthrough one lists all parameters and only the
  inputs found.

The perturbation. The initialisation-mode outputs are computed as the FMU computes them (a fresh
:class:`~components.stepping.BlockStepper`: ``Block.initialize`` with the inputs and the sample
at the start time), once at a base point and once with each known changed alone to each of
several values inside its range (values that the block rejects are skipped). A known moves an
output if one of these changes it (exact float comparison; NaN equal to NaN). The base points are
the defaults (parameter defaults, input starts); the defaults with each other value of every
switch (a Boolean or a parameter with choices); seeded random points with every input moved
(uniformly within 0.1, 0.3, ... 100 times its scale, one magnitude per point, so that a limit
inactive at the input starts shows up), with many parameters moved at once (so that a parameter
that only matters once another one is changed, like ``noise_seed`` once the noise is on, shows
up), and with both. At every base point the start time is moved too: an output that changes
with it is calculated even if nothing else moves it (the trajectory's ``acc[2]`` is 0 at t = 0
for every shape, but not later). The points are deterministic (fixed seed), so a build is
reproducible; the FMU tests check the result at other random points through the FMU.
"""
from __future__ import annotations

import math
import random
from collections.abc import Sequence
from dataclasses import dataclass, fields
from typing import TYPE_CHECKING, Any

from components.parameters import in_range
from components.stepping import BlockStepper

from .variables import VarSpec, params_from_values, variable_specs

if TYPE_CHECKING:
    from components.block import Block

#: Seed of the random base points (fixed: the model description must not change between builds).
SEED = 20240611
#: Random base points with every input moved: one per magnitude (times max(1, |start|)).
INPUT_MAGNITUDES = (0.1, 0.3, 1.0, 3.0, 10.0, 100.0)
#: Random base points with many parameters moved at once.
RANDOM_PARAMETER_POINTS = 4
#: Random base points with every input moved (these magnitudes) and many parameters too.
MIXED_MAGNITUDES = (0.3, 1.0, 3.0, 0.3, 1.0, 3.0)
#: Start times tried besides 0, at every base point.
START_TIMES = (0.5, 3.7, 12.9, 41.3, 97.1, 150.3)


@dataclass(frozen=True)
class InitialAnalysis:
    """What :func:`initial_analysis` found for one block, per output (in output order).

    ``values[i]``: the output at the defaults (input starts, parameter defaults, start time 0).
    ``moved_by[i]``: value references of the inputs and parameters seen to move it.
    ``on_time[i]``: it changes with the start time. ``inputs[i]``: value references of the
    inputs it depends on (module documentation). ``parameters``, ``all_inputs``: value
    references of all parameters and of all inputs.
    """

    values: tuple[float, ...]
    moved_by: tuple[frozenset[int], ...]
    on_time: tuple[bool, ...]
    inputs: tuple[frozenset[int], ...]
    parameters: frozenset[int]
    all_inputs: frozenset[int]

    def calculated(self, i: int) -> bool:
        """Whether output ``i`` is ``initial="calculated"``."""
        return bool(self.moved_by[i]) or self.on_time[i] or bool(self.inputs[i])

    def dependencies(self, i: int) -> frozenset[int] | None:
        """The value references calculated output ``i`` depends on in ``InitialUnknowns``.

        Its inputs and every parameter; None when that is every known (no ``dependencies``
        attribute).
        """
        if self.inputs[i] == self.all_inputs:
            return None
        return self.inputs[i] | self.parameters


def _bounds(block_class: type[Block], spec: VarSpec) -> dict[str, Any]:
    if spec.causality == "input":
        assert spec.index is not None       # a signal element has its flat position
        flat = 0
        for sig in block_class.inputs:
            if flat <= spec.index < flat + sig.size:
                return sig.bounds()
            flat += sig.size
        return {}
    meta = next(f.metadata for f in fields(block_class.Params) if f.name == spec.field)
    return dict(meta)


def _candidates(spec: VarSpec, value: Any, bounds: dict[str, Any], full: bool) -> list[Any]:
    """Values to try instead of ``value`` (inside the known's range); fewer unless ``full``."""
    if spec.kind == "Boolean":
        return [not value]
    if spec.kind == "String":
        return [c for c in (bounds.get("choices") or ()) if c != value]
    out: list[float]
    if spec.kind == "Integer":
        n = int(value)
        out = [n + 1, n - 1, n + 2, 2 * n + 3, 0] if full else [n + 1, n - 1]
    else:
        v = float(value)
        if v != 0.0:
            out = [0.5 * v, 2.0 * v, -v, 0.1 * v, 10.0 * v, v + 1.0, v - 1.0] if full \
                else [0.5 * v, 2.0 * v, v + 1.0]
        else:
            out = [1.0, -1.0, 0.5, -0.5, 10.0, -10.0] if full else [1.0, -1.0, 0.5]
    keep = []
    for c in out:
        if c != value and c not in keep and in_range(c, bounds):
            keep.append(c)
    return keep


def _same(a: Sequence[float], b: Sequence[float]) -> list[bool]:
    return [x == y or (math.isnan(x) and math.isnan(y)) for x, y in zip(a, b)]


class _Probe:
    """Evaluates the initialisation-mode outputs of ``block_class`` at given variable values."""

    def __init__(self, block_class: type[Block]):
        self.cls = block_class
        self.specs = variable_specs(block_class)
        self.inputs = [s for s in self.specs if s.causality == "input"]
        self.params = [s for s in self.specs if s.causality == "parameter"]
        self.bounds = {s.vr: _bounds(block_class, s) for s in self.inputs + self.params}

    def block(self, values: Sequence[Any]) -> Any | None:
        try:
            return self.cls(params_from_values(self.cls, self.specs, values))
        except Exception:
            return None

    def outputs(self, values: Sequence[Any], block: Any = None, t0: float = 0.0,
                snapshot: Any = None) -> list[float] | None:
        """Outputs with the parameters and inputs of ``values``, or None if rejected.

        ``block`` is reused when given, its discrete state first reset to ``snapshot``.
        """
        try:
            if block is None:
                block = self.block(values)
                if block is None:
                    return None
            elif snapshot is not None:
                block.set_discrete_state(snapshot)
            st = BlockStepper(block, t0)
            st.u = [float(values[s.vr]) for s in self.inputs]
            st.initialize()
            y = [float(v) for v in st.outputs()]
        except Exception:
            return None
        return y

    def sweep(self, values: list[Any], full: bool, depends: list[set[int]],
              on_time: list[bool]) -> list[float] | None:
        """Add to ``depends`` what moving each known alone reveals; return the outputs.

        Each known (and the start time, into ``on_time``) is moved alone from ``values``; the
        outputs at ``values`` are returned, None if rejected.

        Each known (and the start time, into ``on_time``) is moved alone from ``values``; the
        outputs at ``values`` are None if rejected.
        """
        block = self.block(values)
        if block is None:
            return None
        snapshot = block.get_discrete_state()
        base = self.outputs(values, block, snapshot=snapshot)
        if base is None:
            return None
        for spec in self.params + self.inputs:
            reuse = spec.causality == "input"      # same parameters: the same block
            for c in _candidates(spec, values[spec.vr], self.bounds[spec.vr], full):
                moved = list(values)
                moved[spec.vr] = c
                y = (self.outputs(moved, block, snapshot=snapshot) if reuse
                     else self.outputs(moved))
                if y is None:
                    continue
                for i, same in enumerate(_same(base, y)):
                    if not same:
                        depends[i].add(spec.vr)
        for t0 in START_TIMES:
            y = self.outputs(values, t0=t0)
            if y is not None:
                for i, same in enumerate(_same(base, y)):
                    on_time[i] = on_time[i] or not same
        return base


#: :func:`initial_analysis` by block class (not ``functools.cache``: mypy checks a cached
#: function's ``type[Block]`` argument against Hashable through Block's unbound ``__hash__``).
_ANALYSES: dict[type[Block], InitialAnalysis] = {}


def initial_analysis(block_class: type[Block]) -> InitialAnalysis:
    """The initial outputs of ``block_class`` at its defaults and their dependencies.

    See the module documentation; worked out once per class.
    """
    analysis = _ANALYSES.get(block_class)
    if analysis is None:
        analysis = _ANALYSES[block_class] = _analyse(block_class)
    return analysis


class _Points:
    """The probe points beyond the defaults, drawn in a fixed order from one seeded generator.

    Every other value of every switch, then inputs moved, parameters moved, and both.
    """

    def __init__(self, probe: _Probe, defaults: list[Any]):
        self.probe, self.defaults, self.rng = probe, defaults, random.Random(SEED)

    def switches(self) -> list[list[Any]]:
        points = []
        for spec in self.probe.params:
            if spec.kind in ("Boolean", "String"):
                for c in _candidates(spec, self.defaults[spec.vr], self.probe.bounds[spec.vr],
                                     True):
                    point = list(self.defaults)
                    point[spec.vr] = c
                    points.append(point)
        return points

    def move_inputs(self, point: list[Any], magnitude: float) -> None:
        for spec in self.probe.inputs:
            start = float(self.defaults[spec.vr])
            scale = magnitude * max(1.0, abs(start))
            for _attempt in range(20):
                v = start + scale * self.rng.uniform(-1.0, 1.0)
                if in_range(v, self.probe.bounds[spec.vr]):
                    point[spec.vr] = v
                    break

    def move_parameters(self, point: list[Any]) -> bool:
        for _attempt in range(50):
            trial = list(point)
            for spec in self.probe.params:
                options = _candidates(spec, self.defaults[spec.vr], self.probe.bounds[spec.vr],
                                      False)
                if options and self.rng.random() < 0.5:
                    trial[spec.vr] = self.rng.choice(options)
            if self.probe.block(trial) is not None:
                point[:] = trial
                return True
        return False

    def all(self) -> list[list[Any]]:
        points = self.switches()
        for magnitude in INPUT_MAGNITUDES:          # inputs moved, parameters at the defaults
            point = list(self.defaults)
            self.move_inputs(point, magnitude)
            points.append(point)
        for _ in range(RANDOM_PARAMETER_POINTS):    # parameters moved, inputs at their starts
            point = list(self.defaults)
            if self.move_parameters(point):
                points.append(point)
        for magnitude in MIXED_MAGNITUDES:          # both
            point = list(self.defaults)
            self.move_inputs(point, magnitude)
            if self.move_parameters(point):
                points.append(point)
        return points


def _analyse(block_class: type[Block]) -> InitialAnalysis:
    """What :func:`initial_analysis` gives, computed."""
    probe = _Probe(block_class)
    defaults = [s.start for s in probe.specs]
    n_y = sum(s.size for s in block_class.outputs)
    depends: list[set[int]] = [set() for _ in range(n_y)]
    on_time = [False] * n_y
    base = probe.sweep(defaults, True, depends, on_time)
    if base is None:
        raise ValueError(f"{block_class.model_name}: the defaults give no initial outputs")
    for point in _Points(probe, defaults).all():
        probe.sweep(point, False, depends, on_time)

    feed = block_class.feedthrough_signals()
    all_inputs = frozenset(s.vr for s in probe.inputs)
    inputs: list[frozenset[int]] = []
    for sig in block_class.outputs:
        for i in range(len(inputs), len(inputs) + sig.size):
            inputs.append(all_inputs if sig.name in feed else frozenset(depends[i] & all_inputs))
    return InitialAnalysis(tuple(base), tuple(frozenset(d) for d in depends), tuple(on_time),
                           tuple(inputs), frozenset(s.vr for s in probe.params), all_inputs)
