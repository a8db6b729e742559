"""A planned path near where the loop is, as a smooth curve of arc length: what a stop brakes along.

The window holds the plan's joint samples from a few before the loop's position up to the plan's
next rest (its last sample, or a rest inside a sequence: past it the path may turn back), or fewer
when the rest is far (`grown()` takes more). Through them runs a natural cubic spline of each
joint in the polyline's arc length s (deg; ds^2 = dpan^2 + dtilt^2 between samples: a turn in
place on a pole is a path like any other). The spline passes every sample and is C2, so a brake
sampled along it at any spacing has no kinks: the polyline itself would put a jerk of
(its turn per sample) x s' / dt^2 at each sample a brake passes, thousands of deg/s^3 at 100 Hz.
Between two samples the spline strays from the polyline by its sag, ~1e-4 deg on a great circle
at 100 Hz.

`bounds()` maps the joint limits onto s (path_brake.py's module docstring has the formulas).
"""
from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from .brake import AxisLimit
from .plan import Plan

REST_DEG = 1e-9          # a step of the plan shorter than this is the plan at rest
# The path turning by more than this from one step to the next is a corner (the plan nearly stops
# there: at a pole before a turn in place, say): no spline across it, no brake through it.
CORNER_COS = math.cos(math.radians(30.0))
BEFORE_SAMPLES = 4       # samples kept behind the position: the spline's free end is felt ~3 knots in
FIRST_WINDOW = 128       # samples ahead at first (a brake at 100 Hz rarely needs 1 s)
FLOOR = 0.25             # share of the first-order s bounds the curvature terms may leave, at least


