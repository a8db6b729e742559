"""The wire tier: the installed `pantilt` program on a real serial bus, checked through the
unchanged dynamixel-sdk. By default the bus is a fresh emulator's pty; with PANTILT_TEST_PORT (and
PANTILT_TEST_CONFIG for a head other than the packaged one) the same tests run on that port:
`PANTILT_TEST_PORT=/dev/ttyUSB0 make test-hardware` checks a real head with the project's own
tests (ping, scan, status, torque, move, home, a refusal that changes nothing).

Nothing here reaches into the emulator (no injected faults, no registers read behind the bus): what
a test knows of the servos it reads over the wire with the SDK, or from another pantilt command.
The moves are small, slow and inside the configured limits; a test that switches the torque off
leaves the head limp (a tilt joint may sag under its load).
"""
from __future__ import annotations

import contextlib
import json
import subprocess
import sys
from pathlib import Path

import pytest

from pantilt.controller.runtime.trace import read_trace
from pantilt.drivers.control_table import load_model, model_number_of
from pantilt.sim.testing import SdkClient

pytestmark = [pytest.mark.hardware, pytest.mark.contract, pytest.mark.slow]

ENTRY_POINT = Path(sys.executable).with_name("pantilt")     # the console script pip installed
PROGRAM_S = 120.0        # generous: a loaded 2-core machine, or a slow bus


def pantilt(config, *args) -> subprocess.CompletedProcess:
    """The installed `pantilt` with the head's --config flags (none: the packaged head)."""
    flags, _ = config
    done = subprocess.run([str(ENTRY_POINT), *args, *flags], capture_output=True, text=True, timeout=PROGRAM_S)
    assert "Traceback" not in done.stderr + done.stdout, done.stderr
    return done


@contextlib.contextmanager
def sdk_on(port: str, head):
    """The SDK's own PortHandler and PacketHandler, at the head's baud rate and protocol."""
    from dynamixel_sdk import PacketHandler

    with SdkClient(port, head.bus.baud_rate) as sdk:
        sdk.ph = PacketHandler(float(head.bus.protocol))
        yield sdk


def register(sdk, joint, name: str) -> int:
    """A register of `joint`'s servo read with the SDK (its address from the SDK's control table)."""
    from dynamixel_sdk import COMM_SUCCESS

    address, size = load_model(joint.model).registers[name]
    read = {1: sdk.ph.read1ByteTxRx, 2: sdk.ph.read2ByteTxRx, 4: sdk.ph.read4ByteTxRx}[size]
    value, comm, _error = read(sdk.port, joint.servo_id, address)
    assert comm == COMM_SUCCESS, f"servo {joint.servo_id}: {name}: {sdk.ph.getTxRxResult(comm)}"
    return value


def inside(joint, angle_deg: float) -> float:
    """`angle_deg`, moved into the joint's limits with a 5 deg margin."""
    return min(max(angle_deg, joint.min_deg + 5.0), joint.max_deg - 5.0)


def status_angles(wire_port, wire_config) -> dict[str, float]:
    done = pantilt(wire_config, "status", "--json", "--port", wire_port)
    assert done.returncode == 0, done.stderr
    return {servo["joint"]: servo["angle_deg"] for servo in json.loads(done.stdout)["servos"]}


def test_the_sdk_pings_every_configured_servo(wire_port, wire_config):
    from dynamixel_sdk import COMM_SUCCESS

    _, head = wire_config
    with sdk_on(wire_port, head) as sdk:
        for joint in head.joints:
            model_number, comm, _error = sdk.ph.ping(sdk.port, joint.servo_id)
            assert comm == COMM_SUCCESS, f"servo {joint.servo_id}: {sdk.ph.getTxRxResult(comm)}"
            assert model_number == model_number_of(joint.model), joint


def test_scan_finds_the_configured_servos_and_ids_limits_it(wire_port, wire_config):
    _, head = wire_config
    rows = lambda done: {int(line.split()[0]): line.split() for line in done.stdout.splitlines()[2:]}
    full = pantilt(wire_config, "scan", "--port", wire_port)          # every ID, both protocols
    assert full.returncode == 0, full.stderr
    ids = ",".join(str(joint.servo_id) for joint in head.joints)
    limited = pantilt(wire_config, "scan", "--port", wire_port, "--ids", ids)
    assert limited.returncode == 0, limited.stderr
    assert set(rows(limited)) == {joint.servo_id for joint in head.joints}
    for joint in head.joints:
        for found in (rows(full), rows(limited)):
            servo_id, model, number, _firmware, protocol = found[joint.servo_id]
            assert (model, int(number), protocol) == (joint.model, model_number_of(joint.model),
                                                      f"{int(head.bus.protocol)}.0")


