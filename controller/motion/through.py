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
- Limits: a curve that leaves a joint range between waypoints (an overshoot past a tilt limit, pan
  past its end stop) is refused, naming the two waypoints it leaves between: it is never bent back
  (that would change the curve the waypoints asked for and its smoothness). So is a curve through
  (or grazing, within POLE_GRAZE_DEG of) a pole, where pan would have to turn in place and the head
  would stop, and a curve so bent that the spline cannot be projected (waypoints nearly opposite).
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
from .limits import JointLimits, clip_rounding, limit_problem
from .plan import Plan, WaypointPass
from .planner import plan_move
from .retime import MAX_GRID, Piece, slowed_samples, timed_pieces, widened
from .spline import MAX_PAN_STEP_DEG, MIN_RADIUS, ArcTable, BoresightSpline
from .targets import JointTarget, QuatTarget, RelativeTarget, Target, target_boresight
from .time_scaling import check_motion, profile_samples

MAX_WAYPOINTS = 1000           # waypoints of one path, at most (planning ~0.3 ms each)
WAYPOINT_MATCH_DEG = 1e-6      # a joint-angle waypoint is passed at its joint angles within this
RETIME_STEP_DEG = 0.05         # lam grid of the retiming, at most this far apart (MAX_GRID caps it)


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
    if len(waypoints) > MAX_WAYPOINTS:
        raise InputValueError(f"{len(waypoints)} waypoints; at most {MAX_WAYPOINTS} in one path")
    directions, dropped_roll = _directions(head, start, waypoints)
    if len(waypoints) == 1:     # nothing in between: the move itself
        plan = plan_move(head, *start, waypoints[0], speed_dps=speed_dps, accel_dps2=accel_dps2,
                         rate_hz=rate_hz, jerk_dps3=jerk_dps3, duration_s=duration_s)
        end = WaypointPass(plan.duration_s, float(plan.pan_deg[-1]), float(plan.tilt_deg[-1]))
        return replace(plan, waypoints=(end,))
    curve = _Curve(head, start, waypoints, directions)
    return curve.timed(dropped_roll, speed_dps=speed_dps, accel_dps2=accel_dps2, rate_hz=rate_hz,
                       jerk_dps3=jerk_dps3, duration_s=duration_s)


def waypoint_name(k: int, n: int) -> str:
    """How messages call point k of a path with n waypoints after the start (0 is the start)."""
    if k == 0:
        return "the start"
    return f"waypoint {k}" + (" (the end)" if k == n else "")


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


