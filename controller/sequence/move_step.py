"""Planning one move step of a sequence: its settings (the step's, else the sequence's, else the
head's), its target resolved from the move's start, the approach cap, and a cache of plans so a
repeated pattern plans each move once. A `through:` step is a move through its waypoints
(motion/through.py), with the same settings, cap and cache. Errors are `SequenceError`s at the step."""
from __future__ import annotations

import math
from dataclasses import dataclass

from ..errors import SequenceError, UsageError
from ..geometry.boresight import arc_deg, boresight
from ..motion.plan import Plan
from ..motion.planner import plan_move
from ..motion.targets import GREAT_CIRCLE, JOINT, JointTarget, RelativeTarget, Target, target_boresight
from ..motion.through import plan_through
from ..settings.model import MAX_DURATION_S, MAX_PLAN_SAMPLES, HeadConfig, JointConfig, accel_and_jerk
from .model import MoveStep, SequenceFile, Where

MAX_PASS_DURATION_S = MAX_DURATION_S   # one pass longer than this is a mistake (settings.model's one cap)


def pass_budget_s(rate_hz: float) -> float:
    """The longest one pass may take at `rate_hz`: MAX_DURATION_S, or less at a control rate whose
    samples would be more than MAX_PLAN_SAMPLES."""
    return min(MAX_PASS_DURATION_S, (MAX_PLAN_SAMPLES - 1) / rate_hz)


def too_long(step, rate_hz: float | None = None) -> SequenceError:
    budget_s = MAX_PASS_DURATION_S if rate_hz is None else pass_budget_s(rate_hz)
    if budget_s < MAX_PASS_DURATION_S:
        return step.where.error(f"one pass of the sequence is longer than {budget_s:g} s by this step: at "
                                f"{rate_hz:g} Hz that is more than {MAX_PLAN_SAMPLES:,} samples; lower the rate, "
                                "split it or use `loop: forever`")
    return step.where.error(f"one pass of the sequence is longer than {MAX_PASS_DURATION_S / 3600:g} h "
                            "by this step; split it or use `loop: forever`")


def plan_move_step(seq: SequenceFile, head: HeadConfig, step: MoveStep, pan_deg: float, tilt_deg: float,
                    rate_hz: float, is_approach: bool, cache: dict[tuple, Plan], budget_s: float) -> Plan:
    motion = head.motion
    speed_dps = first_given(step.speed_dps, seq.speed_dps, motion.speed_dps)
    accel_dps2, jerk_dps3 = accel_and_jerk((step.accel_dps2, seq.accel_dps2, motion.accel_dps2),
                                           (step.jerk_dps3, seq.jerk_dps3, motion.jerk_dps3))
    path_kind = path_kind_of(seq, step)
    duration_s = step.duration_s
    target = _resolve(head, step, pan_deg, tilt_deg)
    moves = _CachedMoves(head, pan_deg, tilt_deg, target, accel_dps2, jerk_dps3, path_kind, rate_hz, cache,
                         step.where, pose_note(step), tuple(pose.target for pose in step.through))
    # A move at least this long would not fit: refuse before the planner allocates its samples.
    slowest_dps = min(speed_dps, motion.approach_speed_dps) if is_approach else speed_dps
    if _least_duration_s(pan_deg, tilt_deg, target, slowest_dps, accel_dps2, duration_s, path_kind) > budget_s:
        raise too_long(step, rate_hz)
    if is_approach and speed_dps > motion.approach_speed_dps:
        # The approach never outruns the cap; a `duration` on it is stretched when too short.
        capped = moves.plan(motion.approach_speed_dps, None)
        if duration_s is None or duration_s < capped.duration_s:
            return capped
    return moves.plan(speed_dps, duration_s)


