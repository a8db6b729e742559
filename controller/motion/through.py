"""A move through waypoints: the boresight along a smooth spherical curve (spline.py) through every
waypoint, without stopping at the inner ones, timed exactly as a move is.

- The curve starts at the head's boresight and passes each waypoint's boresight in order, the last
  one being the end. Joint-angle waypoints are passed at those joint angles (refused, naming the
  waypoint, when the curve arrives on another branch: the other way round, or flipped); quaternion
  waypoints drop their roll (the largest is `Plan.dropped_roll_deg`); look-at waypoints give a
  direction.
- Timing: the boresight's arc along the curve follows the move's profile (time_scaling.py: the
  trapezoid, accel = inf, the ruckig S-curve, or a fixed duration), so `speed_dps` / `accel_dps2` /
  `jerk_dps3` mean what they mean on a move and the cruise sweeps equal angles per tick. Where that
  would break a joint's max_velocity_dps / max_accel_dps2 (a tight turn, a pass near the zenith) the
  curve is retimed by retime.py's time-optimal profile, slowed only there, and `Plan.slowed` says
  where; the duration is then the same at any control rate, as for moves.
- Branches, poles, limits: spline_track.py (a waypoint on a pole flips the branch when the tilt range
  allows, else the head stops there and turns pan in place; a curve that would leave the joint
  limits between waypoints is refused naming the pair, never bent back).
- With no inner waypoint the move is plan_move's great-circle move, sample for sample.
"""
from __future__ import annotations

import math
from dataclasses import replace
from typing import Sequence

import numpy as np

from ..errors import InputValueError, TargetError
from ..geometry import kinematics as kin
from ..geometry import quaternion as quat
from ..settings.numbers import check_finite
from .limits import PATH_SLACK_DEG, JointLimits, clip_rounding, limit_problem
from .plan import Plan, WaypointPass
from .planner import plan_move
from .retime import Piece, sampled_piece, slowed_samples, timed_pieces, turn_piece
from .spline_track import Part, SplineTrack, Turn, waypoint_name
from .targets import JointTarget, QuatTarget, RelativeTarget, Target, target_boresight
from .time_scaling import check_motion, profile_samples

MAX_WAYPOINTS = 1000           # waypoints passed on one path (its end besides), at most (100 plan in ~10 ms)
RETIME_STEP_DEG = 0.05         # lam grid of the retiming, at most this far apart (MAX_GRID caps it)
CHUNK_SAMPLES = 65_536         # samples evaluated on the curve at once: bounds its temporaries (~60 MB)


def plan_through(head: JointLimits, from_pan_deg: float, from_tilt_deg: float, waypoints: Sequence[Target], *,
                 speed_dps: float, accel_dps2: float, rate_hz: float, jerk_dps3: float | None = None,
                 duration_s: float | None = None) -> Plan:
    """Plan a move from (from_pan_deg, from_tilt_deg) through `waypoints` in order, ending at the last.

    The motion settings are plan_move's (great-circle meaning: the boresight's speed along the
    curve). `Plan.waypoints` gives each waypoint's pass time and joint angles. TargetError naming the
    waypoint (1 = the first after the start) or the pair of waypoints for anything the head cannot
    follow; InputValueError for bad numbers.
    """
    speed_dps, accel_dps2, jerk_dps3, duration_s, rate_hz = check_motion(
        speed_dps, accel_dps2, jerk_dps3, duration_s, rate_hz)
    start = (check_finite("start pan", from_pan_deg), check_finite("start tilt", from_tilt_deg))
    kin.check_joint_pose(head, *start, "start")
    waypoints = list(waypoints)
    if not waypoints:
        raise InputValueError("a path through waypoints needs at least one waypoint (its end)")
    if len(waypoints) - 1 > MAX_WAYPOINTS:
        raise InputValueError(f"{len(waypoints) - 1} waypoints to pass on the way to the end; at most "
                              f"{MAX_WAYPOINTS} in one path")
    directions, dropped_roll = _directions(head, start, waypoints)
    if len(waypoints) == 1:     # nothing in between: the move itself
        plan = plan_move(head, *start, waypoints[0], speed_dps=speed_dps, accel_dps2=accel_dps2,
                         rate_hz=rate_hz, jerk_dps3=jerk_dps3, duration_s=duration_s)
        end = WaypointPass(plan.duration_s, float(plan.pan_deg[-1]), float(plan.tilt_deg[-1]))
        return replace(plan, waypoints=(end,))
    track = SplineTrack(head, start, waypoints, directions, speed_dps=speed_dps)
    return _timed(track, dropped_roll, speed_dps=speed_dps, accel_dps2=accel_dps2, rate_hz=rate_hz,
                  jerk_dps3=jerk_dps3, duration_s=duration_s)


