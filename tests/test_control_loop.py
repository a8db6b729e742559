"""The control loop's clock, ordering, signal and fault behaviour, on a scripted in-memory bus.

The bus here is a stand-in that records what was sent and answers instantly, with a fake clock
so the timing assertions are exact and independent of machine load. The same loop is exercised
against the emulated servos in test_session_sim.py.
"""
from __future__ import annotations

import math
import os
import re
import signal
from dataclasses import dataclass

import numpy as np
import pytest

from pantilt.controller.errors import BusError, MotionError, MotionInterrupted, ServoTimeoutError
from pantilt.controller.motion.planner import plan_move
from pantilt.controller.motion.targets import JointTarget
from pantilt.controller.runtime.control_loop import ControlLoop, SignalLatch
from pantilt.controller.runtime.trace import TraceWriter, read_trace, trace_columns
from pantilt.controller.settings.model import DEFAULT_HEAD


@dataclass(frozen=True)
class FakeReading:
    pan_deg: float
    tilt_deg: float
    pan_velocity_dps: float = 0.0
    tilt_velocity_dps: float = 0.0
    moving: bool = False
    stale: bool = False
    t_s: float = 0.0
    stale_ids: tuple = ()


class FakeClock:
    def __init__(self):
        self.now_s = 100.0
        self.sleeps_s: list[float] = []

    def clock(self) -> float:
        return self.now_s

    def sleep(self, seconds: float) -> None:
        self.sleeps_s.append(seconds)
        self.now_s += seconds


@dataclass
class FakeCounters:
    retries: int = 0
    crc_errors: int = 0
    timeouts: int = 0


class ScriptedBus:
    """Follows each goal instantly; `work_s` of fake time per write; hooks per write index.
    A `StreamingBus`: the loop's whole view of a bus."""

    def __init__(self, clock: FakeClock, work_s: float = 0.0, hooks=None):
        self.clock, self.work_s, self.hooks = clock, work_s, hooks or {}
        self.sent: list[tuple[float, float, float]] = []   # (time, pan, tilt)
        self.stale_from: int | None = None
        self.stale_pattern = None      # write index -> tuple of silent servo IDs
        self.offset_deg = 0.0
        self.counters = {1: FakeCounters(), 2: FakeCounters()}
        self.tick_period_s: float | None = None

    def set_tick_period_s(self, period_s):
        self.tick_period_s = period_s

    def prepare_goal_deg(self, pan_deg, tilt_deg):
        pass

    def lag_cause(self, servo_id):
        return f"scripted: servo {servo_id} lags"

    def write_goal_deg(self, pan_deg, tilt_deg):
        self.sent.append((self.clock.now_s, pan_deg, tilt_deg))
        self.clock.now_s += self.hooks.get(len(self.sent), lambda: self.work_s)() or self.work_s

    def read_present(self, deadline_s=None):
        _, pan, tilt = self.sent[-1]
        silent = self.stale_pattern(len(self.sent)) if self.stale_pattern else ()
        stale = bool(silent) or (self.stale_from is not None and len(self.sent) >= self.stale_from)
        return FakeReading(pan + self.offset_deg, tilt, stale=stale, stale_ids=silent)


def make_plan(pan_deg=60.0, tilt_deg=20.0, speed=45.0, accel=180.0, rate=100.0):
    return plan_move(DEFAULT_HEAD, 0.0, 0.0, JointTarget(pan_deg, tilt_deg),
                     speed_dps=speed, accel_dps2=accel, rate_hz=rate)


def test_every_sample_sent_once_in_order():
    clock = FakeClock()
    bus = ScriptedBus(clock)
    plan = make_plan()
    result = ControlLoop(DEFAULT_HEAD, bus, sleep=clock.sleep, clock=clock.clock).run(plan)
    sent = np.array([(p, t) for _, p, t in bus.sent[: plan.n_samples - 1]])
    np.testing.assert_array_equal(sent[:, 0], plan.pan_deg[1:])
    np.testing.assert_array_equal(sent[:, 1], plan.tilt_deg[1:])
    assert result.ticks_sent == plan.n_samples - 1
    assert result.settled and result.ticks_late == 0


def test_sleeps_until_each_deadline_without_drift():
    # 3 ms of bus work per tick at 100 Hz: a drift-free loop sleeps 7 ms, not 10 ms, and tick i starts at i*10 ms.
    clock = FakeClock()
    bus = ScriptedBus(clock, work_s=0.003)
    plan = make_plan(rate=100.0)
    start_s = clock.now_s
    ControlLoop(DEFAULT_HEAD, bus, sleep=clock.sleep, clock=clock.clock).run(plan)
    write_times = np.array([t for t, _, _ in bus.sent[: plan.n_samples - 1]]) - start_s
    expected = np.arange(1, plan.n_samples) * 0.01
    np.testing.assert_allclose(write_times, expected, atol=1e-9)
    assert all(math.isclose(s, 0.007, abs_tol=1e-9) for s in clock.sleeps_s[1:plan.n_samples - 2])


