"""The one interface every component implements: a continuous-time block with sampled updates.

A block is ``x' = f(t, x, u)``, ``y = g(t, x, u)`` over flat lists of floats (plain floats are
faster than small numpy arrays in a per-step loop), plus optional discrete updates at sample
instants ``t0 + k * sample_period`` (held white noise of the wind, sensor noise). Inputs and
outputs are declared as named vector :class:`Signal` s; their concatenation, in declaration order,
is the flat ``u`` and ``y``. Parameters are a frozen dataclass (``Params``) of
:func:`components.parameters.param` fields.

The same block is run three ways: inside an FMU (``fmus/``), stepped in-process with its inputs
held over each communication step (:class:`components.stepping.BlockStepper`), and integrated
jointly with the other blocks as one closed loop (``orchestration.paper.closed_loop``).
"""
from __future__ import annotations

import struct
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, ClassVar

from .parameters import range_problem, range_text, validate


@dataclass(frozen=True)
class Signal:
    """A named vector input or output of a block.

    ``size`` 1 is a scalar (FMI name ``name``); larger sizes become ``name[1]`` .. ``name[size]``.
    ``labels`` name the elements (e.g. ``("phi", "theta", "psi", "z", "x", "y")``) and ``units``
    gives one unit per element when they differ (else ``unit`` applies to all).

    ``gt``, ``ge``, ``lt``, ``le`` give the allowed range of every element of an input, with the
    meaning and wording of :func:`components.parameters.param` (strictly greater than, greater or
    equal, ...; None: unbounded). One declaration serves everyone: the FMU declares it as
    ``min``/``max``, checks the inputs against it at initialisation and before each step, and the
    scenario loader checks bound values and time tables against it.
    """

    name: str
    size: int
    unit: str
    description: str
    start: float | tuple[float, ...] = 0.0
    labels: tuple[str, ...] = ()
    units: tuple[str, ...] = ()
    gt: float | None = None
    ge: float | None = None
    lt: float | None = None
    le: float | None = None

    def bounds(self) -> dict[str, float | None]:
        """The range as a mapping ``gt``, ``ge``, ``lt``, ``le``.

        This is the form of a parameter's metadata.
        """
        return {"gt": self.gt, "ge": self.ge, "lt": self.lt, "le": self.le}

    def bounded(self) -> bool:
        """Whether the signal declares a range."""
        return any(v is not None for v in self.bounds().values())

    def range_text(self) -> str:
        """The allowed range as text, ``(0.0, inf)`` ("" for an unbounded signal)."""
        return range_text(self.bounds()) if self.bounded() else ""

    def check(self, owner: str, i: int, value: float) -> str | None:
        """The message for element ``i`` (0-based) = ``value`` outside the range, or None.

        The message names ``owner``, the element's FMI name, the value and the range.
        """
        if not self.bounded():
            return None
        return range_problem(owner, "input", self.element_names()[i], value, self.bounds(),
                             self.element_unit(i))

    def starts(self) -> list[float]:
        """Start value of every element."""
        if isinstance(self.start, tuple):
            return [float(v) for v in self.start]
        return [float(self.start)] * self.size

    def element_unit(self, i: int) -> str:
        """Unit of element ``i`` (0-based)."""
        return self.units[i] if self.units else self.unit

    def element_names(self) -> list[str]:
        """FMI structured names: ``name`` or ``name[1]`` .. ``name[n]`` (1-based)."""
        if self.size == 1:
            return [self.name]
        return [f"{self.name}[{i + 1}]" for i in range(self.size)]


def offsets(signals: Sequence[Signal]) -> dict[str, slice]:
    """Slices of each signal in the flat vector made of ``signals``."""
    out, i = {}, 0
    for s in signals:
        out[s.name] = slice(i, i + s.size)
        i += s.size
    return out


