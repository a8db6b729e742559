"""`OnlineSource`: the online generator fed by the latest command, as the engine's motion (a live
session: `follow`, the web console, rotctld, Zenoh).

Each tick takes the latest command from the session's inbox (`live_intake.py`), lets the generator
(`live/generator.py`) make the tick's sample and hands the engine the goal through the step clamp:
the generator is not stepped ahead of the goals by more than a sample (the motion is delayed,
never sped up). After the reading it publishes the tick's `LiveState`, calls `on_state` and runs
the bus errands other threads asked for. Any exception in a part of a tick (taking a command, the
generator's step, publishing, the caller's callback) is the engine's stop reason, as a
`LiveLoopFault` from the original (loop_faults.py); a generator that itself raised is replaced by
one braking from its state. It is done once a stop has brought the generator to rest.
"""
from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any, Callable

from ..errors import MotionInterrupted
from ..geometry import kinematics as kin
from ..live.generator import OnlineGenerator, Stop, Tick
from .engine import EndRequested
from .live_intake import Inbox, Intake
from .live_state import LiveState
from .loop_faults import LiveLoopFault, as_pantilt_error, at_rest_fault, braking_generator
from .pose_history import PoseHistory
from .run_result import at_rest

if TYPE_CHECKING:
    from .engine import Engine


class LiveTick:
    """What a sent tick's row and state need."""

    __slots__ = ("t_s", "tick", "goal", "sent_s", "arrived_s")

    def __init__(self, t_s: float, tick: Tick, goal: tuple[float, float], sent_s: float, arrived_s: float | None):
        self.t_s, self.tick, self.goal, self.sent_s, self.arrived_s = t_s, tick, goal, sent_s, arrived_s


