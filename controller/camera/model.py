"""Pixels <-> directions in the head's base frame, through the camera model and the kinematics.

Frames (see docs/camera.md):
- camera frame: OpenCV's, x right, y down, z forward along the optical axis; pixels (u right,
  v down) by the pinhole model with OpenCV's distortion (k1 k2 p1 p2 k3), exactly as
  `cv2.projectPoints` makes them;
- head frame: x forward (the boresight), y left, z up; with `mount_rpy_deg` all zero the optical
  axis is the boresight and the picture is upright: camera x = -head y, camera y = -head z;
  `mount_rpy_deg` (roll, pitch, yaw) turns the camera in the head frame as `mount:` turns the
  base in the world (R = Rz(yaw) Ry(pitch) Rx(roll): yaw left, pitch down, roll lifts the left);
- base frame: x forward, y left, z up; the head frame turned by q = Rz(pan) Ry(-tilt)
  (geometry/kinematics.py). The camera's centre is `offset_m` (head frame) from the origin.

A `distance_m` is the target's distance from the base origin (where the axes meet); without one a
target is far away (parallax ignored). Pure functions of numpy arrays; no OpenCV needed.
"""
from __future__ import annotations

import math

import numpy as np

from ..geometry import kinematics as kin
from ..geometry import quaternion as quat
from ..geometry.mount import base_to_world_rotation
from ..settings.camera_config import CameraConfig
from ..settings.model import MountConfig

# Columns: the camera's x (right), y (down), z (forward) axes in the head frame (x fwd, y left, z up).
CAMERA_AXES_IN_HEAD = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
UNDISTORT_ITERATIONS = 30
UNDISTORT_TOLERANCE = 1e-12    # normalised image units (~1e-9 px)
AIM_ITERATIONS = 8             # parallax: the camera's centre moves with the pose it is solved for


def camera_to_head(camera: CameraConfig) -> np.ndarray:
    """R (3x3): a camera-frame vector's head-frame coordinates are R @ v."""
    roll, pitch, yaw = camera.mount_rpy_deg
    mount = base_to_world_rotation(MountConfig(yaw_deg=yaw, pitch_deg=pitch, roll_deg=roll))
    return mount @ CAMERA_AXES_IN_HEAD


def head_to_base(pan_deg: float, tilt_deg: float) -> np.ndarray:
    """R (3x3) of the head pose: a head-frame vector's base-frame coordinates are R @ v."""
    return quat.to_matrix(kin.forward(float(pan_deg), float(tilt_deg)))


def camera_centre(camera: CameraConfig, pan_deg: float, tilt_deg: float) -> np.ndarray:
    """Where the camera's centre is in the base frame (m) at the head pose."""
    return head_to_base(pan_deg, tilt_deg) @ np.asarray(camera.offset_m, dtype=float)


# ----------------------------------------------------------------------------- the lens


def distort(camera: CameraConfig, xy) -> np.ndarray:
    """Normalised image points (..., 2) (x/z, y/z of a ray) -> distorted ones, OpenCV's model."""
    x, y = np.moveaxis(np.asarray(xy, dtype=float), -1, 0)
    k1, k2, p1, p2, k3 = camera.distortion
    r2 = x * x + y * y
    radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
    return np.stack([x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x),
                     y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y], axis=-1)


def undistort(camera: CameraConfig, xy_distorted) -> np.ndarray:
    """The inverse of `distort`: Newton's method from the distorted point (which converges on any
    distortion the configuration accepts: settings refuses one that folds the picture)."""
    target = np.asarray(xy_distorted, dtype=float)
    if not any(camera.distortion):
        return target.copy()
    k1, k2, p1, p2, k3 = camera.distortion
    xy = target.copy()
    for _ in range(UNDISTORT_ITERATIONS):
        x, y = xy[..., 0], xy[..., 1]
        r2 = x * x + y * y
        radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
        d_radial = k1 + r2 * (2.0 * k2 + 3.0 * k3 * r2)     # d radial / d r2
        residual = distort(camera, xy) - target
        a = radial + 2.0 * x * x * d_radial + 2.0 * p1 * y + 6.0 * p2 * x
        b = 2.0 * x * y * d_radial + 2.0 * p1 * x + 2.0 * p2 * y
        d = radial + 2.0 * y * y * d_radial + 6.0 * p1 * y + 2.0 * p2 * x
        det = a * d - b * b
        step_x = (d * residual[..., 0] - b * residual[..., 1]) / det
        step_y = (a * residual[..., 1] - b * residual[..., 0]) / det
        xy = xy - np.stack([step_x, step_y], axis=-1)
        if np.all(np.abs(residual) < UNDISTORT_TOLERANCE):
            break
    return xy


