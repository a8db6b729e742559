"""The camera on the head (`camera:` in the head configuration): a frozen, validated model.

Pixels: u to the right, v down, (0, 0) the top-left corner of the top-left pixel's centre as in
OpenCV. Intrinsics in pixels (`fx_px`, `fy_px`, `cx_px`, `cy_px`; from `hfov_deg` for a quick start:
fx = fy = (width / 2) / tan(hfov / 2), the principal point in the middle of the picture), distortion
as OpenCV's (k1, k2, p1, p2, k3). The camera frame is OpenCV's: x right, y down, z forward (the
optical axis). `mount_rpy_deg` turns the camera in the head frame (x forward, y left, z up): the
same intrinsic z-y'-x'' angles as `mount:` (yaw turns the optical axis left, pitch tips it down,
roll lifts the picture's left side), all zero when the optical axis is the head's boresight.
`offset_m` is where the camera's centre sits in the head frame, from the point where the pan and
tilt axes meet (parallax on near targets). The maths lives in controller/camera/.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

LostAction = Literal["hold", "scan", "home"]
LOST_ACTIONS = ("hold", "scan", "home")


@dataclass(frozen=True)
class CameraConfig:
    """A pinhole camera with OpenCV's distortion, mounted on the head; see the module docstring."""

    width_px: int = 640
    height_px: int = 480
    fx_px: float = 554.2562584220407     # a 60 deg horizontal field of view at 640 px
    fy_px: float = 554.2562584220407
    cx_px: float = 320.0
    cy_px: float = 240.0
    distortion: tuple[float, float, float, float, float] = (0.0, 0.0, 0.0, 0.0, 0.0)   # k1 k2 p1 p2 k3
    mount_rpy_deg: tuple[float, float, float] = (0.0, 0.0, 0.0)   # roll, pitch, yaw in the head frame
    offset_m: tuple[float, float, float] = (0.0, 0.0, 0.0)       # the camera's centre in the head frame
    latency_s: float = 0.0               # a picture's age when its detection arrives, unless it says
    lost_timeout_s: float = 1.0          # no detection for this long: the `on_lost` action
    on_lost: LostAction = "hold"         # then: stay, scan around the last sighting, or go home (0, 0)
    scan_offsets_deg: tuple[tuple[float, float], ...] = ((-20.0, 0.0), (20.0, 0.0))   # (pan, tilt) from it
    scan_speed_dps: float = 10.0         # along the scan's closed path

    @classmethod
    def from_hfov(cls, width_px: int, height_px: int, hfov_deg: float, **others) -> "CameraConfig":
        """Square pixels, the principal point in the middle: the quick start."""
        f_px = focal_from_hfov(width_px, hfov_deg)
        return cls(width_px=width_px, height_px=height_px, fx_px=f_px, fy_px=f_px,
                   cx_px=width_px / 2.0, cy_px=height_px / 2.0, **others)

    @property
    def camera_matrix(self) -> np.ndarray:
        """OpenCV's intrinsics matrix K (3x3): [[fx, 0, cx], [0, fy, cy], [0, 0, 1]]."""
        return np.array([[self.fx_px, 0.0, self.cx_px], [0.0, self.fy_px, self.cy_px], [0.0, 0.0, 1.0]])

    @property
    def dist_coeffs(self) -> np.ndarray:
        """OpenCV's distortion coefficients (k1, k2, p1, p2, k3), shape (5,)."""
        return np.array(self.distortion, dtype=float)

    @property
    def hfov_deg(self) -> float:
        """The horizontal field of view (undistorted, principal point in the middle)."""
        return math.degrees(2.0 * math.atan((self.width_px / 2.0) / self.fx_px))


def focal_from_hfov(width_px: int, hfov_deg: float) -> float:
    """fx (pixels) of a camera `width_px` wide with a horizontal field of view `hfov_deg`."""
    return (width_px / 2.0) / math.tan(math.radians(hfov_deg) / 2.0)
