"""`PathSource`: a sampled `Plan` (a move, `--through`, a sequence's pass) as the engine's motion.

Samples 1.. are sent each once and in order, one tick each; a tick whose sample is farther than
the joints' speed allows since the last send (it came late, or early after a late one) sends the
nearest allowed goal along the path and holds the path's clock back (`goal_limiter.py`). The trace
row of a tick is its sample's (time, orientation, step), or the clamped goal's orientation.
`settle()` then holds the last sample until the read-back is there.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Callable

from ..errors import BusError, MotionError, MotionInterrupted, OutputError
from ..geometry import kinematics as kin
from ..motion.plan import Plan
from .bus_reading import BusReading
from .run_result import TickInfo, at_rest
from .stop_token import StopReason

if TYPE_CHECKING:
    from .engine import Engine


@dataclass(frozen=True)
class PathTick:
    """A tick's goal as sent: sample `i` of `plan` (`reached`), or a point along the path before it."""

    plan: Plan
    i: int
    t_s: float                   # trace time
    goal: tuple[float, float]    # (pan_deg, tilt_deg) written
    reached: bool
    stopping: bool
    sent_s: float                # the engine's clock when it was written


class PathSource:
    """A plan whose sample 0 is the last goal sent, its rows from trace time `base_s` on."""

    def __init__(self, plan: Plan, base_s: float, *, stopping: bool = False, with_step: bool = False,
                 stop_request: Callable[[], BaseException | None] = lambda: None,
                 report: Callable[[TickInfo], None] | None = None,
                 on_reading: Callable[[BusReading, float], None] | None = None):
        self.plan, self.base_s, self.stopping, self.with_step = plan, base_s, stopping, with_step
        self.period_s = 1.0 / plan.rate_hz
        self._stop_request, self._report, self._on_reading = stop_request, report, on_reading
        self.along: tuple[Plan, float, float] | None = None   # (plan, sample position, progress per tick) last sent

    def then(self, plan: Plan, *, stopping: bool) -> "PathSource":
        """A plan run after this one (a stop: from the last goal sent), its rows going on from there."""
        return PathSource(plan, math.nan, stopping=stopping, with_step=self.with_step,
                          stop_request=self._stop_request, report=self._report, on_reading=self._on_reading)

    def stop_request(self, engine: "Engine") -> BaseException | None:
        return self._stop_request()

    def handover(self, engine: "Engine") -> None:
        return None

    def next_goal(self, engine: "Engine", now_s: float) -> tuple[tuple[float, float], PathTick]:
        plan = self.plan
        if math.isnan(self.base_s):    # this plan's sample 0 is the last sample sent
            self.base_s = engine.t_last_s
        follower = engine.follower
        position_before = follower.position
        goal, on_sample = follower.step(lambda k: (float(plan.pan_deg[k]), float(plan.tilt_deg[k])),
                                        plan.n_samples - 1, now_s)
        self.along = (plan, follower.position, follower.position - position_before)
        engine.t_last_s = self.base_s + tick_time_s(plan, engine.schedule.ticks)
        return goal, PathTick(plan, math.ceil(follower.position), engine.t_last_s, goal, on_sample,
                              self.stopping, now_s)

    def after_send(self, engine: "Engine", sent: PathTick) -> None:
        plan, i = sent.plan, sent.i
        if sent.reached and i + 1 < plan.n_samples:
            engine.bus.prepare_goal_deg(float(plan.pan_deg[i + 1]), float(plan.tilt_deg[i + 1]))

    def after_read(self, engine: "Engine", sent: PathTick, reading: BusReading | None) -> None:
        if reading is not None and self._on_reading is not None:
            self._on_reading(reading, sent.t_s)

    def write_row(self, engine: "Engine", sent: PathTick, reading, read_s: float) -> None:
        plan, i = sent.plan, sent.i
        step = None if plan.step is None else int(plan.step[i])
        quat = plan.quat_wxyz[i] if sent.reached else kin.forward(*sent.goal).ravel()[:4]
        engine.write_row(sent.t_s, quat, sent.goal, reading, sent.sent_s, read_s,
                         step=(-1 if step is None else step,) if self.with_step else ())
        if self._report is not None:
            self._report(TickInfo(i if sent.reached else i - 1, plan.n_samples, sent.t_s, sent.goal[0],
                                  sent.goal[1], step, sent.stopping))

    def done(self, engine: "Engine") -> bool:
        return engine.follower.position >= self.plan.n_samples - 1

    def as_fault(self, err: BaseException, where: str) -> BaseException:
        return err

    def rested(self, engine: "Engine", stopping: BaseException) -> BaseException:
        pan_deg, tilt_deg = engine.last_cmd
        if isinstance(stopping, MotionInterrupted):
            what = "decelerated to a stop" if engine.result.ticks_sent else "stopped before moving"
            return MotionInterrupted(f"{stopping}: {what} at pan {pan_deg:.1f} deg, tilt {tilt_deg:.1f} deg",
                                     stopping.signal_number)
        if isinstance(stopping, OutputError):
            err = OutputError(f"{stopping}; the head decelerated to a stop at pan {pan_deg:.1f} deg, "
                              f"tilt {tilt_deg:.1f} deg")
            err.__cause__ = stopping
            return err
        return stopping


