"""Tests of navigation.mission.control, .fusion and .plan: step responses in a unicycle
simulation with the wire's rounding, the pose fuser against simulated truth, door logic
against the shipped corridor, and every rejection of bad parameters.

The simulation: x' = v cos(yaw), y' = v sin(yaw), yaw' = w, integrated exactly over each
0.1 s command period, the commands clamped to 0.5 m/s and 1 rad/s and rounded to whole mm/s
and deg/s as the wire does.
"""

import itertools
import math
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mbase_driver import Odometry
from navigation.errors import ConfigError, UsageError
from navigation.geometry import Pose, compose, invert, wrap_angle
from navigation.mission.control import (
    STOP,
    ControlParams,
    VelocityCommand,
    at_stop,
    at_target,
    drive_to_command,
    is_centred,
    is_facing,
    line_follow_command,
    turn_command,
)
from navigation.mission.fusion import PoseFuser, vision_measurements
from navigation.mission.legs import Drive, Follow, Spin, Turn, follow_legs, route
from navigation.mission.params import FusionParams
from navigation.mission.plan import doors_along, reading_pose
from navigation.perception.measurement import Measurement
from navigation.world import default_world
from vision.positioning.corridor import Estimate

DT = 0.1
P = ControlParams()
DEG = math.radians(1.0)
CRAWL_M_S = 0.2  # the centre-line law at a crawl: coming onto the line from off it


def crawl(pose: Pose) -> VelocityCommand:
    """The centre-line law at a crawl, towards +x, without a stop."""
    return line_follow_command(pose, P, CRAWL_M_S)


def wire(c: VelocityCommand) -> tuple[float, float]:
    """What the base executes: clamped like the driver, rounded to whole mm/s and deg/s."""
    v = min(max(c.v_m_s, -0.5), 0.5)
    w = min(max(c.w_rad_s, -1.0), 1.0)
    return round(v * 1000) / 1000, math.radians(round(math.degrees(w)))


def move(pose: Pose, v: float, w: float, dt: float = DT) -> Pose:
    """The unicycle over one period at constant (v, w); yaw left unwrapped."""
    x, y, yaw = pose.x_m, pose.y_m, pose.yaw_rad
    if w == 0:
        return Pose(x + v * dt * math.cos(yaw), y + v * dt * math.sin(yaw), yaw)
    r = v / w
    return Pose(
        x + r * (math.sin(yaw + w * dt) - math.sin(yaw)),
        y - r * (math.cos(yaw + w * dt) - math.cos(yaw)),
        yaw + w * dt,
    )


def simulate(law, pose: Pose, seconds: float) -> tuple[list[Pose], list[tuple[float, float]]]:
    """Poses (before each command and after the last) and the commands as executed."""
    poses, commands = [pose], []
    for _ in range(round(seconds / DT)):
        vw = wire(law(pose))
        commands.append(vw)
        pose = move(pose, *vw)
        poses.append(pose)
    return poses, commands


def settled_at(flags: list[bool]) -> int | None:
    """Index from which every flag is true, or None."""
    for i in range(len(flags)):
        if all(flags[i:]):
            return i
    return None


# --- poses ---------------------------------------------------------------------------------


def test_wrap_angle_by_hand():
    assert wrap_angle(0.0) == 0.0
    assert wrap_angle(math.pi) == math.pi
    assert wrap_angle(-math.pi) == math.pi  # (-pi, pi]
    assert wrap_angle(3 * math.pi / 2) == pytest.approx(-math.pi / 2)
    assert wrap_angle(math.radians(370)) == pytest.approx(math.radians(10))


angles = st.floats(-50.0, 50.0, allow_nan=False)
poses = st.builds(
    Pose, st.floats(-10.0, 10.0), st.floats(-10.0, 10.0), st.floats(-math.pi, math.pi)
)


def close(a: Pose, b: Pose, tol: float = 1e-9) -> bool:
    return (
        abs(a.x_m - b.x_m) <= tol
        and abs(a.y_m - b.y_m) <= tol
        and abs(wrap_angle(a.yaw_rad - b.yaw_rad)) <= tol
    )


@settings(max_examples=200, deadline=None)
@given(angles)
def test_wrap_angle_is_in_range_and_the_same_direction(a):
    w = wrap_angle(a)
    assert -math.pi < w <= math.pi
    assert math.cos(w) == pytest.approx(math.cos(a), abs=1e-12)
    assert math.sin(w) == pytest.approx(math.sin(a), abs=1e-12)


@settings(max_examples=200, deadline=None)
@given(poses)
def test_compose_then_invert_is_the_identity(a):
    identity = Pose(0.0, 0.0, 0.0)
    assert close(compose(a, invert(a)), identity)
    assert close(compose(invert(a), a), identity)
    assert close(invert(invert(a)), a)


@settings(max_examples=200, deadline=None)
@given(poses, poses, poses)
def test_odometry_increments_compose_back(a, b, c):
    u = compose(invert(a), b)  # the increment from a to b, in a's frame
    assert close(compose(a, u), b)
    assert close(compose(compose(a, b), c), compose(a, compose(b, c)))


