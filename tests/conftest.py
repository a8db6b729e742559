"""Shared test helpers: a started head on a fresh emulated bus, on a pty or on virtual time.

Virtual time (`pantilt.sim.virtual`): the real driver, control loop and emulator in this process
with no pty, no thread and no real waiting, so a test's moves cost CPU only and never depend on
the machine being idle. Use it for behaviour; the pty (`started_head`, `SimBus`) for what is
about the wire, the unchanged SDK on a real port, or other processes.

- `virtual_started_head(seed, **bus)` / the `virtual_head` fixture: a `VirtualHead` (bus = a
  started HeadBus, sim = its VirtualBus, clock = their VirtualClock).
- the `virtual_sim` fixture: inside its test, port `sim` (`--sim`, `Head.open()`,
  `cli.app.main(argv)` in this process) is a VirtualBus on `virtual_sim.clock`; `virtual_sim.bus`
  is the latest one built, `virtual_sim.faults` / `.prepare` shape the next ones.
"""
import contextlib
from typing import NamedTuple

import pytest

from pantilt.controller.runtime import sim_factory
from pantilt.controller.settings.model import DEFAULT_HEAD
from pantilt.drivers.buses import head_bus_class
from pantilt.drivers.head_bus import HeadBus
from pantilt.sim.bus import SimBus
from pantilt.sim.faults import FaultConfig
from pantilt.sim.virtual import VirtualBus, VirtualClock


def head_on(path, **bus):
    """The default head on port `path`, with bus settings changed."""
    return DEFAULT_HEAD.with_bus(port=path, **bus)


@contextlib.contextmanager
def started_head(seed: int, **bus):
    """(sim, HeadBus) started on a fresh emulator whose fault draws use `seed`; closed after."""
    with SimBus(faults=FaultConfig(seed=seed)) as sim:
        head_bus = HeadBus(head_on(sim.port_path, **bus))
        head_bus.start()
        try:
            yield sim, head_bus
        finally:
            head_bus.close()


class VirtualHead(NamedTuple):
    bus: HeadBus
    sim: VirtualBus
    clock: VirtualClock


def virtual_head_bus(head, sim: VirtualBus) -> HeadBus:
    """A HeadBus of `head`'s protocol (not opened) on the virtual bus `sim`, which it closes with
    itself (`sim` serves again here if an earlier bus closed it: its servos keep their state)."""
    return head_bus_class(head)(head.with_bus(port=sim_factory.SIM_PORT), embedded=sim.start())


@contextlib.contextmanager
def virtual_started_head(seed: int = 0, *, head=None, faults: FaultConfig | None = None,
                         wire_timing: bool = True, **bus):
    """A started `VirtualHead`: `head` (default: DEFAULT_HEAD with `bus` settings changed) on a
    fresh VirtualBus of its servos whose fault draws use `seed`, its wire timed at the baud rate as
    a real bus is (so that every transaction takes time); closed after."""
    head = head if head is not None else head_on(sim_factory.SIM_PORT, **bus)
    clock = VirtualClock()
    sim = VirtualBus(sim_factory.head_servo_specs(head), faults=faults or FaultConfig(seed=seed),
                     wire_timing=wire_timing, baud_rate=head.bus.baud_rate, clock=clock).start()
    head_bus = virtual_head_bus(head, sim)
    try:
        head_bus.start()
        yield VirtualHead(head_bus, sim, clock)
    finally:
        head_bus.close()


@pytest.fixture
def virtual_head():
    """A started `VirtualHead` of the default head (bus, sim, clock)."""
    with virtual_started_head() as vh:
        yield vh


@pytest.fixture
def virtual_sim():
    """Port `sim` runs on virtual time for the test (module docstring): a `sim_factory.VirtualSim`."""
    with sim_factory.virtual_sim() as sim:
        yield sim


# the wire tier's port and configuration: an emulator's pty, or a real head's (make test-hardware)
from wire_fixtures import wire_config, wire_port  # noqa: E402,F401