def pixel_to_ray(camera: CameraConfig, uv) -> np.ndarray:
    """Pixels (..., 2) -> unit rays (..., 3) in the camera frame, undistorted."""
    uv = np.asarray(uv, dtype=float)
    distorted = np.stack([(uv[..., 0] - camera.cx_px) / camera.fx_px,
                          (uv[..., 1] - camera.cy_px) / camera.fy_px], axis=-1)
    x, y = np.moveaxis(undistort(camera, distorted), -1, 0)
    ray = np.stack([x, y, np.ones_like(x)], axis=-1)
    return ray / np.linalg.norm(ray, axis=-1, keepdims=True)


def ray_to_pixel(camera: CameraConfig, ray) -> np.ndarray:
    """Camera-frame rays (..., 3) -> pixels (..., 2), distorted; NaN for a ray not in front."""
    ray = np.asarray(ray, dtype=float)
    z = ray[..., 2]
    in_front = z > 1e-12
    safe_z = np.where(in_front, z, 1.0)
    xy = distort(camera, np.stack([ray[..., 0] / safe_z, ray[..., 1] / safe_z], axis=-1))
    uv = np.stack([camera.fx_px * xy[..., 0] + camera.cx_px, camera.fy_px * xy[..., 1] + camera.cy_px], axis=-1)
    return np.where(in_front[..., None], uv, np.nan)


# ----------------------------------------------------------------------------- the base frame


def pixel_to_direction(camera: CameraConfig, pan_deg: float, tilt_deg: float, u_px: float, v_px: float,
                       distance_m: float | None = None) -> np.ndarray:
    """The unit direction (base frame) from the base origin to what pixel (u, v) shows in a picture
    taken at the head pose (pan, tilt); at `distance_m` from the origin (parallax of `offset_m`),
    else far away."""
    rotation = head_to_base(pan_deg, tilt_deg) @ camera_to_head(camera)
    ray = rotation @ pixel_to_ray(camera, (u_px, v_px))
    if distance_m is None:
        return ray
    centre = camera_centre(camera, pan_deg, tilt_deg)
    along = float(np.dot(centre, ray))
    # |centre + s ray| = distance_m, s > 0 (the camera is inside the sphere when distance > |offset|)
    s = -along + math.sqrt(max(along * along - float(np.dot(centre, centre)) + distance_m * distance_m, 0.0))
    point = centre + s * ray
    return point / np.linalg.norm(point)


def direction_to_pixel(camera: CameraConfig, pan_deg: float, tilt_deg: float, direction,
                       distance_m: float | None = None) -> np.ndarray:
    """The pixel (u, v) where a camera at head pose (pan, tilt) sees the base-frame `direction`
    (at `distance_m` from the origin, else far away); NaN when it is behind the camera."""
    d = np.asarray(direction, dtype=float)
    d = d / np.linalg.norm(d)
    base_to_camera = (head_to_base(pan_deg, tilt_deg) @ camera_to_head(camera)).T
    seen = d if distance_m is None else distance_m * d - camera_centre(camera, pan_deg, tilt_deg)
    return ray_to_pixel(camera, base_to_camera @ seen)


def aim_pose(camera: CameraConfig, direction, distance_m: float | None = None) -> tuple[float, float]:
    """(pan_deg, tilt_deg), tilt within +-90 + the misalignment, that puts the target (base-frame
    `direction`, at `distance_m` or far) on the optical axis: the picture's principal point."""
    d = np.asarray(direction, dtype=float)
    d = d / np.linalg.norm(d)
    axis = camera_to_head(camera)[:, 2]      # the optical axis in the head frame
    pose = _aim_axis(axis, d)
    if distance_m is None or not any(camera.offset_m):
        return pose
    point = distance_m * d
    for _ in range(AIM_ITERATIONS):
        seen = point - camera_centre(camera, *pose)
        pose = _aim_axis(axis, seen / np.linalg.norm(seen))
    return pose


def _aim_axis(axis: np.ndarray, d: np.ndarray) -> tuple[float, float]:
    """The pose whose R(pan, tilt) @ axis = d: the tilt (about the head's y) sets the elevation,
    then the pan (about z) the azimuth. An elevation the tilted axis cannot reach is clamped."""
    ax, ay, az = axis
    reach = math.hypot(ax, az)
    elevation = math.asin(max(-1.0, min(1.0, float(d[2]) / reach)))
    tilt = elevation - math.atan2(az, ax)
    # R_y(-tilt) @ axis: the axis after the tilt, then turned about z by the pan
    wx, wy = ax * math.cos(tilt) - az * math.sin(tilt), ay
    pan = math.atan2(float(d[1]), float(d[0])) - math.atan2(wy, wx)
    pan_deg = (math.degrees(pan) + 180.0) % 360.0 - 180.0
    return pan_deg, math.degrees(tilt)
