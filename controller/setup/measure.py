"""Steps 4-5 of `pantilt setup` (and of `pantilt calibrate`): the zero ("point it straight ahead
and level") and the range by hand (each end, Enter), read from the servos with torque off.

The limits are the ends a safety margin inside; every tick of them must lie in the servo's
position range (0..4095 on X-series and MX, 0..1023 on AX: the configuration refuses others), so a
range across the encoder's seam (or past an AX's 300 deg) is refused with what to do.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

from . import checks
from .answers import Question
from .ticks import scale_of, turned_deg
from .wire import Placed, SetupWire

MIN_END_DEG = 1.0                  # an end must lie beyond the zero by the margin and this much
DEFAULT_MARGIN_DEG = 2.0


@dataclass(frozen=True)
class JointSetup:
    """What the wizard learnt of one joint: its servo, zero, direction and limits."""

    name: str
    servo: Placed
    direction: int
    zero_offset_ticks: int
    min_deg: float = 0.0
    max_deg: float = 0.0


def find_zero(wire: SetupWire, pan: Placed, tilt: Placed, ask) -> tuple[int, int]:
    """(pan, tilt) ticks where the user points the head straight ahead and level."""
    def zero(text: str) -> tuple[int, int]:
        checks.enter(text)
        return wire.ticks(pan), wire.ticks(tilt)

    return ask(Question("zero", "Point the head straight ahead and level, then press Enter:"), zero)


_ENDS = {   # joint -> ((key, where, sign of the end), ...): the positive end first
    "pan": (("pan_left_end", "as far LEFT as it goes", 1), ("pan_right_end", "as far RIGHT as it goes", -1)),
    "tilt": (("tilt_up_end", "as far UP as it goes", 1), ("tilt_down_end", "as far DOWN as it goes", -1)),
}


def find_range(wire: SetupWire, joint: JointSetup, margin_deg: float, ask) -> JointSetup:
    """The joint's limits from its two ends, turned to by hand: each end `margin_deg` inside."""
    ends: dict[int, float] = {}
    for key, where, sign in _ENDS[joint.name]:
        text = f"Turn the head {where} ({joint.name}; not forced), then press Enter:"
        ends[sign] = ask(Question(key, text), _end_check(wire, joint, sign, margin_deg))
    return with_limits(joint, ends[1], ends[-1], margin_deg)


def with_limits(joint: JointSetup, max_end_deg: float, min_end_deg: float, margin_deg: float) -> JointSetup:
    """`joint` with limits `margin_deg` inside its ends, rounded inwards to 0.1 deg."""
    return JointSetup(joint.name, joint.servo, joint.direction, joint.zero_offset_ticks,
                      math.ceil((min_end_deg + margin_deg) * 10 - 1e-9) / 10,
                      math.floor((max_end_deg - margin_deg) * 10 + 1e-9) / 10)


def end_problem(joint: JointSetup, sign: int, angle_deg: float, margin_deg: float) -> str | None:
    """Why an end at `angle_deg` (the positive one for `sign` +1) will not do, or None."""
    if sign * angle_deg < margin_deg + MIN_END_DEG:
        side = "positive" if sign > 0 else "negative"
        return (f"{joint.name} is at {angle_deg:+.1f} deg; this end must be {side}, at least "
                f"{margin_deg + MIN_END_DEG:g} deg from the zero (the margin is {margin_deg:g} deg)")
    scale = scale_of(joint.servo.model)
    limit_ticks = joint.zero_offset_ticks + joint.direction * (angle_deg - sign * margin_deg) * scale.ticks_per_deg
    if not scale.min_ticks <= limit_ticks <= scale.max_ticks:
        middle = (scale.min_ticks + scale.max_ticks + 1) // 2
        where = ("the encoder's seam lies inside the range; take the horn off and put it back half a turn round"
                 if scale.wraps else "the range runs past the end of the servo's 300 deg; take the horn off "
                 "and put it back so that the range lies inside them")
        return (f"{joint.name}'s limit would be at tick {limit_ticks:.0f}, outside the servo's "
                f"{scale.min_ticks}..{scale.max_ticks}: {where} (straight ahead near tick {middle}), then run "
                "the setup again")
    return None


def joint_deg(wire: SetupWire, joint: JointSetup) -> float:
    """Where the joint is now, deg from its zero in its own direction."""
    return joint.direction * turned_deg(joint.zero_offset_ticks, wire.ticks(joint.servo), joint.servo.model)


def _end_check(wire: SetupWire, joint: JointSetup, sign: int, margin_deg: float) -> Callable[[str], float]:
    def check(text: str) -> float:
        checks.enter(text)
        angle_deg = joint_deg(wire, joint)
        problem = end_problem(joint, sign, angle_deg, margin_deg)
        if problem:
            raise ValueError(problem)
        return angle_deg
    return check


def limits_text(joints: tuple[JointSetup, ...]) -> str:
    return ", ".join(f"{j.name} {j.min_deg:+.1f}..{j.max_deg:+.1f} deg" for j in joints)


def back_inside(wire: SetupWire, joints: tuple[JointSetup, ...], ask) -> None:
    """Ask the user to bring the head back inside its new limits (a move starts nowhere else)."""
    def check(text: str) -> None:
        checks.enter(text)
        for joint in joints:
            angle_deg = joint_deg(wire, joint)
            if not joint.min_deg <= angle_deg <= joint.max_deg:
                raise ValueError(f"{joint.name} is at {angle_deg:+.1f} deg, outside its new limits "
                                 f"{joint.min_deg:+.1f}..{joint.max_deg:+.1f}; turn it back towards the middle")

    ask(Question("centred", "Turn the head back to about straight ahead, then press Enter:"), check)
