"""path_kind="joint": a straight line in joint space, timed by the faster joint.

References computed here, independent of the planner: the trapezoid T = D / v + v / a (D >= v^2 / a)
and the triangle T = 2 sqrt(D / a) of the faster joint's travel D; the joint line
(pan - p0) / (p1 - p0) = (tilt - t0) / (t1 - t0); the joints' limits from finite differences of the
commanded stream, at rest before the first and after the last sample (as the servo sees it).
"""
import dataclasses
import math

import numpy as np
import pytest
from closed_forms import trapezoid_s

from pantilt.controller.errors import InputValueError, TargetError
from pantilt.controller.geometry import kinematics as kin
from pantilt.controller.geometry import quaternion as q
from pantilt.controller.motion.planner import plan_move, resolve_target
from pantilt.controller.motion.targets import JointTarget, LookAtTarget, QuatTarget, RelativeTarget
from pantilt.controller.settings.model import DEFAULT_HEAD

RATES_HZ = (50.0, 100.0, 200.0, 1000.0)
SLOW_TILT = dataclasses.replace(DEFAULT_HEAD, tilt=dataclasses.replace(DEFAULT_HEAD.tilt, max_velocity_dps=30.0,
                                                                        max_accel_dps2=100.0))


def joint_move(start, target, head=DEFAULT_HEAD, **motion):
    motion = {"speed_dps": 20.0, "accel_dps2": 80.0, "rate_hz": 100.0} | motion
    return plan_move(head, *start, target, path_kind="joint", **motion)


def stream_rates(angle_deg, rate_hz):
    """Peak |velocity| and |acceleration| of the commanded stream, at rest before and after."""
    stream = np.concatenate([[angle_deg[0]], angle_deg, [angle_deg[-1]]])
    return np.abs(np.diff(stream)).max() * rate_hz, np.abs(np.diff(stream, 2)).max() * rate_hz ** 2


def assert_joint_limits(head, plan):
    for joint, angle in ((head.pan, plan.pan_deg), (head.tilt, plan.tilt_deg)):
        assert angle.min() >= joint.min_deg and angle.max() <= joint.max_deg
        velocity, accel = stream_rates(angle, plan.rate_hz)
        assert velocity <= joint.max_velocity_dps * (1 + 1e-6), (joint.name, plan.rate_hz, velocity)
        assert accel <= joint.max_accel_dps2 * (1 + 1e-6), (joint.name, plan.rate_hz, accel)


@pytest.mark.parametrize("rate_hz", RATES_HZ)
def test_a_pan_row_keeps_its_tilt_and_takes_the_trapezoid_of_the_pan_travel(rate_hz):
    plan = joint_move((60.0, 30.0), RelativeTarget(-120.0, 0.0), rate_hz=rate_hz)
    assert np.all(plan.tilt_deg == 30.0)
    assert np.all(np.diff(plan.pan_deg) <= 0.0)
    assert (plan.pan_deg[-1], plan.tilt_deg[-1]) == (-60.0, 30.0)
    # 120 deg of pan at 20 deg/s with 80 deg/s^2 ramps, rounded up to a tick
    expected_s = 120.0 / 20.0 + 20.0 / 80.0
    assert expected_s - 1e-9 <= plan.duration_s <= expected_s + 1.0 / rate_hz + 1e-9
    # speed is the faster joint's (pan's) speed; the boresight's is 20 cos 30 deg/s on this row
    pan_speed, pan_accel = stream_rates(plan.pan_deg, rate_hz)
    assert 20.0 * 0.99 <= pan_speed <= 20.0 * (1 + 1e-9)
    assert pan_accel <= 80.0 * (1 + 1e-6)
    d = plan.boresight
    bore_speed = np.degrees(np.arccos(np.clip(np.sum(d[1:] * d[:-1], axis=1), -1.0, 1.0))) * rate_hz
    assert bore_speed.max() == pytest.approx(20.0 * math.cos(math.radians(30.0)), rel=0.01)
    assert plan.path_angle_deg == pytest.approx(120.0 * math.cos(math.radians(30.0)), rel=1e-4)
    assert "Joint-space line" in plan.route and not plan.slowed.any()


