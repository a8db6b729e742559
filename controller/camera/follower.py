"""Camera frames into a live session: each frame's detection to the pixel tracker, with the picture's
capture time, until a duration has passed, the session ends, or the camera stops (the dead-man).

    follower = CameraFollower(live, make_detector("aruco:7"))
    dead = follow_camera(live, follower, FrameSource("http://127.0.0.1:8081/stream.mjpg"), duration_s=60)

A picture's time (frames.py's `taken_at_s`) is its stamp when the camera stamps on this machine's
own clock, else when it arrived (or would have, had nothing held it up: its stamp on the camera's
clock, mapped) less the camera's `latency_s` (the camera model's): the tracker takes the head's pose
at that time. A detector program's detection carries its own capture time (external.py).

A frame without a detection sends nothing: the tracker coasts over a few missed frames and holds
after COAST_S (tracker.py); a detector program's `{"lost": true}` is passed on as such. The feed is
anything with FrameSource's `next_frame(after, timeout_s)`: a camera, `ReportFeed` (a detector
program's lines, no pictures), or, in tests, a simulated camera stepped on virtual time.
"""
from __future__ import annotations

from typing import Callable, Protocol

import numpy as np

from ..errors import CameraError
from ..live.commands import CommandError
from .detect import Detection, Detector
from .detection_trace import DetectionLog
from .external import ExternalDetector
from .frames import Frame, taken_at_s
from .overlay import VideoRecorder, draw_overlay
from .track_stats import TrackStats


class FrameFeed(Protocol):
    name: str

    def next_frame(self, after: Frame | None = None, timeout_s: float | None = None) -> Frame: ...


class CameraFollower:
    """Takes frames (`take`) and sends their detections to `live`'s pixel tracker; counts them
    (`stats`), draws them on the recording (`recorder`) and logs them for the trace (`log`).
    `warn(text)` hears of a detection the tracker refused (once per kind of refusal)."""

    def __init__(self, live, detector: Detector | ExternalDetector, *, recorder: VideoRecorder | None = None,
                 log: DetectionLog | None = None, warn: Callable[[str], None] | None = None):
        self.live, self.detector, self.recorder, self.log = live, detector, recorder, log
        self.tracker = live.pixel_tracker()
        self.camera = self.tracker.camera
        self.aim_px = (self.camera.cx_px, self.camera.cy_px)
        self.stats = TrackStats(self.aim_px)
        self.refused = 0
        self._warn = warn
        self._warned: set[str] = set()
        self._explicit_lost = isinstance(detector, ExternalDetector)   # a program says when it lost it
        self._sent: Detection | None = None
        self._seen_capture_s: float | None = None
        self.start_s = live.now_s()                 # a picture taken before has no pose to go with it

    def take(self, frame: Frame) -> Detection | None:
        """One frame: detect, send, count, record, log; the detection (None: not found, or a picture
        taken before the follower started, which is skipped)."""
        detection = self.detector.detect(frame.image)
        capture_s = taken_at_s(frame, self.camera.latency_s)
        if detection is not None and detection.capture_s is not None:
            capture_s = detection.capture_s
        if capture_s < self.start_s:
            return None
        if detection is not self._sent:             # a program's detection is sent once, not once a frame
            self._send(detection, capture_s)
        pixel = None if detection is None else (detection.u_px, detection.v_px)
        if detection is not None:
            self._seen_capture_s = capture_s
        self.stats.add(capture_s, pixel)
        if self.recorder is not None and frame.image.size:
            figures = self.stats.recent()
            self.recorder.write(draw_overlay(frame.image, detection, centre_px=self.aim_px,
                                             text=f"{figures.fps:.1f} fps"))
        if self.log is not None:
            self.log.add(self.live.now_s(), frame.index, pixel, self._seen_capture_s)
        return detection

    def _send(self, detection: Detection | None, capture_s: float) -> None:
        self._sent = detection
        try:
            if detection is None:
                if self._explicit_lost:
                    self.tracker.lost()
                return
            self.tracker.look_at_pixel(detection.u_px, detection.v_px,
                                       t_capture_s=min(capture_s, self.live.now_s()))
        except CommandError as err:                 # a pixel outside the picture, a capture too old
            self.refused += 1
            kind = str(err).split(" ")[0]
            if self._warn is not None and kind not in self._warned:
                self._warned.add(kind)
                self._warn(f"a detection was not used: {err}")


def follow_camera(live, follower: CameraFollower, feed: FrameFeed, *, duration_s: float | None = None,
                  poll_s: float = 0.1, on_poll: Callable[[], None] | None = None,
                  settle_timeout_s: float = 10.0) -> CameraError | None:
    """Frames from `feed` into `follower` until `duration_s` of the session's clock has passed (None:
    until the session ends); then the head decelerates to rest within its limits and holds. A feed
    that stops delivering (CameraError: a dead camera, a detector program that ended) stops the head
    the same way, and is returned. `on_poll()` is called after each frame or `poll_s` without one
    (the progress line). A session that ended (a fault, a signal) raises what ended it."""
    start_s = live.now_s()
    frame: Frame | None = None
    dead: CameraError | None = None
    while live.running:
        if duration_s is not None and live.now_s() - start_s >= duration_s:
            break
        try:
            frame = feed.next_frame(frame, timeout_s=poll_s)
            follower.take(frame)
        except TimeoutError:
            pass
        except CameraError as err:              # a dead camera; a detector program that ended
            dead = err
            break
        if on_poll is not None:
            on_poll()
    live.stop()
    live.wait_settled(settle_timeout_s)
    return dead


class ReportFeed:
    """A detector program's lines as frames without pictures (`image` None), for `--detector CMD`
    without `--camera`: one a line, numbered. CameraError when the program ended, or when no line
    came for `dead_after_s` (`first_line_s` for the first: a neural detector takes its time to load)."""

    def __init__(self, detector: ExternalDetector, *, dead_after_s: float, first_line_s: float, clock):
        self.detector, self.name = detector, detector.name
        self.dead_after_s, self._clock = dead_after_s, clock
        self._last_s = clock() - dead_after_s + first_line_s
        self._reports = 0

    def next_frame(self, after: Frame | None = None, timeout_s: float | None = None) -> Frame:
        wait_s = self._last_s + self.dead_after_s - self._clock()
        if wait_s <= 0:
            raise CameraError(f"{self.name}: no line for {self.dead_after_s:g} s (the program stopped "
                              f"reporting after {self._reports} lines)")
        try:
            self._reports, _ = self.detector.next_report(self._reports, min(wait_s, timeout_s or wait_s))
        except TimeoutError:
            if self._clock() - self._last_s >= self.dead_after_s:
                return self.next_frame(after, timeout_s)     # raises the dead-man's error
            raise
        self._last_s = self._clock()
        return Frame(np.empty((0, 0, 3), np.uint8), self._last_s, self._reports - 1)
