"""The emulator as a head out of the box (`pantilt.sim.factory_new`: every servo at ID 1, 57600
baud, replies colliding) and the hand that turns it (`pantilt.sim.hand`, `hand_socket`), checked
with the unchanged dynamixel-sdk and the codec of `pantilt.dynamixel` as the references."""
from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys

import pytest
from cli_run import run_in_process
from dynamixel_sdk import COMM_SUCCESS

from pantilt.dynamixel import packet2
from pantilt.sim.bus import SimBus
from pantilt.sim.factory_new import FACTORY_BAUD_RATE, factory_new
from pantilt.sim.hand import Hand, HandError
from pantilt.sim.hand_socket import HandServer
from pantilt.sim.servo import ServoSpec
from pantilt.sim.testing import SdkClient
from pantilt.sim.virtual import VirtualBus

PING, TORQUE_ENABLE, ID_ADDRESS, PRESENT_POSITION = 0x01, 64, 7, 132
TICKS_PER_DEG = 4096 / 360


def new_head(bus_class=SimBus, **kwargs):
    bus = bus_class([ServoSpec(1, position_ticks=2048), ServoSpec(2, position_ticks=1000)],
                    baud_rate=FACTORY_BAUD_RATE, **kwargs)
    return factory_new(bus)


@pytest.mark.slow     # a pty and the SDK's real timeouts
def test_two_new_servos_garble_each_others_replies_until_one_is_unplugged():
    with new_head() as bus, SdkClient(bus.port_path, FACTORY_BAUD_RATE) as sdk:
        assert [s.servo_id for s in bus.servos] == [1, 1]
        assert [s.baud_value for s in bus.servos] == [1, 1]           # 57600 (e-Manual: value 1)
        _, comm, _ = sdk.ph.ping(sdk.port, 1)
        assert comm != COMM_SUCCESS                                    # a corrupt reply, not a servo
        bus.servos[1].unplug()                                        # one at a time, as the wizard asks
        assert sdk.ph.ping(sdk.port, 1)[:2] == (1020, COMM_SUCCESS)
        assert sdk.ph.write1ByteTxRx(sdk.port, 1, TORQUE_ENABLE, 0)[0] == COMM_SUCCESS
        assert sdk.ph.write1ByteTxRx(sdk.port, 1, ID_ADDRESS, 2)[0] == COMM_SUCCESS
        bus.servos[1].replug()
        assert sdk.ph.ping(sdk.port, 1)[:2] == (1020, COMM_SUCCESS)   # the other one, alone at ID 1 now
        assert sdk.ph.ping(sdk.port, 2)[:2] == (1020, COMM_SUCCESS)
        found, comm = sdk.ph.broadcastPing(sdk.port)
        assert comm == COMM_SUCCESS and sorted(found) == [1, 2]


def test_a_collided_reply_holds_both_replies_bytes_interleaved():
    with new_head(VirtualBus) as bus:
        bus.write(packet2.encode_instruction(1, PING))
        bus.wait(bus.clock.now() + 0.1)
        got = bus.read(4096)
    one_reply = packet2.encode_status(1, 0, bytes((0xFC, 0x03, 48)))     # XM430-W350 1020, firmware 48
    assert got == bytes(b for pair in zip(one_reply, one_reply) for b in pair)   # every byte twice


def test_the_hand_turns_a_limp_servo_and_not_a_holding_one():
    with new_head(VirtualBus) as bus:
        hand = Hand(bus, ("pan", "tilt"))
        hand.turn_deg("tilt", -30)
        assert bus.servos[1].read_register("Present Position") == pytest.approx(1000 - 30 * TICKS_PER_DEG, abs=1)
        bus.servos[0].write_register("Torque Enable", 1)
        with pytest.raises(HandError, match="pan: servo 1: torque is on"):
            hand.turn_deg("pan", 10)
        assert bus.servos[0].read_register("Present Position") == 2048
        hand.apply({"joint": "tilt", "plug": False})
        assert not bus.servos[1].plugged
        for bad, text in [({"joint": "roll", "turn_deg": 1}, "no servo named 'roll'"),
                          ({"joint": "pan", "turn_deg": "x"}, "turn_deg: expected a number"),
                          ({"joint": "pan", "turn_deg": 1e9}, "within +-720"),
                          ({"joint": "pan", "plug": 1}, "plug: expected true or false"),
                          ({"joint": "pan"}, "expected one of turn_deg, plug"), ([], "expected {")]:
            with pytest.raises(HandError, match=text.replace("+", r"\+").replace("{", r"\{")):
                hand.apply(bad)


