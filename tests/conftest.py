"""Shared test helpers: a started head on a fresh emulated bus, on a pty or on virtual time; the
leak check every test runs under (at the end: no thread, process, pty, pipe or socket outlives a test).

Virtual time (`pantilt.sim.virtual`): the real driver, control loop and emulator in this process
with no pty, no thread and no real waiting, so a test's moves cost CPU only and never depend on
the machine being idle. Use it for behaviour; the pty (`started_head`, `SimBus`) for what is
about the wire, the unchanged SDK on a real port, or other processes.

- `virtual_started_head(seed, **bus)` / the `virtual_head` fixture: a `VirtualHead` (bus = a
  started HeadBus, sim = its VirtualBus, clock = their VirtualClock).
- the `virtual_sim` fixture: inside its test, port `sim` (`--sim`, `Head.open()`,
  `cli.app.main(argv)` in this process) is a VirtualBus on `virtual_sim.clock`; `virtual_sim.bus`
  is the latest one built, `virtual_sim.faults` / `.prepare` shape the next ones.
- the `browser` fixture (tests/browser_support.py): headless Chromium, one per module; with
  `new_page(browser, viewport=...)` from there for a page whose every wait is bounded.
"""
import contextlib
import os
import signal
from typing import NamedTuple

import pytest

from pantilt.controller.runtime import sim_factory
from pantilt.controller.settings.model import DEFAULT_HEAD
from pantilt.drivers.buses import head_bus_class
from pantilt.drivers.head_bus import HeadBus
from pantilt.sim.bus import SimBus
from pantilt.sim.faults import FaultConfig
from pantilt.sim.testing import Resources, wait_until_released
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


# ------------------------------------------------------------------ the leak check (autouse, every test)
# Nothing a test starts may outlive it: no thread, child process, pty, pipe or socket. A resource
# may take a while to end (a thread joining, a child exiting on a loaded machine): each is waited for
# up to LEAK_DEADLINE_S, then the test errors in its teardown, naming what leaked.
# A module-scoped fixture's resources belong to the module: they are already held when a test
# starts, and the module-scoped check (set up before the module's other fixtures, torn down after
# them) sees that they end. A module whose shared fixture creates resources lazily and keeps them
# across tests (a web console that opens its head on the first command) says so with
# `pytestmark = pytest.mark.module_owned_resources`: its tests are checked together, at module end.
# A test that failed is not checked (its traceback keeps its objects, and their files, alive).
LEAK_DEADLINE_S = 10.0


def pytest_configure(config):
    config.addinivalue_line("markers", "module_owned_resources: the module's fixtures create resources during its "
                                       "tests and hold them across tests: the leak check runs at module end")


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    report = outcome.get_result()
    if report.failed:
        item.stash[_FAILED] = True


_FAILED = pytest.StashKey[bool]()
_ATTRIBUTED = pytest.StashKey[set]()    # per module: what its tests left (reported there, not again)


def _check_released(before: Resources, what: str, excused: frozenset = frozenset()) -> None:
    leaked = wait_until_released(before, LEAK_DEADLINE_S, excused)
    if leaked:
        for key in Resources.now().held_beyond(before) - excused:    # the next tests are not theirs
            if key[0] == "process":
                with contextlib.suppress(OSError):
                    os.kill(key[1], signal.SIGKILL)
                    os.waitpid(key[1], 0)
        pytest.fail(f"{what} left behind, still there after {LEAK_DEADLINE_S:g} s: {'; '.join(leaked)} (held "
                    "on purpose by a module-scoped fixture? mark the module module_owned_resources)", pytrace=False)


@pytest.fixture(autouse=True, scope="module")
def _nothing_outlives_the_module(request):
    before = Resources.now()
    attributed: set = set()
    request.node.stash[_ATTRIBUTED] = attributed
    yield
    _check_released(before, f"the tests and module-scoped fixtures of {request.module.__name__}",
                    frozenset(attributed))


@pytest.fixture(autouse=True)
def _nothing_outlives_the_test(request):
    before = Resources.now()
    yield
    module = request.node.getparent(pytest.Module)
    attributed = module.stash.get(_ATTRIBUTED, set()) if module is not None else set()
    if request.node.stash.get(_FAILED, False):
        attributed |= Resources.now().held_beyond(before)      # the failure is the report
        return
    if request.node.get_closest_marker("module_owned_resources"):
        return
    try:
        _check_released(before, request.node.nodeid)
    finally:
        attributed |= Resources.now().held_beyond(before)
# ------------------------------------------------------------------ end of the leak check; other fixtures below


# Playwright's headless Chromium for the web console's browser tests (module-scoped), and the wire
# tier's port and configuration: an emulator's pty, or a real head's (make test-hardware)
from browser_support import browser  # noqa: E402,F401
from wire_fixtures import wire_config, wire_port  # noqa: E402,F401
