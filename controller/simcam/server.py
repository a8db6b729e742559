"""The simulated camera over HTTP, the way IP cameras serve it (`pantilt sim --camera HOST:PORT`).

    GET /stream.mjpg    multipart/x-mixed-replace MJPEG: what cv2.VideoCapture("http://...") opens;
                        each part also carries X-Frame-Index and X-Capture-Time (monotonic seconds), the
                        capture time again as X-Timestamp (as mjpg-streamer and the ESP32-CAM send it)
    GET /frame.jpg      the latest frame, one JPEG
    GET /truth          the latest frame's ground truth (JSON); /truth?frame=N a recent frame's
    GET /truth.ndjson   the truth of every frame as it is served, one JSON object a line
    GET /               a page showing the stream

A frame and its truth are served at the frame's publish time (capture + latency: frames.py). An
unknown path, a bad query or a method other than GET/HEAD is answered with a JSON error; the server
keeps serving. At most MAX_STREAMS streams at once (503 beyond). `close()` ends every stream and
joins every thread.
"""
from __future__ import annotations

import http.server
import json
import logging
import socket
import threading
import urllib.parse
from typing import Any

from .frames import Frame, FrameClock, lower_thread_priority

log = logging.getLogger(__name__)
BOUNDARY = "pantiltframe"
MAX_STREAMS = 16
WAIT_S = 0.5             # how long a stream waits for a frame before looking at `closing` again
PAGE = (b"<!doctype html><title>pantilt simulated camera</title><body style='margin:0;background:#222'>"
        b"<img src='/stream.mjpg' style='display:block;margin:auto'></body>\n")


class CameraServer:
    """Serves a FrameClock's frames on (host, port); port 0 picks a free one (`url` tells)."""

    def __init__(self, frames: FrameClock, host: str = "127.0.0.1", port: int = 0):
        self.frames = frames
        self._streams = threading.BoundedSemaphore(MAX_STREAMS)
        family = socket.AF_INET6 if ":" in host else socket.AF_INET
        server_class = type("_Server", (_Server,), {"address_family": family})
        self._httpd = server_class((host, port), _handler_for(self))
        self._thread: threading.Thread | None = None
        self.closing = threading.Event()

    @property
    def address(self) -> tuple[str, int]:
        host, port = self._httpd.server_address[:2]
        return str(host), int(port)

    @property
    def url(self) -> str:
        """The stream's URL, e.g. http://127.0.0.1:8081/stream.mjpg."""
        host, port = self.address
        return f"http://{f'[{host}]' if ':' in host else host}:{port}/stream.mjpg"

    def start(self) -> "CameraServer":
        if self._thread is None:
            self.frames.start()
            self._thread = threading.Thread(target=self._serve, name="pantilt-simcam-http", daemon=True)
            self._thread.start()
        return self

    def _serve(self) -> None:
        lower_thread_priority(self.frames.nice)     # and the request threads it starts
        self._httpd.serve_forever(poll_interval=0.1)

    def close(self) -> None:
        """Stop serving, end every stream, release the socket (idempotent)."""
        self.closing.set()
        thread, self._thread = self._thread, None
        if thread is not None:
            self._httpd.shutdown()
            thread.join(timeout=5.0)
        self.frames.close()
        self._httpd.server_close()         # joins the request threads (block_on_close)

    def __enter__(self) -> "CameraServer":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.close()


class _Server(http.server.ThreadingHTTPServer):
    daemon_threads = False
    block_on_close = True           # server_close() joins the request threads

    def handle_error(self, request, client_address) -> None:   # logged, never printed (a library)
        log.exception("simulated camera: error serving %s", client_address)


def _handler_for(server: CameraServer):
    class Handler(_CameraRequest):
        camera = server
    return Handler


