"""What the codecs decode to, for both protocols, and the streaming `Decoder` over either.

A decode step never raises for bad bytes: it returns ``(bytes_used, item)`` where item is

- ``None`` with ``bytes_used == 0``: the buffer holds no complete packet yet; wait for more bytes;
- an `Instruction` or a `Status`: a whole, checked packet of ``bytes_used`` bytes;
- a `Corrupt`: ``bytes_used`` bytes (> 0) that are not a packet (garbage before a header, a bad
  CRC or checksum, an impossible length): drop them and go on.

A declared length is bounded (the protocol's maximum packet), so no input makes a decoder wait for
or hold more than one maximum packet.
"""
from __future__ import annotations

import enum
from collections.abc import Callable, Iterable
from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class Instruction:
    """An instruction packet: `params` as the instruction means them (unstuffed on 2.0)."""

    servo_id: int
    instruction: int
    params: bytes = b""


@dataclass(frozen=True, slots=True)
class Status:
    """A status packet. `error` is the raw error byte: on 2.0 bit 7 the alert and the low 7 bits an
    error number; on 1.0 a bit field of conditions."""

    servo_id: int
    error: int
    params: bytes = b""


class Fault(enum.Enum):
    """Why bytes were not a packet."""

    GARBAGE = "garbage before a header"
    BAD_CRC = "CRC mismatch"                 # 2.0
    BAD_CHECKSUM = "checksum mismatch"       # 1.0
    BAD_LENGTH = "length field out of range"
    BAD_HEADER = "reserved byte or ID out of range"
    TOO_SHORT = "status packet without an error byte"


@dataclass(frozen=True, slots=True)
class Corrupt:
    """Bytes that are not a packet. `servo_id`/`instruction` are what the broken packet claimed (None
    for garbage), so a servo can answer a bad CRC with CRC Error as real ones do."""

    fault: Fault
    data: bytes
    servo_id: int | None = None
    instruction: int | None = None


Packet = Instruction | Status
Item = Instruction | Status | Corrupt
Step = tuple[int, "Item | None"]


def decode_all(step: Callable[[bytes], Step], buffer: bytes | bytearray) -> tuple[list[Item], bytes]:
    """Every complete item at the front of `buffer` and the bytes that remain (a partial packet)."""
    items: list[Item] = []
    view = bytes(buffer)
    while view:
        used, item = step(view)
        if used == 0:
            break
        if item is not None:
            items.append(item)
        view = view[used:]
    return items, view


def sync_write_data(length: int, data_by_id: Iterable[tuple[int, bytes]]) -> bytes:
    """SYNC_WRITE's data after its address and length, either protocol: each servo's ID and its
    `length` bytes (ValueError naming the servo whose data is not `length` bytes)."""
    out = bytearray()
    for servo_id, data in data_by_id:
        if len(data) != length:
            raise ValueError(f"servo {servo_id}: {len(data)} bytes of data for a sync write of {length}")
        out += bytes((servo_id,)) + bytes(data)
    return bytes(out)


class Decoder:
    """A byte stream in, items out: `feed(data)` returns what `data` completed and keeps the rest.

    `step` is one codec's decode (`packet2.decode`, or `functools.partial(packet1.decode,
    status=True)`). What it keeps is at most one partial packet, bounded by the protocol's maximum.
    """

    def __init__(self, step: Callable[[bytes], Step]):
        self._step = step
        self._pending = b""

    @property
    def pending(self) -> bytes:
        """Bytes of a packet not complete yet."""
        return self._pending

    def feed(self, data: bytes | bytearray) -> list[Item]:
        items, self._pending = decode_all(self._step, self._pending + bytes(data))
        return items

    def clear(self) -> None:
        self._pending = b""
