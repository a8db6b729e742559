"""The stop law (issue 23 item 3): motion/brake.py (off a path) and motion/path_brake.py (on one).

References computed here, independently of the code under test:
- the jerk-limited stop from cruise speed v at zero acceleration, limits a and j, in closed form
  (`closed_form_stop`, derived in tests/closed_forms.py);
- the boresight's distance to a great circle's plane: asin(|b . n|) with n the unit normal
  cross(b_start, b_end), the boresights from the joint angles by numpy;
- joint velocity, acceleration and jerk by finite differences of the samples;
- the path spline against scipy's natural CubicSpline.

Tolerances: positions 1e-9 deg (exact arithmetic but for rounding), a finite-difference
acceleration or jerk 0.5 % over its limit (ruckig's profile sampled exactly stays within; the
slack covers the junction with the plan and rounding), boresight 0.01 deg (the issue's bound).
"""
from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from closed_forms import closed_form_stop
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.interpolate import CubicSpline

from pantilt.controller.motion.brake import JointMotion, brake_joints
from pantilt.controller.motion.path_brake import brake_on_path
from pantilt.controller.motion.path_window import _natural_second_derivatives
from pantilt.controller.motion.plan import concatenate_plans, hold_plan
from pantilt.controller.motion.planner import plan_move
from pantilt.controller.motion.targets import JOINT, JointTarget
from pantilt.controller.motion.through import plan_through
from pantilt.controller.settings.model import DEFAULT_HEAD, HeadConfig, JointConfig

RATE_HZ = 100.0
SLACK = 0.005
ON_PLANE_DEG = 0.01


