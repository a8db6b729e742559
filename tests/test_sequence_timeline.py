"""The planned timeline of a sequence against hand-computed values.

Reference formulas (independent of the planner): constant speed v with no ramps takes T = angle / v;
a trapezoid with acceleration a takes T = angle / v + v / a (when angle >= v^2 / a), a triangle
T = 2 sqrt(angle / a). Moves along the horizon (tilt 0) or along a meridian (pan fixed) are great
circles, so their boresight angle is the joint travel. Every case is chosen to land on whole ticks.
"""
import dataclasses
import math
import textwrap

import numpy as np
import pytest

from pantilt.controller.errors import SequenceError
from pantilt.controller.runtime.trace import trace_columns
from pantilt.controller.sequence.reader import load_sequence_text
from pantilt.controller.sequence.timeline import check_forever_loop, plan_columns, plan_sequence
from pantilt.controller.settings.model import DEFAULT_HEAD, JointConfig


def head_with(approach_dps=30.0, tilt_limits=(-90.0, 90.0), **motion):
    motion = dataclasses.replace(DEFAULT_HEAD.motion, approach_speed_dps=approach_dps, **motion)
    tilt = dataclasses.replace(DEFAULT_HEAD.tilt, min_deg=tilt_limits[0], max_deg=tilt_limits[1])
    return dataclasses.replace(DEFAULT_HEAD, motion=motion, tilt=tilt)


def timeline_of(text, head=None, from_pan=0.0, from_tilt=0.0, **kwargs):
    seq = load_sequence_text(textwrap.dedent(text), "seq.yaml")
    return plan_sequence(seq, head or head_with(), from_pan, from_tilt, **kwargs)


def sample_at(plan, t_s):
    index = int(round(t_s * plan.rate_hz))
    assert abs(plan.t_s[index] - t_s) < 1e-9
    return index


def test_constant_speed_moves_waits_and_relative_moves():
    timeline = timeline_of("""\
    speed: 45
    accel: .inf
    steps:
      - move: {pan: 60, tilt: 0}      # approach, capped at 30 deg/s: 60 / 30 = 2 s
      - move: {pan: -30, tilt: 0}     # 90 deg at 45 deg/s: exactly 2 s
      - wait: 1.5
      - move: {by: {pan: 45}}         # from -30 to 15: 1 s
    """)
    steps = timeline.steps
    assert [s.kind for s in steps] == ["move", "move", "wait", "move"]
    assert [s.duration_s for s in steps] == pytest.approx([2.0, 2.0, 1.5, 1.0], abs=1e-9)
    assert [s.start_s for s in steps] == pytest.approx([0.0, 2.0, 4.0, 5.5], abs=1e-9)
    ends = np.array([(s.to_pan_deg, s.to_tilt_deg) for s in steps])
    np.testing.assert_allclose(ends, [(60, 0), (-30, 0), (-30, 0), (15, 0)], atol=1e-9)
    plan = timeline.plan
    assert plan.duration_s == pytest.approx(6.5, abs=1e-9)
    assert plan.n_samples == 651
    # constant speed in the middle of move 2: pan(t) = 60 - 45 (t - 2)
    assert plan.pan_deg[sample_at(plan, 3.0)] == pytest.approx(15.0, abs=1e-6)
    # the wait holds
    wait = slice(sample_at(plan, 4.0), sample_at(plan, 5.5) + 1)
    assert np.all(plan.pan_deg[wait] == pytest.approx(-30.0, abs=1e-9))
    assert timeline.n_moves == 3 and timeline.n_waits == 1
    assert plan.peak_pan_speed_dps == pytest.approx(45.0, rel=1e-6)
    assert plan.peak_tilt_speed_dps == pytest.approx(0.0, abs=1e-9)


def test_step_index_of_every_sample():
    timeline = timeline_of("""\
    speed: 45
    accel: .inf
    steps:
      - move: {pan: 60, tilt: 0}
      - move: {pan: -30, tilt: 0}
      - wait: 1.5
      - move: {by: {pan: 45}}
    """)
    plan = timeline.plan
    step = plan.step
    assert len(step) == plan.n_samples
    # a sample belongs to the step that is running: (start, end] of each step, sample 0 to step 0
    for t_s, expected in ((0.0, 0), (1.99, 0), (2.01, 1), (4.0, 1), (4.01, 2), (5.5, 2), (5.51, 3), (6.5, 3)):
        assert step[sample_at(plan, t_s)] == expected, t_s
    assert list(plan_columns(plan)) == list(trace_columns(with_step=True))