def test_compose_by_hand():
    # facing +y, one metre forward and 0.1 m to the left ends at (x - 0.1, y + 1)
    got = compose(Pose(1.0, 0.5, math.pi / 2), Pose(1.0, 0.1, math.pi / 2))
    assert (got.x_m, got.y_m, got.yaw_rad) == pytest.approx((0.9, 1.5, math.pi))


# --- centring --------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "heading_deg, offset_m",
    [(-15, -0.4), (-15, 0.4), (15, -0.4), (15, 0.4), (-20, 0.5), (20, 0.5), (20, -0.5)],
)
def test_centring_from_the_corners_of_the_start_box(heading_deg, offset_m):
    poses, commands = simulate(crawl, Pose(0.6, offset_m, math.radians(heading_deg)), 15.0)
    i = settled_at([is_centred(p, P) for p in poses])
    assert i is not None, "not centred within 15 s"
    assert i * DT <= 15.0
    final = poses[-1]
    assert abs(final.y_m) <= 0.02 and abs(math.degrees(wrap_angle(final.yaw_rad))) <= 0.5
    assert max(abs(p.y_m) for p in poses) < 1.0  # in the corridor (walls at 1.25)
    overshoot = max(-math.copysign(1.0, offset_m) * p.y_m for p in poses)
    assert overshoot <= 0.005  # measured 0.7 mm: the wire's 1 deg/s rounding; 13 mm at zeta 0.7
    assert all(v > 0 for v, _ in commands)  # driving slowly forward all the way


def test_centring_crawls_and_is_centred_needs_both_tolerances():
    c = crawl(Pose(0.6, 0.0, 0.0))
    assert c == VelocityCommand(CRAWL_M_S, 0.0)
    assert is_centred(Pose(1.0, 0.019, math.radians(0.49)), P)
    assert not is_centred(Pose(1.0, 0.021, 0.0), P)
    assert not is_centred(Pose(1.0, 0.0, math.radians(-0.51)), P)
    assert is_centred(Pose(1.0, 0.0, 2 * math.pi), P)  # angles wrapped


def test_the_start_prior_is_not_centred():
    fuser = PoseFuser((0.6, 0.0, 0.0))
    assert is_centred(fuser.pose, P)  # the prior's mean is on the line ...
    assert not is_centred(fuser.pose, P, fuser.sd)  # ... but nothing has been measured


def test_centre_line_law_steers_towards_the_line():
    # left of the line and parallel to it: turn right; right of it: turn left
    assert crawl(Pose(1.0, 0.2, 0.0)).w_rad_s < 0
    assert crawl(Pose(1.0, -0.2, 0.0)).w_rad_s > 0
    # already heading at the line at the steepest approach angle: go straight
    c = crawl(Pose(1.0, 0.4, -P.approach_angle_max_rad))
    assert c.w_rad_s == pytest.approx(0.0, abs=1e-12)


# --- line following --------------------------------------------------------------------------


@pytest.mark.parametrize(
    "start, stop_x, direction",
    [
        (Pose(0.6, 0.0, 0.0), 2.0, 1),
        (Pose(0.6, 0.03, math.radians(-2.0)), 4.0, 1),
        (Pose(2.0, 0.0, 0.0), 2.3, 1),  # too short to reach cruise speed
        (Pose(4.0, -0.02, math.pi + math.radians(1.0)), 0.6, -1),  # back home, facing -x
    ],
)
def test_line_following_stops_at_stop_x_without_overshoot(start, stop_x, direction):
    poses, commands = simulate(
        lambda p: line_follow_command(p, P, stop_x_m=stop_x, direction=direction), start, 20.0
    )
    final = poses[-1]
    assert abs(final.x_m - stop_x) <= 0.02
    assert at_stop(final, stop_x, P)
    assert commands[-1] == (0.0, 0.0)
    assert max(direction * (p.x_m - stop_x) for p in poses) <= 0.0  # never past the stop
    speeds = [v for v, _ in commands]
    assert max(speeds) <= P.cruise_speed_m_s
    assert min(speeds) >= 0.0
    # deceleration at most 0.3 m/s^2 (one period's change, plus a mm/s of rounding)
    drops = [a - b for a, b in itertools.pairwise(speeds) if b > 0]
    assert max(drops, default=0.0) <= P.decel_m_s2 * DT + 0.001
    assert abs(final.y_m) <= 0.02 and abs(math.sin(final.yaw_rad)) <= math.radians(1.0)


