"""The pty itself: permissions, raw (no echo, no extra bytes), locks, e-Manual bytes, any byte stream."""
import fcntl
import os
import select
import stat
import struct
import termios
import time

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pantilt.sim.bus import SimBus
from pantilt.sim.servo import ServoSpec
from pantilt.sim.testing import SdkClient

TIOCGEXCL = 0x80045440

# e-Manual Protocol 2.0 examples, by hand (the PING example's servo is model 1030, firmware 38)
PING_1 = bytes.fromhex("FF FF FD 00 01 03 00 01 19 4E")
PING_1_STATUS = bytes.fromhex("FF FF FD 00 01 07 00 55 00 06 04 26 65 5D")
READ_POSITION_1 = bytes.fromhex("FF FF FD 00 01 07 00 02 84 00 04 00 1D 15")
READ_POSITION_STATUS_166 = bytes.fromhex("FF FF FD 00 01 08 00 55 00 A6 00 00 00 8C C0")
WRITE_GOAL_512 = bytes.fromhex("FF FF FD 00 01 09 00 03 74 00 00 02 00 00 CA 89")
WRITE_STATUS = bytes.fromhex("FF FF FD 00 01 04 00 55 00 A1 0C")


@pytest.fixture
def emanual_bus():
    spec = ServoSpec(1, "XM430-W210", position_ticks=166, firmware=38)
    with SimBus([spec]) as bus:
        bus.servo(1).write_register("Return Delay Time", 0)
        yield bus


class RawPort:
    """The pty opened like a client would (pyserial-free), raw, for byte-exact exchanges."""

    def __init__(self, path):
        self.fd = os.open(path, os.O_RDWR | os.O_NOCTTY)
        attrs = termios.tcgetattr(self.fd)
        termios.tcsetattr(self.fd, termios.TCSANOW, attrs)

    def exchange(self, data, wait_s=0.05, expect=None):
        """Send `data`; read until `expect` bytes came (2 s at most), then until `wait_s` of silence."""
        termios.tcflush(self.fd, termios.TCIFLUSH)
        os.write(self.fd, data)
        out = b""
        deadline = time.monotonic() + 2.0
        while True:
            waiting = expect is not None and len(out) < expect
            timeout = max(deadline - time.monotonic(), 0.0) if waiting else wait_s
            ready, _, _ = select.select([self.fd], [], [], timeout)
            if not ready:
                return out
            out += os.read(self.fd, 4096)

    def close(self):
        os.close(self.fd)


@pytest.fixture
def raw(emanual_bus):
    port = RawPort(emanual_bus.port_path)
    yield port
    port.close()


def test_pty_is_private_to_the_user(emanual_bus):
    st_ = os.stat(emanual_bus.port_path)
    assert stat.S_IMODE(st_.st_mode) == 0o600
    assert st_.st_uid == os.getuid()
    assert stat.S_ISCHR(st_.st_mode)


def test_emanual_ping_read_write_byte_for_byte(raw, emanual_bus):
    assert raw.exchange(PING_1, expect=len(PING_1_STATUS)) == PING_1_STATUS          # no echo, no extras
    assert raw.exchange(READ_POSITION_1, expect=15) == READ_POSITION_STATUS_166
    assert raw.exchange(WRITE_GOAL_512, expect=11) == WRITE_STATUS
    assert emanual_bus.servo(1).read_register("Goal Position") == 512


def test_crc_error_and_instruction_error_statuses(raw):
    bad_crc = PING_1[:-1] + bytes((PING_1[-1] ^ 0xFF,))
    reply = raw.exchange(bad_crc, expect=11)
    assert reply[:9] == bytes.fromhex("FF FF FD 00 01 04 00 55 03")                  # CRC Error
    assert raw.exchange(READ_POSITION_1, expect=15) == READ_POSITION_STATUS_166      # and back in step


def test_malformed_sync_write_is_ignored_whole(raw, emanual_bus):
    from pantilt.sim.protocol import SYNC_WRITE, encode_instruction

    led = 65
    # 1 byte per servo announced, but 2 data bytes for ID 1: lengths do not add up
    bad = encode_instruction(0xFE, SYNC_WRITE, bytes((led, 0, 1, 0, 1, 1, 1)))
    # packets are served in order: once the PING behind it is answered, the SYNC_WRITE was handled
    assert raw.exchange(bad + PING_1, expect=len(PING_1_STATUS)) == PING_1_STATUS
    assert emanual_bus.servo(1).read_register("LED") == 0
    good = encode_instruction(0xFE, SYNC_WRITE, bytes((led, 0, 1, 0, 1, 1)))
    assert raw.exchange(good + PING_1, expect=len(PING_1_STATUS)) == PING_1_STATUS
    assert emanual_bus.servo(1).read_register("LED") == 1