def _talk(path, *lines):
    with socket.socket(socket.AF_UNIX) as client:
        client.settimeout(30)
        client.connect(path)
        with client.makefile("r") as reader:
            answers = []
            for line in lines:
                client.sendall(line.encode() + b"\n")
                answers.append(json.loads(reader.readline()))
        return answers


def test_the_hand_socket_answers_each_line_and_survives_nonsense(tmp_path):
    path = str(tmp_path / "hand.sock")
    with new_head() as bus, HandServer(Hand(bus, ("pan", "tilt")), path):
        answers = _talk(path, '{"joint": "pan", "turn_deg": 45}', "not json", '{"joint": "x", "plug": true}',
                        '{"joint": "tilt", "plug": false}', "[" * 4000)
        assert answers[0] == {"ok": True} and answers[3] == {"ok": True}
        assert "not a JSON object" in answers[4]["error"]
        assert "not a JSON object" in answers[1]["error"] and "no servo named 'x'" in answers[2]["error"]
        assert bus.servos[0].read_register("Present Position") == pytest.approx(2048 + 45 * TICKS_PER_DEG, abs=1)
        assert not bus.servos[1].plugged
    assert not os.path.lexists(path)


@pytest.mark.slow
@pytest.mark.contract
def test_pantilt_sim_factory_new_with_a_hand(tmp_path):
    path = str(tmp_path / "hand.sock")
    proc = subprocess.Popen([sys.executable, "-m", "pantilt.controller", "sim", "--factory-new", "--hand", path],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        pty = proc.stdout.readline().strip()
        assert pty.startswith("/dev/pts/"), proc.stderr.read()
        with SdkClient(pty, FACTORY_BAUD_RATE) as sdk:
            assert sdk.ph.ping(sdk.port, 1)[1] != COMM_SUCCESS               # pan and tilt, both ID 1
            assert _talk(path, '{"joint": "tilt", "plug": false}', '{"joint": "pan", "turn_deg": 30}') == [
                {"ok": True}, {"ok": True}]
            assert sdk.ph.ping(sdk.port, 1)[:2] == (1020, COMM_SUCCESS)
            position, comm, _ = sdk.ph.read4ByteTxRx(sdk.port, 1, PRESENT_POSITION)
            assert comm == COMM_SUCCESS and position == pytest.approx(2048 + 30 * TICKS_PER_DEG, abs=1)
        with SdkClient(pty, 1_000_000) as fast:                            # --match-baud: only at 57600
            assert fast.ph.ping(fast.port, 1)[1] != COMM_SUCCESS
    finally:
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=20) == 0
        proc.stdout.close()
        proc.stderr.close()
    assert not os.path.lexists(path)


def test_factory_new_refusals_are_one_line(tmp_path):
    (tmp_path / "taken").write_text("")
    taken = run_in_process("sim", "--factory-new", "--hand", tmp_path / "taken")
    assert taken.returncode == 2 and "--hand" in taken.stderr and "exists; refusing to replace it" in taken.stderr
    both = run_in_process("sim", "--factory-new", "--collide", "3")
    assert both.returncode == 2 and "--collide: not with --factory-new" in both.stderr
    for text in ("x", "253", "-1"):
        bad = run_in_process("sim", "--collide", text)
        assert bad.returncode == 2 and "--collide: expected a servo ID 0..252" in bad.stderr, (text, bad.stderr)
    unknown = run_in_process("sim", "--hard-stop", "7:-10:10")
    assert unknown.returncode == 2 and "--hard-stop 7:...: no servo with ID 7 in the configuration" in unknown.stderr
    for text in ("1:10:-10", "1:-10", "x:-1:1", "1:-200:10"):
        bad = run_in_process("sim", "--hard-stop", text)
        assert bad.returncode == 2 and "--hard-stop: expected" in bad.stderr, (text, bad.stderr)


