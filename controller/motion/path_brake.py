"""The stop law on a planned path: brake along the path itself, so the boresight never leaves it.

Pure: no I/O, no clock. A planned move is a fixed path q(s) in joint space (pan, tilt), s its arc
length (`path_window.py`: a C2 spline through the plan's samples), run at plan time tau. The loop is
at tau (a fractional sample index), progressing at r = dtau/dt (1 on schedule, less where a late
tick held the path's clock back) changing at dr/dt. With sigma(tau) = ds/dtau, the plan's own arc
speed:

    s' = sigma r,    s'' = sigma' r^2 + sigma r'

A stop is one 1-DoF jerk-limited profile of s from (s, s', s'') to s' = 0 (`brake.stop_profile`:
ruckig), mapped back through the path: both joints arrive at rest together, on the path, so the
boresight stays on a great circle the plan follows. With u = dq/ds, c = d2q/ds2, d = d3q/ds3 of joint
j along the path, its velocity, acceleration and jerk are u s', c s'^2 + u s'' and
u s''' + 3 c s' s'' + d s'^3; so s is held to

    s' <= v_j / |u_j|,  |s''| <= (a_j - |c_j| V^2) / |u_j|,  |s'''| <= (j_j - 3 |c_j| V A - |d_j| V^3) / |u_j|

for every joint j at every sample of the brake (V, A: the brake's s' and |s''| there; the tightest
joint at the worst sample decides). Near a pole, where pan swings round, u and c of pan are large
and the bounds tight there. The brake and its bounds are recomputed in turn until the bounds no
longer tighten (the brake covers more path when it brakes softer). The sampled joints are then
checked by finite differences against the joint limits and the bounds tightened if they miss.

A brake that cannot stop before the plan's next rest (its end, or a rest in a sequence; the joint
limits leave no room to brake there, or a plan with `accel inf`) is not taken: the stop is the rest
of the plan up to that rest, one sample a tick, which ends at rest within the joint limits by
construction of the plan.
"""
from __future__ import annotations

import math

import numpy as np

from .brake import AxisLimit, JointMotion, joint_limits, joint_plan, stop_profile
from .limits import JointLimits
from .path_window import REST_DEG, PathWindow
from .plan import Plan

WINDOW_ROUNDS = 8        # rounds of growing the window with the brake (it settles in two or three)
TIGHTEN_ROUNDS = 6       # rounds of tightening the bounds after the finite-difference check missed
TIGHTEN_FACTOR = 0.8
CHECK_SLACK = 1e-3       # relative slack of the finite-difference check (rounding)
MAX_AHEAD = 8192         # samples of path a brake may cover (80 s at 100 Hz: far beyond any stop)


def brake_on_path(head: JointLimits, plan: Plan, position: float, *, jerk_dps3: float | None = None,
                  progress_rate: float = 1.0, progress_accel_per_s: float = 0.0) -> Plan:
    """The stop from plan sample `position` (fractional: plan time x rate), on `plan`'s path.

    `progress_rate` is dtau/dt (1: on schedule), `progress_accel_per_s` its derivative. The first
    sample is the current point, the last at rest; within each joint's max_velocity_dps,
    max_accel_dps2 and `jerk_dps3` (None: no jerk limit), except where the plan's own samples
    lead into the stop (module docstring)."""
    limits = joint_limits(head, jerk_dps3)
    last = plan.n_samples - 1
    followed = [min(max(float(position), 0.0), float(last))]    # plan samples passed before braking
    rate, rate_change = max(float(progress_rate), 0.0), float(progress_accel_per_s)
    ahead = 1
    while True:
        stop = _brake_from(plan, followed[-1], rate, rate_change, limits)
        if stop is not None or followed[-1] >= last:
            break
        # no room to brake from here: follow the plan (it slows down before its breaks) and try again
        target = min(followed[-1] + ahead, float(last))
        followed += [min(followed[-1] + k, target) for k in range(1, math.ceil(target - followed[-1] - 1e-9) + 1)]
        rate, rate_change, ahead = 1.0, 0.0, 2 * ahead
    return _spliced(plan, followed[:-1] if stop is not None else followed, stop)


def _brake_from(plan: Plan, position: float, rate: float, rate_change: float, limits) -> Plan | None:
    """The brake from `position`, None when it cannot stop before the path's next break."""
    window = PathWindow(plan, position)
    s0, speed, accel = window.state(rate, rate_change)
    if speed <= REST_DEG and accel <= 0.0:       # at rest already
        return joint_plan(*window.points(np.array([s0])), plan.rate_hz)
    start = JointMotion(s0, speed, accel)
    before = _sent_before(plan, window.position, rate)
    while True:
        stop, ran_past = _brake_along(window, start, limits, before)
        if stop is not None or not ran_past or window.complete or window.ahead >= MAX_AHEAD:
            return stop
        window = window.grown()      # the brake ran past the window: look further ahead


def _spliced(plan: Plan, followed: list[float], stop: Plan | None) -> Plan:
    """The plan's samples at `followed` positions, then `stop` (whose first sample comes after them)."""
    followed_pan, followed_tilt = plan_points(plan, np.array(followed, dtype=float))
    pan, tilt = [followed_pan], [followed_tilt]
    if stop is not None:
        pan.append(stop.pan_deg)
        tilt.append(stop.tilt_deg)
    return joint_plan(np.concatenate(pan), np.concatenate(tilt), plan.rate_hz)


