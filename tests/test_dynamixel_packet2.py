"""Protocol 2.0 codec (`pantilt.dynamixel.packet2`) on the e-Manual's byte vectors, against the SDK's
own packet builder and parser, and under random input (hypothesis)."""
from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from sdk_port import CapturePort

from pantilt.dynamixel import packet2 as p2
from pantilt.dynamixel.crc import crc16
from pantilt.dynamixel.packets import Corrupt, Decoder, Fault, Instruction, Status


def h(text: str) -> bytes:
    return bytes.fromhex(text)


# e-Manual "Protocol 2.0", section 5 (Instruction Details): the example packets, byte for byte
INSTRUCTIONS = [
    ("ping ID 1", h("FF FF FD 00 01 03 00 01 19 4E"), Instruction(1, p2.PING)),
    ("broadcast ping", h("FF FF FD 00 FE 03 00 01 31 42"), Instruction(0xFE, p2.PING)),
    ("read 4 bytes at 132", h("FF FF FD 00 01 07 00 02 84 00 04 00 1D 15"),
     Instruction(1, p2.READ, p2.read_params(132, 4))),
    ("write 512 at 116", h("FF FF FD 00 01 09 00 03 74 00 00 02 00 00 CA 89"),
     Instruction(1, p2.WRITE, p2.write_params(116, (512).to_bytes(4, "little")))),
    ("reg write 200 at 104", h("FF FF FD 00 01 09 00 04 68 00 C8 00 00 00 AE 8E"),
     Instruction(1, p2.REG_WRITE, p2.write_params(104, (200).to_bytes(4, "little")))),
    ("action", h("FF FF FD 00 01 03 00 05 02 CE"), Instruction(1, p2.ACTION)),
    ("reboot", h("FF FF FD 00 01 03 00 08 2F 4E"), Instruction(1, p2.REBOOT)),
    ("clear multi-turn", h("FF FF FD 00 01 08 00 10 01 44 58 4C 22 B1 DC"),
     Instruction(1, p2.CLEAR, h("01 44 58 4C 22"))),
    ("sync read 4 bytes at 132 of 1, 2", h("FF FF FD 00 FE 09 00 82 84 00 04 00 01 02 CE FA"),
     Instruction(0xFE, p2.SYNC_READ, p2.sync_read_params(132, 4, [1, 2]))),
    ("sync write 150 / 170 at 116", h("FF FF FD 00 FE 11 00 83 74 00 04 00 01 96 00 00 00 02 AA 00 00 00 82 87"),
     Instruction(0xFE, p2.SYNC_WRITE, p2.sync_write_params(116, 4, [(1, h("96 00 00 00")), (2, h("AA 00 00 00"))]))),
    ("bulk write 160 at 32 to 1, 80 at 31 to 2",
     h("FF FF FD 00 FE 10 00 93 01 20 00 02 00 A0 00 02 1F 00 01 00 50 B7 68"),
     Instruction(0xFE, p2.BULK_WRITE, p2.bulk_write_params([(1, 32, h("A0 00")), (2, 31, h("50"))]))),
]
STATUSES = [
    ("ping reply: model 1030, firmware 38", h("FF FF FD 00 01 07 00 55 00 06 04 26 65 5D"),
     Status(1, 0, h("06 04 26"))),
    ("ping reply of ID 2", h("FF FF FD 00 02 07 00 55 00 06 04 26 6F 6D"), Status(2, 0, h("06 04 26"))),
    ("read reply: 166", h("FF FF FD 00 01 08 00 55 00 A6 00 00 00 8C C0"), Status(1, 0, h("A6 00 00 00"))),
    ("sync read reply of ID 2: 2079", h("FF FF FD 00 02 08 00 55 00 1F 08 00 00 BA BE"),
     Status(2, 0, h("1F 08 00 00"))),
    ("write reply", h("FF FF FD 00 01 04 00 55 00 A1 0C"), Status(1, 0)),
]


@pytest.mark.parametrize("what, wire, packet", INSTRUCTIONS + STATUSES, ids=[c[0] for c in INSTRUCTIONS + STATUSES])
def test_emanual_vectors_encode_and_decode(what, wire, packet):
    assert p2.encode(packet) == wire
    assert p2.decode(wire) == (len(wire), packet)


def test_crc_check_value_and_the_sdk_crc():
    from dynamixel_sdk.protocol2_packet_handler import Protocol2PacketHandler
    assert crc16(b"123456789") == 0xFEE8      # CRC-16/BUYPASS check value
    data = bytes(range(256)) * 3
    assert crc16(data) == Protocol2PacketHandler().updateCRC(0, list(data), len(data))


