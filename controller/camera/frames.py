"""Frame sources: a camera, a video file or a network stream read on a thread of its own, keeping only
the newest frame (bounded memory: one frame, however slow the consumer).

A SOURCE string is, as `pantilt track --camera SOURCE` takes it:

    0, 1, ...                  a device index (V4L2)
    /dev/video0                a device path (V4L2)
    http://HOST:PORT/PATH      an MJPEG stream (multipart/x-mixed-replace), the way IP cameras serve it
                               (an http:// URL of a video file: FFmpeg)
    https://..., rtsp://...    a network stream (FFmpeg)
    FILE                       a video file (FFmpeg), delivered at its own frame rate

A frame's `capture_s` is when it arrived on the monotonic clock, or, for a source that stamps its
pictures (an MJPEG part's X-Timestamp, a V4L2 buffer time, an RTSP stream's times: grabbers.py),
when it would have arrived had nothing held it up: the stamp mapped onto our clock by the least
delay seen (stamps.py). So a busy machine that reads a picture late does not make it look younger
than it is; `early_s` says how much earlier it may still have been taken. Nothing more is
subtracted here (the camera's own latency is the tracker's business).

A source that cannot be opened raises UsageError (one line naming it: the CLI exits 2); one that
stops delivering, no frame for `dead_after_s`, or a stream that ends, raises CameraError from
`next_frame` (the tracker's dead-man stop); a video file's end is VideoEnded, a CameraError of its
own (the end of the input). The http(s):// MJPEG stream is read by mjpeg.py and decoded by OpenCV;
every other source is OpenCV's VideoCapture.
OpenCV writes its own warnings to stderr: `quiet_opencv_logs()` silences them (the CLI calls it; a
library leaves the process's logging alone unless asked).
"""
from __future__ import annotations

import collections
import os
import re
import stat
import threading
import time
from dataclasses import dataclass
from typing import Callable

import cv2
import numpy as np

from ..errors import CameraError, UsageError
from ..safe_text import brief_repr, printable
from .grabbers import MjpegGrabber, OpenCvGrabber
from .mjpeg import NotMjpeg
from .stamps import FrameTimes

DEAD_AFTER_S = 2.0        # no frame for this long: the camera is dead
OPEN_TIMEOUT_S = 5.0      # a network stream's connect and first bytes
FPS_WINDOW = 30           # frames the rate estimate is taken over
STREAM_SCHEMES = ("http", "https", "rtsp")
SOURCE_GRAMMAR = "a device index (0), a device path (/dev/video0), a video file, or an http:// (MJPEG), https:// " \
                 "or rtsp:// URL"


VIDEO_ENDED = "the video ended"


class VideoEnded(CameraError):
    """A video file's last frame was read: the end of its input, not a camera that died."""


@dataclass(frozen=True)
class Frame:
    """One picture: BGR pixels, when its grab returned (monotonic s), and its number from the source (0 first)."""

    image: np.ndarray
    capture_s: float
    index: int
    arrival_s: float | None = None      # when the reader had it (None: as capture_s)
    stamped: bool = False               # capture_s is from the source's own stamp
    early_s: float = 0.0                # it may have been taken up to this much before capture_s (stamps.py)
    stamp_s: float | None = None        # the source's stamp, when it is on our monotonic clock: taken no later


@dataclass(frozen=True)
class SourceSpec:
    """A parsed SOURCE: what OpenCV is asked to open, with which backend, and how it is named in messages."""

    target: int | str
    backend: int
    kind: str          # "device", "stream" or "file"
    name: str


def quiet_opencv_logs() -> None:
    """Silence OpenCV's and FFmpeg's own warnings on stderr (process-wide: for a command line)."""
    os.environ["OPENCV_FFMPEG_LOGLEVEL"] = "-8"    # read when FFmpeg is first used
    cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_ERROR)


