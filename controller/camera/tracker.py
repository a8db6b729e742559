"""The pixel tracker: detections from a camera -> a moving target for a live session.

    tracker = PixelTracker(live)                       # the head's `camera:` model
    tracker.look_at_pixel(412.5, 230.0, age_s=0.08)    # what the detector saw, in a picture 80 ms old
    tracker.lost()                                     # the detector lost it

Each detection is turned into a direction in the base frame with the head's read-back pose *at the
picture's capture time* (`live.pose_at(now - age_s)`): that is the latency compensation, for the head
has moved on since the picture was taken. The directions' angular velocity is fitted over the last
few detections (rate_fit.py). Every tick the session asks the tracker (`live.track(tracker)`) for
the target now: the fitted direction turned on to now, with that angular velocity as feed-forward,
aimed so the target sits on the picture's principal point (the camera's misalignment and, with a
distance, its offset allowed for).

No detection for COAST_S (or `{"lost": true}`): the target is held where it was last estimated; after
`camera.lost_timeout_s` without a detection, `camera.on_lost`: `hold` (stay), `scan` (scan.py) or
`home` (pan 0, tilt 0). A detection ends any of these and tracking resumes.
"""
from __future__ import annotations

import math
import threading
from typing import Protocol

import numpy as np

from ..geometry.boresight import boresight
from ..live.commands import CommandError, ImageCommand, LostCommand, PixelCommand, TargetCommand, parse_pixel
from ..motion.targets import JointTarget, LookAtTarget
from ..settings.camera_config import CameraConfig
from ..settings.model import HeadConfig
from . import model
from .rate_fit import RateFit
from .scan import ScanPath

COAST_S = 0.5                 # detections missing this long: hold (a few dropped frames are coasted over)
FUTURE_TOLERANCE_S = 0.05     # a t_capture_s this far after now is clock jitter, not a mistake
NO_CAMERA = ("a pixel target needs the camera model: add a camera: section to the head configuration "
             "(width_px, height_px, hfov_deg; see docs/camera.md)")


class LiveTarget(Protocol):
    """What the tracker needs of a live session (runtime/live_session.py's LiveSession)."""

    head: HeadConfig
    period_s: float              # the control period: the servos reach a goal this long after it is sent

    def now_s(self) -> float: ...

    def pose_at(self, t_s: float) -> tuple[float, float] | None: ...

    def track(self, provider) -> None: ...