def test_bulk_packets_match_the_sdk():
    """BULK_READ / BULK_WRITE built by the SDK's GroupBulkRead / GroupBulkWrite on a capturing port."""
    from dynamixel_sdk import GroupBulkRead, GroupBulkWrite
    from dynamixel_sdk.protocol2_packet_handler import Protocol2PacketHandler
    handler, port = Protocol2PacketHandler(), CapturePort()
    bulk_read = GroupBulkRead(port, handler)
    bulk_read.addParam(1, 144, 2)
    bulk_read.addParam(2, 132, 4)
    bulk_read.txPacket()
    assert port.sent[-1] == p2.encode_instruction(0xFE, p2.BULK_READ, p2.bulk_read_params([(1, 144, 2), (2, 132, 4)]))
    port = CapturePort()      # the SDK marks a port in use after a tx until its rx
    bulk_write = GroupBulkWrite(port, handler)
    bulk_write.addParam(1, 32, 2, [0xA0, 0x00])
    bulk_write.addParam(2, 31, 1, [0x50])
    bulk_write.txPacket()
    assert port.sent[-1] == p2.encode_instruction(
        0xFE, p2.BULK_WRITE, p2.bulk_write_params([(1, 32, h("A0 00")), (2, 31, h("50"))]))


def test_stuffing_as_the_emanual_states_it():
    """A write whose data holds FF FF FD twice: each becomes FF FF FD FD, LEN counts the stuffed
    bytes and the CRC covers them (the SDK 4.1 Python txPacket does not stuff: its addStuffing
    rebinds a local list, so the expected packet is written out here, its CRC from the SDK)."""
    from dynamixel_sdk.protocol2_packet_handler import Protocol2PacketHandler
    data = h("FF FF FD 01 FF FF FD")
    body = h("FF FF FD 00 01 0E 00 03 7A 02 FF FF FD FD 01 FF FF FD FD")
    crc = Protocol2PacketHandler().updateCRC(0, list(body), len(body))
    wire = p2.encode_instruction(1, p2.WRITE, p2.write_params(634, data))
    assert wire == body + bytes((crc & 0xFF, crc >> 8))
    assert p2.decode(wire) == (len(wire), Instruction(1, p2.WRITE, p2.write_params(634, data)))
    assert p2.stuff(h("FF FF FD")) == h("FF FF FD FD") and p2.unstuff(h("FF FF FD FD")) == h("FF FF FD")


def test_status_with_errors():
    """Error number and alert bit survive; the SDK's parser reads the same error byte."""
    for error in (p2.ERR_CRC, p2.ERR_DATA_LIMIT, p2.ALERT_BIT | p2.ERR_ACCESS, p2.ALERT_BIT):
        wire = p2.encode_status(3, error, h("00 08"))
        used, status = p2.decode(wire)
        assert used == len(wire) and status == Status(3, error, h("00 08"))
        assert p2.error_number(error) == error & 0x7F and p2.has_alert(error) == bool(error & 0x80)
        assert _sdk_rx(wire)[0][8] == error


def test_sdk_parses_what_the_codec_encodes():
    wire = p2.encode_status(7, 0, h("FF FF FD 00 12"))
    from dynamixel_sdk.robotis_def import COMM_SUCCESS
    packet, result = _sdk_rx(wire)
    assert result == COMM_SUCCESS
    assert bytes(packet[9:9 + 5]) == h("FF FF FD 00 12")   # the SDK removed the stuffing byte


def test_fast_sync_read_reply_is_checked_by_the_sdk():
    """One packet for two servos; the SDK's GroupFastSyncRead accepts it and reads each servo's data."""
    from dynamixel_sdk import GroupSyncRead
    from dynamixel_sdk.protocol2_packet_handler import Protocol2PacketHandler
    from dynamixel_sdk.robotis_def import COMM_SUCCESS
    wire = p2.encode_fast_status([(0, 1, h("00 08 00 00")), (0, 2, h("FF 0F 00 00"))])
    assert wire[5] | wire[6] << 8 == 1 + 2 * (4 + 4)
    port = CapturePort(reply=wire)
    group = GroupSyncRead(port, Protocol2PacketHandler(), 132, 4)
    assert group.addParam(1) and group.addParam(2)
    assert group.fastSyncRead() == COMM_SUCCESS
    assert port.sent == [p2.encode_instruction(0xFE, p2.FAST_SYNC_READ, p2.sync_read_params(132, 4, [1, 2]))]
    assert group.getData(1, 132, 4) == 2048 and group.getData(2, 132, 4) == 4095


# --- framing a stream -------------------------------------------------------------------------

def test_partial_input_waits_and_keeps_the_rest():
    wire = p2.encode_instruction(1, p2.READ, p2.read_params(132, 4))
    for cut in range(len(wire)):
        assert p2.decode(wire[:cut]) == (0, None), cut
    items, rest = p2.decode_all(wire + wire[:5])
    assert items == [Instruction(1, p2.READ, p2.read_params(132, 4))] and rest == wire[:5]