def test_line_following_cruises_and_the_stop_profile_by_hand():
    assert line_follow_command(Pose(1.0, 0.0, 0.0), P) == VelocityCommand(0.3, 0.0)
    assert line_follow_command(Pose(1.0, 0.0, 0.0), P, 0.2).v_m_s == 0.2
    # planned from the distance d' = d - v T left after the period (T = 0.1 s):
    # 6 cm before the stop, the linear part v = 2 /s * d': v = 0.12 / 1.2 = 0.1, d' = 0.05
    c = line_follow_command(Pose(1.94, 0.0, 0.0), P, stop_x_m=2.0)
    assert c.v_m_s == pytest.approx(0.1)
    # 0.2 m before, the square root v^2 = v1^2 + 2 a (d' - d1), v1 = a / k = 0.15 m/s,
    # d1 = a / k^2 = 0.075 m; solved by hand (a quadratic in v): v = 0.28369 m/s
    c = line_follow_command(Pose(1.8, 0.0, 0.0), P, speed_m_s=0.5, stop_x_m=2.0)
    assert c.v_m_s == pytest.approx(0.28369, abs=1e-5)
    assert c.v_m_s**2 == pytest.approx(0.15**2 + 2 * 0.3 * (0.2 - c.v_m_s * 0.1 - 0.075))
    # within half the tolerance (the law's aim), or past the stop: stand
    assert line_follow_command(Pose(1.995, 0.0, 0.0), P, stop_x_m=2.0) == STOP
    assert line_follow_command(Pose(1.994, 0.0, 0.0), P, stop_x_m=2.0).v_m_s == pytest.approx(
        2 * 0.006 / 1.2
    )
    # a gentler final approach would crawl below the creep speed: held at min_speed_m_s
    gentle = ControlParams(stop_gain_1_s=0.5)
    assert line_follow_command(Pose(1.994, 0.0, 0.0), gentle, stop_x_m=2.0).v_m_s == 0.005
    assert line_follow_command(Pose(2.1, 0.0, 0.0), P, stop_x_m=2.0) == STOP


def test_line_following_rejects_bad_speed_and_direction():
    with pytest.raises(UsageError, match="speed_m_s"):
        line_follow_command(Pose(0.6, 0.0, 0.0), P, speed_m_s=0.9)
    with pytest.raises(UsageError, match="direction"):
        line_follow_command(Pose(0.6, 0.0, 0.0), P, direction=0)


# --- turning ---------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "start_deg, target_deg, turned_deg",
    [(0, 90, 90), (0, -90, -90), (0, 180, 180), (90, -90, 180), (170, -170, 20), (-90, 0, 90)],
)
def test_turns_finish_within_tolerance(start_deg, target_deg, turned_deg):
    target = math.radians(target_deg)
    poses, commands = simulate(
        lambda p: turn_command(p.yaw_rad, target, P), Pose(2.0, 0.0, math.radians(start_deg)), 6.0
    )
    final = poses[-1]
    assert is_facing(final.yaw_rad, target, P)
    assert math.degrees(final.yaw_rad - poses[0].yaw_rad) == pytest.approx(turned_deg, abs=1.0)
    done = next(i for i, p in enumerate(poses) if is_facing(p.yaw_rad, target, P))
    # by hand: at 1 rad/s down to 0.5 rad to go, then w = 2 /s * err, e^(-2 t), to 1 deg
    turn = math.radians(abs(turned_deg))
    by_hand = max(turn - 0.5, 0.0) + math.log(min(turn, 0.5) / math.radians(1.0)) / 2
    assert done * DT <= by_hand + 0.2
    stopped = commands.index((0.0, 0.0))
    assert all(c == (0.0, 0.0) for c in commands[stopped:])  # and it stays stopped
    assert abs(math.degrees(wrap_angle(target - final.yaw_rad))) <= 0.5  # the law aims at half
    # no overshoot: the error never changes sign by more than the tolerance
    errors = [math.degrees(wrap_angle(target - p.yaw_rad)) for p in poses]
    assert min(e * math.copysign(1.0, turned_deg) for e in errors) >= -1.0
    assert all(v == 0.0 for v, _ in commands)


def test_turn_rate_saturates_and_never_stalls_below_the_wire_resolution():
    assert turn_command(0.0, math.pi / 2, P) == VelocityCommand(0.0, P.max_turn_rad_s)
    assert turn_command(0.0, -math.pi / 2, P) == VelocityCommand(0.0, -P.max_turn_rad_s)
    assert turn_command(0.0, math.radians(1.5), P).w_rad_s == pytest.approx(math.radians(3.0))
    gentle = ControlParams(turn_gain_1_s=0.3)
    small = turn_command(0.0, math.radians(1.5), gentle)  # 0.45 deg/s would round to 0
    assert small.w_rad_s == pytest.approx(math.radians(2.0))
    assert wire(small)[1] > 0
    # within half the facing tolerance it stands; just outside, at least 2 deg/s
    assert turn_command(0.0, math.radians(0.4), P) == STOP
    assert turn_command(0.0, math.radians(-0.6), P).w_rad_s == pytest.approx(math.radians(-2.0))
    assert is_facing(math.radians(179.5), math.radians(-179.8), P)  # across +-pi


# --- short straight moves ----------------------------------------------------------------------


