"""The reference trajectory: x_d, y_d, z_d, psi_d and their first and second time derivatives.

The paper gives no trajectory; the default (``shape = "paper"``) is the proposal of model.md
(Scenarios, P): minimum-jerk quintic segments in NED, climb to z = -10 m over 0-10 s, x 0 -> 20 m
over 15-35 s and back over 75-95 s, y 0 -> 20 m over 45-65 s and back over 105-125 s, descend to
z = -2 m over 135-155 s, and psi_d turning +90 deg during each hover between legs (37-43, 67-73,
97-103, 127-133 s), so that the heading points along the next leg. A segment moving an axis from
v0 to v1 over [t0, t1] is::

    tau = (t - t0) / (t1 - t0),   s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5
    v = v0 + (v1 - v0) s,   v' = (v1 - v0) s' / (t1 - t0),   v'' = (v1 - v0) s'' / (t1 - t0)^2
    s' = 30 tau^2 (1 - tau)^2,   s'' = 60 tau (1 - tau) (1 - 2 tau)

Peaks of a move of D over T: speed 1.875 D/T (at tau = 1/2), acceleration (10/sqrt(3)) D/T^2
= 5.774 D/T^2 (at tau = 1/2 -/+ sqrt(3)/6). The 20 m / 20 s legs peak at 1.875 m/s and
0.289 m/s^2; the 10 m / 10 s climb at 1.875 m/s and 0.577 m/s^2 (model.md's 0.58 m/s^2 is the
climb's). psi_d is continuous, not wrapped: it ends at 360 deg = 2 pi rad.

Other shapes (centre c = ``hover_position``, R = ``radius``, w = ``omega``, a = w t)::

    hover    p = c
    step     p = c + step_size H(t - step_time),  psi = start_yaw + step_yaw H(t - step_time)
    circle   x = cx + R cos(a),  y = cy + R sin(a),  z = cz
    helix    circle with z = cz - climb_rate t  (NED: climbing is negative z)
    figure8  x = cx + R sin(a),  y = cy + (R/2) sin(2 a),  z = cz

A step has no finite derivative: its velocity and acceleration outputs are zero (H is the unit
step, H(0) = 1). Heading: psi_d = ``start_yaw`` (constant) unless ``yaw_follows_path`` makes it
the heading of the horizontal velocity, psi = atan2(y', x') (kept continuous: w t + sign(w) pi/2
for the circle and helix), psi' = (x' y'' - y' x'') / (x'^2 + y'^2),
psi'' = ((x' y''' - y' x''') (x'^2 + y'^2) - 2 (x' y'' - y' x'') (x' x'' + y' y''))
/ (x'^2 + y'^2)^2. All derivatives are analytic.
"""
from __future__ import annotations

import math
from bisect import bisect_right
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import NamedTuple

from .block import Block, Signal
from .parameters import ParameterError, param

#: Axes a segment can move, and the unit of its target value.
EQUATIONS = __doc__

AXES = ("x", "y", "z", "psi")

#: The reference signals: the trajectory's outputs and the controllers' reference inputs.
REFERENCE_SIGNALS = (
    Signal("pos", 3, "m", "reference position x_d, y_d, z_d (NED)", labels=("x", "y", "z")),
    Signal("vel", 3, "m/s", "reference velocity x_d', y_d', z_d' (NED)",
           labels=("x", "y", "z")),
    Signal("acc", 3, "m/s2", "reference acceleration x_d'', y_d'', z_d'' (NED)",
           labels=("x", "y", "z")),
    Signal("yaw", 3, "", "reference heading psi_d (rad), psi_d' (rad/s), psi_d'' (rad/s2)",
           labels=("psi", "psi_dot", "psi_ddot"), units=("rad", "rad/s", "rad/s2")),
)
SHAPES = ("paper", "hover", "step", "circle", "helix", "figure8")

#: model.md's proposed trajectory (P), in the ``segments`` table syntax.
PAPER_SEGMENTS = ("z 0 10 -10; x 15 35 20; psi 37 43 90deg; y 45 65 20; psi 67 73 180deg; "
                  "x 75 95 0; psi 97 103 270deg; y 105 125 0; psi 127 133 360deg; z 135 155 -2")

#: Peak of s'(tau) and of |s''(tau)| for the minimum-jerk profile s = 10 tau^3 - 15 tau^4 + 6 tau^5.
PEAK_SPEED_FACTOR = 1.875
PEAK_ACCEL_FACTOR = 10.0 / math.sqrt(3.0)


