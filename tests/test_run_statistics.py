"""What a run reports about itself: the measured arrival time (item 12) and tick statistics kept
in bounded memory however long a run lasts (item 15)."""
from __future__ import annotations

import dataclasses
import random
import re
import tracemalloc

import numpy as np
import pytest
from test_control_loop import FakeClock, ScriptedBus

from pantilt.controller.cli.bus_run import execute_move
from pantilt.controller.motion.planner import plan_move
from pantilt.controller.motion.targets import JointTarget
from pantilt.controller.runtime import control_loop, tick_stats
from pantilt.controller.runtime.control_loop import ControlLoop
from pantilt.controller.runtime.sim_factory import virtual_sim
from pantilt.controller.runtime.tick_stats import ErrorHistogram
from pantilt.controller.runtime.trace import read_trace
from pantilt.controller.settings.model import DEFAULT_HEAD


def test_arrival_line_reports_when_the_read_back_settled_not_the_plan(tmp_path, capsys):
    """A plan faster than the servo's own Velocity Limit (~275 deg/s in the emulator): the servo
    lags, and the line says when the trace's read-back got there."""
    trace_path = str(tmp_path / "t.csv")
    with virtual_sim():                                  # port sim on virtual time
        head = DEFAULT_HEAD.with_bus(port="sim")
        head = dataclasses.replace(head, pan=dataclasses.replace(head.pan, max_velocity_dps=1000.0,
                                                                 max_accel_dps2=100000.0))
        # the lag is the point here: keep the following-error check from stopping the move
        head = dataclasses.replace(head, motion=dataclasses.replace(head.motion, following_tolerance_deg=180.0))
        assert execute_move(head, JointTarget(100.0, 0.0), speed_dps=1000.0, accel_dps2=float("inf"),
                            rate_hz=100.0, trace_path=trace_path) == 0
    line = capsys.readouterr().out.strip().splitlines()[-1]
    reported_s = float(re.search(r"after (\d+\.\d+) s", line).group(1))
    planned_s = float(re.search(r"\(planned (\d+\.\d+) s\)", line).group(1))
    data, _ = read_trace(trace_path)
    fresh = data["stale"] == 0                         # a failed read repeats the last one: no news
    t_s, pan_deg, tilt_deg = data["t"][fresh], data["pan_meas"][fresh], data["tilt_meas"][fresh]
    tolerance_deg = head.motion.settle_tolerance_deg
    there = (np.abs(pan_deg - 100.0) <= tolerance_deg) & (np.abs(tilt_deg) <= tolerance_deg)
    assert there[-1]
    first_of_last_run = len(there) - np.argmin(there[::-1]) if not there.all() else 0
    settled_s = t_s[first_of_last_run]                 # from here on every read-back is at the target
    period_s = 0.01
    # within a tick or two: "at rest" (read-back speed) may come a tick after "within tolerance"
    assert settled_s - period_s - 0.005 <= reported_s <= settled_s + 2 * period_s + 0.005
    assert planned_s == pytest.approx(0.10, abs=0.011)
    assert reported_s > planned_s + 0.1                # the lag the old line hid


def test_arrival_of_a_move_the_servo_follows_is_about_the_planned_duration(capsys):
    with virtual_sim():                                  # port sim on virtual time
        head = DEFAULT_HEAD.with_bus(port="sim")
        plan = plan_move(head, 0.0, 0.0, JointTarget(20.0, 10.0), speed_dps=60.0, accel_dps2=240.0,
                         rate_hz=100.0)
        execute_move(head, JointTarget(20.0, 10.0), speed_dps=60.0, accel_dps2=240.0, rate_hz=100.0)
    line = capsys.readouterr().out.strip().splitlines()[-1]
    reported_s = float(re.search(r"after (\d+\.\d+) s", line).group(1))
    # the emulated servo follows each goal within a tick or so; settling adds a few ticks at most
    assert plan.duration_s - 0.05 <= reported_s <= plan.duration_s + 0.1


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_histogram_percentiles_match_numpy_within_half_a_percent(seed):
    rng = random.Random(seed)
    values = [rng.lognormvariate(-9.0, 1.0) for _ in range(20000)] + [0.0] * 5 + [0.004]
    hist = ErrorHistogram(values)
    for p in (1, 50, 90, 99, 99.9):
        exact = float(np.percentile(values, p, method="inverted_cdf"))
        assert hist.percentile_s(p) == pytest.approx(exact, rel=0.006, abs=1e-6), p
    assert hist.count == len(values)
    assert hist.max_s == max(values)
    assert hist.percentile_s(100) == max(values)


def test_histogram_merge_is_the_histogram_of_both():
    a, b = [0.001 * i for i in range(1, 300)], [0.0005 * i for i in range(1, 500)]
    merged = ErrorHistogram(a)
    merged.merge(ErrorHistogram(b))
    both = ErrorHistogram(a + b)
    assert merged.counts == both.counts and merged.count == both.count and merged.max_s == both.max_s
    assert ErrorHistogram().percentile_s(50) != ErrorHistogram().percentile_s(50)   # NaN when empty


class QuietClock(FakeClock):
    """A fake clock that keeps no record of its sleeps (FakeClock's list would grow by itself)."""

    def sleep(self, seconds: float) -> None:
        self.now_s += seconds


@pytest.mark.slow   # about a second or more of emulator time or examples
def test_a_long_run_keeps_its_statistics_in_bounded_memory():
    """The passes of `loop: forever` on one loop: memory after 5 passes ~ after 25 (it used to
    keep a float per tick: 32 bytes x 6,000 more ticks here)."""
    clock = QuietClock()
    bus = ScriptedBus(clock)
    loop = ControlLoop(DEFAULT_HEAD, bus, sleep=clock.sleep, clock=clock.clock)
    targets = [JointTarget(60.0, 20.0), JointTarget(-60.0, -20.0)]

    def one_pass(k):
        start = bus.sent[-1][1:] if bus.sent else (0.0, 0.0)
        plan = plan_move(DEFAULT_HEAD, start[0], start[1], targets[k % 2], speed_dps=45.0,
                         accel_dps2=180.0, rate_hz=100.0)
        loop.run(plan, summarize=False)
        bus.sent.clear()               # the test's own record, not the loop's
        bus.sent.append((clock.now_s, float(plan.pan_deg[-1]), float(plan.tilt_deg[-1])))

    for k in range(5):
        one_pass(k)
    tracemalloc.start()
    try:
        before = tracemalloc.take_snapshot()
        ticks_before = loop.result.ticks_sent
        for k in range(5, 25):
            one_pass(k)
        after = tracemalloc.take_snapshot()
    finally:
        tracemalloc.stop()
    ticks = loop.result.ticks_sent - ticks_before
    assert ticks > 5000
    loop_files = (control_loop.__file__, tick_stats.__file__)   # the plan of the last pass is held elsewhere
    grown = sum(stat.size_diff for stat in after.compare_to(before, "filename")
                if stat.traceback[0].filename in loop_files)
    assert grown < 2 * ticks, grown      # a kept float costs 32 bytes a tick (list slot + object)
    assert loop.result.period_errors.count == loop.result.ticks_sent   # every tick is still counted
