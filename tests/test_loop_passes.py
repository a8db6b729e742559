"""Loops: every pass a loop can reach is checked before anything moves, a refusal at any moment
still ends the trace with its `# stop:` line, and a later pass continues from the commanded pose
(no jump at the seams between passes)."""
from __future__ import annotations

import dataclasses
import re
import subprocess
import sys
import textwrap

import numpy as np
import pytest
from cli_run import interrupt_when

from pantilt.controller.cli import app as cli
from pantilt.controller.errors import SequenceError, UsageError
from pantilt.controller.runtime.trace import read_trace
from pantilt.controller.sequence.reader import load_sequence_text
from pantilt.controller.sequence.timeline import check_forever_loop, plan_sequence
from pantilt.controller.settings.model import DEFAULT_HEAD, JointConfig

CLI = [sys.executable, "-m", "pantilt.controller"]


def write(tmp_path, text, name="seq.yaml"):
    path = tmp_path / name
    path.write_text(textwrap.dedent(text))
    return str(path)


def check(text, from_pan=0.0, from_tilt=0.0):
    seq = load_sequence_text(textwrap.dedent(text), "seq.yaml")
    return check_forever_loop(seq, DEFAULT_HEAD, plan_sequence(seq, DEFAULT_HEAD, from_pan, from_tilt))


def needs_bus():
    pytest.importorskip("pantilt.drivers.head_bus")
    pytest.importorskip("pantilt.controller.runtime.session")


# -- which passes a forever loop reaches ---------------------------------------------------------

@pytest.mark.parametrize("steps, adds, passes", [
    ("  - move: {by: {pan: 40}}\n  - wait: 0.1\n", "pan +40 deg", 10),           # the example
    ("  - repeat: 3\n    steps:\n      - move: {by: {tilt: -7}}\n", "tilt -21 deg", 9),
    ("  - move: {by: {pan: 30, tilt: 5}}\n  - move: {by: {pan: -30}}\n", "tilt +5 deg", 37),
])
def test_relative_passes_that_drift_are_refused_at_loop(steps, adds, passes):
    with pytest.raises(SequenceError) as info:
        check("loop: forever\nsteps:\n" + steps)
    err = info.value
    assert (err.line, err.column) == (1, len("loop: ") + 1)
    assert f"add up to {adds} a pass" in err.reason
    # pan range 360, tilt range 180: from the worst start the far limit is passed on this pass
    assert f"within {passes} passes" in err.reason
    # whatever the start: the refusal does not depend on it
    with pytest.raises(SequenceError, match=re.escape(f"add up to {adds} a pass")):
        check("loop: forever\nsteps:\n" + steps, from_pan=-170.0, from_tilt=80.0)


def test_relative_passes_that_add_up_to_nothing_run_forever():
    # 0.1 + 0.2 - 0.3 is not 0 in floats: rounding is no drift
    passes = check("loop: forever\nsteps:\n  - move: {by: {pan: 0.1}}\n  - move: {by: {pan: 0.2}}\n"
                   "  - move: {by: {pan: -0.3}}\n  - wait: 0.2\n", from_pan=12.0)
    assert len(passes.starts) == 1 and passes.starts[0] == pytest.approx((12.0, 0.0), abs=1e-9)
    start = passes.starts[0]
    assert passes.start_near(start[0] + 5e-10, start[1]) == start        # runs from the checked start


def test_a_later_pass_that_leaves_the_limits_is_refused_naming_its_pass():
    # pass 1 from 0: +100 -> 100, then pan 50, +100 -> 150; pass 2 from 150: +100 -> 250
    text = ("loop: forever\nsteps:\n  - move: {by: {pan: 100}}\n  - move: {pan: 50, tilt: 0}\n"
            "  - move: {by: {pan: 100}}\n")
    with pytest.raises(SequenceError) as info:
        check(text)
    err = info.value
    assert (err.line, err.column) == (3, 11)
    assert "ends at 250 deg" in err.reason
    assert "on pass 2 of loop: forever, which starts at pan 150 deg, tilt 0 deg" in err.reason


def test_passes_that_settle_into_a_cycle_are_all_checked(tmp_path, capsys):
    # pass 1 ends at pan 60; every later pass starts there: one start to check
    text = ("loop: forever\nsteps:\n  - move: {by: {pan: -20}}\n  - move: {pan: 40, tilt: 10}\n"
            "  - move: {by: {pan: 20, tilt: -10}}\n")
    assert check(text, from_pan=-150.0).starts == ((60.0, 0.0),)
    assert cli.main(["run", write(tmp_path, text), "--dry-run", "--from-pan", "-150"]) == 0
    assert "each later pass (checked) from pan 60 deg, tilt 0 deg" in capsys.readouterr().out


