"""Paths through waypoints (motion/through.py, spline_track.py), judged on the commanded samples the
way the servos would see them: passing each waypoint, cruise speed through the inner ones, equal
step angles, continuous joint velocity, every joint limit under random waypoint sets (zenith and
pan +-180 included), the slerp move for two waypoints, refusals naming the waypoints."""
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pantilt.controller.errors import TargetError
from pantilt.controller.geometry.boresight import arc_deg, boresight
from pantilt.controller.motion.limits import limit_problem
from pantilt.controller.motion.planner import plan_move
from pantilt.controller.motion.targets import JointTarget, LookAtTarget, QuatTarget
from pantilt.controller.motion.through import plan_through
from pantilt.controller.settings.model import DEFAULT_HEAD, HeadConfig, JointConfig

SWEEP = [JointTarget(-60.0, 25.0), JointTarget(-20.0, 35.0), JointTarget(20.0, 25.0), JointTarget(60.0, 30.0)]
START = (-100.0, 20.0)


def _head(tilt_min=-90.0, tilt_max=90.0, pan_min=-180.0, pan_max=180.0, velocity=180.0, accel=720.0):
    return HeadConfig(pan=JointConfig("pan", 1, min_deg=pan_min, max_deg=pan_max, max_velocity_dps=velocity,
                                      max_accel_dps2=accel),
                      tilt=JointConfig("tilt", 2, min_deg=tilt_min, max_deg=tilt_max, max_velocity_dps=velocity,
                                       max_accel_dps2=accel))


def _polyline_distance_deg(plan, direction) -> float:
    """Angle from `direction` to the nearest point of the polyline through the plan's boresights."""
    d = plan.boresight
    a, b = d[:-1], d[1:]
    # nearest point of each chord (in 3-D, then projected: fine for chords of a fraction of a degree)
    ab = b - a
    t = np.clip(np.einsum("ij,ij->i", direction - a, ab) / np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-300), 0, 1)
    nearest = a + t[:, None] * ab
    return float(np.min(arc_deg(nearest, np.broadcast_to(direction, nearest.shape))))


def _boresight_speed(plan) -> np.ndarray:
    d = plan.boresight
    return arc_deg(d[1:], d[:-1]) * plan.rate_hz


def test_the_path_passes_every_waypoint_and_reports_when():
    plan = plan_through(DEFAULT_HEAD, *START, SWEEP, speed_dps=30.0, accel_dps2=180.0, rate_hz=1000.0)
    assert len(plan.waypoints) == len(SWEEP)
    for waypoint, target in zip(plan.waypoints, SWEEP):
        assert (waypoint.pan_deg, waypoint.tilt_deg) == pytest.approx((target.pan_deg, target.tilt_deg), abs=1e-6)
        # the commanded stream goes through it (within the sagitta of one 0.03 deg step)
        assert _polyline_distance_deg(plan, boresight(target.pan_deg, target.tilt_deg)) < 1e-5
        # and it is passed at the reported time: the sample then is within one step of it
        k = int(round(waypoint.t_s * plan.rate_hz))
        assert arc_deg(plan.boresight[k], boresight(target.pan_deg, target.tilt_deg)) < 30.0 / 1000.0
    assert plan.pan_deg[-1] == SWEEP[-1].pan_deg and plan.tilt_deg[-1] == SWEEP[-1].tilt_deg
    assert (plan.pan_deg[0], plan.tilt_deg[0]) == START
    times = [w.t_s for w in plan.waypoints]
    assert times == sorted(times) and times[-1] == plan.duration_s


def test_inner_waypoints_are_passed_at_the_cruise_speed_not_stopped_at():
    plan = plan_through(DEFAULT_HEAD, *START, SWEEP, speed_dps=30.0, accel_dps2=180.0, rate_hz=100.0)
    assert not plan.slowed.any()
    speed = _boresight_speed(plan)
    for waypoint in plan.waypoints[:-1]:
        k = int(waypoint.t_s * plan.rate_hz)
        assert speed[k] == pytest.approx(30.0, rel=1e-3)
    # ramps at the two ends only: the speed is the cruise speed from the end of the first ramp
    # (30 / 180 s) to the start of the last
    ramp = int(math.ceil(30.0 / 180.0 * plan.rate_hz)) + 1
    cruise = speed[ramp:-ramp]
    assert cruise.min() > 0.999 * cruise.max()


