"""The web console's live picture (`pantilt web --camera SOURCE [--detect KIND]`): the camera read on a
thread of its own (controller/camera/frames.py), the detector run on each frame shown
(controller/camera/detect.py) and drawn on it (controller/camera/overlay.py), JPEG-encoded once for
every viewer.

Bounded: the source keeps only its newest frame, the feed only its newest JPEG and the capture
times of the last KEPT_FRAMES frames (what a click names its frame by); nothing is queued for a
slow viewer. The work (detection, drawing, encoding) is done only while someone watches, at most
MAX_FPS frames a second. A camera that stops delivering is said (`status`) and opened again every
REOPEN_S; the head is not touched (the console does not track: a click centres one point).
"""
from __future__ import annotations

import collections
import threading
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING, Callable

from ..errors import CameraError, PantiltError, UsageError
from ..settings.camera_config import CameraConfig

if TYPE_CHECKING:                  # OpenCV is an extra: frames.py is imported only with a camera
    from ..camera.frames import Frame

KEPT_FRAMES = 90          # frames a click may name (3 s at 30 fps): their capture times, not their pictures
MAX_FPS = 30.0            # frames prepared a second, at most (a faster camera's others are skipped)
JPEG_QUALITY = 80
REOPEN_S = 2.0            # a dead camera is opened again this often
WAIT_S = 0.25             # how long the worker waits for a frame before looking at `closing` again


@dataclass(frozen=True)
class FeedFrame:
    """One picture prepared for the page: its number (the feed's own count from 1, kept across a
    camera opened again), when its grab returned (monotonic s), its size, the JPEG (with the overlay
    when a detector runs) and the detection (JSON-ready, or None)."""

    number: int
    capture_s: float
    width_px: int
    height_px: int
    jpeg: bytes
    detection: dict | None

    def header(self) -> dict:
        return {"type": "frame", "number": self.number, "width": self.width_px, "height": self.height_px,
                "detection": self.detection}


@dataclass(frozen=True)
class Shown:
    """What a click needs of a frame shown: its size, its grab time (monotonic s) and the head's pose
    when it was taken (pan, tilt deg; None: unknown), found as it was prepared."""

    capture_s: float
    width_px: int
    height_px: int
    pose_deg: tuple[float, float] | None = None


