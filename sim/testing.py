"""Helpers for tests that run against the emulator: an SDK client and a thread/fd leak check."""
from __future__ import annotations

import contextlib
import os
import threading
import time


class SdkClient:
    """The unchanged dynamixel-sdk on a pty path: `port` (PortHandler) and `ph` (PacketHandler 2.0)."""

    def __init__(self, port_path: str, baud_rate: int = 1_000_000):
        from dynamixel_sdk import PacketHandler, PortHandler

        self.port = PortHandler(port_path)
        if not self.port.openPort():
            raise RuntimeError(f"cannot open {port_path}")
        self.port.setBaudRate(baud_rate)
        self.ph = PacketHandler(2.0)

    def close(self) -> None:
        if self.port.is_open:
            self.port.closePort()

    def __enter__(self) -> "SdkClient":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


@contextlib.contextmanager
def patient_sdk(latency_timer_ms: float = 50.0):
    """Lengthen the SDK's packet timeout (module global LATENCY_TIMER, 16 ms) for a loaded machine.

    The emulator never touches it; tests use this so a descheduled thread is not a lost reply.
    Timeout = bytes x byte time + 2 x LATENCY_TIMER + 2 ms.
    """
    from dynamixel_sdk import port_handler

    saved = port_handler.LATENCY_TIMER
    port_handler.LATENCY_TIMER = latency_timer_ms
    try:
        yield
    finally:
        port_handler.LATENCY_TIMER = saved


def _open_fds() -> dict[int, str]:
    out = {}
    for name in os.listdir("/proc/self/fd"):
        try:
            out[int(name)] = os.readlink(f"/proc/self/fd/{name}")
        except OSError:
            pass
    return out


def _watched(target: str) -> bool:
    return target.startswith(("/dev/pts/", "/dev/ptmx", "pipe:"))


@contextlib.contextmanager
def no_leaks(timeout_s: float = 5.0):
    """Fail if the block leaves new threads or pty/pipe fds behind (waits up to `timeout_s`)."""
    threads_before = set(threading.enumerate())
    fds_before = {fd for fd, target in _open_fds().items() if _watched(target)}
    yield
    deadline = time.monotonic() + timeout_s
    while True:
        threads = [t for t in threading.enumerate() if t not in threads_before and t.is_alive()]
        fds = {fd: target for fd, target in _open_fds().items()
               if _watched(target) and fd not in fds_before}
        if not threads and not fds:
            return
        if time.monotonic() > deadline:
            raise AssertionError(f"leaked threads {[t.name for t in threads]} / fds {fds}")
        time.sleep(0.02)
