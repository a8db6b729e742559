"""An emulated Dynamixel Protocol 2.0 bus behind a pseudo-terminal, served by a background thread.

    with SimBus([ServoSpec(1), ServoSpec(2)]) as bus:
        port = PortHandler(bus.port_path)        # the unchanged dynamixel-sdk talks to it

The thread reads the pty master, frames packets with `protocol.decode`, runs them through the
`Dispatcher` (Protocol 1.0 servos, `ServoSpec1`: `protocol1.decode` and `Dispatcher1`; one bus
speaks one protocol; `wire.ServoLine` holds them, shared with `virtual.VirtualBus`) and writes
the replies after each servo's Return Delay Time and after the faults of `faults` (see
`faults.py`). With `wire_timing` a wire clock models the half-duplex bus at
`baud_rate`, 10 bits per byte: the wire is busy for every byte of every request and reply,
including requests that get no reply (a 2-servo SYNC_WRITE's 24 bytes take 240 us at 1 Mbps); a
request's bytes start when it arrives or when the wire is next free, whichever is later, and its
replies follow after the Return Delay Time. Replies are never written before their wire time.
Broadcast PING replies come in per-ID slots (`dispatch.py`). With `match_baud`, a servo only hears
the client when the speed the client set on the pty (`PortHandler.setBaudRate`, any standard or
custom rate) is within the UART tolerance of its Baud Rate register's rate, as on a real bus
(`uart.py`: 3 %); by default every servo answers at any speed (a pty has no baud rate of its own).
A packet whose bytes stop arriving for more than `inter_byte_timeout_s` (1.5 ms, like a real
servo) is dropped and the framer resynchronises on the next header.

pty hygiene: the slave is mode 0600 and raw (no echo); the emulator keeps its own slave fd open
(otherwise the master reads EIO when no client is connected); it never flocks the port; and when
the bus has been idle for `idle_unlock_s` it clears a TIOCEXCL left behind by a client that died
(the Rust `serialport` crate sets it and never clears it on a kill).
"""
from __future__ import annotations

import collections
import errno
import fcntl
import logging
import os
import select
import struct
import termios
import time
import tty
from typing import Sequence

from .core import ServoCore
from .faults import FaultConfig
from .serving import ServingThread
from .servo import ServoSpec
from .servo1 import ServoSpec1
from .timer_slack import tighten_thread_timer_slack
from .uart import pty_speed_bps
from .wire import ServoLine

log = logging.getLogger(__name__)

TIOCEXCL = getattr(termios, "TIOCEXCL", 0x540C)
TIOCNXCL = getattr(termios, "TIOCNXCL", 0x540D)
TIOCGEXCL = 0x80045440            # _IOR('T', 0x40, int), Linux >= 3.8
COALESCE_S = 0.0005               # replies due this close together go out in one write (see _send)
SPIN_S = 0.0002                   # the last part of a wait for a reply's wire time is polled, not slept


def _sleep_until(due_s: float) -> None:
    """Return at `due_s` (time.monotonic()): sleep, then poll the clock for the last SPIN_S.
    A reply is due at an exact wire time; waking from a sleep can take tens of microseconds
    (more on an idle virtual machine), which would make the emulated bus slower than a real one."""
    delay_s = due_s - time.monotonic() - SPIN_S
    if delay_s > 0:
        time.sleep(delay_s)
    while time.monotonic() < due_s:
        pass


