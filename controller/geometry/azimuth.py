"""Azimuth and elevation (a compass bearing, up from the horizon) <-> the head's pan and tilt, through
the `rotator:` section's convention. Pure; `pantilt rotctld` (rotator/) and the sky targets (sky/) share it.

- Azimuth is a compass bearing: 0 = north, clockwise seen from above. Pan is counter-clockwise,
  so the bearing of a pan angle is `north_pan_deg - pan` (config `rotator.north_pan_deg`).
  A bearing given by a client is a direction: any whole turn of it is the same bearing (a client
  set to 0..360 and one set to -180..180 mean the same by 350 and -10); the head takes the pan
  angle within its limits nearest where it is going, so a pass across the pan range's seam never
  unwinds while one pan angle can do it.
- Azimuths are reported (`get_pos`, `dump_state`) in the configured window, -180..180 or 0..360.
- Elevation is the tilt angle. Above 90 deg (a "flip" pass: the antenna goes over the top) it is
  the flipped solution, tilt past the zenith, which the head can take only when its tilt range
  reaches that far: otherwise refused, never unwound mid-pass.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from ..settings.model import HeadConfig

# Bearings a client may send: a turn either side of 0..360 (beyond is no bearing, a typo).
MIN_BEARING_DEG = -360.0
MAX_BEARING_DEG = 720.0
_EPS_DEG = 1e-9


class OutOfRange(Exception):
    """A position the head cannot take: the text says which limit."""


@dataclass(frozen=True)
class Limits:
    min_az_deg: float
    max_az_deg: float
    min_el_deg: float
    max_el_deg: float


class RotatorFrame:
    """The conversions for one head configuration."""

    def __init__(self, head: HeadConfig):
        self.pan, self.tilt = head.pan, head.tilt
        self.north_pan_deg = head.rotator.north_pan_deg
        self.window_low_deg = 0.0 if head.rotator.azimuth == "0..360" else -180.0
        self.limits = self._limits()

    # ------------------------------------------------------------------ head -> client
    def bearing(self, pan_deg: float) -> float:
        """The compass bearing of a pan angle, in the reporting window."""
        return self._wrap(self.north_pan_deg - pan_deg)

    def azel(self, pan_deg: float, tilt_deg: float) -> tuple[float, float]:
        """(azimuth, elevation) of a joint pose, as `get_pos` reports it; a head with less than a
        turn of pan reports within its `dump_state` range where it can."""
        az = self.bearing(pan_deg)
        low, high = self.limits.min_az_deg, self.limits.max_az_deg
        if not low - _EPS_DEG <= az <= high + _EPS_DEG:
            for turn in (360.0, -360.0):
                if low - _EPS_DEG <= az + turn <= high + _EPS_DEG:
                    return az + turn, tilt_deg
        return az, tilt_deg

    def _wrap(self, az_deg: float) -> float:
        low = self.window_low_deg
        wrapped = (az_deg - low) % 360.0 + low
        return low if wrapped >= low + 360.0 else wrapped    # -1e-17 % 360 is 360.0

    def _limits(self) -> Limits:
        span = self.pan.max_deg - self.pan.min_deg
        if span >= 360.0 - _EPS_DEG:
            min_az, max_az = self.window_low_deg, self.window_low_deg + span
        else:   # the bearings the pan range covers, shifted by whole turns to start in the window
            low = self.north_pan_deg - self.pan.max_deg
            shifted = self._wrap(low)
            min_az, max_az = shifted, shifted + span
        min_el = max(self.tilt.min_deg, -90.0)
        max_el = min(self.tilt.max_deg, 180.0)
        return Limits(min_az, max_az, min_el, max_el)

    # ------------------------------------------------------------------ client -> head
    def joint_pose(self, az_deg: float, el_deg: float, reference_pan_deg: float) -> tuple[float, float]:
        """(pan, tilt) for a client's (az, el): the pan nearest `reference_pan_deg`; OutOfRange
        (with the limit) when the head cannot point there."""
        if not (math.isfinite(az_deg) and math.isfinite(el_deg)):
            raise OutOfRange("azimuth and elevation must be finite numbers")
        if not MIN_BEARING_DEG <= az_deg <= MAX_BEARING_DEG:
            raise OutOfRange(f"azimuth {az_deg:g} deg is no bearing "
                             f"(expected {MIN_BEARING_DEG:g}..{MAX_BEARING_DEG:g})")
        limits = self.limits
        if el_deg > limits.max_el_deg + _EPS_DEG:
            why = (" (above 90 deg needs the flipped solution, tilt past the zenith, which the tilt limit "
                   f"{self.tilt.max_deg:g} deg does not allow)" if el_deg > 90.0 >= limits.max_el_deg else "")
            raise OutOfRange(f"elevation {el_deg:g} deg is above the maximum {limits.max_el_deg:g} deg{why}")
        if el_deg < limits.min_el_deg - _EPS_DEG:
            raise OutOfRange(f"elevation {el_deg:g} deg is below the minimum {limits.min_el_deg:g} deg")
        pan = self.pan_for(az_deg, reference_pan_deg)
        if pan is None:
            raise OutOfRange(f"azimuth {az_deg:g} deg is outside the head's range "
                             f"{limits.min_az_deg:g}..{limits.max_az_deg:g} deg")
        return pan, min(max(el_deg, self.tilt.min_deg), self.tilt.max_deg)

    def pan_for(self, az_deg: float, reference_pan_deg: float) -> float | None:
        """The pan angle within the limits pointing at bearing `az_deg`, nearest the reference."""
        base = self.north_pan_deg - az_deg
        candidates = [base + 360.0 * k for k in range(-4, 5)]
        inside = [p for p in candidates if self.pan.min_deg - _EPS_DEG <= p <= self.pan.max_deg + _EPS_DEG]
        if not inside:
            return None
        pan = min(inside, key=lambda p: abs(p - reference_pan_deg))
        return min(max(pan, self.pan.min_deg), self.pan.max_deg)
