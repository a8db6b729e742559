"""What frames.py's reader thread pulls pictures from: OpenCV's VideoCapture, or an HTTP MJPEG
stream read part by part (mjpeg.py). Each picture comes with the source's own capture stamp where
the source has one, and its arrival time on our clock:

- an http:// or https:// MJPEG stream: the part's X-Timestamp (or X-Capture-Time) header;
- a V4L2 device: the driver's buffer time stamp (OpenCV's CAP_PROP_POS_MSEC there);
- an rtsp:// stream: the stream's presentation time (CAP_PROP_POS_MSEC from FFmpeg);
- a video file, or an HTTP URL that is not a multipart stream (read by FFmpeg): none.

A stamp is on the source's clock; frames.py maps it onto ours (stamps.py).
"""
from __future__ import annotations

from typing import Callable, NamedTuple

import cv2
import numpy as np

from ..errors import CameraError, UsageError
from .mjpeg import MjpegStream, Part

MAX_BAD_PICTURES = 30       # parts in a row OpenCV cannot decode: the stream is not JPEG


class Grabbed(NamedTuple):
    image: np.ndarray
    stamp_s: float | None
    arrival_s: float


class OpenCvGrabber:
    """cv2.VideoCapture on `target` with `backend`; `stamped` says whether CAP_PROP_POS_MSEC is a capture stamp."""

    def __init__(self, target, backend: int, params: list[int], *, stamped: bool, clock: Callable[[], float],
                 name: str, hint: str):
        capture = cv2.VideoCapture(target, backend, params)
        if not capture.isOpened():
            capture.release()
            raise UsageError(f"{name}: cannot be opened ({hint})")
        self._capture: cv2.VideoCapture | None = capture
        self._stamped, self._clock = stamped, clock
        self.width_px = int(capture.get(cv2.CAP_PROP_FRAME_WIDTH))
        self.height_px = int(capture.get(cv2.CAP_PROP_FRAME_HEIGHT))
        self.fps = float(capture.get(cv2.CAP_PROP_FPS) or 0.0)

    def grab(self) -> Grabbed | None:
        """The next picture; None when the source ended or failed to deliver one."""
        capture = self._capture
        if capture is None or not capture.grab():
            return None
        arrival_s = self._clock()
        stamp_s = None
        if self._stamped:
            msec = float(capture.get(cv2.CAP_PROP_POS_MSEC))
            stamp_s = msec / 1000.0 if msec > 0 else None
        ok, image = capture.retrieve()
        return Grabbed(image, stamp_s, arrival_s) if ok and image is not None else None

    def close(self) -> None:
        """Only from the reader thread, or once it has ended (a VideoCapture is not for two threads)."""
        if self._capture is not None:
            self._capture.release()
            self._capture = None

    def wake(self) -> None:
        """Nothing to do: a read ends within the backend's own read timeout."""


class MjpegGrabber:
    """An HTTP MJPEG stream; the first picture is read at opening (its size is the stream's)."""

    def __init__(self, stream: MjpegStream):
        self._stream = stream
        first = self._decoded(stream.read_part())
        self._pending: Grabbed | None = first
        self.height_px, self.width_px = first.image.shape[:2]
        self.fps = 0.0

    @classmethod
    def open(cls, url: str, *, open_timeout_s: float, read_timeout_s: float, clock: Callable[[], float],
             name: str) -> MjpegGrabber:
        """UsageError naming the stream when it cannot be reached or read; NotMjpeg when it answers
        with something other than a multipart stream (give it to FFmpeg then)."""
        try:
            stream = MjpegStream.open(url, open_timeout_s=open_timeout_s, clock=clock, name=name)
        except (OSError, CameraError) as err:
            raise UsageError(f"{name}: cannot be opened (not reachable or not a video stream)") from err
        try:
            grabber = cls(stream)             # the first picture within the open timeout
            stream.set_timeout(read_timeout_s)
            return grabber
        except (OSError, CameraError) as err:
            stream.close()
            raise UsageError(f"{name}: cannot be opened (no picture from it: {_reason(err)})") from err

    def grab(self) -> Grabbed:
        """The next picture. CameraError when the stream ended or broke; OSError when the connection did."""
        if self._pending is not None:
            grabbed, self._pending = self._pending, None
            return grabbed
        return self._decoded(self._stream.read_part())

    def _decoded(self, part: Part) -> Grabbed:
        for _ in range(MAX_BAD_PICTURES):
            image = cv2.imdecode(np.frombuffer(part.jpeg, np.uint8), cv2.IMREAD_COLOR) if part.jpeg else None
            if image is not None:
                return Grabbed(image, part.stamp_s, part.arrival_s)
            part = self._stream.read_part()
        raise CameraError(f"{self._stream.name}: {MAX_BAD_PICTURES} parts in a row are not pictures OpenCV can decode")

    def close(self) -> None:
        self._stream.close()

    def wake(self) -> None:
        """From another thread: ends a read blocked on the socket (then close(), once the reader ended)."""
        self._stream.interrupt()


def _reason(err: BaseException) -> str:
    text = str(err).strip() or type(err).__name__
    return text.split(": ", 1)[-1] if isinstance(err, CameraError) else text



