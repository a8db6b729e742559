"""An HTTP MJPEG stream (multipart/x-mixed-replace) read part by part, with each part's headers.

    stream = MjpegStream.open("http://192.168.1.20:81/stream", open_timeout_s=5)
    part = stream.read_part()        # Part(jpeg bytes, stamp_s or None, arrival_s)

Why not OpenCV's FFmpeg backend, which opens these too: it drops each part's headers, and the
cameras heads carry most often put the picture's capture time there (`X-Timestamp: SEC.USEC`:
mjpg-streamer, ustreamer, the ESP32-CAM web server; pantilt's simulated camera sends it too, and
`X-Capture-Time`). With it a picture is stamped when it was taken, not when a busy reader got
round to it (stamps.py maps the camera's clock onto ours). The JPEG is decoded by OpenCV.

Bounded: a part's headers at most MAX_HEADER_LINES lines of MAX_LINE_BYTES, its body at most
MAX_PART_BYTES; anything else is CameraError naming the stream. A URL whose answer is not a
multipart stream (a video file over HTTP, an HLS playlist) raises NotMjpeg: FFmpeg is asked then.
"""
from __future__ import annotations

import http.client
import re
import socket
import time
import urllib.parse
from dataclasses import dataclass
from typing import Callable

from ..errors import CameraError

MAX_LINE_BYTES = 1024
MAX_HEADER_LINES = 32
MAX_PART_BYTES = 16 * 1024 * 1024      # a 4K JPEG at top quality is a few MB
BODY_CHUNK_BYTES = 65536
MAX_SKIP_BYTES = MAX_PART_BYTES        # bytes looked through for a boundary before giving up
STAMP_HEADERS = ("x-timestamp", "x-capture-time")


class NotMjpeg(Exception):
    """The URL answers, but not with a multipart (MJPEG) stream."""


@dataclass(frozen=True)
class Part:
    jpeg: bytes
    stamp_s: float | None      # the camera's capture stamp (its own clock), if it sent one
    arrival_s: float           # when its last byte was read (our clock)


