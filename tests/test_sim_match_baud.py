"""`--match-baud`: a servo hears a client only within the UART tolerance (3 %) of its own rate, at
every rate a client can set on the pty (pyserial's standard table and custom BOTHER rates).

The expected sets are the e-Manual's: X-series Baud Rate register -> 9600 .. 4.5 Mbps; Protocol
1.0 register v -> 2 Mbps / (v + 1), with 3 % called within the UART's tolerance (register 16 =
117647 bps serves 115200). lerobot's `scan_port` found a 1 Mbps head at 11 rates before.
"""
import os
import tty

import pytest
import serial
import waiting

from pantilt.sim.bus import SimBus
from pantilt.sim.servo import ServoSpec
from pantilt.sim.servo1 import ServoSpec1
from pantilt.sim.uart import pty_speed_bps
from pantilt.sim.virtual import VirtualBus

STANDARD_RATES = [rate for rate in serial.Serial.BAUDRATES if rate > 0]   # B50 .. B4000000
CUSTOM_RATES = [117_647, 250_000, 1_029_000, 1_031_000, 2_900_000, 4_500_000]
PING2_ID1 = bytes.fromhex("FF FF FD 00 01 03 00 01 19 4E")     # e-Manual Protocol 2.0 PING example
PING1_ID1 = bytes.fromhex("FF FF 01 02 01 FB")                  # e-Manual Protocol 1.0 PING, ID 1


def test_the_pty_speed_is_read_back_for_every_standard_and_custom_rate():
    master, slave = os.openpty()
    try:
        tty.setraw(slave)
        with serial.Serial(os.ttyname(slave), 9600) as client:
            for rate in STANDARD_RATES + CUSTOM_RATES:
                client.baudrate = rate            # standard: tcsetattr Bnnn; custom: TCSETS2 BOTHER
                assert pty_speed_bps(slave) == rate
    finally:
        os.close(master)
        os.close(slave)


def test_without_tcgets2_standard_rates_come_from_tcgetattr_and_others_are_unknown(monkeypatch):
    """Where TCGETS2 fails (not Linux), the Bnnn constant tells the standard rates; a BOTHER
    speed is unknown (None: heard by nobody), never taken for some other rate."""
    from pantilt.sim import uart

    monkeypatch.setattr(uart, "TCGETS2", 0x7FFF)       # no such ioctl: ENOTTY, as elsewhere
    master, slave = os.openpty()
    try:
        tty.setraw(slave)
        with serial.Serial(os.ttyname(slave), 9600) as client:
            for rate in STANDARD_RATES:
                client.baudrate = rate
                assert pty_speed_bps(slave) == rate
            client.baudrate = 117_647                   # pyserial: BOTHER through TCSETS2
            assert pty_speed_bps(slave) is None
    finally:
        os.close(master)
        os.close(slave)


def _heard_at(bus: VirtualBus, ping: bytes, rates) -> list[int]:
    heard = []
    for rate in rates:
        bus.line_baud_rate = rate
        bus.write(ping)
        bus.wait(bus.clock.now() + 0.05)
        if bus.read(4096):
            heard.append(rate)
    return heard


@pytest.mark.parametrize("baud_rate, heard", [
    (1_000_000, [1_000_000, 1_029_000]),            # 1_031_000 is 3.1 % off
    (57_600, [57_600]),
    (4_500_000, [4_500_000]),                        # a custom rate on a pty: 4 Mbps is 11 % off
])
def test_an_x_series_servo_hears_only_rates_within_3_percent(baud_rate, heard):
    with VirtualBus([ServoSpec(1)], baud_rate=baud_rate, match_baud=True) as bus:
        assert _heard_at(bus, PING2_ID1, STANDARD_RATES + CUSTOM_RATES) == heard


@pytest.mark.parametrize("register, heard", [
    (1, [1_000_000, 1_029_000]),                     # 2 Mbps / 2
    (16, [115_200, 117_647]),                        # 117647 bps: 115200 is 2.1 % off
    (34, [57_600]),                                  # 57142.9 bps: 57600 is 0.8 % off
    (3, []),                                         # 500000 bps: 500000 is a standard rate...
])
def test_a_protocol_1_servo_hears_only_rates_within_3_percent_of_2mbps_over_register_plus_1(register, heard):
    with VirtualBus([ServoSpec1(1, "AX-12A")], match_baud=True) as bus:
        bus.servo(1).write_register("Baud Rate", register)
        expected = [500_000] if register == 3 else heard     # ...and the only one it hears
        assert _heard_at(bus, PING1_ID1, STANDARD_RATES + CUSTOM_RATES) == expected


def test_an_unknown_line_speed_is_heard_by_nobody():
    with VirtualBus([ServoSpec(1)], match_baud=True) as bus:
        bus.line_baud_rate = None
        bus.write(PING2_ID1)
        bus.wait(bus.clock.now() + 0.05)
        assert bus.read(4096) == b""


def _wait_for(condition, what: str, deadline_s: float = 10.0) -> None:
    waiting.wait_for(condition, what, deadline_s, every_s=0.001)


# e-Manual READ examples: 2.0 Present Position (4 bytes) of ID 1; 1.0 Present Temperature of ID 1
READ2_ID1 = bytes.fromhex("FF FF FD 00 01 07 00 02 84 00 04 00 1D 15")
READ1_ID1 = bytes.fromhex("FF FF 01 04 02 2B 01 CC")


@pytest.mark.parametrize("servos, ping, read, lengths", [
    # the READ reply's length field: where, its value; the PING's and the READ's reply lengths
    ([ServoSpec(1)], PING2_ID1, READ2_ID1, (5, 8, 14, 15)),
    ([ServoSpec1(1, "AX-12A")], PING1_ID1, READ1_ID1, (3, 3, 6, 7)),
], ids=["protocol 2.0", "protocol 1.0"])
def test_on_the_pty_a_1mbps_servo_answers_at_its_own_rate_only(servos, ping, read, lengths):
    """Each rate's PING is followed by a READ at 1 Mbps, sent once the emulator has handled the
    PING (it reads the pty's speed then): the READ's reply comes alone, or after the PING's."""
    at, length_field, ping_len, read_len = lengths
    heard = set()
    with SimBus(servos, match_baud=True) as bus, serial.Serial(bus.port_path, 1_000_000, timeout=0) as client:
        for rate in STANDARD_RATES + CUSTOM_RATES:
            client.baudrate = rate
            sent = bus.packets_received
            client.write(ping)
            _wait_for(lambda: bus.packets_received > sent, f"the PING at {rate} bps to be handled")
            client.baudrate = 1_000_000
            client.write(read)
            data = bytearray()

            def read_reply_in() -> bool:
                data.extend(client.read(4096))
                return ((len(data) == read_len and data[at] == length_field)
                        or len(data) == ping_len + read_len)

            _wait_for(read_reply_in, f"the READ's reply after the PING at {rate} bps")
            if len(data) > read_len:
                heard.add(rate)
        assert not bus.errors
    assert sorted(heard) == [1_000_000, 1_029_000]