def test_status_json_reads_both_joints_inside_their_limits(wire_port, wire_config):
    _, head = wire_config
    done = pantilt(wire_config, "status", "--json", "--port", wire_port)
    assert done.returncode == 0, done.stderr
    document = json.loads(done.stdout)
    assert document["ok"] is True and document["device"] == wire_port
    for servo, joint in zip(document["servos"], head.joints):
        assert (servo["servo_id"], servo["joint"], servo["model"]) == (joint.servo_id, joint.name, joint.model)
        assert joint.min_deg - 1.0 <= servo["angle_deg"] <= joint.max_deg + 1.0
        assert servo["hardware_errors"] == []


def test_torque_on_and_off_reach_the_servos(wire_port, wire_config):
    _, head = wire_config
    for state, value in (("on", 1), ("off", 0)):
        done = pantilt(wire_config, "torque", state, "--port", wire_port)
        assert done.returncode == 0, done.stderr
        with sdk_on(wire_port, head) as sdk:
            assert [register(sdk, joint, "Torque Enable") for joint in head.joints] == [value] * len(head.joints)


def test_move_to_arrives_and_status_reads_the_pose(wire_port, wire_config, tmp_path):
    _, head = wire_config
    pan_deg, tilt_deg = inside(head.pan, 10.0), inside(head.tilt, 5.0)
    trace = tmp_path / "move.csv"
    done = pantilt(wire_config, "move-to", "--port", wire_port, "--pan", f"{pan_deg:g}", "--tilt", f"{tilt_deg:g}",
                   "--speed", "20", "--trace", str(trace))
    assert done.returncode == 0, done.stderr
    assert "arrived" in done.stdout
    data, comments = read_trace(str(trace))
    tolerance_deg = head.motion.settle_tolerance_deg
    assert abs(data["pan_meas"][-1] - pan_deg) <= tolerance_deg
    assert abs(data["tilt_meas"][-1] - tilt_deg) <= tolerance_deg
    assert comments[-1].startswith("stop: done")
    if all(joint.on_exit == "hold" for joint in head.joints):      # held there: another command reads it
        angles = status_angles(wire_port, wire_config)
        assert angles["pan"] == pytest.approx(pan_deg, abs=tolerance_deg)
        assert angles["tilt"] == pytest.approx(tilt_deg, abs=tolerance_deg)


def test_home_returns_to_zero(wire_port, wire_config, tmp_path):
    _, head = wire_config
    away = pantilt(wire_config, "move-to", "--port", wire_port, "--pan", f"{inside(head.pan, -15.0):g}",
                   "--tilt", f"{inside(head.tilt, 5.0):g}", "--speed", "30")
    assert away.returncode == 0, away.stderr
    trace = tmp_path / "home.csv"
    done = pantilt(wire_config, "home", "--port", wire_port, "--speed", "30", "--trace", str(trace))
    assert done.returncode == 0, done.stderr
    data, _ = read_trace(str(trace))
    tolerance_deg = head.motion.settle_tolerance_deg
    assert abs(data["pan_meas"][-1]) <= tolerance_deg and abs(data["tilt_meas"][-1]) <= tolerance_deg


def test_a_move_beyond_the_limits_is_one_line_exit_2_and_moves_nothing(wire_port, wire_config):
    _, head = wire_config
    with sdk_on(wire_port, head) as sdk:
        goals_before = [register(sdk, joint, "Goal Position") for joint in head.joints]
        torque_before = [register(sdk, joint, "Torque Enable") for joint in head.joints]
    done = pantilt(wire_config, "move-to", "--port", wire_port, "--pan", f"{head.pan.max_deg + 10:g}", "--tilt", "0")
    assert done.returncode == 2
    assert "above the pan limit" in done.stderr and len(done.stderr.strip().splitlines()) == 1
    with sdk_on(wire_port, head) as sdk:
        assert [register(sdk, joint, "Goal Position") for joint in head.joints] == goals_before
        assert [register(sdk, joint, "Torque Enable") for joint in head.joints] == torque_before