def _directions(head: JointLimits, start, waypoints: list[Target]) -> tuple[np.ndarray, float]:
    """Boresights (n+1, 3) of the start and each waypoint; the largest roll a quaternion waypoint drops."""
    directions = [np.array(target_boresight(JointTarget(*start)))]
    dropped = 0.0
    for k, target in enumerate(waypoints, start=1):
        name = waypoint_name(k, len(waypoints))
        if isinstance(target, RelativeTarget):
            raise InputValueError(f"{name}: a path through waypoints takes absolute poses, not a relative `by:`")
        if isinstance(target, JointTarget):
            kin.check_joint_pose(head, target.pan_deg, target.tilt_deg, name)
        try:
            direction = np.asarray(target_boresight(target), dtype=float)
            kin.nearest_solution(head, direction, *start)      # some pose within the limits points there
        except TargetError as err:
            raise TargetError(f"{name}: {err}") from err
        if isinstance(target, QuatTarget):
            dropped = max(dropped, kin.dropped_roll_deg(quat.normalize(np.array(target.wxyz))))
        directions.append(direction / np.linalg.norm(direction))
    return np.array(directions), dropped


def _timed(track: SplineTrack, dropped_roll: float, *, speed_dps, accel_dps2, rate_hz, jerk_dps3,
           duration_s) -> Plan:
    """The curve's samples: one profile of the arc when that keeps every joint limit, else the
    time-optimal retiming of its parts and turns (each from rest to rest)."""
    head, table = track.head, track.table
    length = table.length_deg
    if duration_s is not None and not track.smooth:
        raise TargetError("a path that turns pan in place on a pole cannot take a fixed duration")
    nominal_s = profile_samples(length, speed=speed_dps, accel=accel_dps2, rate_hz=rate_hz, jerk=jerk_dps3,
                                duration_s=duration_s if track.smooth else None)
    s = nominal_s
    slowed = np.zeros(s.shape[0], bool)
    problem = None
    if track.smooth:
        pan, tilt = _joints_along(track, s)
        pan, tilt = _ends_exact(track, pan, tilt)
        problem = limit_problem(head, pan, tilt, rate_hz, check_accel=math.isfinite(accel_dps2))
    if problem is not None and duration_s is not None:
        raise TargetError(f"a {duration_s:g} s path through the waypoints would exceed a joint limit: {problem}")
    if problem is not None or not track.smooth:
        pieces = [_piece(track, item) for item in track.items]
        try:
            s, pan, tilt = timed_pieces(head, pieces, speed_dps, accel_dps2, rate_hz)
        except TargetError as err:   # a curve (all but) folding back on itself at a pole
            raise TargetError(f"{err}: the path {_sharpest(track, pieces)} turns too sharply for the joints; "
                              "move those waypoints apart") from err
        pan, tilt = _ends_exact(track, pan, tilt)
        slowed = slowed_samples(s, pan, tilt, rate_hz, nominal_s, np.gradient(nominal_s) * rate_hz
                                if nominal_s.shape[0] > 1 else np.zeros(1))
    _refuse_samples_outside(track, s, pan, tilt)
    clip_rounding(head, pan, tilt)
    t = np.arange(s.shape[0]) / rate_hz
    return Plan(rate_hz, t, kin.forward(pan, tilt), pan, tilt, length, dropped_roll, slowed,
                route=_route(track), waypoints=_passes(track, s, t, pan, tilt))


def _refuse_samples_outside(track: SplineTrack, s: np.ndarray, pan: np.ndarray, tilt: np.ndarray) -> None:
    """TargetError naming the pair of waypoints where a sample leaves a joint range beyond rounding.
    The curve is checked on its table points first (spline_track.py), but it can bulge past a limit
    between two of them (pan 180.003 deg between points on 180 deg, by a waypoint on the limit near
    the zenith): the samples are what the head is sent, so they are checked too."""
    head = track.head
    for joint, angle in ((head.pan, pan), (head.tilt, tilt)):
        out = np.flatnonzero((angle < joint.min_deg - PATH_SLACK_DEG) | (angle > joint.max_deg + PATH_SLACK_DEG))
        if not out.size:
            continue
        farthest = float(angle[out[np.argmax(np.abs(angle[out] - (joint.min_deg + joint.max_deg) / 2))]])
        index = int(np.clip(np.searchsorted(track.table.s_deg, s[out[0]], side="right") - 1, 0,
                            track.table.s_deg.shape[0] - 1))    # the table point at or before it
        problem = kin.located_limit_violation(head, joint, farthest)
        raise TargetError(f"the path {track.pair(index)} would leave the joint limits: {problem} (by "
                          f"{max(joint.min_deg - farthest, farthest - joint.max_deg):.2g} deg); a curve through "
                          "waypoints is not bent back within them: move those waypoints away from the limit "
                          "or add one between them")


