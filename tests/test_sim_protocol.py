"""The pure Protocol 2.0 codec against e-Manual packets and an independent bit-by-bit CRC."""
import random

from hypothesis import given, settings
from hypothesis import strategies as st

from pantilt.sim import protocol as p


def reference_crc(data: bytes) -> int:
    """CRC-16/BUYPASS bit by bit (poly 0x8005, init 0, MSB first, no reflection, no xor-out)."""
    crc = 0
    for byte in data:
        crc ^= byte << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x8005) & 0xFFFF if crc & 0x8000 else (crc << 1) & 0xFFFF
    return crc


def h(text: str) -> bytes:
    return bytes.fromhex(text)


# Packets printed in the ROBOTIS e-Manual (Protocol 2.0 page), written out by hand.
EMANUAL_PING = h("FF FF FD 00 01 03 00 01 19 4E")
EMANUAL_PING_STATUS = h("FF FF FD 00 01 07 00 55 00 06 04 26 65 5D")     # model 1030, firmware 38
EMANUAL_READ_POSITION = h("FF FF FD 00 01 07 00 02 84 00 04 00 1D 15")   # READ 132, 4 bytes
EMANUAL_READ_STATUS = h("FF FF FD 00 01 08 00 55 00 A6 00 00 00 8C C0")  # position 166
EMANUAL_WRITE_GOAL = h("FF FF FD 00 01 09 00 03 74 00 00 02 00 00 CA 89")  # Goal Position 512
EMANUAL_WRITE_STATUS = h("FF FF FD 00 01 04 00 55 00 A1 0C")
EMANUAL_SYNC_WRITE = h("FF FF FD 00 FE 11 00 83 74 00 04 00 01 96 00 00 00 02 AA 00 00 00 82 87")
EMANUAL_SYNC_READ = h("FF FF FD 00 FE 09 00 82 84 00 04 00 01 02 CE FA")


def test_reference_crc_is_buypass():
    assert reference_crc(b"123456789") == 0xFEE8


def test_crc_matches_reference_on_emanual_packets_and_random_data():
    for packet in (EMANUAL_PING, EMANUAL_PING_STATUS, EMANUAL_READ_POSITION, EMANUAL_READ_STATUS,
                   EMANUAL_WRITE_GOAL, EMANUAL_WRITE_STATUS, EMANUAL_SYNC_WRITE, EMANUAL_SYNC_READ):
        assert reference_crc(packet[:-2]) == packet[-2] | packet[-1] << 8   # the manual is self-consistent
        assert p.crc16(packet[:-2]) == reference_crc(packet[:-2])
    rng = random.Random(7)
    for _ in range(200):
        data = bytes(rng.randrange(256) for _ in range(rng.randrange(1, 60)))
        assert p.crc16(data) == reference_crc(data)
        cut = rng.randrange(len(data) + 1)
        assert p.crc16(data[cut:], p.crc16(data[:cut])) == reference_crc(data)


def test_encode_reproduces_emanual_bytes():
    assert p.encode_instruction(1, p.PING) == EMANUAL_PING
    assert p.encode_status(1, 0, h("06 04 26")) == EMANUAL_PING_STATUS
    assert p.encode_instruction(1, p.READ, h("84 00 04 00")) == EMANUAL_READ_POSITION
    assert p.encode_status(1, 0, h("A6 00 00 00")) == EMANUAL_READ_STATUS
    assert p.encode_instruction(1, p.WRITE, h("74 00 00 02 00 00")) == EMANUAL_WRITE_GOAL
    assert p.encode_status(1, 0) == EMANUAL_WRITE_STATUS
    assert p.encode_instruction(0xFE, p.SYNC_WRITE, EMANUAL_SYNC_WRITE[8:-2]) == EMANUAL_SYNC_WRITE


def test_decode_emanual_packets():
    used, pkt = p.decode(EMANUAL_READ_POSITION)
    assert used == len(EMANUAL_READ_POSITION)
    assert (pkt.servo_id, pkt.instruction, pkt.params, pkt.crc_ok) == (1, p.READ, h("84 00 04 00"), True)
    used, pkt = p.decode(EMANUAL_READ_STATUS)
    assert pkt.is_status and pkt.error == 0 and pkt.params == h("A6 00 00 00")


def test_stuffing_roundtrip_and_length_counts_stuffed_bytes():
    params = h("FF FF FD 10 FF FF FD")
    wire = p.encode_instruction(1, p.WRITE, params)
    body = wire[7:-2]
    assert body == bytes((p.WRITE,)) + h("FF FF FD FD 10 FF FF FD FD")
    assert wire[5] | wire[6] << 8 == len(body) + 2
    assert reference_crc(wire[:-2]) == wire[-2] | wire[-1] << 8
    used, pkt = p.decode(wire)
    assert used == len(wire) and pkt.params == params


def test_decode_needs_more_and_skips_garbage():
    assert p.decode(EMANUAL_PING[:6]) == (0, None)
    used, pkt = p.decode(b"\x00\x12" + EMANUAL_PING)
    assert (used, pkt) == (2, None)
    assert p.decode(b"\x01\x02\x03\xff")[0] == 3            # keeps a possible header start
    used, pkt = p.decode(EMANUAL_PING[:-1] + b"\x00")        # bad CRC: flagged, resync past header
    assert used == 1 and pkt.crc_ok is False and pkt.servo_id == 1


def test_fast_status_block_crcs_are_running_crc():
    wire = p.encode_fast_status([(0, 1, h("10 20 30 40")), (0x80, 2, h("50 60 70 80"))])
    assert wire[4] == 0xFE and wire[7] == 0x55
    assert wire[5] | wire[6] << 8 == 1 + 2 * (4 + 4)
    first_crc_end = 8 + 2 + 4 + 2
    assert wire[first_crc_end - 2] | wire[first_crc_end - 1] << 8 == reference_crc(wire[:first_crc_end - 2])
    assert wire[-2] | wire[-1] << 8 == reference_crc(wire[:-2])
    assert wire[first_crc_end: first_crc_end + 2] == h("80 02")


def _drain(stream: bytes) -> list:
    """Decode everything; when stuck on a partial packet, drop a byte (the bus's inter-byte timeout)."""
    buf, packets = bytearray(stream), []
    while buf:
        used, pkt = p.decode(buf)
        if used == 0:
            used = 1
        del buf[:used]
        if pkt is not None and pkt.crc_ok:
            packets.append(pkt)
    return packets


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=80), st.binary(max_size=20))
def test_decode_resynchronises_after_any_garbage(garbage, tail):
    packets = _drain(garbage + EMANUAL_READ_POSITION + tail)
    assert any(pk.servo_id == 1 and pk.instruction == p.READ and pk.params == h("84 00 04 00")
               for pk in packets)


@settings(max_examples=200, deadline=None)
@given(st.binary(max_size=200))
def test_decode_terminates_on_any_input(data):
    buf = bytearray(data)
    for _ in range(len(data) + 2):
        used, _ = p.decode(buf)
        assert 0 <= used <= len(buf)
        if used == 0:
            break
        del buf[:used]
    assert len(buf) <= 7 + p.MAX_PACKET_LEN
