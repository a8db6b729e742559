"""Shared test helpers: a started head on a fresh emulated bus."""
import contextlib

from pantilt.controller.settings.model import DEFAULT_HEAD
from pantilt.drivers.head_bus import HeadBus
from pantilt.sim.bus import SimBus
from pantilt.sim.faults import FaultConfig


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


# the wire tier's port and configuration: an emulator's pty, or a real head's (make test-hardware)
from wire_fixtures import wire_config, wire_port  # noqa: E402,F401
