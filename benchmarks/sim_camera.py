"""The simulated camera's cost per frame (`pantilt sim --camera`): render (background + marker) and
JPEG encoding at 640x480, on ONE core (OpenCV's threads set to 1), CPU time of this thread, so the
figure does not depend on the machine's load; then the share of one core that 30 fps takes.
Prints figures; asserts nothing.
Run: .venv/bin/python benchmarks/sim_camera.py [--frames N]
"""
from __future__ import annotations

import argparse
import os
import statistics
import time

import cv2
import numpy as np

from pantilt.controller.simcam.camera_model import CameraModel
from pantilt.controller.simcam.frames import JPEG_QUALITY, truth_of
from pantilt.controller.simcam.render import Renderer
from pantilt.controller.simcam.scene import Scene, Target, Waypoint


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=200)
    args = parser.parse_args()
    cv2.setNumThreads(1)
    model = CameraModel()
    scene = Scene(Target(size_m=0.3), (Waypoint(0.0, -20.0, 5.0, 3.0), Waypoint(10.0, 20.0, 10.0, 3.0)))
    for noise in (0.0, 4.0):
        renderer = Renderer(model, scene, noise_sigma=noise)
        render_ms, encode_ms = [], []
        for i in range(args.frames):
            t_s = 10.0 * i / args.frames
            pan, tilt = -20.0 + 40.0 * i / args.frames, 5.0
            start = time.thread_time()
            _, position = truth_of(model, renderer, scene, pan, tilt, t_s)
            image = renderer.render(pan, tilt, position)
            middle = time.thread_time()
            cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY])
            render_ms.append((middle - start) * 1e3)
            encode_ms.append((time.thread_time() - middle) * 1e3)
        total = np.add(render_ms, encode_ms)
        print(f"640x480, noise {noise:g}: render median {statistics.median(render_ms):.1f} ms, "
              f"JPEG {statistics.median(encode_ms):.1f} ms, total median {np.median(total):.1f} ms "
              f"(p95 {np.percentile(total, 95):.1f} ms): 30 fps takes {np.median(total) * 30 / 10:.0f} % of one core")
    print(f"load average {os.getloadavg()[0]:.1f} (CPU time of this thread: the figures hold under load)")


if __name__ == "__main__":
    main()
