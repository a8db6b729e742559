"""Protocol 1.0 codec (`pantilt.dynamixel.packet1`) on the e-Manual's byte vectors, against the SDK's
Protocol 1.0 packet handler, and under random input (hypothesis)."""
from __future__ import annotations

import functools

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from sdk_port import CapturePort

from pantilt.dynamixel import packet1 as p1
from pantilt.dynamixel.packets import Corrupt, Decoder, Fault, Instruction, Status


def h(text: str) -> bytes:
    return bytes.fromhex(text)


# e-Manual "Protocol 1.0", Instruction Details: the example packets, byte for byte
INSTRUCTIONS = [
    ("ping ID 1", h("FF FF 01 02 01 FB"), Instruction(1, p1.PING)),
    ("read the temperature (43, 1 byte)", h("FF FF 01 04 02 2B 01 CC"),
     Instruction(1, p1.READ, p1.read_params(43, 1))),
    ("broadcast write ID = 1", h("FF FF FE 04 03 03 01 F6"), Instruction(0xFE, p1.WRITE, p1.write_params(3, h("01")))),
    ("reg write goal 500", h("FF FF 01 05 04 1E F4 01 E2"),
     Instruction(1, p1.REG_WRITE, p1.write_params(30, h("F4 01")))),
    ("broadcast action", h("FF FF FE 02 05 FA"), Instruction(0xFE, p1.ACTION)),
    ("factory reset ID 0", h("FF FF 00 02 06 F7"), Instruction(0, p1.FACTORY_RESET)),
    ("sync write goal and speed of four servos",
     h("FF FF FE 18 83 1E 04 00 10 00 50 01 01 20 02 60 03 02 30 00 70 01 03 20 02 80 03 12"),
     Instruction(0xFE, p1.SYNC_WRITE, p1.sync_write_params(30, 4, [
         (0, h("10 00 50 01")), (1, h("20 02 60 03")), (2, h("30 00 70 01")), (3, h("20 02 80 03"))]))),
    ("bulk read (MX)", h("FF FF FE 09 92 00 02 01 1E 02 02 24 1D"),
     Instruction(0xFE, p1.BULK_READ, p1.bulk_read_params([(1, 30, 2), (2, 36, 2)]))),
]
STATUSES = [
    ("ping reply", h("FF FF 01 02 00 FC"), Status(1, 0)),
    ("temperature reply: 32 degC", h("FF FF 01 03 00 20 DB"), Status(1, 0, h("20"))),
    ("overheating and overload", h("FF FF 01 02 24 D8"), Status(1, p1.ERRBIT_OVERHEAT | p1.ERRBIT_OVERLOAD)),
]


@pytest.mark.parametrize("what, wire, packet", INSTRUCTIONS, ids=[c[0] for c in INSTRUCTIONS])
def test_emanual_instructions(what, wire, packet):
    assert p1.encode(packet) == wire
    assert p1.decode(wire) == (len(wire), packet)


@pytest.mark.parametrize("what, wire, packet", STATUSES, ids=[c[0] for c in STATUSES])
def test_emanual_statuses(what, wire, packet):
    assert p1.encode(packet) == wire
    assert p1.decode(wire, status=True) == (len(wire), packet)


def test_the_sdk_builds_the_same_packets():
    from dynamixel_sdk.protocol1_packet_handler import Protocol1PacketHandler
    handler = Protocol1PacketHandler()
    for send, expected in [
        (lambda port: handler.writeTxOnly(port, 3, 30, 2, [0x00, 0x02]),
         p1.encode_instruction(3, p1.WRITE, p1.write_params(30, h("00 02")))),
        (lambda port: handler.readTx(port, 7, 36, 2), p1.encode_instruction(7, p1.READ, p1.read_params(36, 2))),
        (lambda port: handler.syncWriteTxOnly(port, 30, 2, [1, 0x00, 0x02, 2, 0xFF, 0x03], 6),
         p1.encode_instruction(0xFE, p1.SYNC_WRITE, p1.sync_write_params(30, 2, [(1, h("00 02")), (2, h("FF 03"))]))),
    ]:
        port = CapturePort()
        send(port)
        assert port.sent == [expected]


def test_the_sdk_reads_the_status_the_codec_encodes():
    from dynamixel_sdk.protocol1_packet_handler import Protocol1PacketHandler
    from dynamixel_sdk.robotis_def import COMM_SUCCESS
    wire = p1.encode_status(5, p1.ERRBIT_ANGLE, h("FF 03"))
    packet, result = Protocol1PacketHandler().rxPacket(CapturePort(reply=wire))
    assert result == COMM_SUCCESS and bytes(packet) == wire


def test_partial_garbage_and_bad_checksum():
    wire = p1.encode_instruction(1, p1.READ, p1.read_params(36, 2))
    for cut in range(len(wire)):
        assert p1.decode(wire[:cut]) == (0, None), cut
    bad = bytearray(wire)
    bad[-1] ^= 0xFF
    items, rest = p1.decode_all(h("00 FF 12") + bytes(bad) + wire + wire[:3])
    assert items == [Corrupt(Fault.GARBAGE, h("00 FF 12")), Corrupt(Fault.BAD_CHECKSUM, bytes(bad), 1, p1.READ),
                     Instruction(1, p1.READ, p1.read_params(36, 2))]
    assert rest == wire[:3]


def test_header_of_three_ff_and_impossible_lengths():
    wire = p1.encode_instruction(2, p1.PING)
    assert p1.decode_all(b"\xff" + wire) == ([Corrupt(Fault.GARBAGE, b"\xff"), Instruction(2, p1.PING)], b"")
    for length in (0, 1, 0xFE, 0xFF):
        used, item = p1.decode(bytes((0xFF, 0xFF, 1, length, 0)))
        assert used > 0 and isinstance(item, Corrupt) and item.fault is Fault.BAD_LENGTH


ids = st.integers(0, p1.MAX_ID) | st.just(p1.BROADCAST_ID)
param_bytes = st.lists(st.sampled_from([0x00, 0xFF, 0xFE]) | st.integers(0, 255), max_size=60).map(bytes)
instructions = st.builds(Instruction, ids, st.integers(0, 255), param_bytes)
statuses = st.builds(Status, ids, st.integers(0, 255), param_bytes)


@given(instructions)
def test_decode_inverts_encode_instruction(packet):
    wire = p1.encode(packet)
    assert p1.decode(wire) == (len(wire), packet)


@given(statuses)
def test_decode_inverts_encode_status(packet):
    wire = p1.encode(packet)
    assert p1.decode(wire, status=True) == (len(wire), packet)


@given(st.lists(statuses, max_size=6), st.lists(st.integers(1, 30), max_size=20))
def test_a_stream_fed_in_any_chunks_yields_its_packets(stream, cuts):
    wire = b"".join(p1.encode(p) for p in stream)
    decoder, got, at = Decoder(functools.partial(p1.decode, status=True)), [], 0
    for size in cuts + [len(wire)]:
        got += decoder.feed(wire[at:at + size])
        at += size
    assert got == stream and decoder.pending == b""


@settings(max_examples=300)
@given(st.binary(max_size=300))
def test_any_bytes_decode_without_raising(blob):
    for status in (False, True):
        items, rest = p1.decode_all(blob, status=status)
        assert len(rest) < p1.MAX_PACKET_LEN and rest == blob[len(blob) - len(rest):]
        consumed = sum(len(i.data) if isinstance(i, Corrupt) else len(p1.encode(i)) for i in items)
        assert consumed + len(rest) == len(blob)
