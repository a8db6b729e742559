"""Vectorised unit-quaternion math: Hamilton product, scalar first `[w, x, y, z]`.

Every function takes arrays of shape (..., 4) (quaternions) or (..., 3) (vectors) and broadcasts
like numpy; a single quaternion is the special case. Angles are radians here; degrees live at the
user's edge. A rotation by `q` maps v to the vector part of q [0, v] q^-1; `q` and `-q` are the same
rotation. Composition: `multiply(q, p)` rotates by `p` first, then by `q`.

scipy's `Rotation` uses `[x, y, z, w]`; pantilt never does (tests convert at the boundary).
"""
from __future__ import annotations

import math

import numpy as np

from ..errors import InputValueError
from .boresight import boresight_of  # noqa: F401 - the one implementation is boresight.py's; kept here for old imports

IDENTITY = np.array([1.0, 0.0, 0.0, 0.0])
_EPS_NORM = 1e-12


def as_quat(q) -> np.ndarray:
    """`q` as a float array of shape (..., 4); InputValueError for any other shape."""
    array = np.asarray(q, dtype=float)
    if array.shape[-1:] != (4,):
        raise InputValueError(f"expected quaternions of shape (..., 4), got {array.shape}")
    return array


def normalize(q) -> np.ndarray:
    """Unit quaternions; InputValueError for zero-length, NaN or infinite input."""
    q = as_quat(q)
    if not np.all(np.isfinite(q)):
        raise InputValueError(f"quaternion must be finite, got {_show(q)}")
    norm = np.linalg.norm(q, axis=-1, keepdims=True)
    if np.any(norm < _EPS_NORM):
        raise InputValueError(f"quaternion must not be zero, got {_show(q)}")
    return q / norm


def conjugate(q) -> np.ndarray:
    """[w, -x, -y, -z]."""
    q = as_quat(q)
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def inverse(q) -> np.ndarray:
    """q^-1 = conj(q) / |q|^2 (equals the conjugate for unit quaternions)."""
    q = as_quat(q)
    norm2 = np.sum(q * q, axis=-1, keepdims=True)
    if np.any(norm2 < _EPS_NORM ** 2) or not np.all(np.isfinite(norm2)):
        raise InputValueError(f"quaternion has no inverse: {_show(q)}")
    return conjugate(q) / norm2


def multiply(q, p) -> np.ndarray:
    """Hamilton product q p (broadcasting)."""
    q, p = as_quat(q), as_quat(p)
    w1, x1, y1, z1 = np.moveaxis(q, -1, 0)
    w2, x2, y2, z2 = np.moveaxis(p, -1, 0)
    return np.stack([
        w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
        w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
        w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
        w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
    ], axis=-1)


def compose(*quats) -> np.ndarray:
    """q1 q2 ... qn: rotates by qn first, q1 last."""
    result = as_quat(quats[0])
    for q in quats[1:]:
        result = multiply(result, q)
    return result


def pure(v) -> np.ndarray:
    """The pure quaternion [0, v] of vectors v (..., 3)."""
    v = np.asarray(v, dtype=float)
    return np.concatenate([np.zeros(v.shape[:-1] + (1,)), v], axis=-1)


def rotate(q, v) -> np.ndarray:
    """Vectors v (..., 3) rotated by unit quaternions q: the vector part of q [0, v] q^-1.

    Computed in the expanded form v + 2w (u x v) + 2 u x (u x v) (u = vector part), which equals the
    sandwich product for unit q and costs a fraction of two Hamilton products.
    """
    q = as_quat(q)
    v = np.asarray(v, dtype=float)
    if q.shape == (4,) and v.shape == (3,):
        # one vector (a target's boresight): plain floats, np.cross costs ~20 us a call
        w, ux, uy, uz = q.tolist()
        vx, vy, vz = v.tolist()
        cx, cy, cz = uy * vz - uz * vy, uz * vx - ux * vz, ux * vy - uy * vx
        dx, dy, dz = uy * cz - uz * cy, uz * cx - ux * cz, ux * cy - uy * cx
        return np.array([vx + 2.0 * (w * cx + dx), vy + 2.0 * (w * cy + dy), vz + 2.0 * (w * cz + dz)])
    w = q[..., :1]
    u = q[..., 1:]
    uv = np.cross(u, v)
    return v + 2.0 * (w * uv + np.cross(u, uv))


def dot(q, p) -> np.ndarray:
    """Four-dimensional dot product (..., 4) x (..., 4) -> (...)."""
    return np.sum(as_quat(q) * as_quat(p), axis=-1)


