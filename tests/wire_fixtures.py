"""The port and configuration the `hardware` tests (tests/test_wire.py) run on: a fresh emulator's
pty by default; a real head's port in hardware mode (`PANTILT_TEST_PORT=/dev/ttyUSB0 make
test-hardware`, with PANTILT_TEST_CONFIG=head.yaml for a head other than the packaged one).
Imported by conftest.py, so every test file can ask for them."""
from __future__ import annotations

import os

import pytest

from pantilt.controller.settings.model import DEFAULT_HEAD
from pantilt.sim.bus import SimBus

HARDWARE_PORT_VARIABLE = "PANTILT_TEST_PORT"
HARDWARE_CONFIG_VARIABLE = "PANTILT_TEST_CONFIG"


def hardware_port() -> str | None:
    """$PANTILT_TEST_PORT, or None (the emulator's pty then)."""
    return os.environ.get(HARDWARE_PORT_VARIABLE, "").strip() or None


@pytest.fixture
def wire_port():
    """The device the `hardware` tests talk to: $PANTILT_TEST_PORT (a real head, or a `pantilt sim`
    in another process) when set, else the pty of a fresh emulator of the packaged head."""
    port = hardware_port()
    if port is None:
        with SimBus() as sim:
            yield sim.port_path
        return
    if not os.path.exists(port):
        pytest.fail(f"{HARDWARE_PORT_VARIABLE}={port}: no such device", pytrace=False)
    if os.environ.get("PYTEST_XDIST_WORKER"):     # one bus, one controller: tests in parallel would fight
        pytest.fail(f"{HARDWARE_PORT_VARIABLE} is set: a real bus takes one test at a time "
                    "(make test-hardware; or unset it for the emulator)", pytrace=False)
    yield port


@pytest.fixture
def wire_config():
    """(--config flags, HeadConfig) of the head behind `wire_port`: $PANTILT_TEST_CONFIG or the
    packaged configuration."""
    from pantilt.controller.settings.head_file import load_config

    path = os.environ.get(HARDWARE_CONFIG_VARIABLE, "").strip()
    if path and hardware_port() is None:
        pytest.fail(f"{HARDWARE_CONFIG_VARIABLE} needs {HARDWARE_PORT_VARIABLE} (the emulator is the packaged head)",
                    pytrace=False)
    return (["--config", path], load_config(path)) if path else ([], DEFAULT_HEAD)
