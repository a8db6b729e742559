"""`LiveSession.track(provider)` (a target computed every tick, with its rate as feed-forward)
and `LiveSession.pose_at(t)` (the read-back pose history), on the emulated bus.

The servos' registers are the reference for where the head is; the provider's own formula is
the reference for where the target is.
"""
from __future__ import annotations

import math
import threading

import pytest
from test_live_session import PATIENT_S, VirtualHeadSim, config_on, servo_deg, wait_for

from pantilt.controller import Head
from pantilt.controller.errors import UsageError
from pantilt.controller.live.commands import TargetCommand
from pantilt.controller.motion.targets import JointTarget
from pantilt.controller.runtime.loop_faults import LiveLoopFault
from pantilt.controller.runtime.pose_history import BEFORE_FIRST_S, PoseHistory

RATE_DPS = 8.0


@pytest.fixture
def sim(virtual_sim):
    """Port `sim` on virtual time: the sessions are stepped (`wait_for(..., live=)` runs them)."""
    return VirtualHeadSim(virtual_sim)


class Crossing:
    """A target crossing in pan at RATE_DPS from pan -10 deg, tilt 5 deg, from its first call."""

    def __init__(self, with_rate: bool = True):
        self.start_s: float | None = None
        self.calls = 0
        self.with_rate = with_rate
        self.lock = threading.Lock()

    def pan_at(self, now_s: float) -> float:
        assert self.start_s is not None
        return -10.0 + RATE_DPS * (now_s - self.start_s)

    def __call__(self, now_s: float) -> TargetCommand:
        with self.lock:
            self.calls += 1
            if self.start_s is None:
                self.start_s = now_s
        return TargetCommand(JointTarget(self.pan_at(now_s), 5.0), pan_rate_dps=RATE_DPS if self.with_rate else 0.0)


def steady_lags_deg(sim, crossing: Crossing) -> list[float]:
    """How far the read-back pan was behind the target, at the times it was read (pose history)."""
    with Head.open(config_on(sim.port_path)) as head, head.follow() as live:
        live.target(-10.0, 5.0)
        assert live.wait_settled(PATIENT_S)
        live.track(crossing)
        wait_for(lambda: live.state().pan_deg > 4.0, what="the head to cross pan 4", live=live)
        assert abs(servo_deg(sim, 2) - 5.0) < 0.2
        assert crossing.calls > 50       # asked every tick, not once
        now_s = live.now_s()
        samples_s = [now_s - 0.5 + k * 0.05 for k in range(10)]   # past the acquisition, at speed
        return [crossing.pan_at(t) - live.pose_at(t)[0] for t in samples_s]


def test_a_tracked_target_is_followed_a_tick_or_two_behind(sim):
    lags = sorted(steady_lags_deg(sim, Crossing(with_rate=True)))
    tick_motion_deg = RATE_DPS / 100.0       # the default control rate is 100 Hz
    # goal sent -> servo there -> read back: about a tick behind
    assert -0.5 * tick_motion_deg < lags[len(lags) // 2] < 2.5 * tick_motion_deg, lags
    assert lags[-1] < 10 * tick_motion_deg, lags


def test_a_command_of_its_own_ends_the_tracking(sim):
    crossing = Crossing()
    with Head.open(config_on(sim.port_path)) as head, head.follow() as live:
        live.track(crossing)
        wait_for(lambda: crossing.calls > 5, what="the provider to be asked", live=live)
        live.target(3.0, -2.0)
        assert live.wait_settled(PATIENT_S)
        calls = crossing.calls
        wait_for(lambda: live.state().ticks > 0 and live.state().settled, what="a settled state", live=live)
        assert live.wait_settled(PATIENT_S)
        assert crossing.calls == calls
        assert abs(servo_deg(sim, 1) - 3.0) < 0.2 and abs(servo_deg(sim, 2) + 2.0) < 0.2


def test_a_provider_that_raises_brakes_the_head_and_ends_the_session(sim):
    def broken(now_s: float):
        raise ZeroDivisionError("the ephemeris broke")
    with Head.open(config_on(sim.port_path)) as head:
        live = head.follow().__enter__()
        live.track(broken)
        with pytest.raises(LiveLoopFault, match="ephemeris broke"):
            wait_for(lambda: not live.running, what="the loop to end", live=live)
            live.close()


def test_track_refuses_what_is_not_callable(sim):
    with Head.open(config_on(sim.port_path)) as head, head.follow() as live:
        with pytest.raises(UsageError, match="track: expected a callable"):
            live.track(42)            # type: ignore[arg-type]


def test_pose_at_is_the_read_back_pose_at_that_time(sim):
    with Head.open(config_on(sim.port_path)) as head, head.follow() as live:
        live.target(20.0, 0.0)
        wait_for(lambda: live.state().pan_deg > 10.0, what="the head to pass pan 10", live=live)
        now_s = live.now_s()
        pan_now, _ = live.pose_at(now_s)
        earlier = live.pose_at(now_s - 0.2)
        assert earlier is not None and earlier[0] < pan_now      # it was further back then
        assert live.pose_at(now_s - 3600.0) is None


def test_pose_history_interpolates_and_stays_bounded():
    history = PoseHistory(rate_hz=100.0, span_s=1.0)
    for i in range(1000):
        history.add(i * 0.01, i * 0.1, -i * 0.05)
    oldest_s, newest_s = history.span_s()
    assert newest_s == pytest.approx(9.99)
    assert newest_s - oldest_s <= 1.02        # ~1 s kept, not 10
    pan, tilt = history.pose_at(9.505)
    assert pan == pytest.approx(95.05) and tilt == pytest.approx(-47.525)
    assert history.pose_at(100.0) == pytest.approx((99.9, -49.95))   # after the newest: the newest
    assert history.pose_at(1.0) is None
    history.add(5.0, 0.0, 0.0)                # older than the newest: ignored
    assert history.pose_at(9.99) == pytest.approx((99.9, -49.95))
    assert not math.isnan(pan)
    assert history.pose_at(oldest_s - 0.01) is None     # before what is kept, once the first is gone


def test_a_moment_just_before_the_first_reading_has_its_pose_and_one_long_before_has_none():
    # a picture taken as the session started, or a detector's line read as it began: the session had
    # not moved the head yet, so the first reading stands for it; half a second at most
    history = PoseHistory(rate_hz=100.0)
    assert history.pose_at(10.0) is None
    history.add(10.0, 3.0, -2.0)
    history.add(10.01, 3.5, -2.0)
    assert history.pose_at(9.9) == (3.0, -2.0) and history.pose_at(10.0 - BEFORE_FIRST_S) == (3.0, -2.0)
    assert history.pose_at(10.0 - BEFORE_FIRST_S - 0.01) is None
