"""The live session: the head steered while it moves (`Head.follow()`, `pantilt follow`).

    with head.follow() as live:
        live.target(pan_deg=10, tilt_deg=5)            # from any thread, as often as you like
        live.jog(pan_dps=20, timeout_s=0.5)            # the dead-man: renew it or it stops
        live.wait_settled(timeout_s=5)
        print(live.state().pan_deg)

The control loop runs in its own thread at the control rate: each tick it takes the latest
command (commands coalesce: a client sending 10,000 a second adds no lag, only the newest counts),
resolves it to a joint setpoint near where the head is going (`live/resolve.py`), lets the online
generator (`live/generator.py`) make the tick's sample, sends it and reads both servos back.
A target from rest is planned in full, as `move-to` would move (`PlannedPath`); every later
target is taken up live from the current motion.

Every goal goes through the step clamp (`goal_limiter.py`): a late tick never sends more motion
than the joints' max_velocity_dps allows over the time since the last goal; the generator is not
stepped ahead of the goals by more than a sample (the motion is delayed, never sped up).

Faults end as in `move-to`: a servo that stops answering, a following error, a hardware error,
a stop signal (Ctrl-C, SIGTERM, ... when the session was entered in the main thread of a head
opened with `handle_signals=True`), `Head.stop()` or `end()` decelerate the head within its
limits; the loop thread then applies the exit policy and closes the bus, and every later call
(`target()`, `wait_settled()`, `close()`) raises that error (the `PantiltError` tree). Any other
exception inside the loop, of any type (a bug, an `on_state` callback's error), takes the same
path and is raised as `LiveLoopFault` from the original (runtime/loop_faults.py). A port that
vanished ends at once (nothing can be sent). Leaving the `with` block (or `close()`) stops the
head within its limits, then applies the exit policy.
"""
from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any, Callable, Mapping, Sequence

from ..camera.tracker import PixelTracker
from ..errors import FollowingError, MotionInterrupted, OutputError, PantiltError, ServoError, UsageError
from ..geometry import kinematics as kin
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
from ..live.generator import Jog, JointLimit, OnlineGenerator, PlannedPath, Stop, Tick
from ..live.resolve import resolve
from ..live.wire_json import describe
from ..motion.planner import plan_move
from ..motion.targets import JointTarget
from ..settings.model import HeadConfig
from .control_loop import AT_REST_DPS
from .following_error import FollowingMonitor
from .goal_limiter import GoalLimiter, PathFollower
from .loop_faults import FaultGuard, LiveLoopFault, as_pantilt_error, at_rest_fault, braking_generator
from .pose_history import PoseHistory
from .stale_reads import StaleReadMonitor
from .stop_signals import SignalLatch
from .stop_token import StopReason, StopToken, stop_line
from .tick_stats import ErrorHistogram
from .timer_slack import tight_timer_slack
from .trace import TIMING_COLUMNS, TraceWriter, trace_columns

if TYPE_CHECKING:
    from .session import BusSession

TARGET_COLUMNS = ("pan_target", "tilt_target")

TargetProvider = Callable[[float], "TargetCommand | None"]   # `track()`: now_s -> this tick's target


