"""Passing the zenith (or nadir): the joint paths along one great circle, one per way of passing
each pole.

Near tilt = +-90 deg pan is nearly free. At each pole the circle crosses (including a start or end
on the pole) a path can keep its branch and turn pan in place, either way round (the boresight
stays on the pole, only the camera's roll changes), or flip to the other joint solution
(pan + 180, 180 - tilt) when the tilt range passes 90 deg, so that tilt goes over the top.
planner.py picks among the variants; retime.py times the turns in place.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..geometry import kinematics as kin
from ..geometry import quaternion as quat
from ..geometry.boresight import cross
from .limits import JointLimits
from .paths import END_MATCH_DEG, Path, knots, turns_in_place


def great_circle_variants(head: JointLimits, q1, d1, axes, arc_deg: float, from_pan: float,
                          from_tilt: float, end_pose) -> list[Path]:
    """Tracked joint paths along the arc about each axis, one per way of passing each pole."""
    paths = []
    for axis in axes:
        q2 = quat.rotated_about(q1, axis, math.radians(arc_deg))
        e = cross(axis, d1)
        s_knots, crossings = knots(d1, e, arc_deg)
        rad = np.radians(s_knots)[:, None]
        d = np.cos(rad) * d1 + np.sin(rad) * e
        for s_pole in crossings:
            # a circle within POLE_CROSSING_DEG of a pole goes through it: its knot is the pole, so
            # the tracking turns pan in place there (else pan would swing 180 deg between two
            # knots a hair apart, which no timing of the arc can follow)
            k = int(np.searchsorted(s_knots, s_pole))
            d[k] = (0.0, 0.0, math.copysign(1.0, float(d[k, 2])))
        for path in track_variants(head, s_knots, d, crossings, from_pan, from_tilt, end_pose):
            path.q1, path.q2, path.angle_deg, path.d1, path.e = q1, q2, arc_deg, d1, e
            paths.append(path)
    return paths


def track_variants(head: JointLimits, s_knots: np.ndarray, d: np.ndarray, crossings: list[float],
                   from_pan: float, from_tilt: float, end_pose) -> list[Path]:
    """Joint paths along the knots: every combination of flip / turn-left / turn-right at each pole
    crossing (including a start or end at the pole), kept if it ends at `end_pose` (when given)."""
    at_pole = np.hypot(d[:, 0], d[:, 1]) < 1e-12
    search = _BranchSearch(head, _segments(s_knots, d, crossings), at_pole)
    # a start beyond +-90 deg tilt is on the flipped branch already
    search.extend(0, from_pan, bool(abs(from_tilt) > 90.0 + 1e-9), [], False)
    paths = []
    for pieces, in_place in search.results:
        path = _assembled(pieces, in_place, s_knots, search.start_at_pole, from_pan, from_tilt, end_pose)
        if path is not None:
            paths.append(path)
    return paths


@dataclass
class _Segment:
    """The knots between two pole crossings (a pole knot belongs to both neighbours), tracked."""

    idx: slice
    pan_deg: np.ndarray
    tilt_deg: np.ndarray


@dataclass
class _Piece:
    """A segment placed on one branch: its knots, joint angles and whether it is flipped."""

    idx: slice
    pan_deg: np.ndarray
    tilt_deg: np.ndarray
    flipped: bool


def _segments(s_knots: np.ndarray, d: np.ndarray, crossings: list[float]) -> list[_Segment]:
    cuts = sorted({int(np.searchsorted(s_knots, c)) for c in crossings})
    bounds = []
    begin = 0
    for cut in cuts:
        if cut > begin:
            bounds.append((begin, cut))
        begin = cut
    bounds.append((begin, len(s_knots) - 1))
    segments = []
    for lo, hi in bounds:
        idx = slice(lo, hi + 1)
        pan, tilt = kin.track(d[idx], 0.0)
        segments.append(_Segment(idx, pan, tilt))
    return segments


class _BranchSearch:
    """Every way through the segments: at each pole keep the branch and turn pan in place either
    way, or flip branch (continuous) when the tilt range allows. `results`: (pieces, in_place)."""

    def __init__(self, head: JointLimits, segments: list[_Segment], at_pole: np.ndarray):
        self.segments = segments
        self.at_pole = at_pole
        self.start_at_pole = bool(at_pole[0])
        self.can_flip = kin.can_flip(head)
        self.results: list[tuple[list[_Piece], bool]] = []

    def extend(self, k: int, pan_now: float, flipped: bool, pieces: list[_Piece], in_place: bool) -> None:
        if k == len(self.segments):
            self.results.append((pieces, in_place))
            return
        for branch_flipped, turn in self._options(k, flipped):
            placed = self._placed(self.segments[k], branch_flipped, turn, pan_now)
            if placed is None:
                continue
            piece, this_in_place = placed
            self.extend(k + 1, float(piece.pan_deg[-1]), branch_flipped, pieces + [piece],
                        in_place or this_in_place)

    def _options(self, k: int, flipped: bool) -> list[tuple[bool, float]]:
        """(flipped branch, turn: 0 none, +1 / -1 pan up / down in place) ways into segment k."""
        if k == 0 and not self.start_at_pole:
            return [(flipped, 0.0)]
        # a pole joins the previous part to this one
        options = [(flipped, +1.0), (flipped, -1.0)]
        if self.can_flip:
            options.append((not flipped, 0.0))
        return options

    def _placed(self, segment: _Segment, branch_flipped: bool, turn: float,
                pan_now: float) -> tuple[_Piece, bool] | None:
        """The segment on the chosen branch, pan continued from `pan_now`; None when the option
        repeats another (no turn needed)."""
        first_pole = bool(self.at_pole[segment.idx.start])
        p, t = segment.pan_deg, segment.tilt_deg
        bp, bt = (kin.flip(p, t) if branch_flipped else (p, t))
        bp = np.asarray(bp, dtype=float)
        # the flipped tilt passes from 180 - t to -180 - t at the horizon: keep it continuous
        bt = np.degrees(np.unwrap(np.radians(bt))) if branch_flipped else np.asarray(bt, dtype=float)
        start_ref = bp[1] if first_pole and len(bp) > 1 else bp[0]
        if turn == 0.0:
            shift = 360.0 * round((pan_now - start_ref) / 360.0)
            this_in_place = False
        else:
            # the nearest branch of this segment's start above (turn +1) or below (-1) pan_now
            delta = (start_ref - pan_now) % 360.0
            delta = delta if turn > 0 else delta - 360.0
            if abs(delta) < 1e-9 or abs(abs(delta) - 360.0) < 1e-9:
                if turn < 0:
                    return None   # no turn needed: one option is enough
                delta = 0.0
            shift = pan_now + delta - start_ref
            this_in_place = abs(delta) > 1e-9
        bp = bp + shift
        if first_pole and len(bp) > 1:
            bp = bp.copy()
            bp[0] = bp[1]
        return _Piece(segment.idx, bp, bt, branch_flipped), this_in_place


def _assembled(pieces: list[_Piece], in_place: bool, s_knots: np.ndarray, start_at_pole: bool,
               from_pan: float, from_tilt: float, end_pose) -> Path | None:
    """The pieces as one path from the start pose, ending at `end_pose` (turning pan in place on the
    pole when it ends there); None when it does not start or end where asked."""
    s_list: list[Any] = []   # knots, pan, tilt and flip flags of each piece (lists or arrays)
    p_list: list[Any] = []
    t_list: list[Any] = []
    f_list: list[Any] = []
    if start_at_pole:
        s_list.append([s_knots[0]])
        p_list.append([from_pan])
        t_list.append([from_tilt])
        f_list.append([False])
    for piece in pieces:
        s_list.append(s_knots[piece.idx])
        p_list.append(piece.pan_deg)
        t_list.append(piece.tilt_deg)
        f_list.append(np.full(len(piece.pan_deg), piece.flipped))
    s = np.concatenate([np.asarray(x, float) for x in s_list])
    pan = np.concatenate([np.asarray(x, float) for x in p_list])
    tilt = np.concatenate([np.asarray(x, float) for x in t_list])
    flipped = np.concatenate([np.asarray(x, bool) for x in f_list])
    # the tracked start must be the start pose (from the pole, the turn in place leads away)
    if not start_at_pole and (abs(tilt[0] - from_tilt) > 1e-6 or abs(pan[0] - from_pan) > 1e-6):
        return None
    pan[0], tilt[0] = from_pan, from_tilt
    if end_pose is not None:
        if abs(tilt[-1] - end_pose[1]) > END_MATCH_DEG:
            return None
        if abs(pan[-1] - end_pose[0]) > END_MATCH_DEG:
            if abs(abs(end_pose[1]) - 90.0) >= 1e-9:
                return None
            # ending on the pole: turn pan in place to the requested angle
            s = np.append(s, s[-1])
            pan = np.append(pan, end_pose[0])
            tilt = np.append(tilt, end_pose[1])
            flipped = np.append(flipped, flipped[-1])
            in_place = True
        pan[-1], tilt[-1] = end_pose
    return Path(s, pan, tilt, flipped, float(s[-1]), in_place=in_place
                or turns_in_place(s[1:] - s[:-1], pan, 1e-12))
