"""The step clamp both loops send every goal through: late ticks never burst.

However late a tick is, the goal it sends is at most `max_velocity_dps * (t_send - t_last_send)`
from the last goal sent, per joint. A tick 0.9 period late is allowed 1.9 periods of motion, the
on-time tick after it only the 0.1 period that passed: no two samples' worth of motion in a tenth
of the time.

A source of samples (a planned path, the online generator) is followed by `PathFollower`: each
tick wants one sample's worth of progress along the polyline through the samples; when the clamp
bites, the goal is the farthest point along that polyline the clamp allows, and the source's clock
is held back by the part cut off. The motion is delayed, never sped up, stays on the path and
passes every sample in order; the next tick goes on from there at the path's own speed (no dip).
"""
from __future__ import annotations

import math
from typing import Sequence

# Floating-point slack on the allowed step (relative): an on-time tick of a path that cruises at
# exactly max_velocity_dps must not be clamped by rounding in `deadline - now`.
RELATIVE_SLACK = 1e-6


class GoalLimiter:
    """(pan_deg, tilt_deg) goals within each joint's `max_velocity_dps` of the last one sent."""

    def __init__(self, max_velocity_dps: Sequence[float]):
        self.max_velocity_dps = tuple(float(v) for v in max_velocity_dps)
        self.last_goal: tuple[float, ...] | None = None
        self.last_sent_s = math.nan

    def reset(self, goal: Sequence[float], t_s: float) -> None:
        """Where the joints are commanded to be as of `t_s` (the start of a run)."""
        self.last_goal = tuple(float(g) for g in goal)
        self.last_sent_s = float(t_s)

    def next_goal(self, wanted: Sequence[float], now_s: float) -> tuple[tuple[float, float], bool]:
        """(the goal to send at `now_s`, whether it is `wanted`), recorded as sent."""
        last = self.last_goal
        if last is None:
            goal = (float(wanted[0]), float(wanted[1]))
            self.reset(goal, now_s)
            return goal, True
        dt_s = max(now_s - self.last_sent_s, 0.0)
        out, reached = [], True
        for last_deg, want_deg, v_dps in zip(last, wanted, self.max_velocity_dps):
            allowed_deg = v_dps * dt_s * (1.0 + RELATIVE_SLACK) + 1e-12
            step_deg = float(want_deg) - last_deg
            if abs(step_deg) <= allowed_deg:
                out.append(float(want_deg))
            else:
                out.append(last_deg + math.copysign(v_dps * dt_s, step_deg))
                reached = False
        goal = (out[0], out[1])
        self.last_goal, self.last_sent_s = goal, now_s
        return goal, reached

    def reaches(self, goal: tuple[float, float], now_s: float) -> bool:
        """Whether `goal` is within the joints' speed since the last send; if so, recorded as sent."""
        last = self.last_goal
        assert last is not None, "reset() first"
        dt_s = max(now_s - self.last_sent_s, 0.0) * (1.0 + RELATIVE_SLACK)
        v_pan, v_tilt = self.max_velocity_dps
        if abs(goal[0] - last[0]) <= v_pan * dt_s + 1e-12 and abs(goal[1] - last[1]) <= v_tilt * dt_s + 1e-12:
            self.last_goal, self.last_sent_s = goal, now_s
            return True
        return False

    def along(self, points: Sequence[tuple[float, float]], now_s: float) -> tuple[tuple[float, float], float]:
        """The farthest point along the polyline `points` (points[0]: the last goal sent) within
        the joints' speed since the last send, recorded as sent; and how far along it is, in
        segments (len(points) - 1: all the way)."""
        assert self.last_goal is not None, "reset() first"
        dt_s = max(now_s - self.last_sent_s, 0.0)
        allowed = [v * dt_s * (1.0 + RELATIVE_SLACK) + 1e-12 for v in self.max_velocity_dps]
        last = self.last_goal
        goal = (float(points[0][0]), float(points[0][1]))
        done = 0.0
        for k in range(len(points) - 1):
            a, b = points[k], points[k + 1]
            fraction = 1.0
            for j in range(2):
                d = b[j] - a[j]
                if d != 0.0:   # how far along a -> b joint j stays within last +- allowed
                    room = allowed[j] - (a[j] - last[j]) if d > 0 else allowed[j] + (a[j] - last[j])
                    fraction = min(fraction, max(room, 0.0) / abs(d))
            if fraction >= 1.0:
                goal, done = (float(b[0]), float(b[1])), float(k + 1)
                continue
            goal = (a[0] + fraction * (b[0] - a[0]), a[1] + fraction * (b[1] - a[1]))
            done = k + fraction
            break
        self.last_goal, self.last_sent_s = goal, now_s
        return goal, done


class PathFollower:
    """Goals along a sequence of samples (index 0: where the goals start), one sample's worth of
    progress per tick, clamped by a `GoalLimiter`. `position` is the progress in samples (a float:
    fractional after the clamp bit); `held` the samples the source's clock has been held back."""

    def __init__(self, limiter: GoalLimiter):
        self.limiter = limiter
        self.position = 0.0
        self.held = 0.0

    def restart(self) -> None:
        """A new sample sequence whose sample 0 is the last goal sent."""
        self.position, self.held = 0.0, 0.0

    def step(self, sample_at, last_index: int, now_s: float) -> tuple[tuple[float, float], bool]:
        """(the goal to send at `now_s`, whether it is sample `int(position)` exactly, unclamped);
        `sample_at(k)`: sample k as (pan_deg, tilt_deg), for k up to `last_index`."""
        start = self.position
        want = min(start + 1.0, float(last_index))
        if want == start + 1.0 and start == int(start):   # the common case: the next sample, unclamped
            goal = sample_at(int(want))
            if self.limiter.reaches(goal, now_s):
                self.position = want
                return goal, True
        knots = [start] + [float(k) for k in range(int(start) + 1, math.ceil(want))] + [want]
        points = [_point_at(sample_at, x) for x in knots]
        goal, done = self.limiter.along(points, now_s)
        segment = min(int(done), len(knots) - 2)
        reached = self.position_at(knots, segment, done - segment)
        self.held += want - reached
        self.position = reached
        return goal, reached == want and reached == int(reached)

    @staticmethod
    def position_at(knots: list[float], segment: int, fraction: float) -> float:
        if fraction >= 1.0:
            return knots[segment + 1]
        return knots[segment] + fraction * (knots[segment + 1] - knots[segment])


def _point_at(sample_at, x: float) -> tuple[float, float]:
    k = int(x)
    a = sample_at(k)
    f = x - k
    if f == 0.0:
        return a
    b = sample_at(k + 1)
    return (a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1]))
