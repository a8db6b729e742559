"""The one place the port `sim` is resolved: emulated buses built from a head configuration.

`port: sim` (or `--sim`) means an emulator inside this process, serving the configured servos on a
pty for as long as the bus that talks to it is open. The driver only opens device paths, and the
emulator knows nothing of configurations (both sit below the controller), so the controller builds
the one and hands its pty to the other: `embedded_bus_for` here, used by `session.open_head_bus`,
`device_for` (scan) and `sim_bus_for` (`pantilt sim`, on a pty for other processes).

Inside `with virtual_sim() as sim:` the embedded emulator of port `sim` is a `VirtualBus` on
`sim.clock` instead (no pty, no thread, no real waiting: the driver and the control loop run on
virtual time); `sim.buses` are the buses built meanwhile. For tests: `--sim` commands and
`Head.open()` run in-process in a fraction of their real time. Scans (`device_for`) stay on a pty.
"""
from __future__ import annotations

import contextlib
from dataclasses import dataclass, field
from typing import Callable, Iterator

from pantilt.sim.bus import SimBus
from pantilt.sim.faults import FaultConfig
from pantilt.sim.servo import ServoSpec
from pantilt.sim.servo1 import ServoSpec1
from pantilt.sim.virtual import VirtualBus, VirtualClock

from ..settings.model import HeadConfig

SIM_PORT = "sim"   # the port name of the embedded emulator (config `bus.port`, `--sim`)


def head_servo_specs(head: HeadConfig) -> list[ServoSpec] | list[ServoSpec1]:
    """One ServoSpec per joint of `head` (ServoSpec1 on a Protocol 1.0 bus), the horn starting at
    the joint's zero (0 deg)."""
    if int(head.bus.protocol) == 1:
        return [ServoSpec1(j.servo_id, j.model, position_ticks=j.zero_offset_ticks) for j in head.joints]
    return [ServoSpec(j.servo_id, j.model, position_ticks=j.zero_offset_ticks) for j in head.joints]


def sim_bus_for(head: HeadConfig, faults: FaultConfig | None = None, *, wire_timing: bool = False,
                match_baud: bool = False) -> SimBus:
    """A SimBus (not started) with the servos of `head` at its baud rate."""
    return SimBus(head_servo_specs(head), faults=faults, wire_timing=wire_timing,
                  baud_rate=head.bus.baud_rate, match_baud=match_baud)


def start_embedded_bus(head: HeadConfig, faults: FaultConfig | None = None, *,
                       wire_timing: bool = False) -> SimBus:
    """A started SimBus with the servos of `head`; the caller must close() it."""
    return sim_bus_for(head, faults, wire_timing=wire_timing).start()


@dataclass
class VirtualSim:
    """What `virtual_sim()` builds the embedded emulators with, and what it built."""

    clock: VirtualClock = field(default_factory=VirtualClock)
    faults: FaultConfig | None = None                     # given to each bus built (shared)
    wire_timing: bool = True                              # time passes on the wire, as on a real bus
    prepare: Callable[[VirtualBus], None] | None = None   # called with each bus before it serves
    shared: bool = False          # one emulator for every open (servos keep their state, as a real head)
    buses: list[VirtualBus] = field(default_factory=list)

    def build(self, head: HeadConfig) -> VirtualBus:
        """A started VirtualBus with the servos of `head` (with `shared`: the first one, again)."""
        if self.shared and self.buses:
            return self.buses[0].start()
        bus = VirtualBus(head_servo_specs(head), faults=self.faults, wire_timing=self.wire_timing,
                         baud_rate=head.bus.baud_rate, clock=self.clock)
        if self.prepare is not None:
            self.prepare(bus)
        self.buses.append(bus)
        return bus.start()

    @property
    def bus(self) -> VirtualBus:
        """The latest bus built (AssertionError if none)."""
        assert self.buses, "no embedded emulator was built on virtual time"
        return self.buses[-1]