def test_a_late_tick_is_not_followed_by_a_burst():
    # tick 10 takes 35 ms: the loop re-anchors and keeps one tick per period afterwards
    clock = FakeClock()
    bus = ScriptedBus(clock, hooks={10: lambda: 0.035})
    plan = make_plan()
    result = ControlLoop(DEFAULT_HEAD, bus, sleep=clock.sleep, clock=clock.clock).run(plan)
    times = np.array([t for t, _, _ in bus.sent[: plan.n_samples - 1]])
    gaps = np.diff(times)
    assert result.ticks_late == 1
    assert gaps.min() >= 0.01 - 1e-9        # never two samples closer than one period
    assert gaps.max() == pytest.approx(0.035)


@pytest.mark.parametrize("signum, exit_code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_signal_mid_move_decelerates_within_accel_limit(signum, exit_code, tmp_path):
    clock = FakeClock()
    plan = make_plan(pan_deg=150.0, tilt_deg=0.0, speed=90.0, accel=360.0)
    kill_at = plan.n_samples // 2
    bus = ScriptedBus(clock, hooks={kill_at: lambda: os.kill(os.getpid(), signum)})
    trace_path = str(tmp_path / "trace.csv")
    # the handlers are the caller's to install (the CLI's latch, `Head.open(handle_signals=True)`)
    with TraceWriter(trace_path, trace_columns(with_measured=True)) as trace, SignalLatch(handle_signals=True):
        loop = ControlLoop(DEFAULT_HEAD, bus, trace=trace, sleep=clock.sleep, clock=clock.clock)
        with pytest.raises(MotionInterrupted) as caught:
            loop.run(plan)
    assert caught.value.exit_code == exit_code
    pan = np.array([p for _, p, _ in bus.sent])
    assert len(pan) < plan.n_samples - 1            # the rest of the plan was not sent
    assert pan[-1] < plan.pan_deg[-1]              # stopped short of the target
    velocity = np.diff(pan) * plan.rate_hz
    accel = np.diff(velocity) * plan.rate_hz
    after = accel[kill_at - 1:]
    assert np.all(np.abs(after) <= DEFAULT_HEAD.pan.max_accel_dps2 * 1.01 + 1e-6)
    # at rest: the last step is at most one tick of full deceleration
    assert abs(velocity[-1]) <= DEFAULT_HEAD.pan.max_accel_dps2 / plan.rate_hz + 1e-6
    data, comments = read_trace(trace_path)
    assert len(data["t"]) == len(bus.sent)         # every tick that was sent is in the trace
    assert np.all(np.diff(data["t"]) > 0)
    assert signal.Signals(signum).name in comments[-1]


def test_lost_readings_stop_the_move_after_the_configured_count():
    clock = FakeClock()
    bus = ScriptedBus(clock)
    bus.stale_from = 20
    plan = make_plan(pan_deg=150.0, tilt_deg=0.0, speed=90.0, accel=360.0)
    loop = ControlLoop(DEFAULT_HEAD, bus, sleep=clock.sleep, clock=clock.clock)
    with pytest.raises(BusError, match="consecutive ticks without a reading"):
        loop.run(plan)
    limit = DEFAULT_HEAD.bus.max_consecutive_failures
    assert loop.result.stale_ticks >= limit
    pan = np.array([p for _, p, _ in bus.sent])
    velocity = np.diff(pan) * plan.rate_hz
    assert abs(velocity[-1]) <= DEFAULT_HEAD.pan.max_accel_dps2 / plan.rate_hz + 1e-6
    assert pan[-1] < plan.pan_deg[-1]


def test_a_head_that_never_arrives_fails_after_the_settle_timeout():
    clock = FakeClock()
    bus = ScriptedBus(clock)
    bus.offset_deg = 3.0     # the horn lags 3 deg behind whatever is commanded
    plan = make_plan(pan_deg=10.0, tilt_deg=0.0)
    with pytest.raises(MotionError, match="did not reach pan 10.00 deg"):
        ControlLoop(DEFAULT_HEAD, bus, sleep=clock.sleep, clock=clock.clock).run(plan)


def test_interleaved_failures_of_two_servos_are_ridden_out():
    # every tick one servo or the other fails, but neither fails twice in a row: not a dead servo
    clock = FakeClock()
    bus = ScriptedBus(clock)
    bus.stale_pattern = lambda n: ((1,) if n % 2 else (2,)) if n < 150 else ()
    plan = make_plan()
    result = ControlLoop(DEFAULT_HEAD, bus, sleep=clock.sleep, clock=clock.clock).run(plan)
    assert result.stale_ticks >= 100 and result.settled


def test_one_silent_servo_stops_the_move_and_is_named():
    clock = FakeClock()
    bus = ScriptedBus(clock)
    bus.stale_pattern = lambda n: (2,) if n >= 30 else ()
    with pytest.raises(BusError, match="from servo 2"):
        ControlLoop(DEFAULT_HEAD, bus, sleep=clock.sleep, clock=clock.clock).run(make_plan())


class PreparingBus(ScriptedBus):
    """Records the order of sends, preparations and reads, like a bus that builds packets ahead."""

    def __init__(self, clock):
        super().__init__(clock)
        self.events: list[tuple] = []

    def write_goal_deg(self, pan_deg, tilt_deg):
        self.events.append(("write", pan_deg, tilt_deg))
        super().write_goal_deg(pan_deg, tilt_deg)

    def prepare_goal_deg(self, pan_deg, tilt_deg):
        self.events.append(("prepare", pan_deg, tilt_deg))

    def set_tick_period_s(self, period_s):
        self.events.append(("period", period_s))

    def read_present(self, deadline_s=None):
        self.events.append(("read",))
        return super().read_present()


def test_bookkeeping_while_the_bus_is_busy_keeps_rows_and_progress_aligned(tmp_path):
    # Each tick's trace row and progress report are done while the NEXT tick's replies are on
    # the wire: they must still carry their own tick's command and reading, in order, all of them.
    clock = FakeClock()
    bus = PreparingBus(clock)
    bus.offset_deg = 0.25           # so a reading can be told from its command
    plan = make_plan(pan_deg=30.0, tilt_deg=10.0)
    reports = []
    trace_path = str(tmp_path / "trace.csv")
    with TraceWriter(trace_path, trace_columns(with_measured=True)) as trace:
        loop = ControlLoop(DEFAULT_HEAD, bus, trace=trace, progress=reports.append,
                           sleep=clock.sleep, clock=clock.clock)
        loop.run(plan, summarize=False)
    data, _ = read_trace(trace_path)
    streamed = plan.n_samples - 1
    assert [r.index for r in reports] == list(range(1, plan.n_samples))
    assert [r.pan_cmd_deg for r in reports] == list(plan.pan_deg[1:])
    np.testing.assert_allclose(data["pan_cmd"][:streamed], plan.pan_deg[1:], atol=1e-5)   # trace: 6 decimals
    np.testing.assert_allclose(data["pan_meas"][:streamed], plan.pan_deg[1:] + 0.25, atol=1e-5)
    assert bus.events[0] == ("period", 1.0 / plan.rate_hz)   # the bus knows the tick period first
    # sample i + 1 is prepared after sample i went out and before its reading is taken
    writes = [e for e in bus.events if e[0] == "write"]
    for i in range(1, streamed):
        at = bus.events.index(writes[i - 1])
        assert bus.events[at + 1] == ("prepare", float(plan.pan_deg[i + 1]), float(plan.tilt_deg[i + 1]))
        assert bus.events[at + 2] == ("read",)


def run_traced_to_fault(bus, clock, tmp_path, error):
    """Run a long move on `bus` with a trace until it raises `error`: (trace path, loop)."""
    plan = make_plan(pan_deg=150.0, tilt_deg=0.0, speed=90.0, accel=360.0)
    trace_path = str(tmp_path / "trace.csv")
    with TraceWriter(trace_path, trace_columns(with_measured=True)) as trace:
        loop = ControlLoop(DEFAULT_HEAD, bus, trace=trace, sleep=clock.sleep, clock=clock.clock)
        with pytest.raises(error):
            loop.run(plan)
    return trace_path, loop


def test_a_fault_mid_move_leaves_every_sent_tick_in_the_trace_in_order(tmp_path):
    clock = FakeClock()
    bus = ScriptedBus(clock)
    bus.stale_from = 40
    trace_path, _ = run_traced_to_fault(bus, clock, tmp_path, BusError)
    data, comments = read_trace(trace_path)
    assert len(data["t"]) == len(bus.sent)
    np.testing.assert_allclose(data["pan_cmd"], [p for _, p, _ in bus.sent], atol=1e-5)
    assert np.all(np.diff(data["t"]) > 0)
    assert comments[-1].startswith("stop: fault")


class CoastingBus(ScriptedBus):
    """Reads back inside the tolerance but still moving for `coast_ticks` settle ticks."""

    def __init__(self, clock, coast_ticks):
        super().__init__(clock)
        self.coast_ticks, self.reads_after_end = coast_ticks, 0
        self.plan_len = None

    def read_present(self, deadline_s=None):
        reading = super().read_present(deadline_s)
        if self.plan_len is not None and len(self.sent) >= self.plan_len - 1:
            self.reads_after_end += 1
            if self.reads_after_end <= self.coast_ticks:
                return FakeReading(reading.pan_deg - 0.3, reading.tilt_deg, pan_velocity_dps=40.0, moving=True)
        return reading


def test_a_head_still_moving_inside_the_tolerance_has_not_arrived():
    clock = FakeClock()
    bus = CoastingBus(clock, coast_ticks=4)
    plan = make_plan(pan_deg=10.0, tilt_deg=0.0)
    bus.plan_len = plan.n_samples
    result = ControlLoop(DEFAULT_HEAD, bus, sleep=clock.sleep, clock=clock.clock).run(plan)
    assert result.settled
    # the last sample's reading and three settle readings coasted: four more goals until at rest
    assert len(bus.sent) == plan.n_samples - 1 + 4


class FailingBus(ScriptedBus):
    """Like the driver after a servo died: stale readings (last values kept) from write
    `stale_from`, then a raised ServoTimeoutError on every read from write `fail_from`."""

    def __init__(self, clock, stale_from, fail_from):
        super().__init__(clock)
        self.stale_from, self.fail_from = stale_from, fail_from
        self.last_good = None

    def read_present(self, deadline_s=None):
        n = len(self.sent)
        if n >= self.fail_from:
            raise ServoTimeoutError("servo 2 (tilt) stopped answering", 2)
        if n >= self.stale_from:
            return FakeReading(self.last_good.pan_deg, self.last_good.tilt_deg, stale=True, stale_ids=(2,))
        self.last_good = super().read_present()
        return self.last_good


def _stale_rows_and_summary(trace_path):
    data, comments = read_trace(trace_path)
    stale = data["stale"] == 1
    counted = int(re.search(r"stale_ticks=(\d+)", comments[-1]).group(1))
    return data, stale, counted, comments[-1]


def test_ticks_whose_read_failed_are_counted_and_keep_the_last_good_reading(tmp_path):
    clock = FakeClock()
    bus = FailingBus(clock, stale_from=40, fail_from=43)
    trace_path, loop = run_traced_to_fault(bus, clock, tmp_path, ServoTimeoutError)
    data, stale, counted, summary = _stale_rows_and_summary(trace_path)
    assert summary.startswith("stop: fault: servo 2 (tilt) stopped answering")
    assert len(data["t"]) == len(bus.sent)              # the stop ramp's rows are all there
    assert len(bus.sent) > 45                           # ... and there is a ramp after the fault
    assert counted == stale.sum() == len(bus.sent) - 39 == loop.result.stale_ticks
    # every stale row repeats the last good reading (write 39's), never an empty cell
    good_pan, good_tilt = bus.sent[38][1], bus.sent[38][2]
    np.testing.assert_allclose(data["pan_meas"][stale], good_pan, atol=1e-5)
    np.testing.assert_allclose(data["tilt_meas"][stale], good_tilt, atol=1e-5)
    np.testing.assert_allclose(data["pan_meas"][~stale], [p for _, p, _ in bus.sent[:39]], atol=1e-5)


def test_a_read_failing_while_settling_is_a_counted_stale_row(tmp_path):
    clock = FakeClock()
    plan = make_plan(pan_deg=10.0, tilt_deg=0.0)
    streamed = plan.n_samples - 1
    bus = FailingBus(clock, stale_from=streamed + 2, fail_from=streamed + 4)
    bus.offset_deg = 3.0     # never arrives: the loop keeps settling
    trace_path = str(tmp_path / "trace.csv")
    with TraceWriter(trace_path, trace_columns(with_measured=True)) as trace:
        loop = ControlLoop(DEFAULT_HEAD, bus, trace=trace, sleep=clock.sleep, clock=clock.clock)
        with pytest.raises(ServoTimeoutError):
            loop.run(plan)
    data, stale, counted, _ = _stale_rows_and_summary(trace_path)
    assert len(data["t"]) == len(bus.sent) == streamed + 4
    assert counted == stale.sum() == 3
    np.testing.assert_allclose(data["pan_meas"][stale], bus.sent[streamed][1] + 3.0, atol=1e-5)
