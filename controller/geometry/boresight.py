"""The boresight: the head's +x axis in the base frame, and angles between boresights.

The one place for this maths (the planner, the kinematics, the sequence timeline and the CLI all
use it). Conventions (see the README): base frame x forward, y left, z up; the boresight of joint
angles (pan, tilt) is d = (cos t cos p, cos t sin p, sin t); the boresight of an orientation
q = [w, x, y, z] is q's rotation of (1, 0, 0).

Single vectors take a plain-float path: numpy's per-call overhead (np.cross ~20 us) is most of the
planner's time on a short move.
"""
from __future__ import annotations

import math

import numpy as np

from ..errors import InputValueError


def boresight(pan_deg, tilt_deg) -> np.ndarray:
    """Boresight unit vectors (..., 3) of joint angles (deg)."""
    if isinstance(pan_deg, (float, int)) and isinstance(tilt_deg, (float, int)):
        pan, tilt = math.radians(pan_deg), math.radians(tilt_deg)
        return np.array([math.cos(tilt) * math.cos(pan), math.cos(tilt) * math.sin(pan), math.sin(tilt)])
    pan = np.radians(np.asarray(pan_deg, dtype=float))
    tilt = np.radians(np.asarray(tilt_deg, dtype=float))
    return np.stack([np.cos(tilt) * np.cos(pan), np.cos(tilt) * np.sin(pan), np.sin(tilt)], axis=-1)


def boresight_of(q) -> np.ndarray:
    """Boresight (..., 3) of orientation quaternions q (..., 4), [w, x, y, z]: q's rotation of +x.

    The closed form of v + 2w (u x v) + 2 u x (u x v) for v = x; unit q gives a unit vector.
    """
    q = np.asarray(q, dtype=float)
    if q.shape[-1:] != (4,):
        raise InputValueError(f"expected quaternions of shape (..., 4), got {q.shape}")
    if q.shape == (4,):
        w, x, y, z = q.tolist()
        return np.array([1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y + w * z), 2.0 * (x * z - w * y)])
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    return np.stack([1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y + w * z), 2.0 * (x * z - w * y)], axis=-1)


def cross(a, b) -> np.ndarray:
    """a x b of two 3-vectors, in plain floats."""
    ax, ay, az = np.asarray(a, dtype=float).tolist()
    bx, by, bz = np.asarray(b, dtype=float).tolist()
    return np.array([ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx])


def norm(v) -> float:
    """Length of one 3-vector, in plain floats."""
    x, y, z = np.asarray(v, dtype=float).tolist()
    return math.sqrt(x * x + y * y + z * z)


def arc_deg(a, b):
    """Angle (deg, 0..180) between directions a and b (..., 3), any lengths > 0.

    atan2(|a x b|, a . b): precise at small and near-180 deg angles, where acos(a . b) is not.
    One pair of vectors gives a float, arrays give an array.
    """
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    if a.shape == (3,) and b.shape == (3,):
        return math.degrees(math.atan2(norm(cross(a, b)), float(sum(p * q for p, q in zip(a.tolist(), b.tolist())))))
    return np.degrees(np.arctan2(np.linalg.norm(np.cross(a, b), axis=-1), np.einsum("...i,...i->...", a, b)))
