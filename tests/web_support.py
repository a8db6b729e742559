"""Helpers of the web console tests: a console served by uvicorn on a free loopback port, over its
own emulator (read back directly, never through the page), and waiting on conditions."""
from __future__ import annotations

import contextlib
import dataclasses
import socket
import threading
import time
from typing import Callable, Iterator

import uvicorn
import waiting
from browser_support import CHROMIUM  # noqa: F401 - the browser tests import it from here too

from pantilt.controller.settings.model import DEFAULT_HEAD
from pantilt.controller.web.app import create_app, server_options
from pantilt.controller.web.console import Console
from pantilt.sim.bus import SimBus

TICKS_PER_DEG = 4096 / 360.0      # X-series: 4096 ticks a turn (the e-Manual), independent of the driver's table
CENTRE_TICKS = 2048               # the default configuration's zero offset


@dataclasses.dataclass
class Served:
    url: str               # http://host:port/
    sim: SimBus
    console: Console
    token: str | None
    camera: object = None  # the console's CameraFeed (served_with_camera), else None

    def servo_deg(self, servo_id: int) -> float:
        """The emulator's own present position of `servo_id`, deg (the default head: +1 direction)."""
        ticks = self.sim.servo(servo_id).read_register("Present Position")
        if ticks >= 2 ** 31:
            ticks -= 2 ** 32
        return (ticks - CENTRE_TICKS) / TICKS_PER_DEG

    def servo_dps(self, servo_id: int) -> float:
        raw = self.sim.servo(servo_id).read_register("Present Velocity")
        if raw >= 2 ** 31:
            raw -= 2 ** 32
        return raw * 0.229 * 6.0        # 0.229 rpm a unit (XM430 e-Manual), 1 rpm = 6 deg/s


def test_head():
    """The default head, with the slack a loaded 2-core machine needs (watchdog and missed-reply
    limits have their own tests elsewhere)."""
    bus = dataclasses.replace(DEFAULT_HEAD.bus, watchdog_ms=0, max_consecutive_failures=100)
    return dataclasses.replace(DEFAULT_HEAD, bus=bus)


@contextlib.contextmanager
def served(*, token: str | None = None, host: str = "127.0.0.1", loopback: bool = True,
           sequences_dir: str | None = None, head=None, camera: Callable | None = None,
           **app_options) -> Iterator[Served]:
    """A console on its own emulator, served on a free port; `app_options`: create_app's keywords
    (e.g. `rate_clock`). `head`: the configuration (default `test_head()`); `camera(sim)`: a context
    manager giving the console's CameraFeed, made with the emulator (a simulated camera on it)."""
    head = head if head is not None else test_head()
    with SimBus(head_servo_specs(head)) as sim, \
            (camera(sim) if camera is not None else contextlib.nullcontext()) as feed:
        console = Console(head.with_bus(port=sim.port_path), sequences_dir=sequences_dir).start()
        sock = socket.socket()
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        sock.bind((host, 0))
        app = create_app(console, token=token, loopback=loopback, camera=feed, **app_options)
        server = uvicorn.Server(uvicorn.Config(app, **server_options()))
        thread = threading.Thread(target=server.run, kwargs={"sockets": [sock]}, name="test-uvicorn", daemon=True)
        thread.start()
        try:
            wait_for(lambda: server.started, 30, "uvicorn to start")
            yield Served(f"http://127.0.0.1:{sock.getsockname()[1]}/", sim, console, token, feed)
        finally:
            server.should_exit = True
            thread.join(30)
            console.close()
            sock.close()


def head_servo_specs(head):
    from pantilt.controller.runtime.sim_factory import head_servo_specs as specs
    return specs(head)


def wait_for(condition: Callable[[], object], timeout_s: float, what: str, every_s: float = 0.02):
    """The condition's first truthy value, polled until `timeout_s` (generous: the machine is shared)."""
    return waiting.wait_for(condition, what, timeout_s, every_s)


def at_rest(s: Served, window_s: float = 0.3, tolerance_deg: float = 0.05) -> bool:
    """Both joints' emulated positions unchanged over `window_s`."""
    before = (s.servo_deg(1), s.servo_deg(2))
    time.sleep(window_s)
    return abs(s.servo_deg(1) - before[0]) <= tolerance_deg and abs(s.servo_deg(2) - before[1]) <= tolerance_deg
