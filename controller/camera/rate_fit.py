"""The target's direction and angular velocity in the base frame, from time-stamped detections.

Two paths a tracked target commonly follows, and a least-squares model of each over the last few
detections (unit vectors, base frame) against their capture times:

- `great_circle`: a straight line in the tangent plane at the newest direction, by angle (the log
  map): v(t) ~ p + q (t - t_last), turned on about omega = d x q. Exact for a direction turning at a
  constant rate about an axis across it: a target moving in a straight line in the world, seen
  from far off its path (the rate varies slowly as it passes), or any path at the horizon.
- `azel`: constant rates in the target's own azimuth and elevation about the base frame's pan axis
  (a fixed axis): pan(t) ~ a + a' t, tilt(t) ~ e + e' t. Exact for a target circling the head at a
  constant elevation (a small circle, which a great circle misses by its curvature, tan(elevation)
  per radian travelled), and for paths linear in pan and tilt (the simulated scene's). Not used
  within AZEL_POLE_DEG of the zenith, where the azimuth is ill-defined.
- `auto` (the default): both, and the one whose residuals have been the smaller (both have four
  parameters, so neither fits noise better than the other). Both fit the same detections, so the
  difference of their squared residuals is the misfit of the wrong one, and little noise; it is
  summed over the detections of the last EVIDENCE_S or so (a decaying sum), so a curvature below
  the noise of one window still decides.
- `quadratic`: the tangent-plane line with a second-order term (for comparison: it follows any
  curve, but its extrapolation carries the noise of an acceleration fitted over a short window).

Why a fit rather than an alpha-beta filter: the detections come at irregular times (dropped frames,
a detector's own pace), and a fit over their own time stamps needs no gains tuned to a frame rate;
a constant rate is fitted without lag; noise averages down over the window. Memory is bounded: at
most MAX_DETECTIONS within WINDOW_S of the newest. `residual_rad` is the RMS angle between the
detections and the chosen model (0 with fewer than 3): a large one means an inconsistent fit (a
target that turns, a wrong detection).
"""
from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

MAX_DETECTIONS = 12
WINDOW_S = 0.4          # older detections are dropped: a target that turns is followed within this
MIN_SPAN_S = 1e-3       # detections closer in time than this give no rate
MIN_RATE_DETECTIONS = 3     # two fit any motion exactly, so one mistimed picture would set the rate; a third checks
AZEL_POLE_DEG = 85.0    # the azel model is not fitted with a detection this close to the zenith (nadir)
EVIDENCE_S = 0.5        # auto: the decaying sum's time constant (a change of path is taken within about this)
MODELS = ("auto", "great_circle", "azel", "quadratic")
Z = np.array([0.0, 0.0, 1.0])


@dataclass(frozen=True)
class Fit:
    """One model fitted to the window: the direction `dt` seconds after the newest capture."""

    model: str
    direction: np.ndarray           # at the newest capture
    omega_rps: np.ndarray           # the angular velocity there (rad/s, base frame)
    ahead: Callable[[np.ndarray], np.ndarray]      # dt (n,) -> directions (n, 3)
    residual_rad: float = 0.0


