"""`HeadService`: one served head's live session, and everything about who steers it.

    service = HeadService(config)                 # one Head, one live session at a time
    service.start()                               # (or lazily, at the first command)
    service.command(client, command)              # a live command of `client` (live/commands.py)
    service.run_plan(client, MoveRequest(...))    # a planned move or sequence, run in the session
    service.stop()                                # always taken, from anyone
    service.client_left(client, why)              # the dead-man
    service.state()                               # one ServiceState snapshot
    service.subscribe(on_tick) / subscribe_events(on_event)
    service.close()

The web console (web/), Zenoh (network/) and rotctld (rotator/) are adapters over it: they turn
their wire into these calls and the snapshot and events back into their wire. Arbitration is
`arbiter.py`'s (the latest command wins, an exclusive planned move refuses others, STOP always
wins, the dead-man). Everything runs in one mode: the live session (`Head.follow()`); a planned
move, home or sequence is planned from the commanded pose at rest and run in it as a planned path
(`planned_run.py`), so nothing but the session's loop ever talks to the bus while it runs.

The session's lifetime: kept for as long as the head is served (`idle_close_s=None`, Zenoh and
rotctld), or closed once it has rested that long (the web console: its exit policy is applied and
the servos' status can be read between activities). A fault ends the session in its defined state
(decelerated, the exit policy applied); `collect()` turns that into a `fault` event, and the next
motion command starts a new session.
"""
from __future__ import annotations

import threading
import time
from collections import deque
from typing import Any, Callable

from ..errors import MotionError, PantiltError, ServoError
from ..live.commands import StopCommand, TargetCommand
from ..runtime.head import Head
from ..runtime.live_session import LiveSession, LiveState
from ..settings.model import HeadConfig
from . import planned_run
from .arbiter import Arbiter
from .planned_run import MoveRequest, MoveResult
from .state import ServiceState

MAX_FAULTS_KEPT = 20


