"""Helpers for tests that run against the emulator: an SDK client and a leak check (threads, child
processes, pty/pipe/socket fds)."""
from __future__ import annotations

import contextlib
import os
import threading
import time
from dataclasses import dataclass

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
    return target.startswith(("/dev/pts/", "/dev/ptmx", "pipe:", "socket:"))


def _child_pids() -> set[int]:
    """This process's children, running or not yet waited for: from each thread's
    /proc/self/task/TID/children, or, on a kernel without those files, from every /proc/PID/stat."""
    try:
        children: set[int] = set()
        for tid in os.listdir("/proc/self/task"):
            with open(f"/proc/self/task/{tid}/children", "rb") as handle:
                children.update(int(pid) for pid in handle.read().split())
        return children
    except FileNotFoundError:      # a thread that ended meanwhile, or no such files: the full scan
        return _child_pids_by_scan()


def _child_pids_by_scan() -> set[int]:
    me = os.getpid()
    needle = b" %d " % me
    children = set()
    for name in os.listdir("/proc"):
        if not name[0].isdigit():
            continue
        try:
            fd = os.open(f"/proc/{name}/stat", os.O_RDONLY)
            try:
                stat = os.read(fd, 1024)
            finally:
                os.close(fd)
        except OSError:          # it ended meanwhile
            continue
        if needle in stat and int(stat[stat.rindex(b")") + 2:].split()[1]) == me:   # field 4: the parent
            children.add(int(name))
    return children


def _describe_process(pid: int) -> str:
    try:
        with open(f"/proc/{pid}/cmdline", "rb") as handle:
            command = handle.read().replace(b"\0", b" ").decode(errors="replace").strip()
        with open(f"/proc/{pid}/stat", "rb") as handle:
            stat = handle.read()
        state = stat[stat.rindex(b")") + 2:].split()[0].decode()
    except OSError:
        return f"process {pid} (gone)"
    return f"process {pid} ({command or '?'}{', exited but never waited for' if state == 'Z' else ''})"


def _describe_thread(thread: threading.Thread) -> str:
    target = getattr(thread, "_target", None)
    where = getattr(target, "__qualname__", None) or type(thread).__qualname__
    return f"thread {thread.name!r} ({where})"


@dataclass(frozen=True)
class Resources:
    """What a process holds that a test must give back: threads, child processes, pty/pipe/socket fds.
    Each is a key: ("thread", Thread), ("process", pid) or ("fd", fd, what it is: /dev/pts/3,
    pipe:[123], socket:[456])."""

    keys: frozenset

    @classmethod
    def now(cls) -> "Resources":
        threads = {("thread", t) for t in threading.enumerate() if t.is_alive()}
        children = {("process", pid) for pid in _child_pids()}
        fds = {("fd", fd, target) for fd, target in _open_fds().items() if _watched(target)}
        return cls(frozenset(threads | children | fds))

    def held_beyond(self, before: "Resources") -> set:
        """The keys held now that were not `before` (a thread that ended is not held)."""
        return {key for key in self.keys - before.keys if key[0] != "thread" or key[1].is_alive()}

    def new_since(self, before: "Resources", excused: frozenset = frozenset()) -> list[str]:
        """What is held now that was not `before` (nor is `excused`), described: empty if nothing."""
        keys = sorted(self.held_beyond(before) - excused, key=lambda key: (key[0], str(key[1:])))
        return [_describe(key) for key in keys]


def _describe(key: tuple) -> str:
    if key[0] == "thread":
        return _describe_thread(key[1])
    if key[0] == "process":
        return _describe_process(key[1])
    return f"fd {key[1]} ({key[2]})"


def wait_until_released(before: Resources, timeout_s: float, excused: frozenset = frozenset()) -> list[str]:
    """Wait up to `timeout_s` for everything held beyond `before` (and not `excused`) to end; what
    still is, described."""
    deadline = time.monotonic() + timeout_s
    while True:
        leaked = Resources.now().new_since(before, excused)
        if not leaked or time.monotonic() > deadline:
            return leaked
        time.sleep(0.02)


@contextlib.contextmanager
def no_leaks(timeout_s: float = 5.0):
    """Fail if the block leaves new threads, child processes or pty/pipe/socket fds behind (waits
    up to `timeout_s` for them to end)."""
    before = Resources.now()
    yield
    leaked = wait_until_released(before, timeout_s)
    if leaked:
        raise AssertionError(f"leaked after {timeout_s:g} s: {'; '.join(leaked)}")