class RateFit:
    """Time-stamped base-frame directions -> (direction at a time, angular velocity in rad/s)."""

    def __init__(self, max_detections: int = MAX_DETECTIONS, window_s: float = WINDOW_S, model: str = "auto"):
        if model not in MODELS:
            raise ValueError(f"rate fit model {model!r}: one of {', '.join(MODELS)}")
        self._times_s: deque[float] = deque(maxlen=max_detections)
        self._directions: deque[np.ndarray] = deque(maxlen=max_detections)
        self.window_s = window_s
        self.model = model
        self._fit: Fit | None = None
        self._t_last_s = 0.0
        self._azel_evidence = 0.0      # auto: the decaying sum of (great circle - azel) squared residuals

    def clear(self) -> None:
        self._times_s.clear()
        self._directions.clear()
        self._fit = None
        self._azel_evidence = 0.0

    def add(self, t_s: float, direction) -> bool:
        """A detection captured at `t_s`; False (and ignored) when it is not newer than the last."""
        if self._times_s and t_s <= self._times_s[-1]:
            return False
        d = np.asarray(direction, dtype=float)
        self._times_s.append(t_s)
        self._directions.append(d / np.linalg.norm(d))
        while self._times_s[0] < t_s - self.window_s:
            self._times_s.popleft()
            self._directions.popleft()
        since_s, self._t_last_s = t_s - self._t_last_s, t_s
        self._fit = self._refit(since_s)
        return True

    @property
    def omega_rps(self) -> np.ndarray:
        """The fitted angular velocity (rad/s, base frame) at the newest capture; zero from a single detection."""
        return np.zeros(3) if self._fit is None else self._fit.omega_rps

    @property
    def last_s(self) -> float | None:
        return None if self._fit is None else self._t_last_s

    @property
    def residual_rad(self) -> float:
        """The RMS angle (rad) between the window's detections and the fit; 0 with fewer than 3."""
        return 0.0 if self._fit is None else self._fit.residual_rad

    @property
    def fitted_model(self) -> str | None:
        """Which model the last fit used (`auto` chooses): great_circle, azel, quadratic, or still (one
        detection, or several within MIN_SPAN_S); None before any."""
        return None if self._fit is None else self._fit.model

    def direction_at(self, t_s: float) -> np.ndarray | None:
        """The direction extrapolated (or interpolated) to `t_s` along the fitted path."""
        if self._fit is None:
            return None
        return self._fit.ahead(np.array([t_s - self._t_last_s]))[0]

    def _refit(self, since_s: float) -> Fit:
        times = np.asarray(self._times_s) - self._times_s[-1]
        directions = np.asarray(self._directions)
        if len(times) < MIN_RATE_DETECTIONS or times[-1] - times[0] < MIN_SPAN_S:
            return still(directions[-1])
        candidates = {"great_circle": great_circle_fit, "azel": azel_fit, "quadratic": quadratic_fit}
        if self.model != "auto":
            fit = candidates[self.model](times, directions)
            return fit if fit is not None else great_circle_fit(times, directions)
        line = great_circle_fit(times, directions)
        azel = azel_fit(times, directions)
        if azel is None:
            self._azel_evidence = 0.0
            return line
        self._azel_evidence = (self._azel_evidence * math.exp(-since_s / EVIDENCE_S)
                               + line.residual_rad ** 2 - azel.residual_rad ** 2)
        return azel if self._azel_evidence > 0.0 else line


def still(direction: np.ndarray) -> Fit:
    """A single detection (or several at one time): where it is, not moving."""
    return Fit("still", direction, np.zeros(3), lambda dt: np.broadcast_to(direction, (len(dt), 3)).copy())


def great_circle_fit(times: np.ndarray, directions: np.ndarray) -> Fit:
    """A constant rate along a great circle (module docstring), in the log map at the newest direction."""
    base = directions[-1]
    design = np.column_stack([np.ones_like(times), times])
    (p, q), *_ = np.linalg.lstsq(design, log_map(base, directions), rcond=None)
    direction = rotate(base, np.cross(base, p))       # exp map: `base` turned by |p| towards p
    omega = np.cross(direction, q)

    def ahead(dt: np.ndarray) -> np.ndarray:
        return rotate_about(direction, omega, dt)
    return _scored(Fit("great_circle", direction, omega, ahead), times, directions)


def azel_fit(times: np.ndarray, directions: np.ndarray) -> Fit | None:
    """Constant azimuth and elevation rates about the pan axis (module docstring); None near the zenith."""
    azimuth = np.arctan2(directions[:, 1], directions[:, 0])
    elevation = np.arctan2(directions[:, 2], np.hypot(directions[:, 0], directions[:, 1]))
    if np.max(np.abs(elevation)) > math.radians(AZEL_POLE_DEG):
        return None
    azimuth = azimuth[-1] + np.angle(np.exp(1j * (azimuth - azimuth[-1])))     # unwrapped about the newest
    design = np.column_stack([np.ones_like(times), times])
    (a0, e0), (a1, e1) = np.linalg.lstsq(design, np.column_stack([azimuth, elevation]), rcond=None)[0]
    # d' = a' z x d + e' h x d, h the horizontal axis the elevation turns about
    omega = a1 * Z + e1 * np.array([math.sin(a0), -math.cos(a0), 0.0])

    def ahead(dt: np.ndarray) -> np.ndarray:
        return boresight_rad(a0 + a1 * dt, e0 + e1 * dt)
    return _scored(Fit("azel", boresight_rad(np.array([a0]), np.array([e0]))[0], omega, ahead), times, directions)