def test_the_cruise_sweeps_equal_angles_per_tick():
    """Constant step angle to 1e-6 relative (a slow cruise at a high rate: the chord of a step of a
    curved path is shorter than its arc by k^2 h^2 / 24, 1e-8 here)."""
    plan = plan_through(DEFAULT_HEAD, *START, SWEEP, speed_dps=5.0, accel_dps2=50.0, rate_hz=500.0)
    steps = arc_deg(plan.boresight[1:], plan.boresight[:-1])
    ramp = int(math.ceil(5.0 / 50.0 * plan.rate_hz)) + 2
    cruise = steps[ramp:-ramp]
    assert cruise.size > 1000
    np.testing.assert_allclose(cruise, np.median(cruise), rtol=1e-6)
    assert np.median(cruise) * plan.rate_hz == pytest.approx(5.0, rel=1e-3)


def test_joint_velocity_is_continuous_and_acceleration_within_the_limits():
    """Finite differences of the commanded stream: no velocity step at the waypoints (the second
    difference stays at the level of the acceleration the curve needs, far below a step's)."""
    plan = plan_through(DEFAULT_HEAD, *START, SWEEP, speed_dps=30.0, accel_dps2=180.0, rate_hz=100.0)
    for angle, joint in ((plan.pan_deg, DEFAULT_HEAD.pan), (plan.tilt_deg, DEFAULT_HEAD.tilt)):
        velocity = np.diff(angle) * plan.rate_hz
        accel = np.diff(velocity) * plan.rate_hz
        assert np.abs(accel).max() <= joint.max_accel_dps2
        for waypoint in plan.waypoints[:-1]:
            k = int(waypoint.t_s * plan.rate_hz)
            # a velocity jump would show as one second difference far above its neighbours'
            assert abs(velocity[k + 1] - velocity[k - 1]) < 2.0 * 200.0 / plan.rate_hz
    # the same at 5x the rate: the curve is exact, not interpolated between knots
    fine = plan_through(DEFAULT_HEAD, *START, SWEEP, speed_dps=30.0, accel_dps2=180.0, rate_hz=500.0)
    assert np.abs(np.diff(fine.pan_deg, 2)).max() * 500.0 ** 2 < 720.0


def test_two_waypoints_are_exactly_the_slerp_move():
    """start + one waypoint (the end): the great-circle move itself, sample for sample."""
    for target in (JointTarget(70.0, 40.0), LookAtTarget((1.0, -2.0, 0.5)), QuatTarget((0.9239, 0.0, -0.3827, 0.0))):
        through = plan_through(DEFAULT_HEAD, -20.0, 10.0, [target], speed_dps=45.0, accel_dps2=180.0, rate_hz=100.0)
        move = plan_move(DEFAULT_HEAD, -20.0, 10.0, target, speed_dps=45.0, accel_dps2=180.0, rate_hz=100.0)
        np.testing.assert_array_equal(through.pan_deg, move.pan_deg)
        np.testing.assert_array_equal(through.tilt_deg, move.tilt_deg)
        np.testing.assert_array_equal(through.quat_wxyz, move.quat_wxyz)
        assert len(through.waypoints) == 1 and through.waypoints[0].t_s == move.duration_s


