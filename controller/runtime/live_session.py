"""The live session: the head steered while it moves (`Head.follow()`, `pantilt follow`).

    with head.follow() as live:
        live.target(pan_deg=10, tilt_deg=5)            # from any thread, as often as you like
        live.jog(pan_dps=20, timeout_s=0.5)            # the dead-man: renew it or it stops
        live.wait_settled(timeout_s=5)
        print(live.state().pan_deg)

The session runs the motion engine (`engine.py`) on an `OnlineSource` (`live_source.py`) at the
control rate: each tick it takes the latest command (commands coalesce: a client sending 10,000 a
second adds no lag, only the newest counts), resolves it to a joint setpoint near where the head is
going (`live/resolve.py`), lets the online generator (`live/generator.py`) make the tick's sample,
sends it and reads both servos back. A target from rest is planned in full and run as `move-to`
runs it (`live_path.py`); every later target is taken up live from the current motion.

Time: the loop runs on the bus's clock and sleeps through the bus (`HeadBus.clock`, `.sleep`). On
a device (or the emulator on a pty) it runs in its own thread on `time.monotonic`. On virtual
time (`sim_factory.virtual_sim()`, the `virtual_head` fixtures: a `VirtualBus`) there is no
thread: the session is *stepped*, its ticks run in the thread that waits on it, in head time:
`run_for(seconds)` runs the loop for that long, `wait_settled(timeout_s)` until settled or
`timeout_s` of head time, `on_bus()` for one tick, `close()` until the head rests. Commands may
still come from any thread; one thread at a time steps. A 10 s jog there costs milliseconds.

Faults end as in `move-to` (the same monitors, the same stop): a servo that stops answering, a
following error, a hardware error, a stop signal (Ctrl-C, SIGTERM, ... when the session was
entered in the main thread of a head opened with `handle_signals=True`), `Head.stop()` or `end()`
decelerate the head within its limits; the loop then applies the exit policy and closes the bus,
and every later call (`target()`, `wait_settled()`, `close()`) raises that error (the
`PantiltError` tree). Any other exception inside the loop, of any type (a bug, an `on_state`
callback's error), takes the same path and is raised as `LiveLoopFault` from the original
(runtime/loop_faults.py). A port that vanished ends at once (nothing can be sent). Leaving the
`with` block (or `close()`) stops the head within its limits, then applies the exit policy.
"""
from __future__ import annotations

import threading
import time
from dataclasses import replace
from typing import TYPE_CHECKING, Any, Callable, Mapping

from ..camera.tracker import PixelTracker
from ..errors import MotionError, MotionInterrupted, UsageError
from ..live.commands import (
    Command,
    CommandError,
    ImageCommand,
    JogCommand,
    LostCommand,
    PixelCommand,
    SkyCommand,
    StopCommand,
    TargetCommand,
    parse_command,
)
from ..live.generator import JointLimit, OnlineGenerator, PlannedPath
from ..live.wire_json import describe
from ..settings.model import HeadConfig
from .engine import EndRequested, Engine
from .live_commands import LiveCommands
from .live_intake import Errand, Inbox, Intake, TargetProvider, check_seconds
from .live_source import OnlineSource
from .live_state import LiveState
from .loop_faults import as_pantilt_error
from .pose_history import PoseHistory
from .stop_signals import SignalLatch
from .stop_token import StopReason, StopToken, stop_line
from .tick_stats import ErrorHistogram
from .timer_slack import tight_timer_slack
from .trace import TIMING_COLUMNS, TraceWriter, open_trace, trace_columns

if TYPE_CHECKING:
    from .session import BusSession

__all__ = ["LiveSession", "LiveState", "TARGET_COLUMNS", "TargetProvider"]

TARGET_COLUMNS = ("pan_target", "tilt_target")
STEPPED_CLOSE_S = 60.0   # head time a stepped session's close() may take to bring the head to rest


