"""The port `sim`, resolved by the controller (runtime.sim_factory): an emulator in this process that
serves the configured servos for as long as the bus talking to it is open, and nothing else."""
from __future__ import annotations

import dataclasses

import pytest

from pantilt.controller.errors import PortError, ServoMissingError
from pantilt.controller.runtime import sim_factory
from pantilt.controller.runtime.session import open_head_bus
from pantilt.controller.settings.model import DEFAULT_HEAD
from pantilt.drivers.head_bus import HeadBus
from pantilt.drivers.scan import scan
from pantilt.sim.bus import SimBus
from pantilt.sim.testing import no_leaks

# Another head than the default: tilt is an XL430 at ID 5 (model number 1060, e-Manual)
ODD_HEAD = dataclasses.replace(DEFAULT_HEAD, tilt=dataclasses.replace(
    DEFAULT_HEAD.tilt, servo_id=5, model="XL430-W250"))


def test_open_head_bus_on_sim_runs_on_an_emulator_that_closing_the_bus_stops():
    with no_leaks():
        with open_head_bus(ODD_HEAD) as bus:       # started: both servos pinged, checked, holding
            server = bus.embedded
            assert isinstance(server, SimBus) and server.running
            assert bus.port_path == server.port_path
            assert {s.servo_id: s.spec.model for s in server.servos} == {1: "XM430-W350", 5: "XL430-W250"}
            assert [s.read_register("Torque Enable") for s in server.servos] == [1, 1]
        assert not server.running


def test_a_refused_start_on_sim_stops_the_emulator_too(monkeypatch):
    def refuse(self):
        raise ServoMissingError("no servo answers at ID 5", 5)

    monkeypatch.setattr(HeadBus, "start", refuse)
    started = []
    real = sim_factory.start_embedded_bus
    monkeypatch.setattr(sim_factory, "start_embedded_bus", lambda head: started.append(real(head)) or started[-1])
    with no_leaks():
        with pytest.raises(ServoMissingError):
            open_head_bus(DEFAULT_HEAD)
    assert len(started) == 1 and not started[0].running


def test_a_device_path_starts_no_emulator(monkeypatch):
    monkeypatch.setattr(sim_factory, "start_embedded_bus", lambda *a, **k: pytest.fail("emulator started"))
    with SimBus() as other:     # a pty served elsewhere: to the controller, a device
        head = DEFAULT_HEAD.with_bus(port=other.port_path)
        with sim_factory.device_for(head) as device:
            assert device == other.port_path
        with open_head_bus(head, start=False) as bus:
            assert bus.embedded is None and bus.port_path == other.port_path


@pytest.mark.slow      # over a second of CPU: `make test` runs it, `make test-fast` does not
def test_scan_of_sim_finds_the_configured_servos_and_stops_its_emulator():
    with no_leaks():
        with sim_factory.device_for(ODD_HEAD) as device:
            found = scan(device, ODD_HEAD.bus.baud_rate)
    assert [(s.servo_id, s.model_name) for s in found] == [(1, "XM430-W350"), (5, "XL430-W250")]


def test_the_driver_alone_cannot_open_port_sim():
    with pytest.raises(PortError, match="port `sim` is an emulator the controller starts"):
        scan("sim", 1_000_000)
