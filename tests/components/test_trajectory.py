"""The reference trajectory: model.md's proposal, the other shapes, analytic derivatives."""
from __future__ import annotations

import math

import numpy as np
import pytest

from components.parameters import ParameterError, with_overrides
from components.stepping import BlockStepper
from components.trajectory import (
    PAPER_SEGMENTS,
    Segment,
    Trajectory,
    TrajectoryParams,
    minimum_jerk_peaks,
    parse_segments,
    quintic,
)

POS, VEL, ACC, YAW = (Trajectory.output_index(n) for n in ("pos", "vel", "acc", "yaw"))


def make(**overrides) -> Trajectory:
    return Trajectory(with_overrides(TrajectoryParams, overrides, Trajectory.model_name))


def sample(tr: Trajectory, ts) -> np.ndarray:
    """Outputs at the times ``ts``, one row per time: columns pos, vel, acc, yaw (12)."""
    return np.array([tr.output(t) for t in ts])


def values(y: np.ndarray) -> np.ndarray:
    """x, y, z, psi (the quantities whose derivatives the other columns hold)."""
    return y[..., [0, 1, 2, 9]]


def rates(y: np.ndarray) -> np.ndarray:
    return y[..., [3, 4, 5, 10]]


def accels(y: np.ndarray) -> np.ndarray:
    return y[..., [6, 7, 8, 11]]


# -- the block contract ----------------------------------------------------------------------------
def test_block_contract():
    tr = Trajectory()
    assert tr.model_name == "BiplaneTrajectory"
    assert tr.inputs == () and tr.n_u == 0 and tr.state_names == ()
    assert tr.direct_feedthrough is False and Trajectory.feedthrough_signals() == frozenset()
    assert [(s.name, s.size) for s in tr.outputs] == [("pos", 3), ("vel", 3), ("acc", 3),
                                                       ("yaw", 3)]
    assert tr.n_y == 12 and len(tr.output(12.3)) == 12
    assert tr.p.shape == "paper" and tr.p.segments == PAPER_SEGMENTS


def test_stepper_outputs_are_the_function_of_time():
    tr = make(shape="figure8", yaw_follows_path=True)
    st = BlockStepper(tr)
    st.initialize()
    for n in range(1, 40):
        st.step((n - 1) * 0.25, 0.25)
        assert st.outputs() == tr.output(n * 0.25)


# -- quintic segments ------------------------------------------------------------------------------
def test_quintic_ends_and_midpoint():
    assert quintic(-1.0, 2.0, 6.0, 1.0, 5.0) == (1.0, 0.0, 0.0)
    assert quintic(2.0, 2.0, 6.0, 1.0, 5.0) == (1.0, 0.0, 0.0)
    assert quintic(6.0, 2.0, 6.0, 1.0, 5.0) == (5.0, 0.0, 0.0)
    assert quintic(9.0, 2.0, 6.0, 1.0, 5.0) == (5.0, 0.0, 0.0)
    v, dv, ddv = quintic(4.0, 2.0, 6.0, 1.0, 5.0)
    assert v == pytest.approx(3.0, abs=1e-15)           # symmetric: halfway at the midpoint
    assert dv == pytest.approx(1.875 * 4.0 / 4.0, rel=1e-15)
    assert ddv == pytest.approx(0.0, abs=1e-15)
    # approaching the ends, rate and acceleration vanish continuously (C2 joins)
    for t in (2.0 + 1e-7, 6.0 - 1e-7):
        _, dv, ddv = quintic(t, 2.0, 6.0, 1.0, 5.0)
        assert abs(dv) < 1e-11 and abs(ddv) < 1e-5


@pytest.mark.parametrize("distance, duration", [(20.0, 20.0), (10.0, 10.0), (-8.0, 20.0),
                                                (math.pi / 2, 6.0)])