class PathWindow:
    """The plan's path around sample `position` (fractional), `ahead` samples on at most."""

    def __init__(self, plan: Plan, position: float, ahead: int = FIRST_WINDOW):
        self.plan = plan
        last = plan.n_samples - 1
        self.position = min(max(float(position), 0.0), float(last))
        current = min(int(math.floor(self.position)), max(last - 1, 0))
        # only the samples around the position are read: a plan may be an hour long
        low, high = max(current - BEFORE_SAMPLES, 0), min(current + 1 + ahead, last)
        q = np.column_stack([plan.pan_deg[low:high + 1], plan.tilt_deg[low:high + 1]]).astype(float)
        steps = np.hypot(*np.diff(q, axis=0).T) if high > low else np.zeros(0)
        breaks = np.flatnonzero(_break_vertices(q, steps, ends_plan=high == last)) + low
        ahead_breaks, behind = breaks[breaks > current], breaks[breaks <= current]
        self.at_rest = self.position >= last or (self.position == current and steps[current - low] <= REST_DEG)
        self.ahead = ahead
        self.first = max(low, int(behind[-1]) if behind.size else low)
        self.last = int(ahead_breaks[0]) if ahead_breaks.size else high
        self.complete = bool(ahead_breaks.size)        # the window reaches the plan's next break
        # samples of the plan at rest inside the window (a plan starting at rest): dropped as knots
        local_steps = steps[self.first - low:self.last - low]
        keep = np.append(True, local_steps > REST_DEG)
        self._index = np.arange(self.first, self.last + 1)[keep]
        self.q = q[self._index - low]
        self.s = np.concatenate([[0.0], np.cumsum(local_steps[local_steps > REST_DEG])])
        self._m = _natural_second_derivatives(self.s, self.q)
        self.end_s = float(self.s[-1])

    def grown(self) -> "PathWindow":
        """The same path with twice as many samples ahead."""
        return PathWindow(self.plan, self.position, 2 * self.ahead)

    def s_at(self, position: float) -> float:
        """Arc length at plan sample `position` (fractional)."""
        return float(np.interp(position, self._index, self.s))

    def plan_index_at(self, s: float) -> int:
        """The first plan sample at or past arc length `s` (the window's last when beyond it)."""
        k = min(int(np.searchsorted(self.s, s, side="left")), self.s.size - 1)
        return int(self._index[k])

    def state(self, rate: float, rate_change_per_s: float) -> tuple[float, float, float]:
        """(s, s', s'') at the position, progressing at `rate` plan seconds per second."""
        s = self.s_at(self.position)
        if self.at_rest:
            return s, 0.0, 0.0
        k = int(math.floor(self.position))
        around = np.arange(max(k - 1, 0), min(k + 2, self.plan.n_samples - 1) + 1)
        arc = np.array([self.s_at(float(i)) for i in around])
        rate_hz = self.plan.rate_hz
        sigma = np.gradient(arc) * rate_hz                      # ds/dtau around the position
        sigma_rate = np.gradient(sigma) * rate_hz if arc.size >= 3 else np.zeros_like(arc)
        sigma_now = float(np.interp(self.position, around, sigma))
        sigma_rate_now = float(np.interp(self.position, around, sigma_rate))
        return s, sigma_now * rate, sigma_rate_now * rate * rate + sigma_now * rate_change_per_s

    def points(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(pan_deg, tilt_deg) on the spline at arc lengths `s` (clamped to the window)."""
        values = _evaluate(self.s, self.q, self._m, np.clip(s, 0.0, self.end_s))
        return values[:, 0], values[:, 1]

    def bounds(self, s: np.ndarray, speed: np.ndarray, accel: np.ndarray,
               limits: Sequence[AxisLimit]) -> AxisLimit:
        """Bounds on s that keep every joint within its limits at the brake's states (s, s', s'')
        given (its samples): the tightest joint at the worst of them decides. The acceleration and
        jerk bounds never go below FLOOR of the path's first-order ones (the curvature terms of a
        sharp bend at speed could take them to zero; the finite-difference check has the last word)."""
        u, c, d = (np.abs(value) for value in _derivatives(self.s, self.q, self._m, np.clip(s, 0.0, self.end_s)))
        v_s = a_s = j_s = math.inf
        floor_a = floor_j = math.inf
        for joint, limit in enumerate(limits):
            moving = u[:, joint] > 1e-12
            if not moving.any():
                continue
            uj, cj, dj = u[moving, joint], c[moving, joint], d[moving, joint]
            vi, ai = speed[moving], np.abs(accel[moving])
            v_s = min(v_s, float(np.min(limit.max_velocity / uj)))
            a_s = min(a_s, float(np.min((limit.max_accel - cj * vi ** 2) / uj)))
            j_s = min(j_s, float(np.min((limit.max_jerk - 3.0 * cj * vi * ai - dj * vi ** 3) / uj)))
            floor_a = min(floor_a, FLOOR * limit.max_accel / float(uj.max()))
            floor_j = min(floor_j, FLOOR * limit.max_jerk / float(uj.max()))
        return AxisLimit(v_s, max(a_s, floor_a), max(j_s, floor_j))


def _break_vertices(q: np.ndarray, steps: np.ndarray, ends_plan: bool) -> np.ndarray:
    """(n,) bool: the samples where the path breaks: a rest begins (the next step shorter than
    REST_DEG), a corner (the direction turns by more than CORNER_COS's angle), the plan's last sample."""
    breaks = np.zeros(q.shape[0], dtype=bool)
    breaks[-1] = ends_plan
    if steps.size:
        breaks[:-1] = steps <= REST_DEG
    if steps.size >= 2:
        delta = np.diff(q, axis=0)
        moving = (steps[1:] > REST_DEG) & (steps[:-1] > REST_DEG)
        with np.errstate(invalid="ignore", divide="ignore"):
            turn_cos = np.sum(delta[1:] * delta[:-1], axis=1) / (steps[1:] * steps[:-1])
        breaks[1:-1] |= moving & (turn_cos < CORNER_COS)
    return breaks


def _natural_second_derivatives(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Second derivatives (n, 2) at the knots of the natural cubic spline through (x, y): the
    tridiagonal system solved by elimination (Thomas; it is diagonally dominant)."""
    n = x.shape[0]
    m = np.zeros_like(y)
    if n < 3:
        return m
    h = np.diff(x).tolist()
    slopes = np.diff(y, axis=0) / np.diff(x)[:, None]
    rhs = (6.0 * np.diff(slopes, axis=0)).tolist()
    diagonal = [2.0 * (h[k] + h[k + 1]) for k in range(n - 2)]
    for k in range(1, n - 2):            # forward elimination (plain floats: n is a few hundred)
        w = h[k] / diagonal[k - 1]
        diagonal[k] -= w * h[k]
        rhs[k] = [rhs[k][0] - w * rhs[k - 1][0], rhs[k][1] - w * rhs[k - 1][1]]
    solved = [[0.0, 0.0]] * (n - 2)
    solved[-1] = [rhs[-1][0] / diagonal[-1], rhs[-1][1] / diagonal[-1]]
    for k in range(n - 4, -1, -1):
        solved[k] = [(rhs[k][j] - h[k + 1] * solved[k + 1][j]) / diagonal[k] for j in (0, 1)]
    m[1:-1] = solved
    return m


def _pieces(x: np.ndarray, y: np.ndarray, m: np.ndarray, at: np.ndarray):
    """(offset into its piece, the piece's value, slope, half curvature and cubic coefficients) at `at`."""
    k = np.clip(np.searchsorted(x, at, side="right") - 1, 0, x.shape[0] - 2)
    h = (x[k + 1] - x[k])[:, None]
    m0, m1 = m[k], m[k + 1]
    b = (y[k + 1] - y[k]) / h - h * (2.0 * m0 + m1) / 6.0
    return (at - x[k])[:, None], y[k], b, m0, (m1 - m0) / (6.0 * h)


def _evaluate(x: np.ndarray, y: np.ndarray, m: np.ndarray, at: np.ndarray) -> np.ndarray:
    """The spline's values (len(at), 2) at `at`."""
    if x.shape[0] < 2:
        return np.repeat(y[:1], at.shape[0], axis=0)
    t, y0, b, m0, d = _pieces(x, y, m, at)
    return y0 + t * (b + t * (0.5 * m0 + t * d))


def _derivatives(x: np.ndarray, y: np.ndarray, m: np.ndarray, at: np.ndarray):
    """The spline's first, second and third derivatives (each (len(at), 2)) at `at`."""
    if x.shape[0] < 2:
        zero = np.zeros((at.shape[0], 2))
        return zero, zero, zero
    t, _, b, m0, d = _pieces(x, y, m, at)
    return b + t * (m0 + 3.0 * t * d), m0 + 6.0 * t * d, 6.0 * d