_virtual: list[VirtualSim] = []    # the innermost `virtual_sim()` block in force (any thread)


@contextlib.contextmanager
def virtual_sim(sim: VirtualSim | None = None) -> Iterator[VirtualSim]:
    """Within the block, port `sim` is an emulator on virtual time (module docstring)."""
    sim = sim if sim is not None else VirtualSim()
    _virtual.append(sim)
    try:
        yield sim
    finally:
        _virtual.remove(sim)


def embedded_bus_for(head: HeadConfig) -> "SimBus | VirtualBus | _KeptEmulator | None":
    """A started embedded emulator for `head` when its port is `sim` (the caller closes it with the
    bus that talks to it), else None: a device path is the driver's to open. On virtual time inside
    `virtual_sim()`; inside `kept_emulator()`, that block's emulator."""
    if head.bus.port != SIM_PORT:
        return None
    if _kept:
        return _KeptEmulator(_kept[-1])
    return _virtual[-1].build(head) if _virtual else start_embedded_bus(head)


_kept: list[SimBus | VirtualBus] = []   # the innermost `kept_emulator()` block's emulator


class _KeptEmulator:
    """A kept emulator as a bus's embedded server: closing the bus leaves it serving."""

    def __init__(self, emulator: SimBus | VirtualBus):
        self.emulator = emulator
        self.port_path = emulator.port_path
        if isinstance(emulator, VirtualBus):
            self.link = emulator.link

    def close(self) -> None:
        pass


@contextlib.contextmanager
def kept_emulator(head: HeadConfig, prepare: Callable[[SimBus | VirtualBus], None] | None = None,
                  ) -> Iterator[SimBus | VirtualBus]:
    """One emulator of `head`'s servos (at its baud rate, each servo hearing only its own baud
    rate) for the whole block, `prepare`d before it serves: every bus opened on port `sim` within
    the block talks to it, and closing one leaves it serving (`pantilt setup --sim` opens it at
    several baud rates, then moves the head). On virtual time inside `virtual_sim()` (it is then
    that block's bus too, prepared by its `prepare` after this `prepare`). Without wire timing: the wire clock
    models one bit rate, and a setup changes the line's."""
    sim = _virtual[-1] if _virtual else None
    virtual = None if sim is None else VirtualBus(
        head_servo_specs(head), faults=sim.faults, wire_timing=False, baud_rate=head.bus.baud_rate,
        clock=sim.clock, match_baud=True)
    emulator: SimBus | VirtualBus = (
        virtual if virtual is not None else SimBus(head_servo_specs(head), baud_rate=head.bus.baud_rate,
                                                   match_baud=True))
    if prepare is not None:
        prepare(emulator)
    if sim is not None and virtual is not None:   # the test's hook last: it may change what `prepare` did
        if sim.prepare is not None:
            sim.prepare(virtual)
        sim.buses.append(virtual)
    emulator.start()
    _kept.append(emulator)
    try:
        yield emulator
    finally:
        _kept.remove(emulator)
        emulator.close()


def on_virtual_time(bus: object) -> bool:
    """Whether `bus` (a HeadBus) talks to an emulator on virtual time: its clock moves only when
    its user sleeps or waits, so a loop on it is stepped by its user, not run by a thread."""
    embedded = getattr(bus, "embedded", None)
    return isinstance(getattr(embedded, "emulator", embedded), VirtualBus)


@contextlib.contextmanager
def device_for(head: HeadConfig) -> Iterator[str]:
    """The device path to open for `head` within the block: its port, or for `sim` the pty of an
    embedded emulator started for the block."""
    embedded = start_embedded_bus(head) if head.bus.port == SIM_PORT else None   # a pty: scans open a path
    try:
        yield head.bus.port if embedded is None else str(embedded.port_path)   # started: it has one
    finally:
        if embedded is not None:
            embedded.close()