def test_no_flock_and_exclusive_mode_cleared_when_idle():
    with SimBus([ServoSpec(1)], idle_unlock_s=0.2) as bus:
        fd = os.open(bus.port_path, os.O_RDWR | os.O_NOCTTY)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)      # the emulator holds no flock
            fcntl.flock(fd, fcntl.LOCK_UN)
            fcntl.ioctl(fd, termios.TIOCEXCL)                   # a client sets TIOCEXCL and dies
            assert struct.unpack("i", fcntl.ioctl(fd, TIOCGEXCL, b"\0" * 4))[0] == 1
        finally:
            os.close(fd)
        deadline = time.monotonic() + 3.0
        while True:
            fd = os.open(bus.port_path, os.O_RDWR | os.O_NOCTTY)
            try:
                flag = struct.unpack("i", fcntl.ioctl(fd, TIOCGEXCL, b"\0" * 4))[0]
            finally:
                os.close(fd)
            if flag == 0:
                break
            assert time.monotonic() < deadline, "TIOCEXCL never cleared"
            time.sleep(0.05)


def test_long_bogus_length_resyncs_within_the_sdk_timeout(emanual_bus):
    with SdkClient(emanual_bus.port_path) as sdk:
        sdk.port.ser.write(bytes.fromhex("FF FF FD 00 01 F0 03 02"))         # claims 1008 bytes
        model, comm, err = sdk.ph.ping(sdk.port, 1)                           # sent right after
        assert (model, comm, err) == (1030, 0, 0)


@pytest.mark.slow   # about a second or more of emulator time or examples
def test_any_byte_stream_is_survived_and_the_next_packet_answered():
    spec = ServoSpec(1, "XM430-W210", firmware=38)
    with SimBus([spec, ServoSpec(2)]) as bus:
        for sid in (1, 2):
            bus.servo(sid).write_register("Return Delay Time", 0)
        port = RawPort(bus.port_path)
        try:
            @settings(max_examples=60, deadline=None, suppress_health_check=list(HealthCheck))
            @given(st.one_of(st.binary(max_size=64),
                             st.builds(lambda a, b: a + b"\xff\xff\xfd\x00" + b, st.binary(max_size=8),
                                       st.binary(max_size=12)),
                             st.builds(lambda n: PING_1[:n], st.integers(0, len(PING_1) - 1))))
            def check(noise):
                reply = port.exchange(noise + PING_1, expect=len(PING_1_STATUS))
                assert PING_1_STATUS in reply, (noise.hex(), reply.hex())
                assert bus.running and not bus.errors

            check()
        finally:
            port.close()
        assert bus.running and not bus.errors


def test_broadcast_ping_replies_in_id_slots():
    from pantilt.sim.protocol import PING, decode, encode_instruction

    with SimBus([ServoSpec(5), ServoSpec(1)]) as bus:
        port = RawPort(bus.port_path)
        try:
            termios.tcflush(port.fd, termios.TCIFLUSH)
            t0 = time.monotonic()
            os.write(port.fd, encode_instruction(0xFE, PING))
            arrivals, data = [], b""
            while len(data) < 28 and time.monotonic() < t0 + 2.0:
                ready, _, _ = select.select([port.fd], [], [], 0.5)
                if ready:
                    data += os.read(port.fd, 4096)
                    arrivals.append((len(data), time.monotonic() - t0))
        finally:
            port.close()
    ids = []
    buf = bytearray(data)
    while buf:
        used, pkt = decode(buf)
        del buf[:max(used, 1)]
        if pkt is not None and pkt.crc_ok:
            ids.append(pkt.servo_id)
    assert ids == [1, 5]
    # e-Manual default Return Delay 500 us; ID 5's slot starts 5 x 3 ms after the request
    assert next(t for n, t in arrivals if n >= 28) >= 5 * 0.003


def test_unread_replies_never_block_the_emulator():
    with SimBus([ServoSpec(1)]) as bus:
        bus.servo(1).write_register("Return Delay Time", 0)
        fd = os.open(bus.port_path, os.O_RDWR | os.O_NOCTTY)
        try:
            for _ in range(100):                 # ~1400 bytes of replies per round, nobody reads
                os.write(fd, PING_1 * 10)
            deadline = time.monotonic() + 10.0
            while bus.packets_received < 1000:
                assert time.monotonic() < deadline, bus.packets_received
                time.sleep(0.01)
        finally:
            os.close(fd)
        with SdkClient(bus.port_path) as sdk:
            assert sdk.ph.ping(sdk.port, 1)[:2] == (1020, 0)
        assert bus.running and not bus.errors


def test_concurrent_test_hooks_while_a_client_streams():
    import threading

    from dynamixel_sdk import COMM_SUCCESS, GroupSyncRead

    with SimBus([ServoSpec(1), ServoSpec(2)]) as bus:
        for sid in (1, 2):
            bus.servo(sid).write_register("Return Delay Time", 0)
        stop = threading.Event()

        def poke():
            k = 0
            while not stop.is_set():
                bus.servo(1).write_register("LED", k % 2)
                bus.servo(2).read_register("Present Position")
                k += 1
                time.sleep(0.0002)

        poker = threading.Thread(target=poke)
        poker.start()
        try:
            with SdkClient(bus.port_path) as sdk:
                gr = GroupSyncRead(sdk.port, sdk.ph, 132, 4)
                gr.addParam(1)
                gr.addParam(2)
                results = [gr.txRxPacket() for _ in range(100)]
        finally:
            stop.set()
            poker.join()
        assert results.count(COMM_SUCCESS) == len(results)
        assert not bus.errors
