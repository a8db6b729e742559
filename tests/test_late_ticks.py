"""Late ticks never burst (issue 23 item 2) and traces say when (item 8).

The goal each tick sends is at most `max_velocity_dps * (t_sent - t_sent before)` from the one
before, per joint, however late the tick: checked on virtual time with a sleep that oversleeps
2-30 ms at random ticks, and on a real `pantilt move-to --sim` process stopped with SIGSTOP for
2-30 ms at a time. The speed is computed here from the trace's own columns (`t_sent`, `pan_cmd`,
`tilt_cmd`), not by the clamp's code.
"""
import os
import random
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from pantilt.controller.motion.planner import plan_move
from pantilt.controller.motion.targets import JointTarget
from pantilt.controller.runtime.control_loop import ControlLoop
from pantilt.controller.runtime.goal_limiter import GoalLimiter, PathFollower
from pantilt.controller.runtime.trace import TIMING_COLUMNS, TraceWriter, read_trace, trace_columns
from pantilt.controller.settings.model import DEFAULT_HEAD

TRACE_ROUNDING = 0.5e-6       # the trace's 6 decimals: degrees and seconds


def assert_goal_speed_within_limits(columns, head=DEFAULT_HEAD, tolerance_deg=2 * TRACE_ROUNDING):
    """|step| <= max_velocity_dps * dt over t_sent, per joint (plus the trace's rounding)."""
    dt_s = np.diff(columns["t_sent"])
    assert (dt_s > 0).all()
    for joint, name in ((head.pan, "pan_cmd"), (head.tilt, "tilt_cmd")):
        step_deg = np.abs(np.diff(columns[name]))
        allowed_deg = joint.max_velocity_dps * (dt_s + 2 * TRACE_ROUNDING) + tolerance_deg
        worst = np.argmax(step_deg - allowed_deg)
        assert step_deg[worst] <= allowed_deg[worst], (
            f"{name}: {step_deg[worst]:.6f} deg in {dt_s[worst] * 1e3:.3f} ms at row {worst + 1} "
            f"({step_deg[worst] / dt_s[worst]:.1f} deg/s > {joint.max_velocity_dps:g})")


def oversleeping(sleep, seed, share=0.3):
    """`sleep`, but at a random `share` of the calls 2-30 ms longer (a loaded machine, a GC pause)."""
    rng = random.Random(seed)

    def late_sleep(seconds):
        extra_s = rng.uniform(0.002, 0.030) if rng.random() < share else 0.0
        sleep(seconds + extra_s)
    return late_sleep


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_late_ticks_on_virtual_time_never_send_a_goal_faster_than_the_joint_limits(virtual_head, tmp_path, seed):
    bus = virtual_head.bus
    head = bus.head
    # at the joints' top speed: any catching up would show as a step above it
    plan = plan_move(head, 0.0, 0.0, JointTarget(150.0, 60.0), speed_dps=head.pan.max_velocity_dps,
                     accel_dps2=head.pan.max_accel_dps2, rate_hz=100.0)
    path = str(tmp_path / "late.csv")
    with TraceWriter(path, trace_columns(with_measured=True) + TIMING_COLUMNS) as trace:
        loop = ControlLoop(head, bus, trace=trace, clock=bus.clock, sleep=oversleeping(bus.sleep, seed))
        result = loop.run(plan)
    columns, comments = read_trace(path)
    assert result.ticks_held > 0          # the clamp had to act: a late tick was followed by an on-time one
    assert_goal_speed_within_limits(columns)
    # delayed, never sped up: every planned sample is passed in order, and the target reached
    index = np.interp(columns["pan_cmd"], plan.pan_deg, np.arange(plan.n_samples))   # pan rises all the way
    np.testing.assert_allclose(columns["tilt_cmd"], np.interp(index, np.arange(plan.n_samples), plan.tilt_deg),
                               atol=1e-5)
    assert (np.diff(index) >= -1e-4).all() and (np.diff(index) <= 1 + 1e-4).all()
    assert (columns["pan_cmd"][-1], columns["tilt_cmd"][-1]) == pytest.approx((150.0, 60.0))
    assert comments[-1].startswith("stop: done;") and result.settled
    # the read-back of a row is taken after that row's goal was sent, before the next one
    assert (columns["t_read"] >= columns["t_sent"]).all()
    assert (columns["t_sent"][1:] >= columns["t_read"][:-1]).all()


