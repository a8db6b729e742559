"""Dynamixel Protocol 1.0 codec: checksum, pure encode/decode. No I/O, no clock.

Packet layout (both directions, e-Manual "Protocol 1.0")::

    FF FF | ID | LEN | INST or ERR | PARAMS... | CHECKSUM

LEN counts the bytes after itself (instruction or error, parameters, checksum): len(params) + 2.
CHECKSUM = ~(ID + LEN + INST + PARAMS...) & 0xFF. There is no byte stuffing and no CRC; a status
packet carries one error byte whose bits are conditions, not a number (see `ERRBIT_*`), and no
instruction byte (a status is told from an instruction by who sends it: the emulator hears only the
client's instructions and its own echoes never come back on a pty).

`decode(buffer) -> (bytes_used, packet | None)` follows the 2.0 framer's contract (`protocol.py`):
``(0, None)`` wait for more bytes; ``(n > 0, None)`` drop n bytes and call again; a packet comes
with `checksum_ok` so the servo can answer with the checksum error bit.
"""
from __future__ import annotations

from dataclasses import dataclass

HEADER = b"\xff\xff"
BROADCAST_ID = 0xFE
MAX_ID = 0xFD                  # 0..253 on 1.0 (254 broadcast)
MAX_LEN = 0xFD                 # the SDK's RXPACKET_MAX_LEN is 250; a LEN byte above 253 is noise

# instructions (e-Manual Protocol 1.0; no REBOOT, no SYNC_READ, no BULK_WRITE)
PING, READ, WRITE, REG_WRITE, ACTION, FACTORY_RESET = 0x01, 0x02, 0x03, 0x04, 0x05, 0x06
SYNC_WRITE, BULK_READ = 0x83, 0x92

# error byte bits of a status packet
ERRBIT_VOLTAGE = 0x01          # input voltage outside the voltage limits
ERRBIT_ANGLE = 0x02            # Goal Position outside CW..CCW Angle Limit
ERRBIT_OVERHEAT = 0x04         # temperature above the temperature limit
ERRBIT_RANGE = 0x08            # a value out of its range
ERRBIT_CHECKSUM = 0x10         # the instruction packet's checksum was wrong
ERRBIT_OVERLOAD = 0x20         # the load cannot be held with the torque limit
ERRBIT_INSTRUCTION = 0x40      # undefined instruction, or ACTION without REG_WRITE


def checksum(body: bytes) -> int:
    """~sum & 0xFF of `body` (ID through the last parameter)."""
    return ~sum(body) & 0xFF


@dataclass(slots=True)
class Packet:
    """One decoded instruction packet (`params` without the checksum)."""

    servo_id: int
    instruction: int
    params: bytes
    checksum_ok: bool = True


def encode_instruction(servo_id: int, instruction: int, params: bytes = b"") -> bytes:
    """An instruction packet as it goes on the wire."""
    body = bytes((servo_id, len(params) + 2, instruction)) + bytes(params)
    return HEADER + body + bytes((checksum(body),))


def encode_status(servo_id: int, error: int, params: bytes = b"") -> bytes:
    """A status packet as a servo sends it."""
    body = bytes((servo_id, len(params) + 2, error & 0x7F)) + bytes(params)
    return HEADER + body + bytes((checksum(body),))


def decode(buffer: bytes | bytearray) -> tuple[int, Packet | None]:
    """Frame one instruction packet from the front of `buffer` (see the module docstring)."""
    n = len(buffer)
    i = buffer.find(HEADER)
    if i < 0:
        return (n - 1 if buffer[-1:] == b"\xff" else n, None)   # keep a possible half header
    if i > 0:
        return (i, None)
    if n < 4:
        return (0, None)
    if buffer[2] == 0xFF:          # FF FF FF ...: the header starts one byte later
        return (1, None)
    length = buffer[3]
    if length < 2 or length > MAX_LEN:
        return (1, None)
    total = 4 + length
    if n < total:
        return (0, None)
    body = bytes(buffer[2: total - 1])
    if checksum(body) != buffer[total - 1]:
        return (1, Packet(buffer[2], buffer[4], b"", checksum_ok=False))   # resync past this header
    return (total, Packet(body[0], body[2], body[3:]))


def decode_status(packet: bytes) -> tuple[int, int, bytes] | None:
    """(servo ID, error byte, params) of one whole status packet, or None if it is not one."""
    if len(packet) < 6 or packet[:2] != HEADER or packet[3] != len(packet) - 4:
        return None
    if checksum(packet[2:-1]) != packet[-1]:
        return None
    return packet[2], packet[4], bytes(packet[5:-1])
