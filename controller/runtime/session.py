"""Running plans on a bus: open it, start the servos, plan from the read-back position, stream the
plan through the control loop, apply the exit policy whatever happened, close.

This is the one place where commands (`move-to`, `home`, `run`) meet the driver. The plan is made
from the head's position as read by `HeadBus.survey()`, before `start()` writes anything, so a
refusal (a joint outside the configured limits, a target that cannot be reached from where the head
really is) changes nothing on the head; it is made again only if the head moved while starting.
"""
from __future__ import annotations

import contextlib
import signal
import sys
from typing import Callable, Sequence

from ..settings.model import HeadConfig
from .control_loop import ControlLoop, RunResult, SignalLatch
from ..errors import MotionInterrupted, OutputError, PantiltError, UsageError
from ..motion.plan import Plan
from ..motion.planner import plan_move
from ..cli.progress import ProgressLine
from .trace import TraceWriter, trace_columns

PlanBuilder = Callable[[float, float], Plan]   # (from_pan_deg, from_tilt_deg) -> Plan


def open_head_bus(head: HeadConfig, *, start: bool = True):
    """An opened, started `HeadBus` (servos pinged, configured, torque on; only opened when not
    `start`). Caller closes it."""
    from pantilt.drivers.head_bus import HeadBus

    bus = HeadBus(head)
    try:
        bus.open()
        if start:
            bus.start()
    except BaseException:
        bus.close()
        raise
    return bus


def execute_move(head: HeadConfig, target, *, speed_dps: float, accel_dps2: float, rate_hz: float,
                 jerk_dps3: float | None = None, duration_s: float | None = None,
                 trace_path: str | None = None, trace_max_bytes: int | None = None,
                 on_planned: Callable[[Plan], None] | None = None) -> int:
    """Move the head to `target` from wherever it is; exit code 0 when it arrived."""
    def build(from_pan_deg: float, from_tilt_deg: float) -> Plan:
        return plan_move(head, from_pan_deg, from_tilt_deg, target, speed_dps=speed_dps,
                         accel_dps2=accel_dps2, rate_hz=rate_hz, jerk_dps3=jerk_dps3,
                         duration_s=duration_s)

    return execute_timeline(head, build, trace_path=trace_path, trace_max_bytes=trace_max_bytes,
                            on_planned=on_planned)


def execute_timeline(head: HeadConfig, build_plan: PlanBuilder, **options) -> int:
    """Plan with `build_plan` from the read-back position and run it; exit code 0 on arrival.
    Options: see `_run_timeline`.

    From opening the trace to closing the bus, a stop signal (SIGINT, SIGTERM, SIGHUP, SIGQUIT) is
    a clean stop, wherever it comes (start-up, planning, between passes, the exit policy): before
    the bus opens, it is not opened; after, the next run stops before its first tick; either way
    MotionInterrupted and a trace `# stop:` line, and the exit policy once the bus was open.
    """
    with SignalLatch() as signals:
        code = _run_timeline(head, build_plan, signals=signals, **options)
    if signals.signal_number is not None:   # came after the last run had ended
        name = signal.Signals(signals.signal_number).name
        raise MotionInterrupted(f"{name} after the move had ended; exit policy applied", signals.signal_number)
    return code


