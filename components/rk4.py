"""The classical Runge-Kutta step, the one integration rule of every block.

:class:`components.stepping.BlockStepper` integrates a block with it (:mod:`components.fusion`
generates the same operations fused with a block's derivative); here alone so that both use it
without importing each other.
"""
from __future__ import annotations

from collections.abc import Callable, Sequence


def rk4_step(f: Callable[[float, Sequence[float]], Sequence[float]], t: float,
             x: Sequence[float], h: float) -> list[float]:
    """One classical Runge-Kutta step of ``x' = f(t, x)``.

    k1 = f(t, x), k2 = f(t + h/2, x + h/2 k1), k3 = f(t + h/2, x + h/2 k2), k4 = f(t + h, x + h k3),
    x(t + h) = x + h/6 (k1 + 2 (k2 + k3) + k4). The step of a block without a ``held_system``;
    :func:`components.fusion.rk4_fused` makes the same operations, in the same order, fused with
    a block's ``rhs``.

    Parameters
    ----------
    f : callable
        ``f(t, x)``, the derivative as any sequence of ``len(x)`` floats.
    t : float
        Time at the start of the step.
    x : sequence of float
        State at ``t``.
    h : float
        Step size.

    Returns
    -------
    list of float
        The state at ``t + h``.
    """
    hh = 0.5 * h
    k1 = f(t, x)
    k2 = f(t + hh, [a + hh * b for a, b in zip(x, k1)])
    k3 = f(t + hh, [a + hh * b for a, b in zip(x, k2)])
    k4 = f(t + h, [a + h * b for a, b in zip(x, k3)])
    h6 = h / 6.0
    return [a + h6 * (b1 + 2.0 * (b2 + b3) + b4) for a, b1, b2, b3, b4 in zip(x, k1, k2, k3, k4)]
