"""CRC-16 of Protocol 2.0 packets (CRC-16/BUYPASS: poly 0x8005, init 0, not reflected, no final xor).

The same function as the SDK's `PacketHandler.updateCRC`, with its table built once instead of on
every call (the SDK rebuilds a 256-entry list each time: a quarter of a tick's packing time).
"""
from __future__ import annotations


def _table() -> tuple[int, ...]:
    out = []
    for byte in range(256):
        crc = byte << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x8005) if crc & 0x8000 else crc << 1
        out.append(crc & 0xFFFF)
    return tuple(out)


_TABLE = _table()


def crc16(data, length: int | None = None, crc: int = 0) -> int:
    """CRC of the first `length` bytes of `data` (all of them by default), continuing from `crc`."""
    table = _TABLE
    for i in range(len(data) if length is None else length):
        crc = ((crc << 8) & 0xFFFF) ^ table[((crc >> 8) ^ data[i]) & 0xFF]
    return crc
