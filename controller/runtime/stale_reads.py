"""Failed read-backs, per servo: too many in a row, for long enough, stop the motion.

Per servo, because on a noisy bus the two servos' occasional failures interleave: what matters is
one servo that stopped answering, not the bus having any stale tick. Too many means
`bus.max_consecutive_failures` ticks in a row *and* SILENCE_MIN_S without a reply
(BUS_SILENCE_MIN_S when none answers): a few ticks of silence are a descheduled bus, not a lost
servo (the Bus Watchdog stops the servos meanwhile).
"""
from __future__ import annotations

from pantilt.drivers.silence import BUS_SILENCE_MIN_S, SILENCE_MIN_S

from ..errors import BusError
from ..settings.model import HeadConfig
from .bus_reading import BusReading


class StaleReadMonitor:
    """Counts each servo's failed reads in a row; `check()` returns the error to stop for."""

    def __init__(self, head: HeadConfig):
        self.head = head
        self.stale_ticks = 0
        self._consecutive: dict[object, int] = {}   # servo ID (or "bus") -> failed reads in a row
        self._since_s: dict[object, float] = {}      # servo ID -> clock time of the first

    def check(self, reading: "BusReading", now_s: float) -> BusError | None:
        if not reading.stale:
            self._consecutive.clear()
            self._since_s.clear()
            return None
        self.stale_ticks += 1
        silent: tuple[int | str, ...] = reading.stale_ids or ("bus",)   # "bus": stale, none named
        self._consecutive = {key: self._consecutive.get(key, 0) + 1 for key in silent}
        self._since_s = {key: self._since_s.get(key, now_s) for key in silent}
        limit = self.head.bus.max_consecutive_failures
        whole_bus = "bus" in silent or len(silent) >= len(self.head.joints)
        silence_min_s = BUS_SILENCE_MIN_S if whole_bus else SILENCE_MIN_S
        gone = [key for key in silent if self._consecutive[key] >= limit
                and now_s - self._since_s[key] >= silence_min_s]
        if not gone:
            return None
        ticks = max(self._consecutive[key] for key in gone)
        return BusError(f"{ticks} consecutive ticks without a reading{describe_silent(reading)}; stopped")


def describe_silent(reading: "BusReading") -> str:
    silent = reading.stale_ids
    return f" from servo {', '.join(str(s) for s in silent)}" if silent else ""
