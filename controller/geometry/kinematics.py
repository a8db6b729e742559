"""Pan-tilt kinematics: joint angles <-> head orientation and boresight.

Conventions (see the README): base frame x forward, y left, z up; head orientation
q = Rz(pan) * Ry(-tilt); boresight d = (cos t cos p, cos t sin p, sin t). The joint angles here,
in degrees, ARE these geometric pan and tilt. A joint's zero offset (`zero_offset_ticks`) and its
direction (`direction`) are applied in exactly one place, the driver's angle <-> ticks conversion;
nothing in the planner ever sees ticks.

One boresight has several joint solutions: (pan + 360 k, tilt) and the flipped
(pan + 180 + 360 k, 180 - tilt) (or -180 - tilt below the horizon), usable only when the tilt range
passes +-90 deg. At the zenith / nadir (tilt = +-90) pan is free.
"""
from __future__ import annotations

import math
from typing import Protocol

import numpy as np

from ..errors import TargetError
from ..settings.model import HeadConfig, JointConfig
from . import quaternion as quat
from .boresight import boresight, boresight_of  # noqa: F401 - kin.boresight: the planner's and tests' name

LIMIT_TOLERANCE_DEG = 1e-9
POLE_COS = 1e-12    # |cos tilt| below this: at the zenith / nadir, pan undefined



class JointLimits(Protocol):
    """The joints a plan must stay within: position, velocity and acceleration limits of each."""

    @property
    def pan(self) -> JointConfig: ...

    @property
    def tilt(self) -> JointConfig: ...

    @property
    def joints(self) -> tuple[JointConfig, JointConfig]: ...

    def where(self, key: str) -> str: ...


def forward(pan_deg, tilt_deg) -> np.ndarray:
    """Head orientation quaternions (..., 4) of joint angles (deg)."""
    if isinstance(pan_deg, (float, int)) and isinstance(tilt_deg, (float, int)):
        # one pose (the planner's start): plain floats, a fraction of the array call's overhead
        half_pan, half_tilt = math.radians(pan_deg) / 2.0, -math.radians(tilt_deg) / 2.0
        cp, sp, ct, st = math.cos(half_pan), math.sin(half_pan), math.cos(half_tilt), math.sin(half_tilt)
        return np.array([cp * ct, -sp * st, cp * st, sp * ct])
    return quat.from_pan_tilt(np.radians(pan_deg), np.radians(tilt_deg))


def principal_angles(direction) -> tuple[np.ndarray, np.ndarray]:
    """(pan in -180..180, tilt in -90..90) in degrees of direction vectors (..., 3) (any length > 0)."""
    d = np.asarray(direction, dtype=float)
    pan = np.degrees(np.arctan2(d[..., 1], d[..., 0]))
    tilt = np.degrees(np.arctan2(d[..., 2], np.hypot(d[..., 0], d[..., 1])))
    return pan, tilt


def dropped_roll_deg(q) -> float:
    """Roll (deg, 0..180) of orientation `q` about its boresight relative to the level (roll-free)
    orientation with the same boresight: what a pan-tilt head cannot realise."""
    q = quat.normalize(q)
    pan, tilt = principal_angles(boresight_of(q))
    level = forward(pan, tilt)
    return float(np.degrees(quat.angle_between(q, level)))


def limit_violation(joint: JointConfig, angle_deg: float) -> str | None:
    """The message naming the limit `angle_deg` breaks, or None when it is within the joint's range."""
    shown = f"{angle_deg:.1f}" if abs(angle_deg) < 1e6 else f"{angle_deg:.6g}"   # never 309 digits
    if angle_deg > joint.max_deg + LIMIT_TOLERANCE_DEG:
        return f"{joint.name} {shown} deg is above the {joint.name} limit {joint.max_deg:.1f} deg"
    if angle_deg < joint.min_deg - LIMIT_TOLERANCE_DEG:
        return f"{joint.name} {shown} deg is below the {joint.name} limit {joint.min_deg:.1f} deg"
    return None


def located_limit_violation(head: JointLimits, joint: JointConfig, angle_deg: float) -> str | None:
    """`limit_violation`, followed by the configuration's `file:line` of the limit broken."""
    problem = limit_violation(joint, angle_deg)
    if problem is None:
        return None
    where = head.where(f"joints.{joint.name}.{'max_deg' if angle_deg > joint.max_deg else 'min_deg'}")
    return problem + (f" ({where})" if where else "")


def check_joint_pose(head: JointLimits, pan_deg: float, tilt_deg: float, what: str = "target") -> None:
    """TargetError naming the limit when (pan, tilt) is outside the joint ranges (never wrapped)."""
    for joint, angle in ((head.pan, pan_deg), (head.tilt, tilt_deg)):
        problem = located_limit_violation(head, joint, angle)
        if problem:
            raise TargetError(f"{what} {problem}")


def can_flip(head: JointLimits) -> bool:
    """True when the tilt range passes beyond the zenith or the nadir."""
    return head.tilt.max_deg > 90.0 + LIMIT_TOLERANCE_DEG or head.tilt.min_deg < -90.0 - LIMIT_TOLERANCE_DEG


def solutions(head: JointLimits, direction) -> list[tuple[float, float]]:
    """Every joint pose within the limits whose boresight is `direction` (one vector)."""
    pan0, tilt0 = (float(a) for a in principal_angles(direction))
    branches = [(pan0, tilt0), (pan0 + 180.0, 180.0 - tilt0), (pan0 + 180.0, -180.0 - tilt0)]
    found = []
    for pan, tilt in branches:
        if not head.tilt.contains(tilt, LIMIT_TOLERANCE_DEG):
            continue
        k_lo = math.ceil((head.pan.min_deg - pan - 1e-9) / 360.0)
        k_hi = math.floor((head.pan.max_deg - pan + 1e-9) / 360.0)
        for k in range(k_lo, k_hi + 1):
            candidate = (pan + 360.0 * k, tilt)
            if head.pan.contains(candidate[0], 1e-6):
                found.append((min(max(candidate[0], head.pan.min_deg), head.pan.max_deg),
                              min(max(tilt, head.tilt.min_deg), head.tilt.max_deg)))
    return found


