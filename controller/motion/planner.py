"""Move planner: constant-angular-velocity slerp of the boresight, mapped to pan/tilt within limits.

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
from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np

from ..errors import InputValueError, TargetError
from ..geometry import kinematics as kin
from ..geometry import quaternion as quat
from ..geometry.slerp import slerp
from ..settings.model import HeadConfig
from .targets import GREAT_CIRCLE, JOINT, JointTarget, LookAtTarget, QuatTarget, RelativeTarget, Target, check_path_kind
from .time_scaling import (
    LimitedProfile,
    TrapezoidProfile,
    check_motion,
    check_positive,
    n_ticks,
    profile_samples,
    sample_chain,
)

POLE_CROSSING_DEG = 1e-6       # a great circle this close to a pole goes through it
END_MATCH_DEG = 1e-6           # a tracked path ends at the requested joint pose within this
SAME_DIRECTION_DEG = 1e-6      # boresights closer than this are one direction (far below a tick)
KNOT_STEP_DEG = 0.25           # boresight spacing of the path knots away from the poles
LIMIT_SLACK = 1e-9             # relative slack of the velocity / acceleration checks
JOINT_MARGIN = 2e-3            # retimed pieces aim this far (relative) below the joint limits: the
                               # profile meets them on its grid, the path between grid points
MAX_GRID = 20000               # lam grid points of one retimed piece, at most
PATH_SLACK_DEG = 1e-7         # a path this far past a joint limit is within it (rounding)
MAX_STRETCH = 4.0              # a retimed piece's safety-net slowing, at most (normally < 1.01)
_TAN_PHI = np.tan(np.radians(np.arange(-89.0, 89.5, 1.0)))   # knot clusters near a pole (see _knots)
_TAN_1_DEG = np.tan(np.radians(1.0))


@dataclass(frozen=True)
class Plan:
    """Samples of one move (or a joined sequence) at a fixed control rate. Degrees and seconds."""

    rate_hz: float
    t_s: np.ndarray            # (N,), t_s[0] = 0, spacing 1 / rate_hz, t_s[-1] = duration
    quat_wxyz: np.ndarray      # (N, 4) planned head orientation samples
    pan_deg: np.ndarray        # (N,) commanded joint angles, always within the joint limits
    tilt_deg: np.ndarray       # (N,)
    path_angle_deg: float      # boresight great-circle angle of the move
    dropped_roll_deg: float    # roll of a quat target the head cannot realise (0 otherwise)
    slowed: np.ndarray         # (N,) bool: slowed here to respect joint vel/acc limits (zenith)
    step: np.ndarray | None = None   # (N,) int step index, set by the sequence planner
    route: str = ""            # how the path leaves the great circle, when it does (for the summary)

    @property
    def duration_s(self) -> float:
        return float(self.t_s[-1])

    @property
    def n_samples(self) -> int:
        return int(self.t_s.shape[0])

    @property
    def peak_pan_speed_dps(self) -> float:
        return _peak_speed(self.pan_deg, self.rate_hz)

    @property
    def peak_tilt_speed_dps(self) -> float:
        return _peak_speed(self.tilt_deg, self.rate_hz)

    @property
    def boresight(self) -> np.ndarray:
        """(N, 3) boresight unit vectors of the commanded joint angles."""
        return kin.boresight(self.pan_deg, self.tilt_deg)


def _peak_speed(angle_deg: np.ndarray, rate_hz: float) -> float:
    if angle_deg.shape[0] < 2:
        return 0.0
    return float(np.max(np.abs(np.diff(angle_deg))) * rate_hz)


# --------------------------------------------------------------------------------------------
# Public entry points


def plan_move(head: HeadConfig, from_pan_deg: float, from_tilt_deg: float, target: Target, *,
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
    plan = _time_path(head, path, dropped_roll, speed_dps=speed_dps, accel_dps2=accel_dps2,
                      rate_hz=rate_hz, jerk_dps3=jerk_dps3, duration_s=duration_s)
    for joint, angle in ((head.pan, plan.pan_deg), (head.tilt, plan.tilt_deg)):
        # a path accepted as within the limits up to rounding (PATH_SLACK_DEG: a look-at target's pan
        # on the limit itself, computed as -270.0000000573) is commanded within them exactly
        overshoot_deg = max(joint.min_deg - float(angle.min()), float(angle.max()) - joint.max_deg)
        if 0.0 < overshoot_deg <= PATH_SLACK_DEG:
            np.clip(angle, joint.min_deg, joint.max_deg, out=angle)
    return plan


def resolve_target(head: HeadConfig, target: Target, from_pan_deg: float,
                   from_tilt_deg: float, path_kind: str = GREAT_CIRCLE) -> tuple[float, float, float]:
    """(pan_deg, tilt_deg, dropped_roll_deg) where a move from the given pose to `target` ends.

    The same choice `plan_move` makes (branch nearest the start, reachable along a path within the
    limits); TargetError naming the limit when unreachable.
    """
    path, dropped_roll = _choose_path(head, float(from_pan_deg), float(from_tilt_deg), target,
                                      check_path_kind(path_kind))
    return float(path.pan_deg[-1]), float(path.tilt_deg[-1]), dropped_roll


def hold_plan(head: HeadConfig, pan_deg: float, tilt_deg: float, duration_s: float,
              rate_hz: float) -> Plan:
    """A wait: the pose held for `duration_s` (rounded up to a tick; 0 gives one sample)."""
    rate_hz = check_positive("rate", rate_hz, "Hz")
    duration_s = float(duration_s)
    if not math.isfinite(duration_s) or duration_s < 0:
        raise InputValueError(f"hold duration must be a number >= 0 s, got {duration_s:g}")
    kin.check_joint_pose(head, pan_deg, tilt_deg, "hold pose")
    n = n_ticks(duration_s, rate_hz) + 1 if duration_s > 0 else 1
    pan = np.full(n, float(pan_deg))
    tilt = np.full(n, float(tilt_deg))
    return Plan(rate_hz=rate_hz, t_s=np.arange(n) / rate_hz,
                quat_wxyz=np.broadcast_to(kin.forward(pan_deg, tilt_deg), (n, 4)).copy(),
                pan_deg=pan, tilt_deg=tilt, path_angle_deg=0.0, dropped_roll_deg=0.0,
                slowed=np.zeros(n, dtype=bool))


def concatenate_plans(plans: Sequence[Plan], steps: Sequence[int] | None = None) -> Plan:
    """Plans joined back to back, time continuous; each following plan's first sample (a duplicate
    of the previous plan's last) is dropped. `steps` gives each plan's step index (else the plans'
    own `step`, else 0, 1, 2, ...). Path angle and dropped roll: sum and maximum."""
    plans = list(plans)
    if not plans:
        raise InputValueError("nothing to concatenate: no plans")
    rate_hz = plans[0].rate_hz
    for plan in plans[1:]:
        if plan.rate_hz != rate_hz:
            raise InputValueError(f"cannot join plans at {rate_hz:g} Hz and {plan.rate_hz:g} Hz")
    if steps is not None and len(steps) != len(plans):
        raise InputValueError(f"{len(steps)} step indices for {len(plans)} plans")
    parts: dict[str, list] = {name: [] for name in ("quat", "pan", "tilt", "slowed", "step")}
    for index, plan in enumerate(plans):
        begin = 0 if index == 0 else 1
        if steps is not None:
            step = np.full(plan.n_samples, int(steps[index]))
        elif plan.step is not None:
            step = np.asarray(plan.step, dtype=int)
        else:
            step = np.full(plan.n_samples, index)
        parts["quat"].append(plan.quat_wxyz[begin:])
        parts["pan"].append(plan.pan_deg[begin:])
        parts["tilt"].append(plan.tilt_deg[begin:])
        parts["slowed"].append(plan.slowed[begin:])
        parts["step"].append(step[begin:])
    pan = np.concatenate(parts["pan"])
    return Plan(rate_hz=rate_hz, t_s=np.arange(pan.shape[0]) / rate_hz,
                quat_wxyz=np.concatenate(parts["quat"]), pan_deg=pan,
                tilt_deg=np.concatenate(parts["tilt"]),
                path_angle_deg=float(sum(p.path_angle_deg for p in plans)),
                dropped_roll_deg=float(max(p.dropped_roll_deg for p in plans)),
                slowed=np.concatenate(parts["slowed"]), step=np.concatenate(parts["step"]))


def plan_stop(head: HeadConfig, pan_deg: float, tilt_deg: float, pan_velocity_dps: float,
              tilt_velocity_dps: float, rate_hz: float) -> Plan:
    """Bring each joint from its current velocity to rest (for Ctrl-C / a controlled stop).

    Each joint decelerates at its own max_accel_dps2, and the pose never leaves the limits: when a
    joint is too close to a limit to stop at max_accel_dps2 it brakes harder and stops at the limit
    (the position limit outranks the acceleration limit). Velocities above max_velocity_dps are
    taken as given. The first sample is the current pose.
    """
    rate_hz = check_positive("rate", rate_hz, "Hz")
    for name, value in (("pan", pan_deg), ("tilt", tilt_deg), ("pan velocity", pan_velocity_dps),
                        ("tilt velocity", tilt_velocity_dps)):
        if not math.isfinite(value):
            raise InputValueError(f"{name} must be finite, got {value}")
    kin.check_joint_pose(head, pan_deg, tilt_deg, "stop from")
    stops = [_stop_profile(joint, float(p), float(v))
             for joint, p, v in ((head.pan, pan_deg, pan_velocity_dps), (head.tilt, tilt_deg, tilt_velocity_dps))]
    longest_s = max(stop_s for _, _, stop_s in stops)
    n = n_ticks(longest_s, rate_hz) + 1 if longest_s > 0 else 1
    t = np.arange(n) / rate_hz
    angles = []
    for (p0, v0, stop_s), joint in zip(stops, head.joints):
        tau = np.minimum(t, stop_s)
        decel = abs(v0) / stop_s if stop_s > 0 else 0.0
        angle = p0 + v0 * tau - math.copysign(0.5 * decel, v0) * tau ** 2
        angles.append(np.clip(angle, joint.min_deg, joint.max_deg))
    pan, tilt = angles
    start = kin.boresight(pan_deg, tilt_deg)
    end = kin.boresight(pan[-1], tilt[-1])
    return Plan(rate_hz=rate_hz, t_s=t, quat_wxyz=kin.forward(pan, tilt), pan_deg=pan, tilt_deg=tilt,
                path_angle_deg=float(np.degrees(np.arccos(np.clip(np.dot(start, end), -1, 1)))),
                dropped_roll_deg=0.0, slowed=np.zeros(n, dtype=bool))


def _stop_profile(joint, p0: float, v0: float) -> tuple[float, float, float]:
    """(p0, v0, stop time) of one joint braking at its max accel, harder if a limit is near."""
    if v0 == 0.0:
        return p0, v0, 0.0
    room = (joint.max_deg - p0) if v0 > 0 else (p0 - joint.min_deg)
    decel = joint.max_accel_dps2
    if math.isinf(decel):
        return p0, v0, 0.0
    if v0 * v0 / (2.0 * decel) > room:
        decel = v0 * v0 / (2.0 * max(room, 1e-9))
    return p0, v0, abs(v0) / decel


# --------------------------------------------------------------------------------------------
# Paths: knots (boresight arc s, pan, tilt) a move passes through, before any timing


@dataclass
class _Path:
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

    def circle(self) -> tuple[list[float], list[float]]:
        """(d1, e) of the great circle the boresight follows (great-circle kind only)."""
        assert self.d1 is not None and self.e is not None, "a joint-space path has no great circle"
        return self.d1.tolist(), self.e.tolist()

    def quats_at(self, s_deg: np.ndarray, pan_deg: np.ndarray, tilt_deg: np.ndarray) -> np.ndarray:
        if self.great_circle:
            u = s_deg / self.angle_deg if self.angle_deg > 0 else np.zeros_like(s_deg)
            q = slerp(self.q1, self.q2, u)
            q[-1] = self.q2
            return q
        return kin.forward(pan_deg, tilt_deg)

    def within_limits(self, head: HeadConfig) -> bool:
        slack = PATH_SLACK_DEG
        return (head.pan.min_deg - slack <= float(self.pan_deg.min())
                and float(self.pan_deg.max()) <= head.pan.max_deg + slack
                and head.tilt.min_deg - slack <= float(self.tilt_deg.min())
                and float(self.tilt_deg.max()) <= head.tilt.max_deg + slack)

    def joint_travel(self) -> float:
        return float(np.sum(np.abs(np.diff(self.pan_deg))) + np.sum(np.abs(np.diff(self.tilt_deg))))


def _target_geometry(head: HeadConfig, from_pan: float, from_tilt: float, target: Target):
    """(boresight d2, final joint pose or None when free, dropped roll deg)."""
    if isinstance(target, RelativeTarget):
        target = JointTarget(from_pan + target.dpan_deg, from_tilt + target.dtilt_deg)
    if isinstance(target, JointTarget):
        kin.check_joint_pose(head, target.pan_deg, target.tilt_deg)
        return kin.boresight(target.pan_deg, target.tilt_deg), (target.pan_deg, target.tilt_deg), 0.0
    if isinstance(target, QuatTarget):
        q = quat.normalize(np.array(target.wxyz))
        return quat.boresight_of(q), None, kin.dropped_roll_deg(q)
    if isinstance(target, LookAtTarget):
        return np.array(target.direction, dtype=float), None, 0.0
    raise InputValueError(f"unknown target {target!r}")


def _choose_path(head: HeadConfig, from_pan: float, from_tilt: float, target: Target,
                 path_kind: str = GREAT_CIRCLE) -> tuple[_Path, float]:
    """The short great-circle arc when it stays within the limits and ends at the requested joint pose,
    else a straight line in joint space (never the long way round the great circle: its boresight
    can dip far below both ends; the joint line keeps tilt between the two ends' tilts).
    `path_kind` "joint": the joint-space line, asked for."""
    for name, value in (("start pan", from_pan), ("start tilt", from_tilt)):
        if not math.isfinite(value):
            raise InputValueError(f"{name} must be a finite number, got {value}")
    kin.check_joint_pose(head, from_pan, from_tilt, "start")
    d2, end_pose, dropped_roll = _target_geometry(head, from_pan, from_tilt, target)
    if end_pose is None:
        # fail early with the limit's name when no pose at all points there
        nearest = kin.nearest_solution(head, d2, from_pan, from_tilt)
        if path_kind == JOINT:
            end_pose = nearest
    if path_kind == JOINT:
        return _requested_joint_line(head, from_pan, from_tilt, end_pose), dropped_roll
    d1 = kin.boresight(from_pan, from_tilt)
    q1 = kin.forward(from_pan, from_tilt)
    cross = _cross(d1, d2)
    angle_deg = math.degrees(math.atan2(_norm(cross), float(np.dot(d1, d2))))

    if angle_deg < SAME_DIRECTION_DEG:
        if end_pose is None or (abs(end_pose[0] - from_pan) < END_MATCH_DEG
                                and abs(end_pose[1] - from_tilt) < END_MATCH_DEG):
            end = end_pose or (from_pan, from_tilt)
            return _Path(np.zeros(1), np.array([end[0]]), np.array([end[1]]), np.zeros(1, bool),
                         0.0, q1, q1), dropped_roll
        if abs(abs(from_tilt) - 90.0) < 1e-9 and abs(end_pose[1] - from_tilt) < 1e-9:
            # at the pole: turn pan in place
            return _Path(np.zeros(2), np.array([from_pan, end_pose[0]]), np.array([from_tilt, end_pose[1]]),
                         np.zeros(2, bool), 0.0, q1, q1, in_place=True), dropped_roll
        path = _joint_line(head, from_pan, from_tilt, end_pose)
        path.route = _route_note(path, "the same direction at other joint angles")
        return path, dropped_roll

    axes, arc_deg = _short_arc(d1, cross, angle_deg)
    candidates = _great_circle_variants(head, q1, d1, axes, arc_deg, from_pan, from_tilt, end_pose)
    usable = [p for p in candidates if p.within_limits(head)]
    if usable:
        return (usable[0] if len(usable) == 1 else min(usable, key=_path_cost)), dropped_roll
    if end_pose is None:
        end_pose = kin.nearest_solution(head, d2, from_pan, from_tilt)
    if not candidates:     # none ends at the requested joint pose: where would the short arc go?
        candidates = _great_circle_variants(head, q1, d1, axes, arc_deg, from_pan, from_tilt, None)
    path = _joint_line(head, from_pan, from_tilt, end_pose)
    path.route = _route_note(path, _blocked_reason(head, candidates, end_pose))
    return path, dropped_roll


def _requested_joint_line(head: HeadConfig, from_pan: float, from_tilt: float, end_pose) -> _Path:
    """path: joint: the straight joint-space line to `end_pose`, timed by the faster joint."""
    if abs(end_pose[0] - from_pan) < END_MATCH_DEG and abs(end_pose[1] - from_tilt) < END_MATCH_DEG:
        q1 = kin.forward(from_pan, from_tilt)
        return _Path(np.zeros(1), np.array([end_pose[0]]), np.array([end_pose[1]]), np.zeros(1, bool),
                     0.0, q1, q1)
    path = _joint_line(head, from_pan, from_tilt, end_pose)
    path.joint_speed = True
    path.route = (f"Joint-space line (path: joint): pan {from_pan:.1f} -> {end_pose[0]:.1f} deg and tilt "
                  f"{from_tilt:.1f} -> {end_pose[1]:.1f} deg in a straight line, arriving together "
                  f"(the boresight leaves the great circle).")
    return path


def _blocked_reason(head: HeadConfig, candidates: list[_Path], end_pose) -> str:
    """Why the short great-circle arc was not taken, for the route note."""
    if not candidates:     # pragma: no cover - tracking without an end pose always gives a path
        return "no short great-circle arc"
    nearest = min(candidates, key=_path_cost)
    if nearest.within_limits(head):
        return (f"the short great-circle arc ends at pan {nearest.pan_deg[-1]:.1f} deg, "
                f"not the requested {end_pose[0]:.1f} deg")
    for joint, angle in ((head.pan, nearest.pan_deg), (head.tilt, nearest.tilt_deg)):
        problem = kin.limit_violation(joint, float(angle.max())) or kin.limit_violation(joint, float(angle.min()))
        if problem:
            return f"the short great-circle arc would leave the joint limits: {problem}"
    return "the short great-circle arc leaves the joint limits"    # pragma: no cover - one of the two does


def _route_note(path: _Path, reason: str) -> str:
    """One sentence for the summary: the joint-space path, and the tilt range it keeps to."""
    pan, tilt = path.pan_deg, path.tilt_deg
    lo_pan, hi_pan = sorted((float(pan[0]), float(pan[-1])))
    through = " through 0" if lo_pan < 0.0 < hi_pan else ""
    kind = "Long way round" if hi_pan - lo_pan > 180.0 else "Joint-space path"
    return (f"{kind} ({reason}): pan {'unwinds' if through else 'turns'} from {pan[0]:.1f} to {pan[-1]:.1f} deg"
            f"{through} in a straight joint-space line; tilt stays within {tilt.min():.1f}..{tilt.max():.1f} deg "
            f"(the boresight leaves the great circle).")


def _path_cost(path: _Path) -> tuple[float, float]:
    # in-place pan turns are slow: prefer paths without them, then less joint travel
    return (1.0 if path.in_place else 0.0, path.joint_travel())


def _short_arc(d1: np.ndarray, cross: np.ndarray, angle_deg: float) -> tuple[list[np.ndarray], float]:
    """(candidate rotation axes, arc angle) of the short arc (`cross` = d1 x d2); for antipodal
    directions every great circle through d1 is as short: the pan-like one, then over the top."""
    norm = _norm(cross)
    if norm > 1e-9 and angle_deg < 180.0 - 1e-7:
        return [cross / norm], angle_deg
    # antipodal: any great circle through d1 works; try the pan-like one, then over the top
    z = np.array([0.0, 0.0, 1.0])
    horizontal = _cross(z, d1)
    if _norm(horizontal) < 1e-9:
        axes = [np.array([0.0, 1.0, 0.0]), np.array([1.0, 0.0, 0.0])]
    else:
        over = horizontal / _norm(horizontal)
        panlike = z - np.dot(z, d1) * d1
        panlike /= np.linalg.norm(panlike)
        axes = [panlike, over]
    axes = [a for axis in axes for a in (axis, -axis)]
    return axes, 180.0


def _great_circle_variants(head: HeadConfig, q1, d1, axes, arc_deg: float, from_pan: float,
                           from_tilt: float, end_pose) -> list[_Path]:
    """Tracked joint paths along the arc about each axis, one per way of passing each pole."""
    paths = []
    for axis in axes:
        q2 = _rotated(q1, axis, math.radians(arc_deg))
        e = _cross(axis, d1)
        s_knots, crossings = _knots(d1, e, arc_deg)
        rad = np.radians(s_knots)[:, None]
        d = np.cos(rad) * d1 + np.sin(rad) * e
        for s_pole in crossings:
            # a circle within POLE_CROSSING_DEG of a pole goes through it: its knot is the pole, so
            # the tracking turns pan in place there (else pan would swing 180 deg between two
            # knots a hair apart, which no timing of the arc can follow)
            k = int(np.searchsorted(s_knots, s_pole))
            d[k] = (0.0, 0.0, math.copysign(1.0, float(d[k, 2])))
        for path in _track_variants(head, s_knots, d, crossings, from_pan, from_tilt, end_pose):
            path.q1, path.q2, path.angle_deg, path.d1, path.e = q1, q2, arc_deg, d1, e
            paths.append(path)
    return paths


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b of two 3-vectors, in plain floats (np.cross costs ~20 us on vectors this small)."""
    ax, ay, az = a.tolist()
    bx, by, bz = b.tolist()
    return np.array([ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx])


def _norm(v: np.ndarray) -> float:
    x, y, z = v.tolist()
    return math.sqrt(x * x + y * y + z * z)


def _rotated(q: np.ndarray, axis: np.ndarray, angle_rad: float) -> np.ndarray:
    """from_axis_angle(axis, angle) * q for one quaternion, in plain floats."""
    half = 0.5 * angle_rad
    k = math.sin(half) / _norm(axis)
    w1, (x1, y1, z1) = math.cos(half), (k * c for c in axis.tolist())
    w2, x2, y2, z2 = q.tolist()
    return np.array([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
                     w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                     w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
                     w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2])


def _linspace(stop: float, n: int) -> np.ndarray:
    """np.linspace(0, stop, n + 1), the same values, without its overhead."""
    values = np.arange(n + 1) * (stop / n)
    values[-1] = stop
    return values


def _turns_in_place(ds: np.ndarray, pan: np.ndarray, tol: float, strict: bool = False) -> bool:
    """True when some knot step moves pan (> 1e-9 deg) but not the boresight (ds <= tol, < tol if strict)."""
    still = ds < tol if strict else ds <= tol
    return bool(still.any() and (still & (np.abs(pan[1:] - pan[:-1]) > 1e-9)).any())


def _knots(d1: np.ndarray, e: np.ndarray, arc_deg: float) -> tuple[np.ndarray, list[float]]:
    """Boresight arc values along d(s) = cos s d1 + sin s e: uniform, denser near the poles where
    pan turns fast; and the arc values where the circle goes through a pole."""
    n = max(8, int(math.ceil(arc_deg / KNOT_STEP_DEG)))
    knots = [_linspace(arc_deg, n)]
    crossings = []
    # elevation along the circle: z(s) = R cos(s - s_top)
    radius = math.hypot(d1[2], e[2])
    if radius > 0:
        s_top = math.degrees(math.atan2(e[2], d1[2]))
        # closest approach to the poles: asin |n_z|, n = d1 x e the circle's normal (acos(radius) is
        # the same angle but rounding leaves it ~1e-6 deg off near 0, where the pole test is made)
        (x1, y1, _), (xe, ye, _) = d1.tolist(), e.tolist()
        miss_deg = math.degrees(math.asin(min(1.0, abs(x1 * ye - y1 * xe))))
        for s_pole in (s_top, s_top + 180.0, s_top - 180.0, s_top + 360.0):
            if not (-1e-9 <= s_pole <= arc_deg + 1e-9):
                continue
            s_pole = min(max(s_pole, 0.0), arc_deg)
            if miss_deg < POLE_CROSSING_DEG:
                crossings.append(s_pole)
                knots.append(np.array([s_pole]))
                cluster = s_pole + np.degrees(np.arctan(_TAN_1_DEG * _TAN_PHI))
            else:
                # pan = s_pole + atan(tan(x)/sin(miss)) locally: 1 deg of pan between knots
                cluster = s_pole + np.degrees(np.arctan(math.tan(math.radians(min(miss_deg, 45.0))) * _TAN_PHI))
            knots.append(cluster[(cluster > 0) & (cluster < arc_deg)])
    if len(knots) == 1:
        s = knots[0]
    else:   # np.unique, without its overhead
        s = np.concatenate(knots)
        s.sort()
        s = s[np.concatenate(([True], s[1:] != s[:-1]))]
    return s, sorted(set(crossings))


def _track_variants(head: HeadConfig, s_knots: np.ndarray, d: np.ndarray, crossings: list[float],
                    from_pan: float, from_tilt: float, end_pose) -> list[_Path]:
    """Joint paths along the knots: every combination of flip / turn-left / turn-right at each pole
    crossing (including a start or end at the pole), kept if it ends at `end_pose` (when given)."""
    at_pole = np.hypot(d[:, 0], d[:, 1]) < 1e-12
    # split into segments at pole crossings (pole knots belong to both neighbours)
    cuts = sorted({int(np.searchsorted(s_knots, c)) for c in crossings})
    start_at_pole = bool(at_pole[0])
    segments = []
    begin = 0
    for cut in cuts:
        if cut > begin:
            segments.append((begin, cut))
        begin = cut
    segments.append((begin, len(s_knots) - 1))
    results = []

    def seg_angles(lo: int, hi: int):
        idx = slice(lo, hi + 1)
        p, t = kin.track(d[idx], 0.0)
        return idx, p, t

    seg_data = [seg_angles(lo, hi) for lo, hi in segments]

    def extend(k: int, pan_now: float, flipped: bool, pieces: list, in_place: bool):
        if k == len(seg_data):
            results.append((pieces, in_place, pan_now))
            return
        idx, p, t = seg_data[k]
        first_pole = at_pole[idx.start]
        options = []
        if k == 0 and not start_at_pole:
            options.append((flipped, 0.0))
        else:
            # a pole joins the previous part to this one: keep the branch (turn pan in place either
            # way), or flip branch (continuous) when the tilt range allows
            options.extend([(flipped, +1.0), (flipped, -1.0)])
            if kin.can_flip(head):
                options.append((not flipped, 0.0))
        for branch_flipped, turn in options:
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
                        continue   # no turn needed: one option is enough
                    delta = 0.0
                shift = pan_now + delta - start_ref
                this_in_place = abs(delta) > 1e-9
            bp = bp + shift
            if first_pole and len(bp) > 1:
                bp = bp.copy()
                bp[0] = bp[1]
            piece = (idx, bp, bt, branch_flipped)
            extend(k + 1, float(bp[-1]), branch_flipped, pieces + [piece], in_place or this_in_place)

    # a start beyond +-90 deg tilt is on the flipped branch already
    extend(0, from_pan, bool(abs(from_tilt) > 90.0 + 1e-9), [], False)

    paths = []
    for pieces, in_place, _ in results:
        s_list: list = []
        p_list: list = []
        t_list: list = []
        f_list: list = []
        if start_at_pole:
            s_list.append([s_knots[0]])
            p_list.append([from_pan])
            t_list.append([from_tilt])
            f_list.append([False])
        for idx, bp, bt, fl in pieces:
            s_list.append(s_knots[idx])
            p_list.append(bp)
            t_list.append(bt)
            f_list.append(np.full(len(bp), fl))
        s = np.concatenate([np.asarray(x, float) for x in s_list])
        pan = np.concatenate([np.asarray(x, float) for x in p_list])
        tilt = np.concatenate([np.asarray(x, float) for x in t_list])
        flipped = np.concatenate([np.asarray(x, bool) for x in f_list])
        # the tracked start must be the start pose (from the pole, the turn in place leads away)
        if not start_at_pole and (abs(tilt[0] - from_tilt) > 1e-6 or abs(pan[0] - from_pan) > 1e-6):
            continue
        pan[0], tilt[0] = from_pan, from_tilt
        if end_pose is not None:
            if abs(tilt[-1] - end_pose[1]) > END_MATCH_DEG:
                continue
            if abs(pan[-1] - end_pose[0]) > END_MATCH_DEG:
                if abs(abs(end_pose[1]) - 90.0) < 1e-9:
                    # ending on the pole: turn pan in place to the requested angle
                    s, pan = np.append(s, s[-1]), np.append(pan, end_pose[0])
                    tilt, flipped = np.append(tilt, end_pose[1]), np.append(flipped, flipped[-1])
                    in_place = True
                else:
                    continue
            pan[-1], tilt[-1] = end_pose
        paths.append(_Path(s, pan, tilt, flipped, float(s[-1]), in_place=in_place
                           or _turns_in_place(s[1:] - s[:-1], pan, 1e-12)))
    return paths


def _joint_line(head: HeadConfig, from_pan: float, from_tilt: float, end_pose) -> _Path:
    """Straight line in joint space (the boresight leaves the great circle)."""
    dp, dt = end_pose[0] - from_pan, end_pose[1] - from_tilt
    n = max(8, int(math.ceil(max(abs(dp), abs(dt)) / KNOT_STEP_DEG)))
    u = np.linspace(0.0, 1.0, n + 1)
    pan = from_pan + u * dp
    tilt = from_tilt + u * dt
    pan[-1], tilt[-1] = end_pose
    d = kin.boresight(pan, tilt)
    steps = np.degrees(np.arccos(np.clip(np.sum(d[1:] * d[:-1], axis=1), -1.0, 1.0)))
    s = np.concatenate([[0.0], np.cumsum(steps)])
    return _Path(s, pan, tilt, np.zeros(n + 1, bool), float(s[-1]),
                 in_place=_turns_in_place(steps, pan, 1e-9, strict=True))


# --------------------------------------------------------------------------------------------
# Timing


def _time_path(head: HeadConfig, path: _Path, dropped_roll: float, *, speed_dps, accel_dps2, rate_hz,
               jerk_dps3, duration_s) -> Plan:
    if path.s_deg.shape[0] == 1:
        q = path.quats_at(path.s_deg, path.pan_deg, path.tilt_deg)
        return Plan(rate_hz, np.zeros(1), q, path.pan_deg.copy(), path.tilt_deg.copy(), 0.0,
                    dropped_roll, np.zeros(1, bool), route=path.route)
    if not path.great_circle:
        return _time_joint_line(head, path, dropped_roll, speed_dps=speed_dps, accel_dps2=accel_dps2,
                                rate_hz=rate_hz, jerk_dps3=jerk_dps3, duration_s=duration_s)
    if not path.in_place:
        s = profile_samples(path.angle_deg, speed=speed_dps, accel=accel_dps2, rate_hz=rate_hz,
                            jerk=jerk_dps3, duration_s=duration_s)
        pan, tilt = _joints_at(path, s)
        problem = _limit_problem(head, pan, tilt, rate_hz, check_accel=math.isfinite(accel_dps2))
        if problem is None:
            q = path.quats_at(s, pan, tilt)
            return Plan(rate_hz, np.arange(s.shape[0]) / rate_hz, q, pan, tilt, path.angle_deg,
                        dropped_roll, np.zeros(s.shape[0], bool), route=path.route)
        if duration_s is not None:
            raise TargetError(f"a {duration_s:g} s move would exceed a joint limit: {problem}")
        nominal_s, nominal_v = s, np.gradient(s) * rate_hz
    else:
        if duration_s is not None:
            raise TargetError("a move that turns pan in place at the pole cannot take a fixed duration")
        nominal_s = profile_samples(max(path.angle_deg, 1e-9), speed=speed_dps, accel=accel_dps2,
                                    rate_hz=rate_hz)
        nominal_v = np.gradient(nominal_s) * rate_hz if nominal_s.shape[0] > 1 else np.zeros(1)
    return _retimed(head, path, dropped_roll, speed_dps, accel_dps2, rate_hz, nominal_s, nominal_v)


def _time_joint_line(head: HeadConfig, path: _Path, dropped_roll: float, *, speed_dps, accel_dps2, rate_hz,
                     jerk_dps3, duration_s) -> Plan:
    """A straight joint-space line timed by one profile of sigma = u * (larger joint travel), u in 0..1.

    Joint velocity and acceleration are sigma's times a constant per joint, so capping sigma's profile
    caps the joints exactly, at any control rate. The boresight's speed is sigma's times at most
    `bore` (where |tilt| is least), so speed and accel are scaled by it: the boresight never exceeds
    `speed_dps`, and reaches it where the line is nearest the horizon. A requested joint-space move
    (`path.joint_speed`) limits sigma itself, the faster joint, by `speed_dps` and `accel_dps2`.
    """
    p0, p1 = float(path.pan_deg[0]), float(path.pan_deg[-1])
    t0, t1 = float(path.tilt_deg[0]), float(path.tilt_deg[-1])
    travels = (abs(p1 - p0), abs(t1 - t0))
    travel = max(travels)
    bore = math.hypot(_max_cos_deg(t0, t1) * travels[0], travels[1]) / travel
    scale = 1.0 if path.joint_speed else bore      # the limited speed per unit of sigma's
    in_place = scale <= 1e-9
    if in_place:
        scale = 1.0     # pan turning in place at the pole: at the move's speed, as in _retimed
    v_asked = speed_dps / scale if duration_s is None else math.inf
    a_asked = accel_dps2 / scale
    v_joint = min(j.max_velocity_dps * travel / d for j, d in zip(head.joints, travels) if d > 0)
    a_joint = (min(j.max_accel_dps2 * travel / d for j, d in zip(head.joints, travels) if d > 0)
               if math.isfinite(accel_dps2) else math.inf)
    speed, accel = min(v_asked, v_joint), min(a_asked, a_joint)
    jerk = jerk_dps3 / scale if jerk_dps3 is not None else jerk_dps3
    sigma = profile_samples(travel, speed=speed, accel=accel, rate_hz=rate_hz, jerk=jerk, duration_s=duration_s)
    u = sigma / travel
    pan, tilt = p0 + u * (p1 - p0), t0 + u * (t1 - t0)
    pan[-1], tilt[-1] = p1, t1
    if duration_s is not None:
        problem = _limit_problem(head, pan, tilt, rate_hz, check_accel=math.isfinite(accel_dps2))
        if problem is not None:
            raise TargetError(f"a {duration_s:g} s move would exceed a joint limit: {problem}")
    slowed = np.zeros(sigma.shape[0], bool)
    if in_place:
        slowed[:] = True                       # pan turns in place at the pole
    elif duration_s is None and (speed < v_asked * (1 - 1e-9) or accel < a_asked * (1 - 1e-9)):
        nominal = profile_samples(travel, speed=v_asked, accel=a_asked, rate_hz=rate_hz, jerk=jerk)
        nominal_v = np.interp(sigma, nominal, np.gradient(nominal) * rate_hz)
        slowed = np.gradient(sigma) * rate_hz < 0.95 * nominal_v - 1e-3
    s = np.interp(u, np.linspace(0.0, 1.0, path.s_deg.shape[0]), path.s_deg)
    return Plan(rate_hz, np.arange(sigma.shape[0]) / rate_hz, path.quats_at(s, pan, tilt), pan, tilt,
                path.angle_deg, dropped_roll, slowed, route=path.route)


def _max_cos_deg(a_deg: float, b_deg: float) -> float:
    """max |cos t| for t between a_deg and b_deg."""
    lo, hi = sorted((a_deg, b_deg))
    if math.floor(hi / 180.0) * 180.0 >= lo:      # a multiple of 180 deg in between
        return 1.0
    return max(abs(math.cos(math.radians(lo))), abs(math.cos(math.radians(hi))))


def _joints_at(path: _Path, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Exact joint angles of the great-circle boresight at arc values `s` (no in-place segments)."""
    if not path.great_circle:
        pan = np.interp(s, path.s_deg, path.pan_deg)
        tilt = np.interp(s, path.s_deg, path.tilt_deg)
        pan[-1], tilt[-1] = path.pan_deg[-1], path.tilt_deg[-1]
        return pan, tilt
    # the boresight of slerp(q1, q2', s / angle), in closed form (the great circle)
    s_rad = np.radians(s)
    cos_s, sin_s = np.cos(s_rad), np.sin(s_rad)
    dx, dy, dz = (cos_s * a + sin_s * b for a, b in zip(*path.circle()))
    pan = np.degrees(np.arctan2(dy, dx))
    tilt = np.degrees(np.arctan2(dz, np.hypot(dx, dy)))
    if path.flipped.any():
        index = np.clip(np.searchsorted(path.s_deg, s), 0, path.s_deg.shape[0] - 1)
        flipped = path.flipped[index]
        fp, ft = kin.flip(pan, tilt)
        pan = np.where(flipped, fp, pan)
        tilt = np.where(flipped, ft, tilt)
    reference = np.interp(s, path.s_deg, path.pan_deg)
    pan += 360.0 * np.round((reference - pan) / 360.0)    # kin.unwrap_near
    # exactly on a pole the pan is undefined: take the path's
    if float(np.abs(tilt).max()) > 90.0 - 1e-9:
        pole = np.abs(np.abs(tilt) - 90.0) < 1e-9
        pan = np.where(pole, reference, pan)
    pan[0], tilt[0] = path.pan_deg[0], path.tilt_deg[0]
    pan[-1], tilt[-1] = path.pan_deg[-1], path.tilt_deg[-1]
    return pan, tilt


def _limit_problem(head: HeadConfig, pan: np.ndarray, tilt: np.ndarray, rate_hz: float,
                   check_accel: bool = True) -> str | None:
    """None when every sample is within position, velocity and (optionally) acceleration limits."""
    angles = np.array([pan, tilt], dtype=float)
    highs, lows = angles.max(axis=1).tolist(), angles.min(axis=1).tolist()
    if angles.shape[1] >= 2:
        # at rest before and after: the first and last step from / to the same pose
        steps = angles[:, 1:] - angles[:, :-1]
        speeds = (np.abs(steps).max(axis=1) * rate_hz).tolist()
        if check_accel:
            inner = np.abs(steps[:, 1:] - steps[:, :-1]).max(axis=1, initial=0.0).tolist()
            # the second differences at the ends are the first and last steps
            accels = [max(a, abs(first), abs(last)) * rate_hz ** 2
                      for a, first, last in zip(inner, steps[:, 0].tolist(), steps[:, -1].tolist())]
    for k, joint in enumerate(head.joints):
        problem = kin.limit_violation(joint, highs[k]) or kin.limit_violation(joint, lows[k])
        if problem:
            return problem
        if angles.shape[1] < 2:
            continue
        v_max = speeds[k]
        if v_max > joint.max_velocity_dps * (1 + LIMIT_SLACK) + 1e-9:
            return f"{joint.name} speed {v_max:.1f} deg/s is above its limit {joint.max_velocity_dps:g} deg/s"
        if check_accel:
            accel = accels[k]
            if accel > joint.max_accel_dps2 * (1 + 1e-6) + 1e-6:
                return (f"{joint.name} acceleration {accel:.1f} deg/s^2 is above its limit "
                        f"{joint.max_accel_dps2:g} deg/s^2")
    return None


def _retimed(head: HeadConfig, path: _Path, dropped_roll: float, speed_dps: float, accel_dps2: float,
             rate_hz: float, nominal_s: np.ndarray, nominal_v: np.ndarray) -> Plan:
    """Time the great-circle path under every velocity / acceleration limit, slowed only where needed.

    The path is cut into pieces at its turns in place (corners in joint space, where the joints must
    be at rest); each piece is timed from rest to rest by time_scaling.LimitedProfile on its exact
    geometry (_Piece), and the samples are the exact path at the profile's lam(t), not an
    interpolation of knots: the joint trajectory is continuous in velocity with bounded acceleration,
    so its finite differences meet the limits at any control rate.
    """
    inf = math.isinf(accel_dps2)
    margin = 1.0 - JOINT_MARGIN
    v_max = [speed_dps, head.pan.max_velocity_dps * margin, head.tilt.max_velocity_dps * margin]
    a_max = [accel_dps2, math.inf if inf else head.pan.max_accel_dps2 * margin,
             math.inf if inf else head.tilt.max_accel_dps2 * margin]
    # A turn in place spins the camera's image about a boresight that stays put: pan turns no faster
    # than the move's speed and acceleration, as the boresight would move (not at the joint's limit).
    turn_speed, turn_accel = min(v_max[1], speed_dps), min(a_max[1], accel_dps2)
    pieces = _pieces(path)
    profiles = [TrapezoidProfile(piece.length, turn_speed, turn_accel) if piece.in_place
                else LimitedProfile.from_derivatives(piece.length, piece.d1, piece.d2, v_max, a_max)
                for piece in pieces]
    stretch = 1.0
    for _ in range(12):
        index, lam = sample_chain(profiles, rate_hz, stretch)
        s, pan, tilt = np.empty_like(lam), np.empty_like(lam), np.empty_like(lam)
        for k, piece in enumerate(pieces):
            chosen = index == k
            if chosen.any():
                s[chosen], pan[chosen], tilt[chosen] = piece.at(lam[chosen])
        pan[0], tilt[0], s[0] = path.pan_deg[0], path.tilt_deg[0], path.s_deg[0]
        pan[-1], tilt[-1], s[-1] = path.pan_deg[-1], path.tilt_deg[-1], path.s_deg[-1]
        ratio = _excess(head, pan, tilt, rate_hz, check_accel=not inf)
        if ratio <= 1.0:
            break
        # a safety net: the pieces keep JOINT_MARGIN in hand, so this is rare and a fraction of a percent
        stretch *= 1.001 * ratio
        if stretch > MAX_STRETCH:
            break     # the timing does not fit the path: refuse rather than sample it ever slower
    if ratio > 1.0:  # pragma: no cover - the stretch converges; refuse rather than exceed a limit
        raise TargetError(f"cannot time this move within the joint limits: "
                          f"{_limit_problem(head, pan, tilt, rate_hz, not inf)}")
    speed = np.gradient(s) * rate_hz if s.shape[0] > 1 else np.zeros(1)
    nominal = np.interp(s, nominal_s, nominal_v) if nominal_s.shape[0] > 1 else np.zeros_like(s)
    joint_speed = np.hypot(np.gradient(pan), np.gradient(tilt)) * rate_hz if s.shape[0] > 1 else speed
    # slower than the unconstrained profile would be here, or turning in place at the pole
    slowed = (speed < 0.95 * nominal - 1e-3) | ((speed < 1e-6) & (joint_speed > 1e-6))
    q = path.quats_at(s, pan, tilt)
    return Plan(rate_hz, np.arange(s.shape[0]) / rate_hz, q, pan, tilt, path.angle_deg, dropped_roll, slowed,
                route=path.route)


@dataclass
class _Piece:
    """One stretch of a path between rests: |dc/dlam|, |d2c/dlam2| of c = (s, pan, tilt) on a uniform
    lam grid over 0..length (each the largest of its grid neighbours', so a cell's worst is seen
    from both ends), and `at(lam) -> (s, pan, tilt)`, the exact path."""

    length: float
    d1: np.ndarray
    d2: np.ndarray
    at: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]]
    in_place: bool = False     # a turn of pan at the pole, the boresight at rest


def _pieces(path: _Path) -> list[_Piece]:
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


def _turn_piece(path: _Path, lo: int, hi: int) -> _Piece:
    s0, p0, t0, p1 = path.s_deg[lo], path.pan_deg[lo], path.tilt_deg[lo], path.pan_deg[hi]
    sign = 1.0 if p1 >= p0 else -1.0

    def at(lam):
        return np.full_like(lam, s0), p0 + sign * lam, np.full_like(lam, t0)

    m = 65
    d1 = np.zeros((3, m))
    d1[1] = 1.0
    return _Piece(abs(p1 - p0), d1, np.zeros((3, m)), at, in_place=True)


def _arc_piece(path: _Path, lo: int, hi: int) -> _Piece:
    """An arc s_a..s_b of the great circle, parametrised by lam = integral of max(|ds|, |dpan|).

    With psi the azimuth along the circle, measured from its point nearest the pole (tan psi = tan u /
    sin(miss), u = s - s_top): dpsi/ds = sin(miss) / cos^2(tilt). Where that is below 1, lam runs
    with s; where above (near the poles, where pan swings), lam runs with psi, i.e. with pan. Both are
    closed form both ways, and dlam/ds is continuous (1 at the switch), so the path is smooth in lam
    and one degree of lam moves no joint more than about one degree.
    """
    s_k, pan_k, tilt_k, flip_k = (a[lo:hi + 1] for a in (path.s_deg, path.pan_deg, path.tilt_deg, path.flipped))
    (x1, y1, z1), (xe, ye, ze) = path.circle()
    sin_miss = min(1.0, abs(x1 * ye - y1 * xe))
    meridian = math.degrees(math.asin(sin_miss)) < POLE_CROSSING_DEG     # through a pole: pan stays put
    s_top = math.degrees(math.atan2(ze, z1))
    u_switch = 0.0 if meridian else math.degrees(math.acos(1.0 / math.sqrt(1.0 + sin_miss)))
    s_a, s_b = float(s_k[0]), float(s_k[-1])
    knots = [s_a, s_b]
    if u_switch > 0.0:
        for k in range(math.floor((s_a - s_top - u_switch) / 180.0), math.ceil((s_b - s_top + u_switch) / 180.0) + 1):
            knots += [b for b in (s_top + 180.0 * k - u_switch, s_top + 180.0 * k + u_switch) if s_a < b < s_b]
    bounds = np.array(sorted(knots))
    middle = (bounds[:-1] + bounds[1:]) / 2.0 - s_top
    near_pole = np.abs(middle - 180.0 * np.round(middle / 180.0)) < u_switch
    psi_lo = _azimuth_deg(bounds[:-1] - s_top, sin_miss)
    lengths = np.where(near_pole, _azimuth_deg(bounds[1:] - s_top, sin_miss) - psi_lo, np.diff(bounds))
    lam_bounds = np.concatenate([[0.0], np.cumsum(lengths)])
    pan_still = float(pan_k[int(np.argmax(np.abs(np.abs(tilt_k) - 90.0)))])

    def s_at(lam):
        j = np.clip(np.searchsorted(lam_bounds, lam, side="right") - 1, 0, bounds.shape[0] - 2)
        rest = lam - lam_bounds[j]
        s = bounds[j] + rest
        swing = near_pole[j]
        if swing.any():
            s[swing] = s_top + _arc_deg(psi_lo[j[swing]] + rest[swing], sin_miss)
        return np.clip(s, bounds[j], bounds[j + 1])

    def joints(s):
        rad = np.radians(s)
        cos_s, sin_s = np.cos(rad), np.sin(rad)
        dx, dy, dz = cos_s * x1 + sin_s * xe, cos_s * y1 + sin_s * ye, cos_s * z1 + sin_s * ze
        pan = np.full_like(s, pan_still) if meridian else np.degrees(np.arctan2(dy, dx))
        tilt = np.degrees(np.arctan2(dz, np.hypot(dx, dy)))
        flipped = flip_k[np.clip(np.searchsorted(s_k, s), 0, s_k.shape[0] - 1)]
        if flipped.any():
            flipped_pan, flipped_tilt = kin.flip(pan, tilt)
            pan = pan if meridian else np.where(flipped, flipped_pan, pan)
            tilt = np.where(flipped, flipped_tilt, tilt)
        # the knots' branch: whole turns of pan, and the flipped tilt's continuation past the horizon
        pan = pan + 360.0 * np.round((np.interp(s, s_k, pan_k) - pan) / 360.0)
        tilt = tilt + 360.0 * np.round((np.interp(s, s_k, tilt_k) - tilt) / 360.0)
        return pan, tilt

    def at(lam):
        s = s_at(lam)
        return (s, *joints(s))

    length = float(lam_bounds[-1])
    step_deg = min(0.1, max(0.02, math.degrees(math.sqrt(sin_miss)) / 10.0))
    m = int(min(MAX_GRID, max(64, math.ceil(length / step_deg)))) + 1
    lam = np.linspace(0.0, length, m)
    h = length / (m - 1)
    d1 = np.gradient(np.stack(at(lam)), h, axis=1)
    d2 = np.gradient(d1, h, axis=1)
    return _Piece(length, _widened(np.abs(d1)), _widened(np.abs(d2)), at)


def _azimuth_deg(u_deg: np.ndarray, sin_miss: float) -> np.ndarray:
    """psi with tan psi = tan u / sin_miss, continuous in u (|psi - u| < 90 deg)."""
    u = np.radians(u_deg)
    psi = np.degrees(np.arctan2(np.sin(u), sin_miss * np.cos(u)))
    return psi + 360.0 * np.round((u_deg - psi) / 360.0)


def _arc_deg(psi_deg: np.ndarray, sin_miss: float) -> np.ndarray:
    """u with tan u = sin_miss tan psi: the inverse of _azimuth_deg."""
    psi = np.radians(psi_deg)
    u = np.degrees(np.arctan2(sin_miss * np.sin(psi), np.cos(psi)))
    return u + 360.0 * np.round((psi_deg - u) / 360.0)


def _widened(rows: np.ndarray) -> np.ndarray:
    """Each value the largest of itself and its two neighbours (per row)."""
    wide = rows.copy()
    np.maximum(wide[:, 1:], rows[:, :-1], out=wide[:, 1:])
    np.maximum(wide[:, :-1], rows[:, 1:], out=wide[:, :-1])
    return wide


def _excess(head: HeadConfig, pan: np.ndarray, tilt: np.ndarray, rate_hz: float, check_accel: bool) -> float:
    """How much slower (time factor) the samples must become to meet every limit; <= 1 when they do."""
    worst = 0.0
    for joint, angle in ((head.pan, pan), (head.tilt, tilt)):
        if angle.shape[0] < 2:
            continue
        padded = np.concatenate([[angle[0]], angle, [angle[-1]]]) if check_accel else angle
        velocity = np.max(np.abs(np.diff(padded))) * rate_hz
        worst = max(worst, velocity / (joint.max_velocity_dps * (1 + LIMIT_SLACK)))
        if check_accel:
            accel = np.max(np.abs(np.diff(padded, 2))) * rate_hz ** 2
            worst = max(worst, math.sqrt(accel / (joint.max_accel_dps2 * (1 + 1e-6))))
    return worst
