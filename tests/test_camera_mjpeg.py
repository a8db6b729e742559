"""camera/mjpeg.py through FrameSource: an HTTP MJPEG stream read part by part with its headers, as
mjpg-streamer, ustreamer and the ESP32-CAM web server send it (a capture stamp per part), from a
server here that writes exactly the bytes each test gives; pictures decoded by OpenCV and compared
with what was encoded; every malformed or oversized stream one line naming the camera, in bounded
memory; an HTTP URL that is no multipart stream handed to FFmpeg."""
import contextlib
import socketserver
import threading
import time

import cv2
import numpy as np
import pytest
from camera_scenes import disc_at, moving_disc_frame

from pantilt.controller.camera.detect import make_detector
from pantilt.controller.camera.frames import FrameSource
from pantilt.controller.camera.mjpeg import MAX_HEADER_LINES, MAX_PART_BYTES, multipart_boundary, parse_stamp
from pantilt.controller.errors import CameraError, UsageError

pytestmark = pytest.mark.slow     # real sockets and threads
DEADLINE_S = 60.0


class ScriptServer:
    """http://127.0.0.1:PORT/ answering each GET with `script(write)`'s bytes; a context manager."""

    def __init__(self, script):
        self.done = threading.Event()
        owner = self

        class Handler(socketserver.StreamRequestHandler):
            def handle(self):
                while self.rfile.readline().strip():          # the request and its headers
                    pass
                with contextlib.suppress(OSError):
                    script(self.wfile.write, owner.done)
                    self.wfile.flush()
                    owner.done.wait(DEADLINE_S)               # then hold the connection (no end of stream)

        self._server = socketserver.ThreadingTCPServer(("127.0.0.1", 0), Handler)
        self._server.daemon_threads = True
        self.url = f"http://127.0.0.1:{self._server.server_address[1]}/stream"
        self._thread = threading.Thread(target=self._server.serve_forever, daemon=True)
        self._thread.start()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.done.set()
        self._server.shutdown()
        self._server.server_close()


def jpeg_of(index: int) -> bytes:
    ok, data = cv2.imencode(".jpg", moving_disc_frame(index), [cv2.IMWRITE_JPEG_QUALITY, 95])
    return data.tobytes()


HEAD = (b"HTTP/1.0 200 OK\r\nContent-Type: multipart/x-mixed-replace;boundary=%s\r\n"
        b"Cache-Control: no-store\r\n\r\n")


def esp32_stream(count: int, *, stamp=time.monotonic, length: bool = True, boundary: bytes = b"1234567890"):
    """The ESP32-CAM web server's form: a boundary line before each part, Content-Length, X-Timestamp."""
    def script(write, done):
        write(HEAD % boundary)
        for index in range(count):
            data = jpeg_of(index)
            sized = b"Content-Length: %d\r\n" % len(data) if length else b""
            write(b"\r\n--" + boundary.lstrip(b"-") + b"\r\nContent-Type: image/jpeg\r\n" + sized
                  + b"X-Timestamp: %.6f\r\n\r\n" % stamp() + data)
            time.sleep(0.01)
    return script


def read_all(url: str, count: int) -> list:
    with FrameSource(url, dead_after_s=DEADLINE_S) as source:
        frames, frame = [], None
        while len(frames) < count:
            frame = source.next_frame(frame, timeout_s=DEADLINE_S)
            frames.append(frame)
        return frames


@pytest.mark.parametrize("length", [True, False], ids=["content-length", "to-the-boundary"])
def test_parts_are_decoded_as_drawn_and_stamped_with_the_cameras_time(length):
    with ScriptServer(esp32_stream(13, length=length)) as server:      # without a length, a part ends at the next
        frames = read_all(server.url, 12)
    detector = make_detector("color:100-140")
    for frame in frames:                               # every part, in order, each the picture sent
        found = detector.detect(frame.image)
        u, v = disc_at(frame.index)
        assert abs(found.u_px - u) < 1.0 and abs(found.v_px - v) < 1.0, frame.index
    assert [f.index for f in frames] == list(range(12))
    # stamped on our monotonic clock before each was sent: taken by then, and known to be our clock
    assert all(f.stamped and f.stamp_s is not None and f.stamp_s <= f.arrival_s for f in frames)
    assert all(f.capture_s <= f.arrival_s for f in frames)


