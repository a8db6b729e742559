"""A turn in place at the zenith (tilt +-90: the boresight stays put while pan turns) spins the
camera's image about its axis, so pan turns there no faster than the move's speed and acceleration
(the joint's own limits cap it too), for move-to and sequences alike. Checked on the commanded
samples (finite differences) and against the closed-form trapezoid durations; moves without a turn
in place keep their joint-rate pan swings."""
import math
import textwrap

import numpy as np
import pytest
from closed_forms import trapezoid_s

from pantilt.controller.cli.app import main
from pantilt.controller.motion.planner import plan_move
from pantilt.controller.motion.targets import JointTarget
from pantilt.controller.sequence.reader import load_sequence_text
from pantilt.controller.sequence.timeline import plan_sequence
from pantilt.controller.settings.model import DEFAULT_HEAD

PAN = DEFAULT_HEAD.pan


def turn_samples(plan, pole_tilt_deg=90.0):
    """Pan steps from or to a sample on the pole (a tick that straddles the end of the climb to the pole
    and the start of the turn counts: the climb itself keeps pan still)."""
    on_pole = np.abs(plan.tilt_deg - pole_tilt_deg) < 1e-9
    either = on_pole[1:] | on_pole[:-1]
    return np.diff(plan.pan_deg)[either]


def pan_rates(plan):
    """Peak |velocity| and |acceleration| of pan as the servo sees it (at rest before and after)."""
    stream = np.concatenate([[plan.pan_deg[0]], plan.pan_deg, [plan.pan_deg[-1]]])
    return np.abs(np.diff(stream)).max() * plan.rate_hz, np.abs(np.diff(stream, 2)).max() * plan.rate_hz ** 2


@pytest.mark.parametrize("speed_dps, accel_dps2", [(5.0, 180.0), (45.0, 180.0), (20.0, 40.0), (30.0, math.inf)])
@pytest.mark.parametrize("rate_hz", [100.0, 250.0])
def test_the_issue_example_turns_at_the_moves_speed(speed_dps, accel_dps2, rate_hz):
    # move-to --pan 180 --tilt 90: tilt rises 90 deg with pan at 0, then pan turns 180 deg in place
    plan = plan_move(DEFAULT_HEAD, 0.0, 0.0, JointTarget(180.0, 90.0), speed_dps=speed_dps,
                     accel_dps2=accel_dps2, rate_hz=rate_hz)
    steps = turn_samples(plan)
    assert np.abs(steps).sum() == pytest.approx(180.0, abs=1e-6)          # the whole turn is on the pole
    velocity, accel = pan_rates(plan)
    assert velocity <= speed_dps * (1 + 1e-6) + 1e-9
    assert np.abs(steps).max() * rate_hz > 0.95 * speed_dps                # and it does reach the cap
    if math.isfinite(accel_dps2):
        assert accel <= accel_dps2 * (1 + 1e-6)
    expected_s = trapezoid_s(90.0, speed_dps, accel_dps2) + trapezoid_s(180.0, speed_dps, accel_dps2)
    assert expected_s - 1e-9 <= plan.duration_s <= expected_s + 2.0 / rate_hz, (plan.duration_s, expected_s)
    assert (plan.pan_deg[-1], plan.tilt_deg[-1]) == (180.0, 90.0)


def test_a_turn_asked_faster_than_the_joint_stays_within_the_joint_limits():
    plan = plan_move(DEFAULT_HEAD, 0.0, 0.0, JointTarget(180.0, 90.0), speed_dps=400.0, accel_dps2=2000.0,
                     rate_hz=100.0)
    velocity, accel = pan_rates(plan)
    assert velocity <= PAN.max_velocity_dps * (1 + 1e-6)
    assert accel <= PAN.max_accel_dps2 * (1 + 1e-6)


def test_a_path_through_the_zenith_turns_in_place_at_the_moves_speed():
    # pan 0 -> 180 at tilt 45, over the top without a tilt range past 90: up, turn 180 in place, down
    plan = plan_move(DEFAULT_HEAD, 0.0, 45.0, JointTarget(180.0, 45.0), speed_dps=20.0, accel_dps2=180.0,
                     rate_hz=100.0)
    steps = turn_samples(plan)
    assert np.abs(steps).sum() == pytest.approx(180.0, abs=1e-6)
    assert np.abs(steps).max() * plan.rate_hz <= 20.0 * (1 + 1e-6)
    expected_s = 2 * trapezoid_s(45.0, 20.0, 180.0) + trapezoid_s(180.0, 20.0, 180.0)
    assert expected_s - 1e-9 <= plan.duration_s <= expected_s + 0.02


def test_a_sequence_caps_its_turns_in_place_too():
    seq = load_sequence_text(textwrap.dedent("""\
        speed: 10
        steps:
          - move: {pan: 0, tilt: 90}
          - move: {pan: 120, tilt: 90}     # only a turn in place
        """), "seq.yaml")
    timeline = plan_sequence(seq, DEFAULT_HEAD, 0.0, 0.0)
    turn = timeline.steps[1]
    assert turn.duration_s == pytest.approx(trapezoid_s(120.0, 10.0, DEFAULT_HEAD.motion.accel_dps2), abs=0.011)
    plan = timeline.plan
    assert np.abs(np.diff(plan.pan_deg)).max() * plan.rate_hz <= 10.0 * (1 + 1e-6)


def test_pan_swings_near_the_zenith_without_a_turn_in_place_are_unchanged():
    # passing 0.5 deg from the zenith is no turn in place: the boresight moves at the asked speed
    # and pan swings round as fast as its joint limits allow, far above the boresight's speed
    plan = plan_move(DEFAULT_HEAD, 0.0, 60.0, JointTarget(179.0, 60.0), speed_dps=45.0, accel_dps2=180.0,
                     rate_hz=100.0)
    assert turn_samples(plan).size == 0
    velocity, _ = pan_rates(plan)
    assert velocity > 0.8 * PAN.max_velocity_dps
    # and a move away from the poles is its closed-form trapezoid, to the tick
    plain = plan_move(DEFAULT_HEAD, 0.0, 0.0, JointTarget(90.0, 0.0), speed_dps=45.0, accel_dps2=180.0,
                      rate_hz=100.0)
    assert plain.duration_s == pytest.approx(math.ceil(trapezoid_s(90.0, 45.0, 180.0) * 100 - 1e-9) / 100)


def test_the_move_to_summary_says_how_far_and_how_fast_pan_turns_in_place(capsys):
    assert main(["move-to", "--pan", "180", "--tilt", "90", "--speed", "5", "--dry-run"]) == 0
    out = capsys.readouterr().out
    assert "54.060 s" in out                 # 90/5 + 180/5 + two ramps of 5/180 s, to the tick
    assert "Turns pan 180.0 deg in place at the pole" in out and "at up to 5.0 deg/s" in out
    assert "peak joint speeds pan 5.0 deg/s" in out
    assert main(["move-to", "--pan", "90", "--tilt", "0", "--dry-run"]) == 0
    assert "in place" not in capsys.readouterr().out
