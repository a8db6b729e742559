"""One engine (issue 23 item 1): planned moves and live sessions run the same loop, on virtual time.

Everything here runs on the virtual bus and clock (`virtual_sim`: port `sim` is a VirtualBus in
this process), so a 10 s live scenario costs only the CPU of its ticks and nothing depends on the
machine being idle. The references are independent of the loop: the emulated servos' registers,
the closed-form distance of a jog (rate x time), the joints' configured limits.
"""
from __future__ import annotations

import dataclasses
import re

import numpy as np
import pytest

from pantilt.controller import Head
from pantilt.controller.errors import MotionInterrupted, ServoTimeoutError, UsageError
from pantilt.controller.runtime import engine
from pantilt.controller.runtime.stop_token import StopReason
from pantilt.controller.runtime.trace import read_trace
from pantilt.controller.settings.model import DEFAULT_HEAD
from pantilt.sim.faults import FaultConfig, parse_fault_spec

RATE_HZ = DEFAULT_HEAD.motion.control_rate_hz
DT = 1.0 / RATE_HZ
ROUNDING_DPS2 = 4 * 0.5e-6 / DT ** 2    # a second difference of angles the trace keeps to 6 decimals


def servo_deg(virtual_sim, servo_id: int) -> float:
    """The servo's own Present Position, in joint degrees (the emulator's register: the reference)."""
    joint = DEFAULT_HEAD.pan if servo_id == DEFAULT_HEAD.pan.servo_id else DEFAULT_HEAD.tilt
    ticks = virtual_sim.bus.servo(servo_id).read_register("Present Position")
    return (ticks - joint.zero_offset_ticks) * 360.0 / 4096 * joint.direction


def assert_commands_within_limits(trace_path) -> None:
    columns, _ = read_trace(str(trace_path))
    for joint, name in ((DEFAULT_HEAD.pan, "pan_cmd"), (DEFAULT_HEAD.tilt, "tilt_cmd")):
        cmd = columns[name]
        assert cmd.min() >= joint.min_deg - 1e-9 and cmd.max() <= joint.max_deg + 1e-9
        sent_s = columns["t_sent"]
        speed_dps = np.abs(np.diff(cmd)) / np.diff(sent_s)
        assert speed_dps.max() <= joint.max_velocity_dps * (1 + 1e-6) + 1e-9


def test_a_live_session_on_the_virtual_bus_runs_ten_seconds_of_head_time_stepped(virtual_sim, tmp_path):
    trace = tmp_path / "live.csv"
    with Head.open() as head, head.follow(trace=str(trace)) as live:
        assert live.stepped                       # no thread: the ticks run in this one
        clock = virtual_sim.clock
        start_s = clock.now()
        live.jog(pan_dps=20.0, timeout_s=2.0)     # the dead-man ends it after 2 s of head time
        live.run_for(3.0)
        jogged = live.state()
        assert jogged.mode in ("hold", "stop") and jogged.pan_dps == 0.0
        assert jogged.pan_cmd_deg == pytest.approx(20.0 * 2.0, abs=1.0)   # rate x time, ramps aside
        live.target(-30.0, 10.0)
        assert live.wait_settled(timeout_s=7.0)   # head time
        assert servo_deg(virtual_sim, 1) == pytest.approx(-30.0, abs=0.2)
        assert servo_deg(virtual_sim, 2) == pytest.approx(10.0, abs=0.2)
        live.run_for(max(0.0, 10.0 - (clock.now() - start_s)))
        assert clock.now() - start_s >= 10.0      # ten seconds of head time went by
    columns, comments = read_trace(str(trace))
    assert np.all(np.diff(columns["t_sent"]) > 0)
    assert columns["t_sent"][-1] - columns["t_sent"][0] >= 10.0 - 2 * DT
    assert comments[-1].startswith("stop: done; ticks_sent=")
    assert_commands_within_limits(trace)


