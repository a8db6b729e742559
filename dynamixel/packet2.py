"""Dynamixel Protocol 2.0 packets: encode and decode, byte stuffing, CRC. No I/O, no clock.

Layout (both directions, e-Manual "Protocol 2.0")::

    FF FF FD 00 | ID | LEN_L LEN_H | INST | [ERR] PARAMS... | CRC_L CRC_H

LEN counts the bytes after itself (instruction, error, stuffed parameters, CRC). Byte stuffing:
inside INST..last parameter every ``FF FF FD`` is sent as ``FF FF FD FD``; LEN and the CRC cover the
stuffed bytes, and the receiver unstuffs after checking the CRC. CRC-16/BUYPASS (`crc.crc16`) over
the header through the last parameter. A status packet is the instruction 0x55 followed by the
error byte. `decode` follows the contract in `packets`.
"""
from __future__ import annotations

from collections.abc import Iterable

from .crc import crc16
from .packets import Corrupt, Fault, Instruction, Item, Status, Step, sync_write_data
from .packets import decode_all as _decode_all

HEADER = b"\xff\xff\xfd\x00"
BROADCAST_ID = 0xFE
MAX_ID = 0xFC
MAX_PACKET_LEN = 1024          # the SDK's TX/RXPACKET_MAX_LEN: a longer declared packet is noise
STATUS = 0x55
_MIN_TOTAL = 10                # header, ID, LEN, INST, CRC

# instructions
PING, READ, WRITE, REG_WRITE, ACTION, FACTORY_RESET = 0x01, 0x02, 0x03, 0x04, 0x05, 0x06
REBOOT, CLEAR, CONTROL_TABLE_BACKUP = 0x08, 0x10, 0x20
SYNC_READ, SYNC_WRITE, FAST_SYNC_READ = 0x82, 0x83, 0x8A
BULK_READ, BULK_WRITE, FAST_BULK_READ = 0x92, 0x93, 0x9A

# status error numbers (low 7 bits of the error byte); bit 7 is the hardware alert
ERR_NONE, ERR_RESULT_FAIL, ERR_INSTRUCTION, ERR_CRC = 0, 1, 2, 3
ERR_DATA_RANGE, ERR_DATA_LENGTH, ERR_DATA_LIMIT, ERR_ACCESS = 4, 5, 6, 7
ALERT_BIT = 0x80


def error_number(error: int) -> int:
    """The error number of a status error byte (0 = none)."""
    return error & 0x7F


def has_alert(error: int) -> bool:
    """Whether a status error byte carries the hardware alert (read Hardware Error Status)."""
    return bool(error & ALERT_BIT)


def stuff(body: bytes) -> bytes:
    """Insert FD after every FF FF FD of the INST..params region."""
    return bytes(body).replace(b"\xff\xff\xfd", b"\xff\xff\xfd\xfd")


def unstuff(body: bytes) -> bytes:
    """Remove the stuffing byte after every FF FF FD."""
    return bytes(body).replace(b"\xff\xff\xfd\xfd", b"\xff\xff\xfd")


def _frame(servo_id: int, body: bytes) -> bytes:
    body = stuff(body)
    length = len(body) + 2
    if 7 + length > MAX_PACKET_LEN:
        raise ValueError(f"a Protocol 2.0 packet of {7 + length} bytes is longer than {MAX_PACKET_LEN}")
    packet = HEADER + bytes((servo_id & 0xFF, length & 0xFF, length >> 8)) + body
    crc = crc16(packet)
    return packet + bytes((crc & 0xFF, crc >> 8))


def encode_instruction(servo_id: int, instruction: int, params: bytes = b"") -> bytes:
    """An instruction packet as it goes on the wire (stuffed, with CRC)."""
    return _frame(servo_id, bytes((instruction,)) + bytes(params))


def encode_status(servo_id: int, error: int, params: bytes = b"") -> bytes:
    """A status packet as a servo sends it (stuffed, with CRC)."""
    return _frame(servo_id, bytes((STATUS, error & 0xFF)) + bytes(params))


def encode(packet: Instruction | Status) -> bytes:
    """`encode_instruction` or `encode_status`, by the packet's type."""
    if isinstance(packet, Status):
        return encode_status(packet.servo_id, packet.error, packet.params)
    return encode_instruction(packet.servo_id, packet.instruction, packet.params)