@dataclass(frozen=True)
class TrajectoryParams:
    """Parameters of the reference trajectory (defaults: model.md's proposed trajectory, P)."""

    shape: str = param("paper", "-", "trajectory shape", choices=SHAPES)
    segments: str = param(
        PAPER_SEGMENTS, "-",
        "segments of shape 'paper': 'axis t_start t_end target; ...' with axis x, y, z (target m) "
        "or psi (target deg, or with suffix 'deg' / 'rad'); times in s; each segment is a quintic "
        "from the axis' previous target")
    start_position: tuple = param((0.0, 0.0, 0.0), "m",
                                  "initial x, y, z (NED) of shape 'paper', before its segments")
    start_yaw: float = param(0.0, "rad", "initial psi_d of 'paper'; constant psi_d of the other "
                             "shapes unless yaw_follows_path")
    hover_position: tuple = param((0.0, 0.0, -10.0), "m",
                                  "hover point, step origin and circle/helix/figure8 centre (NED)")
    step_size: tuple = param((1.0, 0.0, 0.0), "m", "step in x, y, z of shape 'step'")
    step_yaw: float = param(0.0, "rad", "step in psi_d of shape 'step'")
    step_time: float = param(1.0, "s", "time of the step of shape 'step'")
    radius: float = param(5.0, "m", "radius R of circle and helix, amplitude of figure8", gt=0.0)
    omega: float = param(0.2, "rad/s", "angular rate w of circle, helix and figure8")
    climb_rate: float = param(0.2, "m/s", "climb rate of the helix (> 0 climbs, i.e. z decreases)")
    yaw_follows_path: bool = param(False, "-", "circle, helix, figure8: psi_d = heading of the "
                                   "horizontal velocity instead of start_yaw")


class Segment(NamedTuple):
    """One quintic move of ``axis`` from the previous target to ``target`` (m or rad)."""

    axis: str
    t_start: float
    t_end: float
    target: float


def _number(text: str) -> float:
    v = float(text)
    if not math.isfinite(v):
        raise ValueError(text)
    return v


def parse_segments(text: str, owner: str = "BiplaneTrajectory",
                   name: str = "segments") -> tuple[Segment, ...]:
    """Parse a segment table ``"axis t_start t_end target; ..."`` (see :class:`TrajectoryParams`).

    Segments are separated by ``;`` or new lines. A psi target is in degrees, or carries the
    suffix ``deg`` or ``rad``; the returned targets are in m and rad. Segments of one axis must
    follow each other in time (start no earlier than the previous one of that axis ends).

    Raises
    ------
    ParameterError
        Naming ``owner``, the parameter ``name``, the segment (1-based) and what was expected.
    """
    out: list[Segment] = []
    last_end: dict[str, float] = {}
    pieces = [s.strip() for s in text.replace("\n", ";").split(";")]
    for i, piece in enumerate((s for s in pieces if s), start=1):
        where = f"{owner}: parameter '{name}', segment {i} ('{piece}')"
        fields = piece.split()
        if len(fields) != 4:
            raise ParameterError(f"{where}: expected 4 fields 'axis t_start t_end target', "
                                 f"got {len(fields)}")
        axis = fields[0].lower()
        if axis not in AXES:
            raise ParameterError(f"{where}: unknown axis '{fields[0]}'; expected one of "
                                 f"{', '.join(AXES)}")
        try:
            t0, t1 = _number(fields[1]), _number(fields[2])
        except ValueError:
            raise ParameterError(f"{where}: t_start and t_end must be finite numbers (s), got "
                                 f"'{fields[1]}' and '{fields[2]}'") from None
        if not t1 > t0:
            raise ParameterError(f"{where}: t_end = {t1} s must be greater than t_start = {t0} s")
        if t0 < last_end.get(axis, -math.inf):
            raise ParameterError(f"{where}: starts at {t0} s, before the previous '{axis}' "
                                 f"segment ends at {last_end[axis]} s; expected segments of one "
                                 f"axis in time order without overlap")
        raw = fields[3]
        try:
            if axis == "psi":
                low = raw.lower()
                if low.endswith("rad"):
                    target = _number(low[:-3])
                elif low.endswith("deg"):
                    target = math.radians(_number(low[:-3]))
                else:
                    target = math.radians(_number(low))
            else:
                target = _number(raw)
        except ValueError:
            unit = "deg, or a number with suffix 'deg' or 'rad'" if axis == "psi" else "m"
            raise ParameterError(f"{where}: target '{raw}' is not a finite number ({unit})") \
                from None
        last_end[axis] = t1
        out.append(Segment(axis, t0, t1, target))
    return tuple(out)


