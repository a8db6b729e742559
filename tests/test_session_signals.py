"""SIGINT / SIGTERM anywhere in a bus session (start-up, between passes, after arrival) are a clean
stop: exit policy applied, a `# stop:` line in the trace, MotionInterrupted (exit 130 / 143).

Each signal is sent by this process to itself at a chosen point (a hook), so the timing is exact.
A guard handler turns a signal that escapes the session into a test failure instead of killing
pytest.
"""
from __future__ import annotations

import dataclasses
import os
import re
import signal

import numpy as np
import pytest

from pantilt.controller.cli import app as cli
from pantilt.controller.cli.bus_run import execute_move, execute_timeline
from pantilt.controller.errors import MotionInterrupted
from pantilt.controller.motion.planner import plan_move
from pantilt.controller.motion.targets import JointTarget
from pantilt.controller.runtime import sim_factory
from pantilt.controller.runtime.trace import read_trace
from pantilt.controller.settings.model import DEFAULT_HEAD
from pantilt.drivers.head_bus import HeadBus

CENTRE_TICKS = 2048
TICKS_PER_DEG = 4096 / 360


class EscapedSignal(Exception):
    pass


@pytest.fixture(autouse=True)
def guard_signals():
    def escaped(signum, _frame):
        raise EscapedSignal(signal.Signals(signum).name)

    previous = {s: signal.signal(s, escaped) for s in (signal.SIGINT, signal.SIGTERM)}
    yield
    for s, handler in previous.items():
        signal.signal(s, handler)


@pytest.fixture
def sim():
    """One emulator on virtual time behind port `sim` for the whole test."""
    with sim_factory.virtual_sim(sim_factory.VirtualSim(shared=True)) as virtual:
        yield virtual.build(DEFAULT_HEAD)


def limp_on_exit(path):
    """DEFAULT_HEAD on `path`, both joints torque_off at exit: the exit policy can be seen."""
    return dataclasses.replace(DEFAULT_HEAD, bus=dataclasses.replace(DEFAULT_HEAD.bus, port=path),
                               pan=dataclasses.replace(DEFAULT_HEAD.pan, on_exit="torque_off"),
                               tilt=dataclasses.replace(DEFAULT_HEAD.tilt, on_exit="torque_off"))


def send_self(signum):
    os.kill(os.getpid(), signum)


def signal_during_start(monkeypatch, signum):
    original = HeadBus.start

    def start(self):
        send_self(signum)          # before any servo is configured
        original(self)

    monkeypatch.setattr(HeadBus, "start", start)


def summary_counts(comment):
    return {k: int(v) for k, v in re.findall(r"(\w+)=(\d+)", comment.split(";")[1])}


