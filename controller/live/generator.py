"""The online motion generator: each tick, the next commanded sample of both joints.

Pure: no I/O and no clock. The caller's loop owns time and calls `step()` once per tick of
`period_s`; between two steps it may hand over a new goal (`set_goal`), and only the latest one
counts. A goal is one of

- `Setpoint`: go to a joint pose, optionally moving with it (`pan_rate_dps`, `tilt_rate_dps`: the
  target's own motion, fed forward so a moving target is tracked without lag). The generator moves
  the setpoint along its rate itself between goals, so a tracker that sends a goal per camera
  frame is followed between frames too;
- `Jog`: signed joint rates for `timeout_s` (the dead-man), then a stop;
- `Stop`: both joints to rest together within their limits, by the engine's one stop law off a
  path (`motion/brake.py` `brake_joints`, from the commanded position, velocity and acceleration),
  its exact motion played tick by tick; a jog's dead-man stops the same way;
- `PlannedPath`: samples planned in full beforehand (a jump from rest moves exactly as `move-to`);
  a later goal takes over from wherever the path is, with its velocity and acceleration.

Ruckig (Community version) computes the time-optimal profiles from the current state to a setpoint
(position interface, both joints synchronised: they arrive together) or to a velocity (jog, stop).
Its traps, and how they are avoided here:
- it ignores `min_position` / `max_position`: a setpoint is clamped into the joint range (reported in
  `Tick.clamped`), its velocity is capped to what can still brake before the limit, and a jog is a
  position goal *at the limit* with the jog rate as velocity limit, so it brakes to stop exactly
  there; a last guard clamps any sample outside the range (counted in `guard_clamps`: never seen);
- `Result.Finished` only means the profile to the current input is done; the generator's own
  `settled` says whether the joints rest on the setpoint;
- a target whose velocity and acceleration disagree makes it chatter: the setpoint moves with a
  constant velocity and zero acceleration, a consistent state.

The goals and results are in live/goals.py, braking in live/braking.py, ruckig's inputs per mode
in live/ruckig_inputs.py; their names are importable from here as before.
"""
from __future__ import annotations

import math

import numpy as np
from ruckig import InputParameter, OutputParameter, Result, Ruckig, RuckigError, Synchronization

from ..motion.brake import JointMotion, brake_states
from .braking import GeneratorJoints, JointBrake, brakeable_speed_dps, stopping_distance_deg
from .goals import (
    UNLIMITED_ACCEL_DPS2,
    Goal,
    Jog,
    JointLimit,
    JointState,
    PlannedPath,
    Setpoint,
    Stop,
    Tick,
    backward_state,
)
from .ruckig_inputs import JOG_MIN_DPS, JOG_NEAR_DEG, cap_accel, jog_input, stop_input, track_input

__all__ = ["OnlineGenerator", "JointLimit", "JointState", "Setpoint", "Jog", "Stop", "PlannedPath", "Goal", "Tick",
           "JointBrake", "stopping_distance_deg", "brakeable_speed_dps", "REST_DPS", "REST_DPS2", "ROUNDING_DEG",
           "SETPOINT_SPEED_SHARE", "MAX_SETPOINT_AGE_S", "JOG_MIN_DPS", "JOG_NEAR_DEG", "UNLIMITED_ACCEL_DPS2"]

# Velocity and acceleration below these count as at rest, deg/s and deg/s^2 (far below a tick).
REST_DPS = 1e-6
REST_DPS2 = 1e-4
# A sample this far beyond a joint limit is rounding (ruckig lands a profile that ends on the limit
# 1 ulp past it, a jerk-limited one up to ~1e-9 deg past it): put on the limit, not counted as a
# guard clamp. Far below a tick (0.088 deg), deg.
ROUNDING_DEG = 1e-6
# A setpoint's own velocity is kept this far below the joint's velocity limit: catching up with
# a target that moves at the limit would never end.
SETPOINT_SPEED_SHARE = 0.95
# A setpoint older than this is taken up where it was sent, deg/s (a stalled caller, not a lag to make up).
MAX_SETPOINT_AGE_S = 0.1