@pytest.mark.parametrize(
    "start, target, sign",
    [
        (Pose(2.0, 0.0, math.pi / 2 + math.radians(0.8)), (2.0, -0.25), -1),  # back to read L2
        (Pose(4.0, 0.0, -math.pi / 2), (4.0, 0.25), -1),  # back to read R4
        (Pose(2.0, -0.25, math.pi / 2), (2.0, 0.0), 1),  # forward to the line again
        (Pose(0.6, 0.0, 0.0), (1.6, 0.05), 1),  # a metre, with a sideways error
    ],
)
def test_drive_to_forwards_and_backwards(start, target, sign):
    poses, commands = simulate(lambda p: drive_to_command(p, target, P), start, 15.0)
    final = poses[-1]
    assert at_target(final, target, P)
    assert math.hypot(final.x_m - target[0], final.y_m - target[1]) <= 0.02
    moving = [v for v, _ in commands if v != 0]
    assert moving and all(math.copysign(1.0, v) == sign for v in moving)
    assert max(abs(v) for v in moving) <= P.approach_speed_m_s
    assert commands[-1] == (0.0, 0.0)
    # straight: the heading hardly changes
    assert abs(wrap_angle(final.yaw_rad - start.yaw_rad)) <= math.radians(5.0)


def test_drive_to_chooses_the_direction_by_where_the_target_is():
    facing_up = Pose(2.0, 0.0, math.pi / 2)
    assert drive_to_command(facing_up, (2.0, 0.5), P).v_m_s > 0
    assert drive_to_command(facing_up, (2.0, -0.5), P).v_m_s < 0
    assert drive_to_command(facing_up, (2.0, 0.005), P) == STOP
    assert drive_to_command(facing_up, (2.0, 0.006), P).v_m_s == pytest.approx(0.01)
    assert at_target(facing_up, (2.0, 0.009), P)
    assert not at_target(facing_up, (2.0, -0.011), P)


# --- pose fusion -------------------------------------------------------------------------------


def quantised(odom: Pose) -> tuple[float, float, float]:
    """What the board reports, in SI: whole mm, whole degrees."""
    return (
        round(odom.x_m * 1000) / 1000,
        round(odom.y_m * 1000) / 1000,
        math.radians(round(math.degrees(wrap_angle(odom.yaw_rad)))),
    )


def test_predict_composes_odometry_onto_the_start_by_hand():
    fuser = PoseFuser((1.0, 0.5, math.pi / 2))
    pose = fuser.predict((0.2, 0.1, 0.0))
    assert (pose.x_m, pose.y_m, pose.yaw_rad) == pytest.approx((0.9, 0.7, math.pi / 2))
    # an odometry that did not start at zero, given as mbase_driver's Odometry
    fuser = PoseFuser((1.0, 0.5, math.pi / 2), start_odom=(1.0, 1.0, 0.0))
    pose = fuser.predict(Odometry(0.0, 1.2, 1.1, 0.0))
    assert (pose.x_m, pose.y_m, pose.yaw_rad) == pytest.approx((0.9, 0.7, math.pi / 2))


def test_stationary_vision_converges_with_the_sd_worked_out_by_hand():
    # n independent measurements of sd s on a prior of sd s0: posterior 1/sqrt(1/s0^2 + n/s^2)
    n, sd_y, sd_yaw = 50, 0.02, math.radians(1.0)
    truth_y, truth_yaw = 0.10, math.radians(5.0)
    want_y = 1 / math.sqrt(1 / 0.5**2 + n / sd_y**2)
    want_yaw = 1 / math.sqrt(1 / math.radians(20) ** 2 + n / sd_yaw**2)
    z = []
    for seed in range(30):
        rng = np.random.default_rng(seed)
        fuser = PoseFuser((0.6, 0.0, 0.0), FusionParams(heading_step_rad=1e-9))  # exact
        for _ in range(n):
            fuser.correct(
                (0.0, 0.0, 0.0),
                heading=(truth_yaw + rng.normal(0, sd_yaw), sd_yaw),
                offset=(truth_y + rng.normal(0, sd_y), sd_y),
            )
        sd_state = np.sqrt(np.diag(fuser.covariance))
        assert sd_state == pytest.approx([want_y, want_yaw], rel=1e-6)
        assert (fuser.sd.y_m, fuser.sd.yaw_rad) == pytest.approx((want_y, want_yaw), rel=1e-6)
        pose = fuser.pose
        assert pose.x_m == 0.6  # x is never corrected
        z.append([(pose.y_m - truth_y) / want_y, (pose.yaw_rad - truth_yaw) / want_yaw])
    z = np.array(z)
    assert np.all(np.abs(z) < 4)
    rms = np.sqrt(np.mean(z**2, axis=0))
    assert np.all((rms > 0.6) & (rms < 1.4))