def encode_fast_status(blocks: Iterable[tuple[int, int, bytes]]) -> bytes:
    """The single FAST_SYNC_READ / FAST_BULK_READ reply for `blocks` of (error, servo_id, data).

    ``hdr FE LEN 55 [ERR ID DATA CRC]...``, LEN = 1 + sum(4 + len(data)). Each block's CRC is the
    running CRC of every byte sent so far (earlier CRC bytes included), so the last one is the packet
    CRC. Not byte-stuffed (the SDK does not unstuff these).
    """
    blocks = list(blocks)
    length = 1 + sum(4 + len(data) for _, _, data in blocks)
    out = bytearray(HEADER + bytes((BROADCAST_ID, length & 0xFF, length >> 8, STATUS)))
    crc = crc16(out)
    for error, servo_id, data in blocks:
        chunk = bytes((error & 0xFF, servo_id)) + bytes(data)
        crc = crc16(chunk, crc=crc)
        out += chunk + bytes((crc & 0xFF, crc >> 8))
        crc = crc16(out[-2:], crc=crc)
    return bytes(out)


def _resync(buffer: bytes, limit: int | None = None) -> int:
    """Bytes to drop after a broken packet at 0: up to the next header, else all of `limit` (the
    broken packet's bytes) or, with no limit, all but a partial header at the end."""
    nxt = buffer.find(HEADER, 1)
    if limit is not None:
        return nxt if 0 < nxt < limit else limit
    return nxt if nxt > 0 else max(1, len(buffer) - _partial_header(buffer))


def _partial_header(buffer: bytes) -> int:
    """Length of the longest end of `buffer` that begins a header (0..3)."""
    for keep in (3, 2, 1):
        if buffer[-keep:] == HEADER[:keep]:
            return keep
    return 0


def decode(buffer: bytes | bytearray) -> Step:
    """One step of framing at the front of `buffer`: ``(bytes_used, item)`` (see `packets`)."""
    buffer = bytes(buffer)
    n = len(buffer)
    start = buffer.find(HEADER)
    if start != 0:
        used = start if start > 0 else n - _partial_header(buffer)
        return (used, Corrupt(Fault.GARBAGE, buffer[:used])) if used else (0, None)
    if n < 7:
        return (0, None)
    servo_id, length = buffer[4], buffer[5] | (buffer[6] << 8)
    if servo_id > BROADCAST_ID or servo_id == 0xFD:
        used = _resync(buffer)
        return (used, Corrupt(Fault.BAD_HEADER, buffer[:used], servo_id))
    total = 7 + length
    if total < _MIN_TOTAL or total > MAX_PACKET_LEN:
        used = _resync(buffer)
        return (used, Corrupt(Fault.BAD_LENGTH, buffer[:used], servo_id))
    if n < total:
        return (0, None)
    if crc16(buffer[: total - 2]) != buffer[total - 2] | (buffer[total - 1] << 8):
        used = _resync(buffer, total)
        return (used, Corrupt(Fault.BAD_CRC, buffer[:used], servo_id, buffer[7]))
    body = unstuff(buffer[7: total - 2])
    if body[0] != STATUS:
        return (total, Instruction(servo_id, body[0], body[1:]))
    if len(body) < 2:
        return (total, Corrupt(Fault.TOO_SHORT, buffer[:total], servo_id, STATUS))
    return (total, Status(servo_id, body[1], body[2:]))


def decode_all(buffer: bytes | bytearray) -> tuple[list[Item], bytes]:
    """Every complete item at the front of `buffer`, and the bytes that remain."""
    return _decode_all(decode, buffer)


# Parameters of the instructions, as the e-Manual lays them out (little-endian addresses/lengths)
def _u16(value: int) -> bytes:
    return bytes((value & 0xFF, (value >> 8) & 0xFF))


def read_params(address: int, length: int) -> bytes:
    return _u16(address) + _u16(length)


def write_params(address: int, data: bytes) -> bytes:
    return _u16(address) + bytes(data)


def sync_read_params(address: int, length: int, servo_ids: Iterable[int]) -> bytes:
    return _u16(address) + _u16(length) + bytes(servo_ids)


def sync_write_params(address: int, length: int, data_by_id: Iterable[tuple[int, bytes]]) -> bytes:
    """SYNC_WRITE: address, length, then each servo's ID and its `length` bytes."""
    return _u16(address) + _u16(length) + sync_write_data(length, data_by_id)


def bulk_read_params(reads: Iterable[tuple[int, int, int]]) -> bytes:
    """BULK_READ: (servo_id, address, length) each."""
    return b"".join(bytes((servo_id,)) + _u16(address) + _u16(length) for servo_id, address, length in reads)


def bulk_write_params(writes: Iterable[tuple[int, int, bytes]]) -> bytes:
    """BULK_WRITE: (servo_id, address, data) each."""
    return b"".join(bytes((servo_id,)) + _u16(address) + _u16(len(data)) + bytes(data)
                    for servo_id, address, data in writes)