@dataclass(frozen=True)
class LiveState:
    """The head as of the last tick (degrees, deg/s, seconds since the session started)."""

    t_s: float
    pan_deg: float               # read back (NaN before the first reading)
    tilt_deg: float
    pan_cmd_deg: float           # commanded this tick
    tilt_cmd_deg: float
    pan_dps: float               # commanded velocity
    tilt_dps: float
    target: tuple[float, float] | None   # the joint setpoint (pan_deg, tilt_deg) run to, if any
    mode: str                    # "hold", "track", "planned", "jog" or "stop"
    settled: bool                # at rest on the target (or at rest), read back within the settle tolerance
    stale: bool                  # this tick's read-back failed (values are the last good ones)
    ticks: int
    ticks_late: int
    commands: int                # commands received ...
    commands_taken: int          # ... and taken up by a tick (the rest were coalesced)
    last_command: int            # the number (1, 2, ...) of the last command taken up
    running: bool                # False once the session ended (closed, or a fault)
    monotonic_s: float = math.nan   # time.monotonic() when this tick's goal was sent

    def as_dict(self) -> dict:
        """JSON-ready (the web console's and Zenoh's state message)."""
        def num(v):
            return None if v is None or not math.isfinite(v) else round(v, 6)
        return {"t": num(self.t_s), "pan": num(self.pan_deg), "tilt": num(self.tilt_deg),
                "pan_cmd": num(self.pan_cmd_deg), "tilt_cmd": num(self.tilt_cmd_deg),
                "pan_dps": num(self.pan_dps), "tilt_dps": num(self.tilt_dps),
                "target": None if self.target is None else [num(self.target[0]), num(self.target[1])],
                "mode": self.mode, "settled": self.settled, "stale": self.stale, "ticks": self.ticks,
                "ticks_late": self.ticks_late, "commands": self.commands, "commands_taken": self.commands_taken,
                "last_command": self.last_command,
                "running": self.running, "monotonic": num(self.monotonic_s)}


class _Errand:
    """A function of the bus that another thread asked the loop to run."""

    def __init__(self, errand: Callable[[Any], Any]):
        self.errand = errand
        self.result: Any = None
        self.error: BaseException | None = None
        self.done = threading.Event()


class _Quit(Exception):
    """`close()` asked the loop to end: stop, then the exit policy."""