def _brake_along(window: PathWindow, start: JointMotion, limits,
                 before: np.ndarray) -> tuple[Plan | None, bool]:
    """(the brake within `window`, checked, or None; whether it ran past the window's end)."""
    rate_hz = window.plan.rate_hz
    s0 = start.position_deg
    bounds = window.bounds(np.array([s0]), np.array([start.velocity_dps]), np.array([start.accel_dps2]),
                           _jerk_allowed(window, limits, s0))
    for _ in range(TIGHTEN_ROUNDS):
        s, ran_past = _brake_in_window(window, start, bounds, limits, rate_hz)
        if s is None:
            return None, ran_past
        stop = joint_plan(*window.points(s), rate_hz)
        if _within_joint_limits(before, stop, _jerk_allowed(window, limits, float(s[-1])), rate_hz):
            return stop, False
        bounds = bounds.scaled(TIGHTEN_FACTOR)
    return None, False


def _brake_in_window(window: PathWindow, start: JointMotion, bounds: AxisLimit, limits,
                     rate_hz: float) -> tuple[np.ndarray | None, bool]:
    """(samples of s braking from `start` within bounds recomputed at the brake's own samples (never
    looser than `bounds`) until they no longer tighten, or None; whether it ran past the window)."""
    for _ in range(WINDOW_ROUNDS):
        if not (bounds.max_accel > 0.0 and bounds.max_jerk > 0.0):
            return None, False      # the path's curvature leaves no acceleration to brake with
        profile = stop_profile(start, bounds)
        if profile is None:
            return None, False
        t_s = np.arange(math.ceil(profile.duration * rate_hz - 1e-9) + 1) / rate_hz
        s, speed, accel = _sampled(profile, t_s)
        if s[-1] > window.end_s + REST_DEG:
            return None, True
        tighter = window.bounds(s, speed, accel, _jerk_allowed(window, limits, float(s[-1])))
        if (tighter.max_velocity >= bounds.max_velocity and tighter.max_accel >= bounds.max_accel
                and tighter.max_jerk >= bounds.max_jerk):
            return np.minimum(s, window.end_s), False
        bounds = AxisLimit(min(bounds.max_velocity, tighter.max_velocity),
                           min(bounds.max_accel, tighter.max_accel), min(bounds.max_jerk, tighter.max_jerk))
    return None, False


def _sampled(profile, t_s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(position, velocity, acceleration) of a 1-DoF ruckig trajectory at times t_s."""
    end_s = profile.duration
    states = np.array([[p[0], v[0], a[0]] for p, v, a in (profile.at_time(min(float(t), end_s)) for t in t_s)])
    return states[:, 0], states[:, 1], states[:, 2]


def _sent_before(plan: Plan, position: float, rate: float) -> np.ndarray:
    """(pan_deg, tilt_deg) one tick before `position` at `rate`: the goal sent before the current one."""
    pan, tilt = plan_points(plan, np.array([max(position - max(rate, 0.0), 0.0)]))
    return np.array([pan[0], tilt[0]])


def plan_points(plan: Plan, positions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(pan_deg, tilt_deg) at fractional sample `positions` of `plan`, on the straight line between
    samples (the line the loop's step clamp follows); reads only the samples around them."""
    if plan.n_samples < 2:
        return np.full(positions.shape, float(plan.pan_deg[0])), np.full(positions.shape, float(plan.tilt_deg[0]))
    k = np.clip(np.floor(positions).astype(int), 0, plan.n_samples - 2)
    f = positions - k
    pan, tilt = plan.pan_deg, plan.tilt_deg
    return pan[k] + f * (pan[k + 1] - pan[k]), tilt[k] + f * (tilt[k + 1] - tilt[k])


def _jerk_allowed(window: PathWindow, limits, s_end: float) -> list[AxisLimit]:
    """The limits the stop is checked against: each joint's, its jerk limit raised to the plan's own
    joint jerk over the stretch the stop covers where that is higher. (The jerk limit bounds the
    boresight's profile when a move is planned; on a curved path the joints' jerk is more.)"""
    plan = window.plan
    first = max(int(math.floor(window.position)) - 1, 0)
    last = window.plan_index_at(s_end) + 2
    allowed = []
    for column, limit in zip((plan.pan_deg, plan.tilt_deg), limits):
        own = np.diff(column[first:last + 1], 3)
        own_jerk = float(np.abs(own).max()) * plan.rate_hz ** 3 if own.size else 0.0
        allowed.append(AxisLimit(limit.max_velocity, limit.max_accel, max(limit.max_jerk, own_jerk)))
    return allowed


def _within_joint_limits(before: np.ndarray, stop: Plan, limits, rate_hz: float) -> bool:
    """The stop's finite differences within every joint's limits: velocity and acceleration from
    the goal sent before it on, jerk within the stop."""
    for column, history, limit in zip((stop.pan_deg, stop.tilt_deg), before, limits):
        q = np.concatenate([[history], column])
        checks = ((np.diff(q), rate_hz, limit.max_velocity, 1e-9),
                  (np.diff(q, 2), rate_hz ** 2, limit.max_accel, 1e-6),
                  (np.diff(column, 3), rate_hz ** 3, limit.max_jerk, 1e-3))
        for difference, scale, allowed, rounding in checks:
            if difference.size and float(np.abs(difference).max()) * scale > allowed * (1 + CHECK_SLACK) + rounding:
                return False
    return True
