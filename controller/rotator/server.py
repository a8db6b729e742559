"""The rotctld TCP server: several clients, one thread, lines handled in the order they arrive.

One `selectors` loop accepts clients (at most `max_clients`; more are closed at once), reads what
each sends, cuts it into lines and hands each to the service (`service.py`) before reading on, so
commands of several clients are applied in arrival order and a reply never waits for another
client. Fair turns: each loop turn takes at most LINES_PER_TURN lines of each client (a client's
socket is not read again until its backlog is handled, so a flooder is throttled by its own TCP
window while the others' lines go through within a turn or two). Sockets are non-blocking: a
client that stops reading cannot stall the others (its replies queue up to MAX_PENDING_BYTES, then
it is dropped). A line over MAX_LINE_BYTES is answered `RPRT -1` and skipped to its end; bad lines
are noted once a second per client with a count. Idle means no complete line: a client trickling
bytes without a newline is idle. A client idle for `idle_timeout_s` is dropped; with every slot
taken, a new client takes the slot of the one idle longest if that is over EVICT_IDLE_S, else
it is refused (closed at once).
`serve()` returns when `keep_going()` turns false (the live session ended) or after `shutdown()`.
"""
from __future__ import annotations

import selectors
import socket
import time
from dataclasses import dataclass, field
from typing import Callable, Sequence

from . import protocol as proto

MAX_PENDING_BYTES = 256 * 1024
READ_BYTES = 4096       # read from one client a turn (and nothing more while its backlog is unread)
LINES_PER_TURN = 8      # lines of one client handled a turn: a flooder waits its turn, the others go on
EVICT_IDLE_S = 2.0      # with every slot taken, a client without a complete line this long makes room
BAD_LINE_NOTES_S = 1.0  # one note a second at most per client about its bad lines (then a count)
POLL_S = 0.05          # how often `keep_going()` and the service's `tick()` are looked at


@dataclass(eq=False)
class _Client:
    sock: socket.socket
    name: str
    last_heard_s: float
    pending_in: bytearray = field(default_factory=bytearray)
    pending_out: bytearray = field(default_factory=bytearray)
    skipping: bool = False        # inside an over-long line: drop bytes up to its newline
    closing: bool = False         # close once the pending replies are sent
    bad_lines: int = 0            # refused since the last note about them
    noted_bad_s: float = -1e18


