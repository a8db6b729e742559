"""The motion engine: one loop for planned paths and live sessions.

    engine = Engine(head, bus, clock=bus.clock, sleep=bus.sleep, trace=trace)
    source = engine.drive(PathSource(plan, ...))      # or an OnlineSource (live_source.py)

The engine owns the clock (injected: `time.monotonic` on a device, the virtual clock under test),
the tick schedule (`tick_schedule.py`), the step clamp every goal goes through
(`goal_limiter.py`: late ticks never burst), the fault monitors (`fault_monitors.py`), the stop
(`braking.py`: one function for every cause), the trace rows with their `t_sent,t_read` and the
`# stop:` summary. A motion source says what to send each tick and what a tick means to its user:

- `PathSource` (`path_source.py`): a sampled `motion.plan.Plan` (`move-to`, `--through`, a
  sequence's pass, a live session's planned path); done at its last sample.
- `OnlineSource` (`live_source.py`): the online generator fed by the latest command (`follow`, the
  web console, rotctld, Zenoh); done when a stop has brought it to rest.

A tick: wait for its deadline; ask the source for a stop request (a token, a signal, `close()`);
take the source's goal (clamped); send it (the tick's read request goes out in the same write);
while the request and replies are on the wire, write the previous tick's trace row and let the
source prepare the next packet; then take this tick's reading, which is needed by the next
tick's start (re-reads must fit before it), and check it. A tick's row reaches the trace one tick
later; every sent tick has its row, in order, whatever ends the run.

Whatever stops the motion (a stop request, a fault from a monitor or the bus, a trace that can
no longer be written, any exception in a part of a tick, a KeyboardInterrupt) becomes the
engine's `stopping` reason: the source is swapped for its braking motion (`braking.brake`) and
the loop ticks on until that is done, then raises the reason (worded by the source with where the
head came to rest). A second KeyboardInterrupt during a stop cuts it short; a port that vanished
ends at once (nothing can be sent).
"""
from __future__ import annotations

import math
from typing import Any, Callable

from ..errors import BusError, MotionInterrupted, OutputError, ServoError
from ..settings.model import HeadConfig
from .braking import brake
from .fault_monitors import FaultMonitors
from .goal_limiter import GoalLimiter, PathFollower
from .motion_source import Commanded, Goal, MotionSource
from .run_result import RunResult, StreamingBus
from .stop_token import StopReason
from .tick_schedule import TickSchedule
from .trace import TraceWriter


class EndRequested(Exception):
    """A source's own end asked for (a live session's `close()`): a stop, not a fault."""


class _PortGone(Exception):
    """The bus could not be written or read at all: no stop is possible, the run ends at once."""

    def __init__(self, err: BaseException):
        super().__init__(str(err))
        self.err = err


class KeptReading:
    """The last reading, repeated in the trace row of a tick whose own read failed."""

    stale = True

    def __init__(self, pan_deg: float, tilt_deg: float):
        self.pan_deg, self.tilt_deg = pan_deg, tilt_deg


