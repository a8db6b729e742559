"""The control loop of planned moves: a `Plan` streamed through the engine at the plan's rate.

`ControlLoop.run(plan)` runs the plan as the engine's `PathSource` (engine.py: the clock, the
tick schedule, the step clamp, the fault monitors, the stop, the trace), then holds its last
sample until the read-back settles there (`path_source.settle`).

A stop signal (SIGINT, SIGTERM, SIGHUP, SIGQUIT: `stop_signals.py`) during a run does not raise
inside the loop: it sets a flag, and the next tick switches to the braking motion (`braking.py`),
and the loop then raises `MotionInterrupted`. So does a trace that can no longer be written (a full
disk): the loop stops writing it, decelerates, and raises `OutputError`; and so does a fault (a
servo that stopped answering, a following error: `fault_monitors.py`), raised as it is. A
KeyboardInterrupt raised inside the run (no handler of pantilt's installed) brakes the same way and
goes on up. The exit policy is applied by the caller (`session.py`). A signal caught by an outer
`SignalLatch` before a run (the session holds one) stops that run before its first tick.

The bus is a `StreamingBus` (run_result.py: every method and attribute the engine uses), which
`drivers.head_bus.HeadBus` is on a real or emulated bus, and its readings `BusReading`s.
"""
from __future__ import annotations

import time
from typing import Callable

from ..errors import MotionInterrupted
from ..motion.plan import Plan
from ..settings.model import HeadConfig
from .bus_reading import BusReading
from .engine import Engine
from .path_source import PathSource, settle
from .run_result import (
    AT_REST_DPS,
    ProgressSink,
    RunResult,
    StreamingBus,
    TickInfo,
    at_rest,
    period_error_percentiles_ms,
)
from .stop_signals import SignalLatch
from .stop_token import StopReason, StopToken
from .timer_slack import tight_timer_slack
from .trace import TIMING_COLUMNS, TraceWriter

__all__ = ["AT_REST_DPS", "ControlLoop", "ProgressSink", "RunResult", "SignalLatch", "StopReason",
           "StreamingBus", "TickInfo", "period_error_percentiles_ms"]