class RotctldServer:
    """Serves `service` (a `RotatorService`) on `host:port` (port 0: a free one, see `address`)."""

    def __init__(self, service, host: str = "127.0.0.1", port: int = 4533, *, max_clients: int = 8,
                 idle_timeout_s: float | None = None, log: Callable[[str], None] | None = None,
                 clock: Callable[[], float] = time.monotonic, allowed: Sequence = ()):
        self.service = service
        # client networks served besides loopback (ipaddress networks): the protocol has no credentials
        self.allowed = tuple(allowed)
        self.max_clients = max_clients
        self.idle_timeout_s = idle_timeout_s
        self._log = log
        self._clock = clock
        family = socket.AF_INET6 if ":" in host else socket.AF_INET
        self._listener = socket.create_server((host, port), family=family, backlog=16)
        self._listener.setblocking(False)
        self._selector = selectors.DefaultSelector()
        self._selector.register(self._listener, selectors.EVENT_READ, None)
        self._wake_in, self._wake_out = socket.socketpair()
        self._wake_in.setblocking(False)
        self._selector.register(self._wake_in, selectors.EVENT_READ, "wake")
        self._clients: dict[socket.socket, _Client] = {}
        self._stopping = False
        self.accepted = 0
        self.refused = 0
        self.turns = 0           # loop turns so far (tests count a reply's wait in them)

    @property
    def address(self) -> tuple[str, int]:
        host, port = self._listener.getsockname()[:2]
        return host, port

    @property
    def clients(self) -> int:
        return len(self._clients)

    # ------------------------------------------------------------------ the loop
    def serve(self, keep_going: Callable[[], bool] = lambda: True) -> None:
        while not self._stopping and keep_going():
            for key, events in self._selector.select(0.0 if self._backlogged() else self._timeout_s()):
                if key.data is None:
                    self._accept()
                elif key.data == "wake":
                    self._drain_wake()
                else:
                    client: _Client = key.data
                    if events & selectors.EVENT_WRITE:
                        self._flush(client)
                    if events & selectors.EVENT_READ and self._may_read(client):
                        self._read(client)
            for client in list(self._clients.values()):   # round robin: LINES_PER_TURN lines each
                if client.pending_in and client.sock in self._clients:
                    self._take_lines(client)
            self.service.tick()
            self._drop_idle()
            self.turns += 1

    def shutdown(self) -> None:
        """Make `serve()` return (from any thread)."""
        self._stopping = True
        try:
            self._wake_out.send(b"x")
        except OSError:
            pass

    def close(self) -> None:
        """Close every connection and the listening socket (safe to call twice)."""
        for client in list(self._clients.values()):
            self._drop(client, None)
        for sock in (self._listener, self._wake_in, self._wake_out):
            try:
                self._selector.unregister(sock)
            except (KeyError, ValueError):
                pass
            sock.close()
        self._selector.close()

    def __enter__(self) -> "RotctldServer":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _timeout_s(self) -> float:
        return POLL_S

    # ------------------------------------------------------------------ connections
    def _accept(self) -> None:
        while True:
            try:
                sock, peer = self._listener.accept()
            except (BlockingIOError, InterruptedError):
                return
            except OSError as err:     # out of file descriptors, say: refuse this one, serve the others
                self._say(f"cannot accept a client: {err.strerror or err}")
                return
            name = _peer_name(peer)
            if not self._allowed(peer):
                self.refused += 1
                self._say(f"refused {name}: not loopback and not in --allow-from")
                sock.close()
                continue
            if len(self._clients) >= self.max_clients and not self._evict_for(name):
                self.refused += 1
                self._say(f"refused {name}: already {self.max_clients} clients (--max-clients)")
                sock.close()
                continue
            sock.setblocking(False)
            sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            client = _Client(sock, name, self._clock())
            self._clients[sock] = client
            self._selector.register(sock, selectors.EVENT_READ, client)
            self.accepted += 1
            self._say(f"{name} connected ({len(self._clients)} of at most {self.max_clients} clients)")

    def _allowed(self, peer) -> bool:
        import ipaddress

        try:
            address = ipaddress.ip_address(peer[0].split("%")[0])
        except (ValueError, IndexError, TypeError):
            return False
        if isinstance(address, ipaddress.IPv6Address) and address.ipv4_mapped is not None:
            address = address.ipv4_mapped     # ::ffff:a.b.c.d on a dual-stack socket
        return address.is_loopback or any(address in network for network in self.allowed
                                          if network.version == address.version)

    def _drop(self, client: _Client, why: str | None) -> None:
        if self._clients.pop(client.sock, None) is None:
            return
        try:
            self._selector.unregister(client.sock)
        except (KeyError, ValueError):
            pass
        client.sock.close()
        self.service.client_left(client)
        if why:
            self._say(f"{client.name} {why}")

    def _evict_for(self, name: str) -> bool:
        """Every slot taken: drop the client longest without a complete line, if that is over
        EVICT_IDLE_S (a trickler or a dead link), to make room for `name`."""
        oldest = min(self._clients.values(), key=lambda c: c.last_heard_s, default=None)
        if oldest is None or self._clock() - oldest.last_heard_s < EVICT_IDLE_S:
            return False
        self._drop(oldest, f"dropped for {name}: no complete line for {EVICT_IDLE_S:g} s and every slot taken")
        return True

    def longest_idle_s(self) -> float:
        """Seconds since the client longest without a complete line sent one (0 without clients)."""
        now_s = self._clock()
        return max((now_s - c.last_heard_s for c in list(self._clients.values())), default=0.0)

    def _may_read(self, client: _Client) -> bool:
        """Still connected, and no complete line of its own waiting for its turn."""
        return client.sock in self._clients and b"\n" not in client.pending_in

    def _backlogged(self) -> bool:
        return any(c.pending_in.find(b"\n") >= 0 for c in self._clients.values())

    def _drop_idle(self) -> None:
        if self.idle_timeout_s is None:
            return
        now_s = self._clock()
        for client in list(self._clients.values()):
            if now_s - client.last_heard_s > self.idle_timeout_s:
                self._drop(client, f"dropped: silent for {self.idle_timeout_s:g} s (no complete line; --idle-timeout)")

    # ------------------------------------------------------------------ bytes
    def _read(self, client: _Client) -> None:
        try:
            data = client.sock.recv(READ_BYTES)
        except (BlockingIOError, InterruptedError):
            return
        except OSError as err:
            self._drop(client, f"disconnected ({err.strerror or err})")
            return
        if not data:
            self._drop(client, "disconnected")
            return
        client.pending_in += data
        self._take_lines(client)

    def _take_lines(self, client: _Client) -> None:
        """Handle up to LINES_PER_TURN complete lines; the rest wait for the next turn (and the
        socket is not read meanwhile, so a flooder's own TCP window throttles it)."""
        buffer = client.pending_in
        taken = 0
        while not client.closing and taken < LINES_PER_TURN:
            newline = buffer.find(b"\n")
            if newline < 0:
                if len(buffer) > proto.MAX_LINE_BYTES:    # no end in sight: refuse it once, skip to its end
                    if not client.skipping:
                        self._send(client, proto.rprt(-proto.RIG_EINVAL))
                        self._say(f"{client.name}: line longer than {proto.MAX_LINE_BYTES} bytes refused")
                    client.skipping = True
                    buffer.clear()
                break
            line = bytes(buffer[:newline])
            del buffer[:newline + 1]
            client.last_heard_s = self._clock()     # a complete line: a trickle of bytes is still idle
            taken += 1
            if client.skipping:        # the tail of an over-long line
                client.skipping = False
                continue
            self._line(client, line)
        if client.closing and not client.pending_out:
            self._drop(client, "closed the connection (q)")

    def _line(self, client: _Client, line: bytes) -> None:
        try:
            request = proto.parse_line(line)
        except proto.ProtocolError as err:
            self._note_bad_line(client, f"{err} (line {_shown(line)})")
            self._send(client, err.reply)
            return
        if request is None:
            return
        reply, close = self.service.handle(request, client)
        if reply:
            self._send(client, reply)
        if close:
            client.closing = True

    def _note_bad_line(self, client: _Client, text: str) -> None:
        """The first bad line said in full, then at most one note a second with the count."""
        client.bad_lines += 1
        now_s = self._clock()
        if now_s - client.noted_bad_s < BAD_LINE_NOTES_S:
            return
        more = f" ({client.bad_lines - 1} more refused since the last note)" if client.bad_lines > 1 else ""
        self._say(f"{client.name}: {text}{more}")
        client.noted_bad_s, client.bad_lines = now_s, 0

    def _send(self, client: _Client, data: bytes) -> None:
        client.pending_out += data
        self._flush(client)

    def _flush(self, client: _Client) -> None:
        if client.sock not in self._clients:
            return
        out = client.pending_out
        while out:
            try:
                sent = client.sock.send(out)
            except (BlockingIOError, InterruptedError):
                break
            except OSError as err:
                self._drop(client, f"disconnected ({err.strerror or err})")
                return
            del out[:sent]
        if len(out) > MAX_PENDING_BYTES:
            self._drop(client, f"dropped: it does not read its replies ({len(out)} bytes pending)")
            return
        if client.closing and not out:
            self._drop(client, "closed the connection (q)")
            return
        self._selector.modify(client.sock, selectors.EVENT_READ | (selectors.EVENT_WRITE if out else 0), client)

    def _drain_wake(self) -> None:
        try:
            while self._wake_in.recv(4096):
                pass
        except (BlockingIOError, InterruptedError):
            pass

    def _say(self, text: str) -> None:
        if self._log is not None:
            self._log(text)


def _peer_name(peer) -> str:
    host, port = peer[:2]
    return f"[{host}]:{port}" if ":" in host else f"{host}:{port}"


def _shown(line: bytes) -> str:
    text = line[:40].decode("ascii", "backslashreplace")
    return repr(text + ("..." if len(line) > 40 else ""))
