"""`Head`: the pan-tilt head from Python, one bus session per open head.

    from pantilt.controller import Head
    with Head.open() as head:                      # default config: the embedded simulated bus
        result = head.move_to(pan_deg=30, tilt_deg=10, speed_dps=45)
        print(result.duration_s, head.status().joints["pan"].angle_deg)

The same session, planner and checks as the `pantilt` commands (which are built on them), so the
two cannot drift apart. Nothing prints: results are objects (`RunResult`, `Plan`, `Timeline`,
`Status`), errors are the `PantiltError` tree (controller/errors.py), and progress, the planned
move and warnings are optional callbacks. Degrees, seconds, metres.
"""
from __future__ import annotations

import os
import signal
from typing import TYPE_CHECKING, Callable, Sequence

from ..errors import MotionInterrupted, UsageError
from ..geometry import kinematics as kin
from ..motion.planner import Plan
from ..motion.targets import GREAT_CIRCLE
from ..settings.model import MAX_RATE_HZ, MIN_RATE_HZ, HeadConfig
from .head_async import AsyncCalls
from .move_args import (  # noqa: F401 - re-exported: the commands and servers import them from here
    API_NAMES,
    HOME,
    as_sequence,
    check_reachable,
    head_config,
    home_motion,
    make_target,
    make_waypoints,
    move_motion,
    move_planner,
    within,
)
from .output_paths import check_output_paths, trace_outputs
from .stop_token import StopToken

# The bus side (session, control loop, status) and the sequence modules load when a head is opened
# or a sequence is given: planning one move (`pantilt move-to --dry-run`) needs neither.
if TYPE_CHECKING:
    from ..sequence.reader import SequenceFile
    from ..sequence.timeline import Timeline
    from .control_loop import RunResult, SignalLatch
    from .head_status import Status
    from .live_session import LiveSession
    from .session import PlanBuilder, ProgressFactory