def test_minimum_jerk_peaks_match_sampled_maxima(distance, duration):
    ts = np.linspace(0.0, duration, 200001)
    prof = np.array([quintic(t, 0.0, duration, 0.0, distance) for t in ts])
    vmax, amax = minimum_jerk_peaks(distance, duration)
    assert np.abs(prof[:, 1]).max() == pytest.approx(vmax, rel=1e-9)
    assert np.abs(prof[:, 2]).max() == pytest.approx(amax, rel=1e-6)


def test_peaks_of_the_paper_trajectory():
    # model.md: "peak speed 1.9 m/s, peak acceleration 0.58 m/s^2"
    leg_v, leg_a = minimum_jerk_peaks(20.0, 20.0)
    climb_v, climb_a = minimum_jerk_peaks(10.0, 10.0)
    assert round(leg_v, 1) == 1.9 and round(climb_v, 1) == 1.9
    # the 0.58 m/s^2 is the 10 m / 10 s climb's; the 20 m / 20 s legs peak at half of it
    assert round(climb_a, 2) == 0.58
    assert leg_a == pytest.approx(climb_a / 2.0, rel=1e-15)
    y = sample(Trajectory(), np.arange(0.0, 170.0, 0.001))
    speed = np.linalg.norm(y[:, VEL], axis=1)
    accel = np.linalg.norm(y[:, ACC], axis=1)
    assert speed.max() == pytest.approx(1.875, rel=1e-6)
    assert accel.max() == pytest.approx(10.0 / math.sqrt(3.0) / 10.0, rel=1e-5)
    # only the climb exceeds the legs' acceleration
    t = np.arange(0.0, 170.0, 0.001)
    assert accel[t > 10.0].max() == pytest.approx(leg_a, rel=1e-5)


# -- the paper's trajectory ------------------------------------------------------------------------
def test_paper_waypoints_and_hovers():
    tr = Trajectory()
    deg = math.pi / 180.0
    # (time, x, y, z, psi): ends of every segment of model.md's proposal
    expected = [(0.0, 0, 0, 0, 0), (10.0, 0, 0, -10, 0), (35.0, 20, 0, -10, 0),
                (43.0, 20, 0, -10, 90 * deg), (65.0, 20, 20, -10, 90 * deg),
                (73.0, 20, 20, -10, 180 * deg), (95.0, 0, 20, -10, 180 * deg),
                (103.0, 0, 20, -10, 270 * deg), (125.0, 0, 0, -10, 270 * deg),
                (133.0, 0, 0, -10, 360 * deg), (155.0, 0, 0, -2, 360 * deg),
                (180.0, 0, 0, -2, 360 * deg)]
    for t, x, y, z, psi in expected:
        out = tr.output(t)
        assert values(np.array(out)) == pytest.approx([x, y, z, psi], abs=1e-12), t
        assert rates(np.array(out)) == pytest.approx([0, 0, 0, 0], abs=1e-12), t
    # during each heading turn the position holds still
    for t0, t1 in ((37, 43), (67, 73), (97, 103), (127, 133)):
        y = sample(tr, np.linspace(t0, t1, 61))
        assert np.ptp(y[:, POS], axis=0) == pytest.approx([0, 0, 0], abs=1e-12)
        assert np.all(y[1:-1, 10] > 0.0)          # psi turns positive (+90 deg)
        assert y[-1, 9] - y[0, 9] == pytest.approx(math.pi / 2, abs=1e-12)


@pytest.mark.parametrize("t_mid", [25.0, 55.0, 85.0, 115.0])
def test_paper_heading_points_along_each_leg(t_mid):
    out = Trajectory().output(t_mid)
    vx, vy, psi = out[3], out[4], out[9]
    assert math.hypot(vx, vy) == pytest.approx(1.875, rel=1e-12)
    assert vx / math.hypot(vx, vy) == pytest.approx(math.cos(psi), abs=1e-12)
    assert vy / math.hypot(vx, vy) == pytest.approx(math.sin(psi), abs=1e-12)