class Engine:
    """The one tick loop (module docstring). Runs may follow one another on one engine (passes of
    a sequence, a live session's commands): the commanded pose, counters and trace go on."""

    def __init__(self, head: HeadConfig, bus: StreamingBus, *, clock: Callable[[], float],
                 sleep: Callable[[float], None], trace: TraceWriter | None = None, timed: bool = False):
        self.head, self.bus, self.trace, self.timed = head, bus, trace, timed
        self.clock, self.sleep = clock, sleep
        self.result = RunResult()
        self.schedule = TickSchedule(clock, sleep, self.result.period_errors)
        self.limiter = GoalLimiter([joint.max_velocity_dps for joint in head.joints])
        self.follower = PathFollower(self.limiter)
        self.monitors = FaultMonitors(head, bus.lag_cause)
        self.current: MotionSource   # the source being ticked (`restart`)
        self.origin_s = math.nan     # the clock when the first run started (t_sent, t_read count from it)
        self.commands: list[Goal] = []   # the last three goals sent, newest last
        self.t_last_s = 0.0          # trace time of the last row's tick (a path source's time)
        self.stopping: BaseException | None = None
        self._braked = False         # the stop's braking motion has replaced the source
        self._sending = False        # inside a tick's send and read: a stop asked there brakes after it
        self.read_s = math.nan       # the clock when the last reading was complete
        self.output_error: OutputError | None = None   # the trace failed; not yet acted upon
        self._pending: tuple[MotionSource, Any, Any, float] | None = None   # row not yet written

    # -- commanded motion ---------------------------------------------------------------------------
    def begin(self, start: Goal) -> None:
        """Where the joints are commanded to be before the first tick (sample 0 of the first run)."""
        if self.commands:
            return
        now_s = self.clock()
        self.commands = [start, start, start]
        self.limiter.reset(start, now_s)
        self.origin_s = now_s

    @property
    def last_cmd(self) -> Goal:
        assert self.commands, "begin() first"
        return self.commands[-1]

    @property
    def previous_cmd(self) -> Goal:
        return self.commands[-2]

    def commanded(self, period_s: float) -> Commanded:
        """Position, velocity and acceleration of the last commands (finite differences)."""
        older, previous, last = self.commands
        velocity = tuple((a - b) / period_s for a, b in zip(last, previous))
        before = tuple((a - b) / period_s for a, b in zip(previous, older))
        accel = tuple((a - b) / period_s for a, b in zip(velocity, before))
        return Commanded(last, (velocity[0], velocity[1]), (accel[0], accel[1]), period_s)

    # -- the loop -------------------------------------------------------------------------------------
    def drive(self, source: MotionSource) -> MotionSource:
        """Tick `source` until it is done; a stop swaps in its braking motion and, once that is
        done, raises the stop's reason. Returns the source that ended."""
        self.restart(source)
        self.run()
        return self.current

    def run(self, until_s: float | None = None) -> bool:
        """Tick the current source (begun with `restart`) until it is done (True; raising the
        stop's reason after a stop) or, given `until_s`, until the clock reaches it (False: call
        again to go on: a stepped live session on virtual time)."""
        while not self.current.done(self):
            if self.stopping is not None and not self._braked:   # asked by a part of a tick that then failed
                self.current = self._brake()
            if until_s is not None and self.clock() >= until_s:
                return False
            try:
                self.current = self._tick(self.current)
            except _PortGone as gone:
                raise gone.err from gone.err.__cause__
            except BaseException as err:   # any type: the head brakes all the same
                if self.stopping is not None:
                    if isinstance(err, KeyboardInterrupt) or not isinstance(err, Exception):
                        raise               # a second one cuts the stop short
                    continue                # already stopping: the stop itself goes on
                reason = err if isinstance(err, KeyboardInterrupt) else self.current.as_fault(err, "ticking")
                self.current = self.stop(self.current, reason)
        self.flush()
        if self.stopping is not None:
            raise self.current.rested(self, self.stopping)
        return True

    def restart(self, source: MotionSource, this_tick: bool = False) -> None:
        """A new sample sequence from the last goal sent, its first tick one period from now (or,
        `this_tick`, the tick under way: switched to after its wait)."""
        self.bus.set_tick_period_s(source.period_s)
        self.schedule.start(source.period_s, this_tick=this_tick)
        self.follower.restart()
        self.current = source

    def stop(self, source: MotionSource, reason: BaseException, this_tick: bool = False) -> MotionSource:
        """Stop for `reason` (the first one counts): the braking motion from the commanded one. Asked
        for by a part of a tick (a source's hook), the brake starts when the tick's goal is sent."""
        if self.stopping is not None:
            return self.current
        self.stopping = reason
        if isinstance(reason, KeyboardInterrupt):
            self.result.stop_reason = StopReason.INTERRUPTED
        elif isinstance(reason, (MotionInterrupted, EndRequested)) or not isinstance(reason, Exception):
            if self.result.stop_reason is StopReason.DONE:
                self.result.stop_reason = StopReason.STOPPING
        else:
            self.result.fail(reason)
        self._braked = False
        if self._sending:
            return self.current
        return self._brake(this_tick)

    def _brake(self, this_tick: bool = False) -> MotionSource:
        """Swap the current source for its braking motion (`braking.brake`: the one stop)."""
        source = self.current
        self._braked = True
        own = getattr(source, "commanded_motion", None)   # a generator knows its state exactly
        braking = brake(source, own(self) if own is not None else self.commanded(source.period_s), self.head)
        if braking is not source:
            self.flush()
            self.restart(braking, this_tick=this_tick)
        return braking

    def _tick(self, source: MotionSource) -> MotionSource:
        now_s, late = self.schedule.wait_next()
        self.result.ticks_late += late
        if self.stopping is None:   # asked after the wait: the freshest command, the quickest stop
            source = self._handover(source)   # first: a path at its end hands back, at rest
        if self.stopping is None:
            reason = source.stop_request(self)
            if reason is not None:
                source = self.stop(source, reason, this_tick=True)
                if source.done(self):
                    return self.current
        self._sending = True
        try:
            fault = self._send_and_read(source, now_s)
        finally:
            self._sending = False
        if fault is not None and self.stopping is None:
            self.stop(source, fault)
        elif self.stopping is not None and not self._braked:   # a part of the tick stopped
            self._brake()
        return self.current

    def _send_and_read(self, source: MotionSource, now_s: float) -> BaseException | None:
        """The tick's goal sent and its reading taken; the fault found, if any."""
        held_before = self.follower.held
        goal, sent = source.next_goal(self, now_s)
        try:
            self.bus.write_goal_deg(*goal)
        except Exception as err:   # nothing can be sent, so nothing can brake (a KeyboardInterrupt brakes)
            raise _PortGone(err) from err
        self.commands = [*self.commands[1:], goal]
        self.result.ticks_sent += 1
        self.result.ticks_held += self.follower.held > held_before
        self.flush()
        source.after_send(self, sent)
        fault = self._read(source, sent, now_s)
        if fault is None and self.output_error is not None and self.stopping is None:
            fault, self.output_error = self.output_error, None
        return fault

    def _handover(self, source: MotionSource) -> MotionSource:
        """The source another one hands over to (a live session's planned path and back)."""
        for _ in range(3):   # a path handing back to the session, which takes the next command
            taking_over = source.handover(self)
            if taking_over is None or self.stopping is not None:
                break
            self.restart(taking_over, this_tick=True)
            source = taking_over
        return source

    def _read(self, source: MotionSource, sent: Any, sent_s: float) -> BaseException | None:
        """This tick's reading, recorded and checked; the fault found in it, if any."""
        try:
            reading = self.bus.read_present(deadline_s=self.schedule.next_deadline_s)
        except BusError as err:
            self.result.stale_ticks += 1   # the goal went out: the trace must show the tick
            self._pending = (source, sent, self.kept_reading(), math.nan)
            self.flush()
            if not isinstance(err, ServoError):
                raise _PortGone(err) from err   # the port itself is gone: nothing more can be sent
            source.after_read(self, sent, None)
            return err
        self.read_s = self.clock()
        self._pending = (source, sent, reading, self.read_s)
        self.result.final_reading = reading
        if reading.stale:
            self.result.stale_ticks += 1
        fault: BaseException | None = self.monitors.check_stale(reading, self.clock())
        if fault is None and self.stopping is None:
            fault = self.monitors.check_following(reading, self.clock(), self.previous_cmd, self.last_cmd)
        source.after_read(self, sent, reading)
        return fault

    # -- trace ----------------------------------------------------------------------------------------
    def flush(self) -> None:
        """The trace row (and progress report) of the last tick read, if not written yet."""
        if self._pending is None:
            return
        source, sent, reading, read_s = self._pending
        self._pending = None
        source.write_row(self, sent, reading, read_s)

    def kept_reading(self) -> KeptReading | None:
        last = self.result.final_reading
        return None if last is None else KeptReading(last.pan_deg, last.tilt_deg)

    def write_row(self, t_s: float, quat, goal: Goal, reading, sent_s: float, read_s: float, *,
                  step: tuple = (), tail: tuple = ()) -> None:
        """One row: t, quaternion, goal, `step`, read-back (NaN without one), `tail`, t_sent, t_read."""
        if self.trace is None:
            return
        values = [t_s, *quat, goal[0], goal[1], *step]
        if reading is None:
            values += [math.nan, math.nan, True]
        else:
            values += [reading.pan_deg, reading.tilt_deg, bool(reading.stale)]
        values += tail
        if self.timed:
            values += [sent_s - self.origin_s, read_s - self.origin_s]
        try:
            self.trace.write_row(*values)
        except OutputError as err:   # acted upon after this tick's reading: a stop
            self.output_error = err

    def write_summary(self, stop_text: str, counters: str) -> None:
        """The trace's last line: `# stop: <why>; ticks_sent=.. ticks_late=.. stale_ticks=..<counters>`."""
        if self.trace is None:
            return
        r = self.result
        try:
            self.trace.write_summary(f"stop: {stop_text}; ticks_sent={r.ticks_sent} ticks_late={r.ticks_late} "
                                     f"stale_ticks={r.stale_ticks}{counters}")
        except OutputError as err:
            self.output_error = err

    def close_trace(self, stop_text: str, counters: str) -> None:
        """The last row, the `# stop:` line and the file closed, whatever else failed (a session's end)."""
        if self.trace is None:
            return
        try:
            self.flush()
        except Exception:   # noqa: BLE001 - a failing last row must not hide why the session ended
            pass
        self.write_summary(stop_text, counters)
        try:
            self.trace.close()
        except OutputError:
            pass