class OnlineGenerator:
    """Next commanded sample of (pan, tilt) every `period_s`, from `start` = (pan_deg, tilt_deg) at rest."""

    def __init__(self, pan: JointLimit, tilt: JointLimit, period_s: float, start: tuple[float, float], *,
                 jerk_dps3: float | None = None):
        self.limits = (pan, tilt)
        self.period_s = float(period_s)
        self.jerk_dps3 = jerk_dps3
        self.state = (JointState(float(start[0])), JointState(float(start[1])))
        self.guard_clamps = 0          # samples the last guard had to clamp (ruckig overshooting a limit)
        self.fallbacks = 0             # ticks ruckig refused both ways and the joints braked instead
        self._goal: Goal | None = None
        self._fresh = False            # `_goal` not yet taken up by a step
        self._setpoint: list[float] | None = None     # [pan, tilt, pan_rate, tilt_rate] as it moves
        self._jog_ticks_left = 0
        self._path: PlannedPath | None = None
        self._path_index = 0
        self._stop: tuple[np.ndarray, np.ndarray] | None = None   # a stop's (pan, tilt) motion, n x 3
        self._stop_index = 0
        self._mode = "hold"
        self._held_target: tuple[float, float] | None = None   # the target "hold" rests on, if any
        self._ruckig = Ruckig(2, self.period_s)
        self._input = InputParameter(2)
        self._output = OutputParameter(2)
        self._input.max_acceleration = [limit.max_accel_dps2 for limit in self.limits]
        self._input.max_jerk = [math.inf if jerk_dps3 is None else jerk_dps3] * 2
        self._brakes = [JointBrake(limit, self.period_s, jerk_dps3) for limit in self.limits]

    # ------------------------------------------------------------------ commands
    def set_goal(self, goal: Goal) -> None:
        """The goal from the next step on (replacing any earlier one not yet taken up)."""
        self._goal, self._fresh = goal, True

    def freeze(self) -> None:
        """A moving setpoint stops moving where it is now (the head then settles on it)."""
        if self._mode == "track" and self._setpoint is not None:
            self._setpoint[2] = self._setpoint[3] = 0.0

    @property
    def at_rest(self) -> bool:
        return all(abs(s.velocity_dps) <= REST_DPS and abs(s.accel_dps2) <= REST_DPS2 for s in self.state)

    @property
    def mode(self) -> str:
        return self._mode

    # ------------------------------------------------------------------ the tick
    def step(self) -> Tick:
        clamped: tuple[str, ...] = ()
        fresh, self._fresh = self._fresh, False
        if fresh:   # a setpoint is where the target is at the tick it is taken up
            clamped = self._take(self._goal)
        if self._mode == "planned":
            pan, tilt = self._planned_sample()
        elif self._mode == "stop" and self._stop is not None:
            pan, tilt = self._stop_sample()
        elif self._mode == "hold":
            pan, tilt = (JointState(s.position_deg) for s in self.state)
        else:
            if self._mode == "track" and not fresh:
                self._advance_setpoint()
            elif self._mode == "jog":
                self._jog_ticks_left -= 1
                if self._jog_ticks_left < 0:       # the dead-man: not renewed in time
                    self._begin_stop()
            if self._mode == "stop" and self._stop is not None:
                pan, tilt = self._stop_sample()
            else:
                pan, tilt = self._keep_brakeable(self._ruckig_sample())
        pan, tilt = self._guard(pan, 0), self._guard(tilt, 1)
        self.state = (pan, tilt)
        if self._mode == "stop" and self.at_rest:
            self._mode = "hold"
        return Tick(pan, tilt, self._mode, self.target, self._settled(), clamped)

    @property
    def target(self) -> tuple[float, float] | None:
        if self._mode == "track" and self._setpoint is not None:
            return (self._setpoint[0], self._setpoint[1])
        if self._mode == "planned" and self._path is not None:
            return (float(self._path.pan_deg[-1]), float(self._path.tilt_deg[-1]))
        if self._mode == "hold":
            return self._held_target
        return None

    def _settled(self) -> bool:
        if not self.at_rest:
            return False
        target = self.target
        if self._mode == "track" and target is not None:
            assert self._setpoint is not None
            return (self._setpoint[2] == 0.0 and self._setpoint[3] == 0.0
                    and all(abs(s.position_deg - t) <= 1e-6 for s, t in zip(self.state, target)))
        return self._mode == "hold"

    def _take(self, goal: Goal | None) -> tuple[str, ...]:
        """Switch to a new goal; the joints whose setpoint had to be clamped into range."""
        if isinstance(goal, PlannedPath):
            if self.at_rest:
                self._path, self._path_index, self._mode = goal, 0, "planned"
                return ()
            goal = Setpoint(float(goal.pan_deg[-1]), float(goal.tilt_deg[-1]))   # moving: live from here
        if isinstance(goal, Setpoint):
            self._leave_path()
            clamped = tuple(name for name, angle, limit in (("pan", goal.pan_deg, self.limits[0]),
                                                           ("tilt", goal.tilt_deg, self.limits[1]))
                            if angle != limit.clamp(angle))
            age_s = min(max(goal.age_s, 0.0), MAX_SETPOINT_AGE_S)
            self._setpoint = [self.limits[0].clamp(goal.pan_deg + goal.pan_rate_dps * age_s),
                              self.limits[1].clamp(goal.tilt_deg + goal.tilt_rate_dps * age_s),
                              goal.pan_rate_dps, goal.tilt_rate_dps]
            self._mode = "track"
            self._cap_setpoint_rates()
            return clamped
        if isinstance(goal, Jog):
            self._leave_path()
            self._jog = goal
            self._jog_ticks_left = max(1, round(goal.timeout_s / self.period_s))
            self._mode = "jog"
        elif isinstance(goal, Stop):
            self._leave_path()
            if self.at_rest:
                self._mode = "hold"
            else:
                self._begin_stop()
        return ()

    def _begin_stop(self) -> None:
        """Brake from the commanded motion to rest, both joints together (the stop law off a path),
        its samples from the next tick on; a later goal takes over from wherever it is."""
        capped = [cap_accel(state, limit, self.jerk_dps3) for state, limit in zip(self.state, self.limits)]
        states = [JointMotion(s.position_deg, s.velocity_dps, s.accel_dps2) for s in capped]
        self._stop = brake_states(GeneratorJoints(*self.limits), states, 1.0 / self.period_s, self.jerk_dps3)
        self._stop_index, self._mode = 0, "stop"
        self._held_target = None

    def _stop_sample(self) -> tuple[JointState, JointState]:
        """The stop's next sample, its exact motion (the last: at rest, then "hold")."""
        assert self._stop is not None
        pan, tilt = self._stop
        self._stop_index = i = min(self._stop_index + 1, pan.shape[0] - 1)
        if i == pan.shape[0] - 1:      # the first sample at or after the stop's end (up to rounding)
            self._stop, self._mode = None, "hold"
            return JointState(float(pan[i, 0])), JointState(float(tilt[i, 0]))
        return JointState(*map(float, pan[i])), JointState(*map(float, tilt[i]))

    def _leave_path(self) -> None:
        """A goal arriving during a planned path or a stop: its state (velocity, acceleration) carries on."""
        self._path = self._stop = None
        self._held_target = None

    # ------------------------------------------------------------------ planned path
    def _planned_sample(self) -> tuple[JointState, JointState]:
        assert self._path is not None
        path, dt = self._path, self.period_s
        self._path_index = i = min(self._path_index + 1, len(path.pan_deg) - 1)
        samples = [backward_state(column, i, dt) for column in (path.pan_deg, path.tilt_deg)]
        if i == len(path.pan_deg) - 1:   # arrived: hold there (at rest: the path ends at rest)
            self._path, self._mode = None, "hold"
            self._held_target = (float(path.pan_deg[-1]), float(path.tilt_deg[-1]))
            samples = [JointState(s.position_deg) for s in samples]
        return samples[0], samples[1]

    # ------------------------------------------------------------------ ruckig
    def _advance_setpoint(self) -> None:
        """Move the setpoint along its own rate for one tick, stopping it at the joint limits."""
        assert self._setpoint is not None
        sp = self._setpoint
        for axis in (0, 1):
            rate = sp[2 + axis]
            if rate == 0.0:
                continue
            limit = self.limits[axis]
            moved = sp[axis] + rate * self.period_s
            sp[axis] = limit.clamp(moved)
        self._cap_setpoint_rates()

    def _cap_setpoint_rates(self) -> None:
        """Keep the setpoint's own velocity within the joint's speed limit and brakeable before the
        limit it moves towards (ruckig must be able to reach that state and then stop in range)."""
        assert self._setpoint is not None
        sp = self._setpoint
        for axis in (0, 1):
            rate, limit = sp[2 + axis], self.limits[axis]
            if rate == 0.0:
                continue
            room = (limit.max_deg - sp[axis]) if rate > 0 else (sp[axis] - limit.min_deg)
            cap = min(SETPOINT_SPEED_SHARE * limit.max_velocity_dps,
                      brakeable_speed_dps(room, limit.max_accel_dps2, self.jerk_dps3))
            sp[2 + axis] = math.copysign(min(abs(rate), cap), rate) if cap > 1e-9 else 0.0

    def _ruckig_sample(self) -> tuple[JointState, JointState]:
        """This tick's sample from ruckig: the first choice, else (ruckig refusing a state it
        should take, see below) each joint on its own, else each joint braking to rest. The live
        loop must never die of a numerical corner: a stop is always a safe answer."""
        current = [cap_accel(state, limit, self.jerk_dps3) for state, limit in zip(self.state, self.limits)]
        if self._mode == "track":
            assert self._setpoint is not None
            plan = track_input(self._input, current, self.limits, self._setpoint, self.period_s)
        elif self._mode == "jog":
            plan = jog_input(self._input, current, self.limits, self._jog, self.period_s, self.jerk_dps3)
        else:
            plan = stop_input(self._input, current, self.limits)
        sample = self._update(plan)
        if sample is None and plan.synchronization != Synchronization.No:
            plan.synchronization = Synchronization.No
            sample = self._update(plan)
        if sample is not None and self._mode == "track":   # back from the setpoint's moving frame
            assert self._setpoint is not None
            sp = self._setpoint
            pan, tilt = (JointState(state.position_deg + sp[axis], state.velocity_dps + sp[2 + axis],
                                    state.accel_dps2) for axis, state in enumerate(sample))
            sample = (pan, tilt)
        if sample is None:      # e.g. ruckig 0.19's second-order profiles on the exact braking parabola
            self.fallbacks += 1
            sample = self._update(stop_input(self._input, current, self.limits, nudge=True)) or (
                JointState(current[0].position_deg), JointState(current[1].position_deg))
        return sample[0], sample[1]

    def _update(self, inp: InputParameter) -> tuple[JointState, JointState] | None:
        """The next sample, or None when ruckig refuses the input (0.19.4 raises RuckigError on some
        exact corners, and a result code its binding does not know as a ValueError)."""
        try:
            result = self._ruckig.update(inp, self._output)
        except (RuckigError, ValueError, RuntimeError):
            return None
        if result not in (Result.Working, Result.Finished):
            return None
        out = self._output
        return (JointState(out.new_position[0], out.new_velocity[0], out.new_acceleration[0]),
                JointState(out.new_position[1], out.new_velocity[1], out.new_acceleration[1]))

    def _keep_brakeable(self, sample: tuple[JointState, JointState]) -> tuple[JointState, JointState]:
        """Each joint's sample, unless from it the joint could no longer stop within its range
        (ruckig, blind to position limits, reaching for a setpoint state near a limit): then that
        joint brakes towards the limit instead, which the previous state, brakeable itself, allows."""
        kept = []
        for axis, (state, brake) in enumerate(zip(sample, self._brakes)):
            limit = self.limits[axis]
            if brake.stops_within(state):
                kept.append(state)
            else:
                towards = limit.max_deg if state.velocity_dps > 0 else limit.min_deg
                kept.append(brake.towards(self.state[axis], towards))
        return kept[0], kept[1]

    def _guard(self, state: JointState, axis: int) -> JointState:
        """The last guard of the joint range (a profile overshooting a limit: not expected)."""
        limit = self.limits[axis]
        if limit.min_deg <= state.position_deg <= limit.max_deg:
            return state
        clamped = limit.clamp(state.position_deg)
        if abs(state.position_deg - clamped) <= ROUNDING_DEG:   # a profile ending on the limit, 1 ulp beyond
            return JointState(clamped, state.velocity_dps, state.accel_dps2)
        self.guard_clamps += 1
        return JointState(clamped)
