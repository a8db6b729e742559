"""A head's mount in a shared world frame: world points to the head's base frame and back.

The base frame is the head's own (x forward, y left, z up, metres; what `look_at` takes). A mount
(`settings.model.MountConfig`) places it in the world: the base origin at `position_m`, turned by
intrinsic z-y'-x'' angles, right-handed: `yaw_deg` about z (turns the forward axis left), then
`pitch_deg` about the new y (tips it down), then `roll_deg` about the new x (lifts the left side).
So a base-frame vector v is R v in the world, R = Rz(yaw) Ry(pitch) Rx(roll).
"""
from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from ..settings.model import MountConfig


def base_to_world_rotation(mount: MountConfig) -> np.ndarray:
    """R (3x3): a base-frame vector's world coordinates are R @ v."""
    yaw, pitch, roll = (math.radians(a) for a in (mount.yaw_deg, mount.pitch_deg, mount.roll_deg))
    cz, sz = math.cos(yaw), math.sin(yaw)
    cy, sy = math.cos(pitch), math.sin(pitch)
    cx, sx = math.cos(roll), math.sin(roll)
    rz = np.array([[cz, -sz, 0.0], [sz, cz, 0.0], [0.0, 0.0, 1.0]])
    ry = np.array([[cy, 0.0, sy], [0.0, 1.0, 0.0], [-sy, 0.0, cy]])
    rx = np.array([[1.0, 0.0, 0.0], [0.0, cx, -sx], [0.0, sx, cx]])
    return rz @ ry @ rx


def world_to_base(mount: MountConfig, point_m: Sequence[float]) -> tuple[float, float, float]:
    """A world point (x, y, z metres) in the head's base frame."""
    offset = np.asarray(point_m, dtype=float) - np.asarray(mount.position_m, dtype=float)
    x, y, z = base_to_world_rotation(mount).T @ offset
    return float(x), float(y), float(z)


def base_to_world(mount: MountConfig, point_m: Sequence[float]) -> tuple[float, float, float]:
    """A base-frame point in the world frame (the inverse of `world_to_base`)."""
    x, y, z = base_to_world_rotation(mount) @ np.asarray(point_m, dtype=float) + np.asarray(mount.position_m)
    return float(x), float(y), float(z)