def test_a_stepped_session_takes_commands_from_another_thread_and_stops_on_end(virtual_sim):
    import threading

    with Head.open() as head:
        with pytest.raises(MotionInterrupted, match="decelerated to a stop") as caught:
            with head.follow() as live:
                sender = threading.Thread(target=live.jog, kwargs=dict(pan_dps=60.0, timeout_s=10.0))
                sender.start()
                sender.join()
                live.run_for(1.0)
                assert live.state().pan_dps == pytest.approx(60.0)
                assert head.stop() is True        # as the CLI's Ctrl-C: brakes, then ends
                live.run_for(1.0)
                assert not live.running
        assert caught.value.signal_number is None and live.state().pan_dps == 0.0
        with pytest.raises(UsageError, match="ended"):
            live.target(0.0, 0.0)


def test_run_for_refuses_a_bad_duration(virtual_sim):
    with Head.open() as head, head.follow() as live:
        with pytest.raises(UsageError, match="seconds: expected a finite number"):
            live.run_for(float("nan"))


# -- the same fault, the same stop, the same message --------------------------------------------
UNPLUG = "unplug:2@1.0"          # the tilt servo goes silent 1 s after the bus started
UNANSWERED = re.compile(r"^servo 2 \(tilt\) stopped answering: \d+ control ticks in a row failed")


@pytest.fixture
def stops(monkeypatch):
    """Every reason the engine's one stop was called for, in order (the stop itself runs unchanged)."""
    found: list[BaseException] = []
    real = engine.Engine.stop

    def stop(self, source, reason, **options):
        found.append(reason)
        return real(self, source, reason, **options)
    monkeypatch.setattr(engine.Engine, "stop", stop)
    return found


def unplugged(virtual_sim) -> None:
    virtual_sim.faults = FaultConfig(scheduled=[parse_fault_spec(UNPLUG)], seed=1)


def numbers_out(text: str) -> str:
    return re.sub(r"\d+(\.\d+)?", "#", text)


def test_a_servo_that_stops_answering_ends_a_planned_move_and_a_live_session_alike(virtual_sim, stops, tmp_path):
    unplugged(virtual_sim)
    with Head.open() as head:
        with pytest.raises(ServoTimeoutError) as planned:
            head.move_to(pan_deg=150.0, tilt_deg=30.0, speed_dps=30.0, trace=str(tmp_path / "move.csv"))
    unplugged(virtual_sim)
    with Head.open() as head:
        with pytest.raises(ServoTimeoutError) as live_error:
            with head.follow(trace=str(tmp_path / "live.csv")) as live:
                live.jog(pan_dps=30.0, tilt_dps=5.0, timeout_s=30.0)
                live.run_for(5.0)
    assert UNANSWERED.match(str(planned.value)), planned.value
    assert numbers_out(str(live_error.value)) == numbers_out(str(planned.value))   # the same words
    assert stops == [planned.value, live_error.value]      # one stop, called once for each
    for name in ("move.csv", "live.csv"):
        columns, comments = read_trace(str(tmp_path / name))
        error = planned.value if name == "move.csv" else live_error.value
        assert comments[-1].startswith(f"stop: fault: {error}")
        pan_cmd = columns["pan_cmd"]
        assert abs(pan_cmd[-1] - pan_cmd[-2]) <= DEFAULT_HEAD.pan.max_accel_dps2 * DT ** 2 + 1e-6   # braked to rest
        assert_commands_within_limits(tmp_path / name)