def quadratic_fit(times: np.ndarray, directions: np.ndarray) -> Fit:
    """The tangent-plane line with a second-order term (module docstring); a line from two detections."""
    if len(times) < 3:
        return great_circle_fit(times, directions)
    base = directions[-1]
    design = np.column_stack([np.ones_like(times), times, times * times / 2.0])
    (p, q, r), *_ = np.linalg.lstsq(design, log_map(base, directions), rcond=None)
    direction = exp_map(base, p[None])[0]

    def ahead(dt: np.ndarray) -> np.ndarray:
        return exp_map(base, p + np.outer(dt, q) + np.outer(dt * dt / 2.0, r))
    return _scored(Fit("quadratic", direction, np.cross(direction, q), ahead), times, directions)


def _scored(fit: Fit, times: np.ndarray, directions: np.ndarray) -> Fit:
    """`fit` with its RMS residual over the window (0 with fewer than 3 detections: two fit exactly)."""
    if len(times) < 3:
        return fit
    residual = float(np.sqrt(np.mean(np.square(angle_between(fit.ahead(times), directions)))))
    return Fit(fit.model, fit.direction, fit.omega_rps, fit.ahead, residual)


def log_map(base: np.ndarray, directions: np.ndarray) -> np.ndarray:
    """Tangent vectors at unit `base` (n, 3): towards each direction, as long as the angle to it (rad)."""
    cos = directions @ base
    across = directions - cos[:, None] * base
    sin = np.linalg.norm(across, axis=1)
    scale = np.where(sin > 1e-15, np.arctan2(sin, cos) / np.where(sin > 1e-15, sin, 1.0), 1.0)
    return across * scale[:, None]


def exp_map(base: np.ndarray, tangents: np.ndarray) -> np.ndarray:
    """The directions (n, 3) `base` turned by each tangent vector's length towards it (log_map's inverse)."""
    tangents = tangents - np.outer(tangents @ base, base)       # the part across `base`
    angle = np.linalg.norm(tangents, axis=1)
    towards = tangents / np.where(angle > 1e-15, angle, 1.0)[:, None]
    return np.cos(angle)[:, None] * base + np.sin(angle)[:, None] * towards


def rotate_about(v: np.ndarray, omega: np.ndarray, dt: np.ndarray) -> np.ndarray:
    """`v` turned at the angular velocity `omega` for each of the times `dt` (n,) -> (n, 3) (Rodrigues)."""
    rate = float(np.linalg.norm(omega))
    if rate < 1e-15:
        return np.broadcast_to(v, (len(dt), 3)).copy()
    k = omega / rate
    angle = (rate * np.asarray(dt, dtype=float))[:, None]
    return v * np.cos(angle) + np.cross(k, v) * np.sin(angle) + k * float(np.dot(k, v)) * (1 - np.cos(angle))


def rotate(v: np.ndarray, rotvec: np.ndarray) -> np.ndarray:
    """`v` turned by the rotation vector `rotvec` (Rodrigues)."""
    return rotate_about(v, rotvec, np.ones(1))[0]


def boresight_rad(azimuth: np.ndarray, elevation: np.ndarray) -> np.ndarray:
    """Unit directions (n, 3) at azimuths and elevations in radians (kinematics.boresight's convention)."""
    return np.column_stack([np.cos(elevation) * np.cos(azimuth), np.cos(elevation) * np.sin(azimuth),
                            np.sin(elevation)])


def angle_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The angles (rad) between unit directions, row by row."""
    return np.arctan2(np.linalg.norm(np.cross(a, b), axis=1), np.sum(a * b, axis=1))