class SimBus(ServingThread):
    """A context manager serving emulated servos on a pty; `start()` / `close()` (idempotent)."""

    def __init__(self, servos: Sequence[ServoSpec | ServoSpec1] = (ServoSpec(1, "XM430-W350"),
                                                                   ServoSpec(2, "XM430-W350")),
                 faults: FaultConfig | None = None, wire_timing: bool = False,
                 baud_rate: int = 1_000_000, *, match_baud: bool = False,
                 inter_byte_timeout_s: float = 0.0015, idle_unlock_s: float = 1.0):
        super().__init__()
        self._line = ServoLine(servos, faults, wire_timing, baud_rate, time.monotonic)
        self.protocol = self._line.protocol
        self._servos: list[ServoCore] = self._line.servos
        self._dispatcher = self._line.dispatcher
        self._decode = self._line.decode
        self.match_baud = match_baud
        self.inter_byte_timeout_s = inter_byte_timeout_s
        self.idle_unlock_s = idle_unlock_s
        self.port_path = ""            # the pty's path once started
        # seconds from reading a request to having written its last reply (the emulator's own time)
        self.service_times_s: collections.deque[float] = collections.deque(maxlen=100_000)
        # CPU seconds of the serving thread over the same span (immune to the machine's load)
        self.service_cpu_s: collections.deque[float] = collections.deque(maxlen=100_000)
        self._rx_cpu = 0.0
        self._rx_buf = bytearray()                  # request bytes not yet framed (serving thread)
        self._last_rx_s = self._quiet_s = 0.0        # see _serve
        self.errors: list[BaseException] = []       # exceptions caught while serving (should stay empty)
        self.packets_received = 0
        self._master = self._slave = -1            # file descriptors, -1 until started
        self._wake_r = self._wake_w = -1
        self._wire_cut_until_s = 0.0            # monotonic time until which no servo hears anything

    # The line's settings, read by the serving thread (faults may be changed while it serves).
    faults = property(lambda self: self._line.faults, lambda self, value: setattr(self._line, "faults", value))
    wire_timing = property(lambda self: self._line.wire_timing,
                           lambda self, value: setattr(self._line, "wire_timing", value))
    baud_rate = property(lambda self: self._line.baud_rate)

    @property
    def start_time(self) -> float:
        """Monotonic time serving started (0.0: not started)."""
        return self._line.start_time

    # ------------------------------------------------------------------ lifecycle
    def start(self) -> "SimBus":
        if self._thread is not None:
            return self
        master, slave = os.openpty()
        try:
            os.fchmod(slave, 0o600)
            tty.setraw(slave)
            attrs = termios.tcgetattr(slave)
            attrs[3] &= ~(termios.ECHO | termios.ECHONL | termios.ICANON | termios.ISIG | termios.IEXTEN)
            termios.tcsetattr(slave, termios.TCSANOW, attrs)
            os.set_blocking(master, False)
            self.port_path = os.ttyname(slave)
        except BaseException:
            os.close(master)
            os.close(slave)
            raise
        self._master, self._slave = master, slave
        self._wake_r, self._wake_w = os.pipe()
        self._line.start_time = time.monotonic()
        self._stopping.clear()
        self._start_serving(f"pantilt-simbus {self.port_path}")
        return self

    def close(self) -> None:
        """Stop serving and release the pty (idempotent)."""
        if not self._stop_serving(wake=self._wake):
            return
        for fd in (self._master, self._slave, self._wake_r, self._wake_w):
            try:
                os.close(fd)
            except OSError:
                pass
        self._master = self._slave = self._wake_r = self._wake_w = -1

    def _wake(self) -> None:
        try:
            os.write(self._wake_w, b"x")
        except OSError:
            pass

    @property
    def running(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    def cut_wire(self, duration_s: float) -> None:
        """For `duration_s` from now no servo hears the client (a loose connector, a stalled USB
        adapter): the bytes it sends are lost, nothing answers, and the servos' Bus Watchdogs run
        out as on a silent bus. Unlike the emulator's own stalls, this silence is real."""
        self._wire_cut_until_s = time.monotonic() + float(duration_s)

    # ------------------------------------------------------------------ servos
    @property
    def servos(self) -> list[ServoCore]:
        return list(self._servos)

    def servo(self, servo_id: int) -> ServoCore:
        """The servo whose ID register is `servo_id` now (KeyError if none)."""
        return self._line.servo(servo_id)

    # ------------------------------------------------------------------ the serving thread
    def _serve(self) -> None:
        """Read the client's bytes, answer the packets, fire the scheduled faults, until closed.

        `_quiet_s` is the latest time the pty was seen empty: whatever is read next arrived after
        it. A real servo hears each byte as it comes; this thread, descheduled on a loaded
        machine, may read a request long after it came. Its Bus Watchdog is fed as of the earliest
        moment the request may have arrived, and expires only on a silence the thread saw
        (`_timeout` wakes it at the deadline), so the emulator's own stall is never taken for the
        client's."""
        # Replies are due at exact wire times: sleeps must not end 50 us late (Linux's default slack).
        tighten_thread_timer_slack()
        self._rx_buf = bytearray()
        self._last_rx_s = self._quiet_s = time.monotonic()
        master, wake = self._master, self._wake_r
        while not self._stopping.is_set():
            try:
                ready, _, _ = select.select([master, wake], [], [], self._timeout(self._rx_buf, self._last_rx_s))
            except (OSError, ValueError):
                break
            if wake in ready:
                break
            arrived = self._receive() if master in ready else self._note_quiet()
            self._answer(arrived)

    def _receive(self) -> bool:
        """Take what the client sent into the buffer; True when bytes arrived for the servos."""
        read_s = time.monotonic()
        chunk = self._read_master()
        if not chunk:
            return False
        if read_s < self._wire_cut_until_s:   # lost on the wire: heard by nobody
            for servo in self._servos:
                servo.heard_nothing_until(read_s)
            self._quiet_s = read_s
            return False
        self._rx_buf += chunk
        self._last_rx_s = time.monotonic()
        self._rx_cpu = time.thread_time()
        self._dispatcher.heard_s = self._quiet_s
        self._quiet_s = read_s
        return True

    def _read_master(self) -> bytes:
        try:
            return os.read(self._master, 4096)
        except BlockingIOError:
            return b""
        except OSError as err:               # EIO cannot happen while we hold the slave open
            if err.errno != errno.EIO:
                self.errors.append(err)
            time.sleep(0.01)
            return b""

    def _note_quiet(self) -> bool:
        """Nothing came before the timeout: the servos heard silence until now (if still empty)."""
        seen_s = time.monotonic()
        if not select.select([self._master], [], [], 0)[0]:
            self._quiet_s = seen_s
            for servo in self._servos:
                servo.heard_nothing_until(seen_s)
        return False

    def _answer(self, arrived: bool) -> None:
        """Scheduled faults, then every complete packet; a stale partial one is dropped."""
        now, buf = time.monotonic(), self._rx_buf
        try:
            self._run_scheduled(now)
            if buf:
                self._consume(buf, self._last_rx_s)
                # bytes that stopped coming, not bytes this thread was too late to read
                if buf and not arrived and now - self._last_rx_s > self.inter_byte_timeout_s:
                    self._resync(buf, self._last_rx_s)
            elif now - self._last_rx_s > self.idle_unlock_s:
                self._clear_exclusive()
        except Exception as err:            # the emulator must survive anything
            log.exception("simulated bus: internal error")
            self.errors.append(err)
            buf.clear()

    def _timeout(self, buf: bytearray, last_rx: float) -> float:
        now = time.monotonic()
        timeout = 0.25
        if buf:
            timeout = min(timeout, max(last_rx + self.inter_byte_timeout_s - now, 0.0) + 1e-4)
        due = self._next_scheduled()
        watchdogs = [d for d in (servo.watchdog_due_s() for servo in self._servos) if d is not None]
        if watchdogs:
            due = min(watchdogs) if due is None else min(due, *watchdogs)
        if due is not None:
            timeout = min(timeout, max(due - now, 0.0))
        return timeout

    def _consume(self, buf: bytearray, rx_time: float) -> None:
        """Decode and answer every complete packet at the front of `buf` (received by `rx_time`)."""
        while buf:
            used, packet = self._decode(buf)
            if used == 0:
                return
            del buf[:used]
            # Every byte the client sent held the wire, whether it framed a packet or not (a
            # request with a bad CRC is charged its first byte here, the rest as they are framed).
            request_end = self._occupy_wire(rx_time, used)
            if packet is None:
                continue
            self.packets_received += 1
            if self.match_baud:   # an unknown speed (0) is heard by nobody
                self._dispatcher.line_baud_bps = float(pty_speed_bps(self._slave) or 0)
            now = time.monotonic()
            replies = self._dispatcher.handle(packet, now)
            if replies:
                self._send(replies, rx_time, request_end)

    def _occupy_wire(self, arrival: float, n_bytes: int) -> float:
        """The wire clock: `n_bytes` of a request start at max(arrival, wire free); when they end."""
        return self._line.occupy_wire(arrival, n_bytes)

    def _resync(self, buf: bytearray, last_rx: float) -> None:
        """The front packet went stale (bytes stopped): drop its header and look for the next one."""
        while buf:
            del buf[:1]
            used, _ = self._decode(buf)
            if used:
                self._consume(buf, last_rx)

    def _send(self, replies, rx_time: float, request_end: float) -> None:
        """Write `replies` at their wire times (`wire.ServoLine.deliveries`: Return Delay Time, wire
        time, `faults.latency_ms`, an adapter's delay that does not hold the wire; dropped replies).

        Replies due within COALESCE_S of each other go out in ONE write at the later due time, after
        one sleep: the client waits for every reply of a sync read before it acts, so the first
        one coming early would change nothing for it, while a second sleep costs a timer overshoot
        (and, with the client busy-polling in this process, another chance to lose the GIL between
        two status packets). No reply is ever written before its own due time.
        """
        plan = self._line.deliveries(replies, request_end)
        i = 0
        while i < len(plan):
            j = i + 1
            while j < len(plan) and plan[j][0] - plan[i][0] <= COALESCE_S:
                j += 1
            due = plan[j - 1][0]
            _sleep_until(due)
            self._write(b"".join(data for _, data in plan[i:j]) if j > i + 1 else plan[i][1])
            i = j
        self.service_times_s.append(time.monotonic() - rx_time)
        self.service_cpu_s.append(time.thread_time() - self._rx_cpu)

    def _write(self, data: bytes) -> None:
        view = memoryview(data)
        for _attempt in range(2):
            try:
                while view:
                    written = os.write(self._master, view)
                    view = view[written:]
                return
            except BlockingIOError:
                # nobody has read what we sent before: it is stale, throw it away and retry once
                termios.tcflush(self._slave, termios.TCIFLUSH)

    def _clear_exclusive(self) -> None:
        """Clear a TIOCEXCL a client left behind (never while traffic flows)."""
        try:
            flag = struct.unpack("i", fcntl.ioctl(self._slave, TIOCGEXCL, b"\0\0\0\0"))[0]
        except OSError:
            flag = 1                        # cannot tell: clearing is harmless
        if flag:
            try:
                fcntl.ioctl(self._slave, TIOCNXCL)
            except OSError:
                pass

    # ------------------------------------------------------------------ scheduled faults
    def _next_scheduled(self) -> float | None:
        return self._line.next_scheduled()

    def _run_scheduled(self, now: float) -> None:
        self._line.run_scheduled(now, log.warning)