# -- a live session's planned path runs as a planned move does ------------------------------------
def test_a_planned_path_in_a_live_session_sends_the_plans_samples_and_hands_back_at_its_end(virtual_sim, tmp_path):
    from pantilt.controller.live.generator import PlannedPath
    from pantilt.controller.motion.planner import plan_move
    from pantilt.controller.motion.targets import JointTarget

    trace = tmp_path / "path.csv"
    with Head.open() as head, head.follow(trace=str(trace)) as live:
        start = live.state()
        plan = plan_move(DEFAULT_HEAD, start.pan_cmd_deg, start.tilt_cmd_deg, JointTarget(40.0, -10.0),
                         speed_dps=60.0, accel_dps2=240.0, rate_hz=RATE_HZ)     # the reference: the planner
        live.follow_path(PlannedPath(plan.pan_deg, plan.tilt_deg))
        live.run_for(0.5)
        assert live.state().mode == "planned" and live.state().target == (40.0, -10.0)
        assert live.wait_settled(timeout_s=plan.duration_s + 2.0)
        assert live.state().mode == "hold" and live.state().target == (40.0, -10.0)
        live.target(35.0, -10.0)                  # the session goes on from there
        assert live.wait_settled(timeout_s=3.0)
    columns, _ = read_trace(str(trace))
    sent = np.column_stack([columns["pan_cmd"], columns["tilt_cmd"]])
    first = int(np.flatnonzero(np.abs(sent[:, 0] - sent[0, 0]) > 1e-9)[0])   # the path's first moving sample
    on_path = sent[first - 1:first - 1 + plan.n_samples - 1]
    np.testing.assert_allclose(on_path[:, 0], plan.pan_deg[1:], atol=1e-6)   # the trace keeps 6 decimals
    np.testing.assert_allclose(on_path[:, 1], plan.tilt_deg[1:], atol=1e-6)


def test_a_new_target_mid_path_is_taken_up_from_the_path_motion_without_a_jump(virtual_sim, tmp_path):
    trace = tmp_path / "preempt.csv"
    with Head.open() as head, head.follow(trace=str(trace)) as live:
        live.target(80.0, 0.0)                    # from rest: a planned path
        live.run_for(1.0)
        assert live.state().mode == "planned" and live.state().pan_dps > 20.0
        live.target(-20.0, 5.0)                   # mid-path: live from the current motion
        assert live.wait_settled(timeout_s=10.0)
        assert servo_deg(virtual_sim, 1) == pytest.approx(-20.0, abs=0.2)
    columns, _ = read_trace(str(trace))
    velocity = np.diff(columns["pan_cmd"]) / DT
    accel = np.diff(velocity) / DT
    assert np.abs(accel).max() <= DEFAULT_HEAD.pan.max_accel_dps2 + ROUNDING_DPS2   # no jump, no kink
    assert_commands_within_limits(trace)


def test_a_stop_mid_path_brakes_on_the_great_circle_within_the_limits_and_ends_the_session(virtual_sim, tmp_path):
    from pantilt.controller.geometry.boresight import boresight

    trace = tmp_path / "stop.csv"
    with Head.open() as head:
        with pytest.raises(MotionInterrupted, match="decelerated to a stop"):
            with head.follow(trace=str(trace)) as live:
                live.target(150.0, 60.0)            # from rest: a great-circle move, pan and tilt together
                live.run_for(2.0)                   # where a joint-space brake would leave the circle by 0.6 deg
                assert live.state().mode == "planned"
                live.end()
                live.run_for(2.0)
                assert not live.running
    columns, comments = read_trace(str(trace))
    velocity = np.diff(columns["pan_cmd"]) / DT
    assert velocity.max() > 20.0 and abs(velocity[-1]) <= DEFAULT_HEAD.pan.max_accel_dps2 * DT   # moving, then at rest
    assert np.abs(np.diff(velocity) / DT).max() <= DEFAULT_HEAD.pan.max_accel_dps2 + ROUNDING_DPS2
    assert comments[-1].startswith("stop: stopped on request")
    normal = np.cross(boresight(0.0, 0.0), boresight(150.0, 60.0))   # the plane of the great circle
    normal /= np.linalg.norm(normal)
    off_deg = [np.degrees(np.arcsin(abs(np.dot(boresight(p, t), normal))))
               for p, t in zip(columns["pan_cmd"], columns["tilt_cmd"])]
    assert max(off_deg) <= 0.01                    # braked on its path, not off it


