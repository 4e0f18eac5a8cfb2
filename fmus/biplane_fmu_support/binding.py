"""What the FMU's native binary calls: one instance made, and the callables of its FMI calls.

The binary (``fmus/native/biplane_fmu.c``) is the FMU's only library. At ``fmi2Instantiate``
(and ``fmi2Reset``) it puts the FMU's ``resources`` folder first on ``sys.path``, imports this
module and calls :func:`instantiate`; it then calls the returned callables directly, one per
FMI function, in the order of :data:`CALLS`, and passes on the slave's log queue after each call.
The FMI 3.0 front end (``fmus/native/biplane_fmu3.c``) does the same through
:func:`instantiate_fmi3`: the same slave and callables, its messages naming FMI 3.0 functions.
"""
from __future__ import annotations

import importlib
import traceback
import weakref
from collections.abc import Callable
from pathlib import Path
from typing import Any

from . import fmi3, interrupts, status
from .errors import InitializationError
from .slave import BlockSlave
from .stamp import StampMismatch

#: The FMI calls, in the order the binary indexes the callables :func:`instantiate` returns.
CALLS = ("setup_experiment", "enter_initialization_mode", "exit_initialization_mode",
         "terminate", "do_step", "set_real", "get_real", "set_integer", "get_integer",
         "set_boolean", "get_boolean", "set_string", "get_string", "get_fmu_state",
         "set_fmu_state", "state_to_bytes", "state_from_bytes", "status")
#: The slave of each live instance, by the address of its ``fmi2Component`` (what a Python
#: host such as fmpy holds): how a Python host or a test inspects an instance's slave.
LIVE: weakref.WeakValueDictionary[int, BlockSlave] = weakref.WeakValueDictionary()
#: Failures of instantiation whose message says it all (others come with their traceback).
EXPECTED = (StampMismatch, InitializationError, LookupError, OSError, ImportError)
#: The module that pythonfmu's builder names in ``resources/slavemodule.txt``.
SCRIPT_NAME_FILE = "slavemodule.txt"


def slave_class(resources: Path, model_identifier: str) -> type[BlockSlave]:
    """The slave class of the FMU whose ``resources`` folder is given.

    It is the class named ``model_identifier`` in the FMU script that ``resources/slavemodule.txt``
    names.
    """
    module_name = (resources / SCRIPT_NAME_FILE).read_text(encoding="utf-8").strip()
    module = importlib.import_module(module_name)
    cls = getattr(module, model_identifier, None)
    if not (isinstance(cls, type) and issubclass(cls, BlockSlave)):
        raise LookupError(f"the FMU script {module_name}.py in {resources} defines no slave "
                          f"class {model_identifier!r}")
    return cls


def calls(slave: BlockSlave) -> tuple[Callable[..., Any], ...]:
    """The callables of :data:`CALLS` for ``slave``."""
    cls = type(slave)
    set_real, get_real, do_step = slave._fast_path_calls()
    return (slave.setup_experiment, slave.enter_initialization_mode,
            slave.exit_initialization_mode, slave.terminate, do_step, set_real, get_real,
            slave.set_integer, slave.get_integer, slave.set_boolean, slave.get_boolean,
            slave.set_string, slave.get_string, slave._get_fmu_state, slave._set_fmu_state,
            cls._fmu_state_to_bytes, cls._fmu_state_from_bytes,
            lambda: status.answer(slave))


Made = tuple[BlockSlave, list[Any], tuple[Callable[..., Any], ...]]


def instantiate(resources: str, model_identifier: str, instance_name: str, guid: str,
                visible: bool, component: int = 0, fmi_version: int = 2) -> Made | str:
    """A new slave for ``fmi2Instantiate``: ``(slave, log queue, calls)``, or the reason why not.

    The reason is text, when there is no slave (the binary reports it and returns NULL).

    Parameters
    ----------
    resources : str
        The FMU's ``resources`` folder, a plain path.
    model_identifier : str
        The FMU's model identifier (the name of its binary and of its slave class).
    instance_name, guid : str
        As the host passed them; the GUID is checked against the FMU's own.
    visible : bool
        The host's ``visible`` argument.
    component : int
        The address of the binary's instance (the host's ``fmi2Component``), the key in
        :data:`LIVE`.
    fmi_version : int
        2, or 3 for the FMI 3.0 front end (:func:`instantiate_fmi3`).
    """
    call = "fmi2Instantiate" if fmi_version == 2 else fmi3.NAMES["fmi2Instantiate"]
    try:
        cls = slave_class(Path(resources), model_identifier)
        slave = cls(instance_name=instance_name, resources=resources, visible=bool(visible))
    except EXPECTED as e:
        return f"{model_identifier} (instance '{instance_name}'): {call} failed: {e}"
    except Exception:
        return (f"{model_identifier} (instance '{instance_name}'): {call} failed:\n"
                f"{traceback.format_exc()}")
    if fmi_version == 3:
        slave._fmi3 = True
    status.announce(slave, guid)
    LIVE[component] = slave
    made = slave, slave.log_queue, calls(slave)
    if interrupts.PENDING:
        interrupts.pass_on(slave, "fmi2Instantiate")
    return made


def instantiate_fmi3(resources: str, model_identifier: str, instance_name: str,
                     token: str, visible: bool, component: int = 0) -> Made | str:
    """A new slave for ``fmi3InstantiateCoSimulation``: :func:`instantiate` for FMI 3.0.

    ``token`` is the host's ``instantiationToken`` (checked as the GUID is); the slave's messages
    name the FMI 3.0 functions (:func:`.fmi3.rename`).
    """
    return instantiate(resources, model_identifier, instance_name, token, visible, component,
                       fmi_version=3)


interrupts.register_slave_file(__file__)
