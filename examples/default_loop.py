"""The paper's loop (HC + ESO + DO) built in Python, simulated, and its track plotted.

The same system as ``orchestration/scenarios/default.toml``, as a :class:`orchestration.System`:
five FMUs (built into ``fmus/build/`` on the first run), the connections of
``docs/architecture.md``, the plant's mass bound to 12 kg; any of the five controllers
(``--controller BiplaneBSC``, or ``System.replace("controller", "BiplaneBSC")`` on the system).
Run from the repository root::

    python examples/default_loop.py [--stop 30] [--controller BiplaneHC] [--out default_loop.png]

or import it (``from examples.default_loop import default_loop``).
"""
from __future__ import annotations

import argparse

import numpy as np

from orchestration import System, simulate

#: The plant's state elements of x, y, z (NED, m) and their velocities, 1-based.
POSITION = {"x": 9, "y": 11, "z": 7}
VELOCITY = {"x": 10, "y": 12, "z": 8}
ATTITUDE = (1, 3, 5)          # phi, theta, psi


def default_loop(stop: float = 180.0, estimator: dict | None = None,
                 controller: dict | None = None, controller_model: str = "BiplaneHC") -> System:
    """The default scenario's system, with optional estimator and controller parameters and
    another controller model (``"BiplaneBSC"``, ``"BiplaneITSMC"``, ``"BiplaneABSC"``,
    ``"BiplaneAHC"``)."""
    label = controller_model.removeprefix("Biplane")
    system = System(stop=stop, base_step=0.001, title=f"{label} + ESO + DO, built in Python")
    system.add("trajectory", "BiplaneTrajectory")
    system.add("plant", "BiplanePlant", parameters={"mass": 12.0})
    system.add("wind", "BiplaneWind")
    system.add("estimator", "BiplaneEstimator", parameters=estimator)
    system.add("controller", controller_model, parameters=controller)
    for signal in ("pos", "vel", "acc", "yaw"):
        system.connect(f"trajectory.{signal}", f"controller.{signal}")
    system.connect("plant.meas", "estimator.meas")
    system.connect("plant.applied", "estimator.applied")
    system.connect("controller.lambda_hat", "estimator.inv_mass")
    for signal in ("zeta1", "zeta2", "dhat"):
        system.connect(f"estimator.{signal}", f"controller.{signal}")
    system.connect("controller.cmd", "plant.cmd")
    for i, axis in enumerate("xyz", start=1):
        system.connect(f"plant.state[{POSITION[axis]}]", f"wind.position[{i}]")
        system.connect(f"plant.state[{VELOCITY[axis]}]", f"wind.velocity[{i}]")
    for i, element in enumerate(ATTITUDE, start=1):
        system.connect(f"plant.state[{element}]", f"wind.attitude[{i}]")
    system.connect("wind.force", "plant.force")
    system.connect("wind.moment", "plant.moment")
    system.record(["plant.state", "trajectory.pos", "controller.cmd"], interval=0.01)
    return system


def position(results) -> np.ndarray:
    """The flown position (x, y, z), shape (n, 3), m."""
    return np.column_stack([results[f"plant.state[{POSITION[a]}]"] for a in "xyz"])


def rmse_3d(results) -> float:
    """Root mean square of the 3D distance between the position and the reference, m."""
    error = position(results) - results.vector("trajectory.pos", 3)
    return float(np.sqrt(np.mean(np.sum(error ** 2, axis=1))))


def main(argv: list[str] | None = None) -> None:
    """Fly the loop, print its 3D RMSE and plot its track (``argv``: the options)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--stop", type=float, default=30.0, help="stop time, s")
    ap.add_argument("--controller", default="BiplaneHC", help="the controller's model")
    ap.add_argument("--out", default="default_loop.png", help="the figure (PNG)")
    args = ap.parse_args(argv)

    results = simulate(default_loop(args.stop, controller_model=args.controller).build(),
                       progress=None)
    s = results.summary
    print(f"{s.steps} base steps in {s.loop_time:.1f} s ({s.steps_per_second:.0f} steps/s); "
          f"3D RMSE {1000 * rmse_3d(results):.2f} mm")

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    pos, ref = position(results), results.vector("trajectory.pos", 3)
    fig, axes = plt.subplots(4, 1, figsize=(8, 9), sharex=True)
    for ax, (j, axis) in zip(axes, enumerate("xyz"), strict=False):
        ax.plot(results.time, ref[:, j], "k--", lw=1, label="reference")
        ax.plot(results.time, pos[:, j], lw=1.2, label="flown")
        ax.set_ylabel(f"{axis} (m, NED)")
    axes[0].legend(loc="best")
    error = np.linalg.norm(pos - ref, axis=1)
    axes[3].plot(results.time, 1000 * error, lw=1)
    axes[3].set_ylabel("3D error (mm)")
    axes[3].set_xlabel("time (s)")
    fig.suptitle(f"{results.metadata['scenario']['title']}: {args.stop:g} s, "
                 f"3D RMSE {1000 * rmse_3d(results):.2f} mm")
    fig.tight_layout()
    fig.savefig(args.out, dpi=100)
    print(f"figure: {args.out}")


if __name__ == "__main__":
    main()