def quintic(t: float, t0: float, t1: float, v0: float, v1: float) -> tuple[float, float, float]:
    """Minimum-jerk move from ``v0`` at ``t0`` to ``v1`` at ``t1``: value, rate, acceleration.

    Constant ``v0`` before ``t0`` and ``v1`` after ``t1`` (with zero derivatives).
    """
    if t <= t0:
        return v0, 0.0, 0.0
    if t >= t1:
        return v1, 0.0, 0.0
    T = t1 - t0
    d = v1 - v0
    tau = (t - t0) / T
    om = 1.0 - tau
    s = tau * tau * tau * (10.0 + tau * (-15.0 + 6.0 * tau))
    ds = 30.0 * tau * tau * om * om
    dds = 60.0 * tau * om * (1.0 - 2.0 * tau)
    return v0 + d * s, d * ds / T, d * dds / (T * T)


def minimum_jerk_peaks(distance: float, duration: float) -> tuple[float, float]:
    """Peak |speed| and peak |acceleration| of a quintic move of ``distance`` over ``duration``."""
    return (PEAK_SPEED_FACTOR * abs(distance) / duration,
            PEAK_ACCEL_FACTOR * abs(distance) / (duration * duration))


def heading_and_rates(vx: float, vy: float, ax: float, ay: float, jx: float, jy: float,
                      centre: float = 0.0) -> tuple[float, float, float]:
    """Heading of the horizontal velocity and its first and second time derivatives.

    The heading (rad) is in ``(centre - pi, centre + pi]``; all come from velocity, acceleration and
    jerk.
    """
    v2 = vx * vx + vy * vy
    if not v2 > 0.0:
        raise ValueError("trajectory: heading of a zero horizontal velocity is undefined")
    c, s = math.cos(centre), math.sin(centre)
    psi = centre + math.atan2(vy * c - vx * s, vx * c + vy * s)
    num = vx * ay - vy * ax
    dnum = vx * jy - vy * jx
    dpsi = num / v2
    ddpsi = (dnum * v2 - 2.0 * num * (vx * ax + vy * ay)) / (v2 * v2)
    return psi, dpsi, ddpsi


#: Where each axis (x, y, z, psi) puts its value, rate and acceleration in the 12 outputs.
SLOTS = ((0, 3, 6), (1, 4, 7), (2, 5, 8), (9, 10, 11))

Piece = tuple[float, tuple[float, ...], tuple[tuple[int, int, int, float, float, float, float],
                                              ...]]


def _pieces(segments: Sequence[Segment], starts: Sequence[float]) -> list[Piece]:
    """The paper shape cut at every segment start and end, piece by piece of time.

    Per piece its start (s), the 12 outputs of the axes standing still in it (a target, zero rates),
    and the moves of the others as (value, rate and acceleration slots, t0, t1, v0, v1).
    """
    moves = []                                        # (axis index, t0, t1, v0, v1)
    for i, (axis, v) in enumerate(zip(AXES, starts)):
        for sg in segments:
            if sg.axis == axis:
                moves.append((i, sg.t_start, sg.t_end, v, sg.target))
                v = sg.target
    cuts = sorted({-math.inf} | {m[1] for m in moves} | {m[2] for m in moves})
    pieces: list[Piece] = []
    for cut in cuts:
        held = [0.0] * 12
        moving = []
        for i, start in enumerate(starts):
            mine = [m for m in moves if m[0] == i]
            now = [m for m in mine if m[1] <= cut < m[2]]
            done = [m for m in mine if m[2] <= cut]
            held[SLOTS[i][0]] = done[-1][4] if done else start
            if now:
                moving.append((*SLOTS[i], *now[0][1:]))
        pieces.append((cut, tuple(held), tuple(moving)))
    return pieces