class MjpegStream:
    """One open stream; `read_part()` from one thread; `close()` from any (the read then ends)."""

    def __init__(self, connection: http.client.HTTPConnection, response: http.client.HTTPResponse,
                 boundary: bytes, name: str, clock: Callable[[], float]):
        self._connection, self._response = connection, response
        self._boundary, self.name, self._clock = boundary, name, clock

    @classmethod
    def open(cls, url: str, *, open_timeout_s: float,
             clock: Callable[[], float] = time.monotonic, name: str | None = None) -> MjpegStream:
        """Connect and check the answer (reads wait up to `open_timeout_s` until `set_timeout`).
        OSError (unreachable, refused, timed out), NotMjpeg, or CameraError (an HTTP error status)."""
        name = name or f"camera {url}"
        parts = urllib.parse.urlsplit(url)
        kind = http.client.HTTPSConnection if parts.scheme.lower() == "https" else http.client.HTTPConnection
        connection = kind(parts.hostname or "", parts.port, timeout=open_timeout_s)
        response: http.client.HTTPResponse | None = None
        try:
            path = (parts.path or "/") + (f"?{parts.query}" if parts.query else "")
            connection.request("GET", path, headers={"Accept": "multipart/x-mixed-replace, image/jpeg, */*"})
            response = connection.getresponse()
            if response.status != 200:
                raise CameraError(f"{name}: answered HTTP {response.status} {response.reason}")
            boundary = multipart_boundary(response.getheader("Content-Type", ""))
            if boundary is None:
                raise NotMjpeg(response.getheader("Content-Type", "no Content-Type"))
        except BaseException:
            if response is not None:
                response.close()                       # it holds the socket too
            connection.close()
            raise
        return cls(connection, response, boundary, name, clock)

    def read_part(self) -> Part:
        """The next JPEG part. CameraError when the stream ends or breaks its form; OSError (a
        timeout among them) when the connection fails."""
        self._skip_to_boundary()
        headers = self._part_headers()
        length = headers.get("content-length")
        if length is not None and length.isdigit():
            size = int(length)
            if size > MAX_PART_BYTES:
                raise CameraError(f"{self.name}: a part of {size} bytes (more than {MAX_PART_BYTES})")
            jpeg = self._read_exactly(size)
        else:
            jpeg = self._read_to_boundary()
        return Part(jpeg, parse_stamp(headers), self._clock())

    def set_timeout(self, seconds: float) -> None:
        """How long a read may wait for bytes before OSError (TimeoutError)."""
        if self._connection.sock is not None:
            self._connection.sock.settimeout(seconds)

    def interrupt(self) -> None:
        """From another thread: a read_part blocked on the socket ends (OSError, or the stream ended)."""
        try:
            if self._connection.sock is not None:
                self._connection.sock.shutdown(socket.SHUT_RDWR)
        except OSError:
            pass

    def close(self) -> None:
        """Once no read_part is running (interrupt() first, from another thread)."""
        self.interrupt()
        self._response.close()
        self._connection.close()

    # ---------------------------------------------------------------- the form
    def _line(self) -> bytes:
        line = self._response.readline(MAX_LINE_BYTES + 1)
        if not line:
            raise CameraError(f"{self.name}: the stream ended")
        if len(line) > MAX_LINE_BYTES and not line.endswith(b"\n"):
            raise CameraError(f"{self.name}: a line longer than {MAX_LINE_BYTES} bytes where a part's header was due")
        return line

    def _skip_to_boundary(self) -> None:
        skipped = 0
        while True:
            line = self._line() if skipped < MAX_SKIP_BYTES else b""
            if not line:
                raise CameraError(f"{self.name}: no part boundary in {MAX_SKIP_BYTES} bytes")
            if line.rstrip(b"\r\n").startswith(b"--" + self._boundary):
                if line.rstrip(b"\r\n").endswith(b"--" + self._boundary + b"--"):
                    raise CameraError(f"{self.name}: the stream ended")
                return
            skipped += len(line)

    def _part_headers(self) -> dict[str, str]:
        headers: dict[str, str] = {}
        for _ in range(MAX_HEADER_LINES):
            line = self._line().rstrip(b"\r\n")
            if not line:
                return headers
            name, _, value = line.decode("latin-1").partition(":")
            headers[name.strip().lower()] = value.strip()
        raise CameraError(f"{self.name}: a part with more than {MAX_HEADER_LINES} header lines")

    def _read_exactly(self, size: int) -> bytes:
        data = self._response.read(size)
        if len(data) < size:
            raise CameraError(f"{self.name}: the stream ended inside a picture")
        return data

    def _read_to_boundary(self) -> bytes:
        """A part without Content-Length: its bytes up to the next boundary line (left unread)."""
        chunks: list[bytes] = []
        total = 0
        marker = b"--" + self._boundary
        while True:
            peeked = self._response.peek(len(marker) + 2)[:len(marker)]
            if peeked == marker and (not chunks or chunks[-1].endswith(b"\n")):
                break
            if total > MAX_PART_BYTES:
                raise CameraError(f"{self.name}: a part longer than {MAX_PART_BYTES} bytes")
            line = self._response.readline(BODY_CHUNK_BYTES)       # a JPEG's "lines" are any length
            if not line:
                raise CameraError(f"{self.name}: the stream ended inside a picture")
            chunks.append(line)
            total += len(line)
        data = b"".join(chunks)
        return data[:-2] if data.endswith(b"\r\n") else data.rstrip(b"\n")


def multipart_boundary(content_type: str) -> bytes | None:
    """The boundary of a `multipart/x-mixed-replace; boundary=...` Content-Type (None: not one)."""
    if not content_type.lower().startswith("multipart/"):
        return None
    found = re.search(r'boundary="?([^";]+)"?', content_type, re.IGNORECASE)
    if found is None:
        return None
    boundary = found.group(1).strip()
    return (boundary[2:] if boundary.startswith("--") else boundary).encode("latin-1")


def parse_stamp(headers: dict[str, str]) -> float | None:
    """The capture stamp in a part's headers (seconds on the camera's clock), None without one."""
    for key in STAMP_HEADERS:
        text = headers.get(key)
        if text is None:
            continue
        try:
            value = float(text)
        except ValueError:
            continue
        if value == value and abs(value) < 1e12:        # not NaN, not absurd
            return value
    return None
