"""Following-error check: a joint whose read-back stops following its command is noticed.

A servo that refuses goals (its Bus Watchdog expired, its torque was switched off, a latched
shutdown) or cannot reach them (an obstruction, an overload, a Velocity Limit below the plan) reads
back further and further from the commanded path while the loop streams on. `FollowingMonitor`
sees it: a joint whose read-back stays more than `motion.following_tolerance_deg` from its command
for `motion.following_timeout_s` is reported (`Lag`), and the loop stops the move.

A tick's read is taken just after its goal went out, so a joint in motion reads about where the
previous goal put it; the error is therefore the distance from the read-back to the span between
the previous and this tick's goals, not to this goal (at a low control rate a fast move steps
many degrees per tick, and that is not lagging).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from ..settings.model import HeadConfig
from .bus_reading import BusReading


@dataclass(frozen=True)
class Lag:
    """A joint beyond the following tolerance for the following timeout."""

    joint: str
    servo_id: int
    measured_deg: float
    commanded_deg: float
    error_deg: float
    for_s: float


def following_error_deg(measured_deg: float, previous_cmd_deg: float, cmd_deg: float) -> float:
    """Distance from `measured_deg` to the span between the previous and the current command, deg."""
    low, high = min(previous_cmd_deg, cmd_deg), max(previous_cmd_deg, cmd_deg)
    return max(low - measured_deg, measured_deg - high, 0.0)


class FollowingMonitor:
    """Per joint: since when its read-back has been beyond the tolerance (None: it follows)."""

    def __init__(self, head: HeadConfig):
        self.head = head
        self.tolerance_deg = head.motion.following_tolerance_deg
        self.timeout_s = head.motion.following_timeout_s
        self._beyond_since_s: dict[str, float | None] = {j.name: None for j in head.joints}

    def reset(self) -> None:
        """Forget every joint's lag (after a stop: the deceleration is not checked)."""
        self._beyond_since_s = {name: None for name in self._beyond_since_s}

    def check(self, now_s: float, previous_cmd: tuple[float, float], cmd: tuple[float, float],
              reading: BusReading | None) -> Lag | None:
        """The first joint lagging for the timeout by `now_s` (time.monotonic()), else None.
        Values of a stale reading are the last good ones: they neither start nor clear a lag."""
        if reading is None:
            return None
        stale_ids = set(reading.stale_ids)
        all_stale = reading.stale and not stale_ids
        measured = (reading.pan_deg, reading.tilt_deg)
        for index, joint in enumerate(self.head.joints):
            if all_stale or joint.servo_id in stale_ids or not math.isfinite(measured[index]):
                continue
            error_deg = following_error_deg(measured[index], previous_cmd[index], cmd[index])
            if error_deg <= self.tolerance_deg:
                self._beyond_since_s[joint.name] = None
                continue
            since_s = self._beyond_since_s[joint.name]
            if since_s is None:
                self._beyond_since_s[joint.name] = now_s
            elif now_s - since_s >= self.timeout_s:
                return Lag(joint.name, joint.servo_id, measured[index], cmd[index], error_deg, now_s - since_s)
        return None

    def describe(self, lag: Lag, cause: str) -> str:
        """The stop message: joint, servo, how far for how long, the settings, the likely cause."""
        where = self.head.where("motion.following_tolerance_deg")
        return (f"{lag.joint} (servo {lag.servo_id}) stopped following its command: read back "
                f"{lag.measured_deg:.1f} deg, {lag.error_deg:.1f} deg from the commanded path "
                f"({lag.commanded_deg:.1f} deg) for {lag.for_s:.2f} s (following_tolerance_deg "
                f"{self.tolerance_deg:g}, following_timeout_s {self.timeout_s:g}"
                + (f", {where}" if where else "") + f"); likely cause: {cause}; stopped")
