"""What a move can aim at. Angles in degrees; points in metres in the base frame (x fwd, y left, z up).

- JointTarget: joint angles, taken literally (never wrapped; outside the limits is an error).
- QuatTarget: a head orientation [w, x, y, z]; its roll about the boresight is dropped.
- LookAtTarget: a point the boresight should pass through; only its `direction` matters (computed
  scaled by the largest component, so 1e155 or 1e-200 m neither overflows nor underflows).
- RelativeTarget: joint-angle offsets from where the move starts.

And how a move gets there (its path kind, PATH_KINDS): GREAT_CIRCLE, the boresight along the great
circle at a constant angular speed (the default), or JOINT, a straight line in joint space (pan and
tilt move together and arrive together; `speed` is then the faster joint's speed).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Union

import numpy as np

from ..errors import InputValueError
from ..geometry.boresight import boresight, boresight_of
from ..settings.numbers import check_finite

GREAT_CIRCLE = "great-circle"
JOINT = "joint"
PATH_KINDS = (GREAT_CIRCLE, JOINT)
QUAT_NORM_TOLERANCE = 0.01     # |norm - 1| accepted (then normalised): 4-digit hand-typed quaternions


def check_path_kind(value) -> str:
    """`value` if it is one of PATH_KINDS, else InputValueError naming the accepted ones."""
    if value not in PATH_KINDS:
        raise InputValueError(f"path must be {' or '.join(PATH_KINDS)}, got {value!r}")
    return value


@dataclass(frozen=True)
class JointTarget:
    pan_deg: float
    tilt_deg: float

    def __post_init__(self):
        object.__setattr__(self, "pan_deg", check_finite("pan", self.pan_deg))
        object.__setattr__(self, "tilt_deg", check_finite("tilt", self.tilt_deg))


@dataclass(frozen=True)
class QuatTarget:
    wxyz: tuple[float, float, float, float]

    def __post_init__(self):
        values = tuple(self.wxyz)
        if len(values) != 4:
            raise InputValueError(f"a quaternion needs 4 numbers W X Y Z, got {len(values)}")
        values = tuple(check_finite("quaternion component", v) for v in values)
        norm = math.sqrt(sum(v * v for v in values))
        if norm < 1e-12:
            raise InputValueError("quaternion must not be zero")
        object.__setattr__(self, "wxyz", tuple(v / norm for v in values))


@dataclass(frozen=True)
class LookAtTarget:
    xyz_m: tuple[float, float, float]

    def __post_init__(self):
        values = tuple(self.xyz_m)
        if len(values) != 3:
            raise InputValueError(f"a look-at point needs 3 numbers X Y Z, got {len(values)}")
        values = tuple(check_finite("look-at coordinate", v) for v in values)
        if not any(values):
            raise InputValueError("look-at point must not be the head's origin (0, 0, 0)")
        object.__setattr__(self, "xyz_m", values)

    @property
    def direction(self) -> tuple[float, float, float]:
        """The unit vector from the head towards the point. Scaled by the largest component before
        squaring: (1e155)^2 overflows to inf and (1e-200)^2 underflows to 0."""
        largest = max(abs(v) for v in self.xyz_m)
        x, y, z = (v / largest for v in self.xyz_m)
        norm = math.sqrt(x * x + y * y + z * z)
        return x / norm, y / norm, z / norm


@dataclass(frozen=True)
class RelativeTarget:
    dpan_deg: float = 0.0
    dtilt_deg: float = 0.0

    def __post_init__(self):
        object.__setattr__(self, "dpan_deg", check_finite("pan offset", self.dpan_deg))
        object.__setattr__(self, "dtilt_deg", check_finite("tilt offset", self.dtilt_deg))


Target = Union[JointTarget, QuatTarget, LookAtTarget, RelativeTarget]


def target_boresight(target: JointTarget | QuatTarget | LookAtTarget) -> np.ndarray:
    """The boresight unit vector a target points along (a relative target needs a start: resolve it
    to a JointTarget first)."""
    if isinstance(target, JointTarget):
        return boresight(target.pan_deg, target.tilt_deg)
    if isinstance(target, QuatTarget):
        return boresight_of(np.array(target.wxyz))
    if isinstance(target, LookAtTarget):
        return np.array(target.direction, dtype=float)
    raise InputValueError(f"unknown target {target!r}")
