"""pythonfmu 0.7 executes the FMU script again at every instantiation: what the slave class does
about it (:class:`SlaveMeta`, the metaclass of :class:`.slave.BlockSlave`).

For every instantiation pythonfmu's C layer (``findClass``) executes the FMU script again in its
module's namespace with fresh locals, walks the ``__mro__`` of every class it finds in those
locals for ``Fmi2Slave``, takes the class of that name from the module (so always the class made
at import), and

* releases one reference to the module's ``__dict__`` it never owned: a script that defines no
  function holds no other reference, so the second instantiation in a process crashed
  (measured: "Failed to instantiate model", then a segmentation fault). Each execution of the
  class statement compensates with one reference that is never given back (``Py_IncRef``:
  nothing grows; the dict's reference count stays constant, measured by the tests);
* never frees the list it makes of each ``__mro__``, nor the ``repr`` of each entry and its
  UTF-8 bytes: with a new class per execution, one class object and about 1 kB per
  instantiation stayed (measured);
* so when the class statement runs again like that and defines exactly what the module's class
  holds, it gives a stand-in (:func:`stand_in`, made once) instead of a new class: what
  pythonfmu keeps per instantiation is then a two-entry list and three small bytes objects
  (with the resources path it inserts into ``sys.path``: about 0.4 kB, measured by
  ``benchmarks/soak_fmus.py``).
"""
from __future__ import annotations

import ctypes
import sys
from abc import ABCMeta
from collections.abc import Callable
from typing import Any

from pythonfmu import Fmi2Slave


def _load_incref() -> Callable[[object], None] | None:
    """``Py_IncRef`` of this interpreter (None without ``ctypes.pythonapi``)."""
    try:
        incref = ctypes.pythonapi.Py_IncRef
        incref.argtypes = [ctypes.py_object]
        incref.restype = None
    except (AttributeError, OSError):      # no ctypes.pythonapi: hold references in a list
        return None
    return incref


_py_incref = _load_incref()
#: Fallback holder of the compensating references (only without ``ctypes.pythonapi``).
HELD_MODULE_DICTS: list[dict[str, Any]] = []


def compensate_module_dict_release(namespace: dict[str, Any]) -> None:
    """One reference to a script's module dict that is never given back (see the module
    documentation)."""
    if _py_incref is not None:
        _py_incref(namespace)
    else:
        HELD_MODULE_DICTS.append(namespace)


def same_class_body(existing: type, namespace: dict[str, Any]) -> bool:
    """Does ``namespace`` (a class body just executed) define exactly what ``existing`` holds?"""
    mine = vars(existing)
    try:
        return all(k in mine and (mine[k] is v or mine[k] == v)
                   for k, v in namespace.items() if k != "__qualname__")
    except Exception:
        return False


class StandInMeta(type):
    """Metaclass of the stand-ins of :class:`SlaveMeta`: a two-entry ``__mro__`` and a repr
    made once (pythonfmu keeps a copy of both per instantiation)."""

    short_mro: tuple[type, ...]
    repr_text: str

    @property
    def __mro__(cls) -> tuple[type, ...]:
        return cls.short_mro

    def __repr__(cls) -> str:
        return cls.repr_text


_STAND_INS: dict[type, StandInMeta] = {}
#: What stands for ``Fmi2Slave`` in the stand-ins' ``__mro__`` (the same repr, made once).
_FMI2SLAVE_ENTRY = StandInMeta("Fmi2Slave", (), {"__module__": Fmi2Slave.__module__})
_FMI2SLAVE_ENTRY.short_mro = (_FMI2SLAVE_ENTRY,)
_FMI2SLAVE_ENTRY.repr_text = type.__repr__(Fmi2Slave)


def stand_in(real: type) -> StandInMeta:
    """The class pythonfmu's ``findClass`` sees for ``real`` when it executes the script again
    (made once per FMU class): its ``__mro__`` is (itself, an entry whose repr is Fmi2Slave's),
    just what ``findClass`` looks for, and its name is the real class's, which ``findClass`` then
    takes from the module."""
    if real not in _STAND_INS:
        made = StandInMeta(real.__name__, (), {"__module__": real.__module__,
                                               "__qualname__": real.__qualname__})
        made.short_mro = (made, _FMI2SLAVE_ENTRY)
        made.repr_text = type.__repr__(real)
        _STAND_INS[real] = made
    return _STAND_INS[real]


class SlaveMeta(ABCMeta):
    """Metaclass of :class:`.slave.BlockSlave`: the re-executed class statement of an FMU
    script gives the stand-in of the class made at import (see the module documentation)."""

    def __new__(mcls, name: str, bases: tuple[type, ...], namespace: dict[str, Any],
                **kwargs: Any) -> Any:
        module = sys.modules.get(namespace.get("__module__", ""))
        frame = sys._getframe(1)
        # executed in the namespace of the module imported under that name (pythonfmu's case)
        in_module = module is not None and frame.f_globals is vars(module)
        script_class = in_module and any(isinstance(b, SlaveMeta) for b in bases)
        if script_class and module is not None:
            compensate_module_dict_release(vars(module))
            existing = getattr(module, name, None)
            if (isinstance(existing, mcls) and existing.__bases__ == bases
                    and existing.__qualname__ == namespace.get("__qualname__")
                    and same_class_body(existing, namespace)
                    and frame.f_locals is not frame.f_globals):     # fresh locals: findClass
                return stand_in(existing)
        return super().__new__(mcls, name, bases, namespace, **kwargs)
