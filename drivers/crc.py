"""CRC-16 of Protocol 2.0 packets (CRC-16/BUYPASS: poly 0x8005, init 0, not reflected, no final xor).

The same function as the SDK's `PacketHandler.updateCRC`, from crcmod-plus's C extension: ~0.2 us
a packet where a Python loop takes 2.5-6 us, and each control tick checks two replies and builds
a request (the SDK's own loop also rebuilds its 256-entry table on every call).
"""
from __future__ import annotations

import crcmod

_crc16_buypass = crcmod.mkCrcFun(0x18005, initCrc=0, rev=False, xorOut=0)


def crc16(data, length: int | None = None, crc: int = 0) -> int:
    """CRC of the first `length` bytes of `data` (all of them by default), continuing from `crc`.
    `data` may be a list of byte values (the SDK's packet lists) or any bytes-like object."""
    if length is not None:
        data = data[:length]
    if not isinstance(data, (bytes, bytearray, memoryview)):
        data = bytes(data)
    return _crc16_buypass(data, crc)
