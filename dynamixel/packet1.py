"""Dynamixel Protocol 1.0 packets: encode and decode, checksum. No I/O, no clock.

Layout (both directions, e-Manual "Protocol 1.0")::

    FF FF | ID | LEN | INST or ERR | PARAMS... | CHECKSUM

LEN counts the bytes after itself: len(params) + 2. CHECKSUM = ~(ID + LEN + INST + PARAMS...) & 0xFF
(`crc.checksum1`). No byte stuffing. A status packet carries an error byte where an instruction
carries its instruction, so the wire does not tell them apart: `decode(buffer, status=...)` is told
which one the caller listens for (a servo hears instructions, a controller statuses). The error
byte is a bit field (`ERRBIT_*`). `decode` follows the contract in `packets`.
"""
from __future__ import annotations

from collections.abc import Iterable

from .crc import checksum1
from .packets import Corrupt, Fault, Instruction, Item, Status, Step, sync_write_data
from .packets import decode_all as _decode_all

HEADER = b"\xff\xff"
BROADCAST_ID = 0xFE
MAX_ID = 0xFD                  # 0..253 (254 broadcast)
MAX_LEN = 0xFD                 # a LEN byte above 253 is noise (the SDK's RXPACKET_MAX_LEN is 250)
MAX_PACKET_LEN = 4 + MAX_LEN

# instructions (e-Manual Protocol 1.0; MX/X firmware add REBOOT)
PING, READ, WRITE, REG_WRITE, ACTION, FACTORY_RESET = 0x01, 0x02, 0x03, 0x04, 0x05, 0x06
REBOOT, SYNC_WRITE, BULK_READ = 0x08, 0x83, 0x92

# error byte bits of a status packet
ERRBIT_VOLTAGE = 0x01          # input voltage outside the voltage limits
ERRBIT_ANGLE = 0x02            # Goal Position outside CW..CCW Angle Limit
ERRBIT_OVERHEAT = 0x04         # temperature above the temperature limit
ERRBIT_RANGE = 0x08            # a value out of its range
ERRBIT_CHECKSUM = 0x10         # the instruction packet's checksum was wrong
ERRBIT_OVERLOAD = 0x20         # the load cannot be held with the torque limit
ERRBIT_INSTRUCTION = 0x40      # undefined instruction, or ACTION without REG_WRITE


def _frame(servo_id: int, first: int, params: bytes) -> bytes:
    if len(params) + 2 > MAX_LEN:
        raise ValueError(f"a Protocol 1.0 packet of {len(params)} parameters is longer than {MAX_LEN - 2}")
    body = bytes((servo_id & 0xFF, len(params) + 2, first & 0xFF)) + bytes(params)
    return HEADER + body + bytes((checksum1(body),))


def encode_instruction(servo_id: int, instruction: int, params: bytes = b"") -> bytes:
    """An instruction packet as it goes on the wire."""
    return _frame(servo_id, instruction, params)


def encode_status(servo_id: int, error: int, params: bytes = b"") -> bytes:
    """A status packet as a servo sends it."""
    return _frame(servo_id, error, params)


def encode(packet: Instruction | Status) -> bytes:
    """`encode_instruction` or `encode_status`, by the packet's type."""
    if isinstance(packet, Status):
        return encode_status(packet.servo_id, packet.error, packet.params)
    return encode_instruction(packet.servo_id, packet.instruction, packet.params)


def decode(buffer: bytes | bytearray, *, status: bool = False) -> Step:
    """One step of framing at the front of `buffer`: ``(bytes_used, item)`` (see `packets`); a
    packet is a `Status` when `status`, else an `Instruction`."""
    buffer = bytes(buffer)
    n = len(buffer)
    start = buffer.find(HEADER)
    if start != 0:
        used = start if start > 0 else n - (1 if buffer[-1:] == b"\xff" else 0)
        return (used, Corrupt(Fault.GARBAGE, buffer[:used])) if used else (0, None)
    if n < 4:
        return (0, None)
    if buffer[2] == 0xFF:          # FF FF FF ...: the header starts one byte later
        return (1, Corrupt(Fault.GARBAGE, buffer[:1]))
    servo_id, length = buffer[2], buffer[3]
    if length < 2 or length > MAX_LEN:
        used = _resync(buffer, None)
        return (used, Corrupt(Fault.BAD_LENGTH, buffer[:used], servo_id))
    total = 4 + length
    if n < total:
        return (0, None)
    if checksum1(buffer[2: total - 1]) != buffer[total - 1]:
        used = _resync(buffer, total)
        return (used, Corrupt(Fault.BAD_CHECKSUM, buffer[:used], servo_id, None if status else buffer[4]))
    params = buffer[5: total - 1]
    if status:
        return (total, Status(servo_id, buffer[4], params))
    return (total, Instruction(servo_id, buffer[4], params))


def _resync(buffer: bytes, limit: int | None) -> int:
    """Bytes to drop after a broken packet at 0: up to the next header within `limit` (the broken
    packet's length), else `limit`; with no limit, up to the next header or a trailing FF."""
    nxt = buffer.find(HEADER, 1)
    if limit is not None:
        return nxt if 0 < nxt < limit else limit
    if nxt > 0:
        return nxt
    return max(1, len(buffer) - (1 if buffer[-1:] == b"\xff" else 0))


def decode_all(buffer: bytes | bytearray, *, status: bool = False) -> tuple[list[Item], bytes]:
    """Every complete item at the front of `buffer`, and the bytes that remain."""
    return _decode_all(lambda data: decode(data, status=status), buffer)


# Parameters of the instructions, as the e-Manual lays them out (1-byte addresses and lengths)
def read_params(address: int, length: int) -> bytes:
    return bytes((address, length))


def write_params(address: int, data: bytes) -> bytes:
    return bytes((address,)) + bytes(data)


def sync_write_params(address: int, length: int, data_by_id: Iterable[tuple[int, bytes]]) -> bytes:
    """SYNC_WRITE: address, length, then each servo's ID and its `length` bytes."""
    return bytes((address, length)) + sync_write_data(length, data_by_id)


def bulk_read_params(reads: Iterable[tuple[int, int, int]]) -> bytes:
    """BULK_READ (MX): a 0 byte, then (length, servo_id, address) for each (servo_id, address, length)."""
    return b"\x00" + b"".join(bytes((length, servo_id, address)) for servo_id, address, length in reads)
