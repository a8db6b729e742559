"""The fixed-rate control loop: plan samples -> goal positions on the bus -> read-back -> trace.

The loop owns the clock (`time.monotonic`) and sleeps until each tick's deadline, so timing errors do
not accumulate. Samples are sent strictly in order, one per tick: when the loop falls behind by more
than a tick it re-anchors its schedule instead of bursting the missed samples, because a burst would
move the joints faster than the plan (and their limits) allow.

A stop signal (SIGINT, SIGTERM, SIGHUP, SIGQUIT: `stop_signals.py`) during a run does not raise
inside the loop: it sets a flag, and the next tick switches to a stop along the path being run
(`motion/path_brake.py`: within the joints' velocity, acceleration and jerk limits, on the path,
both joints at rest together), and the loop then raises `MotionInterrupted`. So does a
trace that can no longer be written (a full disk): the loop stops writing it, decelerates, and
raises `OutputError`. The exit policy is applied by the caller (`session.py`). A signal caught by
an outer `SignalLatch` before a run (the session holds one) stops that run before its first tick.

A tick: send the sample's goals (the tick's read request goes out in the same write); while the
request and replies are on the wire, write the previous tick's trace row, report its progress and
build the next sample's packet; then take this tick's reading, which is needed by the next tick's
start (`read_present(deadline_s=...)`: re-reads must fit before it, and a reader with no time to
spare polls instead of sleeping). A tick's row therefore reaches the trace one tick later; every
sent tick has its row, in order, whatever ends the run.

Each reading also goes to the following-error check (`following_error.py`): a joint that stopped
following its command is stopped like a fault, with the likely cause the bus reads from its servo.

The bus is a `StreamingBus` (below: every method and attribute the loop uses), which
`drivers.head_bus.HeadBus` is on a real or emulated bus, and its readings `BusReading`s.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping, Protocol, Sequence

from ..errors import BusError, FollowingError, MotionError, MotionInterrupted, OutputError, ServoError
from ..geometry import kinematics as kin
from ..motion.brake import JointMotion, brake_joints
from ..motion.path_brake import brake_on_path
from ..motion.plan import Plan
from ..settings.model import HeadConfig
from .bus_reading import BusReading
from .following_error import FollowingMonitor
from .goal_limiter import GoalLimiter, PathFollower
from .stale_reads import StaleReadMonitor
from .stop_signals import SignalLatch
from .stop_token import StopReason, StopToken, stop_line
from .tick_stats import ErrorHistogram
from .timer_slack import tight_timer_slack
from .trace import TIMING_COLUMNS, TraceWriter

__all__ = ["ControlLoop", "RunResult", "SignalLatch", "StopReason", "StreamingBus", "TickInfo"]


class FaultCounts(Protocol):
    """One servo's transient faults since the bus was opened (`drivers.servo_bus.FaultCounters`)."""

    @property
    def retries(self) -> int: ...
    @property
    def crc_errors(self) -> int: ...
    @property
    def timeouts(self) -> int: ...


class StreamingBus(Protocol):
    """The bus the loop drives: everything it calls and reads (`drivers.head_bus.HeadBus`)."""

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


ProgressSink = Callable[["TickInfo"], None]

# Read-back speed that counts as at rest, deg/s: above one X-series velocity unit (0.229 rpm =
# 1.37 deg/s), by which a servo holding position may flicker.
AT_REST_DPS = 2.0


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


@dataclass(frozen=True)
class _Sent:
    """A tick's goal as sent: sample `i` of `plan` (`reached`), or a point along the path before it."""

    plan: Plan
    i: int
    t_s: float                   # trace time
    goal: tuple[float, float]    # (pan_deg, tilt_deg) written
    reached: bool
    stopping: bool
    sent_s: float                # the loop's clock when it was written


