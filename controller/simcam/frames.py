"""The simulated camera's clockwork: frames captured at a fixed rate from the head's actual pose,
each served `latency_s` after its capture, and the ground truth that goes with each.

A frame's index is its slot on the rate's grid: slot k is due at `start_s + k / fps` (monotonic
clock) and captured then or, on a machine too busy to keep up, skipped (the next frame takes the
next slot still ahead, so indices show the gaps and `dropped` counts them). At capture the pose is
read (the emulated servos' present positions, never their goals), the scene's target placed for
that time, the picture rendered and encoded; it is published, i.e. served and its truth given as
the latest, at `capture_s + latency_s` (or as soon as it is ready, if rendering took longer).
"""
from __future__ import annotations

import collections
import logging
import math
import os
import threading
import time
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

from ..geometry.boresight import boresight
from .camera_model import CameraModel
from .render import Renderer
from .scene import Scene

log = logging.getLogger(__name__)

PoseSource = Callable[[], tuple[float, float]]      # () -> (pan_deg, tilt_deg) as the joints are now
TRUTH_HISTORY = 600                                  # frames whose truth `/truth?frame=N` still has
JPEG_QUALITY = 90
STREAM_SLACK_S = 2.0


@dataclass(frozen=True)
class Frame:
    index: int
    capture_s: float          # time.monotonic() when the pose was read
    publish_s: float          # when it is (or was) served
    jpeg: bytes
    truth: dict[str, Any]


def truth_of(model: CameraModel, renderer: Renderer, scene: Scene, pan_deg: float, tilt_deg: float,
             scene_t_s: float) -> tuple[dict[str, Any], np.ndarray]:
    """The ground truth of one frame (JSON-ready) and the target's base-frame position (metres)."""
    target_pan, target_tilt, distance = scene.target_at(scene_t_s)
    position = distance * boresight(float(target_pan), float(target_tilt))
    rotation, centre = model.pose_in_base(pan_deg, tilt_deg)
    seen = rotation.T @ (position - centre)               # camera frame (x forward, y left, z up)
    (pixel,), in_front = model.project(position[None], pan_deg, tilt_deg)
    in_view = bool(in_front[0] and 0 <= pixel[0] <= model.width_px - 1 and 0 <= pixel[1] <= model.height_px - 1)
    target: dict[str, Any] = {
        "kind": scene.target.kind, "pan_deg": target_pan, "tilt_deg": target_tilt, "distance_m": distance,
        "direction_base": _rounded(position / np.linalg.norm(position)),
        "direction_camera": _rounded(seen / np.linalg.norm(seen)),
        "pixel": _rounded(pixel, 4) if in_front[0] else None, "in_view": in_view}
    if scene.target.kind == "aruco":
        corners, ahead = model.project(renderer.marker_corners_base(position), pan_deg, tilt_deg)
        target.update(id=scene.target.marker_id, dictionary=scene.target.dictionary,
                      corners_px=[_rounded(c, 4) for c in corners] if ahead.all() else None)
    return {"head": {"pan_deg": pan_deg, "tilt_deg": tilt_deg}, "target": target}, position


def lower_thread_priority(nice: int | None) -> None:
    """Give the calling thread (Linux: threads have their own nice value, and the threads it starts
    inherit it) the nice value `nice`, if it is lower priority than it has; elsewhere nothing."""
    if nice is None:
        return
    try:
        thread_id = threading.get_native_id()
        if os.getpriority(os.PRIO_PROCESS, thread_id) < nice:
            os.setpriority(os.PRIO_PROCESS, thread_id, nice)
    except (OSError, AttributeError):
        pass


def _rounded(values, digits: int = 9) -> list[float]:
    return [round(float(v), digits) for v in values]


