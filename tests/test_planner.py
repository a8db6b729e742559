"""plan_move and friends: great-circle pointing, constant angular velocity, zenith behaviour, errors."""
import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from pantilt.controller.errors import InputValueError, TargetError
from pantilt.controller.geometry import kinematics as kin
from pantilt.controller.geometry import quaternion as q
from pantilt.controller.motion import paths
from pantilt.controller.motion.plan import concatenate_plans, hold_plan
from pantilt.controller.motion.planner import plan_move, plan_stop, resolve_target
from pantilt.controller.motion.targets import JointTarget, LookAtTarget, QuatTarget, RelativeTarget
from pantilt.controller.settings.model import DEFAULT_HEAD, HeadConfig, JointConfig

FLIP_HEAD = HeadConfig(tilt=JointConfig("tilt", 2, min_deg=-30.0, max_deg=180.0))
WIDE_PAN = HeadConfig(pan=JointConfig("pan", 1, min_deg=-270.0, max_deg=270.0))
MOTION = dict(speed_dps=45.0, accel_dps2=180.0, rate_hz=100.0)


def wxyz(rotation):
    xyzw = rotation.as_quat()
    return np.concatenate([xyzw[..., 3:], xyzw[..., :3]], axis=-1)


def assert_within_limits(head, plan):
    for joint, angle in ((head.pan, plan.pan_deg), (head.tilt, plan.tilt_deg)):
        stream = np.concatenate([[angle[0]], angle, [angle[-1]]])
        assert angle.min() >= joint.min_deg - 1e-9 and angle.max() <= joint.max_deg + 1e-9
        assert np.abs(np.diff(stream)).max() * plan.rate_hz <= joint.max_velocity_dps * (1 + 1e-6)
        assert np.abs(np.diff(stream, 2)).max() * plan.rate_hz ** 2 <= joint.max_accel_dps2 * (1 + 1e-5)


def test_boresight_sweeps_the_great_circle_and_slerps_to_the_swing_target():
    plan = plan_move(DEFAULT_HEAD, -20.0, 10.0, JointTarget(70.0, 50.0), **MOTION)
    d1, d2 = kin.boresight(-20.0, 10.0), kin.boresight(70.0, 50.0)
    normal = np.cross(d1, d2) / np.linalg.norm(np.cross(d1, d2))
    d = plan.boresight
    assert np.abs(d @ normal).max() < 1e-9                       # every sample on the great circle
    along = np.arccos(np.clip(d @ d1, -1, 1))
    assert np.all(np.diff(along) >= -1e-12)                      # moving one way only
    # q2' = (shortest arc d1 -> d2) * q1, built independently with scipy
    theta = math.acos(float(d1 @ d2))
    q2_ref = Rotation.from_rotvec(normal * theta) * Rotation.from_euler("ZY", [-20.0, -10.0], degrees=True)
    assert q.angle_between(plan.quat_wxyz[-1], wxyz(q2_ref)) < 1e-9
    assert plan.path_angle_deg == pytest.approx(math.degrees(theta))
    # the planned orientation's boresight is the commanded one
    np.testing.assert_allclose(q.boresight_of(plan.quat_wxyz), d, atol=1e-9)
    assert plan.pan_deg[-1] == 70.0 and plan.tilt_deg[-1] == 50.0
    assert not plan.slowed.any()


def test_orientation_advances_by_the_same_angle_every_cruise_tick():
    plan = plan_move(DEFAULT_HEAD, 0.0, 0.0, JointTarget(120.0, 40.0), **MOTION)
    steps_deg = np.degrees(q.angle_between(plan.quat_wxyz[1:], plan.quat_wxyz[:-1]))
    cruise = steps_deg[np.isclose(steps_deg, steps_deg.max(), atol=1e-6)]
    assert cruise.size > 100
    assert np.ptp(cruise) < 1e-6
    assert cruise[0] <= 45.0 / 100.0 + 1e-9


def test_accel_inf_is_constant_angular_velocity_throughout():
    plan = plan_move(DEFAULT_HEAD, 0.0, 0.0, JointTarget(30.0, 20.0), speed_dps=20.0, accel_dps2=math.inf, rate_hz=50.0)
    steps_deg = np.degrees(q.angle_between(plan.quat_wxyz[1:], plan.quat_wxyz[:-1]))
    np.testing.assert_allclose(steps_deg, plan.path_angle_deg / (plan.n_samples - 1), atol=1e-6)


