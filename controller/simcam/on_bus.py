"""A simulated camera on an emulated bus in one call: what `pantilt sim --camera` serves, for Python
and tests (a tracker's tests open one on a `SimBus`, steer the head with `Head`, read the URL).

    with SimBus(head_servo_specs(head)) as bus, camera_on_bus(bus, head, scene=scene, latency_s=0.1) as camera:
        capture = cv2.VideoCapture(camera.url, cv2.CAP_FFMPEG)
"""
from __future__ import annotations

from typing import Any

from ..settings.model import HeadConfig
from .camera_model import CameraModel
from .frames import FrameClock
from .head_pose import servo_pose_source
from .scene import Scene
from .server import CameraServer


def camera_on_bus(bus: Any, head: HeadConfig, *, model: CameraModel | None = None, scene: Scene | None = None,
                  fps: float = 30.0, latency_s: float | None = None, noise_sigma: float = 0.0, seed: int = 0,
                  host: str = "127.0.0.1", port: int = 0, nice: int | None = None) -> CameraServer:
    """A CameraServer (bound, not started: `start()` or `with`) showing what `model` (default: the
    defaults, 640x480, 60 deg) on the head of `bus` (a SimBus or VirtualBus serving `head`'s servos)
    sees of `scene`; `latency_s` None takes the model's; `nice`: the camera's threads' nice value
    (Linux), so that rendering yields the CPU to the bus. OSError when it cannot listen there."""
    model = model if model is not None else CameraModel()
    frames = FrameClock(model, scene if scene is not None else Scene(), servo_pose_source(bus, head), fps=fps,
                        latency_s=model.latency_s if latency_s is None else latency_s,
                        noise_sigma=noise_sigma, seed=seed, nice=nice)
    return CameraServer(frames, host, port)
