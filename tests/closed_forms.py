"""Closed forms the motion tests check the planner and the stop law against, computed here
independently of the code under test.

- `trapezoid_s`: a rest-to-rest move of `distance` at cruise speed v, acceleration a: when it
  reaches v (distance >= v^2/a) it ramps for v/a, cruises, ramps down: t = d/v + v/a; shorter, a
  triangle peaking at sqrt(d a): t = 2 sqrt(d/a). No ramps (a = inf): t = d/v.
- `closed_form_stop`: the jerk-limited stop from cruise speed v at zero acceleration, limits a and
  j: when v >= a^2/j the acceleration ramps to -a in a/j, holds, ramps back in a/j, so
  t = v/a + a/j; the velocity curve is point-symmetric about its middle, so d = v t / 2 =
  v^2/(2a) + v a/(2j). When v < a^2/j the ramp never reaches a: peak sqrt(v j), t = 2 sqrt(v/j),
  d = v t / 2 = v sqrt(v/j). No jerk limit (j None): t = v/a, d = v^2/(2a).
"""
from __future__ import annotations

import math


def trapezoid_s(distance: float, speed: float, accel: float) -> float:
    """Rest-to-rest time of a trapezoid (triangle when short)."""
    if math.isinf(accel):
        return distance / speed
    if distance >= speed * speed / accel:
        return distance / speed + speed / accel
    return 2.0 * math.sqrt(distance / accel)


def closed_form_stop(v: float, a: float, j: float | None) -> tuple[float, float]:
    """(time, distance) of the time-optimal stop from speed v at zero acceleration."""
    if j is None:
        return v / a, v * v / (2 * a)
    if v >= a * a / j:
        return v / a + a / j, v * v / (2 * a) + v * a / (2 * j)
    return 2 * math.sqrt(v / j), v * math.sqrt(v / j)