def _drive(seconds: float, seed: int, start_truth: Pose, fuser_start=(0.6, 0.0, 0.0)):
    """A weaving drive: truth, the board's drifting, rounded odometry, vision every 0.3 s.

    Returns (truth, fused, odometry alone, fused sd) per step, odometry alone being the start
    prior composed with the reports."""
    rng = np.random.default_rng(seed)
    fuser = PoseFuser(fuser_start)
    truth, odom = start_truth, Pose(0.0, 0.0, 0.0)
    sd_y, sd_yaw = 0.005, math.radians(0.1)
    rows = []
    for k in range(round(seconds / DT)):
        report = quantised(odom)
        fuser.predict(report)
        if k % 3 == 0:
            fuser.correct(
                report,
                heading=(wrap_angle(truth.yaw_rad) + rng.normal(0, sd_yaw), sd_yaw),
                offset=(truth.y_m + rng.normal(0, sd_y), sd_y),
            )
        alone = compose(Pose(*fuser_start), Pose(*report))
        rows.append((truth, fuser.pose, alone, fuser.sd))
        # weaving gently, and steered back towards the line (the corridor is 2.5 m wide)
        v = 0.25
        w = 0.05 * math.sin(0.8 * k * DT) - 0.5 * truth.y_m - 0.5 * wrap_angle(truth.yaw_rad)
        v, w = wire(VelocityCommand(v, w))
        truth = move(truth, v, w)
        # the board's odometry: its right wheel 1 % larger than it thinks over a 0.41 m track:
        # distance 0.5 % short, turns 1 % short, and a drift of 0.01 v / 0.41 m to the right
        odom = move(odom, v * 0.995, w * 0.99 - 0.01 * v / 0.41)
    return rows


def test_quantised_odometry_with_vision_beats_odometry_alone():
    rows = _drive(20.0, seed=3, start_truth=Pose(0.6, 0.0, 0.0))
    truth = np.array([(t.y_m, t.yaw_rad) for t, *_ in rows])
    fused = np.array([(f.y_m, f.yaw_rad) for _, f, _, _ in rows])
    alone = np.array([(a.y_m, a.yaw_rad) for _, _, a, _ in rows])
    rms_fused = np.sqrt(np.mean((fused - truth) ** 2, axis=0))
    rms_alone = np.sqrt(np.mean((alone - truth) ** 2, axis=0))
    assert np.all(rms_fused < rms_alone / 4)
    # what is left is mostly the heading the rounded odometry cannot show between frames
    assert rms_fused[0] < 0.005 and rms_fused[1] < math.radians(0.4)
    # x: odometry's, to about the 0.5 % scale error over the 5 m driven
    t, f = rows[-1][0], rows[-1][1]
    assert abs(f.x_m - t.x_m) < 0.01 * 5


def test_a_wrong_start_prior_is_corrected():
    rows = _drive(5.0, seed=4, start_truth=Pose(0.6, 0.3, math.radians(-12.0)))
    first_truth, first_fused, _, _ = rows[0]
    assert abs(first_fused.y_m - first_truth.y_m) < 0.015  # from 0.3 m, with the first frame
    for truth, fused, _, sd in rows[-20:]:  # the last 2 s
        assert abs(fused.y_m - truth.y_m) < 3 * sd.y_m
        assert abs(wrap_angle(fused.yaw_rad - truth.yaw_rad)) < 3 * sd.yaw_rad
        assert sd.y_m < 0.01 and sd.yaw_rad < math.radians(0.6)


def test_none_measurements_leave_the_estimate_to_prediction():
    a, b = PoseFuser((0.6, 0.0, 0.0)), PoseFuser((0.6, 0.0, 0.0))
    for odom in [(0.1, 0.0, 0.0), (0.3, 0.01, math.radians(3.0)), (0.5, 0.02, math.radians(4.0))]:
        pa = a.predict(odom)
        b.predict(odom)
        fix = b.correct(odom, heading=None, offset=None)
        assert pa == fix.pose and not fix.heading_used and not fix.offset_used
        np.testing.assert_array_equal(a.covariance, b.covariance)
    assert b.rejected == 0


def test_a_late_frame_corrects_the_pose_now():
    quiet = FusionParams(yaw_drift_rad=1e-9, yaw_drift_per_turn=1e-9, lateral_drift_m=1e-9)
    m = {"heading": (math.radians(2.0), 1e-3), "offset": (0.05, 0.002)}
    early, late = PoseFuser((0.6, 0.0, 0.0), quiet), PoseFuser((0.6, 0.0, 0.0), quiet)
    o1, o2 = (0.2, 0.0, 0.0), (0.5, 0.0, 0.0)
    early.predict(o1)
    early.correct(o1, **m)
    want = early.predict(o2)
    late.predict(o1)
    late.predict(o2)
    got = late.correct(o1, **m).pose  # the frame from o1 arrives after o2
    assert (got.x_m, got.y_m, got.yaw_rad) == pytest.approx((want.x_m, want.y_m, want.yaw_rad))
    # by hand: the pose at o1 moved to y = 0.05 (nearly), then 0.3 m on at 2 degrees
    assert got.y_m == pytest.approx(0.05 + 0.3 * math.sin(math.radians(2.0)), abs=2e-3)