def test_a_waypoint_on_the_great_circle_gives_the_great_circle_timed_as_the_move():
    """Three waypoints on one great circle: the spline through them is that circle (its natural
    end conditions), so the plan is the move's: same path angle and duration, same samples to 1e-6."""
    move = plan_move(DEFAULT_HEAD, 0.0, 0.0, JointTarget(80.0, 0.0), speed_dps=45.0, accel_dps2=180.0,
                     rate_hz=100.0)
    through = plan_through(DEFAULT_HEAD, 0.0, 0.0, [JointTarget(30.0, 0.0), JointTarget(80.0, 0.0)],
                           speed_dps=45.0, accel_dps2=180.0, rate_hz=100.0)
    assert through.path_angle_deg == pytest.approx(80.0, abs=1e-9)
    assert through.duration_s == move.duration_s
    np.testing.assert_allclose(through.pan_deg, move.pan_deg, atol=1e-6)
    np.testing.assert_allclose(through.tilt_deg, 0.0, atol=1e-9)


def test_a_tight_turn_is_slowed_locally_within_the_joint_limits_at_any_rate():
    waypoints = [JointTarget(30.0, 20.0), JointTarget(60.0, 10.0), JointTarget(40.0, 40.0), JointTarget(10.0, 60.0)]
    plans = [plan_through(DEFAULT_HEAD, 0.0, 0.0, waypoints, speed_dps=45.0, accel_dps2=180.0, rate_hz=rate)
             for rate in (50.0, 100.0, 250.0)]
    for plan in plans:
        assert plan.slowed.any() and not plan.slowed.all()
        assert limit_problem(DEFAULT_HEAD, plan.pan_deg, plan.tilt_deg, plan.rate_hz) is None
        # slowed where it turns (around waypoint 2), at full speed elsewhere
        turn_t = plan.waypoints[1].t_s
        slowed_t = plan.t_s[plan.slowed]
        assert slowed_t.min() < turn_t < slowed_t.max()
        assert _boresight_speed(plan).max() == pytest.approx(45.0, rel=2e-3)
    durations = [plan.duration_s for plan in plans]
    assert max(durations) - min(durations) <= 1.0 / 50.0 + 1e-9


def test_near_the_zenith_pan_swings_within_its_limits():
    waypoints = [JointTarget(0.0, 80.0), JointTarget(170.0, 85.0), JointTarget(179.0, 30.0)]
    plan = plan_through(DEFAULT_HEAD, 0.0, 0.0, waypoints, speed_dps=45.0, accel_dps2=180.0, rate_hz=100.0)
    assert plan.slowed.any()
    assert limit_problem(DEFAULT_HEAD, plan.pan_deg, plan.tilt_deg, plan.rate_hz) is None
    assert plan.peak_pan_speed_dps > 150.0     # it does swing: the limit is what holds it


def test_a_waypoint_on_the_zenith_turns_in_place_or_flips_over_the_top():
    waypoints = [JointTarget(0.0, 70.0), JointTarget(0.0, 90.0), JointTarget(120.0, 45.0)]
    stopping = plan_through(DEFAULT_HEAD, 0.0, 0.0, waypoints, speed_dps=45.0, accel_dps2=180.0, rate_hz=100.0)
    assert "stops on the pole at waypoint 2" in stopping.route
    on_pole = np.abs(stopping.tilt_deg - 90.0) < 1e-9
    assert np.ptp(stopping.pan_deg[on_pole]) > 90.0       # pan turns while the boresight stays up
    assert limit_problem(DEFAULT_HEAD, stopping.pan_deg, stopping.tilt_deg, 100.0) is None
    assert (stopping.pan_deg[-1], stopping.tilt_deg[-1]) == (120.0, 45.0)
    # a tilt range past 90 deg: over the top on the other branch, no stop; the end a direction
    # (pan 120, tilt 45 is reached there as pan -60, tilt 135)
    flipping_head = _head(tilt_max=180.0)
    by_direction = waypoints[:2] + [LookAtTarget(tuple(boresight(120.0, 45.0)))]
    flipping = plan_through(flipping_head, 0.0, 0.0, by_direction, speed_dps=45.0, accel_dps2=180.0, rate_hz=100.0)
    assert "over the top at waypoint 2" in flipping.route and "stops" not in flipping.route
    assert flipping.tilt_deg.max() > 90.0 and flipping.duration_s < stopping.duration_s
    assert limit_problem(flipping_head, flipping.pan_deg, flipping.tilt_deg, 100.0) is None
    assert (flipping.pan_deg[-1], flipping.tilt_deg[-1]) == pytest.approx((-60.0, 135.0), abs=1e-9)
    # with the end given as pan 120, tilt 45 the flip would end on the wrong branch: it stops instead
    asked = plan_through(flipping_head, 0.0, 0.0, waypoints, speed_dps=45.0, accel_dps2=180.0, rate_hz=100.0)
    assert "stops on the pole at waypoint 2" in asked.route and (asked.pan_deg[-1], asked.tilt_deg[-1]) == (120.0, 45.0)


