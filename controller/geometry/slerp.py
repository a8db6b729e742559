"""Spherical linear interpolation of unit quaternions (the seed's formula), vectorised over `u`.

    slerp(q1, q2, u) = q1 sin((1-u) th) / sin th + q2 sin(u th) / sin th,   th = acos(q1 . q2)

taken the short way (q2 negated when q1 . q2 < 0), normalised, and replaced by normalised linear
interpolation when th is so small that sin th would lose precision (no division by sin 0, no NaN
for identical or sign-flipped inputs). Equal steps in `u` give equal rotation angles between
consecutive samples: constant angular velocity.
"""
from __future__ import annotations

import math

import numpy as np

from .quaternion import _EPS_NORM, normalize

NLERP_BELOW_RAD = 1e-6   # below this half-angle nlerp equals slerp to ~1e-18


def slerp(q1, q2, u) -> np.ndarray:
    """Orientations (..., 4) between unit quaternions q1 (u = 0) and q2 (u = 1).

    `u` may be a scalar or an array of fractions (any shape; values outside 0..1 extrapolate along
    the same great circle). The result at u = 1 is q2 (or -q2, the same rotation, when the short
    way needed the sign flip).
    """
    pair = _unit_pair(q1, q2)
    if pair is not None:
        return _slerp_pair(*pair, np.asarray(u, dtype=float))
    q1 = normalize(q1)
    q2 = normalize(q2)
    u = np.asarray(u, dtype=float)
    if q1.ndim == 1 and q2.ndim == 1:
        return _slerp_pair(q1.tolist(), q2.tolist(), u)
    cos_theta = np.sum(q1 * q2, axis=-1)
    sign = np.where(cos_theta < 0.0, -1.0, 1.0)
    q2 = q2 * sign[..., None]
    cos_theta = np.minimum(np.abs(cos_theta), 1.0)
    theta = np.arccos(cos_theta)
    # broadcast the interpolation fraction against the quaternion batch
    u_b = u[..., None]
    theta_b = np.asarray(theta)[..., None]
    small = theta_b < NLERP_BELOW_RAD
    sin_theta = np.where(small, 1.0, np.sin(theta_b))
    w1 = np.where(small, 1.0 - u_b, np.sin((1.0 - u_b) * theta_b) / sin_theta)
    w2 = np.where(small, u_b, np.sin(u_b * theta_b) / sin_theta)
    out = w1 * q1 + w2 * q2
    return out / np.linalg.norm(out, axis=-1, keepdims=True)


def _unit_pair(q1, q2) -> tuple[list[float], list[float]] | None:
    """Two single finite non-zero quaternions normalised as float lists; None for anything else
    (batches, bad input: `normalize` deals with those and names the problem)."""
    if not (isinstance(q1, np.ndarray) and isinstance(q2, np.ndarray) and q1.shape == q2.shape == (4,)):
        return None
    out = []
    for q in (q1.tolist(), q2.tolist()):
        norm = math.sqrt(sum(c * c for c in q))
        if not (math.isfinite(norm) and norm >= _EPS_NORM):
            return None
        out.append([c / norm for c in q])
    return out[0], out[1]


def _slerp_pair(q1: list[float], q2: list[float], u: np.ndarray) -> np.ndarray:
    """One pair, many fractions: the weights are 1-D, the angle a scalar (the planner's hot path)."""
    if u.ndim == 0:
        return _slerp_pair(q1, q2, u[None])[0]
    cos_theta = sum(a * b for a, b in zip(q1, q2))
    if cos_theta < 0.0:
        q2, cos_theta = [-b for b in q2], -cos_theta
    theta = math.acos(min(cos_theta, 1.0))
    if theta < NLERP_BELOW_RAD:
        w1, w2 = 1.0 - u, u
    else:
        sin_theta = math.sin(theta)
        w1 = np.sin((1.0 - u) * theta) / sin_theta
        w2 = np.sin(u * theta) / sin_theta
    # component rows (4, ...) are contiguous, much faster than (..., 4) columns for long batches
    rows = np.empty((4,) + u.shape)
    for row, a, b in zip(rows, q1, q2):
        np.multiply(w1, a, out=row)
        row += w2 * b
    rows /= np.sqrt(np.einsum("i...,i...->...", rows, rows))
    return rows.T if rows.ndim == 2 else np.moveaxis(rows, 0, -1)