class ControlLoop:
    """Streams one plan to the bus at the plan's rate. Use `run()` once per plan."""

    def __init__(self, head: HeadConfig, bus: StreamingBus, *, trace: TraceWriter | None = None,
                 progress: ProgressSink | None = None, with_step: bool = False,
                 sleep: Callable[[float], None] = time.sleep, clock: Callable[[], float] = time.monotonic,
                 stop_token: StopToken | None = None):
        self.head, self.bus, self.trace, self.progress = head, bus, trace, progress
        self.with_step = with_step
        self.stop_token = stop_token      # the caller's cancellation, besides any enclosing latch
        # traces opened with the timing columns (`session.py`) get them; older callers' do not
        timed = trace is not None and trace.columns[-len(TIMING_COLUMNS):] == TIMING_COLUMNS
        self.engine = Engine(head, bus, clock=clock, sleep=sleep, trace=trace, timed=timed)
        self.result = self.engine.result
        self._target: tuple[float, float] | None = None   # (pan_deg, tilt_deg) the running plan ends at
        self._settled_since_s: float | None = None   # trace time from which the read-back has stayed there

    # -- public -----------------------------------------------------------------------------------
    def run(self, plan: Plan, *, summarize: bool = True) -> RunResult:
        """Run `plan` to its end, settle on its last sample; raise on faults and signals.

        Several plans may be run one after the other on one loop (passes of a looping sequence):
        trace time and counters continue; `summarize=False` leaves the `# stop:` line to a later run.
        """
        engine = self.engine
        with SignalLatch(token=self.stop_token) as latch, tight_timer_slack():
            try:
                self._run(plan, latch)
            except BaseException as err:
                engine.flush()
                if self.result.stop_reason in (StopReason.DONE, StopReason.STOPPING):
                    self.result.fail(err)
                self._summary()  # the trace says why it ends, whatever ended it
                engine.output_error = None   # what ended the run is the error to report
                raise
        if summarize:
            self._summary()
        if engine.output_error is not None:   # the last rows: the head is already at the target
            output_error, engine.output_error = engine.output_error, None
            raise output_error
        return self.result

    def _run(self, plan: Plan, latch: SignalLatch) -> None:
        engine = self.engine
        start_s = engine.t_last_s
        self._target = (float(plan.pan_deg[-1]), float(plan.tilt_deg[-1]))
        self._settled_since_s = None
        self.result.arrived_after_s = None
        engine.begin((float(plan.pan_deg[0]), float(plan.tilt_deg[0])))   # sample 0: where the head is
        source = PathSource(plan, engine.t_last_s, with_step=self.with_step, report=self._report,
                            stop_request=lambda: _latched(latch), on_reading=self._note_arrival)
        try:
            engine.drive(source)
            if not latch.is_set and settle(engine, plan, lambda: latch.is_set, self._note_arrival,
                                           self.with_step):
                self.result.settled = True
                if self._settled_since_s is None:   # e.g. a plan that never sent a tick
                    self._settled_since_s = engine.t_last_s
        except MotionInterrupted as err:
            self.result.stop_reason = StopReason.for_stop(err.signal_number)
            raise
        except KeyboardInterrupt as err:   # not from pantilt's handlers: brake all the same, then go on
            self._brake_interrupted(source, err)
            raise
        if self.result.settled and self._settled_since_s is not None:
            self.result.arrived_after_s = self._settled_since_s - start_s   # measured (a servo may lag)
        if latch.is_set:   # during the last tick or while settling: holding the target already
            self.result.stop_reason = StopReason.for_stop(latch.signal_number)
            pan_deg, tilt_deg = engine.last_cmd
            raise MotionInterrupted(f"{latch.describe()}: decelerated to a stop at pan {pan_deg:.1f} deg, "
                                    f"tilt {tilt_deg:.1f} deg", latch.signal_number)

    def _brake_interrupted(self, source: PathSource, err: KeyboardInterrupt) -> None:
        """A KeyboardInterrupt raised while settling: decelerate from the last command (the engine
        braked already for one raised while streaming). A second one cuts the stop short."""
        engine = self.engine
        self.result.stop_reason = StopReason.INTERRUPTED
        if engine.stopping is not None:
            return
        engine.flush()
        try:
            engine.drive(engine.stop(source, err))
        except KeyboardInterrupt:
            pass

    def end_trace(self, stop_reason: StopReason, detail: str = "") -> None:
        """The trace's `# stop:` line for runs that ended between `run()`s (a next pass refused)."""
        self.result.stop_reason, self.result.stop_detail = stop_reason, detail
        self._summary()

    @property
    def trace_time_s(self) -> float:
        """Trace time of the last sample sent (0 before the first)."""
        return self.engine.t_last_s

    # -- what a tick means to a planned move ------------------------------------------------------
    def _report(self, info: TickInfo) -> None:
        if self.progress is None:
            return
        try:
            self.progress(info)
        except OSError:   # the terminal went away: the display goes, the motion does not depend on it
            self.progress = None

    def _note_arrival(self, reading: BusReading, t_s: float) -> None:
        """Track the trace time from which the read-back has stayed at the plan's end at rest. A
        failed read says nothing new either way."""
        if reading.stale:
            return
        if self._target is not None and at_rest(reading, self._target, self.head.motion.settle_tolerance_deg):
            if self._settled_since_s is None:
                self._settled_since_s = t_s
        else:
            self._settled_since_s = None

    def _summary(self) -> None:
        r = self.result
        faults = " ".join(f"servo{sid}:retries={c.retries},crc={c.crc_errors},timeouts={c.timeouts}"
                          for sid, c in sorted(self.bus.counters.items()))
        self.engine.write_summary(r.stop_text, f" settled={int(r.settled)}" + (f"; {faults}" if faults else ""))


def _latched(latch: SignalLatch) -> MotionInterrupted | None:
    """The stop the latch holds, as the engine stops for it."""
    if not latch.is_set:
        return None
    return MotionInterrupted(latch.describe(), latch.signal_number)