class Trajectory(Block):
    """Reference x_d, y_d, z_d, psi_d with analytic first and second derivatives (model.md P).

    Outputs ``pos``, ``vel``, ``acc`` (x, y, z, NED) and ``yaw`` (psi_d, psi_d', psi_d''), all
    functions of time only: no inputs, no state, no direct feedthrough.
    """

    model_name = "BiplaneTrajectory"
    Params = TrajectoryParams
    inputs = ()
    outputs = REFERENCE_SIGNALS
    state_names = ()
    direct_feedthrough = False
    equations = EQUATIONS

    def setup(self) -> None:
        """Check the parameters that depend on each other and derive the path's segments."""
        p = self.p
        if p.yaw_follows_path and p.shape not in ("circle", "helix", "figure8"):
            raise ParameterError(f"{self.model_name}: parameter 'yaw_follows_path' = True needs "
                                 f"shape 'circle', 'helix' or 'figure8', not {p.shape!r}")
        if p.yaw_follows_path and p.omega == 0.0:
            raise ParameterError(f"{self.model_name}: parameter 'omega' = 0.0 rad/s with "
                                 f"yaw_follows_path: the heading of a standing point is undefined; "
                                 f"expected omega != 0")
        # the segment table is parsed (and so checked) whatever the shape
        self.segments = parse_segments(p.segments, self.model_name, "segments")
        starts = (p.start_position[0], p.start_position[1], p.start_position[2], p.start_yaw)
        self._pieces = _pieces(self.segments, starts)
        self._piece_starts = [start for start, _, _ in self._pieces]
        self._eval: Callable[[float], list[float]] = getattr(self, "_" + p.shape)

    # -- the block -----------------------------------------------------------------------------
    def output(self, t: float, x: Sequence[float] = (), u: Sequence[float] = ()) -> list[float]:
        """``pos[3] + vel[3] + acc[3] + yaw[3]`` at time ``t`` (s)."""
        return self._eval(t)

    # -- shapes ---------------------------------------------------------------------------------
    def _paper(self, t: float) -> list[float]:
        """The quintic legs at ``t``.

        The piece of time holding ``t`` gives the values of the axes that stand still; the axes
        moving in it are evaluated (:func:`quintic`).
        """
        _, held, moving = self._pieces[bisect_right(self._piece_starts, t) - 1]
        out = list(held)
        for value, rate, acc, t0, t1, a, b in moving:
            out[value], out[rate], out[acc] = quintic(t, t0, t1, a, b)
        return out

    def _hover(self, t: float) -> list[float]:
        cx, cy, cz = self.p.hover_position
        return [cx, cy, cz, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, self.p.start_yaw, 0.0, 0.0]

    def _step(self, t: float) -> list[float]:
        p = self.p
        (cx, cy, cz), (sx, sy, sz) = p.hover_position, p.step_size
        if t >= p.step_time:
            cx, cy, cz, psi = cx + sx, cy + sy, cz + sz, p.start_yaw + p.step_yaw
        else:
            psi = p.start_yaw
        return [cx, cy, cz, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, psi, 0.0, 0.0]

    def _circle(self, t: float, climb: float = 0.0) -> list[float]:
        p = self.p
        cx, cy, cz = p.hover_position
        R, w = p.radius, p.omega
        a = w * t
        ca, sa = math.cos(a), math.sin(a)
        if p.yaw_follows_path:
            yaw = [a + math.copysign(0.5 * math.pi, w), w, 0.0]
        else:
            yaw = [p.start_yaw, 0.0, 0.0]
        return [cx + R * ca, cy + R * sa, cz - climb * t,
                -R * w * sa, R * w * ca, -climb,
                -R * w * w * ca, -R * w * w * sa, 0.0] + yaw

    def _helix(self, t: float) -> list[float]:
        return self._circle(t, self.p.climb_rate)

    def _figure8(self, t: float) -> list[float]:
        p = self.p
        cx, cy, cz = p.hover_position
        R, w = p.radius, p.omega
        a = w * t
        s1, c1, s2, c2 = math.sin(a), math.cos(a), math.sin(2.0 * a), math.cos(2.0 * a)
        w2 = w * w
        vx, vy = R * w * c1, R * w * c2
        ax, ay = -R * w2 * s1, -2.0 * R * w2 * s2
        if p.yaw_follows_path:
            # the unwrapped heading stays within 3 pi/4 of -pi/2 (w > 0) or +pi/2 (w < 0): no jump
            jx, jy = -R * w2 * w * c1, -4.0 * R * w2 * w * c2
            yaw = list(heading_and_rates(vx, vy, ax, ay, jx, jy,
                                         centre=-math.copysign(0.5 * math.pi, w)))
        else:
            yaw = [p.start_yaw, 0.0, 0.0]
        return [cx + R * s1, cy + 0.5 * R * s2, cz, vx, vy, 0.0, ax, ay, 0.0] + yaw
