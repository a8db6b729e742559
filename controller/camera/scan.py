"""The scan after a target is lost (`camera.on_lost: scan`): a closed path through the configured
offsets (`camera.scan_offsets_deg`, pan and tilt from where the target was last seen), run at
`camera.scan_speed_dps` in joint space from the hold pose into the loop, round and round."""
from __future__ import annotations

import math
from typing import Sequence


class ScanPath:
    """The pose (pan, tilt, deg) and its joint rates (deg/s) `t_s` after the scan starts."""

    def __init__(self, start_deg: tuple[float, float], offsets_deg: Sequence[tuple[float, float]], speed_dps: float):
        self.start_deg = start_deg
        self.corners = [(start_deg[0] + dp, start_deg[1] + dt) for dp, dt in offsets_deg]
        self.speed_dps = speed_dps
        loop = list(zip(self.corners, self.corners[1:] + self.corners[:1]))
        self.loop_deg = sum(_length(a, b) for a, b in loop) if len(self.corners) > 1 else 0.0

    def at(self, t_s: float) -> tuple[float, float, float, float]:
        travelled = max(0.0, t_s) * self.speed_dps
        first = _length(self.start_deg, self.corners[0])
        if travelled < first:
            return _along(self.start_deg, self.corners[0], travelled, self.speed_dps)
        if self.loop_deg == 0.0:
            return self.corners[0][0], self.corners[0][1], 0.0, 0.0
        travelled = (travelled - first) % self.loop_deg
        for a, b in zip(self.corners, self.corners[1:] + self.corners[:1]):
            leg = _length(a, b)
            if travelled < leg:
                return _along(a, b, travelled, self.speed_dps)
            travelled -= leg
        return self.corners[0][0], self.corners[0][1], 0.0, 0.0     # rounding at the loop's end


def _length(a: tuple[float, float], b: tuple[float, float]) -> float:
    return math.hypot(b[0] - a[0], b[1] - a[1])


def _along(a: tuple[float, float], b: tuple[float, float], travelled: float,
           speed_dps: float) -> tuple[float, float, float, float]:
    leg = _length(a, b)
    if leg == 0.0:
        return b[0], b[1], 0.0, 0.0
    dp, dt = (b[0] - a[0]) / leg, (b[1] - a[1]) / leg
    return a[0] + dp * travelled, a[1] + dt * travelled, dp * speed_dps, dt * speed_dps