def angle_between(q, p) -> np.ndarray:
    """Rotation angle (rad, 0..pi) taking orientation p to q; respects q == -q."""
    # 2 atan2(|vec(q p^-1)|, |w|) is accurate at small angles where 2 acos(|q.p|) is not
    rel = multiply(normalize(q), conjugate(normalize(p)))
    return 2.0 * np.arctan2(np.linalg.norm(rel[..., 1:], axis=-1), np.abs(rel[..., 0]))


def from_axis_angle(axis, angle_rad) -> np.ndarray:
    """Rotation by `angle_rad` about `axis` (..., 3); the axis is normalised, zero axis rejected."""
    axis = np.asarray(axis, dtype=float)
    norm = np.linalg.norm(axis, axis=-1, keepdims=True)
    if np.any(norm < _EPS_NORM) or not np.all(np.isfinite(axis)):
        raise InputValueError(f"rotation axis must be a finite non-zero vector, got {axis.tolist()}")
    half = 0.5 * np.asarray(angle_rad, dtype=float)[..., None]
    return np.concatenate([np.cos(half), np.sin(half) * axis / norm], axis=-1)


def rotated_about(q: np.ndarray, axis: np.ndarray, angle_rad: float) -> np.ndarray:
    """from_axis_angle(axis, angle_rad) * q for one quaternion (4,) and axis (3,), in plain floats
    (the planner's per-move call: a fraction of the array functions' overhead)."""
    half = 0.5 * angle_rad
    ax, ay, az = axis.tolist()
    k = math.sin(half) / math.sqrt(ax * ax + ay * ay + az * az)
    w1, x1, y1, z1 = math.cos(half), k * ax, k * ay, k * az
    w2, x2, y2, z2 = q.tolist()
    return np.array([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
                     w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                     w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
                     w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2])


def to_axis_angle(q) -> tuple[np.ndarray, np.ndarray]:
    """(unit axis (..., 3), angle (...) in 0..pi) of unit quaternions; axis x for the identity."""
    q = normalize(q)
    q = np.where(q[..., :1] < 0, -q, q)  # the short way: angle <= pi
    vec_norm = np.linalg.norm(q[..., 1:], axis=-1)
    angle = 2.0 * np.arctan2(vec_norm, q[..., 0])
    safe = vec_norm > 1e-15
    axis = np.where(safe[..., None], q[..., 1:] / np.where(safe, vec_norm, 1.0)[..., None],
                    np.array([1.0, 0.0, 0.0]))
    return axis, angle


def from_rotvec(rotvec) -> np.ndarray:
    """Quaternion of rotation vectors (axis * angle, rad), exact near zero."""
    rotvec = np.asarray(rotvec, dtype=float)
    angle = np.linalg.norm(rotvec, axis=-1, keepdims=True)
    half = 0.5 * angle
    # sin(a/2)/a, with its series near 0 (no 0/0)
    scale = np.where(angle > 1e-8, np.sin(half) / np.where(angle > 1e-8, angle, 1.0), 0.5 - angle ** 2 / 48)
    return np.concatenate([np.cos(half), scale * rotvec], axis=-1)


def to_matrix(q) -> np.ndarray:
    """Rotation matrices (..., 3, 3) of unit quaternions: R @ v == rotate(q, v)."""
    w, x, y, z = np.moveaxis(normalize(q), -1, 0)
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], axis=-1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], axis=-1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], axis=-1),
    ], axis=-2)


def from_matrix(matrix) -> np.ndarray:
    """Unit quaternions (w >= 0) of rotation matrices (..., 3, 3) (Shepperd's stable branch choice)."""
    m = np.asarray(matrix, dtype=float)
    if m.shape[-2:] != (3, 3):
        raise InputValueError(f"expected rotation matrices of shape (..., 3, 3), got {m.shape}")
    trace = m[..., 0, 0] + m[..., 1, 1] + m[..., 2, 2]
    # four candidate quaternions (times 4 * one component); pick the one with the largest divisor
    candidates = np.stack([
        np.stack([1 + trace, m[..., 2, 1] - m[..., 1, 2], m[..., 0, 2] - m[..., 2, 0],
                  m[..., 1, 0] - m[..., 0, 1]], axis=-1),
        np.stack([m[..., 2, 1] - m[..., 1, 2], 1 + 2 * m[..., 0, 0] - trace,
                  m[..., 0, 1] + m[..., 1, 0], m[..., 0, 2] + m[..., 2, 0]], axis=-1),
        np.stack([m[..., 0, 2] - m[..., 2, 0], m[..., 0, 1] + m[..., 1, 0],
                  1 + 2 * m[..., 1, 1] - trace, m[..., 1, 2] + m[..., 2, 1]], axis=-1),
        np.stack([m[..., 1, 0] - m[..., 0, 1], m[..., 0, 2] + m[..., 2, 0],
                  m[..., 1, 2] + m[..., 2, 1], 1 + 2 * m[..., 2, 2] - trace], axis=-1),
    ], axis=-2)
    pivots = np.stack([trace, m[..., 0, 0], m[..., 1, 1], m[..., 2, 2]], axis=-1)
    best = np.argmax(pivots, axis=-1)
    q = np.take_along_axis(candidates, best[..., None, None], axis=-2)[..., 0, :]
    q = normalize(q)
    return np.where(q[..., :1] < 0, -q, q)