def test_trapezoids_triangles_repeats_and_waits():
    timeline = timeline_of("""\
    speed: 45
    accel: 150
    steps:
      - move: {pan: 45, tilt: 0}       # approach at 30: 45/30 + 30/150 = 1.7 s
      - move: {pan: -45, tilt: 0}      # 90/45 + 45/150 = 2.3 s
      - wait: 0.5
      - repeat: 2
        steps:
          - move: {by: {pan: 36}}      # 36/45 + 45/150 = 1.1 s
          - wait: 0.25
      - move: {by: {pan: 6}}           # 6 < 45^2/150: triangle 2 sqrt(6/150) = 0.4 s
      - move: {by: {tilt: 30}}         # along the meridian, 2 s exactly
        duration: 2.0
    """)
    expected = [1.7, 2.3, 0.5, 1.1, 0.25, 1.1, 0.25, 0.4, 2.0]
    assert [s.duration_s for s in timeline.steps] == pytest.approx(expected, abs=1e-9)
    assert timeline.duration_s == pytest.approx(sum(expected), abs=1e-9)
    ends = np.array([(s.to_pan_deg, s.to_tilt_deg) for s in timeline.steps])
    np.testing.assert_allclose(ends, [(45, 0), (-45, 0), (-45, 0), (-9, 0), (-9, 0), (27, 0), (27, 0),
                                      (33, 0), (33, 30)], atol=1e-9)
    names = timeline.step_names
    assert names[3].endswith("(1/2)") and names[5].endswith("(2/2)") and "by pan +36" in names[3]
    # cruise of move 2 at exactly 45 deg/s, reached after 45/150 = 0.3 s of ramp
    plan = timeline.plan
    i = sample_at(plan, 1.7 + 1.0)
    assert (plan.pan_deg[i] - plan.pan_deg[i + 1]) * plan.rate_hz == pytest.approx(45.0, rel=1e-6)
    # the ramp: half way through the first 0.3 s of move 2 the pan has gone a t^2 / 2
    i = sample_at(plan, 1.7 + 0.15)
    assert 45.0 - plan.pan_deg[i] == pytest.approx(0.5 * 150 * 0.15 ** 2, abs=1e-6)


def test_per_step_and_top_level_overrides():
    timeline = timeline_of("""\
    speed: 10
    accel: .inf
    steps:
      - move: {pan: 0, tilt: 0}                  # zero-length approach
      - move: {pan: 90, tilt: 0}
        speed: 90                                # 1 s
      - move: {pan: 0, tilt: 0}                  # top-level 10 deg/s: 9 s
      - move: {pan: 0, tilt: 60}
        accel: 120                               # speed 10: 60/10 + 10/120 = 6.0833.. -> ticks
      - move: {pan: 0, tilt: 0}
        duration: 0.5
    """, head=head_with(accel_dps2=math.inf))
    durations = [s.duration_s for s in timeline.steps]
    assert durations[:3] == pytest.approx([0.0, 1.0, 9.0], abs=1e-9)
    assert durations[3] == pytest.approx(math.ceil((60 / 10 + 10 / 120) * 100 - 1e-9) / 100, abs=1e-9)
    assert durations[4] == pytest.approx(0.5, abs=1e-9)


def test_head_defaults_apply_without_top_level_values():
    head = head_with(approach_dps=1000.0, speed_dps=20.0, accel_dps2=math.inf)
    timeline = timeline_of("steps:\n  - move: {pan: 0, tilt: 40}\n", head=head)
    assert timeline.duration_s == pytest.approx(2.0, abs=1e-9)


def test_rate_sets_the_sample_spacing():
    timeline = timeline_of("rate: 50\nspeed: 30\naccel: .inf\nsteps:\n  - move: {pan: 30, tilt: 0}\n")
    assert timeline.rate_hz == 50 and timeline.plan.n_samples == 51
    assert np.diff(timeline.plan.t_s) == pytest.approx(np.full(50, 0.02))


def test_approach_is_capped_and_a_short_duration_stretched():
    text = "speed: 90\naccel: .inf\nsteps:\n  - move: {pan: 60, tilt: 0}\nEXTRA"
    assert timeline_of(text.replace("EXTRA", "")).duration_s == pytest.approx(2.0)        # 60 / 30
    assert timeline_of(text.replace("EXTRA", ""), approach=False).duration_s == pytest.approx(60 / 90, abs=0.01)
    stretched = timeline_of(text.replace("EXTRA", "    duration: 1.0\n"))
    assert stretched.duration_s == pytest.approx(2.0)
    kept = timeline_of(text.replace("EXTRA", "    duration: 3.0\n"))
    assert kept.duration_s == pytest.approx(3.0)
    # the approach starts from the given start pose, and only the first move is capped
    later = timeline_of("speed: 90\naccel: .inf\nsteps:\n  - move: {pan: 30, tilt: 0}\n"
                        "  - move: {pan: 120, tilt: 0}\n", from_pan=-30.0)
    assert [s.duration_s for s in later.steps] == pytest.approx([2.0, 1.0])
    assert later.plan.pan_deg[0] == pytest.approx(-30.0)