class Block:
    """Base class of every component.

    Subclasses set ``Params``, ``inputs``, ``outputs`` and implement :meth:`held_system` (or
    :meth:`derivatives`) and :meth:`output` (and :meth:`sample` when ``sample_period`` is
    set). Derived constants are computed once in :meth:`setup`. Anything a block keeps besides
    ``x`` (held noise, a random generator) must be returned by :meth:`get_discrete_state` and
    restored by :meth:`set_discrete_state` so that FMU state save/restore is exact.
    """

    #: Model name, also the FMU's model name (e.g. ``"BiplanePlant"``).
    model_name: ClassVar[str] = "Block"
    Params: ClassVar[type]
    inputs: ClassVar[tuple[Signal, ...]] = ()
    outputs: ClassVar[tuple[Signal, ...]] = ()
    #: Names of the continuous states, in order (their count is the state size).
    state_names: ClassVar[tuple[str, ...]] = ()
    #: Does ``output`` read ``u``? (False lets a master break algebraic loops.)
    direct_feedthrough: ClassVar[bool] = True
    #: The output signals that depend on ``u`` when only some do (None: all of them if
    #: ``direct_feedthrough``, else none). The plant's state does not depend on its commands,
    #: its applied (saturated) commands do.
    feedthrough_outputs: ClassVar[tuple[str, ...] | None] = None
    #: Period of the discrete update :meth:`sample`, in s; None for a purely continuous block.
    sample_period: float | None = None
    #: Largest internal integration step, in s (blocks override from their Params).
    max_step: float = 1e-3
    #: Names the ``rhs`` of :meth:`held_system` unpacks from a constant argument that are 0.0
    #: for this block's parameters (set in :meth:`setup`): the fused step leaves their products
    #: out (:func:`components.fusion.rk4_fused`).
    zero_constants: frozenset[str] = frozenset()
    #: Equations implemented, for the FMU documentation page (Markdown).
    equations: ClassVar[str] = ""

    def __init__(self, params: Any = None):
        self.p = params if params is not None else self.Params()
        validate(self.p, self.model_name)
        self.n_u = sum(s.size for s in self.inputs)
        self.n_y = sum(s.size for s in self.outputs)
        self.setup()

    # -- to override ---------------------------------------------------------------------------
    def setup(self) -> None:
        """Compute derived constants from ``self.p`` (called once by ``__init__``)."""

    def initial_state(self) -> list[float]:
        """Continuous state at the start time."""
        return [0.0] * len(self.state_names)

    def initialize(self, t: float, x: list[float], u: Sequence[float]) -> list[float]:
        """Adjust the initial state to the initial inputs.

        For example an observer starting at the first measurement. Called once, after the initial
        inputs are known.
        """
        return x

    def derivatives(self, t: float, x: Sequence[float], u: Sequence[float]) -> list[float]:
        """State derivative ``x' = f(t, x, u)``.

        It is ``rhs(t, x, *args)`` of :meth:`held_system`; blocks without one override this ([] for
        a block without states).
        """
        system = self.held_system(u)
        if system is None:
            return []
        rhs, args = system
        return list(rhs(t, x, *args))

    def held_system(self, u: Sequence[float]) -> tuple[Callable[..., Sequence[float]],
                                                       tuple[Any, ...]] | None:
        """The state derivative with the inputs held at ``u``, as ``(rhs, args)``, or None.

        ``rhs(t, x, *args)`` is a module-level function and ``args`` the terms it reads (computed
        once per step from ``u``). None (the default) means :meth:`derivatives` is integrated.

        :class:`components.stepping.BlockStepper` integrates it with the RK4 step fused with
        ``rhs`` (:func:`components.fusion.rk4_fused`: one generated function per ``rhs`` and
        state size, the numbers of :func:`components.stepping.rk4_step` over ``rhs``), so
        ``rhs`` is written in the form that module documents.
        """
        return None

    def output(self, t: float, x: Sequence[float], u: Sequence[float]) -> list[float]:
        """Outputs ``y = g(t, x, u)`` as one flat list (order of ``outputs``)."""
        raise NotImplementedError

    def sample(self, k: int, t: float, x: list[float]) -> list[float]:
        """Discrete update at sample instant ``k`` (time ``t``); returns the new ``x``."""
        return x

    def post_step(self, x: list[float]) -> list[float]:
        """Project the state after each internal integration step (e.g. parameter bounds)."""
        return x

    def get_discrete_state(self) -> Any:
        """A copyable snapshot of everything the block keeps besides ``x``."""
        return None

    def set_discrete_state(self, state: Any) -> None:
        """Restore what :meth:`get_discrete_state` returned."""

    # -- helpers -------------------------------------------------------------------------------
    def input_starts(self) -> list[float]:
        """Flat list of the inputs' start values."""
        return [v for s in self.inputs for v in s.starts()]

    @classmethod
    def feedthrough_signals(cls) -> frozenset[str]:
        """Names of the output signals that depend directly on the inputs."""
        if cls.feedthrough_outputs is not None:
            return frozenset(cls.feedthrough_outputs)
        return frozenset(s.name for s in cls.outputs) if cls.direct_feedthrough else frozenset()

    @classmethod
    def output_index(cls, name: str) -> slice:
        """Slice of output signal ``name`` in the flat output list."""
        return offsets(cls.outputs)[name]


class HeldNoise:
    """Mixin for blocks holding seeded white noise between sample instants.

    The block keeps ``self.rng`` (a standard-library ``random.Random``) and ``self.noise`` (the
    held values, a list); this makes both part of the state saved and restored with the FMU
    state. The saved state is plain data that survives a JSON round trip: ``Random.getstate()``
    is (version, 625 unsigned 32-bit words of the Mersenne Twister, the cached second Gaussian
    of ``gauss`` or None), saved as ``{"version": int, "words": str, "gauss_next": float or
    None}`` with the words packed little-endian as one hex string (cheaper to copy and serialise
    than 625 separate ints: ``docs/performance.md``, 'The blocks').
    """

    rng: Any
    noise: list[float]

    def get_discrete_state(self) -> Any:
        """The held noise and the generator's state, as plain data (class documentation)."""
        version, words, gauss_next = self.rng.getstate()
        return {"noise": list(self.noise),
                "rng": {"version": version, "gauss_next": gauss_next,
                        "words": struct.pack(f"<{len(words)}I", *words).hex()}}

    def set_discrete_state(self, state: Any) -> None:
        """Restore the noise and the generator from :meth:`get_discrete_state`'s data."""
        self.noise = [float(v) for v in state["noise"]]
        rng = state["rng"]
        raw = bytes.fromhex(rng["words"])
        words = struct.unpack(f"<{len(raw) // 4}I", raw)
        gauss_next = rng["gauss_next"]
        self.rng.setstate((int(rng["version"]), words,
                           None if gauss_next is None else float(gauss_next)))