def unit(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def boresights(pan_deg, tilt_deg):
    pan, tilt = np.radians(pan_deg), np.radians(tilt_deg)
    return np.stack([np.cos(tilt) * np.cos(pan), np.cos(tilt) * np.sin(pan), np.sin(tilt)], axis=-1)


def off_plane_deg(plan_pan, plan_tilt, pan, tilt):
    """Largest angle from the samples' boresights to the plane of the plan's great circle."""
    ends = boresights(np.array([plan_pan[0], plan_pan[-1]]), np.array([plan_tilt[0], plan_tilt[-1]]))
    normal = unit(np.cross(ends[0], ends[1]))
    return float(np.degrees(np.arcsin(np.clip(np.abs(boresights(pan, tilt) @ normal), 0, 1))).max())


def with_history(plan, position, column):
    """The samples the loop sent before `position` (two ticks), then the stop's."""
    index = np.arange(plan.n_samples)
    before = np.interp([position - 2, position - 1], index, getattr(plan, column))
    return before


def assert_within_joint_limits(head, jerk, plan, position, stop, check_jerk=True):
    for joint, column in ((head.pan, "pan_deg"), (head.tilt, "tilt_deg")):
        q = np.concatenate([with_history(plan, position, column)[1:], getattr(stop, column)])
        v = np.abs(np.diff(q)) * RATE_HZ
        a = np.abs(np.diff(q, 2)) * RATE_HZ ** 2 if q.size >= 3 else np.zeros(1)
        assert v.max() <= joint.max_velocity_dps * (1 + SLACK), f"{joint.name} speed {v.max():.2f}"
        assert a.max() <= joint.max_accel_dps2 * (1 + SLACK), f"{joint.name} accel {a.max():.2f}"
        assert joint.min_deg <= q.min() and q.max() <= joint.max_deg
        if check_jerk and jerk is not None and stop.n_samples >= 4:
            jerk_seen = np.abs(np.diff(getattr(stop, column), 3)).max() * RATE_HZ ** 3
            assert jerk_seen <= jerk * (1 + SLACK), f"{joint.name} jerk {jerk_seen:.0f}"


def last_moving_step(column):
    """The last step of a joint that moves it at all: from the sample after it on, it holds exactly."""
    moving = np.flatnonzero(np.diff(column) != 0.0)
    return int(moving[-1]) if moving.size else -1


def rest_steps(stop):
    """Each moving joint's last moving step (joints moving less than 1e-3 deg in all left out)."""
    return {last_moving_step(c) for c in (stop.pan_deg, stop.tilt_deg) if np.ptp(c) > 1e-3}


# ------------------------------------------------------------------ off a path
@pytest.mark.parametrize("jerk", [None, 2000.0, 20000.0])
@pytest.mark.parametrize("speed", [30.0, 90.0, 170.0])
def test_one_joint_stop_matches_the_closed_form(speed, jerk):
    rate_hz = 1000.0
    stop = brake_joints(DEFAULT_HEAD, [JointMotion(-100.0, speed), JointMotion(0.0)], rate_hz, jerk)
    t_s, d_deg = closed_form_stop(speed, DEFAULT_HEAD.pan.max_accel_dps2, jerk)
    assert stop.pan_deg[-1] - stop.pan_deg[0] == pytest.approx(d_deg, abs=1e-9)
    # the last sample is the first at rest: at or after t, less than a tick later
    assert t_s - 1e-9 <= stop.duration_s < t_s + 1 / rate_hz
    assert np.all(stop.tilt_deg == 0.0)


@pytest.mark.parametrize("jerk", [None, 5000.0])
def test_both_joints_arrive_at_rest_together_from_any_acceleration(jerk):
    states = [JointMotion(10.0, 120.0, 300.0), JointMotion(-20.0, -15.0, 200.0)]
    stop = brake_joints(DEFAULT_HEAD, states, RATE_HZ, jerk)
    # one rest sample for both, the last (or the one before: a profile ending a hair past a tick)
    assert len(rest_steps(stop)) == 1 and rest_steps(stop).pop() >= stop.n_samples - 3
    pan_only = brake_joints(DEFAULT_HEAD, [states[0], JointMotion(-20.0)], RATE_HZ, jerk)
    assert stop.n_samples == pan_only.n_samples          # the slower joint's own time-optimal stop
    for column, joint, state in zip((stop.pan_deg, stop.tilt_deg), DEFAULT_HEAD.joints, states):
        history = [state.position_deg - state.velocity_dps / RATE_HZ + state.accel_dps2 / RATE_HZ ** 2 / 2]
        q = np.concatenate([history, column])
        assert np.abs(np.diff(q, 2)).max() * RATE_HZ ** 2 <= joint.max_accel_dps2 * (1 + SLACK)
        if jerk is not None:
            assert np.abs(np.diff(column, 3)).max() * RATE_HZ ** 3 <= jerk * (1 + SLACK)


def test_a_joint_near_its_limit_stops_on_it_and_never_beyond():
    stop = brake_joints(DEFAULT_HEAD, [JointMotion(178.0, 150.0, 100.0), JointMotion(0.0, 30.0)], RATE_HZ, 5000.0)
    assert stop.pan_deg.max() <= 180.0 and stop.pan_deg[-1] == pytest.approx(180.0, abs=1e-6)
    at_rest = brake_joints(DEFAULT_HEAD, [JointMotion(1.0), JointMotion(2.0)], RATE_HZ)
    assert at_rest.n_samples == 1


# ------------------------------------------------------------------ on a path
def cruise_speed(column, middle):
    """The plan's speed around sample `middle` (deg/s), checked constant there."""
    speeds = np.diff(column)[middle - 3:middle + 3] * RATE_HZ
    assert np.ptp(speeds) < 1e-9
    return abs(float(speeds[0]))


def equator_plan(jerk, head=DEFAULT_HEAD, speed=90.0):
    return plan_move(head, -85.0, 0.0, JointTarget(85.0, 0.0), speed_dps=speed, accel_dps2=360.0,
                     rate_hz=RATE_HZ, jerk_dps3=jerk)


@pytest.mark.parametrize("jerk", [None, 2000.0, 20000.0])
def test_a_stop_at_cruise_along_the_equator_matches_the_closed_form(jerk):
    plan = equator_plan(jerk)
    middle = plan.n_samples // 2
    speed = cruise_speed(plan.pan_deg, middle)
    assert speed == pytest.approx(90.0, rel=1e-2)      # the move's time is rounded up to a tick
    stop = brake_on_path(DEFAULT_HEAD, plan, middle, jerk_dps3=jerk)
    t_s, d_deg = closed_form_stop(speed, DEFAULT_HEAD.pan.max_accel_dps2, jerk)
    assert stop.pan_deg[0] == plan.pan_deg[middle]
    assert stop.pan_deg[-1] - stop.pan_deg[0] == pytest.approx(d_deg, abs=1e-6)
    assert t_s - 1e-9 <= stop.duration_s < t_s + 1 / RATE_HZ
    np.testing.assert_allclose(stop.tilt_deg, 0.0, atol=1e-12)
    assert_within_joint_limits(DEFAULT_HEAD, jerk, plan, middle, stop)


def test_the_tightest_joint_decides_along_a_joint_line():
    # a straight joint-space line, tilt moving half as far as pan: u = (2, 1) / sqrt(5) along s.
    # tilt's acceleration limit is the tighter one on s: 200 / (1/sqrt 5) = 447 < 720 / (2/sqrt 5) = 805
    head = replace(DEFAULT_HEAD, tilt=replace(DEFAULT_HEAD.tilt, max_accel_dps2=200.0))
    jerk = 50000.0
    plan = plan_move(head, -160.0, -80.0, JointTarget(160.0, 80.0), speed_dps=60.0, accel_dps2=100.0,
                     rate_hz=RATE_HZ, jerk_dps3=jerk, path_kind=JOINT)
    middle = plan.n_samples // 2
    stop = brake_on_path(head, plan, middle, jerk_dps3=jerk)
    u = np.array([2.0, 1.0]) / math.sqrt(5.0)
    s_speed = cruise_speed(plan.pan_deg, middle) / u[0]      # pan, the faster joint, at ~60 deg/s
    a_s = min(720.0 / u[0], 200.0 / u[1])
    j_s = jerk / u[0]
    t_s, d_s = closed_form_stop(s_speed, a_s, j_s)
    assert stop.pan_deg[-1] - stop.pan_deg[0] == pytest.approx(d_s * u[0], abs=1e-6)
    assert stop.tilt_deg[-1] - stop.tilt_deg[0] == pytest.approx(d_s * u[1], abs=1e-6)
    assert t_s - 1e-9 <= stop.duration_s < t_s + 1 / RATE_HZ
    tilt_accel = np.abs(np.diff(stop.tilt_deg, 2)).max() * RATE_HZ ** 2
    assert 0.95 * 200.0 <= tilt_accel <= 200.0 * (1 + SLACK)   # braking at the tilt's limit
    # one rest sample for both, the last (or the one before: a profile ending a hair past a tick)
    assert len(rest_steps(stop)) == 1 and rest_steps(stop).pop() >= stop.n_samples - 3


TILTED = [((-60.0, 10.0), (60.0, 40.0)), ((-100.0, 20.0), (70.0, 55.0)), ((-90.0, 60.0), (88.0, 60.0)),
          ((-90.0, 80.0), (80.0, 85.0))]


@pytest.mark.parametrize("start, end", TILTED)
@pytest.mark.parametrize("jerk", [None, 5000.0])
def test_a_great_circle_stopped_mid_way_stays_on_its_great_circle(start, end, jerk):
    plan = plan_move(DEFAULT_HEAD, *start, JointTarget(*end), speed_dps=90.0, accel_dps2=360.0,
                     rate_hz=RATE_HZ, jerk_dps3=jerk)
    assert not plan.route                                    # a great circle, not a joint line
    for fraction in (0.2, 0.35, 0.5, 0.65, 0.8):
        position = fraction * (plan.n_samples - 1)
        stop = brake_on_path(DEFAULT_HEAD, plan, position, jerk_dps3=jerk)
        assert off_plane_deg(plan.pan_deg, plan.tilt_deg, stop.pan_deg, stop.tilt_deg) < ON_PLANE_DEG
        steps = np.abs(np.diff(np.column_stack([stop.pan_deg, stop.tilt_deg]), axis=0)).max(axis=1)
        assert steps[-1] * RATE_HZ < 5.0          # at rest: the last step a slow one
        assert len(rest_steps(stop)) == 1          # both joints come to rest at the same sample
        assert_within_joint_limits(DEFAULT_HEAD, jerk, plan, position, stop, check_jerk=False)


def test_a_brake_that_would_run_past_the_end_ends_at_the_end_at_rest():
    # accel inf: the plan itself stops dead at its end from 170 deg/s; no brake fits in 2 ticks
    plan = plan_move(DEFAULT_HEAD, -85.0, 0.0, JointTarget(85.0, 0.0), speed_dps=170.0,
                     accel_dps2=math.inf, rate_hz=RATE_HZ)
    stop = brake_on_path(DEFAULT_HEAD, plan, plan.n_samples - 3)
    np.testing.assert_allclose(stop.pan_deg, plan.pan_deg[-3:], atol=1e-12)   # its own samples
    # a plan decelerating more gently than the joints can: the brake stops short of its end
    gentle = equator_plan(None, speed=170.0)
    for position in range(gentle.n_samples - 20, gentle.n_samples):
        stop = brake_on_path(DEFAULT_HEAD, gentle, position)
        assert stop.pan_deg.max() <= gentle.pan_deg[-1]
        assert_within_joint_limits(DEFAULT_HEAD, None, gentle, position, stop)


def test_a_stop_held_back_by_a_late_tick_brakes_from_the_slower_progress():
    plan = equator_plan(20000.0)
    middle = plan.n_samples // 2 + 0.25
    stop = brake_on_path(DEFAULT_HEAD, plan, middle, jerk_dps3=20000.0, progress_rate=0.5)
    t_s, d_deg = closed_form_stop(cruise_speed(plan.pan_deg, int(middle)) / 2, 720.0, 20000.0)   # half the cruise
    assert stop.pan_deg[-1] - stop.pan_deg[0] == pytest.approx(d_deg, abs=1e-6)
    assert t_s - 1e-9 <= stop.duration_s < t_s + 1 / RATE_HZ


def test_a_stop_at_rest_is_one_sample():
    plan = equator_plan(None)
    assert brake_on_path(DEFAULT_HEAD, plan, plan.n_samples - 1).n_samples == 1
    assert brake_on_path(DEFAULT_HEAD, plan, 0.0, progress_rate=0.0).n_samples == 1


@pytest.mark.slow        # ~5 s: 60 plans and stops
@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(pan1=st.floats(-170, 170), tilt1=st.floats(-80, 80), pan2=st.floats(-170, 170), tilt2=st.floats(-80, 80),
       fraction=st.floats(0.02, 0.98), jerk=st.sampled_from([None, 3000.0, 30000.0]),
       speed=st.floats(20.0, 150.0))
def test_any_great_circle_stop_stays_on_it_within_the_limits(pan1, tilt1, pan2, tilt2, fraction, jerk, speed):
    plan = plan_move(DEFAULT_HEAD, pan1, tilt1, JointTarget(pan2, tilt2), speed_dps=speed, accel_dps2=360.0,
                     rate_hz=RATE_HZ, jerk_dps3=jerk)
    if plan.route or plan.path_angle_deg < 5.0:
        return      # a joint-space line, or too short to say a plane
    position = fraction * (plan.n_samples - 1)
    stop = brake_on_path(DEFAULT_HEAD, plan, position, jerk_dps3=jerk)
    assert off_plane_deg(plan.pan_deg, plan.tilt_deg, stop.pan_deg, stop.tilt_deg) < ON_PLANE_DEG
    assert_within_joint_limits(DEFAULT_HEAD, jerk, plan, position, stop, check_jerk=False)
    assert len(rest_steps(stop)) <= 1


def test_the_path_spline_is_scipys_natural_cubic_spline():
    rng = np.random.default_rng(3)
    x = np.cumsum(rng.uniform(0.05, 1.0, 60))
    y = rng.normal(size=(60, 2))
    np.testing.assert_allclose(_natural_second_derivatives(x, y), CubicSpline(x, y, bc_type="natural")(x, 2),
                               atol=1e-9)


def test_a_head_with_other_limits_brakes_at_its_own():
    head = HeadConfig(pan=JointConfig(name="pan", servo_id=1, max_velocity_dps=120.0, max_accel_dps2=300.0),
                      tilt=JointConfig(name="tilt", servo_id=2, min_deg=-90.0, max_deg=90.0))
    plan = equator_plan(None, head=head, speed=100.0)
    stop = brake_on_path(head, plan, plan.n_samples // 2)
    t_s, d_deg = closed_form_stop(cruise_speed(plan.pan_deg, plan.n_samples // 2), 300.0, None)
    assert stop.pan_deg[-1] - stop.pan_deg[0] == pytest.approx(d_deg, abs=1e-6)
    assert t_s - 1e-9 <= stop.duration_s < t_s + 1 / RATE_HZ


def dense_curve(plan, per_tick=20):
    """(pan_deg, tilt_deg) of the plan's curve, 20 points a tick: scipy's cubic spline in plan time."""
    curve = CubicSpline(plan.t_s, np.column_stack([plan.pan_deg, plan.tilt_deg]))
    points = curve(np.linspace(0.0, plan.duration_s, (plan.n_samples - 1) * per_tick + 1))
    return points[:, 0], points[:, 1]


def distance_to_polyline_deg(pan, tilt, path_pan, path_tilt):
    """Each point's joint-space distance to the nearest segment of the polyline (deg)."""
    a = np.column_stack([path_pan[:-1], path_tilt[:-1]])
    b = np.column_stack([path_pan[1:], path_tilt[1:]])
    ab = b - a
    length2 = np.maximum(np.sum(ab * ab, axis=1), 1e-30)
    points = np.column_stack([pan, tilt])[:, None, :]
    f = np.clip(np.sum((points - a) * ab, axis=2) / length2, 0.0, 1.0)
    nearest = a + f[..., None] * ab
    return np.sqrt(np.sum((points - nearest) ** 2, axis=2)).min(axis=1)


@pytest.mark.parametrize("jerk", [None, 5000.0])
def test_a_path_through_waypoints_is_braked_along_itself(jerk):
    plan = plan_through(DEFAULT_HEAD, 0.0, 0.0, [JointTarget(40.0, 30.0), JointTarget(90.0, -10.0),
                                                 JointTarget(140.0, 20.0)],
                        speed_dps=90.0, accel_dps2=360.0, rate_hz=RATE_HZ, jerk_dps3=jerk)
    for fraction in (0.25, 0.4, 0.55, 0.7):
        position = fraction * (plan.n_samples - 1)
        stop = brake_on_path(DEFAULT_HEAD, plan, position, jerk_dps3=jerk)
        # on the curve: scipy's cubic spline through the plan's samples in time, 20 points a tick
        # (seen: 2e-5 deg; the plan's own chords sag ~5e-3 deg off the curve here at 1.4 deg a tick)
        assert distance_to_polyline_deg(stop.pan_deg, stop.tilt_deg, *dense_curve(plan)).max() < 1e-4
        assert len(rest_steps(stop)) == 1
        assert_within_joint_limits(DEFAULT_HEAD, jerk, plan, position, stop, check_jerk=False)


def test_a_sequence_stop_never_runs_through_a_rest_into_the_next_move():
    # out, hold, back the same way: stopped at full speed just before the turn, the brake may not
    # continue past the rest at the turn (the path goes back on itself there)
    out = plan_move(DEFAULT_HEAD, 0.0, 0.0, JointTarget(60.0, 0.0), speed_dps=170.0, accel_dps2=math.inf,
                    rate_hz=RATE_HZ)
    hold = hold_plan(DEFAULT_HEAD, 60.0, 0.0, 0.5, RATE_HZ)
    back = plan_move(DEFAULT_HEAD, 60.0, 0.0, JointTarget(0.0, 0.0), speed_dps=90.0, accel_dps2=360.0,
                     rate_hz=RATE_HZ)
    sequence = concatenate_plans([out, hold, back])
    late = out.n_samples - 4
    stop = brake_on_path(DEFAULT_HEAD, sequence, late)
    assert stop.pan_deg.max() <= 60.0 and stop.pan_deg[-1] == pytest.approx(60.0)
    # in the hold: at rest already
    assert brake_on_path(DEFAULT_HEAD, sequence, out.n_samples + 10).n_samples == 1
    # on the way back: braked along the way back (pan decreasing), within the limits
    position = out.n_samples + hold.n_samples + back.n_samples // 2
    stop = brake_on_path(DEFAULT_HEAD, sequence, position)
    assert np.all(np.diff(stop.pan_deg) <= 1e-12) and stop.pan_deg[-1] < stop.pan_deg[0]
    assert_within_joint_limits(DEFAULT_HEAD, None, sequence, position, stop)