class _CameraRequest(http.server.BaseHTTPRequestHandler):
    camera: CameraServer
    protocol_version = "HTTP/1.0"
    timeout = 5.0          # seconds a client may stall a write: a reader that stopped reading is let go
    server_version = "pantilt-simcam"

    def log_message(self, format: str, *args: Any) -> None:   # a library never prints
        pass

    def do_HEAD(self) -> None:
        self.do_GET()

    def do_POST(self) -> None:
        self._error(405, "the simulated camera only answers GET")

    do_PUT = do_DELETE = do_PATCH = do_POST

    def do_GET(self) -> None:
        url = urllib.parse.urlsplit(self.path)
        try:
            query = urllib.parse.parse_qs(url.query, strict_parsing=bool(url.query), max_num_fields=4)
        except ValueError:
            return self._error(400, f"bad query {url.query[:80]!r}")
        if url.path == "/stream.mjpg":
            return self._stream(self._mjpeg_part, f"multipart/x-mixed-replace; boundary={BOUNDARY}")
        if url.path == "/truth.ndjson":
            return self._stream(self._truth_line, "application/x-ndjson")
        if url.path == "/frame.jpg":
            frame = self.camera.frames.latest()
            if frame is None:
                return self._error(503, "no frame yet")
            return self._reply(200, "image/jpeg", frame.jpeg)
        if url.path == "/truth":
            return self._truth(query)
        if url.path in ("/", "/index.html"):
            return self._reply(200, "text/html; charset=utf-8", PAGE)
        self._error(404, f"no such path {url.path[:80]!r}; try /stream.mjpg, /frame.jpg, /truth, /truth.ndjson")

    def _truth(self, query: dict[str, list[str]]) -> None:
        unknown = sorted(set(query) - {"frame"})
        if unknown:
            return self._error(400, f"unknown query field {unknown[0][:40]!r}; /truth takes frame=N")
        index = None
        if "frame" in query:
            text = query["frame"][0]
            if not text.isdigit() or len(text) > 12:
                return self._error(400, f"frame must be a frame index (a whole number >= 0), got {text[:40]!r}")
            index = int(text)
        record = self.camera.frames.truth(index)
        if record is None:
            if index is None:
                return self._error(503, "no frame yet")
            return self._error(404, f"frame {index} is not served yet or no longer kept")
        self._reply(200, "application/json", json.dumps(record).encode() + b"\n")

    # ---------------------------------------------------------------- streams
    def _stream(self, part, content_type: str) -> None:
        if not self.camera._streams.acquire(blocking=False):
            return self._error(503, f"already serving {MAX_STREAMS} streams")
        try:
            self.send_response(200)
            self.send_header("Content-Type", content_type)
            self.send_header("Cache-Control", "no-cache, no-store")
            self.send_header("Connection", "close")
            self.end_headers()
            if self.command == "HEAD":
                return
            frames = self.camera.frames
            frame = frames.latest()
            last = -1
            while not self.camera.closing.is_set():
                if frame is not None:
                    self.wfile.write(part(frame))
                    self.wfile.flush()
                    last = frame.index
                frame = frames.next_after(last, WAIT_S)
        except OSError:
            pass                                         # the client went away (or stalled)
        finally:
            self.camera._streams.release()

    @staticmethod
    def _mjpeg_part(frame: Frame) -> bytes:
        head = (f"--{BOUNDARY}\r\nContent-Type: image/jpeg\r\nContent-Length: {len(frame.jpeg)}\r\n"
                f"X-Frame-Index: {frame.index}\r\nX-Capture-Time: {frame.capture_s:.6f}\r\n"
                f"X-Timestamp: {frame.capture_s:.6f}\r\n\r\n")
        return head.encode("ascii") + frame.jpeg + b"\r\n"

    @staticmethod
    def _truth_line(frame: Frame) -> bytes:
        return json.dumps(frame.truth).encode() + b"\n"

    # ---------------------------------------------------------------- replies
    def _reply(self, status: int, content_type: str, body: bytes) -> None:
        try:
            self.send_response(status)
            self.send_header("Content-Type", content_type)
            self.send_header("Content-Length", str(len(body)))
            self.send_header("Cache-Control", "no-cache, no-store")
            self.end_headers()
            if self.command != "HEAD":
                self.wfile.write(body)
        except OSError:
            pass

    def _error(self, status: int, message: str) -> None:
        self._reply(status, "application/json", json.dumps({"error": message}).encode() + b"\n")