@dataclass(frozen=True)
class _KeptReading:
    """The last reading, repeated in the trace row of a tick whose own read failed."""

    pan_deg: float
    tilt_deg: float
    stale: bool = True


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
        self._timed = trace is not None and trace.columns[-len(TIMING_COLUMNS):] == TIMING_COLUMNS
        self._limiter = GoalLimiter([joint.max_velocity_dps for joint in head.joints])
        self._follower = PathFollower(self._limiter)
        self._origin_s = math.nan    # the loop's clock when the run started (t_sent, t_read count from it)
        self._sleep, self._clock = sleep, clock
        self.result = RunResult()
        self._t_last_s = 0.0        # trace time of the last sample sent
        self._last_cmd: tuple[float, float] | None = None       # (pan_deg, tilt_deg) last sent
        self._prev_cmd: tuple[float, float] | None = None
        self._along: tuple[Plan, float, float] | None = None   # (plan, sample position, progress per tick) last sent
        self._stale = StaleReadMonitor(head)
        self._pending: tuple[_Sent, Any, float] | None = None   # (tick, reading, t_read): row not yet written
        self._following = FollowingMonitor(head)
        self._target: tuple[float, float] | None = None   # (pan_deg, tilt_deg) the running plan ends at
        self._settled_since_s: float | None = None   # trace time from which the read-back has stayed there
        self._output_error: OutputError | None = None   # the trace failed; not yet acted upon

    # -- public -----------------------------------------------------------------------------------
    def run(self, plan: Plan, *, summarize: bool = True) -> RunResult:
        """Run `plan` to its end, settle on its last sample; raise on faults and signals.

        Several plans may be run one after the other on one loop (passes of a looping sequence):
        trace time and counters continue; `summarize=False` leaves the `# stop:` line to a later run.
        """
        with SignalLatch(token=self.stop_token) as latch, tight_timer_slack():
            try:
                start_s = self._t_last_s
                self._target = (float(plan.pan_deg[-1]), float(plan.tilt_deg[-1]))
                self._settled_since_s = None
                self.result.arrived_after_s = None
                try:
                    self._stream(plan, latch, stopping=False)
                    if not latch.is_set:
                        self._settle(plan, latch)
                except KeyboardInterrupt:   # not from pantilt's handlers: brake all the same, then go on
                    self._brake_interrupted(plan, latch)
                    raise
                if not latch.is_set and self.result.settled and self._settled_since_s is not None:
                    self.result.arrived_after_s = self._settled_since_s - start_s   # measured (a servo may lag)
                if latch.is_set:
                    self.result.stop_reason = StopReason.for_stop(latch.signal_number)
                    what = "decelerated to a stop" if self.result.ticks_sent else "stopped before moving"
                    pan_deg, tilt_deg = self._sent()
                    raise MotionInterrupted(
                        f"{latch.describe()}: {what} at pan {pan_deg:.1f} deg, "
                        f"tilt {tilt_deg:.1f} deg", latch.signal_number)
            except BaseException as err:
                self._catch_up()
                if self.result.stop_reason in (StopReason.DONE, StopReason.STOPPING):
                    self.result.fail(err)
                self._summary()  # the trace says why it ends, whatever ended it
                self._output_error = None   # what ended the run is the error to report
                raise
        if summarize:
            self._summary()
        if self._output_error is not None:   # the last rows: the head is already at the target
            output_error, self._output_error = self._output_error, None
            raise output_error
        return self.result

    def _sent(self) -> tuple[float, float]:
        """(pan_deg, tilt_deg) last sent: `_stream` sends (or holds) a first sample before any stop."""
        assert self._last_cmd is not None, "nothing was sent yet"
        return self._last_cmd

    def end_trace(self, stop_reason: StopReason, detail: str = "") -> None:
        """The trace's `# stop:` line for runs that ended between `run()`s (a next pass refused)."""
        self.result.stop_reason, self.result.stop_detail = stop_reason, detail
        self._summary()

    def _brake_interrupted(self, plan: Plan, latch: SignalLatch) -> None:
        """A KeyboardInterrupt raised inside the run (no handler of pantilt's installed): decelerate
        from the last command within the limits before it goes on (the session then applies the
        exit policy). A second one during the stop cuts the stop short."""
        self.result.stop_reason = StopReason.INTERRUPTED
        if self._last_cmd is None:
            return   # nothing was sent: the head is where it was
        self._catch_up()
        self._decelerate(plan.rate_hz, latch, reason=None)

    @property
    def trace_time_s(self) -> float:
        """Trace time of the last sample sent (0 before the first)."""
        return self._t_last_s

    # -- the loop ---------------------------------------------------------------------------------
    def _stream(self, plan: Plan, latch: SignalLatch, stopping: bool) -> None:
        """Send samples 1.. of `plan`, each once and in order, one tick each; a tick whose sample is
        farther than the joints' speed allows since the last send (it came late, or early after a
        late one) sends the nearest allowed goal and holds the path's clock back a tick."""
        period_s = 1.0 / plan.rate_hz
        total = plan.n_samples
        anchor_s = self._clock()
        if self._last_cmd is None:  # sample 0 is where the head already is
            self._last_cmd = self._prev_cmd = (float(plan.pan_deg[0]), float(plan.tilt_deg[0]))
            self._limiter.reset(self._last_cmd, anchor_s)
            self._origin_s = anchor_s
        base_s = self._t_last_s     # this plan's sample 0 is the last sample sent
        self.bus.set_tick_period_s(period_s)
        follower = self._follower
        follower.restart()
        tick = 1
        while follower.position < total - 1:
            if not stopping and latch.is_set:
                self._decelerate(plan.rate_hz, latch, reason=None)
                return
            deadline_s = anchor_s + tick * period_s
            now_s = self._clock()
            if deadline_s > now_s:
                self._sleep(deadline_s - now_s)
                now_s = self._clock()
            lateness_s = now_s - deadline_s
            self.result.period_errors.add(abs(lateness_s))
            if lateness_s > period_s:  # fell behind a whole tick: re-anchor (the clamp keeps the step)
                self.result.ticks_late += 1
                anchor_s = now_s - tick * period_s
            self._tick(plan, base_s + _tick_time_s(plan, tick), stopping, latch, now_s,
                       next_tick_s=anchor_s + (tick + 1) * period_s)
            tick += 1
        self._catch_up()

    def _tick(self, plan: Plan, t_s: float, stopping: bool, latch: SignalLatch,
              now_s: float, next_tick_s: float) -> None:
        """Send the next sample (or, clamped, the farthest goal along the path toward it:
        `goal_limiter.py`); while its replies are on the wire, finish the previous tick's trace row
        and progress and prepare the next packet; then take the reading, which is needed by
        `next_tick_s` (re-reads of a failed servo must fit before it).

        The bookkeeping waits for the bus instead of the bus for it: on a 1 Mbps bus the request and
        replies hold the wire ~0.8 ms a tick, time the loop would otherwise spend idle in select()."""
        follower = self._follower
        held_before, position_before = follower.held, follower.position
        goal, on_sample = follower.step(lambda k: (float(plan.pan_deg[k]), float(plan.tilt_deg[k])),
                                        plan.n_samples - 1, now_s)
        self.bus.write_goal_deg(*goal)
        self._prev_cmd, self._last_cmd = self._last_cmd, goal
        position = follower.position
        self._along = (plan, position, position - position_before)
        i = math.ceil(position)
        self._t_last_s = t_s
        self.result.ticks_sent += 1
        self.result.ticks_held += follower.held > held_before
        sent = _Sent(plan, i, self._t_last_s, goal, on_sample, stopping, now_s)
        self._catch_up()
        if on_sample and i + 1 < plan.n_samples:
            self.bus.prepare_goal_deg(float(plan.pan_deg[i + 1]), float(plan.tilt_deg[i + 1]))
        try:
            reading = self.bus.read_present(deadline_s=next_tick_s)
        except BusError as err:
            self._unread_row(sent)  # the goal went out: the trace must show the tick
            if not isinstance(err, ServoError):
                raise  # the port itself is gone: nothing more can be sent
            if stopping:
                return  # already stopping: the stop itself must not be cut short
            self.result.fail(err)
            self._decelerate(plan.rate_hz, latch, reason=err)
            raise
        self._pending = (sent, reading, self._clock())
        self.result.final_reading = reading
        self._note_arrival(reading, self._t_last_s)
        self._check_stale(plan, reading, stopping, latch)
        if not stopping:
            self._check_following(self._prev_cmd, reading, plan.rate_hz, latch)
        if self._output_error is not None and not stopping:
            self._stop_for_output(plan, latch)

    def _catch_up(self) -> None:
        """The trace row and progress report of the last tick read, if not done yet."""
        if self._pending is None:
            return
        sent, reading, read_s = self._pending
        self._pending = None
        self._row(sent, reading, read_s)
        if self.progress is not None:
            plan = sent.plan
            try:
                self.progress(TickInfo(sent.i if sent.reached else sent.i - 1, plan.n_samples, sent.t_s,
                                       sent.goal[0], sent.goal[1],
                                       None if plan.step is None else int(plan.step[sent.i]), sent.stopping))
            except OSError:   # the terminal went away: the display goes, the motion does not depend on it
                self.progress = None

    def _stop_for_output(self, plan: Plan, latch: SignalLatch) -> None:
        """The trace failed mid-move: decelerate within the limits (as for any fault: a run the
        user asked to record should not go on unrecorded, and a `loop: forever` never ends), then
        raise naming the file and the reason."""
        err, self._output_error = self._output_error, None
        assert err is not None, "called when the trace failed"
        self.result.fail(err)
        self._decelerate(plan.rate_hz, latch, reason=err)
        pan_deg, tilt_deg = self._sent()
        raise OutputError(f"{err}; the head decelerated to a stop at pan {pan_deg:.1f} deg, "
                          f"tilt {tilt_deg:.1f} deg") from err

    def _check_stale(self, plan: Plan, reading: BusReading, stopping: bool, latch: SignalLatch) -> None:
        """Too many failed read-backs in a row for one servo stop the move (`stale_reads.py`)."""
        if reading.stale:
            self.result.stale_ticks += 1
        err = self._stale.check(reading, self._clock())
        if err is not None and not stopping:
            self.result.fail(err)
            self._decelerate(plan.rate_hz, latch, reason=err)
            raise err

    def _check_following(self, previous_cmd, reading: BusReading, rate_hz: float | None, latch: SignalLatch) -> None:
        """A joint whose read-back stopped following its command stops the move, naming the joint
        and the likely cause (following_error.py); decelerates first unless `rate_hz` is None
        (settling: the command is at rest already)."""
        lag = self._following.check(self._clock(), previous_cmd, self._sent(), reading)
        if lag is None:
            return
        err = FollowingError(self._following.describe(lag, self.bus.lag_cause(lag.servo_id)), lag.servo_id)
        self.result.fail(err)
        if rate_hz is not None:
            self._decelerate(rate_hz, latch, reason=err)
        raise err

    def _decelerate(self, rate_hz: float, latch: SignalLatch, reason: Exception | None) -> None:
        """Bring both joints to rest from the commanded motion within their velocity, acceleration
        and jerk limits: along the path being run (`motion/path_brake.py`: the boresight stays on
        it, both joints arrive at rest together), from the point and the progress the loop sent last."""
        jerk_dps3 = self.head.motion.jerk_dps3
        if self._along is not None:
            plan, position, progress = self._along
            stop = brake_on_path(self.head, plan, position, jerk_dps3=jerk_dps3, progress_rate=progress)
        else:   # nothing of a path sent yet: at rest where the first sample held the head
            stop = brake_joints(self.head, [JointMotion(angle) for angle in self._sent()], rate_hz, jerk_dps3)
        if self.result.stop_reason is StopReason.DONE:
            self.result.stop_reason = StopReason.STOPPING
        self._stream(stop, latch, stopping=True)

    def _settle(self, plan: Plan, latch: SignalLatch) -> None:
        """Keep sending the final goal (it also feeds the bus watchdog) until the read-back is there."""
        motion = self.head.motion
        target = (float(plan.pan_deg[-1]), float(plan.tilt_deg[-1]))
        period_s = 1.0 / plan.rate_hz
        deadline_s = self._clock() + motion.settle_timeout_s
        reading = self.result.final_reading
        ticks = 0
        while True:
            if self._arrived(reading, target):
                self.result.settled = True
                if self._settled_since_s is None:   # e.g. a plan that never sent a tick
                    self._settled_since_s = self._t_last_s
                return
            if latch.is_set:
                return
            if self._clock() >= deadline_s:
                where = "no reading" if reading is None else \
                    f"pan {reading.pan_deg:.2f} deg at {reading.pan_velocity_dps:.1f} deg/s, " \
                    f"tilt {reading.tilt_deg:.2f} deg at {reading.tilt_velocity_dps:.1f} deg/s"
                self.result.stop_reason, self.result.stop_detail = StopReason.FAULT, "did not settle"
                raise MotionError(
                    f"the head did not reach pan {target[0]:.2f} deg, tilt {target[1]:.2f} deg within "
                    f"{motion.settle_timeout_s:g} s (last read: {where}; tolerance "
                    f"{motion.settle_tolerance_deg:g} deg){self._unsettled_causes(reading, target)}")
            self._sleep(period_s)
            ticks += 1
            sent_s = self._clock()
            goal, _ = self._limiter.next_goal(target, sent_s)   # the target itself: the stream ended there
            self.bus.write_goal_deg(*goal)
            t_s, step = self._t_last_s + ticks * period_s, None if plan.step is None else int(plan.step[-1])
            try:
                reading = self.bus.read_present()
            except BusError:
                self.result.stale_ticks += 1
                if self.trace is not None:
                    self._write(t_s, plan.quat_wxyz[-1], goal, step, self._kept_reading(), sent_s, math.nan)
                raise
            self.result.final_reading = reading
            self._note_arrival(reading, t_s)
            if reading.stale:
                self.result.stale_ticks += 1
            if self.trace is not None:
                self._write(t_s, plan.quat_wxyz[-1], goal, step, reading, sent_s, self._clock())
            self._check_following(target, reading, None, latch)
            if self._output_error is not None:   # holding the final goal: nothing to decelerate
                err, self._output_error = self._output_error, None
                self.result.fail(err)
                raise err

    def _unsettled_causes(self, reading: BusReading | None, target: tuple[float, float]) -> str:
        """"; likely cause: ..." for each joint read back outside the settle tolerance."""
        if reading is None:
            return ""
        tolerance_deg = self.head.motion.settle_tolerance_deg
        causes = [f"{joint.name} (servo {joint.servo_id}): {self.bus.lag_cause(joint.servo_id)}"
                  for joint, measured, goal in zip(self.head.joints, (reading.pan_deg, reading.tilt_deg), target)
                  if not abs(measured - goal) <= tolerance_deg]
        return f"; likely cause: {'; '.join(causes)}" if causes else ""

    def _note_arrival(self, reading: BusReading | None, t_s: float) -> None:
        """Track the trace time from which the read-back has stayed at the plan's end at rest. A
        failed read says nothing new either way."""
        if reading is None or reading.stale:
            return
        if self._target is not None and self._arrived(reading, self._target):
            if self._settled_since_s is None:
                self._settled_since_s = t_s
        else:
            self._settled_since_s = None

    def _arrived(self, reading: BusReading | None, target: tuple[float, float]) -> bool:
        """Both joints read back within the settle tolerance of `target`, and at rest: a head still
        sweeping through the tolerance band (behind an `accel inf` stop, say) has not arrived."""
        if reading is None or reading.stale:
            return False
        tolerance_deg = self.head.motion.settle_tolerance_deg
        return (abs(reading.pan_deg - target[0]) <= tolerance_deg
                and abs(reading.tilt_deg - target[1]) <= tolerance_deg
                and abs(reading.pan_velocity_dps) <= AT_REST_DPS
                and abs(reading.tilt_velocity_dps) <= AT_REST_DPS)

    # -- trace ------------------------------------------------------------------------------------
    def _row(self, sent: "_Sent", reading, read_s: float) -> None:
        if self.trace is None:
            return
        plan, i = sent.plan, sent.i
        step = None if plan.step is None else int(plan.step[i])
        quat = plan.quat_wxyz[i] if sent.reached else kin.forward(*sent.goal).ravel()[:4]
        self._write(sent.t_s, quat, sent.goal, step, reading, sent.sent_s, read_s)

    def _unread_row(self, sent: "_Sent") -> None:
        """The row of a tick whose goal went out but whose read failed: a stale tick like one the
        bus marked stale, counted and carrying the last reading (NaN before the first; no t_read)."""
        self.result.stale_ticks += 1
        self._row(sent, self._kept_reading(), math.nan)

    def _kept_reading(self):
        last = self.result.final_reading
        return None if last is None else _KeptReading(last.pan_deg, last.tilt_deg)

    def _write(self, t_s, quat, cmd, step, reading, sent_s: float, read_s: float) -> None:
        values = [t_s, *quat, cmd[0], cmd[1]]
        if self.with_step:
            values.append(-1 if step is None else step)
        if reading is None:
            values += [math.nan, math.nan, True]
        else:
            values += [reading.pan_deg, reading.tilt_deg, bool(reading.stale)]
        if self._timed:
            values += [sent_s - self._origin_s, read_s - self._origin_s]
        assert self.trace is not None, "callers write rows only when tracing"
        try:
            self.trace.write_row(*values)
        except OutputError as err:   # acted upon after this tick's reading (`_stop_for_output`)
            self._output_error = err

    def _summary(self) -> None:
        if self.trace is None:
            return
        r = self.result
        counters = self.bus.counters
        faults = " ".join(f"servo{sid}:retries={c.retries},crc={c.crc_errors},timeouts={c.timeouts}"
                          for sid, c in sorted(counters.items()))
        try:
            self.trace.write_summary(
                f"stop: {r.stop_text}; ticks_sent={r.ticks_sent} ticks_late={r.ticks_late} "
                f"stale_ticks={r.stale_ticks} settled={int(r.settled)}" + (f"; {faults}" if faults else ""))
        except OutputError as err:
            self._output_error = err


def _tick_time_s(plan: Plan, tick: int) -> float:
    """Trace time of a plan's `tick`-th tick: sample `tick`'s time, one period a tick after the last
    (a path the step clamp held back ends later than planned; its rows stay one period apart)."""
    last = plan.n_samples - 1
    if tick <= last:
        return float(plan.t_s[tick])
    return float(plan.t_s[last]) + (tick - last) / plan.rate_hz


def period_error_percentiles_ms(result: RunResult, percentiles: Sequence[float] = (50, 99)) -> list[float]:
    """Percentiles of the tick start-time error, in milliseconds (for benchmarks)."""
    return result.period_errors.percentiles_ms(percentiles)