class FrameClock:
    """Captures frames on a thread (`start()` / `close()`, idempotent) and keeps the recent ones."""

    def __init__(self, model: CameraModel, scene: Scene, pose: PoseSource, *, fps: float, latency_s: float,
                 noise_sigma: float = 0.0, seed: int = 0, clock: Callable[[], float] = time.monotonic,
                 nice: int | None = None):
        import cv2

        self._cv2 = cv2
        self.model, self.scene, self.pose = model, scene, pose
        self.fps, self.latency_s, self.clock = float(fps), float(latency_s), clock
        self.renderer = Renderer(model, scene, noise_sigma=noise_sigma, seed=seed)
        # JPEGs of every frame still in its latency and of the last STREAM_SLACK_S served (a stream
        # that fell behind less than that misses no frame; further behind, it skips to the oldest kept)
        self._frames: collections.deque[Frame] = collections.deque(
            maxlen=int(math.ceil(fps * (latency_s + STREAM_SLACK_S))) + 4)
        self._truth: collections.deque[dict[str, Any]] = collections.deque(maxlen=TRUTH_HISTORY)
        self._changed = threading.Condition()
        self._stopping = threading.Event()
        self._thread: threading.Thread | None = None
        self.start_s = 0.0
        self.captured = self.dropped = self.failed = 0
        self.nice = nice               # the capture thread's own nice value (None: the process's)

    def start(self) -> "FrameClock":
        if self._thread is None:
            self._stopping.clear()
            self.start_s = self.clock()
            self._thread = threading.Thread(target=self._run, name="pantilt-simcam-frames", daemon=True)
            self._thread.start()
        return self

    def close(self) -> None:
        thread, self._thread = self._thread, None
        if thread is None:
            return
        self._stopping.set()
        with self._changed:
            self._changed.notify_all()
        thread.join(timeout=5.0)

    @property
    def stopping(self) -> bool:
        return self._stopping.is_set()

    # ---------------------------------------------------------------- reading (any thread)
    def latest(self, now_s: float | None = None) -> Frame | None:
        """The newest frame published by `now_s` (default: now)."""
        now_s = self.clock() if now_s is None else now_s
        with self._changed:
            for frame in reversed(self._frames):
                if frame.publish_s <= now_s:
                    return frame
        return None

    def next_after(self, index: int, timeout_s: float) -> Frame | None:
        """The first frame after `index`, once published; None when none is within `timeout_s` or on close."""
        deadline = self.clock() + timeout_s
        with self._changed:
            while not self._stopping.is_set():
                frame = next((f for f in self._frames if f.index > index), None)
                now = self.clock()
                due = frame.publish_s if frame is not None else deadline
                if frame is not None and due <= now:
                    return frame
                if now >= deadline:
                    return None
                self._changed.wait(min(due, deadline) - now)
        return None

    def truth(self, index: int | None = None, now_s: float | None = None) -> dict[str, Any] | None:
        """The truth of frame `index` (None: the latest published), if published and still kept."""
        now_s = self.clock() if now_s is None else now_s
        with self._changed:
            for record in reversed(self._truth):
                if record["publish_s"] <= now_s and (index is None or record["frame"] == index):
                    return record
                if index is not None and record["frame"] < index:
                    break
        return None

    # ---------------------------------------------------------------- the capture thread
    def _run(self) -> None:
        lower_thread_priority(self.nice)
        period_s = 1.0 / self.fps
        slot = 0
        while not self._stopping.is_set():
            due_s = self.start_s + slot * period_s
            wait_s = due_s - self.clock()
            if wait_s > 0 and self._stopping.wait(wait_s):
                break
            behind = int((self.clock() - due_s) / period_s)   # slots already past: skipped
            if behind > 0:
                slot += behind
                self.dropped += behind
            try:
                self._capture(slot)
            except Exception:                 # a bad read or render loses a frame, not the camera
                self.failed += 1
                log.exception("simulated camera: frame %d failed", slot)
            slot += 1

    def _capture(self, slot: int) -> None:
        capture_s = self.clock()
        pan_deg, tilt_deg = self.pose()
        scene_t_s = capture_s - self.start_s
        truth, position = truth_of(self.model, self.renderer, self.scene, pan_deg, tilt_deg, scene_t_s)
        image = self.renderer.render(pan_deg, tilt_deg, position)
        ok, encoded = self._cv2.imencode(".jpg", image, [self._cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY])
        if not ok:
            raise RuntimeError("JPEG encoding failed")
        publish_s = max(capture_s + self.latency_s, self.clock())
        truth = {"frame": slot, "capture_s": capture_s, "publish_s": publish_s, "scene_t_s": scene_t_s,
                 "width_px": self.model.width_px, "height_px": self.model.height_px, **truth}
        frame = Frame(slot, capture_s, publish_s, encoded.tobytes(), truth)
        with self._changed:
            self._frames.append(frame)
            self._truth.append(truth)
            self.captured += 1
            self._changed.notify_all()