def test_a_boundary_declared_with_its_dashes_and_in_quotes_is_found():
    assert multipart_boundary('multipart/x-mixed-replace; boundary="--myboundary"') == b"myboundary"
    assert multipart_boundary("multipart/x-mixed-replace;boundary=frame") == b"frame"
    assert multipart_boundary("video/mp4") is None and multipart_boundary("multipart/mixed") is None
    with ScriptServer(esp32_stream(3, boundary=b"--myboundary")) as server:
        assert [f.index for f in read_all(server.url, 3)] == [0, 1, 2]


def test_a_stamp_that_is_not_a_number_is_no_stamp():
    assert parse_stamp({"x-timestamp": "1700000000.123456"}) == 1700000000.123456
    assert parse_stamp({"x-capture-time": "12.5"}) == 12.5
    for bad in ("", "soon", "nan", "1e400", "inf"):
        assert parse_stamp({"x-timestamp": bad}) is None, bad


def test_a_part_larger_than_the_limit_ends_the_stream_with_one_line_and_is_never_read_whole():
    def script(write, done):
        write(HEAD % b"b")
        data = jpeg_of(0)
        write(b"--b\r\nContent-Type: image/jpeg\r\nContent-Length: %d\r\n\r\n" % len(data) + data)
        write(b"\r\n--b\r\nContent-Type: image/jpeg\r\nContent-Length: %d\r\n\r\n" % (MAX_PART_BYTES + 1))
    with ScriptServer(script) as server, FrameSource(server.url, dead_after_s=DEADLINE_S) as source:
        first = source.next_frame(timeout_s=DEADLINE_S)
        with pytest.raises(CameraError) as ended:
            source.next_frame(first, timeout_s=DEADLINE_S)
    message = str(ended.value)
    assert message.startswith(f"camera {server.url}: stopped delivering after 1 frames") and "\n" not in message
    assert f"a part of {MAX_PART_BYTES + 1} bytes" in message


@pytest.mark.parametrize("garbage, says", [
    (b"--b\r\n" + b"X-Long: " + b"x" * 5000 + b"\r\n", "a line longer than"),
    (b"--b\r\n" + b"X-Many: 1\r\n" * (MAX_HEADER_LINES + 1), f"more than {MAX_HEADER_LINES} header lines"),
    (b"no boundary here\r\n" * 1000, "the stream ended"),
], ids=["long-line", "many-headers", "no-boundary"])
def test_a_stream_that_breaks_its_form_cannot_be_opened_and_says_why_in_one_line(garbage, says):
    def script(write, done):
        write(HEAD % b"b" + garbage)
        done.set()                                     # and hang up
    with ScriptServer(script) as server, pytest.raises(UsageError) as refused:
        FrameSource(server.url, open_timeout_s=DEADLINE_S)
    message = str(refused.value)
    assert message.startswith(f"camera {server.url}: cannot be opened (no picture from it: ") and says in message
    assert "\n" not in message


def test_an_http_error_is_one_line_naming_the_camera():
    def script(write, done):
        write(b"HTTP/1.0 404 Not Found\r\nContent-Type: text/plain\r\n\r\nno such stream\n")
        done.set()
    with ScriptServer(script) as server, pytest.raises(UsageError) as refused:
        FrameSource(server.url, open_timeout_s=DEADLINE_S)
    assert str(refused.value) == f"camera {server.url}: cannot be opened (not reachable or not a video stream)"


def test_an_http_url_of_a_video_file_is_read_by_ffmpeg(tmp_path):
    path = tmp_path / "clip.avi"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter.fourcc(*"MJPG"), 30.0, (320, 240))
    for index in range(10):
        writer.write(moving_disc_frame(index))
    writer.release()
    body = path.read_bytes()

    def script(write, done):
        write(b"HTTP/1.0 200 OK\r\nContent-Type: video/x-msvideo\r\nContent-Length: %d\r\n\r\n" % len(body) + body)
        done.set()
    with ScriptServer(script) as server:
        with FrameSource(server.url, dead_after_s=DEADLINE_S) as source:
            frame = source.next_frame(timeout_s=DEADLINE_S)
    assert not frame.stamped and frame.image.shape == (240, 320, 3)
    found = make_detector("color:100-140").detect(frame.image)
    u, v = disc_at(frame.index)
    assert abs(found.u_px - u) < 2.0 and abs(found.v_px - v) < 2.0
    assert np.isfinite(frame.capture_s)
