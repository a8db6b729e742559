"""pantilt inside another program (issue 23 item 4; item 6's stop reasons): cancellation is an
object, no signal handler is installed unless asked, a KeyboardInterrupt still brakes, asyncio.

On virtual time (port `sim` on a VirtualSim) but for asyncio, where the point is that a real
event loop keeps running while a move runs in real time (a pty emulator, conditions with
generous deadlines).
"""
from __future__ import annotations

import asyncio
import dataclasses
import signal

import numpy as np
import pytest
import waiting

from pantilt.controller import Head
from pantilt.controller.errors import MotionInterrupted
from pantilt.controller.runtime import sim_factory
from pantilt.controller.runtime.stop_token import StopReason
from pantilt.controller.runtime.trace import read_trace
from pantilt.controller.settings.model import DEFAULT_HEAD
from pantilt.sim.bus import SimBus

CENTRE_TICKS = 2048
TICKS_PER_DEG = 4096 / 360
DT = 0.01
PATIENT_S = 30.0


@pytest.fixture
def sim():
    with sim_factory.virtual_sim(sim_factory.VirtualSim(shared=True)) as virtual:
        yield virtual.build(DEFAULT_HEAD)


def config_on(path, on_exit="torque_off"):
    bus = dataclasses.replace(DEFAULT_HEAD.bus, port=path, watchdog_ms=0, max_consecutive_failures=100)
    return dataclasses.replace(DEFAULT_HEAD, bus=bus, pan=dataclasses.replace(DEFAULT_HEAD.pan, on_exit=on_exit),
                               tilt=dataclasses.replace(DEFAULT_HEAD.tilt, on_exit=on_exit))


def servo_deg(sim, servo_id):
    return (sim.servo(servo_id).read_register("Present Position") - CENTRE_TICKS) / TICKS_PER_DEG


def own_handler(signum, frame):
    raise AssertionError("not called in these tests")


@pytest.fixture
def own_handlers():
    """The application's own SIGINT and SIGTERM handlers, restored after."""
    previous = {s: signal.signal(s, own_handler) for s in (signal.SIGINT, signal.SIGTERM)}
    yield
    for s, handler in previous.items():
        signal.signal(s, handler)


def handlers_seen(seen):
    """A progress factory whose sink records the SIGINT and SIGTERM handlers at every tick."""
    def factory(duration_s, step_names, start_s):
        return lambda info: seen.append((signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)))
    return factory


def test_a_library_move_leaves_the_applications_signal_handlers_in_place(sim, own_handlers):
    seen = []
    with Head.open(config_on("sim"), progress=handlers_seen(seen)) as head:
        head.move_to(30, 10)
    assert len(seen) > 10 and all(pair == (own_handler, own_handler) for pair in seen)
    assert signal.getsignal(signal.SIGINT) is own_handler and signal.getsignal(signal.SIGTERM) is own_handler


def test_handle_signals_installs_pantiltS_handlers_only_during_the_move(sim, own_handlers):
    seen = []
    with Head.open(config_on("sim"), progress=handlers_seen(seen), handle_signals=True) as head:
        head.move_to(30, 10)
    assert seen and all(own_handler not in pair for pair in seen)
    assert signal.getsignal(signal.SIGINT) is own_handler and signal.getsignal(signal.SIGTERM) is own_handler


def test_a_keyboard_interrupt_inside_a_move_brakes_applies_the_exit_policy_and_goes_on(sim, tmp_path, monkeypatch):
    clock = sim.clock
    sleep = clock.sleep
    start_s = clock.now()
    raised = []

    def interrupted_sleep(seconds):      # Python's own SIGINT handler, as it would raise mid-move
        sleep(seconds)
        if not raised and clock.now() - start_s > 1.0:
            raised.append(clock.now())
            raise KeyboardInterrupt
    monkeypatch.setattr(clock, "sleep", interrupted_sleep)
    trace = tmp_path / "ki.csv"
    with Head.open(config_on("sim")) as head:
        with pytest.raises(KeyboardInterrupt):
            head.move_to(150, 0, speed_dps=90, accel_dps2=360, trace=str(trace))
        assert raised
        for servo_id in (1, 2):                       # the exit policy (torque_off) was applied
            assert sim.servo(servo_id).read_register("Torque Enable") == 0
    columns, comments = read_trace(str(trace))
    assert comments[-1].startswith("stop: stopped by KeyboardInterrupt;")
    pan = columns["pan_cmd"]
    velocity = np.diff(pan) / DT
    assert velocity.max() > 80                         # it was cruising ...
    assert pan[-1] < 150 - 10                          # ... and stopped well short of the target
    assert abs(velocity[-1]) <= DEFAULT_HEAD.pan.max_accel_dps2 * DT + 1e-6   # at rest: one tick of braking left
    accel = np.diff(velocity) / DT                     # braking within the joint's limit
    assert np.abs(accel).max() <= DEFAULT_HEAD.pan.max_accel_dps2 + 4 * 0.5e-6 / DT ** 2 + 1e-9   # + trace rounding
    assert abs(servo_deg(sim, 1) - pan[-1]) < 1.0      # the servo followed it to rest