def test_paper_is_c2_continuous():
    tr = Trajectory()
    ts = np.arange(-1.0, 170.0, 0.002)
    y = sample(tr, ts)
    # the largest change between neighbouring samples is that of a smooth curve, no jumps
    assert np.abs(np.diff(values(y), axis=0)).max() < 2.0 * 0.002
    assert np.abs(np.diff(rates(y), axis=0)).max() < 0.6 * 0.002
    jerk_bound = 60.0 * 10.0 / 10.0 ** 3      # |s'''| <= 60 on the climb
    assert np.abs(np.diff(accels(y), axis=0)).max() < jerk_bound * 0.002


# -- analytic derivatives against finite differences -----------------------------------------------
SMOOTH_CASES = [
    {},
    {"shape": "circle"},
    {"shape": "circle", "yaw_follows_path": True},
    {"shape": "circle", "yaw_follows_path": True, "omega": -0.7, "radius": 2.0},
    {"shape": "helix", "climb_rate": 0.5},
    {"shape": "helix", "yaw_follows_path": True, "omega": 0.4, "climb_rate": -0.3},
    {"shape": "figure8"},
    {"shape": "figure8", "yaw_follows_path": True},
    {"shape": "figure8", "yaw_follows_path": True, "omega": -0.5, "radius": 3.0},
    {"shape": "hover", "hover_position": (1.0, -2.0, -7.0), "start_yaw": 0.4},
]


@pytest.mark.parametrize("overrides", SMOOTH_CASES, ids=lambda d: "-".join(
    f"{k}={v}" for k, v in d.items()) or "paper")
def test_derivatives_match_finite_differences(overrides):
    tr = make(**overrides)
    rng = np.random.default_rng(7)
    h = 1e-4
    for t in rng.uniform(0.0, 170.0, 60):
        lo, mid, hi = (np.array(tr.output(s)) for s in (t - h, t, t + h))
        # central differences: error ~ h^2 |f'''| / 6, well below 1e-6 for these curves
        assert rates(mid) == pytest.approx((values(hi) - values(lo)) / (2 * h), abs=1e-6), t
        assert accels(mid) == pytest.approx((rates(hi) - rates(lo)) / (2 * h), abs=1e-6), t


# -- the segment table -----------------------------------------------------------------------------
def test_parse_default_table():
    segs = parse_segments(PAPER_SEGMENTS)
    assert len(segs) == 10
    assert segs[0] == Segment("z", 0.0, 10.0, -10.0)
    psi = [s for s in segs if s.axis == "psi"]
    assert [s.target for s in psi] == pytest.approx([k * math.pi / 2 for k in (1, 2, 3, 4)])


def test_psi_target_units():
    segs = parse_segments("psi 0 1 90; psi 1 2 180deg; psi 2 3 1.5rad\n psi 3 4 -45DEG;")
    assert [s.target for s in segs] == pytest.approx([math.pi / 2, math.pi, 1.5, -math.pi / 4])


def test_custom_segments_chain_from_start_values():
    tr = make(segments="x 0 4 3; x 4 8 -1; z 2 6 -5; psi 1 3 1rad",
              start_position=(1.0, 2.0, -0.5), start_yaw=0.25)
    assert values(np.array(tr.output(0.0))) == pytest.approx([1.0, 2.0, -0.5, 0.25])
    # x: 1 -> 3 over 0-4 s, then 3 -> -1 over 4-8 s: each move starts from the previous target
    assert tr.output(2.0)[0] == pytest.approx(2.0)
    assert tr.output(2.0)[3] == pytest.approx(1.875 * 2.0 / 4.0)
    assert tr.output(4.0)[0] == pytest.approx(3.0)
    assert tr.output(6.0)[0] == pytest.approx(1.0)
    assert tr.output(6.0)[3] == pytest.approx(-1.875 * 4.0 / 4.0)
    assert tr.output(4.0)[2] == pytest.approx(-0.5 + (-4.5) / 2)    # z halfway at 4 s
    assert tr.output(2.0)[9] == pytest.approx(0.25 + 0.75 / 2)       # psi halfway at 2 s
    assert values(np.array(tr.output(20.0))) == pytest.approx([-1.0, 2.0, -5.0, 1.0])


