"""Time scaling of a path parameter (the boresight arc angle): how far along the path at each tick.

Profiles, all starting and ending at rest, sampled at the control rate:

- trapezoid: accelerate at `accel`, cruise, decelerate; triangular when the cruise speed is never
  reached. The duration is rounded up to a whole number of ticks by lowering the cruise speed a
  little, so the last sample is exactly `distance` and during the cruise the parameter advances by
  exactly the same amount every tick.
- `accel = inf`: the seed's pure constant velocity, equal steps from the first to the last sample.
- jerk-limited S-curve: computed by `ruckig` (time-discrete duration, so it also ends on a tick).

The profiles of a path under per-coordinate (joint) limits, which the retiming chains, are
path_profiles.py's.

Units are the caller's (pantilt passes degrees, deg/s, deg/s^2, deg/s^3); times in seconds.
"""
from __future__ import annotations

import math

import numpy as np

from ..errors import InputValueError
from ..settings.model import MAX_DURATION_S, MAX_PLAN_SAMPLES
from ..settings.numbers import Rule, check_argument, check_positive  # noqa: F401 - also its callers'

_DURATION = Rule(unit="s", positive=True, high=MAX_DURATION_S)

_TICK_SLACK = 1e-9  # a duration within this many ticks of an integer is that integer


def n_ticks(duration_s: float, rate_hz: float) -> int:
    """Whole ticks needed to cover `duration_s` (rounded up, at least 1)."""
    return max(1, math.ceil(duration_s * rate_hz - _TICK_SLACK))


def check_fits(duration_s: float, rate_hz: float, what: str = "the move") -> None:
    """InputValueError when a planned `duration_s` is above MAX_DURATION_S, or its samples at
    `rate_hz` more than MAX_PLAN_SAMPLES (settings.model): called before the samples of a move, a
    turn, a path or a hold are allocated, however the duration came about."""
    if not duration_s <= MAX_DURATION_S * (1.0 + 1e-12):
        raise InputValueError(f"{what} would take {duration_s:.6g} s, more than {MAX_DURATION_S:g} s (4 h), "
                              "the longest one move may take: raise the speed or split it")
    samples = n_ticks(duration_s, rate_hz) + 1
    if samples > MAX_PLAN_SAMPLES:
        raise InputValueError(f"{what} would take {duration_s:.6g} s at {rate_hz:g} Hz: {samples:,} samples, more "
                              f"than {MAX_PLAN_SAMPLES:,} in one plan: lower the control rate or split it")


def check_motion(speed, accel, jerk, duration_s, rate_hz):
    """(speed, accel, jerk, duration_s, rate_hz) validated: InputValueError naming a bad one.
    `speed` is only checked when no `duration_s` is given; accel may be inf, but not with a jerk."""
    rate_hz = check_positive("rate", rate_hz, "Hz")
    accel = check_positive("accel", accel, "deg/s^2", allow_inf=True)
    if duration_s is None:
        speed = check_positive("speed", speed, "deg/s")
    else:
        duration_s = check_argument("duration", duration_s, _DURATION)
    if jerk is not None:
        jerk = check_positive("jerk", jerk, "deg/s^3")
        if math.isinf(accel):
            raise InputValueError("a jerk limit needs a finite accel (got accel inf)")
    return speed, accel, jerk, duration_s, rate_hz


