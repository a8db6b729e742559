"""A smooth curve of the boresight on the unit sphere through waypoint directions, and its arc length.

The curve: a natural cubic spline in R^3 through the unit boresight vectors d_0..d_n, knots at the
cumulative great-circle angle between them (chord-length parameterisation), projected radially
back onto the sphere: d(u) = p(u) / |p(u)|. It is C2 wherever |p| > 0 (the projection is smooth
there), passes every waypoint exactly (they are unit vectors), and with two waypoints p is the
chord, whose projection is the great circle: the slerp path. The natural ends (p'' = 0) leave the
end waypoints along a great circle, as scipy's RotationSpline leaves its ends with zero angular
acceleration. Why this spline and not squad or a joint-space spline: README, "Paths through
waypoints".

`ArcTable` samples the curve densely enough that pan changes by at most MAX_PAN_STEP_DEG between
its points (refined near the poles, where pan swings round) and the direction of travel turns by
at most MAX_TURN_STEP_DEG (refined in tight turns) and integrates the arc length s(u)
and lam(u) = integral of max(|ds|, |dpan|) (the parameter the retiming runs along: one degree of
lam moves no joint more than about one degree). lam is inverted by cubic Hermite interpolation
with the exact slopes (C1); s by the same and then Newton steps on the exact arc (Gauss
quadrature of |d'|), accurate to ~1e-12 deg: equal steps of s are equal angles swept along the
curve. Radians inside, degrees in the table's s and lam.
"""
from __future__ import annotations

import math

import numpy as np

from ..errors import TargetError

MIN_RADIUS = 0.2             # |p| below this: the chord spline passes too near the centre to project
TABLE_STEP_DEG = 0.5         # arc between table points, at most (before refining for pan)
MAX_PAN_STEP_DEG = 1.0       # pan change between table points, at most, after refining
MAX_TURN_STEP_DEG = 2.0      # turn of the direction of travel between table points, at most
MAX_TABLE = 400_000          # table points, at most (a curve grazing a pole needs more: refused)
POLE_HORIZONTAL = 1e-9       # |horizontal part| of a direction below this: on a pole
POLE_STEP = 1e-6             # pan at a waypoint on a pole: its limit, read this fraction of a cell off it
NEWTON_STEPS = 2             # refinements of u(s) on the exact arc
# Gauss-Legendre nodes and weights on 0..1, 3 points: exact for polynomials of degree 5
_GAUSS_X = np.array([0.5 - math.sqrt(0.15), 0.5, 0.5 + math.sqrt(0.15)])
_GAUSS_W = np.array([5.0, 8.0, 5.0]) / 18.0


