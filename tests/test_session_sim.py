"""End to end: the `pantilt` commands moving an emulated head, checked from outside through the SDK.

A `pantilt sim` process serves the bus (so the head keeps its state between commands, like real
servos); each command runs as a user would run it, in its own process with `--port PATH`.
"""
from __future__ import annotations

import re
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from pantilt.controller.runtime.trace import read_trace
from pantilt.sim.testing import SdkClient

pytestmark = pytest.mark.slow   # subprocesses: the `pantilt` program as a user runs it (`make test-fast` skips)

CLI = [sys.executable, "-m", "pantilt.controller"]
ADDR_TORQUE_ENABLE, ADDR_MOVING, ADDR_PRESENT_POSITION = 64, 122, 132
DEG_PER_TICK = 360.0 / 4096


@pytest.fixture
def sim_port():
    """A `pantilt sim` process with the default head (pan ID 1, tilt ID 2); yields its pty path."""
    yield from _serve()


def _serve(*extra):
    proc = subprocess.Popen([*CLI, "sim", *extra], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    try:
        path = proc.stdout.readline().strip()
        assert path.startswith("/dev/"), proc.stderr.read()
        yield path
    finally:
        proc.send_signal(signal.SIGTERM)
        proc.wait(timeout=10)


def pantilt(*args, timeout=60):
    return subprocess.run([*CLI, *args], capture_output=True, text=True, timeout=timeout)


def sdk_angles_deg(port_path):
    """Present positions read by the unchanged SDK, converted by the documented default mapping."""
    with SdkClient(port_path) as sdk:
        out = {}
        for servo_id in (1, 2):
            ticks, comm, err = sdk.ph.read4ByteTxRx(sdk.port, servo_id, ADDR_PRESENT_POSITION)
            assert comm == 0 and err == 0
            out[servo_id] = (ticks - 2048) * DEG_PER_TICK
        return out


def sdk_read1(port_path, servo_id, address):
    with SdkClient(port_path) as sdk:
        value, comm, err = sdk.ph.read1ByteTxRx(sdk.port, servo_id, address)
        assert comm == 0
        return value


def test_move_to_arrives_and_the_trace_reads_back_the_target(sim_port, tmp_path):
    trace_path = tmp_path / "move.csv"
    result = pantilt("move-to", "--port", sim_port, "--pan", "30", "--tilt", "-12", "--speed", "120",
                     "--accel", "480", "--trace", str(trace_path))
    assert result.returncode == 0, result.stderr
    assert "Traceback" not in result.stderr
    angles = sdk_angles_deg(sim_port)
    assert angles[1] == pytest.approx(30.0, abs=DEG_PER_TICK)
    assert angles[2] == pytest.approx(-12.0, abs=DEG_PER_TICK)
    data, comments = read_trace(str(trace_path))
    assert {"pan_meas", "tilt_meas", "pan_cmd", "tilt_cmd"} <= data.keys()
    assert data["pan_meas"][-1] == pytest.approx(30.0, abs=0.5)
    assert data["tilt_meas"][-1] == pytest.approx(-12.0, abs=0.5)
    assert np.all(np.diff(data["t"]) > 0)
    assert comments and comments[-1].startswith("stop: done")
    # hold is the default exit policy: torque stays on, the horn holds the target
    assert sdk_read1(sim_port, 1, ADDR_TORQUE_ENABLE) == 1


def test_home_returns_to_zero_from_where_the_last_command_left_the_head(sim_port):
    assert pantilt("move-to", "--port", sim_port, "--pan", "-45", "--tilt", "20", "--speed", "150",
                   "--accel", "600").returncode == 0
    result = pantilt("home", "--port", sim_port)
    assert result.returncode == 0, result.stderr
    angles = sdk_angles_deg(sim_port)
    assert angles[1] == pytest.approx(0.0, abs=DEG_PER_TICK)
    assert angles[2] == pytest.approx(0.0, abs=DEG_PER_TICK)


def test_torque_off_exit_policy_releases_both_servos(sim_port, tmp_path):
    config = tmp_path / "head.yaml"
    text = open(_default_config_path(), encoding="utf-8").read().replace("on_exit: hold", "on_exit: torque_off")
    assert "torque_off" in text
    config.write_text(text)
    result = pantilt("move-to", "--config", str(config), "--port", sim_port, "--pan", "5", "--tilt", "5",
                     "--speed", "120")
    assert result.returncode == 0, result.stderr
    assert sdk_read1(sim_port, 1, ADDR_TORQUE_ENABLE) == 0
    assert sdk_read1(sim_port, 2, ADDR_TORQUE_ENABLE) == 0


def _default_config_path():
    from importlib.resources import files

    return str(files("pantilt.config") / "pantilt.yaml")


@pytest.mark.parametrize("signum, exit_code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_signal_mid_move_stops_the_head_short_of_the_target(sim_port, tmp_path, signum, exit_code):
    trace_path = tmp_path / "interrupted.csv"
    proc = subprocess.Popen([*CLI, "move-to", "--port", sim_port, "--pan", "170", "--tilt", "0",
                             "--speed", "40", "--accel", "160", "--trace", str(trace_path)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    _wait_for_rows(trace_path, rows=60, proc=proc)
    proc.send_signal(signum)
    _, stderr = proc.communicate(timeout=30)
    assert proc.returncode == exit_code, stderr
    assert "Traceback" not in stderr
    assert signal.Signals(signum).name in stderr
    assert len(stderr.strip().splitlines()) == 1
    time.sleep(0.3)
    assert sdk_read1(sim_port, 1, ADDR_MOVING) == 0
    pan_deg = sdk_angles_deg(sim_port)[1]
    assert 5.0 < pan_deg < 160.0
    data, comments = read_trace(str(trace_path))
    assert signal.Signals(signum).name in comments[-1]
    assert data["pan_cmd"][-1] == pytest.approx(pan_deg, abs=1.0)


def test_overload_mid_move_names_the_servo_and_the_way_out(tmp_path):
    for port in _serve("--fault", "overload:2@1.5"):
        result = pantilt("move-to", "--port", port, "--pan", "120", "--tilt", "60", "--speed", "30",
                         "--accel", "120", "--trace", str(tmp_path / "t.csv"))
        assert result.returncode == 1, result.stderr
        assert "Traceback" not in result.stderr
        message = result.stderr.lower()
        assert "servo 2" in message and "overload" in message
        assert "pantilt reboot 2" in message
        _, comments = read_trace(str(tmp_path / "t.csv"))
        assert "overload" in comments[-1].lower()


def _wait_for_rows(path, rows, proc, timeout_s=30.0):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise AssertionError(f"command ended early: {proc.stderr.read()}")
        if path.exists() and sum(1 for _ in open(path)) > rows:
            return
        time.sleep(0.02)
    raise AssertionError(f"trace {path} did not reach {rows} rows")


def test_quaternion_move_reports_the_dropped_roll_and_points_the_boresight(sim_port):
    from scipy.spatial.transform import Rotation

    w, x, y, z = 0.9239, 0.1, -0.3827, 0.0
    result = pantilt("move-to", "--port", sim_port, "--quat", str(w), str(x), str(y), str(z), "--speed", "120")
    assert result.returncode == 0, result.stderr
    # independent reference: q = Rz(pan) Ry(-tilt) Rx(roll) is scipy's intrinsic ZYX (yaw, pitch, roll)
    yaw, pitch, roll = Rotation.from_quat([x, y, z, w]).as_euler("ZYX", degrees=True)
    dropped = float(re.search(r"Dropped ([\d.]+) deg of roll", result.stdout).group(1))
    assert dropped == pytest.approx(abs(roll), abs=0.1)
    angles = sdk_angles_deg(sim_port)
    assert angles[1] == pytest.approx(yaw, abs=0.2)
    assert angles[2] == pytest.approx(-pitch, abs=0.2)
