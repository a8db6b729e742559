"""Move planner: constant-angular-velocity slerp of the boresight, mapped to pan/tilt within limits.

This module chooses the path of a move (plan_move, resolve_target) and plans a controlled stop
off a path (plan_stop, over brake.py; a stop on a path is path_brake.py). The rest of the job
lives next to it, one module each: plan.py (the Plan type, holds, joined plans), paths.py (path
geometry: great-circle knots, joint-space lines), poles.py (the ways of passing a pole: flips and
turns in place), timing.py (timing a chosen path), retime.py (the
time-optimal retiming near the poles), route_notes.py (the sentences of `Plan.route`),
limits.py (the joint limits a plan keeps to), time_scaling.py (the profiles).

A move from joint pose (pan1, tilt1) to a target:

1. The target gives a boresight d2 (and, for joint targets, the exact final joint pose).
2. The head orientation is slerped from q1 = forward(pan1, tilt1) to q2' = shortest_arc(d1, d2) q1,
   so the boresight sweeps the great circle d1 -> d2 at constant angular speed. The planned
   orientation samples carry a roll about the boresight the head cannot realise; the joint angles
   keep the boresight and drop it. A quaternion target's own roll is dropped the same way and
   reported as `dropped_roll_deg`.
3. The arc angle follows a time scaling (trapezoid / triangle / accel = inf / ruckig S-curve, see
   time_scaling.py), sampled at the control rate; the last sample is exactly the target.
4. Joint angles: pan unwrapped continuously from the start (no needless turn across +-180).
   If that short great-circle arc cannot stay within the joint limits (or cannot end at the
   requested joint pose), the move is a straight line in joint space (pan unwinds the other way,
   tilt stays between the ends' tilts; the boresight leaves the great circle), and `Plan.route`
   says so. The long way round the great circle is never taken: it can dip far below both ends.

Over the zenith (or nadir). Near tilt = +-90 deg a constant boresight speed needs a pan rate of
speed / cos(tilt). The planner never exceeds a joint's max_velocity_dps / max_accel_dps2:
- a path exactly through the pole, with a tilt range that passes 90 deg, uses the flipped solution
  (pan + 180, 180 - tilt): pan stays put and tilt goes over the top, nothing is slowed;
- a path through the pole without that tilt range stops at the pole, turns pan by 180 deg in place
  (the boresight stays on the pole, only the camera's roll changes) and goes on; a turn in place
  (also to or from a joint pose on the pole) runs at the move's speed and acceleration applied to
  pan (the image spins at that rate), capped by the joint's limits, in closed form (a trapezoid);
- a path passing near the pole is followed exactly; pan swings round quickly, and the time scaling
  is slowed there just enough to keep both joints within their velocity and acceleration limits.
The samples where that happened are marked in `Plan.slowed`. Such a plan is the exact path (closed
form, not an interpolation of knots) under a time-optimal profile of each piece between turns in
place, so its joint velocity is continuous, its acceleration bounded between samples as well as at
them, and its duration the same at any control rate. Slowed plans use acceleration ramps
(no jerk limit inside them). With `accel = inf` only position and velocity limits are kept.

A joint-space move (`path_kind = "joint"`, asked for by the user) skips all of that: the target
becomes a joint pose (joint targets exactly; quaternion and look-at targets on the joint solution
nearest the start, roll dropped), and the move is the straight joint-space line there, timed by one
profile of the faster joint: `speed_dps` / `accel_dps2` / `jerk_dps3` are that joint's, capped by
each joint's max_velocity_dps / max_accel_dps2 (the slower joint's share of them).
"""
from __future__ import annotations

import math

import numpy as np

from ..geometry import kinematics as kin
from ..geometry import quaternion as quat
from ..geometry.boresight import boresight, cross, norm
from ..settings.numbers import check_finite, check_positive
from .limits import JointLimits, clip_rounding
from .paths import END_MATCH_DEG, POLE_CROSSING_DEG, Path, joint_line, short_arc, standing_path
from .plan import Plan, concatenate_plans, hold_plan  # noqa: F401 - re-exported: planner's old names
from .poles import great_circle_variants
from .route_notes import SAME_DIRECTION, blocked_reason, requested_joint_line_note, route_note
from .targets import (
    GREAT_CIRCLE,
    JOINT,
    JointTarget,
    QuatTarget,
    RelativeTarget,
    Target,
    check_path_kind,
    target_boresight,
)
from .time_scaling import check_motion
from .timing import time_path

__all__ = ["Plan", "concatenate_plans", "hold_plan", "plan_move", "plan_stop", "resolve_target"]

SAME_DIRECTION_DEG = 1e-6      # boresights closer than this are one direction (far below a tick)