class Head(AsyncCalls):
    """One pan-tilt head on one bus session. Use `Head.open()` (a context manager).

    The bus opens lazily, at the first call that needs it (`move_to`, `look_at`, `home`, `run`,
    `status`, `torque`), and stays open for every later call; the servos are started (configured,
    torque on) by the first move, after it was planned from their read-back position, so a move
    refused then changes nothing on the head. `close()` (or leaving the `with` block) applies the
    configured exit policy when the head has moved, then closes the port; it is safe to call twice.
    A head that only switched torque or read status leaves the servos as they are.

    Stopping: `head.stop()` (from any thread) or a `StopToken` passed as `stop=` decelerates the
    move under way within the limits and it raises `MotionInterrupted`. No signal handler is
    installed unless asked (`handle_signals=True`, as the CLI asks): then a stop signal (Ctrl-C,
    SIGTERM, SIGHUP, SIGQUIT) during a move does the same. Otherwise the application's own handlers
    stay in place, and a `KeyboardInterrupt` raised inside a move (Python's default SIGINT) brakes
    the head within its limits, applies the exit policy and goes on up. asyncio: `await
    head.move_to_async(...)`, `run_async`, `home_async` (runtime/head_async.py). A fault or a stop
    applies the exit policy and closes the bus at once (the next call opens it again); a refusal
    (`UsageError`) changes nothing.
    """

    def __init__(self, config: HeadConfig, *, progress: ProgressFactory | None = None,
                 warn: Callable[[str], None] | None = None, handle_signals: bool = False):
        from .session import BusSession

        self.config = config
        self._session = BusSession(config, progress=progress, warn=warn)
        self._warn = warn
        self._closed = False
        self._live: LiveSession | None = None
        self.handle_signals = handle_signals
        self._running_signals: SignalLatch | None = None   # the latch of the run under way, if any

    @classmethod
    def open(cls, config: HeadConfig | str | os.PathLike | None = None, port: str | None = None, *,
             progress: ProgressFactory | None = None, warn: Callable[[str], None] | None = None,
             handle_signals: bool = False) -> "Head":
        """A head for `config` (a YAML path, a `HeadConfig`, or None: the packaged default, whose
        port is `sim`, the embedded simulated bus); `port` overrides the configuration's port.
        `progress(duration_s, step_names, start_s)` makes a per-tick progress sink for each run;
        `warn(text)` gets an exit policy that failed on close (without it, `close()` raises it).
        `handle_signals`: the stop signals stop a move or live session run in the main thread
        (pantilt's handlers in place while it runs); without it pantilt installs no handler."""
        return cls(head_config(config, port), progress=progress, warn=warn, handle_signals=handle_signals)

    def __enter__(self) -> "Head":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self._close(raise_errors=exc is None)

    def close(self) -> None:
        """Apply the exit policy (after any move) and close the bus; again: nothing."""
        self._close(raise_errors=True)

    def _close(self, raise_errors: bool) -> None:
        self._closed = True
        if self._live is not None:
            live, self._live = self._live, None
            live.close(raise_errors=raise_errors)
        self._session.close(raise_errors=raise_errors)

    @property
    def closed(self) -> bool:
        return self._closed

    # ------------------------------------------------------------------ moves
    def move_to(self, pan_deg: float | None = None, tilt_deg: float | None = None, *,
                quat: Sequence[float] | None = None, look_at: Sequence[float] | None = None,
                speed_dps: float | None = None, accel_dps2: float | None = None, jerk_dps3: float | None = None,
                path: str = GREAT_CIRCLE, rate_hz: float | None = None, duration_s: float | None = None,
                trace: str | None = None, trace_max_bytes: int | None = None,
                on_planned: Callable[[Plan], None] | None = None,
                through: Sequence | None = None, stop: StopToken | None = None) -> RunResult:
        """Move to joint angles (`pan_deg`, `tilt_deg`), an orientation (`quat`: w, x, y, z; roll
        about the boresight is dropped) or a point (`look_at`: x, y, z metres, base frame), from
        wherever the head is. Motion settings default to the configuration's motion section;
        `duration_s` fixes the duration (the speed is derived; not with `speed_dps`); `path` is
        "great-circle" or "joint". `through`: waypoints passed on the way without stopping, in
        order, each a (pan_deg, tilt_deg) pair or a target (`JointTarget`, `QuatTarget`,
        `LookAtTarget`): the boresight follows a smooth curve through them (not with path "joint";
        `Plan.waypoints` gives their pass times). `trace`: a CSV with one row per control tick.
        `stop`: a `StopToken` whose `stop()` (any thread, any time) stops this move.
        Returns the run's `RunResult` (`duration_s`, `final_reading`, `ticks_sent`, `plan`, ...)."""
        target = make_target(pan_deg, tilt_deg, quat, look_at)
        motion = move_motion(self.config, speed_dps=speed_dps, accel_dps2=accel_dps2, jerk_dps3=jerk_dps3,
                             rate_hz=rate_hz, path=path, duration_s=duration_s)
        waypoints = make_waypoints(self.config, through, path)
        check_reachable(self.config, target)
        self._check_trace(trace, trace_max_bytes)
        return self._run(move_planner(self.config, target, motion, through=waypoints), trace_path=trace,
                         trace_max_bytes=trace_max_bytes, on_planned=on_planned, stop=stop)

    def look_at(self, x: float, y: float, z: float, **motion) -> RunResult:
        """Point the boresight at (x, y, z) metres in the base frame (x forward, y left, z up);
        `motion`: the keywords of `move_to`."""
        return self.move_to(look_at=(x, y, z), **motion)

    def home(self, speed_dps: float | None = None, *, trace: str | None = None,
             trace_max_bytes: int | None = None, stop: StopToken | None = None) -> RunResult:
        """Move to pan 0, tilt 0 with the configured motion settings (the speed `speed_dps` if
        given; above the slowest joint's max_velocity_dps it is refused, as `move_to` refuses it)."""
        kin.check_joint_pose(self.config, 0.0, 0.0, what="home")
        motion = home_motion(self.config, speed_dps)
        self._check_trace(trace, trace_max_bytes)
        return self._run(move_planner(self.config, HOME, motion), trace_path=trace, trace_max_bytes=trace_max_bytes,
                         stop=stop)

    def run(self, sequence: SequenceFile | str | os.PathLike, *, trace: str | None = None,
            trace_max_bytes: int | None = None, passes: int | None = None,
            on_planned: Callable[[Plan], None] | None = None,
            on_pass_done: Callable[[int], None] | None = None, stop: StopToken | None = None) -> RunResult:
        """Validate, plan and run a sequence (a YAML path, a packaged example's name such as
        "patrol", or a loaded `SequenceFile`) from where the
        head is, on this head's configuration (a `config:` in the file is not used). `loop:
        forever` runs until a stop signal (`MotionInterrupted`), or `passes` passes when given;
        `on_pass_done(n)` after each pass but the last; `stop`: as for `move_to`."""
        from ..sequence.reader import check_speed_limits
        from ..sequence.timeline import step_names
        from .sequence_run import SequencePlanner, check_before_the_bus

        seq = as_sequence(sequence)
        if passes is not None and (not seq.loop_forever or isinstance(passes, bool)
                                   or not isinstance(passes, int) or passes < 1):
            raise UsageError(f"passes={passes!r}: a whole number of at least 1, for a `loop: forever` sequence "
                             "(other sequences repeat with `loop: N` in the file)")
        self._check_trace(trace, trace_max_bytes, sequence=seq)
        check_speed_limits(seq, self.config)
        check_before_the_bus(seq, self.config)
        if not seq.loop_forever:
            passes = 1
        return self._run(SequencePlanner(seq, self.config), trace_path=trace, trace_max_bytes=trace_max_bytes,
                         step_names=step_names(seq), passes=passes, on_planned=on_planned,
                         on_pass_done=on_pass_done, stop=stop)

    def _run(self, build_plan: PlanBuilder, *, stop: StopToken | None = None, **options) -> RunResult:
        from .stop_signals import SignalLatch

        self._check_open()
        with SignalLatch(handle_signals=self.handle_signals, token=stop) as signals:
            self._running_signals = signals
            try:
                result = self._session.run(build_plan, signals=signals, **options)
            finally:
                self._running_signals = None
        if signals.is_set:   # came after the run had ended
            raise MotionInterrupted(f"{signals.describe()} after the move had ended", signals.signal_number)
        return result

    def stop(self) -> bool:
        """From any thread: stop the move, sequence or live session under way (it decelerates
        within the limits and the running call raises `MotionInterrupted`; a live session ends, its
        exit policy applied). False when nothing is under way."""
        return self._stop_with(None)

    def request_stop(self, signal_number: int = signal.SIGINT) -> bool:
        """`stop()` worded as the stop signal `signal_number` would be (its name in the message and
        its exit code): kept for callers of the older API (the web console's STOP)."""
        return self._stop_with(int(signal_number))

    def _stop_with(self, signal_number: int | None) -> bool:
        latch = self._running_signals
        if latch is None:
            live = self._live
            if live is not None and live.running:
                live.end(signal_number)
                return True
            return False
        if signal_number is None:
            latch.stop()
        else:
            latch.set_signal(signal_number)
        return True

    def last_heard_deg(self) -> tuple[float | None, float | None]:
        """(pan_deg, tilt_deg) as last read back on this head's bus (None: not heard yet, or no bus
        open); for a display in another thread while a move runs."""
        bus = self._session.bus
        return (None, None) if bus is None else bus.last_heard_deg()

    # ------------------------------------------------------------------ live
    def follow(self, *, rate_hz: float | None = None, trace: str | None = None,
               trace_max_bytes: int | None = None) -> LiveSession:
        """A live session (`with head.follow() as live:`): the head steered while it moves, by
        targets, jogs and stops from any thread; see `runtime/live_session.py`. Other calls on
        this head wait for it to end (they are refused meanwhile)."""
        # ruckig and the live package: only a live session needs them (the other commands start faster)
        from .live_session import LiveSession

        self._check_open()
        rate_hz = within(API_NAMES["rate"], rate_hz, MIN_RATE_HZ, MAX_RATE_HZ, "Hz")
        self._check_trace(trace, trace_max_bytes)
        live = LiveSession(self.config, self._session, rate_hz=rate_hz, trace_path=trace,
                           trace_max_bytes=trace_max_bytes, warn=self._warn, handle_signals=self.handle_signals)
        self._live = live
        return live

    # ------------------------------------------------------------------ servos
    def status(self) -> Status:
        """Each joint's servo as read now (reads only): `status().joints["pan"].angle_deg`, `.ok`,
        `.problems`, `.notes`."""
        from .head_status import read_status

        self._check_open()
        return read_status(self.config, self._session.open_bus())

    def torque(self, on: bool) -> None:
        """Torque on (holds where the head is; refused when a joint is outside its limits) or off
        (limp) for both joints."""
        self._check_open()
        self._session.open_bus().set_torque(bool(on))

    # ------------------------------------------------------------------ dry runs (no bus)
    def plan_move(self, pan_deg: float | None = None, tilt_deg: float | None = None, *,
                  quat: Sequence[float] | None = None, look_at: Sequence[float] | None = None,
                  speed_dps: float | None = None, accel_dps2: float | None = None, jerk_dps3: float | None = None,
                  path: str = GREAT_CIRCLE, rate_hz: float | None = None, duration_s: float | None = None,
                  from_pan_deg: float = 0.0, from_tilt_deg: float = 0.0, through: Sequence | None = None) -> Plan:
        """The `Plan` `move_to` would run from (`from_pan_deg`, `from_tilt_deg`); nothing moves."""
        target = make_target(pan_deg, tilt_deg, quat, look_at)
        motion = move_motion(self.config, speed_dps=speed_dps, accel_dps2=accel_dps2, jerk_dps3=jerk_dps3,
                             rate_hz=rate_hz, path=path, duration_s=duration_s)
        waypoints = make_waypoints(self.config, through, path)
        check_reachable(self.config, target)
        kin.check_joint_pose(self.config, from_pan_deg, from_tilt_deg, what="start")
        return move_planner(self.config, target, motion, through=waypoints)(from_pan_deg, from_tilt_deg)

    def plan_sequence(self, sequence: SequenceFile | str | os.PathLike, *, from_pan_deg: float = 0.0,
                      from_tilt_deg: float = 0.0) -> Timeline:
        """The planned `Timeline` of one pass of a sequence from the given start; nothing moves."""
        from ..sequence.reader import check_speed_limits
        from ..sequence.timeline import check_forever_loop, plan_sequence

        seq = as_sequence(sequence)
        check_speed_limits(seq, self.config)
        kin.check_joint_pose(self.config, from_pan_deg, from_tilt_deg, what="start")
        timeline = plan_sequence(seq, self.config, from_pan_deg, from_tilt_deg)
        check_forever_loop(seq, self.config, timeline)
        return timeline

    def _check_trace(self, trace, trace_max_bytes, sequence: SequenceFile | None = None) -> None:
        """UsageError for a trace the CLI's --trace would refuse (runtime/output_paths.py): a
        directory, a device, the bus port, the configuration's or the sequence's own file."""
        if trace is None or trace == "":   # not given (as the CLI takes an empty --trace)
            return
        if not isinstance(trace, (str, os.PathLike)) or not isinstance(os.fspath(trace), str):
            raise UsageError(f"trace: give a file path (str or os.PathLike), not {trace!r}")
        inputs = [("sequence file", sequence.path if sequence else None), ("configuration file", self.config.source)]
        check_output_paths(trace_outputs("trace", trace, trace_max_bytes is not None), inputs,
                           port=self.config.bus.port)

    def _check_open(self) -> None:
        if self._closed:
            raise UsageError("this Head is closed; open a new one with Head.open()")
        if self._live is not None and self._live.running:
            raise UsageError("this Head is in a live session (follow()): steer it through that session, "
                             "or close the session first")
