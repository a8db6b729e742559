"""Paths: the knots (boresight arc s, pan, tilt) a move passes through, before any timing.

Two kinds: the great-circle arc of the boresight (q(s) = slerp(q1, q2', s / angle), its exact joint
angles in closed form) and the straight line in joint space (q = forward(pan, tilt)). Which way a
great circle passes the poles is poles.py's; which path a move takes is planner.py's.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..geometry import kinematics as kin
from ..geometry.boresight import boresight, cross, norm
from ..geometry.slerp import slerp
from .limits import JointLimits, within_position_limits

POLE_CROSSING_DEG = 1e-6       # a great circle this close to a pole goes through it
END_MATCH_DEG = 1e-6           # a tracked path ends at the requested joint pose within this
KNOT_STEP_DEG = 0.25           # boresight spacing of the path knots away from the poles
_TAN_PHI = np.tan(np.radians(np.arange(-89.0, 89.5, 1.0)))   # knot clusters near a pole (see knots)
_TAN_1_DEG = np.tan(np.radians(1.0))


@dataclass
class Path:
    """A geometric path. Great-circle kind: q(s) = slerp(q1, q2', s / angle); joint kind: forward(pan, tilt)."""

    s_deg: np.ndarray          # (M,) boresight arc along the path, non-decreasing
    pan_deg: np.ndarray        # (M,)
    tilt_deg: np.ndarray       # (M,)
    flipped: np.ndarray        # (M,) bool: knot on the flipped branch
    angle_deg: float           # total boresight arc
    q1: np.ndarray | None = None   # great-circle kind only
    q2: np.ndarray | None = None
    d1: np.ndarray | None = None   # boresight d(s) = cos s d1 + sin s e (great-circle kind)
    e: np.ndarray | None = None
    in_place: bool = False     # has a segment where joints move and the boresight does not
    route: str = ""            # Plan.route
    joint_speed: bool = False  # path_kind "joint": speed and accel are the faster joint's

    @property
    def great_circle(self) -> bool:
        return self.q1 is not None

    def quats_at(self, s_deg: np.ndarray, pan_deg: np.ndarray, tilt_deg: np.ndarray) -> np.ndarray:
        if self.great_circle:
            u = s_deg / self.angle_deg if self.angle_deg > 0 else np.zeros_like(s_deg)
            q = slerp(self.q1, self.q2, u)
            q[-1] = self.q2
            return q
        return kin.forward(pan_deg, tilt_deg)

    def within_limits(self, head: JointLimits) -> bool:
        return within_position_limits(head, self.pan_deg, self.tilt_deg)

    def joint_travel(self) -> float:
        return float(np.sum(np.abs(np.diff(self.pan_deg))) + np.sum(np.abs(np.diff(self.tilt_deg))))

    def joints_at(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Exact joint angles of the boresight at arc values `s` (no in-place segments)."""
        if not self.great_circle:
            pan = np.interp(s, self.s_deg, self.pan_deg)
            tilt = np.interp(s, self.s_deg, self.tilt_deg)
            pan[-1], tilt[-1] = self.pan_deg[-1], self.tilt_deg[-1]
            return pan, tilt
        # the boresight of slerp(q1, q2', s / angle), in closed form (the great circle)
        assert self.d1 is not None and self.e is not None, "a great-circle path carries its circle"
        s_rad = np.radians(s)
        cos_s, sin_s = np.cos(s_rad), np.sin(s_rad)
        dx, dy, dz = (cos_s * a + sin_s * b for a, b in zip(self.d1.tolist(), self.e.tolist()))
        pan = np.degrees(np.arctan2(dy, dx))
        tilt = np.degrees(np.arctan2(dz, np.hypot(dx, dy)))
        if self.flipped.any():
            index = np.clip(np.searchsorted(self.s_deg, s), 0, self.s_deg.shape[0] - 1)
            flipped = self.flipped[index]
            fp, ft = kin.flip(pan, tilt)
            pan = np.where(flipped, fp, pan)
            tilt = np.where(flipped, ft, tilt)
        reference = np.interp(s, self.s_deg, self.pan_deg)
        pan += 360.0 * np.round((reference - pan) / 360.0)    # kin.unwrap_near
        # exactly on a pole the pan is undefined: take the path's
        if float(np.abs(tilt).max()) > 90.0 - 1e-9:
            pole = np.abs(np.abs(tilt) - 90.0) < 1e-9
            pan = np.where(pole, reference, pan)
        pan[0], tilt[0] = self.pan_deg[0], self.tilt_deg[0]
        pan[-1], tilt[-1] = self.pan_deg[-1], self.tilt_deg[-1]
        return pan, tilt


def standing_path(pan_deg: float, tilt_deg: float, q: np.ndarray) -> Path:
    """A zero-length path: one knot at (pan_deg, tilt_deg), orientation `q`."""
    return Path(np.zeros(1), np.array([pan_deg]), np.array([tilt_deg]), np.zeros(1, bool), 0.0, q, q)


def joint_line(from_pan: float, from_tilt: float, end_pose) -> Path:
    """Straight line in joint space (the boresight leaves the great circle)."""
    dp, dt = end_pose[0] - from_pan, end_pose[1] - from_tilt
    n = max(8, int(math.ceil(max(abs(dp), abs(dt)) / KNOT_STEP_DEG)))
    u = np.linspace(0.0, 1.0, n + 1)
    pan = from_pan + u * dp
    tilt = from_tilt + u * dt
    pan[-1], tilt[-1] = end_pose
    d = boresight(pan, tilt)
    steps = np.degrees(np.arccos(np.clip(np.sum(d[1:] * d[:-1], axis=1), -1.0, 1.0)))
    s = np.concatenate([[0.0], np.cumsum(steps)])
    return Path(s, pan, tilt, np.zeros(n + 1, bool), float(s[-1]),
                in_place=turns_in_place(steps, pan, 1e-9, strict=True))


def turns_in_place(ds: np.ndarray, pan: np.ndarray, tol: float, strict: bool = False) -> bool:
    """True when some knot step moves pan (> 1e-9 deg) but not the boresight (ds <= tol, < tol if strict)."""
    still = ds < tol if strict else ds <= tol
    return bool(still.any() and (still & (np.abs(pan[1:] - pan[:-1]) > 1e-9)).any())


def short_arc(d1: np.ndarray, d1_cross_d2: np.ndarray, angle_deg: float) -> tuple[list[np.ndarray], float]:
    """(candidate rotation axes, arc angle) of the short arc from d1 to d2; for antipodal
    directions every great circle through d1 is as short: the pan-like one, then over the top."""
    length = norm(d1_cross_d2)
    if length > 1e-9 and angle_deg < 180.0 - 1e-7:
        return [d1_cross_d2 / length], angle_deg
    z = np.array([0.0, 0.0, 1.0])
    horizontal = cross(z, d1)
    if norm(horizontal) < 1e-9:
        axes = [np.array([0.0, 1.0, 0.0]), np.array([1.0, 0.0, 0.0])]
    else:
        over = horizontal / norm(horizontal)
        panlike = z - np.dot(z, d1) * d1
        panlike /= np.linalg.norm(panlike)
        axes = [panlike, over]
    axes = [a for axis in axes for a in (axis, -axis)]
    return axes, 180.0


def knots(d1: np.ndarray, e: np.ndarray, arc_deg: float) -> tuple[np.ndarray, list[float]]:
    """Boresight arc values along d(s) = cos s d1 + sin s e: uniform, denser near the poles where
    pan turns fast; and the arc values where the circle goes through a pole."""
    n = max(8, int(math.ceil(arc_deg / KNOT_STEP_DEG)))
    parts = [_linspace(arc_deg, n)]
    crossings = []
    # elevation along the circle: z(s) = R cos(s - s_top)
    radius = math.hypot(d1[2], e[2])
    if radius > 0:
        s_top = math.degrees(math.atan2(e[2], d1[2]))
        miss_deg = _pole_miss_deg(d1, e)
        for s_pole in (s_top, s_top + 180.0, s_top - 180.0, s_top + 360.0):
            if not (-1e-9 <= s_pole <= arc_deg + 1e-9):
                continue
            s_pole = min(max(s_pole, 0.0), arc_deg)
            if miss_deg < POLE_CROSSING_DEG:
                crossings.append(s_pole)
                parts.append(np.array([s_pole]))
                cluster = s_pole + np.degrees(np.arctan(_TAN_1_DEG * _TAN_PHI))
            else:
                # pan = s_pole + atan(tan(x)/sin(miss)) locally: 1 deg of pan between knots
                cluster = s_pole + np.degrees(np.arctan(math.tan(math.radians(min(miss_deg, 45.0))) * _TAN_PHI))
            parts.append(cluster[(cluster > 0) & (cluster < arc_deg)])
    if len(parts) == 1:
        s = parts[0]
    else:   # np.unique, without its overhead
        s = np.concatenate(parts)
        s.sort()
        s = s[np.concatenate(([True], s[1:] != s[:-1]))]
    return s, sorted(set(crossings))


def _pole_miss_deg(d1: np.ndarray, e: np.ndarray) -> float:
    """The circle's closest approach to the poles: asin |n_z|, n = d1 x e its normal (acos(radius)
    is the same angle but rounding leaves it ~1e-6 deg off near 0, where the pole test is made)."""
    (x1, y1, _), (xe, ye, _) = d1.tolist(), e.tolist()
    return math.degrees(math.asin(min(1.0, abs(x1 * ye - y1 * xe))))


def _linspace(stop: float, n: int) -> np.ndarray:
    """np.linspace(0, stop, n + 1), the same values, without its overhead."""
    values = np.arange(n + 1) * (stop / n)
    values[-1] = stop
    return values