def parse_source(source: str | int) -> SourceSpec:
    """The SourceSpec of a SOURCE string (module docstring); UsageError naming it and the grammar if
    it is none of them or names a file that is not there."""
    text = str(source).strip()
    name = printable(text)
    if not text:
        raise UsageError(f"camera source is empty; give {SOURCE_GRAMMAR}")
    if re.fullmatch(r"\d{1,3}", text):
        return SourceSpec(int(text), cv2.CAP_V4L2, "device", f"camera {name}")
    scheme = re.match(r"([A-Za-z][A-Za-z0-9+.-]*)://", text)
    if scheme:
        if scheme.group(1).lower() not in STREAM_SCHEMES:
            raise UsageError(f"camera {brief_repr(text)}: unknown scheme {scheme.group(1)}://; give {SOURCE_GRAMMAR}")
        return SourceSpec(text, cv2.CAP_FFMPEG, "stream", f"camera {name}")
    if text.startswith("/dev/"):
        if not os.path.exists(text):
            raise UsageError(f"camera {name}: no such device")
        return SourceSpec(text, cv2.CAP_V4L2, "device", f"camera {name}")
    if not os.path.exists(text):
        raise UsageError(f"camera {name}: no such file (or give {SOURCE_GRAMMAR})")
    if not stat.S_ISREG(os.stat(text).st_mode):
        raise UsageError(f"camera {name}: not a video file")
    return SourceSpec(text, cv2.CAP_FFMPEG, "file", f"camera {name}")


class FrameSource:
    """SOURCE read on a thread that keeps the newest frame. A context manager; `close()` is idempotent.

    `dead_after_s`: no frame for this long (s) makes `next_frame` raise CameraError; `open_timeout_s`:
    how long a network stream may take to connect. `clock` is the monotonic clock frames are stamped on.
    """

    def __init__(self, source: str | int, *, dead_after_s: float = DEAD_AFTER_S,
                 open_timeout_s: float = OPEN_TIMEOUT_S, clock: Callable[[], float] = time.monotonic):
        if not dead_after_s > 0 or not open_timeout_s > 0:
            raise UsageError(f"dead_after_s {dead_after_s!r} and open_timeout_s {open_timeout_s!r} must be > 0 s")
        self.spec = parse_source(source)
        self.name = self.spec.name
        self.dead_after_s, self._clock = float(dead_after_s), clock
        grabber = open_grabber(self.spec, open_timeout_s, dead_after_s, clock)
        self._grabber: OpenCvGrabber | MjpegGrabber | None = grabber
        self.width_px, self.height_px = grabber.width_px, grabber.height_px
        file_fps = grabber.fps if self.spec.kind == "file" else 0.0
        self._file_period_s = 1.0 / file_fps if file_fps and 0 < file_fps < 1000 else 0.0
        self._frame_times = FrameTimes()
        self._condition = threading.Condition()
        self._newest: Frame | None = None
        self._times: collections.deque[float] = collections.deque(maxlen=FPS_WINDOW)
        self._ended: str | None = None       # why the reader stopped (None: still reading)
        self._stop = threading.Event()
        self._opened_s = clock()
        self._thread = threading.Thread(target=self._read, args=(grabber,), name=f"pantilt {self.name}", daemon=True)
        self._thread.start()

    def __enter__(self) -> FrameSource:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    @property
    def fps(self) -> float:
        """The frame rate over the last FPS_WINDOW frames (Hz; 0 before two frames)."""
        with self._condition:
            if len(self._times) < 2 or self._times[-1] <= self._times[0]:
                return 0.0
            return (len(self._times) - 1) / (self._times[-1] - self._times[0])

    def latest(self) -> Frame | None:
        """The newest frame so far (None before the first), without waiting or checking liveness."""
        with self._condition:
            return self._newest

    def next_frame(self, after: Frame | None = None, timeout_s: float | None = None) -> Frame:
        """The newest frame newer than `after` (any frame when None), waiting for one. CameraError when
        none came for `dead_after_s` (since the last frame, or since opening) or the source ended;
        TimeoutError after `timeout_s` (None: wait until a frame or the dead-camera error)."""
        after_index = -1 if after is None else after.index
        give_up_s = None if timeout_s is None else self._clock() + timeout_s
        with self._condition:
            while True:
                newest = self._newest
                if newest is not None and newest.index > after_index:
                    return newest
                if self._ended is not None:
                    ended = VideoEnded if self._ended.startswith(VIDEO_ENDED) else CameraError
                    raise ended(f"{self.name}: {self._ended}")
                now_s = self._clock()
                last_s = _arrival_s(newest) if newest is not None else self._opened_s
                if now_s - last_s >= self.dead_after_s:
                    raise CameraError(f"{self.name}: no frame for {self.dead_after_s:g} s (the camera stopped "
                                      f"delivering after {0 if newest is None else newest.index + 1} frames)")
                if give_up_s is not None and now_s >= give_up_s:
                    raise TimeoutError(f"{self.name}: no new frame within {timeout_s:g} s")
                wake_s = last_s + self.dead_after_s if give_up_s is None else min(give_up_s, last_s + self.dead_after_s)
                self._condition.wait(max(wake_s - now_s, 0.001))

    def close(self) -> None:
        """Stop the reader (it ends within the stream's read timeout) and release the source."""
        self._stop.set()
        grabber, self._grabber = self._grabber, None
        if grabber is not None:
            grabber.wake()
        if self._thread.is_alive() and self._thread is not threading.current_thread():
            self._thread.join()
        if grabber is not None:
            grabber.close()

    def _read(self, grabber: OpenCvGrabber | MjpegGrabber) -> None:
        why = "closed"
        try:
            why = self._deliver(grabber) or why
        except cv2.error as err:                 # a decoder's failure ends the source, said like the others
            why = f"failed: {str(err).strip().splitlines()[-1]}"
        except (CameraError, OSError) as err:    # an MJPEG stream that ended, broke its form, or timed out
            if not self._stop.is_set():
                reason = str(err).split(": ", 1)[-1] if isinstance(err, CameraError) else \
                    err.strerror or type(err).__name__
                count = 0 if self._newest is None else self._newest.index + 1
                why = f"stopped delivering after {count} frames ({reason})"
        finally:
            with self._condition:
                self._ended = why
                self._condition.notify_all()

    def _deliver(self, grabber: OpenCvGrabber | MjpegGrabber) -> str | None:
        """Grab frames until stopped (None) or the source ends (why)."""
        count = 0
        next_due_s = self._clock()
        while not self._stop.is_set():
            if self._file_period_s:              # a file is delivered at its own rate, as a camera would
                if self._stop.wait(max(next_due_s - self._clock(), 0.0)):
                    break
                next_due_s = max(next_due_s + self._file_period_s, self._clock() - self._file_period_s)
            grabbed = grabber.grab()
            if grabbed is None:
                return (f"{VIDEO_ENDED} after {count} frames" if self.spec.kind == "file"
                        else f"stopped delivering after {count} frames")
            capture_s, early_s, own_stamp_s = self._frame_times.take(grabbed.arrival_s, grabbed.stamp_s)
            frame = Frame(grabbed.image, capture_s, count, grabbed.arrival_s, grabbed.stamp_s is not None, early_s,
                          own_stamp_s)
            with self._condition:
                self._newest = frame
                self._times.append(grabbed.arrival_s)
                self._condition.notify_all()
            count += 1
        return None


