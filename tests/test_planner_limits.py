"""Property: whatever the head's limits, start pose and target (over the zenith, across pan = +-180),
every commanded sample is within the joint ranges and every step within the velocity and
acceleration limits (finite differences of the commanded stream, as the servo would see it)."""
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from pantilt.controller.errors import TargetError
from pantilt.controller.motion.paths import END_MATCH_DEG
from pantilt.controller.motion.planner import plan_move
from pantilt.controller.motion.targets import JointTarget, LookAtTarget
from pantilt.controller.settings.model import HeadConfig, JointConfig

TICK_DEG = 0.088   # one servo position tick: the allowance for quantisation per step


@st.composite
def heads(draw):
    pan_min = draw(st.floats(-270.0, -30.0))
    pan_max = draw(st.floats(30.0, 270.0))
    tilt_min = draw(st.sampled_from([-90.0, -45.0, -120.0])) if draw(st.booleans()) else draw(st.floats(-120.0, -20.0))
    tilt_max = (draw(st.sampled_from([90.0, 60.0, 120.0, 180.0])) if draw(st.booleans())
                else draw(st.floats(20.0, 120.0)))
    pan = JointConfig("pan", 1, min_deg=pan_min, max_deg=pan_max,
                      max_velocity_dps=draw(st.floats(30.0, 360.0)), max_accel_dps2=draw(st.floats(100.0, 3000.0)))
    tilt = JointConfig("tilt", 2, min_deg=tilt_min, max_deg=tilt_max,
                       max_velocity_dps=draw(st.floats(30.0, 360.0)), max_accel_dps2=draw(st.floats(100.0, 3000.0)))
    return HeadConfig(pan=pan, tilt=tilt)


def _within(draw, joint, near=None):
    if near is not None and joint.contains(near):
        return near
    return draw(st.floats(joint.min_deg, joint.max_deg))


@st.composite
def scenarios(draw):
    head = draw(heads())
    kind = draw(st.sampled_from(["random", "zenith", "near_zenith", "across_180", "look_at"]))
    start_pan = _within(draw, head.pan)
    start_tilt = _within(draw, head.tilt, near=min(draw(st.floats(-89.0, 89.0)), head.tilt.max_deg))
    if kind == "random":
        target = JointTarget(_within(draw, head.pan), _within(draw, head.tilt))
    elif kind in ("zenith", "near_zenith"):
        up = draw(st.floats(20.0, 89.0))
        start_tilt = min(up, head.tilt.max_deg)
        miss = 0.0 if kind == "zenith" else draw(st.floats(0.001, 3.0))
        pan = start_pan + 180.0 - miss
        pan = pan - 360.0 if pan > head.pan.max_deg else pan
        assume(head.pan.contains(pan))
        target = JointTarget(pan, min(draw(st.floats(20.0, 89.0)), head.tilt.max_deg))
    elif kind == "across_180":
        start_pan = min(draw(st.floats(150.0, 179.0)), head.pan.max_deg)
        target = JointTarget(max(draw(st.floats(-179.0, -150.0)), head.pan.min_deg), _within(draw, head.tilt))
    else:
        direction = draw(st.tuples(st.floats(-1, 1), st.floats(-1, 1), st.floats(-1, 1)))
        assume(math.sqrt(sum(c * c for c in direction)) > 0.1)
        target = LookAtTarget(direction)
    speed = draw(st.floats(5.0, 400.0))
    accel = draw(st.one_of(st.floats(20.0, 5000.0), st.just(math.inf)))
    rate = draw(st.sampled_from([50.0, 100.0, 200.0, 500.0, 1000.0]))
    jerk = draw(st.one_of(st.none(), st.floats(200.0, 20000.0))) if math.isfinite(accel) else None
    return head, start_pan, start_tilt, target, speed, accel, rate, jerk


def plan_or_skip(scenario, **options):
    """The scenario's plan; a look-at direction the head cannot reach is refused, as it must be,
    and the example skipped."""
    head, start_pan, start_tilt, target, speed, accel, rate, jerk = scenario
    try:
        return plan_move(head, start_pan, start_tilt, target, speed_dps=speed, accel_dps2=accel, rate_hz=rate,
                         jerk_dps3=jerk, **options)
    except TargetError:
        assume(False)


