"""Running plans on a bus: open it, start the servos, plan from the read-back position, stream the
plan through the control loop, apply the exit policy whatever happened, close.

`BusSession` is the one place where the API (`runtime.head.Head`) and the commands (`move-to`,
`home`, `run`) meet the driver; it prints nothing (progress, announcements and warnings are
callbacks). The first plan of a session is made from the head's position as read by
`HeadBus.survey()`, before `start()` writes anything, so a refusal (a joint outside the configured
limits, a target that cannot be reached from where the head really is) changes nothing on the
head; it is made again only if the head moved while starting. Later plans on the same session
start from a fresh read-back.
"""
from __future__ import annotations

import contextlib
from typing import TYPE_CHECKING, Callable, Sequence

from ..errors import MotionInterrupted, OutputError, PantiltError, UsageError
from ..motion.plan import Plan
from ..settings.model import HeadConfig
from .control_loop import ControlLoop, ProgressSink, RunResult, SignalLatch
from .stop_token import StopReason, stop_line
from .trace import TIMING_COLUMNS, TraceWriter, open_trace, trace_columns

if TYPE_CHECKING:
    from pantilt.drivers.head_bus import HeadBus

PlanBuilder = Callable[[float, float], Plan]   # (from_pan_deg, from_tilt_deg) -> Plan
# (plan duration_s, step names or None, trace time the pass starts at) -> a progress sink with finish()
ProgressFactory = Callable[[float, "Sequence[str] | None", float], ProgressSink]


def open_head_bus(head: HeadConfig, *, start: bool = True) -> "HeadBus":
    """An opened, started `HeadBus` (servos pinged, configured, torque on; only opened when not
    `start`). Port `sim`: on an embedded emulator started for it (`sim_factory`), which closing the
    bus stops. Caller closes it (it is a context manager)."""
    from pantilt.drivers.buses import head_bus_class  # the SDK and the emulator: only commands on a bus need them

    from . import sim_factory

    embedded = sim_factory.embedded_bus_for(head)
    try:
        bus = head_bus_class(head)(head, embedded=embedded)
    except BaseException:
        if embedded is not None:
            embedded.close()
        raise
    try:
        bus.open()
        if start:
            bus.start()
    except BaseException:
        bus.close()
        raise
    return bus


