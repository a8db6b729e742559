"""The simulated camera (controller/simcam) stepped on virtual time, as a frame feed for
`camera.follower.follow_camera`: `pantilt track --camera`'s loop with what `pantilt sim --camera`
renders, on the virtual bus's clock, so what it sees and when is the same on any machine.

Each frame is captured on the session's clock from the emulated servos' Present Position (never
pantilt's read-back), rendered and JPEG-encoded by simcam's FrameClock (without its thread), and
published `latency_s` later; `next_frame` steps the live session tick by tick until one is, decodes
it with OpenCV and times it as `FrameSource` times a grab (camera/stamps.py's FrameTimes: by its
arrival, or with `stamped` by the capture stamp the simulated camera's stream carries).
`held_up_s`: each picture reaches the reader up to that much late (seeded, uniform, never out of
order), as on a machine too busy to read it at once. `die_at_s`: no frame is captured from then on (a
camera that stops delivering). `truth(index)` is the frame's ground truth: the target's true pixel.
"""
from __future__ import annotations

import contextlib
import dataclasses
import math

import cv2
import numpy as np

from pantilt.controller import Head
from pantilt.controller.camera.frames import Frame
from pantilt.controller.camera.stamps import FrameTimes
from pantilt.controller.cli.sim_camera import camera_model_for
from pantilt.controller.errors import CameraError
from pantilt.controller.runtime import sim_factory
from pantilt.controller.settings.camera_config import CameraConfig
from pantilt.controller.settings.model import DEFAULT_HEAD
from pantilt.controller.simcam.frames import FrameClock
from pantilt.controller.simcam.head_pose import servo_pose_source
from pantilt.controller.simcam.scene import Scene, Target, Waypoint

SMALL_CAMERA = CameraConfig.from_hfov(320, 240, 60.0, latency_s=0.1, lost_timeout_s=1.0)


class SteppedCamera:
    """See the module docstring. `name` and `next_frame` are FrameSource's."""

    name = "simulated camera"

    def __init__(self, live, sim, head_config, scene: Scene, *, fps: float = 30.0, latency_s: float = 0.1,
                 dead_after_s: float = 2.0, die_at_s: float | None = None, held_up_s: float = 0.0,
                 stamped: bool = False, seed: int = 0):
        self.live, self.fps, self.dead_after_s = live, fps, dead_after_s
        self.held_up_s, self.stamped = held_up_s, stamped
        self._random = np.random.default_rng(seed)
        self._release_s: dict[int, float] = {}       # when each picture reaches the reader
        self._last_release_s = -math.inf
        self._times = FrameTimes(wall_minus_monotonic=lambda: 1e9)   # the session's clock is not the wall's
        self.frames = FrameClock(camera_model_for(head_config), scene, servo_pose_source(sim.bus, head_config),
                                 fps=fps, latency_s=latency_s, clock=live.now_s)
        self.frames.start_s = live.now_s()
        self.die_at_s = None if die_at_s is None else self.frames.start_s + die_at_s
        self._slot = 0
        self._last_delivery_s = live.now_s()
        self.delivered: list[int] = []

    def next_frame(self, after: Frame | None = None, timeout_s: float | None = None) -> Frame:
        now_s = self.live.now_s()
        give_up_s = math.inf if timeout_s is None else now_s + timeout_s
        while True:
            self._capture_due(now_s)
            published = self._newest_released(now_s)
            if published is not None and (after is None or published.index > after.index):
                self._last_delivery_s = now_s
                self.delivered.append(published.index)
                image = cv2.imdecode(np.frombuffer(published.jpeg, np.uint8), cv2.IMREAD_COLOR)
                arrival_s = self._release_s[published.index]
                capture_s, early_s, own_s = self._times.take(arrival_s, published.capture_s if self.stamped else None)
                return Frame(image, capture_s, published.index, arrival_s, self.stamped, early_s, own_s)
            if now_s - self._last_delivery_s >= self.dead_after_s:
                raise CameraError(f"{self.name}: no frame for {self.dead_after_s:g} s")
            if now_s >= give_up_s:
                raise TimeoutError(f"{self.name}: no new frame within {timeout_s:g} s")
            self.live.run_for(self.live.period_s)      # one tick of the head
            now_s = self.live.now_s()

    def _capture_due(self, now_s: float) -> None:
        while self.frames.start_s + self._slot / self.fps <= now_s + 1e-9:
            if self.die_at_s is None or now_s < self.die_at_s:
                self.frames._capture(self._slot)      # the pose now, as the capture thread reads it
                published = self.frames._frames[-1]
                held_s = float(self._random.uniform(0.0, self.held_up_s)) if self.held_up_s else 0.0
                self._last_release_s = max(published.publish_s + held_s, self._last_release_s)
                self._release_s[published.index] = self._last_release_s
            self._slot += 1

    def _newest_released(self, now_s: float):
        for published in reversed(self.frames._frames):
            if self._release_s.get(published.index, math.inf) <= now_s + 1e-9:
                return published
        return None

    def truth(self, index: int) -> dict:
        record = self.frames.truth(index, now_s=math.inf)
        assert record is not None, index
        return record


def scene_of(*points: tuple, marker_id: int = 7) -> Scene:
    """A scene of ArUco `marker_id` (0.3 m) along `points`: (t, pan, tilt[, pan_dps]) at 3 m."""
    path = tuple(Waypoint(p[0], p[1], p[2], 3.0, *p[3:]) for p in points)
    return Scene(Target("aruco", "DICT_4X4_50", marker_id, 0.3), path)


@contextlib.contextmanager
def stepped_head(camera: CameraConfig = SMALL_CAMERA):
    """A live session (stepped on virtual time) of the default head carrying `camera`, and its emulator."""
    head_config = dataclasses.replace(DEFAULT_HEAD.with_bus(port="sim"), camera=camera)
    with sim_factory.virtual_sim() as sim, Head.open(head_config) as head, head.follow() as live:
        assert live.stepped
        yield live, sim, head_config