def test_overshoot_past_a_tilt_limit_is_refused_naming_the_waypoint_pair():
    """Two waypoints just below a tilt limit of 60 deg: the curve between them bulges towards the
    zenith (as the great circle does) and over the limit. Refused, not bent back."""
    head = _head(tilt_max=60.0)
    waypoints = [JointTarget(0.0, 59.0), JointTarget(40.0, 59.0), JointTarget(60.0, 30.0)]
    with pytest.raises(TargetError, match=r"between waypoint 1 and waypoint 2 would leave the joint limits: "
                                          r"tilt 6\d\.\d deg is above the tilt limit 60"):
        plan_through(head, 0.0, 20.0, waypoints, speed_dps=30.0, accel_dps2=180.0, rate_hz=100.0)
    # the same waypoints below a tilt limit of 70: within it
    plan = plan_through(_head(tilt_max=70.0), 0.0, 20.0, waypoints, speed_dps=30.0, accel_dps2=180.0, rate_hz=100.0)
    assert 60.0 < plan.tilt_deg.max() < 70.0


def test_a_path_across_the_pan_end_stop_is_refused_naming_the_pair():
    waypoints = [JointTarget(150.0, 0.0), JointTarget(-170.0, 10.0)]
    with pytest.raises(TargetError, match=r"between waypoint 1 and waypoint 2 \(the end\) would leave the joint "
                                          r"limits: pan 19\d\.\d deg is above the pan limit 180"):
        plan_through(DEFAULT_HEAD, 100.0, 0.0, waypoints, speed_dps=30.0, accel_dps2=180.0, rate_hz=100.0)


def test_other_refusals_name_the_waypoint():
    with pytest.raises(TargetError, match="waypoint 2 .*tilt 95"):
        plan_through(DEFAULT_HEAD, 0.0, 0.0, [JointTarget(10.0, 0.0), JointTarget(20.0, 95.0)], speed_dps=30.0,
                     accel_dps2=180.0, rate_hz=100.0)
    with pytest.raises(TargetError, match="waypoints 1 and 2 point the same way"):
        plan_through(DEFAULT_HEAD, 0.0, 0.0, [JointTarget(10.0, 0.0), JointTarget(10.0, 0.0), JointTarget(20.0, 0.0)],
                     speed_dps=30.0, accel_dps2=180.0, rate_hz=100.0)
    with pytest.raises(TargetError, match="fixed duration|would exceed a joint limit"):
        plan_through(DEFAULT_HEAD, 0.0, 0.0, [JointTarget(0.0, 70.0), JointTarget(0.0, 90.0), JointTarget(120.0, 45.0)],
                     speed_dps=None, accel_dps2=180.0, rate_hz=100.0, duration_s=3.0)


def test_a_duration_is_kept_and_a_jerk_limit_shapes_the_ends():
    fixed = plan_through(DEFAULT_HEAD, *START, SWEEP, speed_dps=None, accel_dps2=180.0, rate_hz=100.0, duration_s=9.0)
    assert fixed.duration_s == pytest.approx(9.0)
    smooth = plan_through(DEFAULT_HEAD, *START, SWEEP, speed_dps=30.0, accel_dps2=180.0, rate_hz=100.0, jerk_dps3=900.0)
    plain = plan_through(DEFAULT_HEAD, *START, SWEEP, speed_dps=30.0, accel_dps2=180.0, rate_hz=100.0)
    speed_smooth, speed_plain = _boresight_speed(smooth), _boresight_speed(plain)
    # an S-curve ramp: the first steps accelerate less than the trapezoid's constant 180 deg/s^2
    assert np.diff(speed_smooth)[0] * 100.0 < 0.5 * np.diff(speed_plain)[0] * 100.0
    assert smooth.duration_s > plain.duration_s