def from_pan_tilt(pan_rad, tilt_rad) -> np.ndarray:
    """Head orientation Rz(pan) * Ry(-tilt) (tilt > 0 raises the boresight +x)."""
    pan = 0.5 * np.asarray(pan_rad, dtype=float)
    tilt = -0.5 * np.asarray(tilt_rad, dtype=float)
    cp, sp, ct, st = np.cos(pan), np.sin(pan), np.cos(tilt), np.sin(tilt)
    # [cp,0,0,sp] * [ct,0,st,0]
    return np.stack([cp * ct, -sp * st, cp * st, sp * ct], axis=-1)


def shortest_arc(u, v, fallback_axis=None) -> np.ndarray:
    """The smallest rotation taking unit vectors u to v (..., 3).

    For antiparallel u, v the axis is not unique: `fallback_axis` (perpendicular to u) is used,
    else a horizontal axis perpendicular to u (or y when u is vertical).
    """
    u = np.asarray(u, dtype=float)
    v = np.asarray(v, dtype=float)
    u, v = np.broadcast_arrays(u, v)
    # The half-way vector h: q = [u.h, u x h] (normalised) rotates u onto v by twice the angle
    # between u and h. Unlike [1 + u.v, u x v], it keeps its precision near antiparallel vectors,
    # where 1 + u.v cancels (u 1e-7 rad off -v was off by 1e-6 after the fallback axis).
    half = u + v
    half_norm = np.linalg.norm(half, axis=-1, keepdims=True)
    anti = half_norm[..., 0] < 1e-8   # below: h has no precise direction; -u is within 1e-8 of v
    h = half / np.where(half_norm > 0.0, half_norm, 1.0)
    q = np.concatenate([np.sum(u * h, axis=-1)[..., None], np.cross(u, h)], axis=-1)
    if np.any(anti):
        if fallback_axis is None:
            horizontal = np.cross(np.array([0.0, 0.0, 1.0]), u)
            small = np.linalg.norm(horizontal, axis=-1) < 1e-9
            fb = np.where(small[..., None], np.array([0.0, 1.0, 0.0]), horizontal)
        else:
            fb = np.broadcast_to(np.asarray(fallback_axis, dtype=float), u.shape)
        fb = fb / np.linalg.norm(fb, axis=-1, keepdims=True)
        q = np.where(anti[..., None], np.concatenate([np.zeros(anti.shape + (1,)), fb], axis=-1), q)
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def swing_twist(q, axis) -> tuple[np.ndarray, np.ndarray]:
    """Split q = swing * twist, twist a rotation about the body `axis` (unit, (3,)), swing the rest.

    Returns (swing, twist). The twist about the boresight is what a pan-tilt head cannot realise.
    """
    q = normalize(q)
    axis = np.asarray(axis, dtype=float)
    projection = np.sum(q[..., 1:] * axis, axis=-1, keepdims=True) * axis
    twist = np.concatenate([q[..., :1], projection], axis=-1)
    norm = np.linalg.norm(twist, axis=-1, keepdims=True)
    # a 180 deg swing leaves no twist information: take the identity twist
    twist = np.where(norm > 1e-12, twist / np.where(norm > 1e-12, norm, 1.0), IDENTITY)
    swing = multiply(q, conjugate(twist))
    return swing, twist


def _show(q: np.ndarray) -> str:
    flat = np.asarray(q).reshape(-1, 4)
    text = ", ".join(f"{x:g}" for x in flat[0]) if len(flat) else ""
    return f"[{text}]" + (f" (and {len(flat) - 1} more)" if len(flat) > 1 else "")
