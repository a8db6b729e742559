"""Profiles of a path parameter under per-coordinate limits, run one after the other.

`LimitedProfile`: the fastest rest-to-rest timing of lam under velocity and acceleration limits on
every coordinate c(lam) (the joints), by a forward / backward pass over a uniform lam grid.
`TrapezoidProfile`: a closed-form rest-to-rest trapezoid with the same interface (a turn in
place). `sample_chain` samples such profiles back to back at the control rate; retime.py uses them.
"""
from __future__ import annotations

import bisect
import math

import numpy as np

from .time_scaling import check_fits, n_ticks


class LimitedProfile:
    """Fastest timing (at rest at both ends) of a path parameter lam through knots, under per-coordinate
    velocity and acceleration limits: |dc/dt| <= v_max, |d2c/dt2| <= a_max for each coordinate c(lam).

    A forward / backward pass over a uniform lam grid (the numerical-integration approach of
    time-optimal path parametrisation, with the acceleration budget split conservatively between
    the path's curvature and its tangential acceleration). Used for paths the closed-form
    profiles cannot time within joint limits (the zenith). With every a_max infinite only
    velocities are limited and the profile starts and ends at speed (the `accel = inf` contract).
    """

    def __init__(self, lam_knots: np.ndarray, coords: np.ndarray, v_max, a_max, max_grid: int = 4000):
        lam_knots = np.asarray(lam_knots, dtype=float)
        length = float(lam_knots[-1])
        m = int(min(max_grid, max(64, math.ceil(length / 0.02)))) + 1
        lam = np.linspace(0.0, length, m)
        c = np.stack([np.interp(lam, lam_knots, row) for row in np.atleast_2d(coords)])
        h = length / (m - 1)
        d1 = np.gradient(c, h, axis=1)
        self._build(length, np.abs(d1), np.abs(np.gradient(d1, h, axis=1)), v_max, a_max)

    @classmethod
    def from_derivatives(cls, length: float, d1: np.ndarray, d2: np.ndarray, v_max, a_max) -> "LimitedProfile":
        """The profile of a path whose |dc/dlam| and |d2c/dlam2| (one row per coordinate) are given on a
        uniform grid of lam over 0..length (the caller evaluates its exact path there)."""
        profile = cls.__new__(cls)
        profile._build(float(length), np.abs(np.atleast_2d(d1)), np.abs(np.atleast_2d(d2)), v_max, a_max)
        return profile

    def _build(self, length: float, d1: np.ndarray, d2: np.ndarray, v_max, a_max) -> None:
        self.length = length
        m = d1.shape[1]
        self.h = length / (m - 1)
        self.lam = np.linspace(0.0, length, m)
        v_max = np.asarray(v_max, dtype=float)[:, None]
        a_max = np.asarray(a_max, dtype=float)[:, None]
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            x_max = np.min(np.where(d1 > 1e-12, (v_max / d1) ** 2, np.inf), axis=0)
            self.accel_limited = bool(np.any(np.isfinite(a_max)))
            if self.accel_limited:
                # keep half of each acceleration budget for the curvature term c'' lam_dot^2
                x_acc = np.where(d2 > 1e-12, a_max / (2.0 * d2), np.inf)
                x_max = np.minimum(x_max, np.min(x_acc, axis=0))
        x_max = np.where(np.isfinite(x_max), x_max, 1e12)
        self.x = self._passes(x_max, d1, d2, a_max[:, 0]) if self.accel_limited else x_max
        speeds = np.sqrt(self.x)
        with np.errstate(divide="ignore"):
            dt = 2.0 * self.h / (speeds[:-1] + speeds[1:])
        self.t_knots = np.concatenate([[0.0], np.cumsum(dt)])
        self.duration_s = float(self.t_knots[-1])

    def _passes(self, x_max, d1, d2, a_max) -> np.ndarray:
        """Backward then forward pass over x = lam_dot^2 on the grid (x = 0 at both ends).

        A step from grid point src to its neighbour dst: x[dst] <= x[src] + 2h u, u the largest
        change of x the limits allow at src and (evaluated there) at dst:
        u = min over coordinates of max(0, a - |c''| x) / |c'|. Wherever the cap x_max itself can be
        followed (checked for the whole grid at once with numpy) the loop jumps over it: only the
        braking and accelerating stretches are stepped, in plain Python floats.
        """
        finite = np.isfinite(a_max)
        d1, d2, a_max = d1[finite], d2[finite], a_max[finite]
        if d1.shape[0] > 3:
            return _passes_stepped(x_max, d1, d2, a_max, self.h)
        two_h = 2.0 * self.h
        # per point and coordinate: 2h u = max(0, p - k x), p = 2h a / |c'|, k = 2h |c''| / |c'|;
        # a coordinate that cannot bind there (|c'| ~ 0) and padding rows get p = inf, k = 0
        p_rows, k_rows = [], []
        # the unused branch of np.where divides by |c'| ~ 0 (or overflows near it): not an error
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            for a, g1, g2 in zip(a_max.tolist(), d1, d2):
                binds = g1 > 1e-12
                p_rows.append(np.where(binds, two_h * a / g1, math.inf))
                k_rows.append(np.where(binds, two_h * g2 / g1, 0.0))
        while len(p_rows) < 3:
            p_rows.append(np.full(x_max.shape, math.inf))
            k_rows.append(np.zeros(x_max.shape))
        p, k = _fewest_rows(p_rows, k_rows, x_max)

        m = x_max.shape[0]
        # the loop reads row 0 (and whether it alone binds) at every step it takes, the others rarely
        points = (p[0].tolist(), k[0].tolist(), p[1].tolist(),
                  # numpy's stubs give ndarray __buffer__ only for Python >= 3.12; it is a buffer here too
                  memoryview(np.stack([p[1], k[1], p[2], k[2]], axis=1).ravel()))  # type: ignore[arg-type]

        # backward: can still brake into what follows
        cap = x_max.copy()
        cap[0] = cap[-1] = 0.0
        stay = ((cap[:-1] <= _reach(p, k, cap[1:], cap[1:], 1, m))
                & (cap[:-1] <= _reach(p, k, cap[1:], cap[:-1], 0, m - 1)))
        x = _run(cap.tolist(), stay, points, backward=True)
        # forward: can reach it from what precedes
        xb = np.array(x)
        stay = ((xb[1:] <= _reach(p, k, xb[:-1], xb[:-1], 0, m - 1)) & (xb[1:] <= _reach(p, k, xb[:-1], xb[1:], 1, m)))
        return np.array(_run(x, stay, points, backward=False))

    def sample(self, rate_hz: float, stretch: float = 1.0) -> np.ndarray:
        """lam at t = k / rate_hz, k = 0..N: the profile slowed by `stretch` (>= 1) and then a little
        more so it ends exactly on a tick; lam[-1] = length exactly."""
        return sample_chain([self], rate_hz, stretch)[1]

    def lam_at(self, t_s: np.ndarray, slow: float = 1.0) -> np.ndarray:
        """lam at times `t_s` (0..duration_s * slow) of the profile slowed uniformly by `slow` >= 1
        (velocities / slow, accelerations / slow^2): exact within each grid cell (constant lam_ddot)."""
        t_knots = self.t_knots * slow
        i = np.clip(np.searchsorted(t_knots, t_s, side="right") - 1, 0, self.lam.shape[0] - 2)
        tau = t_s - t_knots[i]
        v0 = np.sqrt(self.x[i]) / slow
        a = (self.x[i + 1] - self.x[i]) / (2.0 * self.h) / slow ** 2
        return np.clip(self.lam[i] + v0 * tau + 0.5 * a * tau ** 2, self.lam[i], self.lam[i + 1])


