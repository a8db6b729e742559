"""Synthetic camera pictures for the detector and frame-source tests, drawn with OpenCV at known places,
and a tiny MJPEG server (multipart/x-mixed-replace, the way IP cameras serve it) that can stall."""
from __future__ import annotations

import contextlib
import http.server
import socketserver
import threading

import cv2
import numpy as np

MARKER_DICTIONARY = cv2.aruco.DICT_4X4_50


def textured(width_px: int = 320, height_px: int = 240, seed: int = 0) -> np.ndarray:
    """A grey BGR background with blurred noise (texture to see motion against, edges to confuse a detector)."""
    rng = np.random.default_rng(seed)
    grey = cv2.GaussianBlur((rng.random((height_px, width_px)) * 255).astype(np.uint8), (0, 0), 2.5)
    return cv2.cvtColor(grey, cv2.COLOR_GRAY2BGR)


def paste_marker(image: np.ndarray, marker_id: int, left_px: int, top_px: int, side_px: int = 60,
                 dictionary: int = MARKER_DICTIONARY) -> tuple[float, float]:
    """An ArUco marker (with a white quiet zone of a sixth of its side) pasted with its top-left pixel at
    (left_px, top_px); returns its true centre in pixel coordinates (pixel centres at integers)."""
    marker = cv2.aruco.generateImageMarker(cv2.aruco.getPredefinedDictionary(dictionary), marker_id, side_px)
    margin = side_px // 6
    image[top_px - margin:top_px + side_px + margin, left_px - margin:left_px + side_px + margin] = 255
    image[top_px:top_px + side_px, left_px:left_px + side_px] = marker[:, :, None]
    return left_px + (side_px - 1) / 2.0, top_px + (side_px - 1) / 2.0


def draw_disc(image: np.ndarray, centre_px: tuple[int, int], radius_px: int, hue_deg: float) -> None:
    """A filled disc of a saturated, bright colour of hue `hue_deg` (0-360) centred on the pixel `centre_px`."""
    hsv = np.uint8([[[round(hue_deg / 2) % 180, 230, 230]]])
    bgr = tuple(int(c) for c in cv2.cvtColor(hsv, cv2.COLOR_HSV2BGR)[0, 0])
    cv2.circle(image, centre_px, radius_px, bgr, -1, cv2.LINE_8)


def disc_at(index: int, width_px: int = 320) -> tuple[int, int]:
    """Where frame `index` of the moving-disc videos has its disc (a known path, 4 px a frame)."""
    return 40 + (4 * index) % (width_px - 80), 120


def moving_disc_frame(index: int, hue_deg: float = 120.0) -> np.ndarray:
    image = textured(seed=3)
    draw_disc(image, disc_at(index), 18, hue_deg)
    return image


class MjpegServer:
    """http://127.0.0.1:PORT/stream.mjpg serving `frame(i)` as JPEG parts, one every `period_s`; after
    `stall_after` parts it stops sending but keeps the connection open (a hung camera) until `close()`,
    or, with `hang_up=True`, closes it. A context manager."""

    def __init__(self, frame, *, period_s: float = 0.02, stall_after: int | None = None, hang_up: bool = False):
        self.sent = 0
        self._released = threading.Event()
        owner = self

        class Handler(http.server.BaseHTTPRequestHandler):
            def do_GET(self):
                self.send_response(200)
                self.send_header("Content-Type", "multipart/x-mixed-replace; boundary=pantiltframe")
                self.end_headers()
                index = 0
                while not owner._released.is_set():
                    if stall_after is not None and index >= stall_after:
                        if not hang_up:
                            owner._released.wait()
                        return
                    ok, jpeg = cv2.imencode(".jpg", frame(index), [cv2.IMWRITE_JPEG_QUALITY, 95])
                    data = jpeg.tobytes()
                    try:
                        self.wfile.write(b"--pantiltframe\r\nContent-Type: image/jpeg\r\n"
                                         b"Content-Length: %d\r\n\r\n" % len(data) + data + b"\r\n")
                        self.wfile.flush()
                    except OSError:
                        return
                    index += 1
                    owner.sent = index
                    owner._released.wait(period_s)      # the camera's frame period

            def log_message(self, *args):
                pass

        self._server = socketserver.ThreadingTCPServer(("127.0.0.1", 0), Handler)
        self._server.daemon_threads = False
        self._server.block_on_close = True
        self.url = f"http://127.0.0.1:{self._server.server_address[1]}/stream.mjpg"
        self._thread = threading.Thread(target=self._server.serve_forever, name="test mjpeg server")
        self._thread.start()

    def __enter__(self) -> MjpegServer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        self._released.set()
        self._server.shutdown()
        self._thread.join()
        with contextlib.suppress(OSError):
            self._server.server_close()     # joins the handler threads (block_on_close)


def drawn_face(centre_px: tuple[int, int], size_px: int) -> np.ndarray:
    """A grey picture of a cartoon face (skin oval, eyes, brows, nose, mouth) that OpenCV 4's frontal-face
    Haar cascade finds at size_px 130 (checked with opencv-python-headless 4.14); BGR."""
    cx, cy = centre_px
    s = size_px
    image = np.full((240, 320), 90, np.uint8)
    cv2.ellipse(image, (cx, cy), (int(0.42 * s), int(0.55 * s)), 0, 0, 360, 200, -1)
    for side in (-1, 1):
        cv2.ellipse(image, (cx + int(side * 0.18 * s), cy - int(0.12 * s)), (int(0.09 * s), int(0.045 * s)),
                    0, 0, 360, 40, -1)
        cv2.line(image, (cx + int(side * 0.08 * s), cy - int(0.24 * s)), (cx + int(side * 0.3 * s), cy - int(0.24 * s)),
                 60, max(2, s // 25))
    cv2.ellipse(image, (cx, cy + int(0.08 * s)), (int(0.05 * s), int(0.1 * s)), 0, 0, 360, 160, -1)
    cv2.ellipse(image, (cx, cy + int(0.28 * s)), (int(0.16 * s), int(0.05 * s)), 0, 0, 360, 70, -1)
    return cv2.cvtColor(cv2.GaussianBlur(image, (0, 0), s / 60), cv2.COLOR_GRAY2BGR)