@pytest.mark.slow   # about a second or more of emulator time or examples
@settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(scenarios())
def test_every_sample_within_position_velocity_and_acceleration_limits(scenario):
    head, start_pan, start_tilt, target, speed, accel, rate, jerk = scenario
    plan = plan_or_skip(scenario)
    for joint, angle in ((head.pan, plan.pan_deg), (head.tilt, plan.tilt_deg)):
        assert np.all(angle >= joint.min_deg - 1e-9), (joint.name, angle.min())
        assert np.all(angle <= joint.max_deg + 1e-9), (joint.name, angle.max())
        # the commanded stream starts and ends at rest
        stream = np.concatenate([[angle[0]], angle, [angle[-1]]]) if math.isfinite(accel) else angle
        steps = np.abs(np.diff(stream))
        assert np.all(steps <= joint.max_velocity_dps / rate + TICK_DEG), (joint.name, steps.max() * rate)
        if math.isfinite(accel) and stream.shape[0] > 2:
            second = np.abs(np.diff(stream, 2))
            assert np.all(second <= joint.max_accel_dps2 / rate ** 2 + TICK_DEG), (joint.name, second.max() * rate ** 2)
    # from the start; a move shorter than END_MATCH_DEG (1e-6 deg, far below an encoder tick) is a
    # plan standing at its target, which is then that close to the start
    assert abs(plan.pan_deg[0] - start_pan) <= END_MATCH_DEG and abs(plan.tilt_deg[0] - start_tilt) <= END_MATCH_DEG
    if isinstance(target, JointTarget):
        assert plan.pan_deg[-1] == target.pan_deg and plan.tilt_deg[-1] == target.tilt_deg


@pytest.mark.slow      # over a second of CPU: `make test` runs it, `make test-fast` does not
@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(scenarios())
def test_limits_hold_tightly_without_quantisation_allowance(scenario):
    """The planner itself meets the limits to rounding; the tick allowance above is for the servo."""
    head, start_pan, start_tilt, target, speed, accel, rate, jerk = scenario
    plan = plan_or_skip(scenario)
    for joint, angle in ((head.pan, plan.pan_deg), (head.tilt, plan.tilt_deg)):
        stream = np.concatenate([[angle[0]], angle, [angle[-1]]]) if math.isfinite(accel) else angle
        assert np.max(np.abs(np.diff(stream)), initial=0) * rate <= joint.max_velocity_dps * (1 + 1e-6)
        if math.isfinite(accel) and stream.shape[0] > 2:
            assert np.max(np.abs(np.diff(stream, 2))) * rate ** 2 <= joint.max_accel_dps2 * (1 + 1e-5)


@pytest.mark.slow      # over a second of CPU: `make test` runs it, `make test-fast` does not
@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(scenarios())
def test_joint_space_moves_stay_within_the_limits_on_a_straight_joint_line(scenario):
    """path_kind="joint" on the same scenarios: the limits hold tightly, pan and tilt stay on one line."""
    head, start_pan, start_tilt, target, speed, accel, rate, jerk = scenario
    plan = plan_or_skip(scenario, path_kind="joint")
    for joint, angle in ((head.pan, plan.pan_deg), (head.tilt, plan.tilt_deg)):
        assert joint.min_deg - 1e-9 <= angle.min() and angle.max() <= joint.max_deg + 1e-9
        stream = np.concatenate([[angle[0]], angle, [angle[-1]]]) if math.isfinite(accel) else angle
        assert np.max(np.abs(np.diff(stream)), initial=0) * rate <= joint.max_velocity_dps * (1 + 1e-6)
        if math.isfinite(accel) and stream.shape[0] > 2:
            assert np.max(np.abs(np.diff(stream, 2))) * rate ** 2 <= joint.max_accel_dps2 * (1 + 1e-5)
    (p0, p1), (t0, t1) = (plan.pan_deg[0], plan.pan_deg[-1]), (plan.tilt_deg[0], plan.tilt_deg[-1])
    # the cross product of (pan - p0, tilt - t0) with the line's direction is 0: every sample on the line
    off_line = (plan.pan_deg - p0) * (t1 - t0) - (plan.tilt_deg - t0) * (p1 - p0)
    assert np.abs(off_line).max() <= 1e-9 * max(1.0, abs(p1 - p0) * abs(t1 - t0))
    if isinstance(target, JointTarget):
        assert (p1, t1) == (target.pan_deg, target.tilt_deg)