def test_the_heading_rounding_is_in_the_sd_but_does_not_accumulate():
    fuser = PoseFuser((0.6, 0.0, 0.0))
    q = math.radians(1.0) ** 2 / 12  # uniform within half a degree
    for _ in range(5):
        fuser.correct((0.0, 0.0, 0.0), heading=(0.0, 1e-4), offset=(0.0, 1e-3))
    assert fuser.covariance[1, 1] < 1e-7  # the frames corrected the rounding too
    for _ in range(50):  # standing still: the reports keep coming, nothing drifts
        fuser.predict((0.0, 0.0, 0.0))
    assert fuser.sd.yaw_rad == pytest.approx(math.sqrt(fuser.covariance[1, 1] + q))
    assert fuser.sd.yaw_rad < math.radians(0.3)


def test_an_outlier_is_rejected_and_counted():
    fuser = PoseFuser((0.6, 0.0, 0.0))
    for _ in range(5):
        fuser.correct((0.0, 0.0, 0.0), heading=(0.0, DEG / 10), offset=(0.0, 0.005))
    before = fuser.pose
    after = fuser.correct((0.0, 0.0, 0.0), offset=(0.5, 0.005))
    assert after.pose == before and not after.offset_used and fuser.rejected == 1


def test_vision_that_keeps_disagreeing_is_believed_in_the_end():
    # odometry that drifted beyond its model must not lock vision out: three rejections in a
    # row, and the fourth frame is taken
    fuser = PoseFuser((0.6, 0.0, 0.0))
    for _ in range(5):
        fuser.correct((0.0, 0.0, 0.0), heading=(0.0, DEG / 10), offset=(0.0, 0.005))
    for _ in range(3):
        fix = fuser.correct((0.0, 0.0, 0.0), heading=(math.radians(8.0), DEG / 10))
        assert fix.pose.yaw_rad == 0 and not fix.heading_used
    assert fuser.rejected == 3
    fix = fuser.correct((0.0, 0.0, 0.0), heading=(math.radians(8.0), DEG / 10))
    assert fix.heading_used and math.degrees(fix.pose.yaw_rad) == pytest.approx(8.0, abs=0.01)
    assert fuser.rejected == 3
    # an outlier among good frames only: the count starts again
    fuser.correct((0.0, 0.0, 0.0), heading=(math.radians(30.0), DEG / 10))
    assert fuser.rejected == 4


def test_the_gate_is_sds_plus_a_floor():
    # converged: the estimate's sd is well under the floors, the measurements' too
    p = FusionParams()
    tight = (0.0, 1e-4)

    def converged() -> PoseFuser:
        fuser = PoseFuser((0.6, 0.0, 0.0), FusionParams(heading_step_rad=1e-9))
        for _ in range(20):
            fuser.correct((0.0, 0.0, 0.0), heading=tight, offset=(0.0, 1e-4))
        return fuser

    fuser = converged()
    spread_y = math.hypot(fuser.sd.y_m, 1e-4)
    gate_y = p.gate_sigma * spread_y + 0.02  # 2 cm and a hair
    assert converged().correct((0.0, 0.0, 0.0), offset=(gate_y - 1e-4, 1e-4)).offset_used
    assert not converged().correct((0.0, 0.0, 0.0), offset=(gate_y + 1e-4, 1e-4)).offset_used
    spread_yaw = math.hypot(fuser.sd.yaw_rad, 1e-4)
    gate_yaw = p.gate_sigma * spread_yaw + math.radians(0.5)
    assert converged().correct((0.0, 0.0, 0.0), heading=(gate_yaw - 1e-4, 1e-4)).heading_used
    assert not converged().correct((0.0, 0.0, 0.0), heading=(gate_yaw + 1e-4, 1e-4)).heading_used
    # each measurement is gated on its own
    fix = converged().correct((0.0, 0.0, 0.0), heading=tight, offset=(0.1, 1e-4))
    assert fix.heading_used and not fix.offset_used


def test_the_gate_may_be_off():
    fuser = PoseFuser((0.6, 0.0, 0.0), FusionParams(gate_sigma=math.inf))
    for _ in range(5):
        fuser.correct((0.0, 0.0, 0.0), heading=(0.0, DEG / 10), offset=(0.0, 0.005))
    fix = fuser.correct((0.0, 0.0, 0.0), offset=(0.5, 0.005))
    assert fix.offset_used and fuser.rejected == 0
    # taken with the weight of one frame against five like it: a sixth of the way
    assert fix.pose.y_m == pytest.approx(0.5 / 6, rel=0.01)


def test_vision_facing_back_home_and_facing_a_wall():
    # facing -x: measurements in the map frame, the heading's innovation wrapped across +-pi
    fuser = PoseFuser((4.0, 0.0, math.pi))
    yaw = wrap_angle(math.pi + math.radians(2.0))  # -178 deg
    pose = fuser.correct((0.0, 0.0, 0.0), heading=(yaw, 1e-3), offset=(-0.1, 1e-3)).pose
    assert math.degrees(pose.yaw_rad) == pytest.approx(-178.0, abs=0.01)
    assert pose.y_m == pytest.approx(-0.1, abs=1e-4)
    assert fuser.rejected == 0
    # facing a side wall, vision is not used
    fuser = PoseFuser((2.0, 0.0, math.pi / 2))
    before = fuser.pose
    fix = fuser.correct((0.0, 0.0, 0.0), heading=(0.0, 1e-3), offset=(0.0, 1e-3))
    assert fix.pose == before and not fix.heading_used and not fix.offset_used
    assert fuser.rejected == 2