def plan_move(head: JointLimits, from_pan_deg: float, from_tilt_deg: float, target: Target, *,
              speed_dps: float, accel_dps2: float, rate_hz: float,
              jerk_dps3: float | None = None, duration_s: float | None = None,
              path_kind: str = GREAT_CIRCLE) -> Plan:
    """Plan one move from the joint pose (from_pan_deg, from_tilt_deg) to `target`.

    `speed_dps` / `accel_dps2` / `jerk_dps3` limit the boresight's angular speed, acceleration and
    jerk (accel may be inf: no ramps; jerk None: trapezoid); with `path_kind = "joint"` (a straight
    joint-space line) they limit the faster joint instead. `duration_s` given: the move takes
    exactly that long (rounded up to a tick), speed derived; TargetError if the joint limits make
    that impossible. Raises TargetError (naming the limit) for unreachable targets and
    InputValueError for bad numbers. A zero-length move returns a 1-sample plan.
    """
    speed_dps, accel_dps2, jerk_dps3, duration_s, rate_hz = check_motion(
        speed_dps, accel_dps2, jerk_dps3, duration_s, rate_hz)
    path, dropped_roll = _choose_path(head, float(from_pan_deg), float(from_tilt_deg), target,
                                      check_path_kind(path_kind))
    plan = time_path(head, path, dropped_roll, speed_dps=speed_dps, accel_dps2=accel_dps2,
                     rate_hz=rate_hz, jerk_dps3=jerk_dps3, duration_s=duration_s)
    clip_rounding(head, plan.pan_deg, plan.tilt_deg)
    return plan


def resolve_target(head: JointLimits, target: Target, from_pan_deg: float,
                   from_tilt_deg: float, path_kind: str = GREAT_CIRCLE) -> tuple[float, float, float]:
    """(pan_deg, tilt_deg, dropped_roll_deg) where a move from the given pose to `target` ends.

    The same choice `plan_move` makes (branch nearest the start, reachable along a path within the
    limits); TargetError naming the limit when unreachable.
    """
    path, dropped_roll = _choose_path(head, float(from_pan_deg), float(from_tilt_deg), target,
                                      check_path_kind(path_kind))
    return float(path.pan_deg[-1]), float(path.tilt_deg[-1]), dropped_roll


def plan_stop(head: JointLimits, pan_deg: float, tilt_deg: float, pan_velocity_dps: float,
              tilt_velocity_dps: float, rate_hz: float, *, pan_accel_dps2: float = 0.0,
              tilt_accel_dps2: float = 0.0, jerk_dps3: float | None = None) -> Plan:
    """Bring both joints from their current velocity (and acceleration) to rest, arriving together
    (`brake.brake_joints`: within max_velocity_dps, max_accel_dps2 and `jerk_dps3`, None: no jerk
    limit). The pose never leaves the limits: a joint too close to a limit to stop within its
    acceleration brakes harder and stops on the limit (the position limit outranks the
    acceleration limit). The first sample is the current pose. A stop along a planned path is
    `path_brake.brake_on_path`."""
    rate_hz = check_positive("rate", rate_hz, "Hz")
    values = [check_finite(name, value) for name, value in (
        ("pan", pan_deg), ("tilt", tilt_deg), ("pan velocity", pan_velocity_dps),
        ("tilt velocity", tilt_velocity_dps), ("pan acceleration", pan_accel_dps2),
        ("tilt acceleration", tilt_accel_dps2))]
    kin.check_joint_pose(head, values[0], values[1], "stop from")
    # imported here: brake.py loads ruckig, which a dry run (that never stops) starts faster without
    from .brake import JointMotion, brake_joints
    states = [JointMotion(float(values[0]), float(values[2]), float(values[4])),
              JointMotion(float(values[1]), float(values[3]), float(values[5]))]
    return brake_joints(head, states, rate_hz, jerk_dps3)


# --------------------------------------------------------------------------------------------
# Path choice


def _target_geometry(head: JointLimits, from_pan: float, from_tilt: float, target: Target):
    """(boresight d2, final joint pose or None when free, dropped roll deg)."""
    if isinstance(target, RelativeTarget):
        target = JointTarget(from_pan + target.dpan_deg, from_tilt + target.dtilt_deg)
    if isinstance(target, JointTarget):
        kin.check_joint_pose(head, target.pan_deg, target.tilt_deg)
        return target_boresight(target), (target.pan_deg, target.tilt_deg), 0.0
    if isinstance(target, QuatTarget):
        q = quat.normalize(np.array(target.wxyz))
        return _on_a_pole_if_there(target_boresight(target)), None, kin.dropped_roll_deg(q)
    return _on_a_pole_if_there(target_boresight(target)), None, 0.0


def _on_a_pole_if_there(direction: np.ndarray) -> np.ndarray:
    """A direction within POLE_CROSSING_DEG of the zenith or the nadir is that pole: its pan is free
    (the path's own), not the pan of a stray 1e-10 of horizontal component, which would be a jump
    of the whole pan difference in the last tick."""
    horizontal = float(np.hypot(direction[0], direction[1]))
    if np.degrees(np.arctan2(horizontal, abs(float(direction[2])))) < POLE_CROSSING_DEG:
        return np.array([0.0, 0.0, 1.0 if direction[2] > 0 else -1.0])
    return direction


