"""Model name -> block class: the one table that maps an FMU's model name to its component.

Used by the FMU build (which script wraps which block), by the in-process backend of the master
(run a scenario without FMI) and by the monolithic reference.
"""
from __future__ import annotations

import importlib
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from .block import Block

#: model name -> "module:Class" inside ``components`` (imported lazily).
MODELS: dict[str, str] = {
    "BiplanePlant": "components.plant:Plant",
    "BiplaneWind": "components.wind:Wind",
    "BiplaneTrajectory": "components.trajectory:Trajectory",
    "BiplaneEstimator": "components.estimator:Estimator",
    "BiplaneBSC": "components.controllers:BSC",
    "BiplaneITSMC": "components.controllers:ITSMC",
    "BiplaneHC": "components.controllers:HC",
    "BiplaneABSC": "components.controllers:ABSC",
    "BiplaneAHC": "components.controllers:AHC",
}


def block_class(model_name: str) -> type[Block]:
    """The block class of ``model_name``; raises KeyError listing the known names."""
    try:
        target = MODELS[model_name]
    except KeyError:
        raise KeyError(f"unknown model '{model_name}'; known models: {', '.join(MODELS)}") from None
    module, cls = target.split(":")
    return getattr(importlib.import_module(module), cls)