def test_garbage_before_a_header_is_reported_then_the_packet():
    wire = p2.encode_status(1, 0, h("01 02"))
    items, rest = p2.decode_all(h("00 13 FF FF FD") + wire)
    assert items == [Corrupt(Fault.GARBAGE, h("00 13 FF FF FD")), Status(1, 0, h("01 02"))] and rest == b""


def test_bad_crc_names_the_servo_and_resumes_at_the_next_packet():
    bad = bytearray(p2.encode_instruction(4, p2.WRITE, p2.write_params(116, h("00 02 00 00"))))
    bad[-1] ^= 0x01
    good = p2.encode_instruction(5, p2.PING)
    items, rest = p2.decode_all(bytes(bad) + good)
    assert items == [Corrupt(Fault.BAD_CRC, bytes(bad), 4, p2.WRITE), Instruction(5, p2.PING)] and rest == b""


def test_a_length_beyond_the_maximum_is_refused_at_once():
    """No waiting for 64 KiB that may never come: LEN 0xFFFF is reported as soon as it is read."""
    wire = HEADER_ID1 + h("FF FF") + h("03")
    used, item = p2.decode(wire)
    assert isinstance(item, Corrupt) and item.fault is Fault.BAD_LENGTH and used == len(wire)
    used, item = p2.decode(HEADER_ID1 + h("02 00") + p2.encode_instruction(1, p2.PING))
    assert isinstance(item, Corrupt) and item.fault is Fault.BAD_LENGTH and used == 7


def test_a_status_without_its_error_byte():
    body = HEADER_ID1 + h("03 00 55")
    crc = crc16(body)
    used, item = p2.decode(body + bytes((crc & 0xFF, crc >> 8)))
    assert used == 10 and isinstance(item, Corrupt) and item.fault is Fault.TOO_SHORT


HEADER_ID1 = h("FF FF FD 00 01")

ids = st.integers(0, p2.MAX_ID) | st.just(p2.BROADCAST_ID)
# parameters rich in FF and FD so that stuffing happens often
param_bytes = st.lists(st.sampled_from([0x00, 0xFD, 0xFF, 0x55, 0x01]) | st.integers(0, 255), max_size=80).map(bytes)
instructions = st.builds(Instruction, ids, st.integers(0, 255).filter(lambda i: i != p2.STATUS), param_bytes)
statuses = st.builds(Status, ids, st.integers(0, 255), param_bytes)
packets = instructions | statuses


@given(packets)
def test_decode_inverts_encode(packet):
    wire = p2.encode(packet)
    assert p2.decode(wire) == (len(wire), packet)


@given(st.lists(packets, max_size=6), st.lists(st.integers(1, 40), max_size=20))
def test_a_stream_fed_in_any_chunks_yields_its_packets(stream, cuts):
    wire = b"".join(p2.encode(p) for p in stream)
    decoder, got, at = Decoder(p2.decode), [], 0
    for size in cuts + [len(wire)]:
        got += decoder.feed(wire[at:at + size])
        at += size
    assert got == stream and decoder.pending == b""


@settings(max_examples=300)
@given(st.lists(packets, min_size=1, max_size=4), st.data())
def test_random_corruption_never_raises_and_stays_bounded(stream, data):
    wire = bytearray(b"".join(p2.encode(p) for p in stream))
    for _ in range(data.draw(st.integers(1, 6))):
        at = data.draw(st.integers(0, len(wire) - 1))
        action = data.draw(st.sampled_from(["flip", "insert", "delete"]))
        if action == "flip":
            wire[at] ^= data.draw(st.integers(1, 255))
        elif action == "insert":
            wire[at:at] = bytes([data.draw(st.integers(0, 255))])
        elif len(wire) > 1:
            del wire[at]
    items, rest = p2.decode_all(bytes(wire))
    assert all(isinstance(item, (Instruction, Status, Corrupt)) for item in items)
    assert len(rest) < p2.MAX_PACKET_LEN
    consumed = sum(len(p2.encode(i)) if not isinstance(i, Corrupt) else len(i.data) for i in items)
    assert consumed + len(rest) == len(wire)   # every byte accounted for, once


@given(st.binary(max_size=300))
def test_any_bytes_decode_without_raising(blob):
    items, rest = p2.decode_all(blob)
    assert len(rest) < p2.MAX_PACKET_LEN and rest == blob[len(blob) - len(rest):]


def _sdk_rx(wire: bytes):
    from dynamixel_sdk.protocol2_packet_handler import Protocol2PacketHandler
    return Protocol2PacketHandler().rxPacket(CapturePort(reply=wire), False)
