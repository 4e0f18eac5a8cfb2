"""The FMU instance of an FMU's FMI version: FMI 2.0 or its FMI 3.0 adapter."""
from __future__ import annotations

from typing import Any

from .fmu_instance import FmuInstance
from .fmu_instance3 import Fmu3Instance
from .interface import Interface


def open_instance(name: str, interface: Interface, unzip_dir: Any,
                  gil_safe: bool = False) -> FmuInstance:
    """The instance of an extracted FMU for its FMI version (its library loaded, not instantiated).

    Parameters
    ----------
    name : str
        Instance name.
    interface : Interface
        Its model description (FMI 2.0 or 3.0).
    unzip_dir : path
        Where the FMU was extracted.
    gil_safe : bool
        May the native loop call it with the GIL held (``FmuInstance.gil_safe``).

    Returns
    -------
    FmuInstance
        An :class:`~orchestration.cosim.fmu_instance.FmuInstance` for FMI 2.0, a
        :class:`~orchestration.cosim.fmu_instance3.Fmu3Instance` for FMI 3.0.
    """
    if interface.fmi_version.startswith("3."):
        return Fmu3Instance(name, interface, unzip_dir, gil_safe=gil_safe)
    return FmuInstance(name, interface, unzip_dir, gil_safe=gil_safe)
