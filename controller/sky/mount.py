"""A sky direction as the head's joints: az/el -> pan/tilt through the `rotator:` section's
convention (geometry/azimuth.py's RotatorFrame: bearing `az` is pan `north_pan_deg - az`), in
one of two branches. Pure.

- normal: tilt = el, pan = north_pan_deg - az (the turn nearest a reference pan);
- flipped (over the top): tilt = 180 - el, pan 180 deg away, when the tilt range passes 90 deg.
Joint rates follow from the az/el rates: pan = -az rate; tilt = el rate (normal) or -el rate
(flipped). Near the zenith the az rate, so the pan rate, grows as 1/cos(el): the keyhole.
"""
from __future__ import annotations

from dataclasses import dataclass

from ..geometry.azimuth import OutOfRange, RotatorFrame
from ..settings.model import HeadConfig
from .direction import SkyDirection

HORIZON_DEG = 0.0


@dataclass(frozen=True)
class JointAim:
    pan_deg: float
    tilt_deg: float
    pan_rate_dps: float
    tilt_rate_dps: float
    flipped: bool


class SkyMount:
    def __init__(self, head: HeadConfig):
        self.frame = RotatorFrame(head)
        self.pan, self.tilt = head.pan, head.tilt
        self.can_flip = head.tilt.max_deg > 90.0

    def lowest_el_deg(self) -> float:
        """The lowest elevation tracked: the horizon, or the tilt limit when it is higher."""
        return max(HORIZON_DEG, self.tilt.min_deg)

    def aim(self, sky: SkyDirection, reference_pan_deg: float, flipped: bool) -> JointAim | None:
        """The joints for `sky` in one branch, pan nearest the reference; None when they cannot."""
        if sky.el_deg < self.lowest_el_deg() - 1e-9 or (flipped and not self.can_flip):
            return None
        az, el = (sky.az_deg + 180.0, 180.0 - sky.el_deg) if flipped else (sky.az_deg, sky.el_deg)
        try:
            pan, tilt = self.frame.joint_pose(az % 360.0, el, reference_pan_deg)
        except OutOfRange:
            return None
        if not self.tilt.min_deg - 1e-9 <= el <= self.tilt.max_deg + 1e-9:
            return None
        sign = -1.0 if flipped else 1.0
        return JointAim(pan, tilt, -sky.az_rate_dps, sign * sky.el_rate_dps, flipped)

    def best_aim(self, sky: SkyDirection, reference_pan_deg: float, flipped: bool) -> JointAim | None:
        """The branch `flipped` says, unless only the other can point there, or the other's pan is
        much nearer the reference (past the zenith on a flip pass): hysteresis of HYSTERESIS_DEG."""
        keep = self.aim(sky, reference_pan_deg, flipped)
        other = self.aim(sky, reference_pan_deg, not flipped) if self.can_flip else None
        if keep is None or other is None:
            return keep or other
        if abs(other.pan_deg - reference_pan_deg) + HYSTERESIS_DEG < abs(keep.pan_deg - reference_pan_deg):
            return other
        return keep


HYSTERESIS_DEG = 20.0
