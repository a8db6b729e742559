"""The target's direction and angular velocity in the base frame, from time-stamped detections.

A least-squares line through the last few directions (unit vectors, base frame) against their
capture times, in the tangent plane at the newest one by angle (the log map, where a great circle
is a straight line): v(t) ~ p + q (t - t_last). The fitted direction at the last capture is p mapped
back to the sphere, and the angular velocity is omega = d x q (a direction turning at omega moves at
d' = omega x d; the component of omega along d does not move it and is not observable). Why a fit rather than an
alpha-beta filter: the detections come at irregular times (dropped frames, a detector's own pace),
and a fit over their own time stamps needs no gains tuned to a frame rate; a constant angular
velocity is fitted without lag; noise averages down over the window. Memory is bounded: at most
MAX_DETECTIONS within WINDOW_S of the newest. Extrapolation turns the fitted direction about omega.
"""
from __future__ import annotations

import math
from collections import deque

import numpy as np

MAX_DETECTIONS = 12
WINDOW_S = 0.4          # older detections are dropped: a target that turns is followed within this
MIN_SPAN_S = 1e-3       # detections closer in time than this give no rate


class RateFit:
    """Time-stamped base-frame directions -> (direction at a time, angular velocity in rad/s)."""

    def __init__(self, max_detections: int = MAX_DETECTIONS, window_s: float = WINDOW_S):
        self._times_s: deque[float] = deque(maxlen=max_detections)
        self._directions: deque[np.ndarray] = deque(maxlen=max_detections)
        self.window_s = window_s
        self._fit: tuple[float, np.ndarray, np.ndarray] | None = None   # (t_last, direction, omega)

    def clear(self) -> None:
        self._times_s.clear()
        self._directions.clear()
        self._fit = None

    def add(self, t_s: float, direction) -> bool:
        """A detection captured at `t_s`; False (and ignored) when it is not newer than the last."""
        if self._times_s and t_s <= self._times_s[-1]:
            return False
        d = np.asarray(direction, dtype=float)
        self._times_s.append(t_s)
        self._directions.append(d / np.linalg.norm(d))
        while self._times_s[0] < t_s - self.window_s:
            self._times_s.popleft()
            self._directions.popleft()
        self._fit = self._refit()
        return True

    @property
    def omega_rps(self) -> np.ndarray:
        """The fitted angular velocity (rad/s, base frame); zero from a single detection."""
        return np.zeros(3) if self._fit is None else self._fit[2]

    @property
    def last_s(self) -> float | None:
        return None if self._fit is None else self._fit[0]

    def direction_at(self, t_s: float) -> np.ndarray | None:
        """The direction extrapolated (or interpolated) to `t_s` at the fitted angular velocity."""
        if self._fit is None:
            return None
        t_last, direction, omega = self._fit
        return rotate(direction, omega * (t_s - t_last))

    def _refit(self) -> tuple[float, np.ndarray, np.ndarray]:
        times = np.asarray(self._times_s) - self._times_s[-1]
        directions = np.asarray(self._directions)
        base = directions[-1]
        if len(times) < 2 or times[-1] - times[0] < MIN_SPAN_S:
            return self._times_s[-1], base, np.zeros(3)
        # in the tangent plane at the newest direction, by angle (the log map): a direction turning
        # at a constant rate along a great circle is a straight line there, fitted without bias
        design = np.column_stack([np.ones_like(times), times])
        (p, q), *_ = np.linalg.lstsq(design, log_map(base, directions), rcond=None)
        direction = rotate(base, np.cross(base, p))       # exp map: `base` turned by |p| towards p
        return self._times_s[-1], direction, np.cross(direction, q)


def log_map(base: np.ndarray, directions: np.ndarray) -> np.ndarray:
    """Tangent vectors at unit `base` (n, 3): towards each direction, as long as the angle to it (rad)."""
    cos = directions @ base
    across = directions - cos[:, None] * base
    sin = np.linalg.norm(across, axis=1)
    scale = np.where(sin > 1e-15, np.arctan2(sin, cos) / np.where(sin > 1e-15, sin, 1.0), 1.0)
    return across * scale[:, None]


def rotate(v: np.ndarray, rotvec: np.ndarray) -> np.ndarray:
    """`v` turned by the rotation vector `rotvec` (Rodrigues)."""
    angle = float(np.linalg.norm(rotvec))
    if angle < 1e-15:
        return v.copy()
    k = rotvec / angle
    return v * math.cos(angle) + np.cross(k, v) * math.sin(angle) + k * float(np.dot(k, v)) * (1 - math.cos(angle))