def test_the_same_row_on_the_great_circle_bows_up_towards_the_zenith():
    # the default: mid-row the great circle through pan +-60 at tilt 30 passes atan(tan 30 / cos 60)
    plan = plan_move(DEFAULT_HEAD, 60.0, 30.0, RelativeTarget(-120.0, 0.0), speed_dps=20.0, accel_dps2=80.0,
                     rate_hz=100.0)
    peak = math.degrees(math.atan(math.tan(math.radians(30.0)) / math.cos(math.radians(60.0))))
    assert plan.tilt_deg.max() == pytest.approx(peak, abs=0.01) and peak > 49.0
    assert plan.route == ""


@pytest.mark.parametrize("start, end", [((10.0, -10.0), (50.0, 10.0)), ((-150.0, 60.0), (120.0, -45.0)),
                                        ((0.0, 0.0), (0.0, 70.0)), ((5.0, 5.0), (7.0, 9.0))])
def test_pan_and_tilt_are_linear_in_each_other_and_arrive_together(start, end):
    plan = joint_move(start, JointTarget(*end), speed_dps=30.0, accel_dps2=120.0)
    (p0, t0), (p1, t1) = start, end
    u_pan = (plan.pan_deg - p0) / (p1 - p0) if p1 != p0 else None
    u_tilt = (plan.tilt_deg - t0) / (t1 - t0)
    if u_pan is None:
        assert np.all(plan.pan_deg == p0)
    else:
        np.testing.assert_allclose(u_pan, u_tilt, atol=1e-12)
    assert np.all(np.diff(u_tilt) >= -1e-15) and u_tilt[0] == 0.0 and u_tilt[-1] == 1.0
    assert (plan.pan_deg[-1], plan.tilt_deg[-1]) == end
    expected_s = trapezoid_s(max(abs(p1 - p0), abs(t1 - t0)), 30.0, 120.0)
    assert expected_s - 1e-9 <= plan.duration_s <= expected_s + 0.01 + 1e-9


@pytest.mark.parametrize("rate_hz", RATES_HZ)
@pytest.mark.parametrize("jerk", [None, 3000.0])
def test_both_joints_stay_within_their_limits_at_every_rate(rate_hz, jerk):
    # asked for far more than the joints can do: each is capped by its own limits
    plan = joint_move((-170.0, -80.0), JointTarget(175.0, 85.0), speed_dps=400.0, accel_dps2=5000.0,
                      jerk_dps3=jerk, rate_hz=rate_hz)
    assert_joint_limits(DEFAULT_HEAD, plan)
    assert stream_rates(plan.pan_deg, rate_hz)[0] == pytest.approx(DEFAULT_HEAD.pan.max_velocity_dps, rel=0.01)
    assert plan.slowed.any()
    assert (plan.pan_deg[-1], plan.tilt_deg[-1]) == (175.0, 85.0)


@pytest.mark.parametrize("rate_hz", RATES_HZ)
def test_a_slow_tilt_joint_slows_the_whole_line(rate_hz):
    # tilt 60 deg at most 30 deg/s and 100 deg/s^2 while pan goes 90 deg: pan at most 45 deg/s, 150 deg/s^2
    plan = joint_move((0.0, 0.0), JointTarget(90.0, 60.0), head=SLOW_TILT, speed_dps=100.0, accel_dps2=1000.0,
                      rate_hz=rate_hz)
    assert_joint_limits(SLOW_TILT, plan)
    np.testing.assert_allclose(plan.tilt_deg / 60.0, plan.pan_deg / 90.0, atol=1e-12)
    assert stream_rates(plan.tilt_deg, rate_hz)[0] == pytest.approx(30.0, rel=0.01)
    expected_s = trapezoid_s(90.0, 45.0, 150.0)
    assert expected_s - 1e-9 <= plan.duration_s <= expected_s + 1.0 / rate_hz + 1e-9


def test_a_short_move_is_a_triangle_of_the_faster_joint():
    plan = joint_move((0.0, 0.0), JointTarget(-2.0, 4.0), speed_dps=30.0, accel_dps2=120.0, rate_hz=1000.0)
    expected_s = 2.0 * math.sqrt(4.0 / 120.0)        # 4 < 30^2 / 120: never reaches 30 deg/s
    assert expected_s - 1e-9 <= plan.duration_s <= expected_s + 0.001 + 1e-9


def test_accel_inf_is_constant_joint_speed_from_the_first_sample():
    plan = joint_move((0.0, 10.0), JointTarget(45.0, 10.0), speed_dps=45.0, accel_dps2=math.inf)
    assert plan.duration_s == pytest.approx(1.0, abs=1e-9)
    np.testing.assert_allclose(np.diff(plan.pan_deg) * plan.rate_hz, 45.0, rtol=1e-9)