@st.composite
def waypoint_sets(draw):
    """2..6 waypoints: anywhere, near and on the zenith and nadir, near and on pan +-180."""
    tilt = st.one_of(st.floats(-85.0, 85.0), st.sampled_from([90.0, -90.0, 89.9, -89.5, 88.0]))
    pan = st.one_of(st.floats(-179.0, 179.0), st.sampled_from([180.0, -180.0, 179.9, -179.9, 0.0]))
    n = draw(st.integers(2, 6))
    return [JointTarget(draw(pan), draw(tilt)) for _ in range(n)]


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(waypoints=waypoint_sets(), start_pan=st.floats(-170.0, 170.0), start_tilt=st.floats(-60.0, 80.0),
       speed=st.floats(5.0, 90.0), tilt_max=st.sampled_from([90.0, 180.0]))
@pytest.mark.slow      # over a second of CPU: `make test` runs it, `make test-fast` does not
def test_random_waypoint_sets_keep_every_joint_limit_or_are_refused_by_name(waypoints, start_pan, start_tilt,
                                                                            speed, tilt_max):
    head = _head(tilt_max=tilt_max)
    try:
        plan = plan_through(head, start_pan, start_tilt, waypoints, speed_dps=speed, accel_dps2=180.0, rate_hz=100.0)
    except TargetError as err:
        assert "waypoint" in str(err) or "the start" in str(err), str(err)
        return
    assert limit_problem(head, plan.pan_deg, plan.tilt_deg, plan.rate_hz) is None
    # it passes through every waypoint's direction, and ends at the last waypoint's joint angles
    # when it is not on a pole (there pan is free and the path turns to it)
    for target, waypoint in zip(waypoints, plan.waypoints):
        passed = boresight(waypoint.pan_deg, waypoint.tilt_deg)
        assert arc_deg(passed, boresight(target.pan_deg, target.tilt_deg)) < 1e-6
    assert (plan.pan_deg[-1], plan.tilt_deg[-1]) == pytest.approx((waypoints[-1].pan_deg, waypoints[-1].tilt_deg),
                                                                  abs=1e-6)


def test_a_curve_bulging_past_a_limit_between_its_table_points_is_refused_not_sent():
    # found by the random test above: pan on 180 deg at the checked table points, 180.003 deg between
    # them (the curve crosses pan 180 on its way to waypoint 1, near the zenith), once sent as it was
    waypoints = [JointTarget(180.0, 89.9), JointTarget(-180.0, 90.0),
                 JointTarget(-113.31534254427987, 18.106311160333178)]
    with pytest.raises(TargetError, match=r"the path between the start and waypoint 1 would leave the joint limits: "
                                          r"pan .* above the pan limit 180.0 deg \(by 0.003 deg\)"):
        plan_through(_head(), 5.0, 43.0, waypoints, speed_dps=14.16282534481273, accel_dps2=180.0, rate_hz=100.0)


@pytest.mark.parametrize("tilt_max", [90.0, 180.0])
def test_waypoints_on_the_pan_limit_by_the_zenith_keep_every_sample_within_the_limits(tilt_max):
    # the report's case (pan 180.0025 once): planned within the limits, or refused naming waypoints
    head = _head(tilt_max=tilt_max)
    try:
        plan = plan_through(head, 5.0, 43.0, [JointTarget(179.9, 89.9), JointTarget(179.9, 88.0)], speed_dps=5.0,
                            accel_dps2=180.0, rate_hz=100.0)
    except TargetError as err:
        assert "waypoint 1" in str(err), str(err)
        return
    assert float(plan.pan_deg.max()) <= 180.0 and float(plan.tilt_deg.max()) <= tilt_max
