"""The engine's fault monitors, one for every motion source: each tick's reading is checked for a
servo that stopped answering (`stale_reads.py`) and a joint that stopped following its command
(`following_error.py`). A planned move and a live session stop for the same fault with the same
message, because it is the same check.
"""
from __future__ import annotations

from typing import Callable

from ..errors import BusError, FollowingError
from ..settings.model import HeadConfig
from .bus_reading import BusReading
from .following_error import FollowingMonitor
from .stale_reads import StaleReadMonitor


class FaultMonitors:
    """`check()` a reading; the error to stop for, or None. `lag_cause(servo_id)`: the bus's words."""

    def __init__(self, head: HeadConfig, lag_cause: Callable[[int], str]):
        self.stale = StaleReadMonitor(head)
        self.following = FollowingMonitor(head)
        self._lag_cause = lag_cause

    def check_stale(self, reading: BusReading, now_s: float) -> BusError | None:
        """Too many failed read-backs in a row for one servo (the count goes on while stopping)."""
        return self.stale.check(reading, now_s)

    def check_following(self, reading: BusReading | None, now_s: float, previous_cmd: tuple[float, float],
                        cmd: tuple[float, float]) -> FollowingError | None:
        """A joint whose read-back stopped following its command, named with the likely cause."""
        lag = self.following.check(now_s, previous_cmd, cmd, reading)
        if lag is None:
            return None
        return FollowingError(self.following.describe(lag, self._lag_cause(lag.servo_id)), lag.servo_id)