def test_a_stop_command_mid_path_brakes_through_the_one_stop_and_the_session_holds(virtual_sim, stops, monkeypatch,
                                                                                    tmp_path):
    from pantilt.controller.runtime import braking, live_path

    braked = []

    def spy(source, commanded, head):
        braked.append(commanded)
        return braking.brake(source, commanded, head)
    monkeypatch.setattr(live_path, "brake", spy)   # the one stop's seam, watched

    trace = tmp_path / "stop-command.csv"
    with Head.open() as head, head.follow(trace=str(trace)) as live:
        live.target(80.0, 0.0)
        live.run_for(1.0)
        moving_dps = live.state().pan_dps
        live.stop()
        assert live.wait_settled(timeout_s=3.0)
        assert live.running and live.state().mode == "hold"
        assert stops == []                        # not the engine's session-ending stop
    assert moving_dps > 20.0 and len(braked) == 1 and braked[0].velocity_dps[0] == pytest.approx(moving_dps)
    columns, _ = read_trace(str(trace))
    velocity = np.diff(columns["pan_cmd"]) / DT
    assert np.abs(np.diff(velocity) / DT).max() <= DEFAULT_HEAD.pan.max_accel_dps2 + ROUNDING_DPS2


def test_a_keyboard_interrupt_while_stepping_brakes_applies_the_exit_policy_and_goes_on(virtual_sim, tmp_path):
    trace = tmp_path / "interrupted.csv"
    clock = virtual_sim.clock
    real_sleep = clock.sleep
    interrupt_at_s: list[float] = []

    def sleep(seconds):             # Ctrl-C lands while the loop waits for a tick (Python's default handler)
        if interrupt_at_s and clock.now() >= interrupt_at_s[0]:
            interrupt_at_s.clear()
            raise KeyboardInterrupt
        real_sleep(seconds)
    clock.sleep = sleep
    torque_off = dataclasses.replace(DEFAULT_HEAD, pan=dataclasses.replace(DEFAULT_HEAD.pan, on_exit="torque_off"))
    with Head.open(torque_off) as head:
        with pytest.raises(KeyboardInterrupt):
            with head.follow(trace=str(trace)) as live:
                live.jog(pan_dps=60.0, timeout_s=10.0)
                live.run_for(1.0)
                interrupt_at_s.append(clock.now() + 0.5)
                live.run_for(5.0)
        assert not live.running and live.stop_reason is StopReason.INTERRUPTED
        assert virtual_sim.bus.servo(1).read_register("Torque Enable") == 0   # the exit policy applied
    columns, comments = read_trace(str(trace))
    velocity = np.diff(columns["pan_cmd"]) / DT
    assert velocity.max() == pytest.approx(60.0) and abs(velocity[-1]) <= DEFAULT_HEAD.pan.max_accel_dps2 * DT
    assert np.abs(np.diff(velocity) / DT).max() <= DEFAULT_HEAD.pan.max_accel_dps2 + ROUNDING_DPS2   # braked
    assert comments[-1].startswith("stop: stopped by KeyboardInterrupt")


def test_an_exception_in_on_state_during_a_planned_path_brakes_and_ends_the_session(virtual_sim, tmp_path):
    from pantilt.controller.runtime.loop_faults import LiveLoopFault

    trace = tmp_path / "callback.csv"

    def on_state(state):
        if state.mode == "planned" and state.pan_dps > 30.0:
            raise ZeroDivisionError("the caller's callback failed")

    with Head.open() as head:
        with pytest.raises(LiveLoopFault, match="ZeroDivisionError.*decelerated to a stop") as caught:
            with head.follow(trace=str(trace)) as live:
                live.on_state = on_state
                live.target(80.0, 0.0)              # from rest: a planned path
                live.run_for(3.0)
                assert not live.running             # braked and ended well before the path's end
    assert isinstance(caught.value.__cause__, ZeroDivisionError)
    columns, comments = read_trace(str(trace))
    assert columns["pan_cmd"][-1] < 60.0
    velocity = np.diff(columns["pan_cmd"]) / DT
    assert abs(velocity[-1]) <= DEFAULT_HEAD.pan.max_accel_dps2 * DT
    assert np.abs(np.diff(velocity) / DT).max() <= DEFAULT_HEAD.pan.max_accel_dps2 + ROUNDING_DPS2
    assert comments[-1].startswith("stop: fault: live loop: unexpected ZeroDivisionError")