@pytest.mark.slow
def test_a_forever_loop_that_drifts_is_refused_in_the_dry_run_and_before_the_bus_opens(tmp_path, capsys):
    seq = write(tmp_path, "loop: forever\nsteps:\n  - move: {by: {pan: 40}}\n  - wait: 0.1\n")
    assert cli.main(["run", seq, "--dry-run"]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"pantilt run: error: {seq}:1:7: loop: forever repeats relative moves")
    assert len(err.strip().splitlines()) == 1
    needs_bus()
    trace = tmp_path / "t.csv"
    result = subprocess.run([*CLI, "run", seq, "--sim", "--trace", str(trace)], capture_output=True, text=True,
                            timeout=60)
    assert result.returncode == 2, result.stderr
    assert f"{seq}:1:7: loop: forever" in result.stderr and "Traceback" not in result.stderr
    assert not trace.exists()          # refused before the trace and the bus were opened


@pytest.mark.slow
def test_loop_n_that_drifts_out_is_refused_on_its_run_before_anything_moves(tmp_path, capsys):
    seq = write(tmp_path, "loop: 6\nsteps:\n  - move: {by: {pan: 40}}\n")
    assert cli.main(["run", seq, "--dry-run"]) == 2
    err = capsys.readouterr().err
    assert f"{seq}:3:11: relative move by pan +40 deg from pan 160 deg ends at 200 deg" in err
    assert "on run 5/6 of this step" in err
    needs_bus()
    trace = tmp_path / "t.csv"
    # from the read-back start (0 on the emulator): refused there, and the trace says so
    result = subprocess.run([*CLI, "run", seq, "--sim", "--trace", str(trace)], capture_output=True, text=True,
                            timeout=60)
    assert result.returncode == 2, result.stderr
    assert "on run 5/6 of this step" in result.stderr and "Traceback" not in result.stderr
    columns, comments = read_trace(str(trace))
    assert columns["t"].size == 0
    assert comments[-1].startswith("stop: refused:") and comments[-1].endswith("ticks_sent=0")


@pytest.mark.slow
def test_a_later_pass_refused_on_the_bus_is_refused_before_the_first_pass_moves(tmp_path):
    # pre-bus checks start at pan 0, where the first move is start-dependent; from the read-back it is
    # checked again with every later pass, still before anything moves
    needs_bus()
    seq = write(tmp_path, "loop: forever\nsteps:\n  - move: {by: {pan: 100}}\n  - move: {pan: 50, tilt: 0}\n"
                          "  - move: {by: {pan: 100}}\n")
    trace = tmp_path / "t.csv"
    result = subprocess.run([*CLI, "run", seq, "--sim", "--trace", str(trace)], capture_output=True, text=True,
                            timeout=60)
    assert result.returncode == 2, result.stderr
    assert "on pass 2 of loop: forever" in result.stderr
    columns, comments = read_trace(str(trace))
    assert columns["t"].size == 0 and comments[-1].startswith("stop: refused:")


def test_a_refusal_between_passes_ends_the_trace_with_a_stop_line(tmp_path, virtual_sim):
    # whatever refuses the next pass (here a builder that does so on purpose), the trace's last line
    # says why, with the counters of the passes that ran
    needs_bus()
    from pantilt.controller.cli.bus_run import execute_timeline
    from pantilt.controller.motion.planner import plan_move
    from pantilt.controller.motion.targets import JointTarget

    head = DEFAULT_HEAD.with_bus(port="sim")        # on virtual time (the fixture)
    calls = []

    def build(from_pan_deg, from_tilt_deg):
        calls.append((from_pan_deg, from_tilt_deg))
        if len(calls) == 2:
            raise UsageError("the next pass cannot be planned")
        return plan_move(head, from_pan_deg, from_tilt_deg, JointTarget(5.0, 0.0), speed_dps=90.0,
                         accel_dps2=720.0, rate_hz=100.0)

    trace = tmp_path / "t.csv"
    with pytest.raises(UsageError, match="next pass"):
        execute_timeline(head, build, trace_path=str(trace), step_names=["move"], passes=None)
    columns, comments = read_trace(str(trace))
    assert columns["t"].size > 0
    assert comments[-1].startswith("stop: refused: the next pass cannot be planned; ticks_sent=")
    assert calls[1] == (5.0, 0.0)      # the second pass was planned from the commanded end