def tick_time_s(plan: Plan, tick: int) -> float:
    """Trace time of a plan's `tick`-th tick: sample `tick`'s time, one period a tick after the last
    (a path the step clamp held back ends later than planned; its rows stay one period apart)."""
    last = plan.n_samples - 1
    if tick <= last:
        return float(plan.t_s[tick])
    return float(plan.t_s[last]) + (tick - last) / plan.rate_hz


def settle(engine: "Engine", plan: Plan, is_stopped: Callable[[], bool],
           on_reading: Callable[[BusReading, float], None], with_step: bool = False) -> bool:
    """Keep sending the final goal (it also feeds the bus watchdog) until the read-back is there
    (True), or a stop was asked for (False); MotionError after `motion.settle_timeout_s`."""
    motion = engine.head.motion
    target = (float(plan.pan_deg[-1]), float(plan.tilt_deg[-1]))
    period_s = 1.0 / plan.rate_hz
    deadline_s = engine.clock() + motion.settle_timeout_s
    reading = engine.result.final_reading
    ticks = 0
    while not at_rest(reading, target, motion.settle_tolerance_deg):
        if is_stopped():
            return False
        if engine.clock() >= deadline_s:
            engine.result.stop_reason, engine.result.stop_detail = StopReason.FAULT, "did not settle"
            raise MotionError(_unsettled(engine, reading, target))
        engine.sleep(period_s)
        ticks += 1
        reading = _hold_tick(engine, plan, target, engine.t_last_s + ticks * period_s, with_step)
        on_reading(reading, engine.t_last_s + ticks * period_s)
    return True


def _hold_tick(engine: "Engine", plan: Plan, target: tuple[float, float], t_s: float,
               with_step: bool) -> BusReading:
    """One settling tick: the target sent, read back, its row written at once, then checked."""
    sent_s = engine.clock()
    goal, _ = engine.limiter.next_goal(target, sent_s)   # the target itself: the stream ended there
    engine.bus.write_goal_deg(*goal)
    step_col = ((-1 if plan.step is None else int(plan.step[-1])),) if with_step else ()
    try:
        reading = engine.bus.read_present()
    except BusError:
        engine.result.stale_ticks += 1
        engine.write_row(t_s, plan.quat_wxyz[-1], goal, engine.kept_reading(), sent_s, math.nan, step=step_col)
        raise
    engine.result.final_reading = reading
    if reading.stale:
        engine.result.stale_ticks += 1
    engine.write_row(t_s, plan.quat_wxyz[-1], goal, reading, sent_s, engine.clock(), step=step_col)
    err: BaseException | None = engine.monitors.check_following(reading, engine.clock(), target, engine.last_cmd)
    if err is None and engine.output_error is not None:   # holding the final goal: nothing to decelerate
        err, engine.output_error = engine.output_error, None
    if err is not None:
        engine.result.fail(err)
        raise err
    return reading


def _unsettled(engine: "Engine", reading: BusReading | None, target: tuple[float, float]) -> str:
    motion = engine.head.motion
    where = "no reading" if reading is None else \
        f"pan {reading.pan_deg:.2f} deg at {reading.pan_velocity_dps:.1f} deg/s, " \
        f"tilt {reading.tilt_deg:.2f} deg at {reading.tilt_velocity_dps:.1f} deg/s"
    causes = ""
    if reading is not None:
        tolerance_deg = motion.settle_tolerance_deg
        lagging = [f"{joint.name} (servo {joint.servo_id}): {engine.bus.lag_cause(joint.servo_id)}"
                   for joint, measured, goal in zip(engine.head.joints, (reading.pan_deg, reading.tilt_deg), target)
                   if not abs(measured - goal) <= tolerance_deg]
        causes = f"; likely cause: {'; '.join(lagging)}" if lagging else ""
    return (f"the head did not reach pan {target[0]:.2f} deg, tilt {target[1]:.2f} deg within "
            f"{motion.settle_timeout_s:g} s (last read: {where}; tolerance "
            f"{motion.settle_tolerance_deg:g} deg){causes}")