def test_quaternion_and_look_at_targets_end_where_the_geometry_says():
    timeline = timeline_of("""\
    speed: 45
    accel: .inf
    poses:
      sky:  {quat: [0.9239, 0, -0.3827, 0]}    # Ry(-45 deg): tilt +45
      door: {look_at: [2.0, 1.0, 0.5]}
    steps:
      - move: sky
      - move: door
    """, head=head_with(approach_dps=45.0))
    sky, door = timeline.steps
    assert (sky.to_pan_deg, sky.to_tilt_deg) == pytest.approx((0.0, 45.0), abs=0.01)
    assert sky.duration_s == pytest.approx(1.0, abs=0.011)   # 45 deg at 45 deg/s, to a tick
    assert door.to_pan_deg == pytest.approx(math.degrees(math.atan2(1.0, 2.0)), abs=1e-6)
    assert door.to_tilt_deg == pytest.approx(math.degrees(math.atan2(0.5, math.hypot(2.0, 1.0))), abs=1e-6)
    assert sky.name == "move sky" and door.name == "move door"


def test_loops_expand_or_plan_one_pass():
    twice = timeline_of("loop: 2\nspeed: 45\naccel: .inf\nsteps:\n  - move: {pan: 45, tilt: 0}\n"
                        "  - move: {pan: 0, tilt: 0}\n", head=head_with(approach_dps=45.0))
    assert [s.duration_s for s in twice.steps] == pytest.approx([1.0] * 4)
    assert twice.step_names[2].endswith("(2/2)")
    forever = timeline_of("loop: forever\nspeed: 45\naccel: .inf\nsteps:\n  - move: {pan: 45, tilt: 0}\n")
    assert forever.loop_forever and len(forever.steps) == 1


def test_issue_example_plans():
    from test_sequence_file import ISSUE_EXAMPLE

    timeline = timeline_of(ISSUE_EXAMPLE)
    assert len(timeline.steps) == 4 + 3 * 2
    assert timeline.n_moves == 9 and timeline.n_waits == 1
    relative = timeline.steps[2]
    assert (relative.to_pan_deg, relative.to_tilt_deg) == pytest.approx((10.0, 20.0))
    for door in timeline.steps[5::2]:
        assert door.duration_s == pytest.approx(2.0)


def locate(text, head=None, **kwargs) -> SequenceError:
    with pytest.raises(SequenceError) as info:
        timeline_of(text, head, **kwargs)
    return info.value


def test_joint_limit_errors_point_at_the_value():
    err = locate("poses:\n  far: {pan: 200, tilt: 0}\nsteps:\n  - wait: 1\n")
    assert (err.line, err.column) == (2, 14)
    assert "pose `far`: pan 200 deg is above the pan limit 180 deg" in err.reason
    err = locate("steps:\n  - move: {pan: 0, tilt: -95}\n")
    assert (err.line, err.column) == (2, 26) and "below the tilt limit -90 deg" in err.reason


def test_relative_moves_that_leave_the_limits():
    err = locate("steps:\n  - move: {by: {pan: 20}}\n", from_pan=170.0)
    assert (err.line, err.column) == (2, 11)
    assert "ends at 190 deg, above the pan limit 180 deg" in err.reason
    # inside a repeat: the fourth +50 from 0 ends at 200
    err = locate("steps:\n  - repeat: 5\n    steps:\n      - move: {by: {pan: 50}}\n")
    assert (err.line, err.column) == (4, 15) and "from pan 150 deg ends at 200 deg" in err.reason
    err = locate("poses:\n  up: {by: {tilt: 60}}\nsteps:\n  - move: up\n  - move: up\n")
    assert (err.line, err.column) == (5, 11) and "pose `up`, defined at line 2" in err.reason


