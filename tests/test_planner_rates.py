"""Retiming near the zenith is a property of the move, not of the control rate: the same move at
100..1000 Hz takes (nearly) the same time, every rate's samples meet the joint limits (finite
differences of the commanded stream, computed here), and only the part near the pole is slowed.
And a move whose short great-circle arc is blocked by the pan limits unwinds in joint space, its
tilt between the two ends' tilts, and says so."""
import math

import numpy as np
import pytest

from pantilt.controller.cli.app import main
from pantilt.controller.geometry import kinematics as kin
from pantilt.controller.motion.planner import plan_move
from pantilt.controller.motion.targets import JointTarget
from pantilt.controller.settings.model import DEFAULT_HEAD

RATES_HZ = (100.0, 200.0, 500.0, 1000.0)
MOTION = dict(speed_dps=45.0, accel_dps2=180.0)
NEAR_ZENITH_MOVES = [((90.0, 90.0), (0.0, 0.0)),        # from the zenith: pan turns in place, then down
                     ((0.0, 10.0), (179.0, 10.0)),      # passes 3 deg from the zenith
                     ((0.0, 60.0), (179.0, 60.0)),      # passes 0.5 deg from it
                     ((0.0, 45.0), (180.0, 45.0))]      # through it: turn in place at the pole


def joint_rates(angle_deg, rate_hz):
    """Peak |velocity| and |acceleration| the servo sees: at rest before the first and after the last sample."""
    stream = np.concatenate([[angle_deg[0]], angle_deg, [angle_deg[-1]]])
    return np.abs(np.diff(stream)).max() * rate_hz, np.abs(np.diff(stream, 2)).max() * rate_hz ** 2


def assert_joint_limits(plan):
    for joint, angle in ((DEFAULT_HEAD.pan, plan.pan_deg), (DEFAULT_HEAD.tilt, plan.tilt_deg)):
        velocity, accel = joint_rates(angle, plan.rate_hz)
        assert velocity <= joint.max_velocity_dps * (1 + 1e-6), (joint.name, plan.rate_hz, velocity)
        assert accel <= joint.max_accel_dps2 * (1 + 1e-6), (joint.name, plan.rate_hz, accel)


@pytest.mark.parametrize("start, end", NEAR_ZENITH_MOVES)
def test_same_move_at_every_rate_has_the_same_duration_within_the_joint_limits(start, end):
    plans = [plan_move(DEFAULT_HEAD, *start, JointTarget(*end), rate_hz=rate, **MOTION) for rate in RATES_HZ]
    durations = [plan.duration_s for plan in plans]
    assert max(durations) <= min(durations) * 1.02, durations
    for plan in plans:
        assert_joint_limits(plan)
        assert plan.slowed.any()
        assert (plan.pan_deg[-1], plan.tilt_deg[-1]) == end


def test_from_the_zenith_takes_the_turn_plus_the_descent_in_closed_form():
    # pan 90 deg in place at the move's 45 deg/s, 180 deg/s^2 (not the joint's 180 deg/s: the turn
    # spins the image): 90/45 + 45/180 = 2.25 s; then the boresight 90 deg down, the same 2.25 s
    for rate in RATES_HZ:
        plan = plan_move(DEFAULT_HEAD, 90.0, 90.0, JointTarget(0.0, 0.0), rate_hz=rate, **MOTION)
        assert 4.5 - 1e-9 <= plan.duration_s <= 4.5 + 0.02, (rate, plan.duration_s)
        t_slowed = plan.t_s[plan.slowed]
        assert t_slowed.max() <= 2.25 + 0.02          # only the turn in place is slowed


