"""The sentences a plan's summary uses (`Plan.route`) when a path leaves the great circle."""
from __future__ import annotations

from ..geometry import kinematics as kin
from .limits import JointLimits
from .paths import Path

SAME_DIRECTION = "the same direction at other joint angles"


def route_note(path: Path, reason: str) -> str:
    """One sentence for the summary: the joint-space path, and the tilt range it keeps to."""
    pan, tilt = path.pan_deg, path.tilt_deg
    lo_pan, hi_pan = sorted((float(pan[0]), float(pan[-1])))
    through = " through 0" if lo_pan < 0.0 < hi_pan else ""
    kind = "Long way round" if hi_pan - lo_pan > 180.0 else "Joint-space path"
    return (f"{kind} ({reason}): pan {'unwinds' if through else 'turns'} from {pan[0]:.1f} to {pan[-1]:.1f} deg"
            f"{through} in a straight joint-space line; tilt stays within {tilt.min():.1f}..{tilt.max():.1f} deg "
            f"(the boresight leaves the great circle).")


def requested_joint_line_note(from_pan: float, from_tilt: float, end_pose) -> str:
    """The summary of a joint-space line the user asked for (path: joint)."""
    return (f"Joint-space line (path: joint): pan {from_pan:.1f} -> {end_pose[0]:.1f} deg and tilt "
            f"{from_tilt:.1f} -> {end_pose[1]:.1f} deg in a straight line, arriving together "
            f"(the boresight leaves the great circle).")


def blocked_reason(head: JointLimits, candidates: list[Path], end_pose, cost) -> str:
    """Why the short great-circle arc was not taken (`cost` ranks the candidates), for the route note."""
    if not candidates:     # pragma: no cover - tracking without an end pose always gives a path
        return "no short great-circle arc"
    nearest = min(candidates, key=cost)
    if nearest.within_limits(head):
        return (f"the short great-circle arc ends at pan {nearest.pan_deg[-1]:.1f} deg, "
                f"not the requested {end_pose[0]:.1f} deg")
    for joint, angle in ((head.pan, nearest.pan_deg), (head.tilt, nearest.tilt_deg)):
        problem = kin.limit_violation(joint, float(angle.max())) or kin.limit_violation(joint, float(angle.min()))
        if problem:
            return f"the short great-circle arc would leave the joint limits: {problem}"
    return "the short great-circle arc leaves the joint limits"    # pragma: no cover - one of the two does