def test_unreachable_targets_and_impossible_durations_are_located():
    narrow = head_with(tilt_limits=(-30.0, 60.0))
    err = locate("steps:\n  - move: {look_at: [1, 0, -2]}\n", head=narrow)
    assert (err.line, err.column) == (2, 11) and "tilt" in err.reason
    err = locate("poses:\n  down: {quat: [0.9239, 0, 0.3827, 0]}\nsteps:\n  - move: down\n", head=narrow)
    assert (err.line, err.column) == (4, 11) and "pose `down`" in err.reason
    err = locate("steps:\n  - move: {pan: 0, tilt: 0}\n  - move: {pan: 170, tilt: 0}\n    duration: 0.1\n")
    assert (err.line, err.column) == (3, 11)
    err = locate("accel: .inf\njerk: 500\nsteps:\n  - move: {pan: 10, tilt: 0}\n")
    assert (err.line, err.column) == (4, 11) and "jerk" in err.reason


def test_runaway_sizes_are_refused_before_planning():
    err = locate("steps:\n  - repeat: 1000\n    steps:\n      - repeat: 1000\n        steps: [{wait: 1}]\n")
    assert "expands to 1000000 steps" in err.reason and (err.line, err.column) == (2, 13)
    err = locate("steps:\n  - wait: 10000\n  - wait: 10000\n")
    assert (err.line, err.column) == (3, 11) and "longer than 4 h" in err.reason
    err = locate("steps:\n  - wait: 20000\n")
    assert (err.line, err.column) == (2, 11) and "at most 14400 s" in err.reason


def test_a_custom_joint_config_is_respected():
    pan = JointConfig(name="pan", servo_id=1, min_deg=-90.0, max_deg=90.0)
    head = dataclasses.replace(head_with(), pan=pan)
    err = locate("steps:\n  - move: {pan: 100, tilt: 0}\n", head=head)
    assert "above the pan limit 90 deg" in err.reason


def test_repeated_closed_pattern_expands_with_its_own_step_indices():
    # pattern 0 -> 45 -> 0 at 45 deg/s: 1 s each; the repeats reuse plans but keep their indices
    timeline = timeline_of("""\
    speed: 45
    accel: .inf
    steps:
      - repeat: 3
        steps:
          - move: {pan: 45, tilt: 0}
          - wait: 0.5
          - move: {pan: 0, tilt: 0}
    """, head=head_with(approach_dps=45.0))
    assert [s.duration_s for s in timeline.steps] == pytest.approx([1.0, 0.5, 1.0] * 3)
    assert [s.start_s for s in timeline.steps] == pytest.approx([0, 1, 1.5, 2.5, 3.5, 4, 5, 6, 6.5])
    plan = timeline.plan
    assert plan.duration_s == pytest.approx(7.5)
    assert plan.step[sample_at(plan, 6.0)] == 6 and plan.step[sample_at(plan, 6.01)] == 7
    assert plan.pan_deg[sample_at(plan, 5.5)] == pytest.approx(22.5)   # half way through move 7
    assert np.unique(plan.step).tolist() == list(range(9))


@pytest.mark.slow      # over a second of CPU: `make test` runs it, `make test-fast` does not
def test_absurdly_slow_moves_are_refused_before_planning():
    err = locate("steps:\n  - move: {pan: 0, tilt: 0}\n  - move: {pan: 170, tilt: 0}\n    speed: 0.01\n")
    assert (err.line, err.column) == (4, 12) and "at least 0.1 deg/s" in err.reason
    # 170 deg at 0.1 deg/s is 1700 s; eight fit in 4 h (13600 s), the ninth (line 7 again) does not
    err = locate("speed: 0.1\naccel: .inf\nsteps:\n  - move: {pan: 0, tilt: 0}\n  - repeat: 6\n    steps:\n"
                 "      - move: {pan: 170, tilt: 0}\n      - move: {pan: 0, tilt: 0}\n")
    assert (err.line, err.column) == (7, 15) and "longer than 4 h" in err.reason
    err = locate("steps:\n  - move: {pan: 10, tilt: 0}\n    duration: 1e9\n")
    assert (err.line, err.column) == (3, 15) and "at most 14400 s" in err.reason