class LiveSession(LiveCommands):
    """One live session on a head's bus session; see the module docstring. Use as a context manager."""

    def __init__(self, head: HeadConfig, session: "BusSession", *, rate_hz: float | None = None,
                 trace_path: str | None = None, trace_max_bytes: int | None = None,
                 warn: Callable[[str], None] | None = None, clock: Callable[[], float] | None = None,
                 handle_signals: bool = False, stepped: bool | None = None):
        self.head = head
        self.rate_hz = float(rate_hz if rate_hz is not None else head.motion.control_rate_hz)
        self.period_s = 1.0 / self.rate_hz
        self._session = session
        self._trace_path, self._trace_max_bytes = trace_path, trace_max_bytes
        self._command_clock = clock            # when commands came in (None: the bus's clock)
        self._stepped_asked = stepped          # None: stepped on virtual time (module docstring)
        self.stepped = False
        self._inbox = Inbox()
        self._lock = self._inbox.lock
        self._thread: threading.Thread | None = None
        self._started = self._ended = False
        self._failure: BaseException | None = None
        self._state: LiveState | None = None
        self._latch: SignalLatch | None = None
        self._handle_signals = handle_signals
        self._stop_token = StopToken()        # `end()`: stop, then end the session as a signal would
        self.stop_reason: StopReason | None = None   # why the loop ended, once it has
        self.latencies = ErrorHistogram()     # command in -> its first goal written, s
        self.notes: list[str] = []            # what was reported through `warn` (clamped targets)
        self._intake = Intake(head, self.rate_hz, warn, self.notes)
        self.poses = PoseHistory(self.rate_hz)   # the read-back pose by the loop's clock (`pose_at`)
        self._pixel_tracker: PixelTracker | None = None   # pixel targets (`look_at_pixel`)
        # called in the loop thread with each tick's state (the web console's push): must be quick
        self.on_state: Callable[[LiveState], None] | None = None

    # ------------------------------------------------------------------ lifetime
    def __enter__(self) -> "LiveSession":
        self.start()
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self.close(raise_errors=exc is None)

    def start(self) -> None:
        """Open the bus, start the servos (surveyed first: a refusal changes nothing) and the loop."""
        if self._started:
            raise UsageError("this live session was started already")
        trace = self._open_trace()
        try:
            if self._handle_signals and threading.current_thread() is threading.main_thread():
                self._latch = SignalLatch(handle_signals=True).__enter__()
            bus = self._session.start_servos()
            start = bus.read_fresh()
        except BaseException:
            self._end_latch()
            if trace is not None:
                trace.close()
            raise
        self._build(bus, trace, start)
        self._started = True
        if not self.stepped:
            self._thread = threading.Thread(target=self._run, name="pantilt-live", daemon=True)
            self._thread.start()

    def _build(self, bus, trace: TraceWriter | None, start) -> None:
        """The engine on the bus's clock and the online source from the start reading."""
        from . import sim_factory

        pan_deg, tilt_deg = start.pan_deg, start.tilt_deg
        generator = OnlineGenerator(JointLimit.of(self.head.pan), JointLimit.of(self.head.tilt), self.period_s,
                                    (pan_deg, tilt_deg), jerk_dps3=self.head.motion.jerk_dps3)
        self._state = LiveState(0.0, pan_deg, tilt_deg, pan_deg, tilt_deg, 0.0, 0.0, None, "hold", False, False,
                                0, 0, 0, 0, 0, True)
        self._bus, self._trace = bus, trace
        self.stepped = sim_factory.on_virtual_time(bus) if self._stepped_asked is None else self._stepped_asked
        self._engine = Engine(self.head, bus, clock=bus.clock, sleep=bus.sleep, trace=trace, timed=True)
        self._engine.result.final_reading = start
        self.poses.add(bus.clock(), pan_deg, tilt_deg)    # a picture taken from now on has its pose
        self._source = OnlineSource(generator, self._inbox, self._intake, stop_request=self._stop_request,
                                    publish=self._publish, on_state=lambda: self.on_state,
                                    latency=self.latencies.add, poses=self.poses)
        self._engine.begin((pan_deg, tilt_deg))
        self._engine.restart(self._source)

    @property
    def _provider(self) -> TargetProvider | None:
        """The `track()` provider asked every tick, if any."""
        return self._inbox.provider

    @property
    def _generator(self) -> OnlineGenerator:
        """The online generator the loop steps (replaced by a braking one if it raised)."""
        return self._source.generator

    def close(self, *, raise_errors: bool = True) -> None:
        """Stop within the limits, apply the exit policy, close the bus; raise what ended the loop
        (a fault, a signal) unless `raise_errors` is false. Safe to call again."""
        if self._started:
            with self._lock:
                self._inbox.quit = True
            if self.stepped:   # bounded: on virtual time a loop that never rests must not hang its caller
                self._advance(self._bus.clock() + STEPPED_CLOSE_S)
                if not self._ended:
                    self._failure = MotionError(f"the live session did not come to rest within {STEPPED_CLOSE_S:g} s "
                                                "(head time) of closing")
                    self._finish()
            thread = self._thread
            while thread is not None and thread.is_alive():
                thread.join(0.1)      # in slices: the main thread keeps taking signals
        self._end_latch()
        failure, self._failure = self._failure, None
        if failure is not None and raise_errors:
            raise failure

    def end(self, signal_number: int | None = None) -> None:
        """From any thread: decelerate within the limits and end the session, as a stop signal
        would (`close()` then raises MotionInterrupted; `signal_number` names the signal in it)."""
        if signal_number is None:
            self._stop_token.stop()
        else:
            self._stop_token.set_signal(signal_number)

    def _end_latch(self) -> None:
        latch, self._latch = self._latch, None
        if latch is not None and threading.current_thread() is threading.main_thread():
            latch.__exit__(None, None, None)

    @property
    def running(self) -> bool:
        return self._started and not self._ended

    def run_for(self, seconds: float) -> None:
        """Let the session run for `seconds` of head time: on virtual time (stepped) the loop's
        ticks run now, in this thread; on real time this waits (the loop has its own thread)."""
        check_seconds("seconds", seconds)
        if not self.stepped:
            deadline_s = time.monotonic() + seconds
            while self.running and time.monotonic() < deadline_s:
                time.sleep(min(0.05, max(deadline_s - time.monotonic(), 0.0)))
            return
        self._advance(self._bus.clock() + seconds)

    # ------------------------------------------------------------------ commands (any thread)
    def command(self, command: Command | ImageCommand | SkyCommand | PlannedPath | Mapping) -> None:
        """Send a command (a `Command`, or its JSON object form: see `live/commands.py`); only the
        latest one counts. Anything else is refused (CommandError, a UsageError) and the session
        goes on. Raises the error that ended the session, if it has ended."""
        if isinstance(command, Mapping):
            command = parse_command(command)
        if isinstance(command, SkyCommand):     # {"sky": "sun"}, {"tle": [...]}: computed every tick
            self.track(self._sky_provider(command))
            return
        if isinstance(command, (PixelCommand, LostCommand)):    # the camera's: camera/tracker.py
            self.pixel_tracker().take(command)
            return
        elif not isinstance(command, (TargetCommand, JogCommand, StopCommand, PlannedPath)):
            raise CommandError(f"expected a live command or its JSON object such as {{\"pan\": 10, \"tilt\": 5}}, "
                               f"got {describe(command)}")
        arrived_s = self._now()
        with self._lock:
            self._raise_if_ended()
            self._inbox.put(command, arrived_s)

    def _now(self) -> float:
        clock = self._command_clock or (self._bus.clock if self._started else time.monotonic)
        return clock()

    def hold_target(self) -> None:
        """The target stops moving where it is by the next tick (after any command still pending):
        a target sent with a rate is then settled on (`pantilt follow` at the end of input)."""
        with self._lock:
            self._raise_if_ended()
            self._inbox.freeze = True

    def track(self, provider: TargetProvider) -> None:
        """Follow a moving target computed every tick: `provider(now_s)` is called on the loop
        thread with the loop's clock (`now_s()`) and returns a `TargetCommand` (a pose or direction
        and its rate: the feed-forward) or None to keep the last one. It must be quick (well under a
        tick) and must not call the session. Any other command ends the tracking; an exception
        raised by the provider brakes the head and ends the session (LiveLoopFault)."""
        if not callable(provider) and hasattr(provider, "azel_deg"):   # a sky target: `live.track(sun())`
            provider = self._sky_provider(provider)
        if not callable(provider):
            raise UsageError(f"track: expected a callable provider(now_s), got {describe(provider)}")
        with self._lock:
            self._raise_if_ended()
            self._inbox.received += 1
            self._inbox.latest = None
            self._inbox.provider = provider

    def now_s(self) -> float:
        """The loop's clock (time.monotonic on a real bus, the virtual clock in tests)."""
        return self._now()

    def pose_at(self, t_s: float) -> tuple[float, float] | None:
        """(pan_deg, tilt_deg) read back at `t_s` on the loop's clock, interpolated between
        readings; None when `t_s` is older than the history (about 10 s)."""
        return self.poses.pose_at(t_s)

    def on_bus(self, errand: Callable[[Any], Any], timeout_s: float = 5.0) -> Any:
        """`errand(bus)` run by the loop between two ticks (the bus is the loop's alone); its
        result, or what it raised. TimeoutError when the loop did not get to it in time."""
        job = Errand(errand)
        with self._lock:
            self._raise_if_ended()
            self._inbox.errands.append(job)
        if self.stepped:
            self._advance(self._bus.clock() + self.period_s)   # one tick runs it
        if not job.done.wait(0.0 if self.stepped else timeout_s):
            raise TimeoutError("the live session's loop did not run the bus errand in time")
        if job.error is not None:
            raise job.error
        return job.result

    def state(self) -> LiveState:
        with self._lock:
            assert self._state is not None, "start() the session first"
            return self._state

    def wait_settled(self, timeout_s: float) -> bool:
        """True once the head rests on its target (read back within the settle tolerance), False
        after `timeout_s` (of head time, when stepped); raises the error that ended the session."""
        check_seconds("timeout_s", timeout_s)
        if self.stepped:
            deadline_s = self._bus.clock() + timeout_s
            while not self._settled_now():
                if self._bus.clock() >= deadline_s:
                    return False
                self._advance(min(self._bus.clock() + self.period_s, deadline_s))
            return True
        deadline_s = time.monotonic() + timeout_s
        with self._lock:
            while not self._settled_now():
                remaining_s = deadline_s - time.monotonic()
                if remaining_s <= 0:
                    return False
                self._lock.wait(min(remaining_s, 0.1))
            return True

    def _settled_now(self) -> bool:
        """Settled after every command sent so far was taken up (by the tick of this state)."""
        with self._lock:
            self._raise_if_ended()
            state = self._state
            return state is not None and state.settled and state.last_command == self._inbox.received

    def _raise_if_ended(self) -> None:
        if self._ended and self._state is not None:
            failure = self._failure
            if failure is not None:
                raise failure
            raise UsageError("this live session has ended")

    # ------------------------------------------------------------------ the loop
    def _run(self) -> None:
        """The loop thread (real time): the engine until the session ends."""
        self._advance(None)

    def _advance(self, until_s: float | None) -> None:
        """Run the engine's ticks until the bus clock reaches `until_s` (None: until the session
        ends); then, if it ended, end the session."""
        if self._ended:
            return
        ended = True
        try:
            with tight_timer_slack():
                ended = self._engine.run(until_s=until_s)
        except EndRequested:
            pass
        except KeyboardInterrupt:        # in the stepping thread: braked by the engine; it goes on up
            self._finish(StopReason.INTERRUPTED)
            raise
        except BaseException as err:     # whatever it was, the caller gets a PantiltError
            self._failure = as_pantilt_error(err, "running the loop")
        if ended:
            self._finish()

    def _stop_request(self) -> BaseException | None:
        for token in (self._latch, self._stop_token):
            if token is not None and token.is_set:
                return MotionInterrupted(token.describe(), token.signal_number)
        if self._inbox.quit:
            return EndRequested()
        return None

    def _publish(self, state: LiveState) -> None:
        with self._lock:
            self._state = state
            self._lock.notify_all()

    def _finish(self, reason: StopReason | None = None) -> None:
        detail = "" if self._failure is None or reason is not None else str(self._failure)
        if reason is None:
            reason = StopReason.DONE if self._failure is None else StopReason.FAULT
        if isinstance(self._failure, MotionInterrupted):
            reason, detail = StopReason.for_stop(self._failure.signal_number), ""
        self.stop_reason = reason
        inbox = self._inbox
        self._engine.close_trace(stop_line(reason, detail), f" commands={inbox.received} commands_taken={inbox.taken}")
        try:
            self._session.close(raise_errors=True)     # the exit policy
        except BaseException as err:
            if self._failure is None:
                self._failure = as_pantilt_error(err, "applying the exit policy")
        with self._lock:
            self._ended = True
            if self._state is not None:
                self._state = replace(self._state, running=False)
            jobs, self._inbox.errands = self._inbox.errands, []
            self._lock.notify_all()
        for job in jobs:
            job.error = self._failure or UsageError("this live session has ended")
            job.done.set()

    def _open_trace(self) -> TraceWriter | None:
        if not self._trace_path:
            return None
        return open_trace(self._trace_path, trace_columns(with_measured=True) + TARGET_COLUMNS + TIMING_COLUMNS,
                          self._trace_max_bytes)