class BusSession:
    """One bus session: the bus opened on first use, the servos started before the first plan runs
    (after it was planned), any number of runs, then `close()`: the exit policy (after any run)
    and the port closed. Prints nothing: `warn` gets the text of an exit policy that failed
    during `close()` (None: that error is raised from `close()` instead)."""

    def __init__(self, head: HeadConfig, *, progress: ProgressFactory | None = None,
                 warn: Callable[[str], None] | None = None):
        self.head = head
        self.progress_factory = progress
        self.warn = warn
        self.bus: HeadBus | None = None
        self.moved = False       # a run started the servos: the exit policy applies on close

    @property
    def is_open(self) -> bool:
        return self.bus is not None

    def open_bus(self) -> "HeadBus":
        """The bus, opened (not started) on first use."""
        if self.bus is None:
            self.bus = open_head_bus(self.head, start=False)
        return self.bus

    def run(self, build_plan: PlanBuilder, *, signals: SignalLatch, trace_path: str | None = None,
            trace_max_bytes: int | None = None, step_names: Sequence[str] | None = None,
            on_planned: Callable[[Plan], None] | None = None, passes: int | None = 1,
            on_pass_done: Callable[[int], None] | None = None,
            on_arrival: Callable[[RunResult, Plan], None] | None = None) -> RunResult:
        """Plan with `build_plan` from the read-back position and run it; the last pass's result
        (`result.plan` is its plan). `passes` > 1 (or None: until a signal) runs the plan again
        and again on the same bus and trace, each pass planned from the previous pass's last
        commanded sample (where the head settled, exactly: from the read-back, up to the settle
        tolerance away, every pass would start with a jump). Whatever ends it, the trace's last
        line is a `# stop:` line, a pass refused between passes too. `trace_max_bytes` caps the
        trace (rotation: `TraceWriter`). A signal already in `signals` stops the run before its
        first tick (before the bus opens, if it is not open yet).

        A fault or a stop signal ends the session: the exit policy is applied (once the servos
        were started) and the port closed before the error goes on, so the head is left in its
        defined state even by a caller that catches the error; the next run opens the bus again.
        A refusal (UsageError) leaves the session as it was."""
        try:
            return self._run(build_plan, signals=signals, trace_path=trace_path, trace_max_bytes=trace_max_bytes,
                             step_names=step_names, on_planned=on_planned, passes=passes,
                             on_pass_done=on_pass_done, on_arrival=on_arrival)
        except UsageError:
            raise
        except BaseException:
            self.close(raise_errors=False)
            raise

    def _run(self, build_plan: PlanBuilder, *, signals: SignalLatch, trace_path, trace_max_bytes, step_names,
             on_planned, passes, on_pass_done, on_arrival) -> RunResult:
        with_step = step_names is not None   # a sequence: its plans carry a step column
        trace = _open_trace(trace_path, with_step, trace_max_bytes)   # before the bus: a bad path costs no move
        surveyed, plan = self._start_traced(build_plan, signals, trace)
        progress = None
        loop = None
        ended = False      # the trace has its `# stop:` line
        bus = self.open_bus()   # `_start` opened it
        try:
            start = bus.read_fresh()   # re-reads through transient faults: nothing has moved yet
            if plan is None or (start.pan_deg, start.tilt_deg) != surveyed:   # moved meanwhile
                plan = build_plan(start.pan_deg, start.tilt_deg)
            if on_planned is not None:
                on_planned(plan)
            loop = ControlLoop(self.head, bus, trace=trace, with_step=with_step, sleep=bus.sleep, clock=bus.clock)
            done = 0
            while True:
                last_pass = passes is not None and done + 1 >= passes
                progress = self._progress(plan, step_names, loop.trace_time_s)
                loop.progress = progress
                ended = True       # a run that raises has written it
                result = loop.run(plan, summarize=last_pass)
                ended = last_pass
                _finish(progress)
                done += 1
                if last_pass:
                    break
                if on_pass_done is not None:
                    on_pass_done(done)
                plan = build_plan(float(plan.pan_deg[-1]), float(plan.tilt_deg[-1]))
            result.plan = plan
            if on_arrival is not None:
                on_arrival(result, plan)
            return result
        except BaseException as err:
            if trace is not None and not ended:
                _end_trace(trace, loop, err)
            raise
        finally:
            try:
                _finish(progress)
            finally:
                if trace is not None:
                    trace.close()

    def _start_traced(self, build_plan: PlanBuilder, signals: SignalLatch, trace: TraceWriter | None):
        """`_start`, unless a signal came first; a trace says why it ends, even before the first tick."""
        try:
            if signals.is_set and not self.moved:   # leave the head alone
                raise MotionInterrupted(f"{signals.describe()}: stopped before the bus was opened; nothing moved",
                                        signals.signal_number)
            return self._start(build_plan)
        except BaseException as err:
            if trace is not None:
                _end_trace(trace, None, err)
                with contextlib.suppress(OutputError):
                    trace.close()
            raise

    def start_servos(self) -> "HeadBus":
        """The bus with its servos started, for a live session: surveyed first, so a joint outside
        its configured limits is refused before anything is written."""
        self._start(lambda pan_deg, tilt_deg: None)
        return self.open_bus()

    def _start(self, build_plan: Callable[[float, float], Plan | None]):
        """(surveyed (pan_deg, tilt_deg), plan) on the session's first run: the bus opened, the
        plan made from where the head was surveyed, then the servos started. Every refusal (a
        joint outside its configured limits, a plan that cannot start from there) comes before
        `start()` writes anything, so it changes nothing on the head. (None, None) once started:
        the caller plans from a fresh reading."""
        if self.moved:
            return None, None
        bus = self.open_bus()
        try:
            surveyed = bus.survey()
            plan = build_plan(*surveyed)
            bus.start()
        except BaseException:   # as if never opened: the next run surveys a fresh bus
            self.bus = None
            bus.close()
            raise
        self.moved = True
        return surveyed, plan

    def _progress(self, plan: Plan, step_names, start_s: float):
        if self.progress_factory is None:
            return None
        return self.progress_factory(plan.duration_s, step_names, start_s)

    def close(self, *, raise_errors: bool = True) -> None:
        """Apply the configured exit policy (after any run) and close the port; safe to call
        again. An exit policy that fails is passed to `warn`, else raised (after the port is
        closed) unless `raise_errors` is false (another error is on its way)."""
        bus, self.bus = self.bus, None
        if bus is None:
            return
        moved, self.moved = self.moved, False
        failure: PantiltError | None = None
        try:
            if moved:
                bus.apply_exit_policy()
        except PantiltError as err:
            failure = err
        finally:
            bus.close()
        if failure is not None:
            if self.warn is not None:
                self.warn(f"exit policy not fully applied: {failure}")
            elif raise_errors:
                raise failure


def _finish(progress) -> None:
    finish = getattr(progress, "finish", None)
    if finish is not None:
        finish()


def _end_trace(trace: TraceWriter, loop: ControlLoop | None, err: BaseException) -> None:
    """The `# stop:` line of a run that ended outside the control loop (start-up, or planning the
    next pass): a signal, a refusal (bad input, exit 2) or a fault, with the counters so far."""
    if isinstance(err, MotionInterrupted):
        reason, detail = StopReason.for_stop(err.signal_number), ""
    elif isinstance(err, KeyboardInterrupt):
        reason, detail = StopReason.INTERRUPTED, ""
    else:
        reason = StopReason.REFUSED if isinstance(err, UsageError) else StopReason.FAULT
        detail = str(err) or type(err).__name__
    try:
        if loop is None:
            trace.write_summary(f"stop: {stop_line(reason, detail)}; ticks_sent=0")
        else:
            loop.end_trace(reason, detail)
    except (OSError, OutputError):
        pass    # the trace failing too must not hide why the run ended


def _open_trace(path: str | None, with_step: bool, max_bytes: int | None) -> TraceWriter | None:
    if not path:
        return None
    return open_trace(path, trace_columns(with_step=with_step, with_measured=True) + TIMING_COLUMNS, max_bytes)
