"""The commands' way onto the bus: a `BusSession` (the one the Python API's `Head` uses) with the
command line's reports: the progress line, the arrival line, the exit-policy warning, and a stop
signal caught anywhere from opening the trace to closing the bus."""
from __future__ import annotations

import signal
import sys
from typing import Callable

from ..errors import MotionInterrupted
from ..motion.planner import Plan
from ..runtime.control_loop import RunResult, SignalLatch
from ..runtime.head import move_planner
from ..runtime.session import BusSession, PlanBuilder
from ..settings.model import HeadConfig
from .progress import ProgressLine


def execute_move(head: HeadConfig, target, *, speed_dps: float, accel_dps2: float, rate_hz: float,
                 jerk_dps3: float | None = None, duration_s: float | None = None,
                 trace_path: str | None = None, trace_max_bytes: int | None = None,
                 on_planned: Callable[[Plan], None] | None = None) -> int:
    """Move the head to `target` from wherever it is; exit code 0 when it arrived."""
    motion = dict(speed_dps=speed_dps, accel_dps2=accel_dps2, rate_hz=rate_hz, jerk_dps3=jerk_dps3,
                  duration_s=duration_s)
    return execute_timeline(head, move_planner(head, target, motion), trace_path=trace_path,
                            trace_max_bytes=trace_max_bytes,
                            on_planned=on_planned)


def execute_timeline(head: HeadConfig, build_plan: PlanBuilder, *, progress_label: str = "", **options) -> int:
    """Plan with `build_plan` from the read-back position and run it on one bus session; exit code
    0 on arrival, which is printed. Options: see `BusSession.run`.

    From opening the trace to closing the bus, a stop signal (SIGINT, SIGTERM, SIGHUP, SIGQUIT) is
    a clean stop, wherever it comes (start-up, planning, between passes, the exit policy): before
    the bus opens, it is not opened; after, the next run stops before its first tick; either way
    MotionInterrupted and a trace `# stop:` line, and the exit policy once the bus was open.
    """
    with SignalLatch(handle_signals=True) as signals:
        session = BusSession(head, progress=progress_line, warn=warn)
        try:
            session.run(build_plan, signals=signals, on_arrival=arrival_reporter(progress_label), **options)
        finally:   # whatever the outputs did, the head gets its exit policy
            session.close()
    if signals.signal_number is not None:   # came after the last run had ended
        name = signal.Signals(signals.signal_number).name
        raise MotionInterrupted(f"{name} after the move had ended; exit policy applied", signals.signal_number)
    return 0


def progress_line(duration_s: float, step_names, start_s: float) -> ProgressLine:
    return ProgressLine(duration_s, step_names, start_s=start_s)


def warn(text: str) -> None:
    print(f"pantilt: warning: {text}", file=sys.stderr)


def arrival_reporter(label: str = "") -> Callable[[RunResult, Plan], None]:
    def report(result: RunResult, plan: Plan) -> None:
        print(arrival_line(result, plan, label))
    return report


def arrival_line(result: RunResult, plan: Plan, label: str = "") -> str:
    """`arrived at pan .. deg, tilt .. deg (target ..) after .. s, N ticks, M late`."""
    reading = result.final_reading
    where = ""
    if reading is not None:
        where = f" at pan {reading.pan_deg:.2f} deg, tilt {reading.tilt_deg:.2f} deg"
    prefix = f"{label}: " if label else ""
    took_s = plan.duration_s if result.arrived_after_s is None else result.arrived_after_s
    planned = ""
    if abs(took_s - plan.duration_s) >= 0.005:   # differs as printed: a servo's own limit, say
        planned = f" (planned {plan.duration_s:.2f} s)"
    return (f"{prefix}arrived{where} (target pan {plan.pan_deg[-1]:.2f} deg, tilt {plan.tilt_deg[-1]:.2f} deg)"
            f" after {took_s:.2f} s{planned}, {result.ticks_sent} ticks, {result.ticks_late} late")
