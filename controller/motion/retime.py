"""Time-optimal retiming of a great-circle path under every joint velocity / acceleration limit.

Used where the nominal profile of the boresight would break a joint limit (a path near or through
a pole, where pan swings round quickly) and for paths that turn pan in place on a pole. The path is
cut into pieces at its turns in place (corners in joint space, where the joints must be at rest);
each piece is timed from rest to rest by path_profiles.LimitedProfile on its exact geometry, and the
samples are the exact path at the profile's lam(t), not an interpolation of knots: the joint
trajectory is continuous in velocity with bounded acceleration, so its finite differences meet the
limits at any control rate, and the duration is the same at any control rate.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from ..errors import TargetError
from ..geometry import kinematics as kin
from .limits import JointLimits, excess, limit_problem
from .path_profiles import LimitedProfile, TrapezoidProfile, sample_chain
from .paths import POLE_CROSSING_DEG, Path
from .plan import Plan

JOINT_MARGIN = 2e-3            # retimed pieces aim this far (relative) below the joint limits: the
                               # profile meets them on its grid, the path between grid points
MAX_GRID = 20000               # lam grid points of one retimed piece, at most
MAX_STRETCH = 4.0              # a retimed piece's safety-net slowing, at most (normally < 1.01)

# (s, pan, tilt) of the exact path at path parameters lam
PathAt = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]]


@dataclass
class Piece:
    """One stretch of a path between rests: |dc/dlam|, |d2c/dlam2| of c = (s, pan, tilt) on a uniform
    lam grid over 0..length (each the largest of its grid neighbours', so a cell's worst is seen
    from both ends), and `at(lam) -> (s, pan, tilt)`, the exact path."""

    length: float
    d1: np.ndarray
    d2: np.ndarray
    at: PathAt
    in_place: bool = False     # a turn of pan at the pole, the boresight at rest


def retimed(head: JointLimits, path: Path, dropped_roll: float, speed_dps: float, accel_dps2: float,
            rate_hz: float, nominal_s: np.ndarray, nominal_v: np.ndarray) -> Plan:
    """Time the great-circle path under every velocity / acceleration limit, slowed only where
    needed; `nominal_s` / `nominal_v` (the unconstrained profile) tell where it was slowed."""
    s, pan, tilt = timed_pieces(head, _pieces(path), speed_dps, accel_dps2, rate_hz)
    pan[0], tilt[0], s[0] = path.pan_deg[0], path.tilt_deg[0], path.s_deg[0]
    pan[-1], tilt[-1], s[-1] = path.pan_deg[-1], path.tilt_deg[-1], path.s_deg[-1]
    slowed = slowed_samples(s, pan, tilt, rate_hz, nominal_s, nominal_v)
    q = path.quats_at(s, pan, tilt)
    return Plan(rate_hz, np.arange(s.shape[0]) / rate_hz, q, pan, tilt, path.angle_deg, dropped_roll, slowed,
                route=path.route)


def timed_pieces(head: JointLimits, pieces: list[Piece], speed_dps: float, accel_dps2: float,
                 rate_hz: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(s, pan, tilt) at the control rate along `pieces`, each from rest to rest, within every joint
    limit (a spline through waypoints is timed by this too: one piece)."""
    inf = math.isinf(accel_dps2)
    profiles = _profiles(head, pieces, speed_dps, accel_dps2)
    stretch = 1.0
    for _ in range(12):
        s, pan, tilt = _sampled(pieces, profiles, rate_hz, stretch)
        ratio = excess(head, pan, tilt, rate_hz, check_accel=not inf)
        if ratio <= 1.0:
            break
        # a safety net: the pieces keep JOINT_MARGIN in hand, so this is rare and a fraction of a percent
        stretch *= 1.001 * ratio
        if stretch > MAX_STRETCH:
            break     # the timing does not fit the path: refuse rather than sample it ever slower
    if ratio > 1.0:  # pragma: no cover - the stretch converges; refuse rather than exceed a limit
        raise TargetError(f"cannot time this move within the joint limits: "
                          f"{limit_problem(head, pan, tilt, rate_hz, not inf)}")
    return s, pan, tilt