@dataclass
class _CachedMoves:
    """One step's move at a given speed / duration, planned once per start, target and settings
    (`cache` is shared by the whole sequence); planner errors become errors at the step."""

    head: HeadConfig
    pan_deg: float
    tilt_deg: float
    target: Target
    accel_dps2: float
    jerk_dps3: float | None
    path_kind: str
    rate_hz: float
    cache: dict[tuple, Plan]
    where: Where
    pose_note: str
    through: tuple[Target, ...] = ()     # a `through:` step's waypoints before its target

    def plan(self, speed_dps: float, duration_s: float | None) -> Plan:
        key = ("move", self.pan_deg, self.tilt_deg, self.target, speed_dps, self.accel_dps2, self.jerk_dps3,
               duration_s, self.path_kind, self.through)
        if key not in self.cache:
            self.cache[key] = self._plan_once(speed_dps, duration_s)
        return self.cache[key]

    def _plan_once(self, speed_dps: float, duration_s: float | None) -> Plan:
        try:
            if self.through:
                return plan_through(self.head, self.pan_deg, self.tilt_deg, [*self.through, self.target],
                                    speed_dps=speed_dps, accel_dps2=self.accel_dps2, rate_hz=self.rate_hz,
                                    jerk_dps3=self.jerk_dps3, duration_s=duration_s)
            return plan_move(self.head, self.pan_deg, self.tilt_deg, self.target, speed_dps=speed_dps,
                             accel_dps2=self.accel_dps2, rate_hz=self.rate_hz, jerk_dps3=self.jerk_dps3,
                             duration_s=duration_s, path_kind=self.path_kind)
        except SequenceError:
            raise
        except UsageError as err:
            raise self.where.error(f"{err}{self.pose_note}") from err


def _least_duration_s(pan_deg: float, tilt_deg: float, target, speed_dps: float, accel_dps2: float,
                      duration_s: float | None, path_kind: str = GREAT_CIRCLE) -> float:
    """A lower bound of the move's duration (the planner's path is at least the great-circle arc).
    A joint-space move times its faster joint, whose travel is at least that arc / sqrt 2 (the
    boresight moves at most sqrt 2 degrees per degree of the faster joint)."""
    if duration_s is not None:
        return duration_s
    angle_deg = arc_deg(boresight(pan_deg, tilt_deg), target_boresight(target))
    if path_kind == JOINT:
        angle_deg /= math.sqrt(2.0)
    if math.isinf(accel_dps2):
        return angle_deg / speed_dps
    if angle_deg >= speed_dps ** 2 / accel_dps2:
        return angle_deg / speed_dps + speed_dps / accel_dps2
    return 2.0 * math.sqrt(angle_deg / accel_dps2)


def path_kind_of(seq: SequenceFile, step: MoveStep) -> str:
    """How the move goes: a `through:` step always along its curve (the boresight's), whatever the
    sequence's `path:`."""
    if step.through:
        return GREAT_CIRCLE
    return first_given(step.path_kind, seq.path_kind, GREAT_CIRCLE)


def first_given(*values):
    for value in values:
        if value is not None:
            return value
    return None


def _resolve(head: HeadConfig, step: MoveStep, pan_deg: float, tilt_deg: float):
    """The target to plan: relative moves become joint targets from the move's start, checked."""
    target = step.pose.target
    if isinstance(target, RelativeTarget):
        end_pan_deg, end_tilt_deg = pan_deg + target.dpan_deg, tilt_deg + target.dtilt_deg
        for joint, start_deg, delta_deg, end_deg in ((head.pan, pan_deg, target.dpan_deg, end_pan_deg),
                                                     (head.tilt, tilt_deg, target.dtilt_deg, end_tilt_deg)):
            if not joint.contains(end_deg):
                raise step.where.error(
                    f"relative move by {joint.name} {delta_deg:+g} deg from {joint.name} {start_deg:.6g} deg "
                    f"ends at {end_deg:.6g} deg, {outside(joint, end_deg)}{pose_note(step)}")
        return JointTarget(end_pan_deg, end_tilt_deg)
    return target


def outside(joint: JointConfig, angle_deg: float) -> str:
    side = "above" if angle_deg > joint.max_deg else "below"
    limit = joint.max_deg if angle_deg > joint.max_deg else joint.min_deg
    return f"{side} the {joint.name} limit {limit:g} deg (limits {joint.min_deg:g}..{joint.max_deg:g})"


def pose_note(step: MoveStep) -> str:
    pose = step.pose
    return f" (pose `{pose.name}`, defined at line {pose.where.line})" if pose.name else ""