def test_found_by_the_properties_a_look_at_target_on_a_pan_limit_is_commanded_within_it():
    # pan 90 deg is -270 deg on this head, its very limit; the path ends there computed as
    # -270.0000000573 deg, which a servo's limit would refuse
    pan = JointConfig("pan", 1, min_deg=-270.0, max_deg=90.0, max_velocity_dps=30.0, max_accel_dps2=100.0)
    head = HeadConfig(pan=pan, tilt=JointConfig("tilt", 2, min_deg=-90.0, max_deg=90.0))
    plan = plan_move(head, -91.0, 0.0, LookAtTarget((1e-9, 1.0, 0.0)), speed_dps=5.0, accel_dps2=math.inf,
                     rate_hz=100.0)
    assert plan.pan_deg.min() >= -270.0 and plan.pan_deg[-1] == pytest.approx(-270.0, abs=1e-6)


def test_found_by_the_properties_a_circle_a_hair_from_the_nadir_turns_in_place_there():
    # from pan -1.2e-7 deg (1.2e-7 deg off the meridian) to a point behind and below: the circle
    # passes the nadir closer than POLE_CROSSING_DEG, so it goes through it and pan turns in place
    # (at the move's 30 deg/s). Once, pan swung 180 deg between two knots a hair apart and the
    # safety-net stretch grew without bound (24 GB).
    pan = JointConfig("pan", 1, min_deg=-189.3, max_deg=115.6, max_velocity_dps=316.8, max_accel_dps2=100.0)
    tilt = JointConfig("tilt", 2, min_deg=-90.0, max_deg=86.6, max_velocity_dps=65.3, max_accel_dps2=2241.9)
    head = HeadConfig(pan=pan, tilt=tilt)
    plan = plan_move(head, -1.192092896e-07, 0.0, LookAtTarget((-0.4248, -3.8e-218, -0.4267)), speed_dps=30.0,
                     accel_dps2=math.inf, rate_hz=50.0)
    assert plan.tilt_deg.min() == pytest.approx(-90.0)
    assert np.abs(np.diff(plan.pan_deg)).max() * plan.rate_hz <= 30.0 * (1 + 1e-6)
    # down 90 deg, turn 180 deg, up to tilt -45.1: each at 30 deg/s with velocity steps
    expected_s = (90.0 + 180.0 + 44.87) / 30.0
    assert expected_s - 0.05 <= plan.duration_s <= expected_s + 0.05


def test_a_move_shorter_than_the_end_match_stands_at_its_target():
    """Found by hypothesis: 1.2e-7 deg of tilt is no move; the plan stands at the target, that close
    to the start (never a jump an encoder could see: one X-series tick is 0.088 deg)."""
    from pantilt.controller.settings.model import DEFAULT_HEAD

    plan = plan_move(DEFAULT_HEAD, 0.0, 0.0, JointTarget(0.0, 1.192092896e-07), speed_dps=5.0, accel_dps2=20.0,
                     rate_hz=100.0)
    assert plan.n_samples == 1 and plan.tilt_deg[-1] == pytest.approx(1.192092896e-07, abs=1e-15)


def test_a_direction_a_hair_from_the_nadir_is_the_nadir_not_a_pan_jump():
    """Found by hypothesis under load: a look-at 1.2e-10 rad from the nadir once ended with pan
    jumping 45 deg in the last tick (the stray horizontal component's pan). Within POLE_CROSSING_DEG
    a direction is the pole, its pan free: the joint limits hold to rounding."""
    head = HeadConfig(pan=JointConfig(name="pan", servo_id=1, min_deg=-30.0, max_deg=45.0, max_velocity_dps=30.0,
                                      max_accel_dps2=100.0),
                      tilt=JointConfig(name="tilt", servo_id=2, min_deg=-90.0, max_deg=20.0, max_velocity_dps=30.0,
                                       max_accel_dps2=100.0))
    plan = plan_move(head, 0.0, 0.0, LookAtTarget((8.558734808881282e-11, 8.558734808881282e-11, -1.0)),
                     speed_dps=5.0, accel_dps2=20.0, rate_hz=50.0)
    for joint, angle in ((head.pan, plan.pan_deg), (head.tilt, plan.tilt_deg)):
        stream = np.concatenate([[angle[0]], angle, [angle[-1]]])
        assert np.max(np.abs(np.diff(stream))) * 50.0 <= joint.max_velocity_dps * (1 + 1e-6)
    assert plan.tilt_deg[-1] == pytest.approx(-90.0, abs=1e-9)
