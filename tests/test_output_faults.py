"""A trace that stops taking rows mid-move, and a stop signal before the bus opens, at the level
of the control loop and the session (the CLI's side: test_cli_outputs_and_signals.py)."""
from __future__ import annotations

import errno
import os
import signal

import numpy as np
import pytest
from test_control_loop import FakeClock, ScriptedBus, make_plan

from pantilt.controller.cli import bus_run as session
from pantilt.controller.errors import MotionInterrupted, OutputError
from pantilt.controller.motion.targets import JointTarget
from pantilt.controller.runtime.control_loop import ControlLoop
from pantilt.controller.runtime.trace import TraceWriter, read_trace, trace_columns
from pantilt.controller.settings.model import DEFAULT_HEAD
from pantilt.drivers.head_bus import HeadBus


class FailingFile:
    """A file that takes `room` characters, then fails as a full disk does."""

    def __init__(self, room: int):
        self.room, self.text = room, []

    def write(self, text):
        if len(text) > self.room:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        self.room -= len(text)
        self.text.append(text)
        return len(text)

    def flush(self):
        pass

    def close(self):
        pass


def failing_trace(tmp_path, room):
    trace = TraceWriter(str(tmp_path / "t.csv"), trace_columns(with_measured=True))
    trace._file.close()               # no public way to swap the file: the fault is injected under it
    trace._file = FailingFile(room)   # `room` for rows after the header
    return trace


def test_a_trace_that_fails_mid_move_decelerates_within_the_limits_then_raises(tmp_path):
    clock = FakeClock()
    bus = ScriptedBus(clock)
    plan = make_plan(pan_deg=80.0, tilt_deg=0.0, speed=45.0, accel=180.0)
    loop = ControlLoop(DEFAULT_HEAD, bus, trace=failing_trace(tmp_path, room=6000),
                       sleep=clock.sleep, clock=clock.clock)
    with pytest.raises(OutputError) as info:
        loop.run(plan)
    assert str(info.value).startswith(f"cannot write the trace {tmp_path / 't.csv'}: No space left on device; "
                                      "the head decelerated to a stop at pan ")
    pan = np.array([p for _, p, _ in bus.sent])
    rows_written = loop.trace.rows_written
    assert 10 < rows_written < plan.n_samples - 10              # it failed mid-move
    assert len(pan) > rows_written + 2                          # goals went on after the failure: a stop
    velocity = np.diff(pan) * plan.rate_hz
    accel = np.diff(velocity) * plan.rate_hz
    assert abs(velocity[-1]) <= DEFAULT_HEAD.pan.max_accel_dps2 / plan.rate_hz   # at rest the tick after
    assert np.all(np.abs(accel) <= DEFAULT_HEAD.pan.max_accel_dps2 + 1e-6)
    assert pan[-1] < 79.0                                       # stopped short, not run on to the end
    assert loop.result.stop_text.startswith("fault: cannot write the trace")


def test_a_trace_that_fails_on_its_summary_line_leaves_the_head_at_the_target_and_raises(tmp_path):
    clock = FakeClock()
    bus = ScriptedBus(clock)
    plan = make_plan(pan_deg=10.0, tilt_deg=0.0)
    full = TraceWriter(str(tmp_path / "full.csv"), trace_columns(with_measured=True))
    reference_clock = FakeClock()   # the same clock for sleeping and reading: the rows come one period apart
    ControlLoop(DEFAULT_HEAD, ScriptedBus(reference_clock), trace=full, sleep=reference_clock.sleep,
                clock=reference_clock.clock).run(plan)
    full.close()
    rows_size = os.path.getsize(tmp_path / "full.csv") - len(",".join(full.columns) + "\n")
    trace = failing_trace(tmp_path, room=rows_size - 20)      # every row fits, the summary does not
    loop = ControlLoop(DEFAULT_HEAD, bus, trace=trace, sleep=clock.sleep, clock=clock.clock)
    with pytest.raises(OutputError):
        loop.run(plan)
    assert trace.rows_written == plan.n_samples - 1
    assert bus.sent[-1][1] == pytest.approx(10.0)               # the last goal was the target's
    assert loop.result.settled


@pytest.mark.parametrize("signum", [signal.SIGHUP, signal.SIGQUIT, signal.SIGTERM])
def test_a_signal_before_the_bus_opens_leaves_it_unopened(monkeypatch, tmp_path, signum):
    opened = []
    original_init = TraceWriter.__init__

    def open_trace_then_signal(self, *args, **kwargs):
        original_init(self, *args, **kwargs)
        os.kill(os.getpid(), signum)          # between the trace opening and the bus opening

    monkeypatch.setattr(TraceWriter, "__init__", open_trace_then_signal)
    monkeypatch.setattr(HeadBus, "open", lambda self: opened.append(self))
    previous = signal.signal(signum, signal.SIG_DFL)    # the latch must take it, not this
    try:
        trace_path = str(tmp_path / "t.csv")
        with pytest.raises(MotionInterrupted) as info:
            session.execute_move(DEFAULT_HEAD, JointTarget(10.0, 0.0), speed_dps=45.0, accel_dps2=180.0,
                                 rate_hz=100.0, trace_path=trace_path)
    finally:
        signal.signal(signum, previous)
    name = signal.Signals(signum).name
    assert info.value.exit_code == 128 + signum
    assert str(info.value) == f"{name}: stopped before the bus was opened; nothing moved"
    assert opened == []
    data, comments = read_trace(trace_path)
    assert len(data["t"]) == 0 and comments[-1] == f"stop: stopped by {name}; ticks_sent=0"


def test_a_progress_display_that_fails_does_not_stop_the_move():
    """The terminal went away (an SSH session dropping): the display goes, the move is made."""
    clock = FakeClock()
    bus = ScriptedBus(clock)
    calls = []

    def vanished_terminal(tick):
        calls.append(tick)
        raise OSError(errno.EIO, os.strerror(errno.EIO))

    plan = make_plan(pan_deg=30.0, tilt_deg=5.0)
    loop = ControlLoop(DEFAULT_HEAD, bus, progress=vanished_terminal, sleep=clock.sleep, clock=clock.clock)
    result = loop.run(plan)
    assert result.settled and len(calls) == 1
    assert bus.sent[-1][1:] == pytest.approx((30.0, 5.0))