def _choose_path(head: JointLimits, from_pan: float, from_tilt: float, target: Target,
                 path_kind: str = GREAT_CIRCLE) -> tuple[Path, float]:
    """The short great-circle arc when it stays within the limits and ends at the requested joint pose,
    else a straight line in joint space (never the long way round the great circle: its boresight
    can dip far below both ends; the joint line keeps tilt between the two ends' tilts).
    `path_kind` "joint": the joint-space line, asked for."""
    for name, value in (("start pan", from_pan), ("start tilt", from_tilt)):
        check_finite(name, value)
    kin.check_joint_pose(head, from_pan, from_tilt, "start")
    d2, end_pose, dropped_roll = _target_geometry(head, from_pan, from_tilt, target)
    if end_pose is None:
        # fail early with the limit's name when no pose at all points there
        nearest = kin.nearest_solution(head, d2, from_pan, from_tilt)
        if path_kind == JOINT:
            end_pose = nearest
    if path_kind == JOINT:
        return _requested_joint_line(from_pan, from_tilt, end_pose), dropped_roll
    d1 = boresight(from_pan, from_tilt)
    d1_cross_d2 = cross(d1, d2)
    angle_deg = math.degrees(math.atan2(norm(d1_cross_d2), float(np.dot(d1, d2))))
    if angle_deg < SAME_DIRECTION_DEG:
        return _same_direction_path(from_pan, from_tilt, end_pose), dropped_roll
    return _great_circle_or_joint_line(head, from_pan, from_tilt, d1, d1_cross_d2, d2, angle_deg,
                                       end_pose), dropped_roll


def _same_direction_path(from_pan: float, from_tilt: float, end_pose) -> Path:
    """A move whose boresight does not change: none, a turn in place on the pole, or a joint line
    to the other joint angles of the same direction."""
    q1 = kin.forward(from_pan, from_tilt)
    if end_pose is None or (abs(end_pose[0] - from_pan) < END_MATCH_DEG
                            and abs(end_pose[1] - from_tilt) < END_MATCH_DEG):
        end = end_pose or (from_pan, from_tilt)
        return standing_path(end[0], end[1], q1)
    if abs(abs(from_tilt) - 90.0) < 1e-9 and abs(end_pose[1] - from_tilt) < 1e-9:
        # at the pole: turn pan in place
        return Path(np.zeros(2), np.array([from_pan, end_pose[0]]), np.array([from_tilt, end_pose[1]]),
                    np.zeros(2, bool), 0.0, q1, q1, in_place=True)
    path = joint_line(from_pan, from_tilt, end_pose)
    path.route = route_note(path, SAME_DIRECTION)
    return path


def _great_circle_or_joint_line(head: JointLimits, from_pan: float, from_tilt: float, d1, d1_cross_d2,
                                d2, angle_deg: float, end_pose) -> Path:
    """The cheapest great-circle variant within the limits, else the joint-space line (with the
    route note saying why)."""
    q1 = kin.forward(from_pan, from_tilt)
    axes, arc = short_arc(d1, d1_cross_d2, angle_deg)
    candidates = great_circle_variants(head, q1, d1, axes, arc, from_pan, from_tilt, end_pose)
    usable = [p for p in candidates if p.within_limits(head)]
    if usable:
        return usable[0] if len(usable) == 1 else min(usable, key=_path_cost)
    if end_pose is None:
        end_pose = kin.nearest_solution(head, d2, from_pan, from_tilt)
    if not candidates:     # none ends at the requested joint pose: where would the short arc go?
        candidates = great_circle_variants(head, q1, d1, axes, arc, from_pan, from_tilt, None)
    path = joint_line(from_pan, from_tilt, end_pose)
    path.route = route_note(path, blocked_reason(head, candidates, end_pose, _path_cost))
    return path


def _requested_joint_line(from_pan: float, from_tilt: float, end_pose) -> Path:
    """path: joint: the straight joint-space line to `end_pose`, timed by the faster joint."""
    if abs(end_pose[0] - from_pan) < END_MATCH_DEG and abs(end_pose[1] - from_tilt) < END_MATCH_DEG:
        return standing_path(end_pose[0], end_pose[1], kin.forward(from_pan, from_tilt))
    path = joint_line(from_pan, from_tilt, end_pose)
    path.joint_speed = True
    path.route = requested_joint_line_note(from_pan, from_tilt, end_pose)
    return path


def _path_cost(path: Path) -> tuple[float, float]:
    # in-place pan turns are slow: prefer paths without them, then less joint travel
    return (1.0 if path.in_place else 0.0, path.joint_travel())