class TrapezoidProfile:
    """Rest-to-rest trapezoid (triangle when short) of a straight run of a parameter, in closed form:
    a turn in place, where a LimitedProfile's grid would stretch each ramp to a whole grid cell.
    Same chain interface as LimitedProfile (`length`, `duration_s`, `lam_at`); `accel` may be inf
    (a velocity step at each end)."""

    def __init__(self, length: float, speed: float, accel: float):
        self.length = float(length)
        self.accel = float(accel)
        self.cruise = float(speed) if math.isinf(accel) else min(float(speed), math.sqrt(self.length * accel))
        self.ramp_s = 0.0 if math.isinf(accel) else self.cruise / accel
        self.duration_s = self.length / self.cruise + self.ramp_s if self.length > 0 else 0.0

    def lam_at(self, t_s: np.ndarray, slow: float = 1.0) -> np.ndarray:
        """lam at times `t_s` (0..duration_s * slow) of the profile slowed uniformly by `slow` >= 1."""
        tau = np.clip(np.asarray(t_s, dtype=float) / slow, 0.0, self.duration_s)
        if self.ramp_s == 0.0:
            return np.minimum(self.cruise * tau, self.length)
        rest = self.duration_s - tau
        lam = np.where(tau < self.ramp_s, 0.5 * self.accel * tau ** 2,
                       np.where(rest < self.ramp_s, self.length - 0.5 * self.accel * rest ** 2,
                                self.cruise * (tau - 0.5 * self.ramp_s)))
        return np.clip(lam, 0.0, self.length)