def test_bad_inputs_to_the_fuser():
    fuser = PoseFuser((0.6, 0.0, 0.0))
    with pytest.raises(UsageError, match="sd"):
        fuser.correct((0.0, 0.0, 0.0), offset=(0.1, 0.0))
    with pytest.raises(UsageError, match="heading"):
        fuser.correct((0.0, 0.0, 0.0), heading=(math.nan, 0.01))
    with pytest.raises(UsageError, match="heading"):
        fuser.correct((0.0, 0.0, 0.0), heading=0.1)
    with pytest.raises(UsageError, match="odometry"):
        fuser.predict((0.0, 0.0))
    with pytest.raises(UsageError, match="start_pose_map"):
        PoseFuser((0.6, "0", 0.0))


def test_vision_measurements_from_a_corridor_view_in_si():
    view = SimpleNamespace(heading_deg=Estimate(2.0, 0.5), offset_m=Estimate(-0.1, 0.01))
    heading, offset = vision_measurements(view)
    assert isinstance(heading, Measurement) and isinstance(offset, Measurement)
    assert heading == pytest.approx((math.radians(2.0), math.radians(0.5)))
    assert (offset.value, offset.sd) == (-0.1, 0.01)
    assert vision_measurements(SimpleNamespace(heading_deg=None, offset_m=None)) == (None, None)


@pytest.mark.parametrize("seed", [0, 1])
@pytest.mark.parametrize("heading_deg, offset_m", [(-15, -0.4), (-15, 0.4), (15, -0.4), (15, 0.4)])
def test_centring_on_the_fused_pose_meets_the_mission_bar(heading_deg, offset_m, seed):
    """Closed loop: laws on the fuser's estimate, drifting rounded odometry, noisy vision every
    0.3 s, a start off the line that the prior does not know."""
    rng = np.random.default_rng(seed)
    fuser = PoseFuser((0.6, 0.0, 0.0))
    truth = Pose(0.6, offset_m, math.radians(heading_deg))
    odom = Pose(0.0, 0.0, 0.0)
    sd_y, sd_yaw = 0.005, math.radians(0.05)
    centred_at = None
    for k in range(200):
        report = quantised(odom)
        fuser.predict(report)
        if k % 3 == 0:
            fuser.correct(
                report,
                heading=(wrap_angle(truth.yaw_rad) + rng.normal(0, sd_yaw), sd_yaw),
                offset=(truth.y_m + rng.normal(0, sd_y), sd_y),
            )
        if centred_at is None and is_centred(fuser.pose, P, fuser.sd):
            centred_at = k
        if centred_at is not None:  # the bar: 1 deg and 5 cm true, from then on
            assert abs(math.degrees(wrap_angle(truth.yaw_rad))) <= 1.0
            assert abs(truth.y_m) <= 0.05
            if k > centred_at + 30:
                break
        assert abs(truth.y_m) < 1.0
        v, w = wire(crawl(fuser.pose))
        truth = move(truth, v, w)
        odom = move(odom, v * 1.01, w * 1.01)
    assert centred_at is not None and centred_at * DT <= 15.0


# --- legs ----------------------------------------------------------------------------------


def test_a_route_turns_drives_and_turns_and_backs_up_when_that_turns_less():
    assert route(Pose(1.0, 0.0, 0.0), (1.5, 0.0), 0.0, P) == [Turn(0.0), Drive(1.5, 0.0), Turn(0.0)]
    # the point behind, facing away from it at the end: back up there instead of turning twice
    legs = route(Pose(1.0, 0.0, 0.0), (0.5, 0.0), 0.0, P)
    assert legs == [Turn(0.0), Drive(0.5, 0.0), Turn(0.0)]
    # within two position tolerances: only the final turn
    assert route(Pose(1.0, 0.0, 0.0), (1.015, 0.0), math.pi / 2, P) == [Turn(math.pi / 2)]


def test_legs_are_followed_in_order_until_each_is_done():
    legs: list = [Turn(math.pi / 2), Spin(0.1, 5.0), Follow(2.0), Drive(2.0, 0.5)]
    assert follow_legs(legs, Pose(1.0, 0.0, 0.0), 0.0, P) == turn_command(0.0, math.pi / 2, P)
    # facing: the turn is done, the spin runs until its time
    facing = Pose(1.0, 0.0, math.pi / 2)
    assert follow_legs(legs, facing, 4.0, P) == VelocityCommand(0.0, 0.1) and len(legs) == 3
    along = Pose(1.0, 0.0, 0.0)
    assert follow_legs(legs, along, 5.0, P) == line_follow_command(along, P, stop_x_m=2.0)
    back = Pose(3.0, 0.0, math.pi)  # facing home, the centre line is followed that way
    assert follow_legs([Follow(2.0)], back, 0.0, P) == line_follow_command(
        back, P, stop_x_m=2.0, direction=-1
    )
    at_two = Pose(2.0, 0.0, math.pi / 2)
    assert follow_legs(legs, at_two, 5.0, P) == drive_to_command(at_two, (2.0, 0.5), P)
    assert follow_legs(legs, Pose(2.0, 0.5, math.pi / 2), 5.0, P) is None and legs == []


