"""The checks of the Python API's arguments (:mod:`orchestration.api`).

Two kinds of argument, two kinds of error, each naming the call, the argument, what it got and
what was expected:

- what goes into the scenario (times, steps, names, parameters, signals, connections, time
  tables) is a problem of the scenario: :class:`~orchestration.cosim.scenario.ScenarioError`,
  as the same value in a file would be. :class:`~orchestration.api.System`'s methods collect
  them and :meth:`~orchestration.api.System.build` reports them with every other problem;
  ``simulate(stop=...)`` raises at once.
- how to run it (``backend``, ``out_dir``, ``progress``, the flags) is a programming error:
  ``TypeError`` for the wrong type, ``ValueError`` for a wrong value.

A number is an ``int`` or a ``float``, never a ``bool`` (``stop=True`` is not 1 s), and must be
finite as a float (``10**400`` is not); a list of names is a list or tuple of strings, never a
string (``record("plant.state")`` is not the signals ``p``, ``l``, ...).
"""
from __future__ import annotations

import os
from collections.abc import Callable, Mapping
from typing import Any

from .cosim.checks import is_finite_number
from .cosim.messages import short

BACKENDS = ("fmu", "inprocess")


def _shown(value: Any) -> str:
    if isinstance(value, int) and not isinstance(value, bool):
        return short(value)
    text = repr(value)
    return f"{text[:60]}..." if len(text) > 60 else text


def _got(value: Any) -> str:
    return f"{type(value).__name__} {_shown(value)}"


def as_list(value: Any) -> Any:
    """``value`` as a list if it is an iterable other than a string or a mapping, else itself.

    So that a generator is read once, before it is checked.

    Parameters
    ----------
    value : object

    Returns
    -------
    list or object
    """
    if isinstance(value, (str, bytes, Mapping)) or not hasattr(value, "__iter__"):
        return value
    return list(value)


def number_problem(call: str, name: str, value: Any, unit: str = "s") -> str | None:
    """The problem with ``value`` as the number argument ``name`` of ``call``, or None.

    Parameters
    ----------
    call, name : str
        ``"simulate"``, ``"stop"``: named in the message.
    value : object
    unit : str
        What the number is in.

    Returns
    -------
    str or None
    """
    if is_finite_number(value):
        return None
    return (f"{call}({name}={_shown(value)}): {name} must be a finite number ({unit}; an int "
            f"or a float, not a bool); got {_got(value)}")


def names_problem(call: str, name: str, value: Any, what: str) -> str | None:
    """The problem with ``value`` as a list of strings (``what``), or None.

    Parameters
    ----------
    call, name : str
        Named in the message.
    value : object
        Must be a list or tuple of strings (any iterable of strings but a string).
    what : str
        What the strings are (``"signal names"``).

    Returns
    -------
    str or None
    """
    if isinstance(value, (str, bytes)):
        return (f"{call}({name}={_shown(value)}): {name} must be a list of {what}, not a "
                f"single {type(value).__name__} (write [{_shown(value)}])")
    if isinstance(value, Mapping) or not hasattr(value, "__iter__"):
        return f"{call}({name}=...): {name} must be a list of {what}; got {_got(value)}"
    bad = [v for v in value if not isinstance(v, str)]
    if bad:
        return (f"{call}({name}=...): {name} must be a list of {what}; its item {_got(bad[0])} "
                f"is not a string")
    return None


def text_problem(call: str, name: str, value: Any) -> str | None:
    """The problem with ``value`` as the string argument ``name``, or None.

    Parameters
    ----------
    call, name : str
    value : object

    Returns
    -------
    str or None
    """
    if isinstance(value, str):
        return None
    return f"{call}({name}=...): {name} must be a string; got {_got(value)}"


def numbers_problem(call: str, name: str, value: Any) -> str | None:
    """The problem with ``value`` as a list of numbers, or None.

    Parameters
    ----------
    call, name : str
    value : object

    Returns
    -------
    str or None
    """
    if isinstance(value, (str, bytes, Mapping)) or not hasattr(value, "__iter__"):
        return f"{call}({name}=...): {name} must be a list of numbers; got {_got(value)}"
    return None


def mapping_problem(call: str, name: str, value: Any) -> str | None:
    """The problem with ``value`` as an optional dict with string keys, or None.

    Parameters
    ----------
    call, name : str
    value : object

    Returns
    -------
    str or None
    """
    if value is None:
        return None
    if not isinstance(value, Mapping):
        return f"{call}({name}=...): {name} must be a dict of names to values; got {_got(value)}"
    bad = [k for k in value if not isinstance(k, str)]
    if bad:
        return f"{call}({name}=...): {name} has the key {_got(bad[0])}, not a name (a string)"
    return None


def path_problem(call: str, name: str, value: Any) -> str | None:
    """The problem with ``value`` as a file path or model name (str or path), or None.

    Parameters
    ----------
    call, name : str
    value : object

    Returns
    -------
    str or None
    """
    if isinstance(value, (str, os.PathLike)):
        return None
    return f"{call}({name}=...): {name} must be a path or a name (str or Path); got {_got(value)}"


def check_flag(call: str, name: str, value: Any) -> None:
    """Raise TypeError unless ``value`` is a bool.

    Parameters
    ----------
    call, name : str
    value : object
    """
    if not isinstance(value, bool):
        raise TypeError(f"{call}({name}=...): {name} must be True or False; got {_got(value)}")


def check_path(call: str, name: str, value: Any, optional: bool = True) -> None:
    """Raise TypeError unless ``value`` is a str or path (or None when ``optional``).

    Parameters
    ----------
    call, name : str
    value : object
    optional : bool
    """
    if value is None and optional:
        return
    problem = path_problem(call, name, value)
    if problem:
        raise TypeError(problem)


def check_backend(call: str, value: Any) -> None:
    """Raise TypeError or ValueError unless ``value`` is one of :data:`BACKENDS`.

    Parameters
    ----------
    call : str
    value : object
    """
    if not isinstance(value, str):
        raise TypeError(f"{call}(backend=...): backend must be 'fmu' or 'inprocess'; got "
                        f"{_got(value)}")
    if value not in BACKENDS:
        raise ValueError(f"{call}(backend={_shown(value)}): backend must be 'fmu' or "
                         f"'inprocess'")


def check_callable(call: str, name: str, value: Callable[..., Any] | None) -> None:
    """Raise TypeError unless ``value`` is None or callable.

    Parameters
    ----------
    call, name : str
    value : object
    """
    if value is not None and not callable(value):
        raise TypeError(f"{call}({name}=...): {name} must be a function or None; got "
                        f"{_got(value)}")