def sample_chain(profiles: list, rate_hz: float, stretch: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """(piece index, lam) at t = k / rate_hz, k = 0..N, of LimitedProfiles run one after the other
    (each from rest to rest, or at speed with every a_max infinite), all slowed by `stretch` (>= 1)
    and then a little more so the chain ends exactly on a tick; the last sample is the last
    profile's end exactly. A sample exactly at a junction belongs to the next piece (lam = 0)."""
    durations = np.array([p.duration_s for p in profiles])
    total_s = float(durations.sum())
    check_fits(total_s * stretch, rate_hz)      # before the samples are allocated
    n = n_ticks(total_s * stretch, rate_hz)
    slow = n / (rate_hz * total_s) if total_s > 0 else 1.0
    t = np.arange(n + 1) / rate_hz
    ends = np.cumsum(durations) * slow
    index = np.minimum(np.searchsorted(ends, t, side="right"), len(profiles) - 1)
    lam = np.empty(n + 1)
    begin = 0.0
    for k, profile in enumerate(profiles):
        chosen = index == k
        if chosen.any():
            lam[chosen] = profile.lam_at(t[chosen] - begin, slow)
        begin = float(ends[k])
    index[-1] = len(profiles) - 1
    lam[-1] = profiles[-1].length
    return index, lam


def _reach(p: list, k: list, base: np.ndarray, at: np.ndarray, lo: int, hi: int) -> np.ndarray:
    """base + 2h u(at) at points lo..hi-1 (vectorised, the loop's arithmetic; rows p - k x)."""
    low = p[0][lo:hi] - k[0][lo:hi] * at
    for pr, kr in zip(p[1:], k[1:]):
        np.minimum(low, pr[lo:hi] - kr[lo:hi] * at, out=low)
    return base + np.maximum(low, 0.0)


def _fewest_rows(p: list, k: list, x_max: np.ndarray) -> tuple[list, list]:
    """Rows (three arrays each of p and k in p - k x) rearranged per point so the loop reads as few
    as it must: where one row is the lowest for every x in 0..x_max (the range x takes there) it
    goes first and the other two become (inf, 0); elsewhere a row that never binds (p = inf) is
    never in the middle, so p1 = inf always means "row 0 alone"."""
    at_cap = [pr - kr * x_max for pr, kr in zip(p, k)]
    alone = [(p[r] <= p[q]) & (p[r] <= p[s]) & (at_cap[r] <= at_cap[q]) & (at_cap[r] <= at_cap[s])
             for r, q, s in ((0, 1, 2), (1, 0, 2), (2, 0, 1))]
    any_alone = alone[0] | alone[1] | alone[2]
    p0 = np.select(alone, p, p[0])
    k0 = np.select(alone, k, k[0])
    swap = np.isinf(p[1]) & ~any_alone
    p1 = np.where(any_alone, math.inf, np.where(swap, p[2], p[1]))
    k1 = np.where(any_alone, 0.0, np.where(swap, k[2], k[1]))
    p2 = np.where(any_alone, math.inf, np.where(swap, p[1], p[2]))
    k2 = np.where(any_alone, 0.0, np.where(swap, k[1], k[2]))
    return [p0, p1, p2], [k0, k1, k2]


def _run(x: list, stay: np.ndarray, points: tuple, backward: bool) -> list:
    """One pass over `x` (in place), stepping from point src to dst = src -+ 1:
    cand = min(x[dst], x[src] + 2h u(src, x[src])), x[dst] = min(cand, x[src] + 2h u(dst, cand)),
    2h u(i, x) = max(0, min over rows of p - k x). `points` = (p0, k0, p1 as lists, rest): p1[i] = inf
    when row 0 alone binds at i, else rest[4 i:4 i + 4] holds p1, k1, p2, k2.
    Steps are taken only where x[dst] may change: x[src] changed, or `stay` says the cap there
    cannot be kept."""
    m = len(x)
    moves = np.flatnonzero(~stay).tolist()     # steps where even unchanged neighbours need work
    step = -1 if backward else 1
    end = -1 if backward else m                # first dst past the grid
    i = m - 2 if backward else 0               # step index: src = i + 1 (backward) or i
    while True:
        src = _next_move(moves, i, backward)
        if src is None:
            return x
        dst = _run_from(x, src, step, end, points)
        i = dst - 1 if backward else dst
        if not 0 <= i <= m - 2:
            return x


def _next_move(moves: list, i: int, backward: bool) -> int | None:
    """The src of the next step at or after step index `i` (in the pass's direction) that has work
    to do; None when there is none."""
    if backward:
        k = bisect.bisect_right(moves, i) - 1
        return None if k < 0 else moves[k] + 1
    k = bisect.bisect_left(moves, i)
    return None if k == len(moves) else moves[k]


def _run_from(x: list, src: int, step: int, end: int, points: tuple) -> int:
    """One run of `_run`'s steps from `src` (in place): each step starts where the last one ended,
    until a point keeps its cap or the grid ends; the last dst written."""
    P0, K0, P1, rest = points
    inf = math.inf
    dst = src + step
    x_src = x[src]
    p0, k0, p1 = P0[src], K0[src], P1[src]
    if p1 < inf:
        p1, k1, p2, k2 = rest[4 * src:4 * src + 4]
    while True:    # a run: each step starts where the last one ended
        # The least of up to three linear bounds is written out twice below (at x_src, then at
        # the candidate) rather than called: this scalar loop runs per grid step of every
        # retimed move, and a call per evaluation doubled its time.
        cap = x[dst]
        y = p0 - k0 * x_src
        if p1 < inf:               # more than one coordinate can bind here
            z = p1 - k1 * x_src
            if z < y:
                y = z
            z = p2 - k2 * x_src
            if z < y:
                y = z
        cand = x_src + y if y > 0.0 else x_src
        if cap < cand:
            cand = cap
        p0, k0, p1 = P0[dst], K0[dst], P1[dst]
        y = p0 - k0 * cand
        if p1 < inf:
            p1, k1, p2, k2 = rest[4 * dst:4 * dst + 4]
            z = p1 - k1 * cand
            if z < y:
                y = z
            z = p2 - k2 * cand
            if z < y:
                y = z
        new = x_src + y if y > 0.0 else x_src
        if cand < new:
            new = cand
        x[dst] = new
        if new == cap or dst + step == end:
            return dst      # unchanged: what follows is as the cap had it, until the next move
        x_src = new
        dst += step


def _passes_stepped(x_max, d1, d2, a_max, h: float) -> np.ndarray:
    """The same passes, every point stepped (any number of coordinates)."""
    d1_cols, d2_cols = d1.T.tolist(), d2.T.tolist()
    limits = a_max.tolist()
    two_h = 2.0 * h

    x = x_max.tolist()
    m = len(x)
    x[0] = x[-1] = 0.0
    for i in range(m - 2, -1, -1):       # backward: can still brake into what follows
        cand = min(x[i], x[i + 1] + two_h * _largest_change(limits, d1_cols[i + 1], d2_cols[i + 1], x[i + 1]))
        x[i] = min(cand, x[i + 1] + two_h * _largest_change(limits, d1_cols[i], d2_cols[i], cand))
    for i in range(m - 1):               # forward: can reach it from what precedes
        cand = min(x[i + 1], x[i] + two_h * _largest_change(limits, d1_cols[i], d2_cols[i], x[i]))
        x[i + 1] = min(cand, x[i] + two_h * _largest_change(limits, d1_cols[i + 1], d2_cols[i + 1], cand))
    return np.array(x)


def _largest_change(limits: list, d1: list, d2: list, x: float) -> float:
    """u = min over coordinates of max(0, a - |c''| x) / |c'| at one grid point."""
    best = math.inf
    for a, g1, g2 in zip(limits, d1, d2):
        if g1 > 1e-12:
            best = min(best, max(0.0, a - g2 * x) / g1)
    return best
