"""`pantilt status / scan / torque / reboot` as a user runs them: exit codes, output, no tracebacks.

The emulator serving a pty runs in this test process; the command runs in a subprocess on it.
"""
import json
import re
import subprocess
import sys

import pytest

from pantilt.drivers.transport import open_port
from pantilt.sim.bus import SimBus
from pantilt.sim.servo import ServoSpec

pytestmark = pytest.mark.slow   # subprocesses: the `pantilt` program as a user runs it (`make test-fast` skips)


def pantilt(*args, timeout=60):
    result = subprocess.run([sys.executable, "-m", "pantilt.controller", *args],
                            capture_output=True, text=True, timeout=timeout)
    assert "Traceback" not in result.stderr, result.stderr
    return result


@pytest.fixture
def sim():
    with SimBus() as bus:
        yield bus


def test_status_on_embedded_sim():
    result = pantilt("status", "--sim")
    assert result.returncode == 0, result.stderr
    lines = result.stdout.splitlines()
    assert lines[0].startswith("bus sim (/dev/pts/")
    assert lines[1].split()[:5] == ["ID", "joint", "model", "fw", "torque"]
    assert lines[2].split()[:3] == ["1", "pan", "XM430-W350"]
    assert lines[3].split()[:3] == ["2", "tilt", "XM430-W350"]


def test_status_json_on_a_pty(sim):
    sim.servo(1).move_horn_ticks(1024)      # pan turned by hand to +90 deg
    result = pantilt("status", "--json", "--port", sim.port_path)
    assert result.returncode == 0, result.stderr
    document = json.loads(result.stdout)
    assert document["ok"] is True and document["device"] == sim.port_path
    pan, tilt = document["servos"]
    assert (pan["servo_id"], pan["joint"], pan["torque_on"]) == (1, "pan", False)
    assert pan["angle_deg"] == pytest.approx(90.0)
    assert pan["temperature_c"] == sim.servo(1).read_register("Present Temperature")
    assert pan["voltage_v"] == pytest.approx(sim.servo(1).read_register("Present Input Voltage") / 10)
    assert pan["counters"] == {"retries": 0, "crc_errors": 0, "timeouts": 0}
    assert tilt["hardware_errors"] == []


def test_status_with_hardware_error_then_reboot(sim):
    sim.servo(2).inject_hardware_error("overload")
    result = pantilt("status", "--port", sim.port_path)
    assert result.returncode == 1
    assert "overload" in result.stdout
    assert "servo 2 (tilt) hardware error: overload; run `pantilt reboot 2`" in result.stderr
    result = pantilt("reboot", "2", "--port", sim.port_path)
    assert result.returncode == 0, result.stderr
    assert "servo 2 rebooted" in result.stdout
    assert sim.servo(2).read_register("Hardware Error Status") == 0
    assert pantilt("status", "--port", sim.port_path).returncode == 0


def test_status_with_a_missing_servo():
    with SimBus([ServoSpec(1)]) as sim:
        result = pantilt("status", "--port", sim.port_path)
    assert result.returncode == 1
    assert "no reply" in result.stdout
    assert "servo 2 (tilt) does not answer" in result.stderr


def test_status_with_the_wrong_model():
    with SimBus([ServoSpec(1, "XL430-W250"), ServoSpec(2)]) as sim:
        result = pantilt("status", "--json", "--port", sim.port_path)
    assert result.returncode == 1
    assert json.loads(result.stdout)["servos"][0]["reported_model"] == "XL430-W250"
    assert "servo 1 (pan) is XL430-W250, configured as XM430-W350" in result.stderr


def test_scan_embedded_and_pty():
    result = pantilt("scan", "--sim")
    assert result.returncode == 0, result.stderr
    assert "2 servos on the embedded simulated bus at 1000000 baud" in result.stdout
    with SimBus([ServoSpec(5, "XL430-W250", firmware=46)]) as sim:
        result = pantilt("scan", "--port", sim.port_path, "--baud", "1000000")
        firmware = sim.servo(5).read_register("Firmware Version")      # what the servo itself holds
    assert result.returncode == 0, result.stderr
    rows = [line.split() for line in result.stdout.splitlines()[2:]]
    assert firmware == 46
    assert rows == [["5", "XL430-W250", "1060", str(firmware), "2.0"]]      # the protocol it answered on


ALL_BAUD_RATES = {9600, 57600, 115200, 1_000_000, 2_000_000, 3_000_000, 4_000_000}   # X-series, e-Manual


@pytest.mark.parametrize("baud, first", [(1_000_000, 57600), (57600, 4_000_000)])
def test_scan_of_an_empty_bus_exits_1_and_suggests_the_rates_not_tried(baud, first):
    with SimBus([]) as sim:
        result = pantilt("scan", "--port", sim.port_path, "--baud", str(baud))
    assert result.returncode == 1
    line, = result.stdout.splitlines()
    assert line.startswith(f"no servo answers on {sim.port_path} at {baud} baud")
    hint = line.split("try --baud ", 1)[1]
    suggested = [int(word) for word in re.findall(r"\d+", hint)]
    assert suggested[0] == first
    assert sorted(suggested) == sorted(ALL_BAUD_RATES - {baud})      # each other rate once
    assert ("factory default" in hint) == (baud != 57600)


def test_torque_on_and_off(sim):
    result = pantilt("torque", "on", "--port", sim.port_path)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "torque on: pan (ID 1), tilt (ID 2)"
    assert [sim.servo(i).read_register("Torque Enable") for i in (1, 2)] == [1, 1]
    assert pantilt("torque", "off", "--port", sim.port_path).returncode == 0
    assert [sim.servo(i).read_register("Torque Enable") for i in (1, 2)] == [0, 0]


def test_port_busy_is_reported_at_once(sim):
    holder = open_port(sim.port_path, 1_000_000)
    try:
        result = pantilt("torque", "on", "--port", sim.port_path)
    finally:
        holder.close()
    assert result.returncode == 1
    assert result.stderr.strip() == (f"pantilt torque: error: port busy: {sim.port_path} is in use by "
                                     "another program (another pantilt?); only one controller may use a bus")
    assert sim.servo(1).read_register("Torque Enable") == 0


@pytest.mark.parametrize("args, code, text", [
    (("status", "--port", "/dev/pantilt-no-such-port"), 1,
     "cannot open port /dev/pantilt-no-such-port: no such device"),
    # pyserial's own text ("could not open port /tmp: [Errno 21] ...") is not repeated around the reason
    (("status", "--port", "/tmp"), 1, "error: cannot open port /tmp: Is a directory\n"),
    (("reboot", "300"), 2, "argument ID: expected a servo ID 0..252, got '300'"),
    (("reboot", "--sim", "9"), 1, "no servo answers at ID 9"),
    (("torque", "sideways"), 2, "invalid choice: 'sideways'"),
    (("scan", "--baud", "12345"), 2, "argument --baud: expected one of 9600"),
    (("status", "--sim", "--port", "/dev/x"), 2, "not allowed with argument"),
    (("status", "--config", "/nonexistent/head.yaml"), 2, "/nonexistent/head.yaml: configuration file not found"),
])
def test_errors_are_one_line(args, code, text):
    result = pantilt(*args)
    assert result.returncode == code, result.stderr
    assert text in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1


def test_config_error_in_a_file_names_file_and_line(tmp_path):
    path = tmp_path / "head.yaml"
    path.write_text("bus:\n  port: sim\n  baudrate: 57600\n")
    result = pantilt("status", "--config", str(path))
    assert result.returncode == 2
    assert f"{path}:3: unknown key 'bus.baudrate'; did you mean 'baud_rate'?" in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1
