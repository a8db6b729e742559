"""`BusReading`: both joints read back at one instant, as the control loop and its monitors
(`following_error.py`, `stale_reads.py`) see it. Its own module so the monitors name the type
without importing the loop that imports them (`drivers.head_bus.Reading` is one)."""
from __future__ import annotations

from typing import Protocol


class BusReading(Protocol):
    """Both joints read back at one instant (`drivers.head_bus.Reading`)."""

    @property
    def pan_deg(self) -> float: ...
    @property
    def tilt_deg(self) -> float: ...
    @property
    def pan_velocity_dps(self) -> float: ...
    @property
    def tilt_velocity_dps(self) -> float: ...
    @property
    def stale(self) -> bool: ...                  # this tick's read failed: some values are the last good ones
    @property
    def stale_ids(self) -> tuple[int, ...]: ...   # the servos whose values are the last good ones
