"""Shared test helpers: a started head on a fresh emulated bus; the leak check every test runs under."""
import contextlib
import os
import signal

import pytest

from pantilt.controller.settings.model import DEFAULT_HEAD
from pantilt.drivers.head_bus import HeadBus
from pantilt.sim.bus import SimBus
from pantilt.sim.faults import FaultConfig
from pantilt.sim.testing import Resources, wait_until_released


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
        pytest.fail(f"{what} left behind, still there after {LEAK_DEADLINE_S:g} s: {'; '.join(leaked)}",
                    pytrace=False)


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