@pytest.mark.parametrize("rate_hz", RATES_HZ)
def test_only_the_part_near_the_zenith_is_slowed(rate_hz):
    plan = plan_move(DEFAULT_HEAD, 0.0, 10.0, JointTarget(179.0, 10.0), rate_hz=rate_hz, **MOTION)
    d = plan.boresight
    speed = np.degrees(np.arccos(np.clip(np.sum(d[1:] * d[:-1], axis=1), -1.0, 1.0))) * rate_hz
    t_mid = (plan.t_s[1:] + plan.t_s[:-1]) / 2.0
    elevation = np.degrees(np.arcsin(np.clip((d[1:, 2] + d[:-1, 2]) / 2.0, -1.0, 1.0)))
    ramp_s = 45.0 / 180.0
    # away from the pole (below 60 deg elevation) and off the end ramps: the requested 45 deg/s
    cruise = (elevation < 60.0) & (t_mid > ramp_s + 0.02) & (t_mid < plan.duration_s - ramp_s - 0.02)
    assert cruise.sum() * (1.0 / rate_hz) > 1.5                  # seconds of it, on both sides of the pole
    np.testing.assert_allclose(speed[cruise], 45.0, rtol=2e-3)
    slowed_t = plan.t_s[plan.slowed]
    assert 0.0 < slowed_t.min() and slowed_t.max() < plan.duration_s - 1.0
    assert plan.slowed.sum() / plan.n_samples < 0.5
    # the boresight stays on the great circle throughout
    normal = np.cross(kin.boresight(0.0, 10.0), kin.boresight(179.0, 10.0))
    assert np.abs(d @ (normal / np.linalg.norm(normal))).max() < 1e-9


@pytest.mark.parametrize("start, end", [((71.0, 0.0), (-170.0, 30.0)), ((170.0, 10.0), (-170.0, 10.0)),
                                        ((-150.0, -40.0), (160.0, 20.0))])
def test_blocked_short_arc_unwinds_with_tilt_between_the_ends(start, end):
    low, high = sorted((start[1], end[1]))
    for rate in (100.0, 1000.0):
        plan = plan_move(DEFAULT_HEAD, *start, JointTarget(*end), rate_hz=rate, **MOTION)
        assert low - 1e-9 <= plan.tilt_deg.min() and plan.tilt_deg.max() <= high + 1e-9
        assert np.all(np.abs(plan.pan_deg) <= 180.0)
        assert plan.pan_deg.min() <= 0.0 <= plan.pan_deg.max()            # through pan 0, not across 180
        assert (plan.pan_deg[-1], plan.tilt_deg[-1]) == end
        assert_joint_limits(plan)
        assert "Long way round" in plan.route and f"tilt stays within {low:.1f}..{high:.1f} deg" in plan.route
        assert "pan limit" in plan.route and "180.0 deg" in plan.route
        # the boresight's speed never exceeds the requested one (it is reached near the horizon)
        d = plan.boresight
        speed = np.degrees(np.arccos(np.clip(np.sum(d[1:] * d[:-1], axis=1), -1.0, 1.0))) * rate
        assert speed.max() <= 45.0 * (1 + 1e-6)
        assert speed.max() >= 45.0 * math.cos(math.radians(max(abs(low), abs(high)))) * 0.99


def test_unblocked_move_stays_on_the_great_circle_with_no_route_note():
    plan = plan_move(DEFAULT_HEAD, 10.0, 0.0, JointTarget(60.0, 30.0), rate_hz=100.0, **MOTION)
    assert plan.route == ""
    normal = np.cross(kin.boresight(10.0, 0.0), kin.boresight(60.0, 30.0))
    assert np.abs(plan.boresight @ (normal / np.linalg.norm(normal))).max() < 1e-9


def test_joint_space_move_is_capped_by_the_joint_limits_at_any_rate():
    # at tilt 80 a pan-only unwind needs pan = speed / cos 80 = 259 deg/s for 45 deg/s: capped at 180
    for rate in RATES_HZ:
        plan = plan_move(DEFAULT_HEAD, 170.0, 80.0, JointTarget(-170.0, 80.0), rate_hz=rate, **MOTION)
        assert "Long way round" in plan.route
        assert_joint_limits(plan)
        assert np.all(plan.tilt_deg == 80.0)
        assert joint_rates(plan.pan_deg, rate)[0] == pytest.approx(180.0, rel=0.01)
        assert plan.slowed.any()


def test_summary_says_the_long_way_round_and_the_tilt_range(capsys):
    assert main(["move-to", "--dry-run", "--from-pan", "71", "--from-tilt", "0", "--pan", "-170",
                 "--tilt", "30"]) == 0
    out = capsys.readouterr().out
    assert "Long way round" in out and "through 0" in out and "tilt stays within 0.0..30.0 deg" in out