def taken_at_s(frame: Frame, latency_s: float) -> float:
    """When the picture was taken, on the monotonic clock. A stamp on this machine's own clock is the
    camera's word for it (the simulated camera's, a V4L2 buffer's, mjpg-streamer's on the same
    machine), whatever `latency_s` says. Else `capture_s` less the camera's latency and less how much
    earlier still it may have been taken (`early_s`): a picture taken for younger than it is makes a
    tracking head chase its own motion, one taken for older only makes the correction late."""
    if frame.stamp_s is not None:
        return frame.stamp_s
    return frame.capture_s - latency_s - frame.early_s


def _arrival_s(frame: Frame) -> float:
    return frame.capture_s if frame.arrival_s is None else frame.arrival_s


def open_grabber(spec: SourceSpec, open_timeout_s: float, read_timeout_s: float,
                 clock: Callable[[], float]) -> OpenCvGrabber | MjpegGrabber:
    """The opened source of `spec`; UsageError naming it when it cannot be opened. An http(s):// URL
    is read as an MJPEG stream with its parts' stamps; one that is not (a video over HTTP) by FFmpeg."""
    scheme = str(spec.target).split("://", 1)[0].lower() if spec.kind == "stream" else ""
    if scheme in ("http", "https"):
        try:
            return MjpegGrabber.open(str(spec.target), open_timeout_s=open_timeout_s,
                                     read_timeout_s=max(read_timeout_s, 0.1), clock=clock, name=spec.name)
        except NotMjpeg:
            pass
    params: list[int] = []
    if spec.backend == cv2.CAP_FFMPEG:   # bounded waits: a dead stream ends the reader; close() waits <= read timeout
        params = [cv2.CAP_PROP_OPEN_TIMEOUT_MSEC, int(open_timeout_s * 1000),
                  cv2.CAP_PROP_READ_TIMEOUT_MSEC, int(max(read_timeout_s, 0.1) * 1000)]
    hint = {"device": "no such camera, or it is busy", "stream": "not reachable or not a video stream",
            "file": "not a video OpenCV can read"}[spec.kind]
    return OpenCvGrabber(spec.target, spec.backend, params, stamped=spec.kind == "device" or scheme == "rtsp",
                         clock=clock, name=spec.name, hint=hint)