def test_a_reversal_at_a_seam_rests_one_tick_to_keep_the_joint_acceleration_limit():
    # Each move ends (and starts) with a step of about a dt^2 / 2; joined back to back a reversal
    # changes the step by twice that in one tick. With ramps near the joint's limit (here the joint
    # allows 784 deg/s^2 and the moves ramp at up to that), the seam would need ~2x: one rest tick fixes it.
    pan = JointConfig("pan", 1, min_deg=-40, max_deg=40, max_velocity_dps=40, max_accel_dps2=784)
    tilt = JointConfig("tilt", 2, min_deg=-90, max_deg=90, max_velocity_dps=40, max_accel_dps2=150)
    head = dataclasses.replace(DEFAULT_HEAD, pan=pan, tilt=tilt,
                               motion=dataclasses.replace(DEFAULT_HEAD.motion, speed_dps=40, approach_speed_dps=30))
    timeline = timeline_of("accel: 1382.0\nrate: 50.0\nsteps:\n  - move: {pan: 40.0, tilt: 2.0}\n"
                           "  - move: {pan: 0.0, tilt: 0.0}\n", head=head, from_pan=1.0, from_tilt=2.0)
    plan = timeline.plan
    for joint, angles in ((pan, plan.pan_deg), (tilt, plan.tilt_deg)):
        # as the servo sees it: at rest before and after
        padded = np.concatenate([[angles[0]], angles, [angles[-1]]])
        accel = np.abs(np.diff(padded, 2)) * plan.rate_hz ** 2
        assert accel.max() <= joint.max_accel_dps2 * (1 + 1e-6), joint.name
    first, second = timeline.steps
    seam = sample_at(plan, second.start_s)
    assert plan.pan_deg[seam] == plan.pan_deg[seam + 1] == pytest.approx(40.0)   # the rest tick
    assert plan.step[seam + 1] == 1                                               # belongs to the move after
    assert second.start_s == pytest.approx(first.duration_s)
    assert plan.duration_s == pytest.approx(first.duration_s + second.duration_s)


def test_same_direction_seams_join_without_a_rest_tick():
    timeline = timeline_of("speed: 45\naccel: 700\nsteps:\n  - move: {pan: 30, tilt: 0}\n"
                           "  - move: {pan: 60, tilt: 0}\n", head=head_with(approach_dps=45.0))
    a, b = timeline.steps
    # 30/45 + 45/700 each (to whole ticks), back to back
    expected = math.ceil((30 / 45 + 45 / 700) * 100 - 1e-9) / 100
    assert (a.duration_s, b.duration_s) == pytest.approx((expected, expected), abs=1e-9)
    assert timeline.plan.n_samples == round(2 * expected * 100) + 1


@pytest.mark.parametrize("steps, spins", [
    ("  - wait: 0\n", True),
    ("  - move: {pan: 20, tilt: 0}\n", True),                             # later passes start there
    ("  - move: {pan: 20, tilt: 0}\n  - move: {pan: 20, tilt: 0}\n", True),     # the same pose twice
    ("  - move: {pan: 20, tilt: 0}\n  - move: {pan: -20, tilt: 0}\n", False),
    ("  - move: {pan: 20, tilt: 0}\n  - wait: 0.5\n", False),
    ("  - wait: 0.001\n", False),                                           # one tick: slow, not a spin
])
def test_a_forever_loop_must_take_time_per_pass(steps, spins):
    text = "loop: forever\nsteps:\n" + steps
    seq = load_sequence_text(text, "seq.yaml")
    timeline = plan_sequence(seq, DEFAULT_HEAD)
    if not spins:
        check_forever_loop(seq, DEFAULT_HEAD, timeline)
        return
    with pytest.raises(SequenceError, match="takes no time") as info:
        check_forever_loop(seq, DEFAULT_HEAD, timeline)
    assert (info.value.line, info.value.column) == (1, len("loop: ") + 1)


def test_an_infinite_accel_turns_off_a_jerk_inherited_from_a_broader_level():
    # config jerk and a top-level jerk shape finite ramps; a step asking for `accel: .inf` gets the
    # velocity step it asks for (distance / speed), the next step the S-curve again
    timeline = timeline_of("""\
    jerk: 2000
    speed: 40
    steps:
      - move: {pan: 0, tilt: 0}
      - move: {pan: 60, tilt: 0}
        accel: .inf                            # 60 / 40 = 1.5 s exactly
      - move: {pan: 0, tilt: 0}                # accel 180, jerk 2000: longer than 1.5 s
    """, head=head_with(jerk_dps3=500.0))
    durations = [s.duration_s for s in timeline.steps]
    assert durations[1] == pytest.approx(1.5, abs=1e-9)
    assert durations[2] > 1.5 + 40 / 180


def test_a_jerk_beside_an_infinite_accel_in_one_step_is_refused_there():
    with pytest.raises(SequenceError, match=r"seq\.yaml:2:.*jerk limit needs a finite accel"):
        timeline_of("""\
        steps:
          - move: {pan: 10, tilt: 0}
            accel: .inf
            jerk: 100
        """)