def profile_samples(distance: float, *, speed: float, accel: float, rate_hz: float,
                    jerk: float | None = None, duration_s: float | None = None) -> np.ndarray:
    """Path parameter at t = k / rate_hz, k = 0..N: s[0] = 0, s[-1] = distance exactly.

    `duration_s` given: the profile takes exactly that long (rounded up to a tick), the speed is
    derived (`speed` is ignored); InputValueError when `accel` (or `jerk`) cannot make it in time.
    A zero distance gives the single sample [0].
    """
    speed, accel, jerk, duration_s, rate_hz = check_motion(speed, accel, jerk, duration_s, rate_hz)
    distance = float(distance)
    if not math.isfinite(distance) or distance < 0:
        raise InputValueError(f"path length must be finite and >= 0, got {distance:g}")
    if distance == 0.0:
        return np.zeros(1)
    if duration_s is not None:
        check_fits(duration_s, rate_hz)
    if jerk is not None:
        return _ruckig_samples(distance, speed, accel, jerk, rate_hz, duration_s)
    if math.isinf(accel):
        if duration_s is None:
            check_fits(distance / speed, rate_hz)
        n = n_ticks(distance / speed if duration_s is None else duration_s, rate_hz)
        s = distance * (np.arange(n + 1) / n)
        s[-1] = distance
        return s
    if duration_s is None:
        if distance >= speed * speed / accel:
            t_min = distance / speed + speed / accel
            check_fits(t_min, rate_hz)
        else:
            # triangle: stretch it to whole ticks by lowering the acceleration, so it stays a triangle
            n = n_ticks(2.0 * math.sqrt(distance / accel), rate_hz)
            total_s = n / rate_hz
            accel = 4.0 * distance / total_s ** 2
            return trapezoid_at(np.arange(n + 1) / rate_hz, distance, 0.5 * accel * total_s, accel, total_s)
        n = n_ticks(t_min, rate_hz)
    else:
        n = n_ticks(duration_s, rate_hz)
    total_s = n / rate_hz
    # cruise speed v with ramps of v / accel that lasts exactly total_s: v^2/a - T v + d = 0
    disc = (accel * total_s) ** 2 - 4.0 * accel * distance
    if disc < 0:
        need_s = 2.0 * math.sqrt(distance / accel)
        raise InputValueError(f"cannot move {distance:.3f} deg in {total_s:.3f} s at accel "
                              f"{accel:g} deg/s^2: it needs at least {need_s:.3f} s")
    cruise = 0.5 * (accel * total_s - math.sqrt(disc))
    return trapezoid_at(np.arange(n + 1) / rate_hz, distance, cruise, accel, total_s)


def trapezoid_at(t_s: np.ndarray, distance: float, cruise: float, accel: float,
                 total_s: float) -> np.ndarray:
    """Trapezoid position at times `t_s` (cruise speed `cruise`, ramps at `accel`, ends at total_s)."""
    ramp_s = cruise / accel
    t_s = np.asarray(t_s, dtype=float)
    s = np.where(t_s < ramp_s, 0.5 * accel * t_s ** 2,
                 np.where(t_s > total_s - ramp_s, distance - 0.5 * accel * (total_s - t_s) ** 2,
                          cruise * (t_s - 0.5 * ramp_s)))
    s[-1] = distance
    return s


def _ruckig_samples(distance: float, speed: float | None, accel: float, jerk: float,
                    rate_hz: float, duration_s: float | None) -> np.ndarray:
    from ruckig import DurationDiscretization, InputParameter, Result, Ruckig, Trajectory

    dt = 1.0 / rate_hz
    otg = Ruckig(1, dt)
    inp = InputParameter(1)
    inp.current_position, inp.current_velocity, inp.current_acceleration = [0.0], [0.0], [0.0]
    inp.target_position, inp.target_velocity, inp.target_acceleration = [distance], [0.0], [0.0]
    inp.max_velocity = [math.inf if duration_s is not None else speed]
    inp.max_acceleration = [accel]
    inp.max_jerk = [jerk]
    inp.duration_discretization = DurationDiscretization.Discrete
    if duration_s is not None:
        inp.minimum_duration = n_ticks(duration_s, rate_hz) * dt
    trajectory = Trajectory(1)
    result = otg.calculate(inp, trajectory)
    if result not in (Result.Working, Result.Finished):
        raise InputValueError(f"no jerk-limited profile for {distance:.3f} deg "
                              f"(accel {accel:g}, jerk {jerk:g}): ruckig says {result.name}")
    check_fits(trajectory.duration, rate_hz)
    n = max(1, round(trajectory.duration * rate_hz))
    if duration_s is not None and n > n_ticks(duration_s, rate_hz):
        raise InputValueError(f"cannot move {distance:.3f} deg in {duration_s:.3f} s with accel "
                              f"{accel:g} deg/s^2 and jerk {jerk:g} deg/s^3")
    s = np.array([trajectory.at_time(k * dt)[0][0] for k in range(n + 1)])
    s[-1] = distance
    return np.clip(s, 0.0, distance)
