"""The emulator's Protocol 1.0 codec on the e-Manual's example packets (Protocol 1.0 page,
"Instruction Details" examples), byte for byte."""
import pytest

from pantilt.sim import protocol1 as p

# (description, servo ID, instruction, params, the e-Manual's bytes)
INSTRUCTIONS = [
    ("PING ID 1", 1, p.PING, b"", "FF FF 01 02 01 FB"),
    ("READ the internal temperature of ID 1 (address 43, 1 byte)", 1, p.READ, bytes((0x2B, 0x01)),
     "FF FF 01 04 02 2B 01 CC"),
    ("WRITE ID = 1 to every servo (broadcast)", 0xFE, p.WRITE, bytes((0x03, 0x01)), "FF FF FE 04 03 03 01 F6"),
    ("REG_WRITE Goal Position 500 to ID 1", 1, p.REG_WRITE, bytes((0x1E, 0xF4, 0x01)), "FF FF 01 05 04 1E F4 01 E2"),
    ("ACTION (broadcast)", 0xFE, p.ACTION, b"", "FF FF FE 02 05 FA"),
    ("RESET ID 0", 0, p.FACTORY_RESET, b"", "FF FF 00 02 06 F7"),
    ("SYNC_WRITE position + speed of IDs 0..3", 0xFE, p.SYNC_WRITE,
     bytes.fromhex("1E04" "0010005001" "0120026003" "0230007001" "0320028003"),
     "FF FF FE 18 83 1E 04 00 10 00 50 01 01 20 02 60 03 02 30 00 70 01 03 20 02 80 03 12"),
    ("BULK_READ 2 bytes at 0x1E of ID 1 and at 0x24 of ID 2", 0xFE, p.BULK_READ,
     bytes.fromhex("00" "02011E" "020224"), "FF FF FE 09 92 00 02 01 1E 02 02 24 1D"),
]
STATUSES = [
    ("PING reply of ID 1", 1, 0, b"", "FF FF 01 02 00 FC"),
    ("temperature 32 degC of ID 1", 1, 0, bytes((0x20,)), "FF FF 01 03 00 20 DB"),
    ("RESET reply of ID 0", 0, 0, b"", "FF FF 00 02 00 FD"),
]


@pytest.mark.parametrize("what, servo_id, instruction, params, wire", INSTRUCTIONS, ids=[i[0] for i in INSTRUCTIONS])
def test_instruction_encodes_to_the_manuals_bytes_and_decodes_back(what, servo_id, instruction, params, wire):
    expected = bytes.fromhex(wire)
    assert p.encode_instruction(servo_id, instruction, params) == expected
    used, packet = p.decode(expected)
    assert used == len(expected)
    assert (packet.servo_id, packet.instruction, packet.params, packet.checksum_ok) == (servo_id, instruction,
                                                                                       params, True)


@pytest.mark.parametrize("what, servo_id, error, params, wire", STATUSES, ids=[s[0] for s in STATUSES])
def test_status_encodes_to_the_manuals_bytes(what, servo_id, error, params, wire):
    expected = bytes.fromhex(wire)
    assert p.encode_status(servo_id, error, params) == expected
    assert p.decode_status(expected) == (servo_id, error, params)


def test_a_wrong_checksum_is_reported_and_skipped_past_its_header():
    good = bytes.fromhex("FF FF 01 02 01 FB")
    bad = bytes.fromhex("FF FF 01 04 02 2B 01 CD")     # the READ example, checksum off by one
    buffer = bytearray(bad + good)
    used, packet = p.decode(buffer)
    assert packet is not None and not packet.checksum_ok and packet.servo_id == 1
    del buffer[:used]
    while True:               # the framer resynchronises on the next header
        used, packet = p.decode(buffer)
        del buffer[:used]
        if packet is not None:
            break
    assert (packet.instruction, packet.checksum_ok) == (p.PING, True)


def test_partial_packets_wait_and_noise_is_dropped():
    ping = bytes.fromhex("FF FF 01 02 01 FB")
    for cut in range(1, len(ping)):
        assert p.decode(ping[:cut]) == (0, None)
    used, packet = p.decode(b"\x00\x13" + ping)
    assert (used, packet) == (2, None)                  # drop the noise in front
    assert p.decode(b"\xff\xff\xff\x01")[0] == 1         # FF FF FF: the header starts one later
    assert p.decode(bytes.fromhex("FF FF 01 00 00"))[0] == 1   # LEN 0 (e.g. a 2.0 header FF FF FD 00)


def test_no_byte_stuffing_on_protocol_1():
    # a Goal Position of 0xFDFF would be stuffed on 2.0; on 1.0 the bytes go as they are
    packet = p.encode_instruction(1, p.WRITE, bytes((0x1E, 0xFF, 0xFF)))
    assert packet == bytes((0xFF, 0xFF, 1, 5, 3, 0x1E, 0xFF, 0xFF, ~(1 + 5 + 3 + 0x1E + 0xFF + 0xFF) & 0xFF))
