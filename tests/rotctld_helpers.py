"""Shared by the rotctld tests: an in-process server over a live session on the embedded emulator,
and a line-oriented client."""
from __future__ import annotations

import dataclasses
import socket
import threading
import time

from pantilt.controller import Head
from pantilt.controller.rotator.server import RotctldServer
from pantilt.controller.rotator.service import RotatorService
from pantilt.controller.service import HeadService
from pantilt.controller.settings.head_file import load_default_config
from pantilt.controller.settings.model import HeadConfig, RotatorConfig

DEADLINE_S = 60.0     # generous: the machine may be loaded


def slack(config: HeadConfig) -> HeadConfig:
    """`config` tolerant of a loaded machine stalling the embedded emulator (as test_examples does):
    these tests are about the protocol, not about a bus that stops answering."""
    return config.with_bus(max_consecutive_failures=100, watchdog_ms=0)


class Served:
    """A rotctld server on `host` (127.0.0.1, a free port) over the head's `HeadService` (its live
    session, `Head.follow()`) on the embedded emulator."""

    def __init__(self, head_config: HeadConfig | None = None, host: str = "127.0.0.1", **options):
        server_options = {k: options.pop(k) for k in ("max_clients", "idle_timeout_s", "allowed") if k in options}
        self.config = slack(head_config or load_default_config())
        self.head = Head.open(self.config)
        self.head_service = HeadService(self.config, head=self.head, restart=False)
        self.live = self.head_service.start()
        self.notes: list[str] = []
        self.service = RotatorService(self.config, self.head_service, note=self.notes.append, **options)
        self.server = RotctldServer(self.service, host, 0, log=self.notes.append, **server_options)
        self.port = self.server.address[1]
        self._thread = threading.Thread(target=self.server.serve, kwargs={"keep_going": lambda: self.live.running},
                                        name="rotctld-test", daemon=True)
        self._thread.start()

    def close(self) -> None:
        self.server.shutdown()
        self._thread.join(DEADLINE_S)
        self.server.close()
        self.head_service.close()
        self.head.close()

    def client(self) -> "Client":
        return Client(self.port)

    def wait_for(self, condition, what: str, timeout_s: float = DEADLINE_S):
        """Poll `condition(state)` on the live state until true; AssertionError naming `what`."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            state = self.live.state()
            if condition(state):
                return state
            time.sleep(0.01)
        raise AssertionError(f"timed out waiting for {what}; last state {self.live.state()}")


class Client:
    """One connection; `ask(line, n_lines)` sends a line and reads that many reply lines."""

    def __init__(self, port: int, host: str = "127.0.0.1", source: str | None = None):
        """Connects to `host:port`, from the local address `source` if given (e.g. 127.0.0.2)."""
        self.sock = socket.create_connection((host, port), timeout=DEADLINE_S,
                                             source_address=None if source is None else (source, 0))
        self._buffer = b""

    def send(self, data: bytes) -> None:
        self.sock.sendall(data)

    def read_line(self) -> str:
        while b"\n" not in self._buffer:
            chunk = self.sock.recv(65536)
            if not chunk:
                raise ConnectionError(f"closed by the server (pending {self._buffer!r})")
            self._buffer += chunk
        line, self._buffer = self._buffer.split(b"\n", 1)
        return line.decode("ascii")

    def ask(self, line: str | bytes, n_lines: int = 1) -> list[str]:
        self.send((line.encode("ascii") if isinstance(line, str) else line) + b"\n")
        return [self.read_line() for _ in range(n_lines)]

    def read_until(self, last: str) -> list[str]:
        lines = []
        while True:
            lines.append(self.read_line())
            if lines[-1].startswith(last):
                return lines

    def closed_by_server(self, timeout_s: float = DEADLINE_S) -> bool:
        self.sock.settimeout(timeout_s)
        try:
            return self.sock.recv(1) == b""
        except ConnectionResetError:
            return True

    def close(self) -> None:
        self.sock.close()


def with_rotator(config: HeadConfig, **rotator) -> HeadConfig:
    return dataclasses.replace(config, rotator=RotatorConfig(**rotator))
