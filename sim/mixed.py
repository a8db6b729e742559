"""One wire shared by servos of both protocols (a user who plugged an X-series servo and an AX-12A
into one adapter): the emulated buses of each protocol on one virtual clock, as one byte link.

    clock = VirtualClock()
    wire = MixedWire([VirtualBus([ServoSpec(1)], clock=clock), VirtualBus([ServoSpec1(1)], clock=clock)])

Every request reaches every bus (each bus's framer drops the other protocol's packets, as the
servos do: a 2.0 header `FF FF FD 00` is a 1.0 packet with LEN 0, and a 1.0 packet has no 2.0
header), and the replies of all of them come back on the one line in the order they are due.
"""
from __future__ import annotations

from typing import Sequence

from .virtual import VirtualBus


class MixedWire:
    """Several `VirtualBus`es on one clock as one byte link (module docstring); a context manager."""

    def __init__(self, buses: Sequence[VirtualBus]):
        clocks = {id(bus.clock) for bus in buses}
        if len(clocks) != 1:
            raise ValueError("the buses of one wire must share one clock")
        self.buses = list(buses)
        self.clock = self.buses[0].clock

    def __enter__(self) -> "MixedWire":
        for bus in self.buses:
            bus.start()
        return self

    def __exit__(self, *exc) -> None:
        for bus in self.buses:
            bus.close()

    @property
    def port_path(self) -> str | None:
        return "mixed:" + "+".join(str(bus.port_path) for bus in self.buses) if self.buses[0].running else None

    @property
    def line_baud_rate(self) -> int | None:
        return self.buses[0].line_baud_rate

    @line_baud_rate.setter
    def line_baud_rate(self, rate: int | None) -> None:
        for bus in self.buses:
            bus.line_baud_rate = rate

    @property
    def servos(self) -> list:
        return [servo for bus in self.buses for servo in bus.servos]

    def write(self, data: bytes) -> int:
        for bus in self.buses:
            bus.write(data)
        return len(data)

    def read(self, max_bytes: int) -> bytes:
        out = bytearray()
        for bus in sorted(self.buses, key=lambda b: b.next_due_s() or 0.0):   # the earlier reply first
            out += bus.read(max_bytes - len(out))
        return bytes(out)

    def wait(self, until_s: float) -> None:
        due = [d for d in (bus.next_due_s() for bus in self.buses) if d is not None]
        self.clock.advance_to(min([until_s, *due]))