@pytest.mark.slow
@pytest.mark.contract
def test_pantilt_sim_hard_stop_stalls_the_servo_there():
    import time

    proc = subprocess.Popen([sys.executable, "-m", "pantilt.controller", "sim", "--hard-stop", "1:-30:40"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        pty = proc.stdout.readline().strip()
        with SdkClient(pty) as sdk:
            assert sdk.ph.write1ByteTxRx(sdk.port, 1, TORQUE_ENABLE, 1) == (COMM_SUCCESS, 0)
            sdk.ph.write4ByteTxRx(sdk.port, 1, 116, 2048 + round(90 * TICKS_PER_DEG))   # Goal Position: past the stop
            deadline = time.monotonic() + 30
            while sdk.ph.read1ByteTxRx(sdk.port, 1, 122)[0] and time.monotonic() < deadline:   # Moving
                time.sleep(0.05)
            position, comm, _ = sdk.ph.read4ByteTxRx(sdk.port, 1, PRESENT_POSITION)
            assert comm == COMM_SUCCESS and position == pytest.approx(2048 + 40 * TICKS_PER_DEG, abs=2)
            current, _, _ = sdk.ph.read2ByteTxRx(sdk.port, 1, 126)                          # Present Current
            assert current > 0
    finally:
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=20) == 0
        proc.stdout.close()
        proc.stderr.close()


def test_new_protocol1_servos_ship_at_id_1_at_their_models_rates():
    """e-Manual: AX-12A ID 1 at 1 Mbps (Baud Rate 1), MX-28 on 1.0 firmware ID 1 at 57600 (34); read
    by the SDK's Protocol 1.0 PacketHandler, each heard only at its own rate (so they do not collide)."""
    from dynamixel_sdk import PacketHandler

    from pantilt.drivers.transport import open_link
    from pantilt.sim.servo1 import ServoSpec1

    with factory_new(VirtualBus([ServoSpec1(1, "AX-12A"), ServoSpec1(2, "MX-28")], match_baud=True)) as bus:
        for baud_rate, model_number, baud_value in [(1_000_000, 12, 1), (57600, 29, 34)]:
            link = open_link(bus, baud_rate, protocol=1)
            try:
                handler = PacketHandler(1.0)
                assert handler.ping(link.port, 1)[:2] == (model_number, COMM_SUCCESS)
                assert handler.read1ByteTxRx(link.port, 1, 4)[:2] == (baud_value, COMM_SUCCESS)   # Baud Rate
            finally:
                link.close()
        ax = bus.servos[0]
        ax.write_register("Baud Rate", 34)                   # now both at ID 1, 57600: garbled
        link = open_link(bus, 57600, protocol=1)
        try:
            assert PacketHandler(1.0).ping(link.port, 1)[1] != COMM_SUCCESS
        finally:
            link.close()


@pytest.mark.slow
@pytest.mark.contract
def test_pantilt_sim_hard_stop_stalls_an_ax12_there_its_load_at_the_torque_limit():
    """AX-12A (e-Manual): 1023 ticks over 300 deg, centre 512; Goal Position 30, Moving Speed 32,
    Torque Limit 34, Present Position 36, Present Load 40 (sign-magnitude), Moving 46."""
    import time

    from dynamixel_sdk import PacketHandler

    ax_ticks_per_deg = 1023 / 300
    config = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "config", "ax12_head.yaml")
    proc = subprocess.Popen([sys.executable, "-m", "pantilt.controller", "sim", "--config", config,
                             "--hard-stop", "1:-30:40"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        pty = proc.stdout.readline().strip()
        with SdkClient(pty) as sdk:
            sdk.ph = PacketHandler(1.0)
            assert sdk.ph.write2ByteTxRx(sdk.port, 1, 34, 300) == (COMM_SUCCESS, 0)        # Torque Limit: 29 %
            assert sdk.ph.write2ByteTxRx(sdk.port, 1, 32, 100) == (COMM_SUCCESS, 0)        # Moving Speed
            assert sdk.ph.write1ByteTxRx(sdk.port, 1, 24, 1) == (COMM_SUCCESS, 0)          # Torque Enable
            sdk.ph.write2ByteTxRx(sdk.port, 1, 30, 512 + round(90 * ax_ticks_per_deg))       # past the stop
            deadline = time.monotonic() + 30
            while sdk.ph.read1ByteTxRx(sdk.port, 1, 46)[0] and time.monotonic() < deadline:   # Moving
                time.sleep(0.05)
            position, comm, _ = sdk.ph.read2ByteTxRx(sdk.port, 1, 36)
            assert comm == COMM_SUCCESS and position == pytest.approx(512 + 40 * ax_ticks_per_deg, abs=1)
            load, _, _ = sdk.ph.read2ByteTxRx(sdk.port, 1, 40)
            assert 0.8 * 300 <= (load & 0x3FF) <= 300 and not load & 0x400           # counter-clockwise, capped
    finally:
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=20) == 0
        proc.stdout.close()
        proc.stderr.close()