# --- doors -------------------------------------------------------------------------------------


def test_doors_along_the_default_corridor():
    world = default_world()

    def ids(doors):
        return [d.id for d in doors]

    assert ids(doors_along(world, 0.6)) == ["L2", "R2", "L4", "R4"]
    assert ids(doors_along(world, 2.0)) == ["L2", "R2", "L4", "R4"]  # at x = 2.0: included
    assert ids(doors_along(world, 2.01)) == ["L4", "R4"]
    assert ids(doors_along(world, 6.0)) == []  # the exit door has no plate
    assert ids(doors_along(world, 6.0, direction=-1)) == ["L4", "R4", "L2", "R2"]
    with pytest.raises(UsageError, match="direction"):
        doors_along(world, 0.6, direction=2)


def test_reading_poses_by_hand():
    world = default_world()
    # left wall at y = +1.25, 1.5 m from the plate: y = -0.25, facing +y
    rp = reading_pose(world, world.door("L2"))
    assert rp.stop_x_m == 2.0 and rp.distance_m == 1.5
    assert (rp.pose.x_m, rp.pose.y_m, rp.pose.yaw_rad) == pytest.approx((2.0, -0.25, math.pi / 2))
    # right wall at y = -1.25: y = +0.25, facing -y
    rp = reading_pose(world, world.door("R4"))
    assert (rp.pose.x_m, rp.pose.y_m, rp.pose.yaw_rad) == pytest.approx((4.0, 0.25, -math.pi / 2))
    # 2.4 m would leave 0.1 m to the opposite wall: clamped to 0.3 m, 2.2 m from the plate
    rp = reading_pose(world, world.door("L4"), distance_m=2.4)
    assert rp.pose.y_m == pytest.approx(-0.95) and rp.distance_m == pytest.approx(2.2)
    rp = reading_pose(world, world.door("R2"), distance_m=0.8)
    assert rp.pose.y_m == pytest.approx(-0.45)


def test_reading_pose_rejects_what_cannot_be_read():
    world = default_world()
    with pytest.raises(UsageError, match="EXIT"):
        reading_pose(world, world.door("EXIT"))
    with pytest.raises(UsageError, match="distance_m"):
        reading_pose(world, world.door("L2"), distance_m=0.0)
    with pytest.raises(UsageError, match="clearance_m"):
        reading_pose(world, world.door("L2"), clearance_m=3.0)


# --- parameters --------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"cruise_speed_m_s": "fast"}, "must be a number"),
        ({"turn_gain_1_s": True}, "must be a number"),
        ({"decel_m_s2": 0.0}, "positive finite"),
        ({"max_turn_rad_s": -1.0}, "positive finite"),
        ({"max_speed_m_s": math.inf}, "positive finite"),
        ({"position_tolerance_m": math.nan}, "positive finite"),
        ({"cruise_speed_m_s": 0.6}, "above max_speed_m_s"),
        ({"min_speed_m_s": 0.0004}, "whole mm/s"),
        ({"min_speed_m_s": 0.25}, "slowest speed"),
        ({"min_turn_rad_s": math.radians(0.4)}, "1 deg/s"),
        ({"min_turn_rad_s": 1.2}, "at most max_turn_rad_s"),
        ({"stop_gain_1_s": 10.0}, "overshoot"),
        ({"turn_gain_1_s": 12.0}, "overshoot"),
        ({"min_speed_m_s": 0.1, "position_tolerance_m": 0.019}, "step over"),
        ({"min_turn_rad_s": math.radians(5.1)}, "step over"),
        ({"approach_angle_max_rad": math.pi / 2}, "pi/2"),
        ({"heading_gain_1_m": 11.9}, "overshoot"),
    ],
)
def test_control_params_reject(kwargs, message):
    with pytest.raises(ConfigError, match=message):
        ControlParams(**kwargs)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"start_y_sd_m": "big"}, "must be a number"),
        ({"yaw_drift_rad": 0.0}, "positive finite"),
        ({"start_yaw_sd_rad": math.inf}, "positive finite"),
    ],
)
def test_fusion_params_reject(kwargs, message):
    with pytest.raises(ConfigError, match=message):
        FusionParams(**kwargs)


def test_params_defaults_are_valid_and_the_gate_may_be_off():
    assert ControlParams().cruise_speed_m_s == 0.3
    assert FusionParams(gate_sigma=math.inf).gate_sigma == math.inf
    assert issubclass(ConfigError, ValueError)