class CameraFeed:
    """SOURCE (as `pantilt track --camera` takes it) prepared for the page; see the module docstring.
    `detect`: a detector KIND or None; `camera`: the head's camera model (the overlay's aim point).
    UsageError (one line) for a source that cannot be opened or a bad KIND. `start()`, `close()`
    (idempotent); a context manager."""

    def __init__(self, source: str, *, detect: str | None = None, camera: CameraConfig | None = None,
                 dead_after_s: float = 2.0, clock: Callable[[], float] = time.monotonic):
        from ..camera.detect import make_detector
        from ..camera.frames import FrameSource

        self.source_text, self.camera, self.dead_after_s, self._clock = source, camera, dead_after_s, clock
        self._detector = make_detector(detect) if detect else None
        self.detect_kind = detect
        self._open = lambda: FrameSource(source, dead_after_s=dead_after_s, clock=clock)
        # a bad source is refused here, before anything is served
        self._source: FrameSource | None = self._open()
        self.name = self._source.name if self._source is not None else source
        self._lock = threading.Condition()
        self._newest: FeedFrame | None = None
        self._prepared_size_px: tuple[int, int] | None = None     # the last frame prepared's (kept when no one watches)
        self._shown: collections.OrderedDict[int, Shown] = collections.OrderedDict()   # by number
        self._viewers = 0
        self._listeners: list[Callable[[], None]] = []
        self._closing = threading.Event()
        self._thread: threading.Thread | None = None
        self.status: str | None = None         # why no picture comes (a dead camera), None while it does
        self.prepared = 0
        # (grab time, monotonic s) -> the head's pose when the frame was taken, asked as each frame is
        # prepared (a few ms after its grab, while the pose history surely has it): `attach_pose`
        self._pose_of: Callable[[Frame], tuple[float, float] | None] = lambda frame: None

    def __enter__(self) -> "CameraFeed":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.close()

    def start(self) -> "CameraFeed":
        if self._thread is None:
            self._thread = threading.Thread(target=self._run, name="pantilt-web-camera", daemon=True)
            self._thread.start()
        return self

    def close(self) -> None:
        self._closing.set()
        with self._lock:
            self._lock.notify_all()
        thread, self._thread = self._thread, None
        if thread is not None:
            thread.join(10.0)
        source, self._source = self._source, None
        if source is not None:
            source.close()

    def attach_pose(self, pose_of: Callable[[Frame], tuple[float, float] | None]) -> None:
        """`pose_of(frame)`: the head's pose (pan, tilt deg) when the camera's `frame` was taken."""
        self._pose_of = pose_of

    # ------------------------------------------------------------------ viewers (any thread)
    def watch(self, poke: Callable[[], None]) -> None:
        """A viewer: `poke()` (any thread, quick) on each new frame or status; the work runs while any watch."""
        with self._lock:
            self._viewers += 1
            self._listeners.append(poke)
            self._lock.notify_all()

    def unwatch(self, poke: Callable[[], None]) -> None:
        with self._lock:
            if poke in self._listeners:
                self._listeners.remove(poke)
                self._viewers -= 1
            if self._viewers == 0:
                self._newest = None       # the next viewer gets a picture of then, not of the last one's time

    def newest(self) -> FeedFrame | None:
        with self._lock:
            return self._newest

    def size_px(self) -> tuple[int, int] | None:
        """The pictures' (width, height) in px, whether or not anyone watches: the newest frame the
        camera delivered, else the last one prepared (a camera being opened again), else what the
        camera said on opening, else the `camera:` model's; None when none of these is known."""
        source = self._source
        newest = source.latest() if source is not None else None
        if newest is not None:
            height, width = newest.image.shape[:2]
            return int(width), int(height)
        with self._lock:
            if self._prepared_size_px is not None:
                return self._prepared_size_px
        if source is not None and source.width_px > 0 and source.height_px > 0:
            return source.width_px, source.height_px
        return None if self.camera is None else (self.camera.width_px, self.camera.height_px)

    def shown(self, number: int) -> Shown | None:
        """The frame `number` if it is among the last KEPT_FRAMES prepared, else None."""
        with self._lock:
            return self._shown.get(number)

    # ------------------------------------------------------------------ the worker
    def _run(self) -> None:
        last = None
        while not self._closing.is_set():
            with self._lock:
                while self._viewers == 0 and not self._closing.is_set():
                    self._lock.wait()
            if self._closing.is_set():
                return
            try:
                last = self._prepare_next(last)
            except CameraError as err:
                self._say(str(err))
                last = self._reopen()
            except Exception as err:   # a bug or a decoder's failure: said, and the camera opened again
                self._say(f"{self.name}: {type(err).__name__}: {err}")
                last = self._reopen()

    def _prepare_next(self, last):
        source = self._source
        if source is None:
            return self._reopen()
        try:
            frame = source.next_frame(last, timeout_s=WAIT_S)
        except TimeoutError:
            return last
        started_s = self._clock()
        self._publish(self._prepared(frame), self._pose_of(frame))
        if self.status is not None:
            self._say(None)
        self._closing.wait(max(0.0, 1.0 / MAX_FPS - (self._clock() - started_s)))
        return frame

    def _prepared(self, frame) -> FeedFrame:
        import cv2

        from ..camera.overlay import draw_overlay

        image = frame.image
        found = None
        if self._detector is not None:
            found = self._detector.detect(image)
            centre = (self.camera.cx_px, self.camera.cy_px) if self.camera is not None else None
            image = draw_overlay(image, found, centre_px=centre)
        ok, jpeg = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY])
        if not ok:
            raise CameraError(f"{self.name}: a frame could not be encoded as JPEG")
        height, width = frame.image.shape[:2]
        detection = None if found is None else {
            "pixel": [round(found.u_px, 3), round(found.v_px, 3)], "size_px": round(found.size_px, 2),
            "label": found.label, "confidence": round(found.confidence, 3)}
        return FeedFrame(self.prepared + 1, frame.capture_s, width, height, jpeg.tobytes(), detection)

    def _publish(self, prepared: FeedFrame, pose_deg: tuple[float, float] | None) -> None:
        with self._lock:
            self._newest = prepared
            self._prepared_size_px = (prepared.width_px, prepared.height_px)
            self._shown[prepared.number] = Shown(prepared.capture_s, prepared.width_px, prepared.height_px, pose_deg)
            while len(self._shown) > KEPT_FRAMES:
                self._shown.popitem(last=False)
            self.prepared += 1
            listeners = list(self._listeners)
        for poke in listeners:
            poke()

    def _reopen(self):
        """The camera closed and, after REOPEN_S, opened again (None: the next frame is any frame)."""
        source, self._source = self._source, None
        if source is not None:
            source.close()
        if self._closing.wait(REOPEN_S):
            return None
        try:
            self._source = self._open()
        except (UsageError, PantiltError) as err:
            self._say(str(err))
        return None

    def _say(self, status: str | None) -> None:
        with self._lock:
            self.status = status
            listeners = list(self._listeners)
        for poke in listeners:
            poke()