def test_an_on_time_tick_after_a_late_one_does_not_double_the_step():
    limiter = GoalLimiter([100.0, 100.0])
    limiter.reset((0.0, 0.0), 0.0)
    follower = PathFollower(limiter)
    samples = [(k * 1.0, 0.0) for k in range(20)]        # 1 deg a tick at 100 Hz: 100 deg/s, the limit
    goal, on_sample = follower.step(samples.__getitem__, 19, 0.019)   # 0.9 period late: one sample
    assert goal == (1.0, 0.0) and on_sample
    goal, on_sample = follower.step(samples.__getitem__, 19, 0.020)   # on time, 1 ms later: 0.1 deg
    assert goal == pytest.approx((1.1, 0.0)) and not on_sample
    assert follower.held == pytest.approx(0.9)
    goal, _ = follower.step(samples.__getitem__, 19, 0.030)           # then a sample's worth a tick
    assert goal == pytest.approx((2.1, 0.0))


def pantilt(*args):
    return [sys.executable, "-m", "pantilt.controller", *args]


@pytest.mark.slow    # a real process on real time
def test_a_move_to_process_stopped_and_continued_mid_move_keeps_its_goals_within_the_limits(tmp_path):
    path = tmp_path / "stopped.csv"
    proc = subprocess.Popen(pantilt("move-to", "--sim", "--pan", "150", "--tilt", "60", "--speed", "180",
                                    "--trace", str(path)), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    rng = random.Random(23)
    stops = 0
    try:
        deadline_s = time.monotonic() + 60
        while proc.poll() is None and not (path.exists() and path.stat().st_size > 400):
            assert time.monotonic() < deadline_s, "the move did not start"
            time.sleep(0.005)
        while proc.poll() is None:            # mid-move: frozen 2-30 ms at a time
            os.kill(proc.pid, signal.SIGSTOP)
            time.sleep(rng.uniform(0.002, 0.030))
            os.kill(proc.pid, signal.SIGCONT)
            stops += 1
            time.sleep(rng.uniform(0.005, 0.040))
    finally:
        if proc.poll() is None:
            os.kill(proc.pid, signal.SIGCONT)
        out, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, err
    assert "arrived" in out and stops >= 5
    columns, comments = read_trace(str(path))
    assert_goal_speed_within_limits(columns)
    assert (columns["pan_cmd"][-1], columns["tilt_cmd"][-1]) == pytest.approx((150.0, 60.0))
    assert comments[-1].startswith("stop: done;")


OLD_MOVE_COLUMNS = ["t", "qw", "qx", "qy", "qz", "pan_cmd", "tilt_cmd", "pan_meas", "tilt_meas", "stale"]


def header(path):
    with open(path, encoding="utf-8") as handle:
        return handle.readline().strip().split(",")


@pytest.mark.slow      # over a second of CPU: `make test` runs it, `make test-fast` does not
def test_move_and_sequence_traces_append_t_sent_and_t_read(tmp_path):
    from pantilt.controller import Head
    from pantilt.controller.runtime import sim_factory

    with sim_factory.virtual_sim(sim_factory.VirtualSim(shared=True)), Head.open() as head:
        head.move_to(20, 5, trace=str(tmp_path / "move.csv"))
        head.run("patrol", passes=1, trace=str(tmp_path / "run.csv"))
    assert header(tmp_path / "move.csv") == OLD_MOVE_COLUMNS + ["t_sent", "t_read"]
    assert header(tmp_path / "run.csv") == OLD_MOVE_COLUMNS[:7] + ["step"] + OLD_MOVE_COLUMNS[7:] + ["t_sent", "t_read"]
    for name in ("move.csv", "run.csv"):
        columns, _ = read_trace(str(tmp_path / name))
        assert columns["t_sent"][0] > 0 and (np.diff(columns["t_sent"]) > 0).all()   # seconds since the start
        assert (columns["t_read"] >= columns["t_sent"]).all()
        # on virtual time the ticks come on time: t_sent is the path's t, tick for tick (the settling
        # ticks after the path sleep a period after their read: a bus time later each)
        np.testing.assert_allclose(columns["t_sent"], columns["t"] - columns["t"][0] + columns["t_sent"][0], atol=2e-3)


@pytest.mark.slow   # a live session runs on real time
def test_a_live_trace_appends_t_sent_and_t_read_after_the_targets(tmp_path):
    from pantilt.controller import Head
    from pantilt.sim.bus import SimBus

    with SimBus() as sim, Head.open(port=sim.port_path) as head:
        with head.follow(trace=str(tmp_path / "live.csv")) as live:
            live.target(10, 5)
            assert live.wait_settled(30.0)
    assert header(tmp_path / "live.csv") == OLD_MOVE_COLUMNS + ["pan_target", "tilt_target", "t_sent", "t_read"]
    columns, _ = read_trace(str(tmp_path / "live.csv"))
    assert (columns["t_read"] >= columns["t_sent"]).all() and (np.diff(columns["t_sent"]) > 0).all()
