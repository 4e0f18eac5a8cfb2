"""The command-line options that change a scenario's instances, shared by every subcommand.

``--use INSTANCE=MODEL`` (another model for an instance: a model name or a path to a ``.fmu``)
and ``--step`` (``S``: the base step; ``INSTANCE=S``: an instance's communication step), as
``run``, ``validate``, ``export`` and ``sweep`` take them; they become
:attr:`~orchestration.cosim.scenario.Overrides.use` and
:attr:`~orchestration.cosim.scenario.Overrides.steps`.
"""
from __future__ import annotations

import argparse
from collections.abc import Sequence

STEP_HELP = ("S: the base step, s (overrides the file); INSTANCE=S: that instance's "
             "communication step, a whole multiple of the base step (repeatable)")
USE_HELP = ("replace an instance's model, keeping its connections (checked against the new "
            "model); its parameters become the new model's defaults unless --set (repeatable)")


def step_value(text: str) -> float | str:
    """A ``--step`` value: a base step (a float) or ``INSTANCE=S`` (the text, checked later).

    Parameters
    ----------
    text : str
        The option's value.

    Returns
    -------
    float or str
        The base step, s, or the ``INSTANCE=S`` text.

    Raises
    ------
    argparse.ArgumentTypeError
        Neither a number nor ``INSTANCE=S``.
    """
    if "=" in text:
        return text
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected a base step in s (0.001) or INSTANCE=S for an instance's communication "
            f"step (controller=0.005), got '{text}'") from None


def add_instance_options(p: argparse.ArgumentParser, base_step: bool = True) -> None:
    """Add ``--use`` and ``--step`` to ``p``.

    Parameters
    ----------
    p : argparse.ArgumentParser
        A subcommand's parser.
    base_step : bool
        Whether ``--step S`` (the base step) is allowed besides ``--step INSTANCE=S``.
    """
    p.add_argument("--use", action="append", default=[], metavar="INSTANCE=MODEL",
                   help=USE_HELP)
    p.add_argument("--step", action="append", default=[], type=step_value,
                   metavar="S | INSTANCE=S" if base_step else "INSTANCE=S",
                   help=STEP_HELP if base_step else
                   "an instance's communication step, s, a whole multiple of the base step "
                   "(repeatable)")


def split_steps(values: Sequence[float | str] | None) -> tuple[float | None, list[str]]:
    """The ``--step`` values as (the base step or None, the ``INSTANCE=S`` items).

    Parameters
    ----------
    values : sequence
        What :func:`step_value` gave for each ``--step``.

    Returns
    -------
    tuple
        The last base step given (None without one) and the per-instance items in order.
    """
    base = None
    per_instance = []
    for v in values or ():
        if isinstance(v, str):
            per_instance.append(v)
        else:
            base = v
    return base, per_instance