# -- seams between passes ------------------------------------------------------------------------

def test_a_later_pass_is_joined_to_the_last_within_the_acceleration_limit():
    # A pass ends with a slow pan-only move into pan 40 and the next sets off back at once, ramping
    # near the joint's limit: back to back that reversal is ~1080 deg/s^2 in one tick, over the 784
    # allowed; joined as steps are (a tick at rest in between) both ends keep within it.
    pan = JointConfig("pan", 1, min_deg=-40, max_deg=40, max_velocity_dps=40, max_accel_dps2=784)
    tilt = JointConfig("tilt", 2, min_deg=-90, max_deg=90, max_velocity_dps=40, max_accel_dps2=150)
    head = dataclasses.replace(DEFAULT_HEAD, pan=pan, tilt=tilt,
                               motion=dataclasses.replace(DEFAULT_HEAD.motion, speed_dps=40, approach_speed_dps=30))
    seq = load_sequence_text("loop: forever\naccel: 1382.0\nrate: 50.0\nsteps:\n  - move: {pan: 0.0, tilt: 0.0}\n"
                             "  - move: {pan: 1.0, tilt: 2.0}\n  - move: {pan: 40.0, tilt: 2.0}\n    speed: 30\n",
                             "seq.yaml")
    first = plan_sequence(seq, head, 40.0, 2.0)
    later = plan_sequence(seq, head, 40.0, 2.0, approach=False, after=first.plan)
    alone = plan_sequence(seq, head, 40.0, 2.0, approach=False)            # as if not joined

    def seam_accel(next_pass):
        stream = np.concatenate([first.plan.pan_deg, next_pass.plan.pan_deg[1:]])
        return np.abs(np.diff(stream, 2)).max() * first.rate_hz ** 2

    assert seam_accel(alone) > 1.2 * pan.max_accel_dps2                    # the case exists
    assert seam_accel(later) <= pan.max_accel_dps2 * (1 + 1e-6)
    assert later.plan.pan_deg[1] == later.plan.pan_deg[0] == 40.0          # the rest tick
    assert later.duration_s == pytest.approx(alone.duration_s + 1.0 / first.rate_hz)


@pytest.mark.slow
def test_passes_continue_from_the_commanded_pose_without_a_jump(tmp_path):
    """On the embedded emulator with a trace: the commanded columns never step by more than the
    planned per-tick motion; at each seam (a pass starting again) the first step is one tick of the
    acceleration ramp from rest, 0.5 accel dt^2, not a jump to the read-back position."""
    needs_bus()
    speed_dps, accel_dps2, rate_hz = 60.0, 240.0, 100.0
    # 5.06 deg is 57.57 encoder ticks: a settled servo reads back ~0.04 deg away from it
    seq = write(tmp_path, f"""\
    loop: forever
    speed: {speed_dps}
    accel: {accel_dps2}
    steps:
      - move: {{pan: -5.06, tilt: 0}}
      - move: {{pan: 5.06, tilt: 0}}
    """)
    trace = tmp_path / "run.csv"
    done = interrupt_when(["run", seq, "--sim", "--trace", trace], lambda: trace.exists() and _seams(trace) >= 2,
                          deadline_s=120)
    assert done.returncode == 130, done.stderr
    columns, _ = read_trace(str(trace))
    running = columns["step"] >= 0                       # not the deceleration after Ctrl-C
    pan = columns["pan_cmd"][running]
    steps = columns["step"][running]
    seams = np.flatnonzero((steps[1:] == 0) & (steps[:-1] == 1)) + 1
    assert seams.size >= 2, seams
    dt = 1.0 / rate_hz
    step_deg = np.abs(np.diff(pan))
    assert step_deg.max() <= speed_dps * dt * (1 + 1e-6), step_deg.max()
    ramp_deg = 0.5 * accel_dps2 * dt ** 2
    for seam in seams:
        assert pan[seam - 1] == pytest.approx(5.06, abs=1e-6)            # the pass ended where commanded
        assert abs(pan[seam] - pan[seam - 1]) <= ramp_deg + 1e-6, (seam, pan[seam - 3:seam + 3])
    np.testing.assert_array_equal(columns["tilt_cmd"][running], 0.0)


def _seams(trace) -> int:
    try:
        columns, _ = read_trace(str(trace))
    except (IndexError, ValueError):     # a row being written
        return 0
    steps = columns.get("step", np.zeros(0))
    return int(np.count_nonzero((steps[1:] == 0) & (steps[:-1] == 1)))
