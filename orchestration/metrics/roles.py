"""Which instance of a run plays which role of the loop, from the model registry.

The roles (``components.catalog.ROLES``: plant, wind, trajectory, estimator, controller) come
from the model each instance runs, as the run's metadata names it, never from the instance's
name; an instance whose model is not in the registry (an FMU of another tool) plays none.
"""
from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from components.catalog import MODELS, ROLES


def instance_roles(metadata: Mapping[str, Any]) -> dict[str, str]:
    """The instance of each role in a run.

    Parameters
    ----------
    metadata : mapping
        A run's metadata (``metadata.json``: its ``instances`` with each one's ``model``).

    Returns
    -------
    dict of str to str
        Role -> instance name: the first instance whose model has that role in the registry;
        a role no instance plays falls back to the instance of the role's own name
        (``"plant"``), as in results without metadata.
    """
    found: dict[str, str] = {}
    for name, info in (metadata.get("instances") or {}).items():
        model = (info or {}).get("model", "")
        role = MODELS[model].role if model in MODELS else None
        if role and role not in found:
            found[role] = name
    for role in ROLES:
        found.setdefault(role, role)
    return found


def model_of(metadata: Mapping[str, Any], instance: str) -> str:
    """The model name ``instance`` runs in a run (``""`` when the metadata does not say).

    Parameters
    ----------
    metadata : mapping
        A run's metadata.
    instance : str
        An instance name.

    Returns
    -------
    str
    """
    return str(((metadata.get("instances") or {}).get(instance) or {}).get("model") or "")


def is_adaptive(metadata: Mapping[str, Any], instance: str) -> bool:
    """Whether ``instance`` runs a controller of the registry that estimates 1/m.

    Parameters
    ----------
    metadata : mapping
        A run's metadata.
    instance : str
        The controller's instance name.

    Returns
    -------
    bool
        The registry's ``adaptive`` flag of its model; False for a model not in the registry.
    """
    m = MODELS.get(model_of(metadata, instance))
    return bool(m is not None and m.adaptive)
