"""`LivePath`: a planned path run inside a live session (`follow_path`, a target from rest) as the
engine's path source, so it runs, and stops, as `move-to` runs and stops a plan.

Its samples are sent each once and in order through the step clamp (as `PathSource`); its rows and
states are the live session's (`OnlineSource`: mode "planned", the path's end as the target). At
the path's end, or as soon as another command comes, the session's `OnlineSource` takes over from
the commanded motion (position, velocity, acceleration: the generator carries it on, so a new
target mid-path is taken up without a stop or a jump). A stop (a signal, `end()`, `close()`, a
fault) brakes it through the engine's one stop (`braking.py`) as a planned move.
"""
from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from ..live.generator import JointState, PlannedPath, Tick
from ..live.goals import backward_state
from ..motion.brake import joint_plan
from ..motion.plan import Plan
from .braking import brake
from .live_state import LiveTick

if TYPE_CHECKING:
    from .engine import Engine


class LivePath:
    """The samples of a `PlannedPath` (sample 0 where the head rests now), run for `home`."""

    def __init__(self, path: PlannedPath, home: Any, *, arrived_s: float | None = None,
                 stopping: bool = False, braking: bool = False):
        self.pan_deg = np.asarray(path.pan_deg, dtype=float)
        self.tilt_deg = np.asarray(path.tilt_deg, dtype=float)
        self.home, self.period_s = home, home.period_s   # home: the session's OnlineSource
        self.stopping = stopping             # the engine's stop: the session ends at rest
        self.braking = braking               # a STOP command's brake: the session holds at rest
        self.arrived_s = arrived_s           # the command's arrival: its first goal is the latency
        self._on_sample = False
        self._plan: Plan | None = None
        self._sent_at = (0.0, 0.0)           # (sample position, progress per tick) last sent

    def then(self, plan: Plan, *, stopping: bool) -> "LivePath":
        """The braking motion (braking.py): the stop plan, rows and states going on."""
        return LivePath(PlannedPath(plan.pan_deg, plan.tilt_deg), self.home, stopping=stopping)

    @property
    def along(self) -> tuple[Plan, float, float] | None:
        """(the path as a Plan, the sample position and the progress per tick last sent), for a
        stop along the path (braking.py); None for a braking motion (a stop is stopped once)."""
        if self.stopping or self.braking:
            return None
        if self._plan is None:
            self._plan = joint_plan(self.pan_deg, self.tilt_deg, 1.0 / self.period_s)
        return self._plan, *self._sent_at

    def _last(self) -> int:
        return len(self.pan_deg) - 1

    def _finished(self, engine: "Engine") -> bool:
        return engine.follower.position >= self._last()

    # -- the engine's questions ---------------------------------------------------------------------
    def stop_request(self, engine: "Engine") -> BaseException | None:
        return self.home.stop_request(engine)

    def handover(self, engine: "Engine") -> Any:
        """The session's online source, at the path's end or when another command is waiting; a
        STOP command brakes on the path as any stop does (`braking.brake`), then holds."""
        if self.stopping:
            return None
        at_end = self._finished(engine)
        if not at_end and not self.braking and self.home.inbox.take_stop():
            braked: Any = brake(self, engine.commanded(self.period_s), engine.head)
            braked.stopping, braked.braking = False, True
            return braked
        if at_end or (not self.braking and self.home.inbox.pending()):
            end = (float(self.pan_deg[-1]), float(self.tilt_deg[-1]))
            return self.home.resume(engine, end if at_end else None, as_target=not self.braking)
        return None

    def next_goal(self, engine: "Engine", now_s: float) -> tuple[tuple[float, float], LiveTick]:
        follower = engine.follower
        position_before = follower.position
        goal, self._on_sample = follower.step(lambda k: (float(self.pan_deg[k]), float(self.tilt_deg[k])),
                                              self._last(), now_s)
        self._sent_at = (follower.position, follower.position - position_before)
        arrived_s, self.arrived_s = self.arrived_s, None
        self.home.ticks_run += 1
        return goal, LiveTick(self.home.ticks_run * self.period_s, self._tick(math.ceil(follower.position)),
                              goal, now_s, arrived_s)

    def _tick(self, i: int) -> Tick:
        """What the generator would say of sample `i`: its velocity and acceleration by finite
        differences; at the last sample, holding the path's end."""
        dt, last = self.period_s, self._last()
        if i >= last:   # at rest there: on the target reached, or (a stop's brake) with none
            end = (float(self.pan_deg[-1]), float(self.tilt_deg[-1]))
            target = None if self.stopping or self.braking else end
            return Tick(JointState(end[0]), JointState(end[1]), "hold", target, True)
        states = [backward_state(column, i, dt) for column in (self.pan_deg, self.tilt_deg)]
        if self.stopping or self.braking:
            return Tick(states[0], states[1], "stop", None, False)
        return Tick(states[0], states[1], "planned", (float(self.pan_deg[-1]), float(self.tilt_deg[-1])), False)

    def after_send(self, engine: "Engine", sent: LiveTick) -> None:
        i = math.ceil(engine.follower.position)
        if self._on_sample and i + 1 <= self._last():   # the next packet, built while replies are on the wire
            engine.bus.prepare_goal_deg(float(self.pan_deg[i + 1]), float(self.tilt_deg[i + 1]))
        self.home.after_send(engine, sent)

    def after_read(self, engine: "Engine", sent: LiveTick, reading) -> None:
        self.home.after_read(engine, sent, reading)

    def write_row(self, engine: "Engine", sent: LiveTick, reading, read_s: float) -> None:
        self.home.write_row(engine, sent, reading, read_s)

    def done(self, engine: "Engine") -> bool:
        return self.stopping and self._finished(engine)

    def as_fault(self, err: BaseException, where: str) -> BaseException:
        return self.home.as_fault(err, where)

    def rested(self, engine: "Engine", stopping: BaseException) -> BaseException:
        return self.home.worded(stopping, *engine.last_cmd)
