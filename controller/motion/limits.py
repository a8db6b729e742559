"""What motion needs of a head: its joint limits, and the checks of samples against them.

Motion never reads the bus configuration: any object with the two joints (`pan`, `tilt`,
`joints`) and `where(key)` (the `file:line` a limit was set at, for messages) will do;
`settings.model.HeadConfig` is one.
"""
from __future__ import annotations

import math

import numpy as np

from ..geometry import kinematics as kin
from ..geometry.kinematics import JointLimits  # noqa: F401 - the limits a plan stays within

LIMIT_SLACK = 1e-9             # relative slack of the velocity / acceleration checks
PATH_SLACK_DEG = 1e-7          # a path this far past a joint limit is within it (rounding)




def within_position_limits(head: JointLimits, pan_deg: np.ndarray, tilt_deg: np.ndarray) -> bool:
    """Every angle within its joint's range, up to PATH_SLACK_DEG (rounding)."""
    slack = PATH_SLACK_DEG
    return (head.pan.min_deg - slack <= float(pan_deg.min()) and float(pan_deg.max()) <= head.pan.max_deg + slack
            and head.tilt.min_deg - slack <= float(tilt_deg.min())
            and float(tilt_deg.max()) <= head.tilt.max_deg + slack)


def clip_rounding(head: JointLimits, pan_deg: np.ndarray, tilt_deg: np.ndarray) -> None:
    """Angles accepted as within the limits up to rounding (PATH_SLACK_DEG: a look-at target's pan on
    the limit itself, computed as -270.0000000573) clipped into them exactly, in place."""
    for joint, angle in ((head.pan, pan_deg), (head.tilt, tilt_deg)):
        overshoot_deg = max(joint.min_deg - float(angle.min()), float(angle.max()) - joint.max_deg)
        if 0.0 < overshoot_deg <= PATH_SLACK_DEG:
            np.clip(angle, joint.min_deg, joint.max_deg, out=angle)


def limit_problem(head: JointLimits, pan: np.ndarray, tilt: np.ndarray, rate_hz: float,
                  check_accel: bool = True) -> str | None:
    """None when every sample is within position, velocity and (optionally) acceleration limits;
    else the message naming the first limit broken."""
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


def excess(head: JointLimits, pan: np.ndarray, tilt: np.ndarray, rate_hz: float, check_accel: bool) -> float:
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