def nearest_solution(head: JointLimits, direction, from_pan_deg: float,
                     from_tilt_deg: float) -> tuple[float, float]:
    """The joint pose for `direction` nearest (max joint travel, then sum) to the given pose.

    Raises TargetError naming the limit when no pose within the limits points there.
    """
    found = solutions(head, direction)
    if not found:
        pan0, tilt0 = (float(a) for a in principal_angles(direction))
        problem = (located_limit_violation(head, head.tilt, tilt0) or located_limit_violation(head, head.pan, pan0)
                   or f"pan {pan0:.1f} deg / tilt {tilt0:.1f} deg is outside the joint limits")
        raise TargetError(f"target {problem}")
    return min(found, key=lambda p: (max(abs(p[0] - from_pan_deg), abs(p[1] - from_tilt_deg)),
                                     abs(p[0] - from_pan_deg) + abs(p[1] - from_tilt_deg)))


def unwrap_near(pan_deg: np.ndarray, reference_deg) -> np.ndarray:
    """`pan_deg` shifted by whole turns to lie within 180 deg of `reference_deg` (elementwise)."""
    pan_deg = np.asarray(pan_deg, dtype=float)
    return pan_deg + 360.0 * np.round((np.asarray(reference_deg) - pan_deg) / 360.0)


def flip(pan_deg, tilt_deg) -> tuple[np.ndarray, np.ndarray]:
    """The other joint solution of the same boresight: (pan + 180, +-180 - tilt)."""
    tilt_deg = np.asarray(tilt_deg, dtype=float)
    return np.asarray(pan_deg) + 180.0, np.where(tilt_deg >= 0, 180.0, -180.0) - tilt_deg


def inverse(q, head: HeadConfig, from_pan_deg: float, from_tilt_deg: float) -> tuple[np.ndarray, np.ndarray]:
    """Joint angles (deg) of a sequence of orientation samples (N, 4), continuous from the given pose.

    The boresight of each sample is kept, its roll dropped. The first sample takes the solution
    nearest the given pose within the limits (the flipped one when the tilt range allows and it is
    nearer); later samples stay on that branch, pan unwrapped sample to sample, so a path across
    pan = +-180 never makes a needless full turn. Samples at the zenith / nadir keep the pan of
    their neighbour. TargetError names the limit when the samples leave the joint ranges. (The
    planner does more: it also chooses flips and turns in place at pole crossings, see motion/poles.py.)
    """
    d = boresight_of(np.atleast_2d(q))
    pan, tilt = track(d, from_pan_deg)
    first_pan, first_tilt = nearest_solution(head, d[0], from_pan_deg, from_tilt_deg)
    if abs(first_tilt - tilt[0]) > 1e-6:     # the nearest first solution is the flipped one
        pan, tilt = flip(pan, tilt)
        tilt = np.degrees(np.unwrap(np.radians(tilt)))
    pan = pan + 360.0 * round((first_pan - pan[0]) / 360.0)
    for joint, angle in ((head.pan, pan), (head.tilt, tilt)):
        problem = limit_violation(joint, float(np.max(angle))) or limit_violation(joint, float(np.min(angle)))
        if problem:
            raise TargetError(f"orientation samples need {problem}")
    return pan, tilt


def track(direction: np.ndarray, from_pan_deg: float) -> tuple[np.ndarray, np.ndarray]:
    """Continuous (pan, tilt) in degrees along boresight samples (N, 3); see `inverse`."""
    direction = np.asarray(direction, dtype=float)
    x, y, z = direction[..., 0], direction[..., 1], direction[..., 2]
    horizontal = np.hypot(x, y)
    pan = np.atleast_1d(np.degrees(np.arctan2(y, x)))
    tilt = np.atleast_1d(np.degrees(np.arctan2(z, horizontal)))
    at_pole = np.atleast_1d(horizontal < POLE_COS)
    if at_pole.any():
        pan = pan.copy()
        defined = np.flatnonzero(~at_pole)
        if defined.size == 0:
            pan[:] = from_pan_deg
        else:
            # pole samples take the pan of the nearest defined sample (the one they arrive from / leave to)
            idx = np.searchsorted(defined, np.arange(pan.size))
            prev = defined[np.clip(idx - 1, 0, defined.size - 1)]
            nxt = defined[np.clip(idx, 0, defined.size - 1)]
            use = np.where(np.abs(prev - np.arange(pan.size)) <= np.abs(nxt - np.arange(pan.size)), prev, nxt)
            pan[at_pole] = pan[use[at_pole]]
    pan = unwrap_deg(pan)
    pan += 360.0 * round((from_pan_deg - pan[0]) / 360.0)
    return pan, tilt


def unwrap_deg(angle_deg: np.ndarray) -> np.ndarray:
    """np.unwrap in degrees (1-D): steps of more than 180 deg taken the short way round."""
    angle_deg = np.asarray(angle_deg, dtype=float)
    if angle_deg.shape[0] < 2 or float(np.abs(angle_deg[1:] - angle_deg[:-1]).max()) < 180.0 - 1e-9:
        return angle_deg.copy()     # nothing to unwrap (the common case, a fraction of the cost)
    return np.degrees(np.unwrap(np.radians(angle_deg)))