def test_a_fixed_duration_is_kept_and_refused_when_the_joints_cannot():
    plan = joint_move((0.0, 0.0), JointTarget(30.0, 10.0), duration_s=2.0)
    assert plan.duration_s == pytest.approx(2.0, abs=1e-9)
    assert (plan.pan_deg[-1], plan.tilt_deg[-1]) == (30.0, 10.0)
    with pytest.raises(TargetError, match="pan speed .* above its limit 180"):
        # 340 deg in 2 s with 720 deg/s^2 ramps needs a cruise of 197 deg/s
        joint_move((-170.0, 0.0), JointTarget(170.0, 0.0), accel_dps2=5000.0, duration_s=2.0)


@pytest.mark.parametrize("target", [LookAtTarget((1.0, 1.0, 1.0)), QuatTarget((0.9239, 0.0, -0.3827, 0.0)),
                                    QuatTarget(tuple(q.multiply(kin.forward(-120.0, 20.0),
                                                                q.from_axis_angle([1, 0, 0], math.radians(30)))))])
def test_quaternion_and_look_at_targets_become_joint_angles_then_a_line(target):
    start = (20.0, -10.0)
    plan = joint_move(start, target, rate_hz=200.0)
    if isinstance(target, LookAtTarget):
        direction = np.array(target.xyz_m) / np.linalg.norm(target.xyz_m)
    else:
        direction = q.boresight_of(np.array(target.wxyz))
    end = kin.nearest_solution(DEFAULT_HEAD, direction, *start)
    assert plan.pan_deg[-1] == pytest.approx(end[0], abs=1e-9) and plan.tilt_deg[-1] == pytest.approx(end[1], abs=1e-9)
    np.testing.assert_allclose(plan.boresight[-1], direction, atol=1e-9)
    u_pan = (plan.pan_deg - start[0]) / (end[0] - start[0])
    np.testing.assert_allclose(u_pan, (plan.tilt_deg - start[1]) / (end[1] - start[1]), atol=1e-9)
    # each sample's orientation (the trace's q columns) points where its joint angles do, roll-free
    np.testing.assert_allclose(q.boresight_of(plan.quat_wxyz), plan.boresight, atol=1e-9)
    assert resolve_target(DEFAULT_HEAD, target, *start, path_kind="joint")[:2] == pytest.approx(end, abs=1e-9)


def test_a_dropped_roll_is_still_reported():
    rolled = QuatTarget(tuple(q.multiply(kin.forward(-120.0, 20.0), q.from_axis_angle([1, 0, 0], math.radians(30)))))
    assert joint_move((0.0, 0.0), rolled).dropped_roll_deg == pytest.approx(30.0, abs=1e-6)


def test_across_pan_180_the_line_unwinds_through_0_without_a_detour_note():
    plan = joint_move((170.0, 10.0), JointTarget(-170.0, 10.0), speed_dps=90.0, accel_dps2=360.0)
    assert plan.pan_deg.min() == -170.0 and plan.pan_deg.max() == 170.0 and np.all(plan.tilt_deg == 10.0)
    assert "Long way round" not in plan.route and "path: joint" in plan.route
    assert trapezoid_s(340.0, 90.0, 360.0) - 1e-9 <= plan.duration_s <= trapezoid_s(340.0, 90.0, 360.0) + 0.01


def test_at_the_zenith_a_pan_turn_is_a_joint_move_at_the_requested_speed():
    plan = joint_move((0.0, 90.0), JointTarget(90.0, 90.0), speed_dps=45.0, accel_dps2=180.0)
    assert np.all(plan.tilt_deg == 90.0) and not plan.slowed.any()
    assert trapezoid_s(90.0, 45.0, 180.0) - 1e-9 <= plan.duration_s <= trapezoid_s(90.0, 45.0, 180.0) + 0.01


def test_no_move_is_one_sample_and_a_bad_path_kind_is_refused():
    plan = joint_move((12.0, 3.0), JointTarget(12.0, 3.0))
    assert plan.n_samples == 1 and (plan.pan_deg[0], plan.tilt_deg[0]) == (12.0, 3.0)
    with pytest.raises(InputValueError, match="path must be great-circle or joint, got 'straight'"):
        plan_move(DEFAULT_HEAD, 0.0, 0.0, JointTarget(1.0, 1.0), speed_dps=20.0, accel_dps2=80.0, rate_hz=100.0,
                  path_kind="straight")
