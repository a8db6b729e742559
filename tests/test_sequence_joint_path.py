"""`path: joint` in sequence files: read, defaulted like speed / accel / jerk, planned as the straight
joint-space line, mixed with great-circle steps, and the shipped survey raster keeps every row's tilt.

References computed here: trapezoid durations T = D / v + v / a of the faster joint (joint steps) or
of the boresight's great-circle angle (great-circle steps), rounded up to a control tick; the
great circle through (pan +-60, tilt 30) peaks at atan(tan 30 / cos 60) = 49.1 deg mid-row.
"""
import math
import textwrap
from importlib.resources import files as package_files

import numpy as np
import pytest
from closed_forms import trapezoid_s

from pantilt.controller.cli.app import main
from pantilt.controller.geometry import kinematics as kin
from pantilt.controller.sequence.reader import load_sequence, load_sequence_text
from pantilt.controller.sequence.timeline import plan_sequence
from pantilt.controller.settings.model import DEFAULT_HEAD

SURVEY = str(package_files("pantilt.config") / "sequences" / "survey.yaml")
DOCS_EXAMPLE = """\
path: joint
speed: 20
accel: 80
steps:
  - move: {pan: 60, tilt: 30}
  - move: {by: {pan: -120}}
  - move: {pan: 0, tilt: 60}
    path: great-circle
"""


def ticks_s(duration_s, rate_hz):
    """`duration_s` rounded up to whole control ticks."""
    return math.ceil(duration_s * rate_hz - 1e-6) / rate_hz


def arc_deg(a, b):
    return math.degrees(math.acos(float(np.clip(kin.boresight(*a) @ kin.boresight(*b), -1.0, 1.0))))


def samples_of(timeline, index):
    plan = timeline.plan
    chosen = plan.step == index
    return plan.pan_deg[chosen], plan.tilt_deg[chosen]


def test_path_is_read_per_step_and_at_the_top_level():
    seq = load_sequence_text(DOCS_EXAMPLE, "seq.yaml")
    assert seq.path_kind == "joint"
    assert [step.path_kind for step in seq.steps] == [None, None, "great-circle"]
    assert load_sequence_text("steps:\n  - move: {pan: 1, tilt: 1}\n").path_kind is None


def test_a_sequence_mixing_joint_and_great_circle_steps_plans_and_joins_them():
    rate_hz = 100.0
    timeline = plan_sequence(load_sequence_text(DOCS_EXAMPLE, "seq.yaml"), DEFAULT_HEAD, 60.0, 30.0)
    first, row, climb = timeline.steps
    assert [s.path_kind for s in timeline.steps] == ["joint", "joint", "great-circle"]
    # the first move goes nowhere; the row is pan alone at tilt 30
    assert first.duration_s == 0.0
    pan, tilt = samples_of(timeline, 1)      # joined: its first sample is the previous step's last
    assert np.all(tilt == 30.0) and np.all(np.diff(pan) < 0.0) and pan[-1] == -60.0
    assert row.duration_s == pytest.approx(ticks_s(trapezoid_s(120.0, 20.0, 80.0), rate_hz), abs=1e-9)
    # the great-circle step: the boresight's arc at 20 deg/s, on the great circle
    angle = arc_deg((-60.0, 30.0), (0.0, 60.0))
    assert climb.duration_s == pytest.approx(ticks_s(trapezoid_s(angle, 20.0, 80.0), rate_hz), abs=1e-9)
    pan, tilt = samples_of(timeline, 2)
    normal = np.cross(kin.boresight(-60.0, 30.0), kin.boresight(0.0, 60.0))
    assert np.abs(kin.boresight(pan, tilt) @ (normal / np.linalg.norm(normal))).max() < 1e-9
    off_line = (pan + 60.0) * 30.0 - (tilt - 30.0) * 60.0          # a joint line would make this 0
    assert np.abs(off_line).max() > 100.0
    # joined back to back: one time axis, each step starting where the previous one ended
    plan = timeline.plan
    assert plan.duration_s == pytest.approx(row.duration_s + climb.duration_s, abs=1e-9)
    np.testing.assert_allclose(np.diff(plan.t_s), 1.0 / rate_hz, atol=1e-9)
    assert np.abs(np.diff(plan.pan_deg)).max() <= DEFAULT_HEAD.pan.max_velocity_dps / rate_hz
    assert (plan.pan_deg[-1], plan.tilt_deg[-1]) == (0.0, 60.0)
    assert climb.start_s == pytest.approx(row.start_s + row.duration_s)


def test_the_same_row_without_path_joint_bows_up():
    seq = load_sequence_text("speed: 20\naccel: 80\nsteps:\n  - move: {by: {pan: -120}}\n", "seq.yaml")
    timeline = plan_sequence(seq, DEFAULT_HEAD, 60.0, 30.0, approach=False)
    peak = math.degrees(math.atan(math.tan(math.radians(30.0)) / math.cos(math.radians(60.0))))
    assert timeline.plan.tilt_deg.max() == pytest.approx(peak, abs=0.01)
    assert timeline.steps[0].path_kind == "great-circle"


def test_the_survey_rows_keep_their_tilt_and_take_the_trapezoid_of_their_pan():
    seq = load_sequence(SURVEY)
    timeline = plan_sequence(seq, DEFAULT_HEAD, 0.0, 0.0)
    rows = [s for s in timeline.steps if s.name.startswith(("row ", "last row"))]
    assert len(rows) == 5
    assert sorted(s.from_tilt_deg for s in rows) == [-10.0, 0.0, 10.0, 20.0, 30.0]
    for row in rows:
        pan, tilt = samples_of(timeline, row.index)
        assert np.all(tilt == row.from_tilt_deg), row.name
        assert abs(pan[-1] - row.from_pan_deg) == 120.0 and row.to_tilt_deg == row.from_tilt_deg
        assert row.duration_s == pytest.approx(ticks_s(trapezoid_s(120.0, 20.0, 80.0), timeline.rate_hz))
    step_ups = [s for s in timeline.steps if s.name.startswith("step up")]
    assert len(step_ups) == 4                                            # one between each pair of rows
    for step in step_ups:
        pan, _ = samples_of(timeline, step.index)
        assert np.all(pan == step.from_pan_deg)                          # tilt alone between rows
        assert step.to_tilt_deg - step.from_tilt_deg == pytest.approx(10.0)


def test_dry_run_marks_joint_space_steps_only(tmp_path, capsys):
    seq = tmp_path / "mixed.yaml"
    seq.write_text(textwrap.dedent(DOCS_EXAMPLE))
    assert main(["run", str(seq), "--dry-run", "--from-pan", "60", "--from-tilt", "30"]) == 0
    lines = [line for line in capsys.readouterr().out.splitlines() if "-> pan" in line]
    assert [line.endswith("(joint-space line)") for line in lines] == [True, True, False]


def test_least_duration_guard_does_not_refuse_a_joint_move_that_fits():
    # a 4 h budget check runs before planning: its bound must hold for joint moves too
    # (the diagonal (40, 40) joint move takes 40 s at 1 deg/s of the faster joint: it fits in the
    # 42 s left, though its great-circle arc is 54 deg)
    text = ("path: joint\nspeed: 1\naccel: .inf\nrate: 1\n"
            "steps:\n  - wait: 14358\n  - move: {pan: 40, tilt: 40}\n")
    timeline = plan_sequence(load_sequence_text(text, "seq.yaml"), DEFAULT_HEAD, 0.0, 0.0)
    assert timeline.duration_s == pytest.approx(14358.0 + 40.0, abs=1e-6)