def test_empty_table_holds_the_start():
    tr = make(segments=" ; ", start_position=(3.0, 4.0, -5.0), start_yaw=-1.0)
    for t in (0.0, 50.0, 1e4):
        assert tr.output(t) == [3.0, 4.0, -5.0, 0, 0, 0, 0, 0, 0, -1.0, 0, 0]


@pytest.mark.parametrize("table, segment, expected", [
    ("z 0 10 -10; x 15 35", "segment 2 ('x 15 35')", "expected 4 fields"),
    ("z 0 10 -10 3", "segment 1", "expected 4 fields"),
    ("z 0 10 -10; w 15 35 20", "segment 2", "unknown axis 'w'; expected one of x, y, z, psi"),
    ("x 0 ten 5", "segment 1", "t_start and t_end must be finite numbers"),
    ("x 0 nan 5", "segment 1", "t_start and t_end must be finite numbers"),
    ("x 10 5 5", "segment 1", "t_end = 5.0 s must be greater than t_start = 10.0 s"),
    ("x 3 3 5", "segment 1", "must be greater than"),
    ("x 0 10 5; y 0 5 1; x 8 12 0", "segment 3", "before the previous 'x' segment ends at 10.0 s"),
    ("x 0 10 20m", "segment 1", "target '20m' is not a finite number (m)"),
    ("psi 0 10 90grad", "segment 1", "target '90grad' is not a finite number (deg"),
    ("y 0 10 inf", "segment 1", "is not a finite number"),
])
def test_malformed_table_raises_naming_parameter_and_segment(table, segment, expected):
    with pytest.raises(ParameterError) as err:
        make(segments=table)
    msg = str(err.value)
    assert msg.startswith("BiplaneTrajectory: parameter 'segments', ")
    assert segment in msg and expected in msg


def test_table_is_checked_whatever_the_shape():
    with pytest.raises(ParameterError, match="segments"):
        make(shape="hover", segments="x 1 2")


# -- the other shapes ------------------------------------------------------------------------------
def test_hover_is_constant():
    tr = make(shape="hover", hover_position=(1.0, 2.0, -3.0), start_yaw=0.5)
    for t in (0.0, 1.0, 99.0):
        assert tr.output(t) == [1.0, 2.0, -3.0, 0, 0, 0, 0, 0, 0, 0.5, 0, 0]


def test_step():
    tr = make(shape="step", hover_position=(1.0, 2.0, -3.0), step_size=(0.5, -1.0, -2.0),
              step_time=4.0, start_yaw=0.1, step_yaw=0.3)
    before = [1.0, 2.0, -3.0, 0, 0, 0, 0, 0, 0, 0.1, 0, 0]
    after = [1.5, 1.0, -5.0, 0, 0, 0, 0, 0, 0, pytest.approx(0.4), 0, 0]
    assert tr.output(0.0) == before and tr.output(4.0 - 1e-12) == before
    assert tr.output(4.0) == after and tr.output(100.0) == after


@pytest.mark.parametrize("omega", [0.2, -0.9])
def test_circle_geometry(omega):
    c = np.array([1.0, -2.0, -8.0])
    tr = make(shape="circle", radius=3.0, omega=omega, hover_position=tuple(c))
    y = sample(tr, np.linspace(0.0, 100.0, 501))
    rel = y[:, POS] - c
    assert np.hypot(rel[:, 0], rel[:, 1]) == pytest.approx(3.0, rel=1e-12)
    assert rel[:, 2] == pytest.approx(0.0, abs=1e-12)
    assert np.linalg.norm(y[:, VEL], axis=1) == pytest.approx(3.0 * abs(omega), rel=1e-12)
    # centripetal acceleration -w^2 (p - c), tangent velocity perpendicular to the radius
    assert y[:, ACC] == pytest.approx(-omega ** 2 * rel, abs=1e-12)
    assert np.einsum("ij,ij->i", y[:, VEL], rel) == pytest.approx(0.0, abs=1e-12)
    assert tr.output(0.0)[:3] == pytest.approx([4.0, -2.0, -8.0])
    assert y[:, 9] == pytest.approx(0.0)                 # start_yaw when not following the path