def _joints_along(track: SplineTrack, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Joint angles at arcs `s` of a smooth curve, CHUNK_SAMPLES at a time: a 4 h path has 1.4 M
    samples at 100 Hz, and evaluating the spline at all of them at once took 1.5 GB of temporaries."""
    pan, tilt = np.empty_like(s), np.empty_like(s)
    for lo in range(0, s.shape[0], CHUNK_SAMPLES):
        hi = lo + CHUNK_SAMPLES
        pan[lo:hi], tilt[lo:hi] = track.joints_at(track.parts[0], track.table.u_at_s(s[lo:hi]))
    return pan, tilt


def _ends_exact(track: SplineTrack, pan: np.ndarray, tilt: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    last = track.items[-1]
    pan[0], tilt[0] = track.start
    if isinstance(last, Turn):
        pan[-1], tilt[-1] = last.pan_to_deg, last.tilt_deg
    else:
        pan[-1], tilt[-1] = last.pan_deg[-1], last.tilt_deg[-1]
    return pan, tilt


def _passes(track: SplineTrack, s: np.ndarray, t: np.ndarray, pan: np.ndarray,
            tilt: np.ndarray) -> tuple[WaypointPass, ...]:
    """Each waypoint's pass: the first time the arc reaches it, at its joint angles on the path
    (on a pole: where the path arrives); the end is the last sample."""
    passes = []
    for k in range(1, track.n):
        index = int(track.knot_index[k])
        s_k = float(track.table.s_deg[index])
        i = int(np.clip(np.searchsorted(s, s_k - 1e-9), 1, s.shape[0] - 1))
        gap = s[i] - s[i - 1]
        t_k = float(t[i - 1] + (t[i] - t[i - 1]) * ((s_k - s[i - 1]) / gap if gap > 0 else 1.0))
        part = next(p for p in track.parts if p.lo <= index <= p.hi)
        passes.append(WaypointPass(t_k, float(part.pan_deg[index - part.lo]), float(part.tilt_deg[index - part.lo])))
    passes.append(WaypointPass(float(t[-1]), float(pan[-1]), float(tilt[-1])))
    return tuple(passes)


def _route(track: SplineTrack) -> str:
    n = track.n - 1
    text = f"Through {n} waypoint{'s' if n != 1 else ''} along a smooth curve"
    turns = track.turns()
    flips = track.flipped_at()
    if flips:
        text += ", over the top at " + ", ".join(flips) + " (tilt past 90 deg)"
    if turns:
        text += "; stops on the pole at " + ", ".join(turn.place for turn in turns) + " to turn pan in place"
    else:
        text += " without stopping"
    return text + "."


def _sharpest(track: SplineTrack, pieces: list[Piece]) -> str:
    """Where the curve bends pan hardest: "at waypoint k" (on a pole) or "between waypoint k and ..."."""
    arcs = [(k, piece) for k, piece in enumerate(pieces) if not piece.in_place]
    k, piece = max(arcs, key=lambda kp: float(kp[1].d2[1].max()))
    part = track.items[k]
    assert isinstance(part, Part)
    lam = float(np.argmax(piece.d2[1])) * piece.length / (piece.d2.shape[1] - 1) + float(track.table.lam_deg[part.lo])
    index = int(np.clip(np.searchsorted(track.table.lam_deg, lam), part.lo, part.hi))
    nearest_pole = [i for i in (part.lo, part.hi) if track.table.on_pole[i]]
    place = track.place(nearest_pole[0]) if nearest_pole and abs(nearest_pole[0] - index) <= 2 else None
    return f"at {place}" if place and place.startswith(("waypoint", "the start")) else track.pair(index)


def _piece(track: SplineTrack, item: Part | Turn) -> Piece:
    """A part of the curve (s, pan, tilt on a uniform grid of lam) or a turn, as a piece to time."""
    if isinstance(item, Turn):
        return turn_piece(item.s_deg, item.pan_from_deg, item.tilt_deg, item.pan_to_deg)
    table = track.table
    lam_lo, lam_hi = float(table.lam_deg[item.lo]), float(table.lam_deg[item.hi])
    u_lo, u_hi = float(table.u[item.lo]), float(table.u[item.hi])
    length = lam_hi - lam_lo

    def at(lam: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        u = np.clip(table.u_at_lam(lam + lam_lo), u_lo, u_hi)
        return (table.s_at_u(u), *track.joints_at(item, u))

    return sampled_piece(length, at, RETIME_STEP_DEG)
