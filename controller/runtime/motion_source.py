"""What the engine (`engine.py`) asks of a motion source once a tick, and the commanded motion
its one stop (`braking.py`) starts from. A leaf: the engine, the stop and the sources import it."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol

from .bus_reading import BusReading

Goal = tuple[float, float]   # (pan_deg, tilt_deg)


@dataclass(frozen=True)
class Commanded:
    """The last commanded motion (finite differences of the last goals sent, one period apart)."""

    position_deg: Goal                     # (pan, tilt)
    velocity_dps: tuple[float, float]
    accel_dps2: tuple[float, float]
    period_s: float


class MotionSource(Protocol):
    """What the engine asks of a source of motion, once a tick (see the module docstring)."""

    period_s: float

    def stop_request(self, engine: Any) -> BaseException | None:
        """A stop asked for since the last tick (a token, a signal, `close()`), else None."""
    def handover(self, engine: Any) -> "MotionSource | None":
        """The source to run from this tick on instead (a live session's path and back), else None."""
    def next_goal(self, engine: Any, now_s: float) -> tuple[Goal, Any]:
        """This tick's goal through `engine.follower` (clamped), and what the tick's row needs."""
    def after_send(self, engine: Any, sent: Any) -> None:
        """While the replies are on the wire: prepare the next packet, note the latency."""
    def after_read(self, engine: Any, sent: Any, reading: BusReading | None) -> None:
        """The tick's reading (None: the read failed): arrival, state, callbacks."""
    def write_row(self, engine: Any, sent: Any, reading: Any, read_s: float) -> None:
        """The tick's trace row (through `engine.write_row`), and its progress report."""
    def done(self, engine: Any) -> bool:
        """Nothing left to send (a path's last sample; a live session at rest after a stop)."""
    def as_fault(self, err: BaseException, where: str) -> BaseException:
        """What to stop for when `err` came out of a part of a tick."""
    def rested(self, engine: Any, stopping: BaseException) -> BaseException:
        """The stop reason to raise once the head is at rest, worded with where it rests."""