def slowed_samples(s: np.ndarray, pan: np.ndarray, tilt: np.ndarray, rate_hz: float, nominal_s: np.ndarray,
                   nominal_v: np.ndarray) -> np.ndarray:
    """Samples slower than the unconstrained profile (`nominal_s`, `nominal_v`) would be there, or
    turning in place at the pole."""
    speed = np.gradient(s) * rate_hz if s.shape[0] > 1 else np.zeros(1)
    nominal = np.interp(s, nominal_s, nominal_v) if nominal_s.shape[0] > 1 else np.zeros_like(s)
    joint_speed = np.hypot(np.gradient(pan), np.gradient(tilt)) * rate_hz if s.shape[0] > 1 else speed
    return (speed < 0.95 * nominal - 1e-3) | ((speed < 1e-6) & (joint_speed > 1e-6))


def _profiles(head: JointLimits, pieces: list[Piece], speed_dps: float, accel_dps2: float) -> list:
    """One rest-to-rest profile per piece, JOINT_MARGIN below the joints' limits."""
    inf = math.isinf(accel_dps2)
    margin = 1.0 - JOINT_MARGIN
    v_max = [speed_dps, head.pan.max_velocity_dps * margin, head.tilt.max_velocity_dps * margin]
    a_max = [accel_dps2, math.inf if inf else head.pan.max_accel_dps2 * margin,
             math.inf if inf else head.tilt.max_accel_dps2 * margin]
    # A turn in place spins the camera's image about a boresight that stays put: pan turns no faster
    # than the move's speed and acceleration, as the boresight would move (not at the joint's limit).
    turn_speed, turn_accel = min(v_max[1], speed_dps), min(a_max[1], accel_dps2)
    return [TrapezoidProfile(piece.length, turn_speed, turn_accel) if piece.in_place
            else LimitedProfile.from_derivatives(piece.length, piece.d1, piece.d2, v_max, a_max)
            for piece in pieces]