@pytest.mark.parametrize("signum, exit_code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_signal_during_start_up_stops_before_moving(sim, monkeypatch, tmp_path, signum, exit_code):
    signal_during_start(monkeypatch, signum)
    trace_path = str(tmp_path / "t.csv")
    head = limp_on_exit("sim")
    with pytest.raises(MotionInterrupted) as info:
        execute_move(head, JointTarget(40.0, 20.0), speed_dps=90.0, accel_dps2=360.0, rate_hz=100.0,
                     trace_path=trace_path)
    assert info.value.exit_code == exit_code
    assert str(info.value).startswith(f"{signal.Signals(signum).name}: stopped before moving")
    for servo in sim.servos:
        assert servo.read_register("Present Position") == CENTRE_TICKS      # nothing moved
        assert servo.read_register("Torque Enable") == 0                    # exit policy applied
    data, comments = read_trace(trace_path)
    assert len(data["t"]) == 0
    assert comments[-1].startswith(f"stop: stopped by {signal.Signals(signum).name}")
    assert summary_counts(comments[-1])["ticks_sent"] == 0


def test_signal_between_passes_stops_before_the_next_pass(sim, tmp_path):
    head = limp_on_exit("sim")
    targets = [20.0, -20.0]            # pass 1 goes to pan 20, pass 2 would go back to -20
    built = []

    def build(from_pan_deg, from_tilt_deg):
        target = JointTarget(targets[len(built) % 2], 0.0)
        built.append(target)
        return plan_move(head, from_pan_deg, from_tilt_deg, target, speed_dps=120.0,
                         accel_dps2=480.0, rate_hz=100.0)

    trace_path = str(tmp_path / "t.csv")
    with pytest.raises(MotionInterrupted) as info:
        execute_timeline(head, build, trace_path=trace_path, passes=None,
                         on_pass_done=lambda done: send_self(signal.SIGINT))
    assert info.value.exit_code == 130
    pan = sim.servo(1)
    assert pan.read_register("Present Position") == round(CENTRE_TICKS + 20 * TICKS_PER_DEG)
    assert pan.read_register("Torque Enable") == 0
    data, comments = read_trace(trace_path)
    assert np.all(data["pan_cmd"] >= -1e-6)        # no sample of pass 2 was sent
    assert data["pan_cmd"][-1] == pytest.approx(20.0, abs=0.01)
    assert comments[-1].startswith("stop: stopped by SIGINT")
    assert [c for c in comments if c.startswith("stop:")] == [comments[-1]]   # one summary
    assert len(built) == 2                         # pass 2 was planned, then stopped at once


def test_signal_after_arrival_still_exits_as_interrupted(sim, monkeypatch, tmp_path):
    original = HeadBus.apply_exit_policy

    def apply_exit_policy(self):
        send_self(signal.SIGTERM)
        original(self)

    monkeypatch.setattr(HeadBus, "apply_exit_policy", apply_exit_policy)
    trace_path = str(tmp_path / "t.csv")
    with pytest.raises(MotionInterrupted) as info:
        execute_move(limp_on_exit("sim"), JointTarget(5.0, 0.0), speed_dps=90.0,
                     accel_dps2=360.0, rate_hz=100.0, trace_path=trace_path)
    assert info.value.exit_code == 143
    assert "after the move had ended" in str(info.value)
    assert sim.servo(1).read_register("Torque Enable") == 0               # the policy was not cut short
    assert sim.servo(1).read_register("Present Position") == round(CENTRE_TICKS + 5 * TICKS_PER_DEG)
    _, comments = read_trace(trace_path)
    assert comments[-1].startswith("stop: done")                          # the move itself did end


def test_cli_signal_during_start_up_is_one_line_and_exit_143(sim, monkeypatch, capsys):
    signal_during_start(monkeypatch, signal.SIGTERM)
    code = cli.main(["move-to", "--port", "sim", "--pan", "10", "--tilt", "0"])
    out, err = capsys.readouterr()
    assert code == 143
    assert err.splitlines() == ["pantilt move-to: error: SIGTERM: stopped before moving at pan 0.0 deg, "
                                "tilt 0.0 deg"]
    assert "arrived" not in out


@pytest.mark.slow
def test_a_sighup_ignored_by_the_parent_is_left_ignored_as_nohup_asks(tmp_path):
    """`nohup pantilt ...`: the terminal going away (SIGHUP) does not stop the command; SIGTERM still does."""
    import subprocess
    import sys
    import time

    trace = tmp_path / "nohup.csv"

    def as_nohup():
        signal.signal(signal.SIGHUP, signal.SIG_IGN)
        signal.signal(signal.SIGINT, signal.SIG_DFL)

    child = subprocess.Popen([sys.executable, "-m", "pantilt.controller", "follow", "--sim", "--trace", str(trace)],
                             stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                             preexec_fn=as_nohup)
    try:
        child.stdin.write(b'{"jog": {"pan": 20}, "timeout": 60}\n')
        child.stdin.flush()
        deadline = time.monotonic() + 60
        while rows_written(trace) <= 20:
            assert time.monotonic() < deadline, "the follow session never started"
            time.sleep(0.05)
        child.send_signal(signal.SIGHUP)
        rows_then = rows_written(trace)
        while rows_written(trace) < rows_then + 30:   # still streaming after it
            assert child.poll() is None, child.stderr.read()
            assert time.monotonic() < deadline, "no ticks after SIGHUP"
            time.sleep(0.05)
        child.send_signal(signal.SIGTERM)
        assert child.wait(60) == 143
    finally:
        child.kill()
        child.wait()


def rows_written(trace) -> int:
    """Rows of a trace another process is writing (0 before its header is complete)."""
    text = trace.read_text() if trace.exists() else ""
    return max(0, sum(1 for line in text.splitlines() if line and not line.startswith("#")) - 1)