def _run_timeline(head: HeadConfig, build_plan: PlanBuilder, *, signals: SignalLatch,
                  trace_path: str | None = None, trace_max_bytes: int | None = None,
                  step_names: Sequence[str] | None = None, progress_label: str = "",
                  on_planned: Callable[[Plan], None] | None = None, passes: int | None = 1,
                  on_pass_done: Callable[[int], None] | None = None) -> int:
    """`passes` > 1 (or None: until a signal) runs the plan again and again on the same bus and
    trace, each pass planned from the previous pass's last commanded sample (where the head settled,
    exactly: from the read-back, up to the settle tolerance away, every pass would start with a jump).
    Whatever ends it, the trace's last line is a `# stop:` line, a pass refused between passes too.
    `trace_max_bytes` caps the trace (rotation: `TraceWriter`)."""
    with_step = step_names is not None   # a sequence: its plans carry a step column
    trace = _open_trace(trace_path, with_step, trace_max_bytes)   # before the bus: a bad path costs no move
    try:
        if signals.signal_number is not None:   # nothing opened yet: leave the head alone
            name = signal.Signals(signals.signal_number).name
            raise MotionInterrupted(f"{name}: stopped before the bus was opened; nothing moved",
                                    signals.signal_number)
        bus, surveyed, plan = _open_and_plan(head, build_plan)
    except BaseException as err:
        if trace is not None:   # the trace says why it ends, even before the first tick
            _end_trace(trace, None, err)
            with contextlib.suppress(OutputError):
                trace.close()
        raise
    progress = None
    loop = None
    ended = False      # the trace has its `# stop:` line
    try:
        start = bus.read_fresh()   # re-reads through transient faults: nothing has moved yet
        if (start.pan_deg, start.tilt_deg) != surveyed:   # moved meanwhile (a limp joint as torque came on)
            plan = build_plan(start.pan_deg, start.tilt_deg)
        if on_planned is not None:
            on_planned(plan)
        loop = ControlLoop(head, bus, trace=trace, with_step=with_step)
        done = 0
        while True:
            last_pass = passes is not None and done + 1 >= passes
            progress = ProgressLine(plan.duration_s, step_names, start_s=loop.trace_time_s)
            loop.progress = progress
            ended = True       # a run that raises has written it
            result = loop.run(plan, summarize=last_pass)
            ended = last_pass
            progress.finish()
            done += 1
            if last_pass:
                break
            if on_pass_done is not None:
                on_pass_done(done)
            plan = build_plan(float(plan.pan_deg[-1]), float(plan.tilt_deg[-1]))
        _report_arrival(result, plan, progress_label)
        return 0
    except BaseException as err:
        if trace is not None and not ended:
            _end_trace(trace, loop, err)
        raise
    finally:
        try:
            if progress is not None:
                progress.finish()
            if trace is not None:
                trace.close()
        finally:   # whatever the outputs did, the head gets its exit policy
            _safe_exit(bus)


def _open_and_plan(head: HeadConfig, build_plan: PlanBuilder):
    """(bus, surveyed (pan_deg, tilt_deg), plan): the bus opened, the plan made from where the head
    was surveyed, then the servos started. Every refusal (a joint outside its configured limits, a
    plan that cannot start from there) comes before `start()` writes anything, so it changes
    nothing on the head. The caller closes the bus."""
    bus = open_head_bus(head, start=False)
    try:
        surveyed = bus.survey()
        plan = build_plan(*surveyed)
        bus.start()
    except BaseException:
        bus.close()
        raise
    return bus, surveyed, plan


def _end_trace(trace: TraceWriter, loop: ControlLoop | None, err: BaseException) -> None:
    """The `# stop:` line of a run that ended outside the control loop (start-up, or planning the
    next pass): a signal, a refusal (bad input, exit 2) or a fault, with the counters so far."""
    if isinstance(err, MotionInterrupted):
        reason = f"stopped by {signal.Signals(err.signal_number).name}"
    else:
        kind = "refused" if isinstance(err, UsageError) else "fault"
        reason = f"{kind}: {err or type(err).__name__}"
    try:
        if loop is None:
            trace.write_summary(f"stop: {reason}; ticks_sent=0")
        else:
            loop.end_trace(reason)
    except (OSError, OutputError):
        pass    # the trace failing too must not hide why the run ended


def _open_trace(path: str | None, with_step: bool, max_bytes: int | None) -> TraceWriter | None:
    if not path:
        return None
    try:
        return TraceWriter(path, trace_columns(with_step=with_step, with_measured=True), max_bytes=max_bytes)
    except OSError as err:
        raise UsageError(f"cannot write the trace {path}: {err.strerror or err}") from err


def _safe_exit(bus) -> None:
    """Apply the configured exit policy and close, even after a fault (a second fault is reported)."""
    try:
        bus.apply_exit_policy()
    except PantiltError as err:
        print(f"pantilt: warning: exit policy not fully applied: {err}", file=sys.stderr)
    finally:
        bus.close()


def _report_arrival(result: RunResult, plan: Plan, label: str) -> None:
    reading = result.final_reading
    where = ""
    if reading is not None:
        where = f" at pan {reading.pan_deg:.2f} deg, tilt {reading.tilt_deg:.2f} deg"
    prefix = f"{label}: " if label else ""
    took_s = plan.duration_s if result.arrived_after_s is None else result.arrived_after_s
    planned = ""
    if abs(took_s - plan.duration_s) >= 0.005:   # differs as printed: a servo's own limit, say
        planned = f" (planned {plan.duration_s:.2f} s)"
    print(f"{prefix}arrived{where} (target pan {plan.pan_deg[-1]:.2f} deg, tilt {plan.tilt_deg[-1]:.2f} deg)"
          f" after {took_s:.2f} s{planned}, {result.ticks_sent} ticks, {result.ticks_late} late")