def test_look_at_ends_pointing_at_the_point():
    point = (1.0, -2.0, 0.5)
    plan = plan_move(DEFAULT_HEAD, 0.0, 0.0, LookAtTarget(point), **MOTION)
    np.testing.assert_allclose(plan.boresight[-1], np.array(point) / np.linalg.norm(point), atol=1e-12)


def test_quaternion_target_roll_is_dropped_and_reported():
    base = kin.forward(40.0, 25.0)
    rolled = q.multiply(base, q.from_axis_angle([1.0, 0.0, 0.0], math.radians(30.0)))
    plan = plan_move(DEFAULT_HEAD, 0.0, 0.0, QuatTarget(tuple(rolled)), **MOTION)
    assert plan.dropped_roll_deg == pytest.approx(30.0, abs=1e-6)
    assert plan.pan_deg[-1] == pytest.approx(40.0) and plan.tilt_deg[-1] == pytest.approx(25.0)
    level = plan_move(DEFAULT_HEAD, 0.0, 0.0, QuatTarget(tuple(base)), **MOTION)
    assert level.dropped_roll_deg == pytest.approx(0.0, abs=1e-6)


def test_across_pan_180_takes_the_branch_within_limits():
    # +-180 limits: 170 -> -170 must go back through 0 (the long way), never beyond 180
    plan = plan_move(DEFAULT_HEAD, 170.0, 0.0, JointTarget(-170.0, 0.0), **MOTION)
    assert plan.pan_deg.max() <= 170.0 + 1e-9 and plan.path_angle_deg == pytest.approx(340.0)
    # a wider pan range: a look-at behind goes the short way to 190, no full turn
    plan = plan_move(WIDE_PAN, 170.0, 0.0, LookAtTarget(tuple(kin.boresight(-170.0, 0.0))), **MOTION)
    assert plan.pan_deg[-1] == pytest.approx(190.0) and plan.path_angle_deg == pytest.approx(20.0)
    behind = LookAtTarget(tuple(kin.boresight(-170.0, 0.0)))
    assert resolve_target(WIDE_PAN, behind, 170.0, 0.0)[0] == pytest.approx(190.0)


def test_over_the_zenith_with_flip_range_tilts_over_the_top_unslowed():
    target = LookAtTarget(tuple(kin.boresight(180.0, 45.0)))
    plan = plan_move(FLIP_HEAD, 0.0, 45.0, target, **MOTION)
    np.testing.assert_allclose(plan.pan_deg, 0.0, atol=1e-6)          # pan stays put
    assert plan.tilt_deg[-1] == pytest.approx(135.0)
    assert not plan.slowed.any()
    assert_within_limits(FLIP_HEAD, plan)


def test_over_the_zenith_without_flip_turns_pan_in_place_at_the_pole():
    plan = plan_move(DEFAULT_HEAD, 0.0, 45.0, JointTarget(180.0, 45.0), **MOTION)
    assert plan.pan_deg[-1] == 180.0 and plan.tilt_deg[-1] == 45.0
    assert_within_limits(DEFAULT_HEAD, plan)
    at_pole = np.abs(plan.tilt_deg - 90.0) < 1e-9
    assert at_pole.any()
    # while at the pole the boresight stays up and pan turns through 180 deg
    np.testing.assert_allclose(plan.boresight[at_pole], [[0.0, 0.0, 1.0]] * int(at_pole.sum()), atol=1e-9)
    # (the first and last sample of the turn fall within one tick of its ends)
    assert 180.0 - 180.0 / 100.0 <= np.ptp(plan.pan_deg[at_pole]) <= 180.0 + 1e-9
    assert plan.slowed[at_pole].all()
    # and it costs at least the pan turn at max accel / velocity: 2 sqrt(180 / 720) = 1 s
    assert plan.duration_s >= 90.0 / 45.0 + 1.0


def test_near_the_zenith_the_path_is_exact_and_slowed_within_limits():
    plan = plan_move(DEFAULT_HEAD, 0.0, 60.0, JointTarget(179.0, 60.0), **MOTION)
    d1, d2 = kin.boresight(0.0, 60.0), kin.boresight(179.0, 60.0)
    normal = np.cross(d1, d2) / np.linalg.norm(np.cross(d1, d2))
    assert np.abs(plan.boresight @ normal).max() < 1e-4           # still the great circle
    assert plan.slowed.any() and not plan.slowed.all()
    assert plan.peak_pan_speed_dps > 100.0                         # pan does swing quickly ...
    assert_within_limits(DEFAULT_HEAD, plan)                      # ... but within its limits


