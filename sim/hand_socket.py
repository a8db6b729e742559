"""The hand (`hand.Hand`) as a control channel of `pantilt sim --hand PATH`: a Unix socket where
each line is one JSON command (`hand.py`) and each gets one line back, `{"ok": true}` or
`{"error": "..."}`. A line longer than MAX_LINE_BYTES is refused and the connection closed.

    printf '{"joint": "pan", "turn_deg": 30}\n' | socat - UNIX-CONNECT:/tmp/hand.sock
"""
from __future__ import annotations

import json
import os
import socket
from typing import Callable

from .hand import Hand, HandError
from .serving import ServingThread

MAX_LINE_BYTES = 4096
MAX_CLIENTS = 4


class HandServer(ServingThread):
    """Serves `hand` on a Unix socket at `path` from one thread; `start()` / `close()` (idempotent).
    `on_error(text)` hears each refused command."""

    def __init__(self, hand: Hand, path: str, *, on_error: Callable[[str], None] | None = None):
        super().__init__()
        self.hand = hand
        self.path = path
        self._on_error = on_error
        self._sock: socket.socket | None = None

    def start(self) -> "HandServer":
        """Listen at `path` (OSError when it exists: never replaced, it may be someone else's)."""
        sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        try:
            sock.bind(self.path)
            sock.listen(MAX_CLIENTS)
            sock.settimeout(0.2)
        except BaseException:
            sock.close()
            raise
        self._sock = sock
        self._start_serving(f"pantilt-hand {self.path}")
        return self

    def close(self) -> None:
        if not self._stop_serving():
            return
        if self._sock is not None:
            self._sock.close()
            self._sock = None
        try:
            os.unlink(self.path)
        except OSError:
            pass

    def _serve(self) -> None:
        assert self._sock is not None
        while not self._stopping.is_set():
            try:
                conn, _ = self._sock.accept()
            except TimeoutError:
                continue
            except OSError:
                return
            with conn:
                self._talk(conn)

    def _talk(self, conn: socket.socket) -> None:
        """Answer the commands of one client until it hangs up (one client at a time)."""
        conn.settimeout(0.2)
        buf = b""
        while not self._stopping.is_set():
            try:
                chunk = conn.recv(MAX_LINE_BYTES)
            except TimeoutError:
                continue
            except OSError:
                return
            if not chunk:
                return
            buf += chunk
            while b"\n" in buf:
                line, buf = buf.split(b"\n", 1)
                if line.strip():
                    conn.sendall(json.dumps(self.answer(line)).encode() + b"\n")
            if len(buf) > MAX_LINE_BYTES:
                conn.sendall(json.dumps({"error": f"line longer than {MAX_LINE_BYTES} bytes"}).encode() + b"\n")
                return

    def answer(self, line: bytes) -> dict:
        """The reply to one command line."""
        try:
            self.hand.apply(json.loads(line))
        except (ValueError, RecursionError) as err:   # HandError is a ValueError, as is bad JSON or UTF-8
            text = str(err) if isinstance(err, HandError) else f"not a JSON object: {type(err).__name__}"
            if self._on_error is not None:
                self._on_error(text)
            return {"error": text}
        return {"ok": True}