class OnlineSource:
    """The generator, the window of its samples the clamp has not caught up with, and the session's
    hooks: `stop_request()` (tokens, signals, close), `publish(state)`, `on_state`, `latencies`."""

    def __init__(self, generator: OnlineGenerator, inbox: Inbox, intake: Intake, *,
                 stop_request: Callable[[], BaseException | None], publish: Callable[[LiveState], None],
                 on_state: Callable[[], Callable[[LiveState], None] | None], latency: Callable[[float], None],
                 poses: PoseHistory):
        self.generator = generator
        self.period_s = generator.period_s
        self.inbox, self.intake = inbox, intake
        self._stop_request, self._publish, self._on_state, self._latency = stop_request, publish, on_state, latency
        self.poses = poses           # the read-back pose by the loop's clock (`pose_at`)
        start = (generator.state[0].position_deg, generator.state[1].position_deg)
        self._window: list[tuple[float, float]] = [start]   # along the samples: window[0] at int(position)
        self._ticks: list[Tick | None] = [None]
        self._n = 0                  # ticks since the session started (the state's and rows' time)
        self.last_state: LiveState | None = None

    # -- the engine's questions ---------------------------------------------------------------------
    def stop_request(self, engine: "Engine") -> BaseException | None:
        return self._stop_request()

    def braking(self) -> "OnlineSource":
        """The stop (braking.py): the generator's own jerk-limited brake from its state."""
        self.generator.set_goal(Stop())
        return self

    def next_goal(self, engine: "Engine", now_s: float) -> tuple[tuple[float, float], LiveTick]:
        arrived_s = None
        if engine.stopping is None:
            try:
                arrived_s = self._take_command(engine)
            except BaseException as err:      # any type: the invariant (the loop goes on braking)
                engine.stop(self, as_pantilt_error(err, "taking a command"))
        follower, window, ticks = engine.follower, self._window, self._ticks
        need = math.ceil(follower.position + 1.0)
        while len(window) <= need:     # the generator steps once a tick, unless the clamp held it
            tick = self._step(engine)
            window.append((tick.pan.position_deg, tick.tilt.position_deg))
            ticks.append(tick)
        goal, _ = follower.step(window.__getitem__, need, now_s)
        passed = int(follower.position)
        del window[:passed], ticks[:passed]
        follower.position -= passed
        if all(point == goal for point in window):   # nothing left to catch up (at rest): in step again
            del window[:-1], ticks[:-1]
            follower.position = 0.0
        approached = ticks[math.ceil(follower.position)] or ticks[-1]
        assert approached is not None, "a tick was stepped this loop"
        self._n += 1
        return goal, LiveTick(self._n * self.period_s, approached, goal, now_s, arrived_s)

    def after_send(self, engine: "Engine", sent: LiveTick) -> None:
        if sent.arrived_s is not None:
            self._latency(engine.clock() - sent.arrived_s)

    def after_read(self, engine: "Engine", sent: LiveTick, reading) -> None:
        if reading is not None and not reading.stale:
            self.poses.add(engine.read_s, reading.pan_deg, reading.tilt_deg)
        try:
            self.last_state = state = self._state(engine, sent, reading)
            self._publish(state)
        except BaseException as err:
            engine.stop(self, as_pantilt_error(err, "publishing the state"))
            return
        on_state = self._on_state()
        if on_state is not None:     # the caller's code, after the state: its error brakes the head
            try:
                on_state(state)
            except BaseException as err:
                engine.stop(self, as_pantilt_error(err, "in the on_state callback"))
        self.run_errands(engine.bus)

    def write_row(self, engine: "Engine", sent: LiveTick, reading, read_s: float) -> None:
        target = sent.tick.target or (math.nan, math.nan)
        quat = kin.forward(sent.goal[0], sent.goal[1])
        engine.write_row(sent.t_s, [float(c) for c in quat.ravel()[:4]], sent.goal, reading, sent.sent_s, read_s,
                         tail=(target[0], target[1]))

    def done(self, engine: "Engine") -> bool:
        return engine.stopping is not None and self.generator.mode == "hold" and len(self._window) == 1

    def as_fault(self, err: BaseException, where: str) -> BaseException:
        return as_pantilt_error(err, where)

    def rested(self, engine: "Engine", stopping: BaseException) -> BaseException:
        """What the loop stopped for, a signal worded with where the head came to rest."""
        pan, tilt = (s.position_deg for s in self.generator.state)
        if isinstance(stopping, MotionInterrupted):
            return MotionInterrupted(f"{stopping}: decelerated to a stop at pan {pan:.1f} deg, tilt {tilt:.1f} deg",
                                     stopping.signal_number)
        if isinstance(stopping, LiveLoopFault):
            return at_rest_fault(stopping, pan, tilt)
        return stopping

    # -- parts of a tick ----------------------------------------------------------------------------
    def _take_command(self, engine: "Engine") -> float | None:
        """Hand the latest command to the generator; the time it came in (None: no new command)."""
        command, arrived_s, freeze = self.inbox.take()
        gen = self.generator
        try:
            if command is None:
                return None
            if callable(command):     # `track()`: the provider is the caller's code
                self.intake.track(gen, command, engine.clock())
                return None
            self.intake.apply(gen, command, engine.clock() - arrived_s)
            return arrived_s
        finally:
            if freeze:
                gen.freeze()

    def _step(self, engine: "Engine") -> Tick:
        """The generator's next sample; a generator that raises is replaced by one braking from its state."""
        try:
            return self.generator.step()
        except BaseException as err:     # the invariant: brake all the same
            engine.stop(self, as_pantilt_error(err, "making the next sample"))
            self.generator = braking_generator(self.generator)
            return self.generator.step()

    def _state(self, engine: "Engine", sent: LiveTick, reading) -> LiveState:
        """The tick's state; `sent.goal`: what was sent (the tick's sample, or the clamp's goal toward it)."""
        tick, goal = sent.tick, sent.goal
        if reading is None:
            last = self.last_state
            pan_deg, tilt_deg = (math.nan, math.nan) if last is None else (last.pan_deg, last.tilt_deg)
            stale = True
        else:
            pan_deg, tilt_deg, stale = reading.pan_deg, reading.tilt_deg, bool(reading.stale)
        sample = (tick.pan.position_deg, tick.tilt.position_deg)
        settled = (tick.settled and goal == sample   # the clamp caught up
                   and at_rest(reading, sample, engine.head.motion.settle_tolerance_deg))
        inbox, result = self.inbox, engine.result
        return LiveState(sent.t_s, pan_deg, tilt_deg, goal[0], goal[1], tick.pan.velocity_dps, tick.tilt.velocity_dps,
                         tick.target, tick.mode, settled, stale, result.ticks_sent, result.ticks_late,
                         inbox.received, inbox.taken, inbox.taken_number, True, sent.sent_s)

    def run_errands(self, bus: Any) -> None:
        for job in self.inbox.take_errands():
            try:
                job.result = job.errand(bus)
            except BaseException as err:     # handed to the caller, whatever it was
                job.error = err
            job.done.set()


__all__ = ["EndRequested", "OnlineSource"]
