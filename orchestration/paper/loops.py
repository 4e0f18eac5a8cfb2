"""The paper's closed loop (Fig. 2) wired from components, for tests and the monolithic reference.

The wiring is the one of ``docs/architecture.md``, read from the scenario the paper's runs extend
(:data:`PAPER_BASE`): trajectory -> controller; plant -> estimator (measured angles and positions,
applied commands) -> controller -> plant; controller.lambda_hat -> estimator.inv_mass; plant
state -> wind -> plant (force, moment).
"""
from __future__ import annotations

import functools
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

from components.catalog import block_class, of_role

from ..cosim.endpoints import parse_connection
from ..cosim.overlay import read_tables
from .closed_loop import ClosedLoop

#: The controllers' labels (``"HC"``), from the model registry.
CONTROLLERS = tuple(m.label for m in of_role("controller"))

#: The scenario the paper's runs extend: its connections are the loop's.
PAPER_BASE = Path(__file__).resolve().parents[1] / "scenarios" / "paper" / "base.toml"


def _mass_table() -> tuple[tuple[float, float], ...]:
    (table,) = read_tables(PAPER_BASE.with_name("mass_change.toml")).raw["timetable"]
    return tuple(zip(table["times"], table["values"], strict=True))


#: The paper's mass change (Figs. 8-10), as the mass-change runs give it: (time s, mass kg) of
#: 18 kg, 12 kg from t = 50 s, 18 kg again from t = 80 s.
PAPER_MASS_TABLE = _mass_table()

#: True-state feedback: plant.state (phi, p, theta, q, psi, r, z, zdot, x, xdot, y, ydot).
TRUE_STATE_LINKS = ([f"plant.state[{2 * i + 1}] -> controller.zeta1[{i + 1}]" for i in range(6)]
                    + [f"plant.state[{2 * i + 2}] -> controller.zeta2[{i + 1}]" for i in range(6)])


@functools.cache
def _scenario_links() -> tuple[tuple[str, frozenset[str]], ...]:
    """The connections of :data:`PAPER_BASE`, each with the instances it joins."""
    return tuple((text, frozenset(ep.instance for ep in parse_connection(text)))
                 for text in read_tables(PAPER_BASE).raw["connections"])


def paper_connections(observer: bool = True, wind: bool = True,
                      ideal_disturbance: bool = False) -> list[str]:
    """Connection strings of the paper's loop: those of the paper's scenarios.

    ``observer=False`` leaves the estimator out and feeds the controller the true state
    (:data:`TRUE_STATE_LINKS`; ``ideal_disturbance=True`` also the true disturbance of eq. 1 in
    place of the DO estimate); ``wind=False`` leaves the wind out.
    """
    left_out = ({"estimator"} if not observer else set()) | ({"wind"} if not wind else set())
    links = [text for text, ends in _scenario_links() if not ends & left_out]
    if not observer:
        links += TRUE_STATE_LINKS
        if ideal_disturbance:
            links.append("plant.disturbance -> controller.dhat")
    return links


def paper_loop(controller: str = "HC", observer: bool = True, do: bool = True,
               wind: Any = None, mass_table: Sequence[tuple[float, float]] | None = None,
               params: dict[str, Any] | None = None, ideal_disturbance: bool = False) -> ClosedLoop:
    """The paper's loop as a :class:`ClosedLoop`.

    Parameters
    ----------
    controller : {"BSC", "ITSMC", "HC", "ABSC", "AHC"}
    observer : bool
        ESO + DO in the loop (True) or true-state feedback (False).
    do : bool
        Disturbance observer on (False: d-hat = 0, the paper's "without DO").
    wind : WindParams or None
        Wind parameters; None leaves the wind out (no external force).
    mass_table : sequence of (time s, mass kg), optional
        Held mass input of the plant (e.g. :data:`PAPER_MASS_TABLE`).
    params : dict, optional
        Parameter objects by instance name (``{"plant": PlantParams(...)}``) overriding defaults.
    """
    if controller not in CONTROLLERS:
        raise ValueError(f"paper_loop: unknown controller '{controller}'; expected one of "
                         f"{', '.join(CONTROLLERS)}")
    params = dict(params or {})
    [trajectory], [plant], [estimator], [wind_model] = (
        of_role(r) for r in ("trajectory", "plant", "estimator", "wind"))
    models = {"trajectory": trajectory.name, "plant": plant.name,
              "controller": next(m.name for m in of_role("controller") if m.label == controller)}
    if observer:
        models["estimator"] = estimator.name
    if wind is not None:
        models["wind"] = wind_model.name
        params.setdefault("wind", wind)
    blocks = {}
    for name, model in models.items():
        cls = block_class(model)
        p = params.get(name)
        if name == "estimator" and not do:   # also over estimator parameters given in params
            p = replace(p if p is not None else cls.Params(), do_enabled=False)
        blocks[name] = cls(p)
    tables = {"plant.mass": list(mass_table)} if mass_table else None
    return ClosedLoop(blocks, paper_connections(observer, wind is not None, ideal_disturbance),
                      tables)
