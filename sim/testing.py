"""Helpers for tests that run against the emulator: an SDK client and a thread/fd leak check."""
from __future__ import annotations

import contextlib
import os
import threading
import time

# The SDK's packet timeout is `bytes x byte time + 2 x LATENCY_TIMER + 2 ms` (16 ms: 34 ms a read).
# An emulator in a test's own process, or in a `pantilt sim` process, can be descheduled for longer
# than that on a loaded machine, which is not a lost reply: tests wait ~0.2 s for one instead.
# A reply the test expects to be lost costs that wait; one it expects to arrive never fails for it.
PATIENT_LATENCY_MS = 100.0


class SdkClient:
    """The unchanged dynamixel-sdk on a pty path: `port` (PortHandler) and `ph` (PacketHandler 2.0),
    with a packet timeout that does not depend on the machine being idle (`latency_ms`)."""

    def __init__(self, port_path: str, baud_rate: int = 1_000_000, latency_ms: float = PATIENT_LATENCY_MS):
        from dynamixel_sdk import PacketHandler

        self.port = _patient_port_handler(port_path, latency_ms)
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


def _patient_port_handler(port_path: str, latency_ms: float):
    """The SDK's PortHandler with `latency_ms` in place of its module-global LATENCY_TIMER."""
    from dynamixel_sdk import PortHandler

    class PatientPortHandler(PortHandler):
        def setPacketTimeout(self, packet_length):  # noqa: N802 - the SDK's name
            self.packet_start_time = self.getCurrentTime()
            self.packet_timeout = self.tx_time_per_byte * packet_length + 2.0 * latency_ms + 2.0

    return PatientPortHandler(port_path)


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
