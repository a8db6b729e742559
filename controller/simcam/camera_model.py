"""The simulated camera's model: resolution, pinhole intrinsics, OpenCV distortion, its mounting on the
head, and the projection of base-frame points to pixels (OpenCV's model, so `cv2.projectPoints` is
the reference).

Key names and defaults are those of the configuration's `camera:` section (issue 25 item 6):
`width_px`, `height_px`, `hfov_deg` (or `fx_px`, `fy_px`, `cx_px`, `cy_px`), `distortion`
(k1 k2 p1 p2 k3), `mount_rpy_deg`, `offset_m`, `latency_s`. `CameraModel.from_mapping` builds one
from that section's values, so the simulator can take the configured camera once it is read.

Frames (geometry notes): the head frame is x forward (the boresight), y left, z up; the head's
orientation is Rz(pan) Ry(-tilt). The camera frame is the head frame turned by `mount_rpy_deg`
= [roll, pitch, yaw] the way `settings.model.MountConfig` turns a base: R = Rz(yaw) Ry(pitch)
Rx(roll), right-handed (yaw turns the camera axis left, pitch tips it down, roll lifts its left
side), its centre at `offset_m` (head frame, metres) from the point where the axes cross. Pixels:
u to the right, v down; OpenCV's optical frame is (right, down, forward) = (-y, -z, x).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from ..geometry.mount import base_to_world_rotation
from ..settings.model import MountConfig

# camera-frame (x fwd, y left, z up) -> OpenCV optical frame (x right, y down, z forward)
CAMERA_TO_OPTICAL = np.array([[0.0, -1.0, 0.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0]])
KEYS = ("width_px", "height_px", "hfov_deg", "fx_px", "fy_px", "cx_px", "cy_px", "distortion",
        "mount_rpy_deg", "offset_m", "latency_s")
MAX_SIDE_PX = 4096


@dataclass(frozen=True)
class CameraModel:
    """A camera: 640x480 with a 60 deg horizontal field of view unless told otherwise."""

    width_px: int = 640
    height_px: int = 480
    hfov_deg: float = 60.0
    fx_px: float | None = None          # None: from hfov_deg
    fy_px: float | None = None          # None: fx (square pixels)
    cx_px: float | None = None          # None: the middle of the picture, width / 2 (as `camera:`)
    cy_px: float | None = None          # None: height / 2
    distortion: tuple[float, ...] = ()  # OpenCV k1 k2 p1 p2 [k3]; () none
    mount_rpy_deg: tuple[float, float, float] = (0.0, 0.0, 0.0)
    offset_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    latency_s: float = 0.0

    def __post_init__(self):
        problem = self.problem()
        if problem:
            raise ValueError(problem)

    def problem(self) -> str | None:
        """What is wrong with these values (one line), or None."""
        for name in ("width_px", "height_px"):
            value = getattr(self, name)
            if not isinstance(value, int) or not 2 <= value <= MAX_SIDE_PX:
                return f"camera {name} must be a whole number 2..{MAX_SIDE_PX}, got {value!r}"
        if not 1.0 <= self.hfov_deg <= 170.0:
            return f"camera hfov_deg must be 1..170 deg, got {self.hfov_deg!r}"
        for name in ("fx_px", "fy_px"):
            value = getattr(self, name)
            if value is not None and not (math.isfinite(value) and value > 0):
                return f"camera {name} must be a positive number of pixels, got {value!r}"
        if len(self.distortion) not in (0, 4, 5) or not all(math.isfinite(k) for k in self.distortion):
            return f"camera distortion must be 4 or 5 numbers (k1 k2 p1 p2 [k3]), got {list(self.distortion)}"
        if len(self.mount_rpy_deg) != 3 or len(self.offset_m) != 3:
            return "camera mount_rpy_deg and offset_m must be 3 numbers each"
        if not 0.0 <= self.latency_s <= 10.0:
            return f"camera latency_s must be 0..10 s, got {self.latency_s!r}"
        return None

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any]) -> "CameraModel":
        """From the `camera:` section's values (unknown keys: ValueError naming them)."""
        unknown = sorted(set(values) - set(KEYS))
        if unknown:
            raise ValueError(f"unknown camera keys {unknown}; expected some of {', '.join(KEYS)}")
        given = dict(values)
        for name in ("distortion", "mount_rpy_deg", "offset_m"):
            if name in given:
                given[name] = tuple(float(v) for v in given[name])
        return cls(**given)

    # ---------------------------------------------------------------- intrinsics
    @property
    def fx(self) -> float:
        if self.fx_px is not None:
            return float(self.fx_px)
        return (self.width_px / 2.0) / math.tan(math.radians(self.hfov_deg) / 2.0)

    @property
    def fy(self) -> float:
        return float(self.fy_px) if self.fy_px is not None else self.fx

    @property
    def cx(self) -> float:
        return float(self.cx_px) if self.cx_px is not None else self.width_px / 2.0

    @property
    def cy(self) -> float:
        return float(self.cy_px) if self.cy_px is not None else self.height_px / 2.0

    def camera_matrix(self) -> np.ndarray:
        """OpenCV's K (3x3)."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    def dist_coeffs(self) -> np.ndarray:
        """OpenCV's distortion vector (5 values, zeros when none)."""
        coeffs = np.zeros(5)
        coeffs[:len(self.distortion)] = self.distortion
        return coeffs

    # ---------------------------------------------------------------- extrinsics
    def mount_rotation(self) -> np.ndarray:
        """R (3x3): a camera-frame vector's head-frame coordinates are R @ v."""
        roll, pitch, yaw = self.mount_rpy_deg
        return base_to_world_rotation(MountConfig(yaw_deg=yaw, pitch_deg=pitch, roll_deg=roll))

    def pose_in_base(self, pan_deg: float, tilt_deg: float) -> tuple[np.ndarray, np.ndarray]:
        """(R, C): camera-frame vectors in the base frame are R @ v; C the camera centre (metres)."""
        head = head_rotation(pan_deg, tilt_deg)
        return head @ self.mount_rotation(), head @ np.asarray(self.offset_m, dtype=float)

    def project(self, points_base_m, pan_deg: float, tilt_deg: float) -> tuple[np.ndarray, np.ndarray]:
        """Pixels (N, 2) of base-frame points (N, 3) seen from the head at (pan, tilt), and a mask of
        those in front of the camera (the pixels of the others are meaningless)."""
        rotation, centre = self.pose_in_base(pan_deg, tilt_deg)
        optical = (np.atleast_2d(np.asarray(points_base_m, dtype=float)) - centre) @ rotation @ CAMERA_TO_OPTICAL.T
        in_front = optical[:, 2] > 1e-9
        z = np.where(in_front, optical[:, 2], 1.0)
        return self.distort_normalised(optical[:, 0] / z, optical[:, 1] / z), in_front

    def distort_normalised(self, x, y) -> np.ndarray:
        """OpenCV's distortion and intrinsics applied to normalised image coordinates: pixels (N, 2)."""
        k1, k2, p1, p2, k3 = self.dist_coeffs()
        r2 = x * x + y * y
        radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
        xd = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x)
        yd = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y
        return np.stack([self.fx * xd + self.cx, self.fy * yd + self.cy], axis=-1)


def head_rotation(pan_deg: float, tilt_deg: float) -> np.ndarray:
    """Rz(pan) Ry(-tilt): head-frame vectors in the base frame (the geometry notes' convention)."""
    p, t = math.radians(pan_deg), math.radians(tilt_deg)
    cz, sz, ct, st = math.cos(p), math.sin(p), math.cos(t), math.sin(t)
    rz = np.array([[cz, -sz, 0.0], [sz, cz, 0.0], [0.0, 0.0, 1.0]])
    ry = np.array([[ct, 0.0, -st], [0.0, 1.0, 0.0], [st, 0.0, ct]])
    return rz @ ry