class HeadService:
    """See the module docstring. Thread-safe. `head`: an opened `Head` to serve (default: one of
    `config`, closed with the service); `follow`: keywords of `Head.follow()` (a trace);
    `restart`: start a new session after one ended (False: serving ends with it, as rotctld's)."""

    def __init__(self, config: HeadConfig, *, head: Head | None = None, follow: dict | None = None,
                 idle_close_s: float | None = None, restart: bool = True,
                 clock: Callable[[], float] = time.monotonic):
        self.config = config
        self._owns_head = head is None
        self._head = head if head is not None else Head(config, warn=self._warning)
        self._follow = dict(follow or {})
        self.idle_close_s = idle_close_s
        self.restart = restart
        self.clock = clock
        self.arbiter = Arbiter()
        self._lock = threading.RLock()          # the live session's lifetime (start, torque off, close)
        self._command_lock = threading.RLock()  # a claim and its command reach the session in one order
        self._live: LiveSession | None = None
        self._torque_on = True
        self._fault: BaseException | None = None
        self._faults: deque[str] = deque(maxlen=MAX_FAULTS_KEPT)
        self._fault_count = 0
        self.last_fault: tuple[LiveSession, PantiltError] | None = None   # what ended which session
        self.deadman: str | None = None
        self.running_move: planned_run.Running | None = None
        self._tick_listeners: list[Callable[[LiveState], None]] = []
        self._event_listeners: list[Callable[[str, dict], None]] = []
        self._quiet_since_s = clock()

    # ------------------------------------------------------------------ lifetime
    def start(self) -> LiveSession:
        """Start the live session now (in the caller's thread: a head opened with
        `handle_signals=True` then takes the stop signals while it runs)."""
        return self.live()

    def close(self, *, raise_errors: bool = True) -> None:
        """Stop within the limits, apply the exit policy, close the head; raise what ended the live
        session (a fault, a signal) unless `raise_errors` is false. Safe twice."""
        self.arbiter.stop("the service closing")
        with self._lock:
            live, self._live = self._live, None
        try:
            if live is not None:
                live.close(raise_errors=raise_errors)
        finally:
            if self._owns_head:
                self._head.close()

    @property
    def running(self) -> bool:
        live = self._live
        return live is not None and live.running

    def live(self) -> LiveSession:
        """The running live session, started if none runs (a refusal to start changes nothing)."""
        with self._lock:
            live = self._live
            if live is not None and live.running:
                return live
            if live is not None and not self.restart:
                raise MotionError("the head's live session has ended")
            self._end_live()
            live = self._head.follow(**self._follow)
            live.on_state = self._on_tick
            try:
                live.start()
            except PantiltError as err:
                self._set_fault(err)
                raise
            self._live, self._torque_on, self._fault = live, True, None
            self._quiet_since_s = self.clock()
            return live

    def live_if_running(self) -> LiveSession | None:
        live = self._live
        return live if live is not None and live.running else None

    def collect(self) -> None:
        """A live session that ended by itself (a fault): its error becomes a `fault` event; and a
        session resting for `idle_close_s` is closed (its exit policy applied). Call it often."""
        live = self._live
        if live is None:
            return
        if not live.running:
            with self._lock:
                if self._live is live:
                    self._end_live()
            return
        if self.idle_close_s is None:
            return
        now_s = self.clock()
        state = live.state()
        if state.mode != "hold" or not state.settled or self.running_move is not None:
            self._quiet_since_s = now_s
        elif now_s - self._quiet_since_s > self.idle_close_s:
            with self._lock:
                if self._live is live and self.running_move is None:
                    self._end_live()

    def _end_live(self) -> None:
        live, self._live = self._live, None
        if live is None:
            return
        try:
            live.close()
        except PantiltError as err:
            self.last_fault = (live, err)
            self._set_fault(err)
            self._emit("fault", error=str(err), kind=type(err).__name__, exit_code=err.exit_code,
                       servo_id=getattr(err, "servo_id", None) if isinstance(err, ServoError) else None)

    # ------------------------------------------------------------------ commands
    def command(self, client: object, command: Any) -> None:
        """A live command (a parsed `Command`) of `client`: it owns the head from now on (Busy while
        an exclusive move runs); STOP is `stop()`."""
        if isinstance(command, StopCommand):
            self.stop()
            return
        # only a target that does not move itself is held without its client (any other kind, a jog
        # or a command kind added later, runs on and is the dead-man's to stop)
        runs = not isinstance(command, TargetCommand) or command.moving
        self.arbiter.check()          # Busy: refused before a session starts
        live = self.live()
        with self._command_lock:
            self._claim(client, runs=runs)
            live.command(command)
        self._quiet_since_s = self.clock()

    def _claim(self, client: object, *, runs: bool, exclusive: str | None = None) -> int:
        """A new motion of `client` (the arbiter's claim): the dead-man's reason cleared, a new owner said."""
        previous = self.arbiter.owner
        number = self.arbiter.claim(client, runs=runs, exclusive=exclusive)
        self.deadman = None
        if previous is None or previous.client != client:
            self._emit("owner", client=client, number=number)
        return number

    def run_plan(self, client: object, request: MoveRequest) -> MoveResult:
        """Plan `request` from the commanded pose at rest and run it in the live session; its arrival.
        Blocks until it arrives (MotionError when superseded by a later command or STOP)."""
        return planned_run.run(self, client, request)

    def stop(self, why: str = "a stop command") -> str:
        """Decelerate whatever moves to rest within the limits; never refused. What was stopped:
        the kind of the planned move under way, "live", or "nothing"."""
        running = self.running_move
        with self._command_lock:
            previous = self.arbiter.owner
            self.arbiter.stop(why)
            live = self.live_if_running()
            if running is not None:
                running.stopping = True
            if live is not None:
                try:
                    live.stop()
                except PantiltError:
                    live = None        # it has ended already (a fault): nothing moves
        if previous is not None:
            self._emit("owner", client=None, number=self.arbiter.number)
        if live is None:
            return "nothing" if running is None else running.kind
        return running.kind if running is not None else "live"

    def stop_at_rest(self) -> LiveState | None:
        """STOP, then the state once the head rests (None: no session ran); a `stopped` event."""
        self.stop()
        live = self.live_if_running()
        if live is None:
            return None
        state = planned_run.at_rest(live)
        self._emit("stopped", why="stop command", pan=state.pan_deg, tilt=state.tilt_deg)
        return state

    def client_left(self, client: object, why: Callable[[LiveState], str] | str,
                    superseded_by: str = "the dead-man") -> str | None:
        """The dead-man: `client` went away (or fell silent). When it owned a motion that runs on
        without it, the head is brought to rest within its limits: the reason (`why`, or `why(state)`
        of the state it was stopped from), also a `deadman` event; else None."""
        if not self.arbiter.left(client):
            return None
        live = self.live_if_running()
        if live is None:
            return None
        state = live.state()
        with self._command_lock:
            self.arbiter.stop(superseded_by)
            try:
                live.stop()
            except PantiltError:
                return None
        text = why(state) if callable(why) else why
        self.deadman = text
        self._emit("deadman", why=text)
        return text

    def torque(self, on: bool) -> None:
        """Torque on or off for both joints (Busy while an exclusive move runs). Off: the live
        session stops within the limits and ends (its exit policy), then the servos go limp. On: a
        session kept while served starts again; else the servos hold where they are."""
        self.arbiter.check()
        self.arbiter.stop("a torque command")
        with self._lock:
            if on and self.idle_close_s is None:
                self.live()
                return
            self._end_live()
            self._fault = None
            try:
                self._head.torque(on)
            except PantiltError as err:
                self._set_fault(err)
                raise
            self._torque_on = on

    def status(self):
        """The servos' status (runtime/head_status.py): read between two ticks of a running session."""
        from ..runtime.head_status import read_status

        live = self.live_if_running()
        if live is not None:
            return live.on_bus(lambda bus: read_status(self.config, bus))
        with self._lock:
            return self._head.status()

    # ------------------------------------------------------------------ state and events
    def state(self) -> ServiceState:
        live = self._live
        owner = self.arbiter.owner
        running = self.running_move
        tick = live.state() if live is not None else None
        return ServiceState(tick, self._torque_on, None if owner is None else owner.client,
                            None if running is None else running.progress(tick), self._fault,
                            tuple(self._faults), self._fault_count, self.deadman)

    def subscribe(self, on_tick: Callable[[LiveState], None]) -> None:
        """`on_tick(state)` in the live session's loop thread on every tick: keep it quick."""
        self._tick_listeners.append(on_tick)

    def unsubscribe(self, on_tick: Callable[[LiveState], None]) -> None:
        if on_tick in self._tick_listeners:
            self._tick_listeners.remove(on_tick)

    def subscribe_events(self, on_event: Callable[[str, dict], None]) -> None:
        """`on_event(name, fields)` for each event (state.EVENTS), from the thread it happened in."""
        self._event_listeners.append(on_event)

    def clear_fault(self) -> None:
        self._fault = None

    def _set_fault(self, err: BaseException) -> None:
        self._fault = err
        self._fault_count += 1
        self._faults.append(str(err))

    def _on_tick(self, state: LiveState) -> None:
        for listener in list(self._tick_listeners):
            listener(state)

    def _warning(self, text: str) -> None:
        self._emit("warning", text=text)

    def _emit(self, event: str, **fields) -> None:
        for listener in list(self._event_listeners):
            listener(event, fields)
