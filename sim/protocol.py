"""Dynamixel Protocol 2.0 codec: CRC, byte stuffing, pure encode/decode. No I/O, no clock.

Packet layout (both directions)::

    FF FF FD 00 | ID | LEN_L LEN_H | INST | [ERR] PARAMS... | CRC_L CRC_H

LEN counts the bytes after itself (instruction, error, stuffed parameters, CRC). Byte stuffing: inside
INST..last parameter, every ``FF FF FD`` is sent as ``FF FF FD FD``; LEN and the CRC cover the stuffed
bytes and the receiver unstuffs after checking the CRC. CRC-16/BUYPASS (poly 0x8005, init 0, not
reflected, no final xor) over the header through the last parameter.

`decode(buffer) -> (bytes_used, packet | None)` is the framer the emulator runs on its input:
``(0, None)`` means "wait for more bytes"; ``(n > 0, None)`` means "n bytes were garbage or a broken
packet, drop them and call again"; a packet comes with `crc_ok` so the caller can answer CRC Error.
"""
from __future__ import annotations

from dataclasses import dataclass

import crcmod

HEADER = b"\xff\xff\xfd\x00"
BROADCAST_ID = 0xFE
MAX_ID = 0xFC
MAX_PACKET_LEN = 1024          # the SDK's TX/RXPACKET_MAX_LEN: longer LEN fields are noise
STATUS = 0x55

# instructions
PING, READ, WRITE, REG_WRITE, ACTION, FACTORY_RESET = 0x01, 0x02, 0x03, 0x04, 0x05, 0x06
REBOOT, CLEAR, CONTROL_TABLE_BACKUP = 0x08, 0x10, 0x20
SYNC_READ, SYNC_WRITE, FAST_SYNC_READ = 0x82, 0x83, 0x8A
BULK_READ, BULK_WRITE, FAST_BULK_READ = 0x92, 0x93, 0x9A

# status error numbers (low 7 bits of the error byte); bit 7 is the hardware alert
ERR_NONE, ERR_RESULT_FAIL, ERR_INSTRUCTION, ERR_CRC = 0, 1, 2, 3
ERR_DATA_RANGE, ERR_DATA_LENGTH, ERR_DATA_LIMIT, ERR_ACCESS = 4, 5, 6, 7
ALERT_BIT = 0x80


# CRC-16/BUYPASS from crcmod-plus's C extension (a Python loop is ~10x slower, and every request
# and reply is checked): crc16(data, crc=0) continues from `crc`; `data` is any bytes-like object.
crc16 = crcmod.mkCrcFun(0x18005, initCrc=0, rev=False, xorOut=0)


def stuff(body: bytes) -> bytes:
    """Insert FD after every FF FF FD of the INST..params region."""
    if b"\xff\xff\xfd" not in body:
        return bytes(body)
    return bytes(body).replace(b"\xff\xff\xfd", b"\xff\xff\xfd\xfd")


def unstuff(body: bytes) -> bytes:
    """Remove the stuffing byte after every FF FF FD."""
    if b"\xff\xff\xfd\xfd" not in body:
        return bytes(body)
    return bytes(body).replace(b"\xff\xff\xfd\xfd", b"\xff\xff\xfd")


@dataclass(slots=True)
class Packet:
    """One decoded packet. `params` is unstuffed; for a status packet `error` is the error byte."""

    servo_id: int
    instruction: int
    params: bytes
    crc_ok: bool = True
    error: int | None = None   # status packets only

    @property
    def is_status(self) -> bool:
        return self.instruction == STATUS


def _frame(servo_id: int, body: bytes) -> bytes:
    body = stuff(body)
    head = HEADER + bytes((servo_id, (len(body) + 2) & 0xFF, (len(body) + 2) >> 8))
    packet = head + body
    crc = crc16(packet)
    return packet + bytes((crc & 0xFF, crc >> 8))


def encode_instruction(servo_id: int, instruction: int, params: bytes = b"") -> bytes:
    """An instruction packet as it goes on the wire (stuffed, with CRC)."""
    return _frame(servo_id, bytes((instruction,)) + bytes(params))


def encode_status(servo_id: int, error: int, params: bytes = b"") -> bytes:
    """A status packet as a servo sends it (stuffed, with CRC)."""
    return _frame(servo_id, bytes((STATUS, error & 0xFF)) + bytes(params))


def encode_fast_status(blocks: list[tuple[int, int, bytes]]) -> bytes:
    """The single FAST_SYNC_READ / FAST_BULK_READ reply for `blocks` of (error, servo_id, data).

    ``hdr FE LEN 55 [ERR ID DATA CRC]...``, LEN = 1 + sum(4 + len(data)). Each block's CRC is the running
    CRC of every byte sent so far (earlier CRC bytes included), so the last one is the packet CRC.
    Not byte-stuffed (the SDK does not unstuff these).
    """
    length = 1 + sum(4 + len(data) for _, _, data in blocks)
    out = bytearray(HEADER + bytes((BROADCAST_ID, length & 0xFF, length >> 8, STATUS)))
    crc = crc16(out)
    for error, servo_id, data in blocks:
        chunk = bytes((error & 0xFF, servo_id)) + bytes(data)
        crc = crc16(chunk, crc)
        out += chunk
        out += bytes((crc & 0xFF, crc >> 8))
        crc = crc16(out[-2:], crc)
    return bytes(out)


def _find_header(buffer, start: int) -> int:
    """Index of the next FF FF FD that is not a stuffed FF FF FD FD, or -1."""
    while True:
        i = buffer.find(b"\xff\xff\xfd", start)
        if i < 0 or i + 3 >= len(buffer) or buffer[i + 3] != 0xFD:
            return i
        start = i + 1


def decode(buffer: bytes | bytearray) -> tuple[int, Packet | None]:
    """Frame one packet from the front of `buffer`. See the module docstring for the contract."""
    n = len(buffer)
    i = _find_header(buffer, 0)
    if i < 0:
        # keep a possible partial header (FF or FF FF) at the end, drop the rest
        keep = 2 if buffer[-2:] == b"\xff\xff" else 1 if buffer[-1:] == b"\xff" else 0
        return (n - keep, None)
    if i > 0:
        return (i, None)
    if n < 7:
        return (0, None)
    if buffer[3] != 0x00:
        return (1, None)
    length = buffer[5] | (buffer[6] << 8)
    if length < 3 or length + 7 > MAX_PACKET_LEN:
        return (1, None)
    total = 7 + length
    if n < total:
        return (0, None)
    crc = buffer[total - 2] | (buffer[total - 1] << 8)
    crc_ok = crc16(memoryview(buffer)[: total - 2]) == crc
    if not crc_ok:
        # answer CRC Error only if the caller wants to; resync just past this header
        packet = Packet(buffer[4], buffer[7], b"", crc_ok=False)
        return (1, packet)
    body = unstuff(bytes(buffer[7: total - 2]))
    instruction = body[0]
    if instruction == STATUS:
        if len(body) < 2:
            return (1, None)
        return (total, Packet(buffer[4], STATUS, body[2:], error=body[1]))
    return (total, Packet(buffer[4], instruction, body[1:]))