class PixelTracker:
    """See the module docstring. `compensate_latency=False` uses the pose and time of arrival (what
    trackers that ignore the latency do: for comparison)."""

    def __init__(self, live: LiveTarget, camera: CameraConfig | None = None, *, compensate_latency: bool = True):
        camera = camera if camera is not None else live.head.camera
        if camera is None:
            raise CommandError(NO_CAMERA)
        self.camera = camera
        self.compensate_latency = compensate_latency
        self._live = live
        self._lead_s = live.period_s
        self._lock = threading.Lock()
        self._fit = RateFit()
        self._distance_m: float | None = None
        self._seen_s: float | None = None        # when the last detection came (session clock)
        self._hold_deg: tuple[float, float] | None = None   # lost: the pose held
        self._scan: ScanPath | None = None
        self.detections = 0

    # ------------------------------------------------------------------ from any thread
    def look_at_pixel(self, u_px: float, v_px: float, age_s: float | None = None, distance_m: float | None = None,
                      t_capture_s: float | None = None) -> None:
        """The target seen at pixel (u, v) in a picture `age_s` old (default: camera.latency_s) or
        taken at `t_capture_s` (the session's clock), `distance_m` from the head if known."""
        obj: dict = {"pixel": [u_px, v_px]}
        for key, value in (("age_s", age_s), ("distance_m", distance_m), ("t_capture_s", t_capture_s)):
            if value is not None:
                obj[key] = value
        self.take(parse_pixel(obj))

    def lost(self) -> None:
        """The detector no longer sees the target: hold, then `camera.on_lost`."""
        self.take(LostCommand())

    def take(self, command: ImageCommand) -> None:
        """A pixel or lost command (CommandError when it cannot be used; nothing changes then)."""
        now_s = self._live.now_s()
        if isinstance(command, PixelCommand):
            self._detect(command, now_s)
        else:
            with self._lock:
                if self._hold_deg is None:
                    self._hold_deg = self._estimate_pose(now_s) or self._pose_now(now_s)
                    self._seen_s = now_s if self._seen_s is None else self._seen_s
        self._live.track(self)

    def _detect(self, command: PixelCommand, now_s: float) -> None:
        u, v = command.u_px, command.v_px
        cam = self.camera
        if not 0.0 <= u <= cam.width_px:
            raise CommandError(f"pixel[0] {u:g}: outside the picture's 0..{cam.width_px} px")
        if not 0.0 <= v <= cam.height_px:
            raise CommandError(f"pixel[1] {v:g}: outside the picture's 0..{cam.height_px} px")
        t_s = self._capture_time(command, now_s)
        pose = self._live.pose_at(t_s)
        if pose is None:
            raise CommandError(f"pixel: no read-back pose {now_s - t_s:.3g} s back (the history reaches back "
                               "about 10 s, and half a second before the session started)")
        direction = model.pixel_to_direction(cam, pose[0], pose[1], u, v, command.distance_m)
        with self._lock:
            if self._seen_s is None or now_s - self._seen_s > COAST_S or self._hold_deg is not None:
                self._fit.clear()       # a new sighting: the old motion says nothing of it
            if self._fit.add(t_s, direction):
                self._distance_m = command.distance_m
                self._seen_s = now_s
                self._hold_deg, self._scan = None, None
                self.detections += 1

    def _capture_time(self, command: PixelCommand, now_s: float) -> float:
        if not self.compensate_latency:
            return now_s
        if command.t_capture_s is not None:
            if command.t_capture_s > now_s + FUTURE_TOLERANCE_S:
                raise CommandError(f"t_capture_s {command.t_capture_s:.6g} is {command.t_capture_s - now_s:.3g} s "
                                   "in the future of the session's clock (live.now_s())")
            return min(command.t_capture_s, now_s)
        return now_s - (command.age_s if command.age_s is not None else self.camera.latency_s)

    # ------------------------------------------------------------------ the provider (the loop thread)
    def __call__(self, now_s: float) -> TargetCommand | None:
        with self._lock:
            if self._hold_deg is None and self._seen_s is not None and now_s - self._seen_s > COAST_S:
                self._hold_deg = self._estimate_pose(self._seen_s + COAST_S)
            if self._hold_deg is not None:
                return self._lost_target(now_s)
            # led by a tick: the servos reach a goal a tick after it is sent (docs/live.md)
            direction = self._fit.direction_at(now_s + self._lead_s)
            if direction is None:
                return None
            pan, tilt = model.aim_pose(self.camera, direction, self._distance_m)
            omega_dps = tuple(float(math.degrees(w)) for w in self._fit.omega_rps)
        x, y, z = (float(c) for c in boresight(pan, tilt))
        return TargetCommand(LookAtTarget((x, y, z)), omega_dps=(omega_dps[0], omega_dps[1], omega_dps[2]))

    def _lost_target(self, now_s: float) -> TargetCommand:
        assert self._hold_deg is not None
        seen_s = self._seen_s if self._seen_s is not None else now_s
        cam = self.camera
        if now_s - seen_s < cam.lost_timeout_s or cam.on_lost == "hold":
            return TargetCommand(JointTarget(*self._hold_deg))
        if cam.on_lost == "home":
            return TargetCommand(JointTarget(0.0, 0.0))
        if self._scan is None:
            self._scan = ScanPath(self._hold_deg, cam.scan_offsets_deg, cam.scan_speed_dps)
        pan, tilt, pan_rate, tilt_rate = self._scan.at(now_s - seen_s - cam.lost_timeout_s)
        return TargetCommand(JointTarget(pan, tilt), pan_rate_dps=pan_rate, tilt_rate_dps=tilt_rate)

    def _estimate_pose(self, t_s: float) -> tuple[float, float] | None:
        direction = self._fit.direction_at(t_s)
        return None if direction is None else model.aim_pose(self.camera, direction, self._distance_m)

    def _pose_now(self, now_s: float) -> tuple[float, float]:
        pose = self._live.pose_at(now_s)
        return pose if pose is not None else (0.0, 0.0)

    # ------------------------------------------------------------------ for an overlay and tests
    def estimate(self, t_s: float) -> tuple[np.ndarray, np.ndarray] | None:
        """(the target's base-frame direction at `t_s`, its angular velocity in deg/s), or None."""
        with self._lock:
            direction = self._fit.direction_at(t_s)
            return None if direction is None else (direction, np.degrees(self._fit.omega_rps))