def _sampled(pieces: list[Piece], profiles: list, rate_hz: float,
             stretch: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(s, pan, tilt) at the control rate along the chained profiles, slowed by `stretch`."""
    index, lam = sample_chain(profiles, rate_hz, stretch)
    s, pan, tilt = np.empty_like(lam), np.empty_like(lam), np.empty_like(lam)
    for k, piece in enumerate(pieces):
        chosen = index == k
        if chosen.any():
            s[chosen], pan[chosen], tilt[chosen] = piece.at(lam[chosen])
    return s, pan, tilt


def _pieces(path: Path) -> list[Piece]:
    """The great-circle path's pieces: arcs of the circle and turns in place, in order."""
    s, pan = path.s_deg, path.pan_deg
    kinds = np.where(s[1:] - s[:-1] > 1e-12, 1, np.where(np.abs(pan[1:] - pan[:-1]) > 1e-12, 2, 0)).tolist()
    runs: list[list[int]] = []                # [kind, first knot, last knot]
    for k, kind in enumerate(kinds):
        if kind and (not runs or runs[-1][0] != kind):
            runs.append([kind, k, k + 1])
        elif runs:
            runs[-1][2] = k + 1
    return [_arc_piece(path, lo, hi) if kind == 1 else _turn_piece(path, lo, hi) for kind, lo, hi in runs]


class _TurnInPlace:
    """Pan turning from p0 by lam degrees (sign: the way round), s and tilt at rest."""

    def __init__(self, s0: float, p0: float, t0: float, sign: float):
        self.s0, self.p0, self.t0, self.sign = s0, p0, t0, sign

    def __call__(self, lam: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return np.full_like(lam, self.s0), self.p0 + self.sign * lam, np.full_like(lam, self.t0)


def _turn_piece(path: Path, lo: int, hi: int) -> Piece:
    return turn_piece(path.s_deg[lo], path.pan_deg[lo], path.tilt_deg[lo], path.pan_deg[hi])


def turn_piece(s0: float, p0: float, t0: float, p1: float) -> Piece:
    """A turn of pan in place from p0 to p1 at arc s0 and tilt t0 (on a pole), as a piece to time."""
    sign = 1.0 if p1 >= p0 else -1.0
    m = 65
    d1 = np.zeros((3, m))
    d1[1] = 1.0
    return Piece(abs(p1 - p0), d1, np.zeros((3, m)), _TurnInPlace(s0, p0, t0, sign), in_place=True)


class _CircleArc:
    """An arc s_a..s_b of the great circle, parametrised by lam = integral of max(|ds|, |dpan|).

    With psi the azimuth along the circle, measured from its point nearest the pole (tan psi = tan u /
    sin(miss), u = s - s_top): dpsi/ds = sin(miss) / cos^2(tilt). Where that is below 1, lam runs
    with s; where above (near the poles, where pan swings), lam runs with psi, i.e. with pan. Both are
    closed form both ways, and dlam/ds is continuous (1 at the switch), so the path is smooth in lam
    and one degree of lam moves no joint more than about one degree. Calling it gives
    (s, pan, tilt) at lam.
    """

    def __init__(self, path: Path, lo: int, hi: int):
        self.s_k, self.pan_k, self.tilt_k, self.flip_k = (
            a[lo:hi + 1] for a in (path.s_deg, path.pan_deg, path.tilt_deg, path.flipped))
        assert path.d1 is not None and path.e is not None, "a great-circle path carries its circle"
        (x1, y1, z1), (xe, ye, ze) = path.d1.tolist(), path.e.tolist()
        self.d1, self.e = (x1, y1, z1), (xe, ye, ze)
        self.sin_miss = min(1.0, abs(x1 * ye - y1 * xe))
        self.meridian = math.degrees(math.asin(self.sin_miss)) < POLE_CROSSING_DEG   # through a pole: pan stays put
        self.s_top = math.degrees(math.atan2(ze, z1))
        self._split()
        self.pan_still = float(self.pan_k[int(np.argmax(np.abs(np.abs(self.tilt_k) - 90.0)))])

    def _split(self) -> None:
        """Cut s_a..s_b where lam switches between running with s and running with psi."""
        u_switch = 0.0 if self.meridian else math.degrees(math.acos(1.0 / math.sqrt(1.0 + self.sin_miss)))
        s_a, s_b, s_top = float(self.s_k[0]), float(self.s_k[-1]), self.s_top
        bounds = [s_a, s_b]
        if u_switch > 0.0:
            for k in range(math.floor((s_a - s_top - u_switch) / 180.0),
                           math.ceil((s_b - s_top + u_switch) / 180.0) + 1):
                bounds += [b for b in (s_top + 180.0 * k - u_switch, s_top + 180.0 * k + u_switch) if s_a < b < s_b]
        self.bounds = np.array(sorted(bounds))
        middle = (self.bounds[:-1] + self.bounds[1:]) / 2.0 - s_top
        self.near_pole = np.abs(middle - 180.0 * np.round(middle / 180.0)) < u_switch
        self.psi_lo = _azimuth_deg(self.bounds[:-1] - s_top, self.sin_miss)
        lengths = np.where(self.near_pole, _azimuth_deg(self.bounds[1:] - s_top, self.sin_miss) - self.psi_lo,
                           np.diff(self.bounds))
        self.lam_bounds = np.concatenate([[0.0], np.cumsum(lengths)])

    @property
    def length(self) -> float:
        return float(self.lam_bounds[-1])

    def s_at(self, lam: np.ndarray) -> np.ndarray:
        bounds = self.bounds
        j = np.clip(np.searchsorted(self.lam_bounds, lam, side="right") - 1, 0, bounds.shape[0] - 2)
        rest = lam - self.lam_bounds[j]
        s = bounds[j] + rest
        swing = self.near_pole[j]
        if swing.any():
            s[swing] = self.s_top + _circle_arc_deg(self.psi_lo[j[swing]] + rest[swing], self.sin_miss)
        return np.clip(s, bounds[j], bounds[j + 1])

    def joints(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        (x1, y1, z1), (xe, ye, ze) = self.d1, self.e
        rad = np.radians(s)
        cos_s, sin_s = np.cos(rad), np.sin(rad)
        dx, dy, dz = cos_s * x1 + sin_s * xe, cos_s * y1 + sin_s * ye, cos_s * z1 + sin_s * ze
        pan = np.full_like(s, self.pan_still) if self.meridian else np.degrees(np.arctan2(dy, dx))
        tilt = np.degrees(np.arctan2(dz, np.hypot(dx, dy)))
        flipped = self.flip_k[np.clip(np.searchsorted(self.s_k, s), 0, self.s_k.shape[0] - 1)]
        if flipped.any():
            flipped_pan, flipped_tilt = kin.flip(pan, tilt)
            pan = pan if self.meridian else np.where(flipped, flipped_pan, pan)
            tilt = np.where(flipped, flipped_tilt, tilt)
        # the knots' branch: whole turns of pan, and the flipped tilt's continuation past the horizon
        pan = pan + 360.0 * np.round((np.interp(s, self.s_k, self.pan_k) - pan) / 360.0)
        tilt = tilt + 360.0 * np.round((np.interp(s, self.s_k, self.tilt_k) - tilt) / 360.0)
        return pan, tilt

    def __call__(self, lam: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        s = self.s_at(lam)
        return (s, *self.joints(s))


def _arc_piece(path: Path, lo: int, hi: int) -> Piece:
    """An arc of the great circle (_CircleArc) with its derivatives on a lam grid."""
    arc = _CircleArc(path, lo, hi)
    step_deg = min(0.1, max(0.02, math.degrees(math.sqrt(arc.sin_miss)) / 10.0))
    return sampled_piece(arc.length, arc, step_deg)


def sampled_piece(length: float, at: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]],
                  step_deg: float) -> Piece:
    """The piece whose (s, pan, tilt) at lam in [0, length] `at` gives, its first and second
    derivatives by finite differences on a uniform lam grid about `step_deg` apart (64 to MAX_GRID
    steps), each widened to its neighbours."""
    m = int(min(MAX_GRID, max(64, math.ceil(length / step_deg)))) + 1
    lam = np.linspace(0.0, length, m)
    h = length / (m - 1)
    d1 = np.gradient(np.stack(at(lam)), h, axis=1)
    d2 = np.gradient(d1, h, axis=1)
    return Piece(length, widened(np.abs(d1)), widened(np.abs(d2)), at)


def _azimuth_deg(u_deg: np.ndarray, sin_miss: float) -> np.ndarray:
    """psi with tan psi = tan u / sin_miss, continuous in u (|psi - u| < 90 deg)."""
    u = np.radians(u_deg)
    psi = np.degrees(np.arctan2(np.sin(u), sin_miss * np.cos(u)))
    return psi + 360.0 * np.round((u_deg - psi) / 360.0)


def _circle_arc_deg(psi_deg: np.ndarray, sin_miss: float) -> np.ndarray:
    """u with tan u = sin_miss tan psi: the inverse of _azimuth_deg."""
    psi = np.radians(psi_deg)
    u = np.degrees(np.arctan2(sin_miss * np.sin(psi), np.cos(psi)))
    return u + 360.0 * np.round((psi_deg - u) / 360.0)


def widened(rows: np.ndarray) -> np.ndarray:
    """Each value the largest of itself and its two neighbours (per row)."""
    wide = rows.copy()
    np.maximum(wide[:, 1:], rows[:, :-1], out=wide[:, 1:])
    np.maximum(wide[:, :-1], rows[:, 1:], out=wide[:, :-1])
    return wide
