"""A planned move stopped mid-way through the real loop on the virtual bus brakes on its path
(issue 23 item 3): read from the trace (`t_sent`, `pan_cmd`, `tilt_cmd`), the stop's time and
distance match the closed form for the joint limits, the boresight stays on the great circle's
plane, and both joints come to rest at the same row.

The closed form (derived in test_path_brake.py): from speed v at zero acceleration with
acceleration limit a and jerk limit j, t = v/a + a/j and d = v^2/(2a) + v a/(2j) when v >= a^2/j,
else t = 2 sqrt(v/j), d = v sqrt(v/j); no jerk limit: t = v/a, d = v^2/(2a). The trace has six
decimals: positions are compared to 1e-4 deg, and the stop ends at the first tick at or after t
(its last step may be below the trace's rounding: one tick early).

Speeds are taken over `t_sent`; accelerations over the rows' own period (the `t` column): the loop
starts the stop's tick schedule when it decides to stop, so the first stop row comes the tick's bus
time (~0.8 ms here) later than a period, which second differences over `t_sent` would read as a
spike of a few hundred deg/s^2 at that one row.
"""
from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from closed_forms import closed_form_stop
from conftest import head_on, virtual_started_head

from pantilt.controller.errors import MotionInterrupted
from pantilt.controller.motion.planner import plan_move
from pantilt.controller.motion.targets import JointTarget
from pantilt.controller.runtime import sim_factory
from pantilt.controller.runtime.control_loop import ControlLoop
from pantilt.controller.runtime.stop_token import StopToken
from pantilt.controller.runtime.trace import TIMING_COLUMNS, TraceWriter, read_trace, trace_columns

RATE_HZ = 100.0
STILL_DEG = 2e-6          # a step of the trace below this is its rounding: at rest


def head_with_jerk(jerk):
    head = head_on(sim_factory.SIM_PORT)
    return replace(head, motion=replace(head.motion, jerk_dps3=jerk))


def run_and_stop(head, plan, stop_at_tick, path):
    """Run `plan` through the loop on a virtual head, stop it (the token) after `stop_at_tick`
    ticks; the trace's columns."""
    token = StopToken()

    def progress(tick):
        if tick.index >= stop_at_tick:
            token.stop()

    with virtual_started_head(head=head) as vh, \
            TraceWriter(path, trace_columns(with_measured=True) + TIMING_COLUMNS) as trace:
        loop = ControlLoop(head, vh.bus, trace=trace, clock=vh.bus.clock, sleep=vh.bus.sleep,
                           stop_token=token, progress=progress)
        with pytest.raises(MotionInterrupted):
            loop.run(plan)
    columns, _ = read_trace(path)
    return columns


def stop_rows(columns, plan):
    """(first row of the stop: the last plan sample sent, row where it is at rest)."""
    pan = columns["pan_cmd"]
    on_plan = np.abs(pan - plan.pan_deg[1:pan.size + 1]) < 1e-6     # row r sent sample r + 1
    first = int(np.flatnonzero(~on_plan)[0]) - 1
    moving = np.flatnonzero(np.abs(np.diff(pan)) > STILL_DEG)
    return first, int(moving[-1]) + 1


def assert_within_joint_limits(head, columns, first):
    """From the row before the stop on: speeds over t_sent, accelerations over the rows' period,
    within each joint's limits (1e-3 and 1 % for the trace's rounding)."""
    period_s = float(np.median(np.diff(columns["t"])))
    for joint, name in ((head.pan, "pan_cmd"), (head.tilt, "tilt_cmd")):
        angle = columns[name][first - 1:]
        speeds = np.diff(angle) / np.diff(columns["t_sent"][first - 1:])
        assert np.abs(speeds).max() <= joint.max_velocity_dps * (1 + 1e-3)
        accels = np.diff(angle, 2) / period_s ** 2
        assert np.abs(accels).max() <= joint.max_accel_dps2 * 1.01


@pytest.mark.parametrize("jerk", [None, 2000.0, 20000.0])
def test_a_stop_mid_way_along_the_equator_takes_the_closed_form_time_and_distance(jerk, tmp_path):
    head = head_with_jerk(jerk)
    plan = plan_move(head, 0.0, 0.0, JointTarget(170.0, 0.0), speed_dps=90.0, accel_dps2=360.0,
                     rate_hz=RATE_HZ, jerk_dps3=jerk)
    columns = run_and_stop(head, plan, plan.n_samples // 2, str(tmp_path / "stop.csv"))
    first, rest = stop_rows(columns, plan)
    assert plan.n_samples // 3 < first < plan.n_samples * 2 // 3          # mid-way, at cruise
    speed = float(np.diff(plan.pan_deg)[first] * RATE_HZ)
    assert speed == pytest.approx(90.0, rel=1e-2)
    t_s, d_deg = closed_form_stop(speed, head.pan.max_accel_dps2, jerk)
    t_sent, pan = columns["t_sent"], columns["pan_cmd"]
    assert pan[rest] - pan[first] == pytest.approx(d_deg, abs=1e-4)
    assert abs((t_sent[rest] - t_sent[first]) - t_s) < 1 / RATE_HZ + 1e-6
    np.testing.assert_allclose(columns["tilt_cmd"], 0.0, atol=1e-6)
    assert_within_joint_limits(head, columns, first)


def test_a_great_circle_stopped_mid_way_stays_on_its_plane_and_both_joints_rest_together(tmp_path):
    jerk = 5000.0
    head = head_with_jerk(jerk)
    plan = plan_move(head, 0.0, 0.0, JointTarget(120.0, 50.0), speed_dps=90.0, accel_dps2=360.0,
                     rate_hz=RATE_HZ, jerk_dps3=jerk)
    assert not plan.route
    columns = run_and_stop(head, plan, plan.n_samples // 2, str(tmp_path / "stop.csv"))
    first, rest = stop_rows(columns, plan)
    assert first < rest < columns["pan_cmd"].size
    pan, tilt = np.radians(columns["pan_cmd"]), np.radians(columns["tilt_cmd"])
    boresight = np.stack([np.cos(tilt) * np.cos(pan), np.cos(tilt) * np.sin(pan), np.sin(tilt)], axis=1)
    ends = np.radians([[plan.pan_deg[0], plan.tilt_deg[0]], [plan.pan_deg[-1], plan.tilt_deg[-1]]])
    end_vectors = np.stack([np.cos(ends[:, 1]) * np.cos(ends[:, 0]), np.cos(ends[:, 1]) * np.sin(ends[:, 0]),
                            np.sin(ends[:, 1])], axis=1)
    normal = np.cross(end_vectors[0], end_vectors[1])
    normal /= np.linalg.norm(normal)
    off_deg = np.degrees(np.arcsin(np.abs(boresight @ normal)))
    assert off_deg.max() < 0.01
    last_moving = [int(np.flatnonzero(np.abs(np.diff(columns[name])) > STILL_DEG)[-1])
                   for name in ("pan_cmd", "tilt_cmd")]
    assert last_moving[0] == last_moving[1]             # both joints at rest at the same row
    assert_within_joint_limits(head, columns, first)