def test_helix_climbs_up_in_ned():
    tr = make(shape="helix", climb_rate=0.5, hover_position=(0.0, 0.0, -4.0))
    for t in (0.0, 3.0, 10.0):
        out = tr.output(t)
        assert out[2] == pytest.approx(-4.0 - 0.5 * t) and out[5] == -0.5 and out[8] == 0.0
    # the horizontal motion is the circle's
    circle = make(shape="circle", hover_position=(0.0, 0.0, -4.0))
    assert tr.output(7.0)[:2] == circle.output(7.0)[:2]


def test_figure8_lissajous():
    R, w = 4.0, 0.3
    tr = make(shape="figure8", radius=R, omega=w, hover_position=(1.0, 1.0, -6.0))
    for t in np.linspace(0.0, 50.0, 37):
        out = tr.output(t)
        assert out[0] == pytest.approx(1.0 + R * math.sin(w * t))
        assert out[1] == pytest.approx(1.0 + R * math.sin(2 * w * t) / 2)
        assert out[2] == -6.0
    # it crosses its centre twice per period
    assert tr.output(math.pi / w)[:2] == pytest.approx([1.0, 1.0], abs=1e-12)


# -- heading along the path ------------------------------------------------------------------------
@pytest.mark.parametrize("overrides", [
    {"shape": "circle", "omega": 0.3}, {"shape": "circle", "omega": -0.3},
    {"shape": "helix", "omega": 0.5}, {"shape": "figure8", "omega": 0.25},
    {"shape": "figure8", "omega": -0.6, "radius": 2.0}])
def test_yaw_follows_the_velocity_heading_without_jumps(overrides):
    tr = make(yaw_follows_path=True, **overrides)
    dt = 0.01
    y = sample(tr, np.arange(0.0, 200.0, dt))
    heading = np.arctan2(y[:, 4], y[:, 3])
    # psi equals the velocity heading modulo 2 pi ...
    diff = np.angle(np.exp(1j * (y[:, 9] - heading)))
    assert np.abs(diff).max() < 1e-12
    # ... and is continuous (no 2 pi wraps) with its rate consistent with its increments
    assert np.abs(np.diff(y[:, 9])).max() < 1.5 * np.abs(y[:, 10]).max() * dt + 1e-12
    assert np.diff(y[:, 9]) == pytest.approx(0.5 * (y[1:, 10] + y[:-1, 10]) * dt, abs=1e-5)


def test_yaw_follows_path_parameter_checks():
    with pytest.raises(ParameterError, match="'yaw_follows_path' = True needs shape"):
        make(yaw_follows_path=True)
    with pytest.raises(ParameterError, match="parameter 'omega' = 0.0"):
        make(shape="circle", yaw_follows_path=True, omega=0.0)
    with pytest.raises(ParameterError, match="'shape' = 'square' is not allowed; expected one of "
                                             "'paper', 'hover'"):
        make(shape="square")
    with pytest.raises(ParameterError, match="'radius' = -1.0 m is out of range"):
        make(shape="circle", radius=-1.0)


def test_overrides_as_an_fmu_or_scenario_gives_them():
    tr = make(shape="helix", **{"hover_position[3]": "-5", "yaw_follows_path": "true",
                                "omega": "0.5"})
    assert tr.p.hover_position == (0.0, 0.0, -5.0) and tr.p.yaw_follows_path is True
    assert tr.output(0.0)[9] == pytest.approx(math.pi / 2)