class _Curve:
    """The spline through the waypoints, its table, and its joint angles on the start's branch."""

    def __init__(self, head: JointLimits, start: tuple[float, float], waypoints: list[Target],
                 directions: np.ndarray):
        self.head, self.start, self.waypoints = head, start, waypoints
        self.n = len(waypoints)
        self.spline = BoresightSpline(directions)
        self.table = ArcTable(self.spline)
        self.flipped = abs(start[1]) > 90.0 + 1e-9        # a start beyond +-90 deg tilt: the flipped branch
        self._check_projection()
        self._check_poles()
        self.pan_tab, self.tilt_tab = self._tracked()
        self._check_waypoints()
        self._check_limits()

    # ------------------------------------------------------------------ the curve's joint angles
    def _tracked(self) -> tuple[np.ndarray, np.ndarray]:
        pan, tilt = kin.track(self.table.d, self.start[0])
        if self.flipped:
            pan, tilt = kin.flip(pan, tilt)
            tilt = np.degrees(np.unwrap(np.radians(tilt)))
            pan = pan + 360.0 * round((self.start[0] - pan[0]) / 360.0)
        return np.asarray(pan, dtype=float), np.asarray(tilt, dtype=float)

    def joints_at(self, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Exact joint angles of the curve at parameters u, on the table's branch."""
        d, _, _ = self.spline.direction(u)
        pan = np.degrees(np.arctan2(d[:, 1], d[:, 0]))
        tilt = np.degrees(np.arctan2(d[:, 2], np.hypot(d[:, 0], d[:, 1])))
        if self.flipped:
            pan, tilt = kin.flip(pan, tilt)
        tilt = tilt + 360.0 * np.round((np.interp(u, self.table.u, self.tilt_tab) - tilt) / 360.0)
        pan = pan + 360.0 * np.round((np.interp(u, self.table.u, self.pan_tab) - pan) / 360.0)
        return pan, tilt

    # ------------------------------------------------------------------ refusals
    def _pair(self, table_index: int) -> str:
        k = int(self.spline.segment(self.table.u[min(table_index, self.table.u.shape[0] - 2):][:1])[0])
        return f"between {waypoint_name(k, self.n)} and {waypoint_name(k + 1, self.n)}"

    def _check_projection(self) -> None:
        low = int(np.argmin(self.table.radius))
        if self.table.radius[low] < MIN_RADIUS:
            raise TargetError(f"the path {self._pair(low)} turns too sharply to be smoothed (the waypoints "
                              "are nearly opposite directions): add a waypoint between them")

    def _check_poles(self) -> None:
        # the table is refined until pan changes by at most MAX_PAN_STEP_DEG between its points;
        # where it cannot be, the curve passes (all but) through a pole and pan would jump
        worst = int(np.argmax(self.table.pan_step_deg))
        if self.table.pan_step_deg[worst] > 2.0 * MAX_PAN_STEP_DEG:
            pole = "zenith" if self.table.d[worst, 2] > 0 else "nadir"
            raise TargetError(f"the path {self._pair(worst)} passes through the {pole}, where pan would have "
                              "to turn in place: move a waypoint off the pole (or go there with a move)")

    def _check_waypoints(self) -> None:
        knot_index = np.searchsorted(self.table.u, self.spline.knots_rad)
        for k, index in enumerate(knot_index.tolist()):
            pan, tilt = float(self.pan_tab[index]), float(self.tilt_tab[index])
            wanted = self.start if k == 0 else (
                (self.waypoints[k - 1].pan_deg, self.waypoints[k - 1].tilt_deg)
                if isinstance(self.waypoints[k - 1], JointTarget) else None)
            if wanted is None:
                continue
            if abs(pan - wanted[0]) > WAYPOINT_MATCH_DEG or abs(tilt - wanted[1]) > WAYPOINT_MATCH_DEG:
                raise TargetError(f"the path reaches {waypoint_name(k, self.n)} at pan {pan:.6g} deg, tilt "
                                  f"{tilt:.6g} deg (the same direction), not pan {wanted[0]:g}, tilt {wanted[1]:g} "
                                  "as asked: the curve arrives on that branch; give those angles or add a "
                                  "waypoint that leads the other way")
            # exactly the asked angles (the table has them to rounding)
            self.pan_tab[index], self.tilt_tab[index] = wanted

    def _check_limits(self) -> None:
        for joint, angle in ((self.head.pan, self.pan_tab), (self.head.tilt, self.tilt_tab)):
            outside = np.flatnonzero((angle < joint.min_deg - 1e-7) | (angle > joint.max_deg + 1e-7))
            if outside.size:
                index = int(outside[np.argmax(np.abs(angle[outside] - (joint.min_deg + joint.max_deg) / 2))])
                problem = kin.located_limit_violation(self.head, joint, float(angle[index]))
                raise TargetError(f"the path {self._pair(index)} needs {problem}: a curve through waypoints "
                                  "is not bent back within the limits; move those waypoints away from the "
                                  "limit or add one between them")

    # ------------------------------------------------------------------ timing
    def timed(self, dropped_roll: float, *, speed_dps, accel_dps2, rate_hz, jerk_dps3, duration_s) -> Plan:
        length = self.table.length_deg
        s = profile_samples(length, speed=speed_dps, accel=accel_dps2, rate_hz=rate_hz, jerk=jerk_dps3,
                            duration_s=duration_s)
        pan, tilt = self._sampled(self.table.u_at_s(s))
        slowed = np.zeros(s.shape[0], bool)
        problem = limit_problem(self.head, pan, tilt, rate_hz, check_accel=math.isfinite(accel_dps2))
        if problem is not None:
            if duration_s is not None:
                raise TargetError(f"a {duration_s:g} s path through the waypoints would exceed a joint limit: "
                                  f"{problem}")
            nominal_s, nominal_v = s, np.gradient(s) * rate_hz
            s, pan, tilt = timed_pieces(self.head, [self._piece()], speed_dps, accel_dps2, rate_hz)
            pan, tilt = self._ends_exact(pan, tilt)
            slowed = slowed_samples(s, pan, tilt, rate_hz, nominal_s, nominal_v)
        clip_rounding(self.head, pan, tilt)
        t = np.arange(s.shape[0]) / rate_hz
        passes = self.table.s_at_u(self.spline.knots_rad[1:])
        pass_t = np.interp(passes, s, t)
        pass_t[-1] = t[-1]
        knot_pan, knot_tilt = self.joints_at(self.spline.knots_rad[1:])
        knot_pan[-1], knot_tilt[-1] = pan[-1], tilt[-1]
        waypoints = tuple(WaypointPass(float(a), float(b), float(c))
                          for a, b, c in zip(pass_t, knot_pan, knot_tilt))
        return Plan(rate_hz, t, kin.forward(pan, tilt), pan, tilt, length, dropped_roll, slowed,
                    route=f"Through {self.n - 1} waypoint{'s' if self.n > 2 else ''} without stopping, "
                          "along a smooth curve.", waypoints=waypoints)

    def _sampled(self, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        pan, tilt = self.joints_at(u)
        return self._ends_exact(pan, tilt)

    def _ends_exact(self, pan: np.ndarray, tilt: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        pan[0], tilt[0] = self.start
        pan[-1], tilt[-1] = self.pan_tab[-1], self.tilt_tab[-1]
        return pan, tilt

    def _piece(self) -> Piece:
        """The whole curve as one retiming piece: (s, pan, tilt) on a uniform grid of lam."""
        length = float(self.table.lam_deg[-1])
        m = int(min(MAX_GRID, max(64, math.ceil(length / RETIME_STEP_DEG)))) + 1
        lam = np.linspace(0.0, length, m)
        h = length / (m - 1)
        d1 = np.gradient(np.stack(self._at(lam)), h, axis=1)
        d2 = np.gradient(d1, h, axis=1)
        return Piece(length, widened(np.abs(d1)), widened(np.abs(d2)), self._at)

    def _at(self, lam: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        u = self.table.u_at_lam(lam)
        return (self.table.s_at_u(u), *self.joints_at(u))
