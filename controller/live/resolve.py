"""A live target command -> the joint setpoint the generator runs to.

- Pan is a direction: a joint target's pan takes the whole-turn equivalent within the pan range
  nearest the reference pose (the short way; at +-180 deg never a needless full turn).
- A direction (look_at, quat) takes the joint solution nearest the reference, the flipped one when
  the tilt range allows and it is nearer, as `move-to` does. The reference is the current setpoint
  when there is one, so a tracked target stays on one branch; else the commanded pose.
- A target beyond the joint limits is clamped to the nearest reachable pose, and said so
  (`Resolved.clamped_note`).
- The target's motion: joint rates as given (tilt rate mirrored on the flipped branch), or the
  boresight's angular velocity turned into joint rates at the chosen pose. Near the zenith that
  pan rate grows without bound: the generator caps it at the joint's limit, so the head lags and
  catches up.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..geometry import kinematics as kin
from ..motion.targets import JointTarget, RelativeTarget, target_boresight
from .commands import TargetCommand
from .generator import Setpoint


@dataclass(frozen=True)
class Resolved:
    setpoint: Setpoint
    clamped_note: str | None = None     # "pan 200.0 deg is beyond the pan limit 180 deg", ...


def resolve(head: kin.JointLimits, command: TargetCommand, reference: tuple[float, float]) -> Resolved:
    """The setpoint for `command`, chosen near `reference` = (pan_deg, tilt_deg)."""
    target = command.target
    ref_pan, ref_tilt = reference
    flipped = False
    if isinstance(target, RelativeTarget):
        pan, tilt = ref_pan + target.dpan_deg, ref_tilt + target.dtilt_deg
    elif isinstance(target, JointTarget):
        pan, tilt = nearest_turn(head, target.pan_deg, ref_pan), target.tilt_deg
    else:
        direction = target_boresight(target)
        found = kin.solutions(head, direction)
        if found:
            pan, tilt = min(found, key=lambda p: (max(abs(p[0] - ref_pan), abs(p[1] - ref_tilt)),
                                                   abs(p[0] - ref_pan) + abs(p[1] - ref_tilt)))
            flipped = abs(tilt) > 90.0
        else:
            principal_pan, tilt = (float(a) for a in kin.principal_angles(direction))
            pan = nearest_turn(head, principal_pan, ref_pan)
    note = _beyond(head, pan, tilt)
    pan, tilt = _clamp(head.pan, pan), _clamp(head.tilt, tilt)
    pan_rate, tilt_rate = command.pan_rate_dps, command.tilt_rate_dps
    if command.omega_dps is not None:
        pan_rate, tilt_rate = joint_rates_dps(pan, tilt, command.omega_dps)
    elif flipped:
        tilt_rate = -tilt_rate
    return Resolved(Setpoint(pan, tilt, pan_rate, tilt_rate), note)


def nearest_turn(head: kin.JointLimits, pan_deg: float, reference_deg: float) -> float:
    """`pan_deg` + 360 k nearest `reference_deg` within the pan range (else nearest the range)."""
    candidates = [pan_deg + 360.0 * k for k in range(-3, 4)]
    inside = [p for p in candidates if head.pan.contains(p, 1e-9)]
    if inside:
        return min(inside, key=lambda p: abs(p - reference_deg))
    return min(candidates, key=lambda p: abs(_clamp(head.pan, p) - p))


def joint_rates_dps(pan_deg: float, tilt_deg: float, omega_dps) -> tuple[float, float]:
    """Joint rates that turn the boresight at (pan, tilt) with angular velocity `omega_dps`
    (deg/s, base frame): d' = omega x d, resolved into pan and tilt (the flipped branch included:
    its tilt is past +-90, where cos tilt changes sign)."""
    d = kin.boresight(pan_deg, tilt_deg)
    d_dot = np.cross(np.radians(np.asarray(omega_dps, dtype=float)), d)
    p, t = math.radians(pan_deg), math.radians(tilt_deg)
    # d(boresight)/d(tilt), a unit vector on any branch and at the poles too: the tilt rate is the
    # motion's component along it
    along_tilt = (-math.sin(t) * math.cos(p), -math.sin(t) * math.sin(p), math.cos(t))
    tilt_rate = float(np.dot(d_dot, along_tilt))
    horizontal_sq = d[0] * d[0] + d[1] * d[1]
    if horizontal_sq < 1e-12:   # on the zenith / nadir pan is undefined: only tilt can follow
        return 0.0, math.degrees(tilt_rate)
    pan_rate = (d[0] * d_dot[1] - d[1] * d_dot[0]) / horizontal_sq
    return math.degrees(pan_rate), math.degrees(tilt_rate)


def _beyond(head: kin.JointLimits, pan: float, tilt: float) -> str | None:
    problems = [f"{joint.name} {angle:.1f} deg is beyond its limits {joint.min_deg:g}..{joint.max_deg:g} deg"
                for joint, angle in ((head.pan, pan), (head.tilt, tilt)) if not joint.contains(angle, 1e-9)]
    return "; ".join(problems) or None


def _clamp(joint, angle: float) -> float:
    return min(max(angle, joint.min_deg), joint.max_deg)