def test_too_fast_speed_is_slowed_to_the_joint_limit():
    plan = plan_move(DEFAULT_HEAD, -90.0, 0.0, JointTarget(90.0, 0.0), speed_dps=400.0, accel_dps2=5000.0,
                     rate_hz=100.0)
    assert_within_limits(DEFAULT_HEAD, plan)
    assert plan.peak_pan_speed_dps == pytest.approx(180.0, rel=0.03)
    assert plan.slowed.any()


def test_unreachable_targets_name_the_limit():
    with pytest.raises(TargetError, match="tilt 95.0 deg is above the tilt limit 90.0 deg"):
        plan_move(DEFAULT_HEAD, 0.0, 0.0, JointTarget(0.0, 95.0), **MOTION)
    low = HeadConfig(tilt=JointConfig("tilt", 2, min_deg=-30.0, max_deg=90.0))
    with pytest.raises(TargetError, match="below the tilt limit -30.0 deg"):
        plan_move(low, 0.0, 0.0, LookAtTarget((1.0, 0.0, -2.0)), **MOTION)
    with pytest.raises(TargetError, match="pan 200.0 deg is above the pan limit 180.0 deg"):
        plan_move(DEFAULT_HEAD, 0.0, 0.0, RelativeTarget(dpan_deg=200.0), **MOTION)


@pytest.mark.parametrize("kwargs", [dict(speed_dps=-1.0), dict(speed_dps=math.nan), dict(rate_hz=0.0),
                                    dict(accel_dps2=-5.0), dict(jerk_dps3=100.0, accel_dps2=math.inf)])
def test_bad_numbers_are_input_errors(kwargs):
    with pytest.raises(InputValueError):
        plan_move(DEFAULT_HEAD, 0.0, 0.0, JointTarget(10.0, 0.0), **{**MOTION, **kwargs})


def test_fixed_duration_and_impossible_duration():
    plan = plan_move(DEFAULT_HEAD, 0.0, 0.0, JointTarget(30.0, 0.0), **MOTION, duration_s=2.0)
    assert plan.duration_s == pytest.approx(2.0) and plan.n_samples == 201
    with pytest.raises(TargetError, match="pan speed"):
        plan_move(DEFAULT_HEAD, -170.0, 0.0, JointTarget(170.0, 0.0), speed_dps=45.0, accel_dps2=math.inf,
                  rate_hz=100.0, duration_s=0.5)


def test_jerk_limited_move_is_longer_and_ends_exactly():
    smooth = plan_move(DEFAULT_HEAD, 0.0, 0.0, JointTarget(60.0, 10.0), **MOTION, jerk_dps3=500.0)
    ramps = plan_move(DEFAULT_HEAD, 0.0, 0.0, JointTarget(60.0, 10.0), **MOTION)
    assert smooth.duration_s > ramps.duration_s
    assert smooth.pan_deg[-1] == 60.0 and smooth.tilt_deg[-1] == 10.0


def test_zero_length_move_is_one_sample():
    plan = plan_move(DEFAULT_HEAD, 12.0, 3.0, JointTarget(12.0, 3.0), **MOTION)
    assert plan.n_samples == 1 and plan.duration_s == 0.0


def test_relative_target_is_from_the_start():
    plan = plan_move(DEFAULT_HEAD, 10.0, 5.0, RelativeTarget(dpan_deg=-20.0, dtilt_deg=10.0), **MOTION)
    assert (plan.pan_deg[-1], plan.tilt_deg[-1]) == (-10.0, 15.0)