class LiveSession:
    """One live session on a head's bus session; see the module docstring. Use as a context manager."""

    def __init__(self, head: HeadConfig, session: "BusSession", *, rate_hz: float | None = None,
                 trace_path: str | None = None, trace_max_bytes: int | None = None,
                 warn: Callable[[str], None] | None = None, clock: Callable[[], float] = time.monotonic,
                 handle_signals: bool = False):
        self.head = head
        self.rate_hz = float(rate_hz if rate_hz is not None else head.motion.control_rate_hz)
        self.period_s = 1.0 / self.rate_hz
        self._session = session
        self._trace_path, self._trace_max_bytes = trace_path, trace_max_bytes
        self._warn = warn
        self._clock = clock
        self._lock = threading.Condition()
        self._latest: tuple[Command | PlannedPath, float, int] | None = None   # (command, time in, number)
        self._received = 0
        self._taken = 0
        self._quit = False
        self._thread: threading.Thread | None = None
        self._failure: BaseException | None = None
        self._state: LiveState | None = None
        self._latch: SignalLatch | None = None
        self._handle_signals = handle_signals
        self._stop_token = StopToken()        # `end()`: stop, then end the session as a signal would
        self.stop_reason: StopReason | None = None   # why the loop ended, once it has
        self._origin_s = math.nan             # the loop's clock at its start (t_sent, t_read count from it)
        self._clamp_reported = False
        self._taken_number = 0
        self._freeze = False
        self.latencies = ErrorHistogram()     # command in -> its first goal written, s
        self.notes: list[str] = []            # what was reported through `warn` (clamped targets)
        # called in the loop thread with each tick's state (the web console's push): must be quick
        self.on_state: Callable[[LiveState], None] | None = None
        self._errands: list[_Errand] = []     # bus reads asked for from other threads (`on_bus`)
        self._provider: TargetProvider | None = None   # `track()`: asked for the target every tick
        self._pixel_tracker: PixelTracker | None = None   # pixel targets (`look_at_pixel`)
        self.poses = PoseHistory(self.rate_hz)   # the read-back pose by the loop's clock (`pose_at`)

    # ------------------------------------------------------------------ lifetime
    def __enter__(self) -> "LiveSession":
        self.start()
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self.close(raise_errors=exc is None)

    def start(self) -> None:
        """Open the bus, start the servos (surveyed first: a refusal changes nothing) and the loop."""
        if self._thread is not None:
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
        pan_deg, tilt_deg = start.pan_deg, start.tilt_deg
        self.poses.add(self._clock(), pan_deg, tilt_deg)    # a picture taken from now on has its pose
        self._generator = OnlineGenerator(JointLimit.of(self.head.pan), JointLimit.of(self.head.tilt),
                                          self.period_s, (pan_deg, tilt_deg), jerk_dps3=self.head.motion.jerk_dps3)
        self._state = LiveState(0.0, pan_deg, tilt_deg, pan_deg, tilt_deg, 0.0, 0.0, None, "hold", False, False,
                                0, 0, 0, 0, 0, True)
        self._bus, self._trace = bus, trace
        self._thread = threading.Thread(target=self._run, name="pantilt-live", daemon=True)
        self._thread.start()

    def close(self, *, raise_errors: bool = True) -> None:
        """Stop within the limits, apply the exit policy, close the bus; raise what ended the loop
        (a fault, a signal) unless `raise_errors` is false. Safe to call again."""
        thread = self._thread
        if thread is not None:
            with self._lock:
                self._quit = True
            while thread.is_alive():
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
        return self._thread is not None and self._thread.is_alive()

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
        arrived_s = self._clock()
        with self._lock:
            self._raise_if_ended()
            self._received += 1
            self._latest = (command, arrived_s, self._received)
            self._provider = None     # a command of its own ends a `track()`

    def target(self, pan_deg: float, tilt_deg: float, pan_rate_dps: float = 0.0, tilt_rate_dps: float = 0.0) -> None:
        """Go to the joint pose, moving on with it at the given rates (the target's own motion)."""
        self.command(parse_command({"pan": pan_deg, "tilt": tilt_deg, "pan_rate": pan_rate_dps,
                                    "tilt_rate": tilt_rate_dps}))

    def look_at(self, x: float, y: float, z: float, omega_dps: Sequence[float] | None = None) -> None:
        """Point at (x, y, z) metres in the base frame; `omega_dps`: the direction's angular velocity."""
        self.command(parse_command({"look_at": [x, y, z]} | ({} if omega_dps is None else {"omega": list(omega_dps)})))

    def point(self, quat: Sequence[float], omega_dps: Sequence[float] | None = None) -> None:
        """Point the boresight of the orientation `quat` (w, x, y, z)."""
        self.command(parse_command({"quat": list(quat)} | ({} if omega_dps is None else {"omega": list(omega_dps)})))

    def by(self, pan_deg: float = 0.0, tilt_deg: float = 0.0) -> None:
        """Offset the current target (or, without one, the commanded pose)."""
        self.command(parse_command({"by": {"pan": pan_deg, "tilt": tilt_deg}}))

    def jog(self, pan_dps: float = 0.0, tilt_dps: float = 0.0, timeout_s: float = 0.5) -> None:
        """Move at signed joint rates for `timeout_s` unless renewed (the dead-man), then stop;
        a jog brakes to stop exactly at a joint limit."""
        self.command(parse_command({"jog": {"pan": pan_dps, "tilt": tilt_dps}, "timeout": timeout_s}))

    def stop(self) -> None:
        """Decelerate to rest within the limits (and hold there)."""
        self.command(StopCommand())

    def hold_target(self) -> None:
        """The target stops moving where it is by the next tick (after any command still pending):
        a target sent with a rate is then settled on (`pantilt follow` at the end of input)."""
        with self._lock:
            self._raise_if_ended()
            self._freeze = True
    def track(self, provider: "TargetProvider") -> None:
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
            self._received += 1
            self._latest = None
            self._provider = provider

    def _sky_provider(self, target) -> "TargetProvider":
        """A sky target (controller/sky/targets.py) or a SkyCommand aimed from this head's `site:`."""
        from ..sky.elements import SkyError
        from ..sky.libraries import require_sky_libraries

        try:
            require_sky_libraries()
        except SkyError as err:
            raise CommandError(str(err)) from None
        from ..live.sky_provider import SkyProvider, provider_for_command

        pan_deg = self._state.pan_deg if self._state is not None and math.isfinite(self._state.pan_deg) else 0.0
        if isinstance(target, SkyCommand):
            return provider_for_command(self.head, target, pan_deg)
        return SkyProvider(self.head, target, start_pan_deg=pan_deg)

    def look_at_pixel(self, u_px: float, v_px: float, age_s: float | None = None,
                      distance_m: float | None = None, t_capture_s: float | None = None) -> None:
        """Centre what the camera saw at pixel (u, v) of a picture `age_s` old (default: the camera's
        latency_s) and follow it as it moves (camera/tracker.py; the head's `camera:` model)."""
        self.pixel_tracker().look_at_pixel(u_px, v_px, age_s, distance_m, t_capture_s)

    def pixel_tracker(self) -> PixelTracker:
        """The session's pixel tracker (made on first use from the head's `camera:` section)."""
        with self._lock:
            if self._pixel_tracker is None:
                self._pixel_tracker = PixelTracker(self)
            return self._pixel_tracker

    def now_s(self) -> float:
        """The loop's clock (time.monotonic on a real bus, the virtual clock in tests)."""
        return self._clock()

    def pose_at(self, t_s: float) -> tuple[float, float] | None:
        """(pan_deg, tilt_deg) read back at `t_s` on the loop's clock, interpolated between
        readings; None when `t_s` is older than the history (about 10 s)."""
        return self.poses.pose_at(t_s)

    def follow_path(self, path: PlannedPath) -> None:
        """Run a planned joint path (samples one tick of this session apart, the first where the
        head is at rest now: a `Plan`'s columns), as `move-to` would run it."""
        self.command(path)

    def on_bus(self, errand: Callable[[Any], Any], timeout_s: float = 5.0) -> Any:
        """`errand(bus)` run by the loop thread between two ticks (the bus is the loop's alone);
        its result, or what it raised. TimeoutError when the loop did not get to it in time."""
        job = _Errand(errand)
        with self._lock:
            self._raise_if_ended()
            self._errands.append(job)
        if not job.done.wait(timeout_s):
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
        after `timeout_s`; raises the error that ended the session, if it ends."""
        if isinstance(timeout_s, bool) or not isinstance(timeout_s, (int, float)) \
                or not math.isfinite(timeout_s) or timeout_s < 0:
            raise UsageError(f"timeout_s: expected a finite number of seconds >= 0, got {timeout_s!r}")
        deadline_s = time.monotonic() + timeout_s
        with self._lock:
            while True:
                self._raise_if_ended()
                state = self._state
                # settled after every command sent so far was taken up (by the tick of this state)
                if state is not None and state.settled and state.last_command == self._received:
                    return True
                remaining_s = deadline_s - time.monotonic()
                if remaining_s <= 0:
                    return False
                self._lock.wait(min(remaining_s, 0.1))

    def _raise_if_ended(self) -> None:
        if self._thread is not None and not self._thread.is_alive() and self._state is not None:
            failure = self._failure
            if failure is not None:
                raise failure
            raise UsageError("this live session has ended")

    # ------------------------------------------------------------------ the loop thread
    def _run(self) -> None:
        try:
            with tight_timer_slack():
                self._loop()
        except _Quit:
            pass
        except BaseException as err:     # whatever it was, the caller gets a PantiltError
            self._failure = as_pantilt_error(err, "running the loop")
        finally:
            self._finish()

    def _finish(self) -> None:
        reason = StopReason.DONE if self._failure is None else StopReason.FAULT
        detail = "" if self._failure is None else str(self._failure)
        if isinstance(self._failure, MotionInterrupted):
            reason, detail = StopReason.for_stop(self._failure.signal_number), ""
        self.stop_reason = reason
        if self._trace is not None:
            try:
                self._trace.write_summary(f"stop: {stop_line(reason, detail)}; ticks_sent={self._ticks} "
                                          f"ticks_late={self._late} "
                                          f"stale_ticks={self._stale.stale_ticks} commands={self._received} "
                                          f"commands_taken={self._taken}")
            except OutputError:
                pass
            self._trace.close()
        try:
            self._session.close(raise_errors=True)     # the exit policy
        except BaseException as err:
            if self._failure is None:
                self._failure = as_pantilt_error(err, "applying the exit policy")
        with self._lock:
            if self._state is not None:
                self._state = _replace_running(self._state)
            jobs, self._errands = self._errands, []
            self._lock.notify_all()
        for job in jobs:
            job.error = self._failure or UsageError("this live session has ended")
            job.done.set()

    def _loop(self) -> None:
        bus = self._bus
        self._stale = StaleReadMonitor(self.head)
        following = FollowingMonitor(self.head)
        self._ticks = self._late = 0
        self._reference: tuple[float, float] | None = None
        # what the loop decelerates for, then raises: any exception in a part of a tick (loop_faults.py)
        guard = FaultGuard(lambda: self._generator.set_goal(Stop()))
        period_s = self.period_s
        bus.set_tick_period_s(period_s)
        anchor_s = self._origin_s = self._clock()
        gen = self._generator
        last_cmd = previous_cmd = (gen.state[0].position_deg, gen.state[1].position_deg)
        limiter = GoalLimiter([joint.max_velocity_dps for joint in self.head.joints])
        limiter.reset(last_cmd, anchor_s)
        follower = PathFollower(limiter)   # along the generator's samples: `window[0]` at int(position)
        window: list[tuple[float, float]] = [last_cmd]
        ticks: list[Tick | None] = [None]
        reading = None
        self._sent_s = math.nan
        i = 0
        while True:
            i += 1
            deadline_s = anchor_s + i * period_s
            now_s = self._clock()
            if deadline_s > now_s:
                time.sleep(deadline_s - now_s)
                now_s = self._clock()
            if now_s - deadline_s > period_s:   # fell behind a whole tick: re-anchor (the clamp keeps the step)
                self._late += 1
                anchor_s = now_s - i * period_s
            arrived_s = None
            if guard.stopping is None:
                with guard.part("taking a command"):
                    reason = self._stop_reason()
                    if reason is not None:
                        guard.stop_for(reason)
                    else:
                        arrived_s = self._take_command(self._generator)
            need = math.ceil(follower.position + 1.0)
            while len(window) <= need:     # the generator steps once a tick, unless the clamp held it
                tick = self._step(guard)
                window.append((tick.pan.position_deg, tick.tilt.position_deg))
                ticks.append(tick)
            sent_s = self._clock()
            goal, _ = follower.step(window.__getitem__, need, sent_s)
            passed = int(follower.position)
            del window[:passed], ticks[:passed]
            follower.position -= passed
            if all(point == goal for point in window):   # nothing left to catch up (at rest): in step again
                del window[:-1], ticks[:-1]
                follower.position = 0.0
            approached = ticks[math.ceil(follower.position)] or ticks[-1]
            assert approached is not None, "a tick was stepped this loop"
            tick = approached
            previous_cmd, last_cmd = last_cmd, goal
            bus.write_goal_deg(*last_cmd)      # a bus that cannot be written ends at once (nothing can brake)
            self._sent_s = sent_s
            if arrived_s is not None:
                self.latencies.add(self._clock() - arrived_s)
            self._ticks += 1
            reading = None
            read_s = math.nan
            with guard.part("reading the servos back"):
                try:
                    reading = bus.read_present(deadline_s=anchor_s + (i + 1) * period_s)
                    read_s = self._clock()
                except ServoError as err:
                    guard.stop_for(err)
                if reading is not None and guard.stopping is None:
                    problem = self._stale.check(reading, self._clock()) or self._following_error(
                        following, previous_cmd, last_cmd, reading)
                    if problem is not None:
                        guard.stop_for(problem)
            with guard.part("publishing the state"):
                self._publish(i * period_s, tick, goal, reading, guard, read_s)
            self._run_errands(bus)
            if guard.stopping is not None and self._generator.mode == "hold" and len(window) == 1:
                raise self._at_rest(guard.stopping)

    def _step(self, guard: FaultGuard) -> Tick:
        """The generator's next sample; a generator that raises is replaced by one braking from its state."""
        try:
            return self._generator.step()
        except BaseException as err:     # the invariant: brake all the same
            guard.stop_for(as_pantilt_error(err, "making the next sample"))
            self._generator = braking_generator(self._generator)
            return self._generator.step()

    def _run_errands(self, bus) -> None:
        with self._lock:
            jobs, self._errands = self._errands, []
        for job in jobs:
            try:
                job.result = job.errand(bus)
            except BaseException as err:     # handed to the caller, whatever it was
                job.error = err
            job.done.set()

    def _stop_reason(self) -> BaseException | None:
        for token in (self._latch, self._stop_token):
            if token is not None and token.is_set:
                return MotionInterrupted(token.describe(), token.signal_number)
        if self._quit:
            return _Quit()
        return None

    def _at_rest(self, stopping: BaseException) -> BaseException:
        """What the loop stopped for, a signal worded with where the head came to rest."""
        if isinstance(stopping, MotionInterrupted):
            pan, tilt = (s.position_deg for s in self._generator.state)
            return MotionInterrupted(f"{stopping}: decelerated to a stop at pan {pan:.1f} deg, tilt {tilt:.1f} deg",
                                     stopping.signal_number)
        if isinstance(stopping, LiveLoopFault):
            pan, tilt = (s.position_deg for s in self._generator.state)
            return at_rest_fault(stopping, pan, tilt)
        return stopping

    def _following_error(self, monitor: FollowingMonitor, previous_cmd, cmd, reading) -> BaseException | None:
        lag = monitor.check(self._clock(), previous_cmd, cmd, reading)
        if lag is None:
            return None
        return FollowingError(monitor.describe(lag, self._bus.lag_cause(lag.servo_id)), lag.servo_id)

    def _take_command(self, gen: OnlineGenerator) -> float | None:
        """Hand the latest command to the generator; the time it came in (None: no new command)."""
        with self._lock:
            latest, self._latest = self._latest, None
            freeze, self._freeze = self._freeze, False
            provider = self._provider if latest is None else None
            if provider is not None:
                self._taken_number = self._received
            elif latest is None:
                if freeze:
                    gen.freeze()
                return None
            else:
                self._taken += 1
        if provider is not None:     # outside the lock: the provider is the caller's code
            self._track(gen, provider)
            return None
        assert latest is not None
        command, arrived_s, self._taken_number = latest
        try:
            return self._apply(gen, command, arrived_s)
        finally:
            if freeze:
                gen.freeze()

    def _apply(self, gen: OnlineGenerator, command: Command | PlannedPath, arrived_s: float) -> float:
        if isinstance(command, StopCommand):
            gen.set_goal(Stop())
            self._reference = None
        elif isinstance(command, PlannedPath):
            gen.set_goal(command)
            self._reference = None
        elif isinstance(command, JogCommand):
            gen.set_goal(Jog(command.pan_dps, command.tilt_dps, command.timeout_s))
            self._reference = None
        else:
            gen.set_goal(self._target_goal(gen, command, self._clock() - arrived_s))
        return arrived_s

    def _track(self, gen: OnlineGenerator, provider: "TargetProvider") -> None:
        """This tick's target from the provider, taken up live (never planned from rest: the
        provider speaks again next tick)."""
        command = provider(self._clock())
        if command is None:
            return
        if not isinstance(command, TargetCommand):
            raise CommandError(f"track: the provider returned {describe(command)}, not a TargetCommand or None")
        pan, tilt = (s.position_deg for s in gen.state)
        resolved = resolve(self.head, command, gen.target or (pan, tilt))
        self._report_clamp(resolved.clamped_note)
        gen.set_goal(resolved.setpoint)

    def _target_goal(self, gen: OnlineGenerator, command: TargetCommand, age_s: float):
        pan, tilt = (s.position_deg for s in gen.state)
        reference = gen.target or (pan, tilt)
        resolved = resolve(self.head, command, reference)
        self._report_clamp(resolved.clamped_note)
        setpoint = replace(resolved.setpoint, age_s=age_s)   # a moving target moved on meanwhile
        if gen.at_rest and not command.moving:   # from rest: planned in full, exactly as move-to moves
            plan = self._plan_from_rest(pan, tilt, setpoint.pan_deg, setpoint.tilt_deg)
            if plan is not None:
                return plan
        return setpoint

    def _plan_from_rest(self, pan: float, tilt: float, to_pan: float, to_tilt: float) -> PlannedPath | None:
        motion = self.head.motion
        try:
            plan = plan_move(self.head, pan, tilt, JointTarget(to_pan, to_tilt), speed_dps=motion.speed_dps,
                             accel_dps2=motion.accel_dps2, jerk_dps3=motion.jerk_dps3, rate_hz=self.rate_hz)
        except PantiltError:
            return None     # live from here instead (ruckig within the joint limits)
        return PlannedPath(plan.pan_deg, plan.tilt_deg)

    def _report_clamp(self, note: str | None) -> None:
        """A clamped target is said once, until a target within the limits comes."""
        if note is None:
            self._clamp_reported = False
            return
        if self._clamp_reported:
            return
        self._clamp_reported = True
        text = f"target {note}: clamped to the nearest reachable pose (said once)"
        if len(self.notes) < 100:
            self.notes.append(text)
        if self._warn is not None:
            self._warn(text)

    def _publish(self, t_s: float, tick: Tick, goal: tuple[float, float], reading, guard: FaultGuard,
                 read_s: float) -> None:
        """The tick's state, trace row and `on_state`; `goal`: what was sent (the tick's sample,
        or the step clamp's goal toward it)."""
        if reading is not None:
            pan_deg, tilt_deg, stale = reading.pan_deg, reading.tilt_deg, bool(reading.stale)
            if not stale and math.isfinite(read_s):
                self.poses.add(read_s, pan_deg, tilt_deg)
        else:
            last = self._state
            pan_deg, tilt_deg = (math.nan, math.nan) if last is None else (last.pan_deg, last.tilt_deg)
            stale = True
        settled = (tick.settled and goal == (tick.pan.position_deg, tick.tilt.position_deg)   # the clamp caught up
                   and reading is not None and not stale and self._arrived(reading, tick))
        state = LiveState(t_s, pan_deg, tilt_deg, goal[0], goal[1],
                          tick.pan.velocity_dps, tick.tilt.velocity_dps, tick.target, tick.mode, settled, stale,
                          self._ticks, self._late, self._received, self._taken, self._taken_number, True,
                          self._sent_s)
        with self._lock:
            self._state = state
            self._lock.notify_all()
        if self._trace is not None:
            target = tick.target or (math.nan, math.nan)
            quat = kin.forward(goal[0], goal[1])
            try:
                self._trace.write_row(t_s, *(float(c) for c in quat.ravel()[:4]), goal[0], goal[1],
                                      pan_deg, tilt_deg, stale, target[0], target[1],
                                      self._sent_s - self._origin_s, read_s - self._origin_s)
            except OutputError as err:     # a trace the user asked for: stop rather than run unrecorded
                if self._failure is None:
                    self._failure = err
                with self._lock:
                    self._quit = True
        if self.on_state is not None:     # the caller's code, after the trace row: its error brakes the head
            with guard.part("in the on_state callback"):
                self.on_state(state)

    def _arrived(self, reading, tick: Tick) -> bool:
        tolerance_deg = self.head.motion.settle_tolerance_deg
        return (abs(reading.pan_deg - tick.pan.position_deg) <= tolerance_deg
                and abs(reading.tilt_deg - tick.tilt.position_deg) <= tolerance_deg
                and abs(reading.pan_velocity_dps) <= AT_REST_DPS and abs(reading.tilt_velocity_dps) <= AT_REST_DPS)

    def _open_trace(self) -> TraceWriter | None:
        if not self._trace_path:
            return None
        try:
            return TraceWriter(self._trace_path, trace_columns(with_measured=True) + TARGET_COLUMNS + TIMING_COLUMNS,
                               max_bytes=self._trace_max_bytes)
        except OSError as err:
            raise UsageError(f"cannot write the trace {self._trace_path}: {err.strerror or err}") from err


def _replace_running(state: LiveState) -> LiveState:
    return replace(state, running=False)