class BoresightSpline:
    """The projected natural cubic spline through unit vectors `directions` (n+1, 3), n >= 1.

    `knots_rad[k]`: the parameter u at waypoint k (cumulative great-circle angle, radians).
    Consecutive waypoints must differ (TargetError naming the pair otherwise)."""

    def __init__(self, directions: np.ndarray):
        d = np.asarray(directions, dtype=float)
        if d.ndim != 2 or d.shape[1] != 3 or d.shape[0] < 2:
            raise ValueError(f"expected waypoint directions of shape (n >= 2, 3), got {d.shape}")
        self.directions = d / np.linalg.norm(d, axis=1, keepdims=True)
        h = np.arctan2(np.linalg.norm(np.cross(d[:-1], d[1:]), axis=1), np.einsum("ij,ij->i", d[:-1], d[1:]))
        same = np.flatnonzero(h < 1e-8)
        if same.size:
            k = int(same[0])
            raise TargetError(f"waypoints {k} and {k + 1} point the same way; a path through them "
                              "would stop there: leave one out")
        self.h = h
        self.knots_rad = np.concatenate([[0.0], np.cumsum(h)])
        self.coefficients = _cubic_coefficients(self.directions, h)

    @property
    def n_segments(self) -> int:
        return int(self.h.shape[0])

    def segment(self, u: np.ndarray) -> np.ndarray:
        """Index of the segment holding each parameter value (the last one holds its end)."""
        return np.clip(np.searchsorted(self.knots_rad, u, side="right") - 1, 0, self.n_segments - 1)

    def point(self, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(p(u), p'(u)), each (M, 3): the spline in R^3 before projection and its derivative."""
        u = np.asarray(u, dtype=float)
        k = self.segment(u)
        t = u - self.knots_rad[k]
        ones = np.ones_like(t)
        coefficients = self.coefficients[k]                              # (M, 4, 3)
        powers = np.stack([ones, t, t * t, t * t * t], axis=1)           # 1, t, t^2, t^3
        rates = np.stack([np.zeros_like(t), ones, 2.0 * t, 3.0 * t * t], axis=1)
        return (np.einsum("mj,mjc->mc", powers, coefficients),
                np.einsum("mj,mjc->mc", rates, coefficients))

    def direction(self, u: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(d(u), d'(u), |p(u)|): the boresight on the curve, its derivative (rad per unit u) and
        the radius of the unprojected spline (how far from the centre it passes)."""
        p, dp = self.point(u)
        radius = np.sqrt(np.einsum("ij,ij->i", p, p))
        d = p / radius[:, None]
        dd = (dp - d * np.einsum("ij,ij->i", d, dp)[:, None]) / radius[:, None]
        return d, dd, radius


def _cubic_coefficients(y: np.ndarray, h: np.ndarray) -> np.ndarray:
    """(n, 4, 3): p(u) = c0 + c1 t + c2 t^2 + c3 t^3 on segment k, t = u - knot k."""
    m = _natural_second_derivatives(y, h)
    hk = h[:, None]
    slope = (y[1:] - y[:-1]) / hk - hk * (2.0 * m[:-1] + m[1:]) / 6.0
    return np.stack([y[:-1], slope, 0.5 * m[:-1], (m[1:] - m[:-1]) / (6.0 * hk)], axis=1)


def _natural_second_derivatives(y: np.ndarray, h: np.ndarray) -> np.ndarray:
    """p''(knot) (n+1, 3) of the natural cubic spline through y at knot spacings h (Thomas algorithm:
    the system is tridiagonal and diagonally dominant)."""
    n = h.shape[0]
    m = np.zeros_like(y)
    if n < 2:
        return m
    slopes = (y[1:] - y[:-1]) / h[:, None]
    rhs = 6.0 * (slopes[1:] - slopes[:-1])            # rows 1..n-1
    diag = 2.0 * (h[:-1] + h[1:])
    lower, upper = h[:-1].tolist(), h[1:].tolist()
    c_prime = [0.0] * (n - 1)
    d_prime = np.empty_like(rhs)
    diag_list = diag.tolist()
    for i in range(n - 1):
        denom = diag_list[i] - (lower[i] * c_prime[i - 1] if i else 0.0)
        c_prime[i] = upper[i] / denom
        d_prime[i] = (rhs[i] - (lower[i] * d_prime[i - 1] if i else 0.0)) / denom
    for i in range(n - 2, -1, -1):
        m[i + 1] = d_prime[i] - c_prime[i] * m[i + 2]     # m[n] = 0: the natural end
    return m


class ArcTable:
    """The curve sampled at parameters `u` (K,): boresight `d`, arc `s_deg` and `lam_deg` from the
    start with their exact rates per unit u (`s_rate`, `lam_rate`), pan rate `pan_rate` (deg per u)."""

    def __init__(self, spline: BoresightSpline):
        self.spline = spline
        u = _initial_grid(spline)
        for _ in range(8):
            d, dd, radius = spline.direction(u)
            pan_step_deg = _pan_steps_deg(spline, u, d, _pole_knots(spline, u, d))
            tangent = dd / np.maximum(np.linalg.norm(dd, axis=1, keepdims=True), 1e-300)
            turn_deg = np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", tangent[1:], tangent[:-1]), -1, 1)))
            steps = np.ceil(np.maximum(pan_step_deg / (0.8 * MAX_PAN_STEP_DEG),
                                       turn_deg / MAX_TURN_STEP_DEG)).astype(int)
            if int(steps.max()) <= 1 or u.shape[0] > MAX_TABLE:
                break
            u = _subdivided(u, np.minimum(steps, 1000))
        else:   # refined to the last round: the table is what was last evaluated and refined
            d, dd, radius = spline.direction(u)
            pan_step_deg = _pan_steps_deg(spline, u, d, _pole_knots(spline, u, d))
        self.u, self.d, self.radius = u, d, radius
        self.on_pole = _pole_knots(spline, u, d)     # waypoints on a pole (the curve is cut there)
        self.pan_step_deg = pan_step_deg
        self.s_rate = np.degrees(np.linalg.norm(dd, axis=1))
        self.pan_rate = _pan_rate_deg(d, dd)
        self.lam_rate = np.maximum(self.s_rate, np.abs(self.pan_rate))
        self.s_deg, self.lam_deg = _integrated(spline, u)

    @property
    def length_deg(self) -> float:
        return float(self.s_deg[-1])

    def u_at_s(self, s_deg: np.ndarray) -> np.ndarray:
        """Parameters at arcs `s_deg`: Hermite from the table, then Newton steps on the exact arc
        (to ~1e-12 deg, however much the curve's speed in u varies within a table cell)."""
        s_deg = np.asarray(s_deg, dtype=float)
        u = _hermite_inverse(self.s_deg, self.u, self.s_rate, s_deg)
        todo = np.arange(u.shape[0])
        for _ in range(NEWTON_STEPS):
            arc, rate = self._arc_and_rate_at(u[todo])
            step = (arc - s_deg[todo]) / np.maximum(rate, 1e-12)
            u[todo] = np.clip(u[todo] - step, self.u[0], self.u[-1])
            todo = todo[np.abs(step) * rate > 1e-11]      # converged (deg) need no second step
            if todo.size == 0:
                break
        return u

    def _arc_and_rate_at(self, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The arc (deg) at parameters u (the table's up to the cell, Gauss over the rest of it) and
        its rate |d'(u)| (deg per unit u)."""
        j = np.clip(np.searchsorted(self.u, u, side="right") - 1, 0, self.u.shape[0] - 2)
        width = u - self.u[j]
        nodes = (self.u[j][:, None] + width[:, None] * _GAUSS_X).ravel()
        _, dd, _ = self.spline.direction(np.concatenate([nodes, u]))
        rate = np.degrees(np.sqrt(np.einsum("ij,ij->i", dd, dd)))
        gauss = rate[:nodes.shape[0]].reshape(-1, 3)
        return self.s_deg[j] + (gauss @ _GAUSS_W) * width, rate[nodes.shape[0]:]

    def u_at_lam(self, lam_deg: np.ndarray) -> np.ndarray:
        return _hermite_inverse(self.lam_deg, self.u, self.lam_rate, lam_deg)

    def s_at_u(self, u: np.ndarray) -> np.ndarray:
        """Arc (deg) at parameters u: Hermite between table points with the exact rates."""
        return _hermite(self.u, self.s_deg, self.s_rate, u)


def _initial_grid(spline: BoresightSpline) -> np.ndarray:
    """Parameters at most TABLE_STEP_DEG of arc apart on each segment (its length from a coarse
    polyline), the knots among them."""
    n, coarse = spline.n_segments, 16
    u0 = spline.knots_rad[:-1]
    u = (u0[:, None] + spline.h[:, None] * (np.arange(coarse + 1) / coarse)).ravel()
    d, _, _ = spline.direction(u)
    d = d.reshape(n, coarse + 1, 3)
    length_deg = np.degrees(np.linalg.norm(np.diff(d, axis=1), axis=2).sum(axis=1))
    cells = np.maximum(4, np.ceil(1.05 * length_deg / TABLE_STEP_DEG).astype(int))
    return _subdivided(spline.knots_rad, cells)


def _subdivided(u: np.ndarray, pieces: np.ndarray) -> np.ndarray:
    """Each cell u[i]..u[i+1] cut into pieces[i] equal parts (knots kept)."""
    pieces = np.maximum(pieces, 1)
    starts = np.repeat(u[:-1], pieces)
    widths = np.repeat(np.diff(u) / pieces, pieces)
    offsets = np.arange(starts.shape[0]) - np.repeat(np.cumsum(pieces) - pieces, pieces)
    return np.concatenate([starts + offsets * widths, u[-1:]])


def on_pole(d: np.ndarray) -> np.ndarray:
    """True for directions (M, 3) on the zenith or nadir (within POLE_HORIZONTAL: pan undefined there)."""
    return np.hypot(d[:, 0], d[:, 1]) < POLE_HORIZONTAL


def _pole_knots(spline: BoresightSpline, u: np.ndarray, d: np.ndarray) -> np.ndarray:
    """True at the table points that are waypoints on a pole (the table keeps the knots exactly)."""
    return on_pole(d) & np.isin(u, spline.knots_rad)


def _pan_steps_deg(spline: BoresightSpline, u: np.ndarray, d: np.ndarray, pole_knots: np.ndarray) -> np.ndarray:
    """|pan change| between consecutive directions, the short way round. Next to a waypoint on a
    pole (pan undefined there: it turns in place or the branch flips, see spline_track.py) the
    step to the azimuth the curve leaves or reaches the pole at, read POLE_STEP of the cell off it.
    Anywhere else a pass through a pole shows as a step no refinement removes."""
    pan = np.degrees(np.arctan2(d[:, 1], d[:, 0]))
    ahead, behind = pan[1:].copy(), pan[:-1].copy()      # the ends of each cell, as seen from it
    poles = np.flatnonzero(pole_knots)
    if poles.size:
        into = poles[poles > 0]           # cells ending on the pole
        out = poles[poles < u.shape[0] - 1]
        near_u = np.concatenate([u[into] - POLE_STEP * (u[into] - u[into - 1]),
                                 u[out] + POLE_STEP * (u[out + 1] - u[out])])
        near, _, _ = spline.direction(near_u)
        near_pan = np.degrees(np.arctan2(near[:, 1], near[:, 0]))
        ahead[into - 1] = near_pan[:into.size]
        behind[out] = near_pan[into.size:]
    return np.abs((ahead - behind + 180.0) % 360.0 - 180.0)


def _pan_rate_deg(d: np.ndarray, dd: np.ndarray) -> np.ndarray:
    """d pan / du in deg: (x y' - y x') / (x^2 + y^2); 0 exactly on a pole (pan undefined there)."""
    horizontal2 = d[:, 0] ** 2 + d[:, 1] ** 2
    with np.errstate(divide="ignore", invalid="ignore"):
        rate = (d[:, 0] * dd[:, 1] - d[:, 1] * dd[:, 0]) / horizontal2
    return np.degrees(np.where(horizontal2 > 1e-24, rate, 0.0))


def _integrated(spline: BoresightSpline, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Cumulative integrals from u[0] of the arc rate |d'| and of lam's rate max(|d'|, |pan'|) at each
    table point (deg; 3-point Gauss per cell)."""
    width = np.diff(u)
    nodes = (u[:-1, None] + width[:, None] * _GAUSS_X).ravel()
    d, dd, _ = spline.direction(nodes)
    s_rate = np.degrees(np.linalg.norm(dd, axis=1))
    lam_rate = np.maximum(s_rate, np.abs(_pan_rate_deg(d, dd)))
    s_cells = (s_rate.reshape(-1, 3) @ _GAUSS_W) * width
    lam_cells = (lam_rate.reshape(-1, 3) @ _GAUSS_W) * width
    return np.concatenate([[0.0], np.cumsum(s_cells)]), np.concatenate([[0.0], np.cumsum(lam_cells)])


def _hermite(x_knots: np.ndarray, y_knots: np.ndarray, dy_dx: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Cubic Hermite interpolation of y(x) through the knots with the given slopes."""
    x = np.asarray(x, dtype=float)
    j = np.clip(np.searchsorted(x_knots, x, side="right") - 1, 0, x_knots.shape[0] - 2)
    width = x_knots[j + 1] - x_knots[j]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(width > 0, (x - x_knots[j]) / width, 0.0)
    t2, t3 = t * t, t * t * t
    y = ((2 * t3 - 3 * t2 + 1) * y_knots[j] + (t3 - 2 * t2 + t) * width * dy_dx[j]
         + (-2 * t3 + 3 * t2) * y_knots[j + 1] + (t3 - t2) * width * dy_dx[j + 1])
    return np.clip(y, np.minimum(y_knots[j], y_knots[j + 1]), np.maximum(y_knots[j], y_knots[j + 1]))


def _hermite_inverse(x_knots: np.ndarray, u_knots: np.ndarray, dx_du: np.ndarray, x: np.ndarray) -> np.ndarray:
    """u(x) of an increasing x(u) given at the knots with its slopes: Hermite with slopes du/dx
    (a slope of 0, on a pole, is taken from the cell's mean instead)."""
    with np.errstate(divide="ignore"):
        du_dx = np.where(dx_du > 1e-12, 1.0 / np.maximum(dx_du, 1e-300), 0.0)
    flat = dx_du <= 1e-12
    if flat.any():
        mean = np.diff(u_knots) / np.maximum(np.diff(x_knots), 1e-300)
        padded = np.concatenate([mean[:1], mean])
        du_dx = np.where(flat, padded, du_dx)
    return _hermite(x_knots, u_knots, du_dx, x)
