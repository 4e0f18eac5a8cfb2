"""The paper's closed loop (Fig. 2) wired from components, for tests and the monolithic reference.

The wiring is the one of ``docs/architecture.md`` and of the scenario files in
``orchestration/scenarios/``: trajectory -> controller; plant -> estimator (measured angles and
positions, applied commands) -> controller -> plant; controller.lambda_hat -> estimator.inv_mass;
plant state -> wind -> plant (force, moment).
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
from typing import Any

from components.catalog import block_class

from .closed_loop import ClosedLoop

CONTROLLERS = ("BSC", "ITSMC", "HC", "ABSC", "AHC")

#: The paper's mass change (Figs. 8-10): 18 kg, 12 kg from t = 50 s, 18 kg again from t = 80 s.
PAPER_MASS_TABLE = ((0.0, 18.0), (50.0, 12.0), (80.0, 18.0))

REFERENCE_LINKS = [f"trajectory.{s} -> controller.{s}" for s in ("pos", "vel", "acc", "yaw")]
OBSERVER_LINKS = [
    "plant.meas -> estimator.meas",
    "plant.applied -> estimator.applied",
    "controller.lambda_hat -> estimator.inv_mass",
    "estimator.zeta1 -> controller.zeta1",
    "estimator.zeta2 -> controller.zeta2",
    "estimator.dhat -> controller.dhat",
]
#: True-state feedback: plant.state (phi, p, theta, q, psi, r, z, zdot, x, xdot, y, ydot).
TRUE_STATE_LINKS = ([f"plant.state[{2 * i + 1}] -> controller.zeta1[{i + 1}]" for i in range(6)]
                    + [f"plant.state[{2 * i + 2}] -> controller.zeta2[{i + 1}]" for i in range(6)])
#: Wind sees position (x, y, z), velocity and attitude of the vehicle.
WIND_LINKS = [
    "plant.state[9] -> wind.position[1]", "plant.state[11] -> wind.position[2]",
    "plant.state[7] -> wind.position[3]",
    "plant.state[10] -> wind.velocity[1]", "plant.state[12] -> wind.velocity[2]",
    "plant.state[8] -> wind.velocity[3]",
    "plant.state[1] -> wind.attitude[1]", "plant.state[3] -> wind.attitude[2]",
    "plant.state[5] -> wind.attitude[3]",
    "wind.force -> plant.force", "wind.moment -> plant.moment",
]


def paper_connections(observer: bool = True, wind: bool = True,
                      ideal_disturbance: bool = False) -> list[str]:
    """Connection strings of the paper's loop.

    ``observer=False`` feeds the controller the true state (and ``ideal_disturbance=True`` also
    the true disturbance of eq. 1 in place of the DO estimate).
    """
    links = REFERENCE_LINKS + ["controller.cmd -> plant.cmd"]
    links += OBSERVER_LINKS if observer else TRUE_STATE_LINKS
    if not observer and ideal_disturbance:
        links.append("plant.disturbance -> controller.dhat")
    if wind:
        links += WIND_LINKS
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
    models = {"trajectory": "BiplaneTrajectory", "plant": "BiplanePlant",
              "controller": f"Biplane{controller}"}
    if observer:
        models["estimator"] = "BiplaneEstimator"
    if wind is not None:
        models["wind"] = "BiplaneWind"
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