def test_hold_and_concatenate_keep_time_continuous():
    move = plan_move(DEFAULT_HEAD, 0.0, 0.0, JointTarget(20.0, 0.0), **MOTION)
    hold = hold_plan(DEFAULT_HEAD, 20.0, 0.0, 0.5, 100.0)
    assert hold.n_samples == 51 and np.all(hold.pan_deg == 20.0) and hold.duration_s == pytest.approx(0.5)
    back = plan_move(DEFAULT_HEAD, 20.0, 0.0, JointTarget(0.0, 0.0), **MOTION)
    joined = concatenate_plans([move, hold, back], steps=[3, 4, 5])
    assert joined.n_samples == move.n_samples + hold.n_samples + back.n_samples - 2
    np.testing.assert_allclose(np.diff(joined.t_s), 0.01)
    assert joined.duration_s == pytest.approx(move.duration_s + 0.5 + back.duration_s)
    assert joined.step[0] == 3 and joined.step[-1] == 5
    assert set(joined.step[move.n_samples:move.n_samples + 50]) == {4}
    assert joined.path_angle_deg == pytest.approx(40.0)


def test_plan_stop_brakes_within_accel_and_limits():
    plan = plan_stop(DEFAULT_HEAD, 0.0, 10.0, 90.0, -45.0, 100.0)
    # v^2 / (2 a): 90 deg/s at 720 deg/s^2 stops 5.625 deg further on, in v / a = 0.125 s
    assert plan.pan_deg[-1] == pytest.approx(90.0 ** 2 / (2 * 720.0), abs=1e-9)
    # tilt arrives at rest with pan: 45 deg/s to 0 in the same 0.125 s, so v t / 2 = 2.8125 deg on
    assert plan.tilt_deg[-1] == pytest.approx(10.0 - 45.0 * 0.125 / 2, abs=1e-9)
    assert plan.duration_s == pytest.approx(90.0 / 720.0, abs=0.011)
    accel = np.abs(np.diff(plan.pan_deg, 2)).max() * 100.0 ** 2
    assert accel <= 720.0 * (1 + 1e-6)
    # close to a limit: stops at the limit, never beyond
    near = plan_stop(DEFAULT_HEAD, 178.0, 0.0, 180.0, 0.0, 100.0)
    assert near.pan_deg.max() <= 180.0 and near.pan_deg[-1] == pytest.approx(180.0)
    still = plan_stop(DEFAULT_HEAD, 1.0, 2.0, 0.0, 0.0, 100.0)
    assert still.n_samples == 1


@pytest.mark.slow      # over a second of CPU: `make test` runs it, `make test-fast` does not
def test_a_great_circle_ending_at_the_zenith_is_seen_to_go_through_it():
    # the target is the pole itself: the pole test must not hang on rounding (with acos of the
    # circle's top elevation about 1 in 300 of these was missed)
    rng = np.random.default_rng(5)
    pan1s, tilt1s, pan2s = rng.uniform(-179, 179, 2000), rng.uniform(-80, 80, 2000), rng.uniform(-179, 179, 2000)
    for pan1, tilt1, pan2 in zip(pan1s, tilt1s, pan2s):
        d1, d2 = kin.boresight(float(pan1), float(tilt1)), kin.boresight(float(pan2), 90.0)
        axis = np.cross(d1, d2)
        axis /= np.linalg.norm(axis)
        arc_deg = math.degrees(math.acos(np.clip(np.dot(d1, d2), -1.0, 1.0)))
        _, crossings = paths.knots(d1, np.cross(axis, d1), arc_deg)
        assert crossings == [pytest.approx(arc_deg, abs=1e-6)], (pan1, tilt1, pan2)


@pytest.mark.parametrize("offset_deg", [1e-12, 1e-9, 2.2e-9, 1e-7, 1e-5, 1e-3])
@pytest.mark.parametrize("target_kind", ["look_at", "quat"])
def test_a_tiny_move_takes_the_short_way(offset_deg, target_kind):
    # found by the sequence property test: a quat step 2e-9 deg from the start was taken as
    # antipodal and swung pan 180 deg the long way round
    start_pan, target_pan = 1.0, 1.0 + offset_deg
    rotation = Rotation.from_euler("z", target_pan, degrees=True)
    target = (LookAtTarget(tuple(rotation.apply([1.0, 0.0, 0.0]))) if target_kind == "look_at"
              else QuatTarget(tuple(wxyz(rotation))))
    plan = plan_move(DEFAULT_HEAD, start_pan, 0.0, target, **MOTION)
    assert plan.path_angle_deg <= offset_deg + 1e-9
    assert np.abs(plan.pan_deg - start_pan).max() <= offset_deg + 1e-9
    assert np.abs(plan.tilt_deg).max() <= 1e-9
