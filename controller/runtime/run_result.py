"""What the engine (`engine.py`) needs of a bus, and what a run of it reports.

`StreamingBus` is every method and attribute the engine uses (`drivers.head_bus.HeadBus` is one,
on a real or emulated bus); `RunResult` the counters of one run, `TickInfo` what a progress
display gets after each tick of a planned path. Their own module so that the engine, its motion
sources and the loops built on it (`control_loop.py`, `live_session.py`) name them without
importing one another.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Mapping, Protocol, Sequence

from ..motion.plan import Plan
from .bus_reading import BusReading
from .stop_token import StopReason, stop_line
from .tick_stats import ErrorHistogram

# Read-back speed that counts as at rest, deg/s: above one X-series velocity unit (0.229 rpm =
# 1.37 deg/s), by which a servo holding position may flicker.
AT_REST_DPS = 2.0


class FaultCounts(Protocol):
    """One servo's transient faults since the bus was opened (`drivers.servo_bus.FaultCounters`)."""

    @property
    def retries(self) -> int: ...
    @property
    def crc_errors(self) -> int: ...
    @property
    def timeouts(self) -> int: ...


class StreamingBus(Protocol):
    """The bus the engine drives: everything it calls and reads (`drivers.head_bus.HeadBus`)."""

    @property
    def counters(self) -> Mapping[int, FaultCounts]: ...   # servo ID -> its faults, for the `# stop:` line

    def set_tick_period_s(self, period_s: float) -> None:
        """Goals come every `period_s` from now on (the Bus Watchdog is armed to outlast a few)."""
    def write_goal_deg(self, pan_deg: float, tilt_deg: float) -> None:
        """Send both goals (this tick's read request goes out with them)."""
    def prepare_goal_deg(self, pan_deg: float, tilt_deg: float) -> None:
        """Build the next `write_goal_deg(pan_deg, tilt_deg)` ahead, while replies are on the wire."""
    def read_present(self, deadline_s: float | None = None) -> BusReading:
        """This tick's reading, re-reads fitting before `deadline_s`; raises BusError."""
    def lag_cause(self, servo_id: int) -> str:
        """Why a servo may not follow its goals, as read from it (after a following error)."""


@dataclass(frozen=True)
class TickInfo:
    """What the progress display needs after each tick."""

    index: int
    total: int
    t_s: float
    pan_cmd_deg: float
    tilt_cmd_deg: float
    step: int | None
    stopping: bool


ProgressSink = Callable[[TickInfo], None]


@dataclass
class RunResult:
    """Counters of one run; `period_errors` holds |actual - planned| tick start times (s), in
    bounded memory however long the run."""

    ticks_sent: int = 0
    ticks_late: int = 0
    stale_ticks: int = 0
    stop_reason: StopReason = StopReason.DONE
    stop_detail: str = ""                  # a fault's message (the trace prints `fault: <detail>`)
    ticks_held: int = 0                    # ticks whose goal the step clamp held back (goal_limiter.py)
    settled: bool = False
    final_reading: BusReading | None = None
    arrived_after_s: float | None = None   # last run: from its start to the read-back settling
    period_errors: ErrorHistogram = field(default_factory=ErrorHistogram)
    plan: Plan | None = None               # the plan run (set by the session)

    @property
    def stop_text(self) -> str:
        """The stop reason as the trace's `# stop:` line words it: `done`, `fault: <detail>`."""
        return stop_line(self.stop_reason, self.stop_detail)

    def fail(self, err: BaseException) -> None:
        self.stop_reason, self.stop_detail = StopReason.FAULT, str(err)

    @property
    def duration_s(self) -> float | None:
        """How long the move took: to the read-back settling, else the plan's duration."""
        if self.arrived_after_s is not None:
            return self.arrived_after_s
        return None if self.plan is None else self.plan.duration_s


def period_error_percentiles_ms(result: RunResult, percentiles: Sequence[float] = (50, 99)) -> list[float]:
    """Percentiles of the tick start-time error, in milliseconds (for benchmarks)."""
    return result.period_errors.percentiles_ms(percentiles)


def at_rest(reading: BusReading | None, target: tuple[float, float], tolerance_deg: float) -> bool:
    """Both joints read back within `tolerance_deg` of `target`, and at rest: a head still sweeping
    through the tolerance band (behind an `accel inf` stop, say) has not arrived."""
    if reading is None or reading.stale:
        return False
    return (abs(reading.pan_deg - target[0]) <= tolerance_deg
            and abs(reading.tilt_deg - target[1]) <= tolerance_deg
            and abs(reading.pan_velocity_dps) <= AT_REST_DPS
            and abs(reading.tilt_velocity_dps) <= AT_REST_DPS)
