"""A parameter loop: the DO gain of the position channels against the 3D tracking error.

The default loop (``default_loop.py``) flown for 20 s with four values of the estimator's
``L_position`` (the DO gain L of eq. 21 for z, x, y; default 5 1/s), in memory, one run after the
other; the 3D RMSE of the position against the reference is plotted against the gain. Run from
the repository root::

    python examples/parameter_sweep.py [--stop 20] [--out parameter_sweep.png]

or import it (``from examples.parameter_sweep import main``).
"""
from __future__ import annotations

import argparse

from orchestration import simulate

if __package__:                  # imported: from examples.parameter_sweep import main
    from .default_loop import default_loop, rmse_3d
else:                            # run as a script: python examples/parameter_sweep.py
    from default_loop import default_loop, rmse_3d

GAINS = (1.0, 2.5, 5.0, 10.0)       # 1/s


def main(argv: list[str] | None = None) -> None:
    """Fly the loop for each gain, print and plot the 3D RMSE (``argv``: the options)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--stop", type=float, default=20.0, help="stop time of each run, s")
    ap.add_argument("--out", default="parameter_sweep.png", help="the figure (PNG)")
    args = ap.parse_args(argv)

    errors = []
    for gain in GAINS:
        system = default_loop(args.stop, estimator={"L_position": gain})
        results = simulate(system.build())
        errors.append(rmse_3d(results))
        print(f"L_position = {gain:5.1f} 1/s: 3D RMSE {1000 * errors[-1]:.3f} mm "
              f"({results.summary.wall_time:.1f} s)")

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot(GAINS, [1000 * e for e in errors], "o-")
    ax.set_xscale("log")
    ax.set_xticks(GAINS, [f"{g:g}" for g in GAINS])
    ax.set_xlabel("DO gain L_position (1/s)")
    ax.set_ylabel("3D RMSE (mm)")
    ax.set_title(f"HC + ESO + DO, {args.stop:g} s: tracking error against the DO gain")
    ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    fig.savefig(args.out, dpi=100)
    print(f"figure: {args.out}")


if __name__ == "__main__":
    main()