def test_head_stop_stops_the_move_under_way_as_a_stop_without_a_signal(sim, tmp_path):
    trace = tmp_path / "stop.csv"
    heads = []

    def factory(duration_s, step_names, start_s):
        def sink(info):
            if info.t_s > 0.5:
                heads[0].stop()       # any thread; here the loop's own
        return sink
    with Head.open(config_on("sim"), progress=factory) as head:
        heads.append(head)
        with pytest.raises(MotionInterrupted) as caught:
            head.move_to(150, 0, speed_dps=90, trace=str(trace))
        assert head.stop() is False                   # nothing under way any more
    assert caught.value.signal_number is None and caught.value.exit_code == 130
    assert str(caught.value).startswith("stop requested: decelerated to a stop at pan")
    _, comments = read_trace(str(trace))
    assert comments[-1].startswith("stop: stopped on request;")


def test_request_stop_with_a_signal_number_still_works(sim):
    heads = []

    def factory(duration_s, step_names, start_s):
        return lambda info: heads[0].request_stop(signal.SIGTERM) if info.t_s > 0.3 else None
    with Head.open(config_on("sim"), progress=factory) as head:
        heads.append(head)
        with pytest.raises(MotionInterrupted) as caught:
            head.move_to(90, 0)
    assert caught.value.exit_code == 143 and str(caught.value).startswith("SIGTERM: decelerated")


def test_stop_reason_is_an_enum_equal_to_its_old_words(sim):
    with Head.open(config_on("sim")) as head:
        result = head.move_to(10, 0)
    assert result.stop_reason is StopReason.DONE
    assert result.stop_reason == "done" and f"{result.stop_reason}" == "done"
    assert StopReason.for_signal(signal.SIGTERM) == "stopped by SIGTERM"


@pytest.fixture
def pty_sim():
    with SimBus() as bus:
        yield bus


@pytest.mark.slow   # real time: the event loop runs while the move does
def test_move_to_async_keeps_the_event_loop_running(pty_sim):
    async def main(head):
        task = asyncio.create_task(head.move_to_async(60, 0, speed_dps=60))
        heard = set()
        while not task.done():               # the loop runs while the head moves
            pan_deg, _ = head.last_heard_deg()
            if pan_deg is not None:
                heard.add(round(pan_deg, 1))
            await asyncio.sleep(0.01)
        return await task, heard
    with Head.open(config_on(pty_sim.port_path, on_exit="hold")) as head:
        result, heard = asyncio.run(asyncio.wait_for(main(head), PATIENT_S))
    assert result.stop_reason is StopReason.DONE and result.settled
    assert len([deg for deg in heard if 1 < deg < 59]) >= 2   # seen moving, from the event loop


@pytest.mark.slow
def test_cancelling_the_task_stops_the_head_within_its_limits(pty_sim):
    async def main(head):
        task = asyncio.create_task(head.move_to_async(150, 0, speed_dps=30))
        while (head.last_heard_deg()[0] or 0.0) < 5:
            assert not task.done()
            await asyncio.sleep(0.01)
        task.cancel()
        with pytest.raises(asyncio.CancelledError):
            await task
    with Head.open(config_on(pty_sim.port_path)) as head:
        asyncio.run(asyncio.wait_for(main(head), PATIENT_S))
        stopped_deg = servo_deg(pty_sim, 1)
        assert 5 <= stopped_deg < 60                               # stopped well short of 150
        for servo_id in (1, 2):                                    # at rest, the exit policy applied
            assert pty_sim.servo(servo_id).read_register("Torque Enable") == 0


def wait_until(condition, what):
    waiting.wait_for(condition, what, PATIENT_S, every_s=0.005)


@pytest.mark.slow   # a live session runs on real time
def test_a_keyboard_interrupt_in_a_live_session_brakes_and_goes_on(pty_sim, own_handlers, tmp_path):
    trace = tmp_path / "live.csv"
    with Head.open(config_on(pty_sim.port_path)) as head:
        with pytest.raises(KeyboardInterrupt):
            with head.follow(trace=str(trace)) as live:
                assert signal.getsignal(signal.SIGINT) is own_handler     # none installed
                live.jog(pan_dps=60, timeout_s=10)
                wait_until(lambda: live.state().pan_dps > 50, "moving")
                raise KeyboardInterrupt
        assert not live.running
        for servo_id in (1, 2):                                          # the exit policy applied
            assert pty_sim.servo(servo_id).read_register("Torque Enable") == 0
    columns, _ = read_trace(str(trace))
    velocity = np.diff(columns["pan_cmd"]) / DT
    assert velocity.max() > 30 and abs(velocity[-1]) <= DEFAULT_HEAD.pan.max_accel_dps2 * DT + 1e-6


@pytest.mark.slow
def test_head_stop_ends_a_live_session_within_its_limits(pty_sim):
    with Head.open(config_on(pty_sim.port_path)) as head:
        with pytest.raises(MotionInterrupted) as caught:
            with head.follow() as live:
                live.jog(pan_dps=60, timeout_s=10)
                wait_until(lambda: live.state().pan_dps > 50, "moving")
                assert head.stop() is True
                wait_until(lambda: not live.running, "the stop")
        assert caught.value.signal_number is None and "decelerated to a stop" in str(caught.value)
        assert live.state().pan_dps == 0
