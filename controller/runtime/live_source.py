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

import numpy as np

from ..errors import MotionInterrupted
from ..geometry import kinematics as kin
from ..live.commands import StopCommand
from ..live.generator import JointState, OnlineGenerator, PlannedPath, Stop, Tick
from ..motion.plan import Plan
from .braking import brake
from .engine import EndRequested
from .live_intake import Inbox, Intake
from .live_path import LivePath
from .live_state import LiveState, LiveTick
from .loop_faults import LiveLoopFault, as_pantilt_error, at_rest_fault, braking_generator
from .motion_source import Commanded
from .pose_history import PoseHistory
from .run_result import at_rest

if TYPE_CHECKING:
    from .engine import Engine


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
        self.ticks_run = 0           # ticks since the session started (the state's and rows' time)
        self._arrived_s: float | None = None   # the command taken this tick came in then
        self.last_state: LiveState | None = None

    # -- the engine's questions ---------------------------------------------------------------------
    def stop_request(self, engine: "Engine") -> BaseException | None:
        return self._stop_request()

    def next_goal(self, engine: "Engine", now_s: float) -> tuple[tuple[float, float], LiveTick]:
        arrived_s, self._arrived_s = self._arrived_s, None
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
        self.ticks_run += 1
        return goal, LiveTick(self.ticks_run * self.period_s, approached, goal, now_s, arrived_s)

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
            engine.stop(engine.current, as_pantilt_error(err, "publishing the state"))
            return
        on_state = self._on_state()
        if on_state is not None:     # the caller's code, after the state: its error brakes the head
            try:
                on_state(state)
            except BaseException as err:
                engine.stop(engine.current, as_pantilt_error(err, "in the on_state callback"))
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
        return self.worded(stopping, *(s.position_deg for s in self.generator.state))

    @staticmethod
    def worded(stopping: BaseException, pan: float, tilt: float) -> BaseException:
        """What the loop stopped for, a signal or a loop fault worded with where the head came to rest."""
        if isinstance(stopping, MotionInterrupted):
            return MotionInterrupted(f"{stopping}: decelerated to a stop at pan {pan:.1f} deg, tilt {tilt:.1f} deg",
                                     stopping.signal_number)
        if isinstance(stopping, LiveLoopFault):
            return at_rest_fault(stopping, pan, tilt)
        return stopping

    # -- parts of a tick ----------------------------------------------------------------------------
    def handover(self, engine: "Engine") -> Any:
        """Take the latest command: to the generator, or (a planned path, from rest) as a
        `LivePath` the engine runs instead, until it ends or another command comes."""
        try:
            command, arrived_s, freeze = self.inbox.take()
        except BaseException as err:      # any type: the invariant (the loop goes on braking)
            engine.stop(engine.current, as_pantilt_error(err, "taking a command"))
            return None
        gen = self.generator
        try:
            if command is None:
                return None
            if callable(command):     # `track()`: the provider is the caller's code
                self.intake.track(gen, command, engine.clock())
                return None
            if isinstance(command, StopCommand):   # STOP: the one stop's brake (braking.py), then hold
                return self._braked_for_stop(engine, arrived_s)
            goal = self.intake.goal_for(gen, command, engine.clock() - arrived_s)
            self._arrived_s = arrived_s
            if isinstance(goal, PlannedPath) and gen.at_rest:
                self._arrived_s = None
                return LivePath(goal, self, arrived_s=arrived_s)
            gen.set_goal(goal)
        except BaseException as err:      # any type: the invariant (the loop goes on braking)
            engine.stop(engine.current, as_pantilt_error(err, "taking a command"))
        finally:
            if freeze:
                gen.freeze()
        return None

    def _braked_for_stop(self, engine: "Engine", arrived_s: float) -> Any:
        """A STOP command: the braking motion of `braking.brake` from the generator's state; the
        session goes on, holding where it comes to rest."""
        self._arrived_s = arrived_s
        braked: Any = brake(self, self.commanded_motion(engine), engine.head)
        braked.stopping, braked.braking, braked.arrived_s = False, True, arrived_s
        self._arrived_s = None
        return braked

    def then(self, plan: Plan, *, stopping: bool) -> LivePath:
        """A braking motion (braking.py) the session runs as a path, its rows and states going on."""
        return LivePath(PlannedPath(plan.pan_deg, plan.tilt_deg), self, stopping=stopping)

    def commanded_motion(self, engine: "Engine") -> Commanded:
        """The generator's own state, when it is the last goal sent; else (the clamp held the goals
        behind the generator's samples) the engine's finite differences of the goals sent."""
        if len(self._window) > 1 or self._window[0] != engine.last_cmd:
            return engine.commanded(self.period_s)
        pan, tilt = self.generator.state
        return Commanded((pan.position_deg, tilt.position_deg), (pan.velocity_dps, tilt.velocity_dps),
                         (pan.accel_dps2, tilt.accel_dps2), self.period_s)

    def resume(self, engine: "Engine", at_end: tuple[float, float] | None, *, as_target: bool = True) -> "OnlineSource":
        """Back from a `LivePath`: holding its end (`at_end`: as the target reached, or, after a
        STOP's brake, with no target), or from the commanded motion."""
        gen = self.generator
        if at_end is not None:
            gen.state = (JointState(at_end[0]), JointState(at_end[1]))
            gen.set_goal(PlannedPath(np.array([at_end[0]]), np.array([at_end[1]])) if as_target else Stop())
        else:
            commanded = engine.commanded(self.period_s)
            gen.state = tuple(JointState(p, v, a) for p, v, a in zip(
                commanded.position_deg, commanded.velocity_dps, commanded.accel_dps2))   # type: ignore[assignment]
        self._window, self._ticks = [engine.last_cmd], [None]
        return self

    def _step(self, engine: "Engine") -> Tick:
        """The generator's next sample; a generator that raises is replaced by one braking from its state."""
        try:
            return self.generator.step()
        except BaseException as err:     # the invariant: brake all the same
            engine.stop(engine.current, as_pantilt_error(err, "making the next sample"))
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
