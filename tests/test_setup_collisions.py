"""Several servos answering as one ID, at whatever ID and baud rate they share (two servos set up
alike elsewhere, or new AX-12As at ID 1 at 1 Mbps), recognised by `pantilt setup` and set up one at
a time; the emulator plays it (`pantilt.sim.factory_new.collide`, `pantilt sim --collide ID`).
Checked with the SDK's own PacketHandler as an independent client of the emulator; register values
are the e-Manual's: X-series Baud Rate 1 = 57600, 2 = 115200, 3 = 1 Mbps; Protocol 1.0 Baud Rate
2 Mbps / (value + 1): 1 = 1 Mbps, 16 = 115200, 34 = 57600."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from cli_run import run_in_process
from dynamixel_sdk import COMM_SUCCESS, PacketHandler

from pantilt.controller.runtime import sim_factory
from pantilt.drivers.transport import open_link
from pantilt.sim.factory_new import collide
from pantilt.sim.servo import ServoSpec
from pantilt.sim.servo1 import ServoSpec1
from pantilt.sim.virtual import VirtualBus

AX12 = Path(__file__).parent.parent / "config" / "ax12_head.yaml"
ANSWERS = {
    "pan_alone": {"hand": "tilt unplug"}, "tilt_connected": {"hand": "tilt plug"},
    "turned_left": {"hand": "pan 20"}, "turned_up": {"hand": "tilt 15"}, "zero": {"hand": "pan -10, tilt -27"},
    "pan_left_end": {"hand": "pan 100"}, "pan_right_end": {"hand": "pan -190"},
    "tilt_up_end": {"hand": "tilt 70"}, "tilt_down_end": {"hand": "tilt -100"}, "trial_move": "n",
}


def sdk_ping(bus, baud_rate: int, servo_id: int, protocol: int) -> int:
    """The SDK's PING of `servo_id` (its result code)."""
    link = open_link(bus, baud_rate, protocol=protocol)
    try:
        _, result, _ = PacketHandler(float(protocol)).ping(link.port, servo_id)
        return result
    finally:
        link.close()


def sdk_read1(bus, baud_rate: int, servo_id: int, address: int, protocol: int) -> int:
    link = open_link(bus, baud_rate, protocol=protocol)
    try:
        value, result, _ = PacketHandler(float(protocol)).read1ByteTxRx(link.port, servo_id, address)
        assert result == COMM_SUCCESS
        return value
    finally:
        link.close()


@pytest.mark.parametrize("spec, protocol", [(ServoSpec, 2), (lambda sid: ServoSpec1(sid, "AX-12A"), 1)])
def test_the_emulator_garbles_two_servos_at_one_id_until_one_is_unplugged(spec, protocol):
    with VirtualBus([spec(1), spec(2)], baud_rate=115200, match_baud=True) as bus:
        collide(bus, 3)
        assert [servo.servo_id for servo in bus.servos] == [3, 3]
        assert sdk_ping(bus, 115200, 3, protocol) != COMM_SUCCESS          # a garbled reply, not a servo
        assert sdk_ping(bus, 115200, 1, protocol) != COMM_SUCCESS          # nobody left at the old IDs
        bus.servos[1].unplug()
        assert sdk_ping(bus, 115200, 3, protocol) == COMM_SUCCESS


# (the configuration emulated, the ID shared, the Baud Rate register value, its bit rate, the message)
CASES = [
    (None, 3, 2, 115200, "Several servos answer as ID 3 at 115200 baud"),        # X-series, set up alike
    (None, 1, 3, 1_000_000, "Several servos answer as ID 1 at 1000000 baud"),    # X-series at 1 Mbps
    (AX12, 5, 34, 57600, "Several servos answer as ID 5 at 57600 baud"),         # AX-12A, set up alike
    (AX12, 1, 1, 1_000_000, "Several servos answer as ID 1 at 1000000 baud"),    # AX-12A out of the box
]


@pytest.mark.parametrize("config, shared_id, baud_value, baud_rate, message", CASES)
def test_a_collision_at_any_id_and_baud_rate_is_set_up_one_servo_at_a_time(tmp_path, config, shared_id, baud_value,
                                                                          baud_rate, message):
    protocol = 1 if config else 2

    def sharing(bus):
        collide(bus, shared_id)
        for servo in bus.servos:
            servo.write_register("Baud Rate", baud_value)

    answers = tmp_path / "a.yaml"
    answers.write_text("".join(f"{key}: {json.dumps(value)}\n" for key, value in ANSWERS.items()))
    out = tmp_path / "head.yaml"
    with sim_factory.virtual_sim(sim_factory.VirtualSim(prepare=sharing)) as sim:
        result = run_in_process("setup", "--sim", *(["--config", config] if config else []),
                                "--answers", answers, "--out", out)
        assert result.returncode == 0, result.stderr + result.stdout
        assert message in result.stdout
        bus = sim.bus.start()
        assert [servo.servo_id for servo in bus.servos] == [1, 2]
        for servo_id in (1, 2):       # at 1 Mbps now (the default answer), the SDK's view
            assert sdk_ping(bus, 1_000_000, servo_id, protocol) == COMM_SUCCESS
            assert sdk_read1(bus, 1_000_000, servo_id, 4 if protocol == 1 else 8, protocol) == (1 if protocol == 1
                                                                                                 else 3)
        bus.close()
    config_read = yaml.safe_load(out.read_text())
    assert config_read["bus"]["protocol"] == float(protocol)
    assert (config_read["joints"]["pan"]["servo_id"], config_read["joints"]["tilt"]["servo_id"]) == (1, 2)


@pytest.mark.slow       # a process of its own on a pty, the SDK's real timeouts
@pytest.mark.contract
def test_pantilt_sim_collide_serves_every_servo_at_that_id():
    from pantilt.sim.testing import SdkClient

    command = [sys.executable, "-m", "pantilt.controller", "sim", "--config", str(AX12), "--collide", "3"]
    proc = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        pty = proc.stdout.readline().strip()
        with SdkClient(pty, 1_000_000) as sdk:
            sdk.ph = PacketHandler(1.0)
            assert sdk.ph.ping(sdk.port, 3)[1] != COMM_SUCCESS
            assert sdk.ph.ping(sdk.port, 1)[1] != COMM_SUCCESS
    finally:
        proc.send_signal(2)
        assert proc.wait(timeout=20) == 0
        banner = proc.stderr.read()
        proc.stdout.close()
        proc.stderr.close()
    assert "pan ID 3 AX-12A, tilt ID 3 AX-12A" in banner
