"""The model registry: every model the project packages as an FMU, declared once.

Each :class:`Model` names its block (``"module:Class"`` inside ``components``, imported on first
use), its role in the loop and its plot label; the model name itself is the block's
``model_name``, written once, on the block. The FMU build makes one FMU per entry (its script is
generated from the entry: :meth:`Model.script_source`), the in-process backend and the reference
find blocks here, the plots find each instance's role, the paper's loops their controllers.

Adding a controller: a module in ``components/controllers/`` with the block, one entry below
(``CONTRIBUTING.md`` has the steps).
"""
from __future__ import annotations

import importlib
from dataclasses import dataclass
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from .block import Block

#: The roles of the paper's loop; an instance's role decides what the plots and metrics read.
ROLES = ("plant", "wind", "trajectory", "estimator", "controller")


@dataclass(frozen=True)
class Model:
    """One model of the registry.

    Parameters
    ----------
    name : str
        The model name: the FMU's model identifier and its slave class (the block's
        ``model_name``; :func:`check` holds them equal).
    block : str
        ``"module:Class"`` of the block inside ``components``.
    role : str
        One of :data:`ROLES`.
    label : str
        Short label in plots and tables (``"HC"``).
    adaptive : bool
        A controller that estimates 1/m (its ``lambda_hat`` output adapts).
    """

    name: str
    block: str
    role: str
    label: str
    adaptive: bool = False

    @property
    def script_name(self) -> str:
        """The FMU script's module name: ``BiplanePlant`` -> ``biplane_plant``.

        It is unique per model: two FMU scripts of one name clash in one process.
        """
        return "biplane_" + self.name.removeprefix("Biplane").lower()

    def block_class(self) -> type[Block]:
        """The block class (imported on first use)."""
        module, cls = self.block.split(":")
        return getattr(importlib.import_module(module), cls)

    def script_source(self) -> str:
        """The FMU script pythonfmu builds this model's FMU from: a thin slave over the block."""
        module, cls = self.block.split(":")
        return (f'"""FMU script of {self.name} ({self.block}), generated from '
                f'components.catalog."""\n'
                f"import biplane_fmu_support\n"
                f"import {module}\n\n\n"
                f"class {self.name}(biplane_fmu_support.BlockSlave):\n"
                f"    block_class = {module}.{cls}\n")


#: Every model, by name, in build order.
MODELS: dict[str, Model] = {m.name: m for m in (
    Model("BiplanePlant", "components.plant:Plant", "plant", "plant"),
    Model("BiplaneWind", "components.wind:Wind", "wind", "wind"),
    Model("BiplaneTrajectory", "components.trajectory:Trajectory", "trajectory", "reference"),
    Model("BiplaneEstimator", "components.estimator:Estimator", "estimator", "ESO + DO"),
    Model("BiplaneBSC", "components.controllers:BSC", "controller", "BSC"),
    Model("BiplaneITSMC", "components.controllers:ITSMC", "controller", "ITSMC"),
    Model("BiplaneHC", "components.controllers:HC", "controller", "HC"),
    Model("BiplaneABSC", "components.controllers:ABSC", "controller", "ABSC", adaptive=True),
    Model("BiplaneAHC", "components.controllers:AHC", "controller", "AHC", adaptive=True),
)}


def model(name: str) -> Model:
    """The registry entry of ``name``; raises KeyError listing the known names."""
    try:
        return MODELS[name]
    except KeyError:
        raise KeyError(f"unknown model '{name}'; known models: {', '.join(MODELS)}") from None


def block_class(model_name: str) -> type[Block]:
    """The block class of ``model_name``; raises KeyError listing the known names."""
    return model(model_name).block_class()


def of_role(role: str) -> list[Model]:
    """The models of ``role`` (one of :data:`ROLES`), in registry order."""
    if role not in ROLES:
        raise ValueError(f"unknown role '{role}'; expected one of {', '.join(ROLES)}")
    return [m for m in MODELS.values() if m.role == role]


def check() -> list[str]:
    """What is wrong with the registry (empty when nothing).

    Unknown roles, duplicate labels or script names, a block whose ``model_name`` is not its entry's
    name.
    """
    problems = []
    for m in MODELS.values():
        if m.role not in ROLES:
            problems.append(f"{m.name}: unknown role '{m.role}'")
        cls_name = m.block_class().model_name
        if cls_name != m.name:
            problems.append(f"{m.name}: its block {m.block} says model_name = {cls_name!r}")
    for attr in ("label", "script_name"):
        values = [getattr(m, attr) for m in MODELS.values()]
        problems += [f"two models share the {attr} {v!r}" for v in set(values)
                     if values.count(v) > 1]
    return problems
