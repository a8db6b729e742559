"""The online generator's vocabulary (live/generator.py): a joint's limits and commanded state,
the goals a caller hands over (`Setpoint`, `Jog`, `Stop`, `PlannedPath`) and one step's `Tick`.
Plain frozen data, no ruckig: the commands' parser and the live session name them without the
generator.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

# Stand-in for an infinite acceleration limit, deg/s^2 (ruckig needs a number).
UNLIMITED_ACCEL_DPS2 = 1e7


@dataclass(frozen=True)
class JointLimit:
    """One joint's limits as the generator sees them."""

    min_deg: float
    max_deg: float
    max_velocity_dps: float
    max_accel_dps2: float

    @classmethod
    def of(cls, joint) -> "JointLimit":
        accel = joint.max_accel_dps2 if math.isfinite(joint.max_accel_dps2) else UNLIMITED_ACCEL_DPS2
        return cls(float(joint.min_deg), float(joint.max_deg), float(joint.max_velocity_dps), float(accel))

    def clamp(self, angle_deg: float) -> float:
        return min(max(angle_deg, self.min_deg), self.max_deg)


@dataclass(frozen=True)
class JointState:
    """Commanded position, velocity and acceleration of one joint."""

    position_deg: float
    velocity_dps: float = 0.0
    accel_dps2: float = 0.0


def backward_state(column: np.ndarray, i: int, dt: float) -> JointState:
    """Sample `i` of a column of positions (one every `dt` s), its velocity and acceleration by
    backward differences; before the first sample the joint stood there (at rest)."""
    p0 = float(column[i])
    p1 = float(column[i - 1]) if i >= 1 else p0
    p2 = float(column[i - 2]) if i >= 2 else p1
    return JointState(p0, (p0 - p1) / dt, (p0 - 2.0 * p1 + p2) / (dt * dt))


@dataclass(frozen=True)
class Setpoint:
    """Where the target is (pan_deg, tilt_deg) `age_s` before the tick that takes it up, and how
    fast it moves: it is taken up that much further along."""

    pan_deg: float
    tilt_deg: float
    pan_rate_dps: float = 0.0
    tilt_rate_dps: float = 0.0
    age_s: float = 0.0


@dataclass(frozen=True)
class Jog:
    pan_dps: float
    tilt_dps: float
    timeout_s: float = 0.5


@dataclass(frozen=True)
class Stop:
    pass


@dataclass(frozen=True)
class PlannedPath:
    """Joint samples one tick apart, the first one where the head is now (a `Plan`'s columns)."""

    pan_deg: np.ndarray
    tilt_deg: np.ndarray


Goal = Setpoint | Jog | Stop | PlannedPath


@dataclass(frozen=True)
class Tick:
    """One step's result: the sample to send and what the generator is doing."""

    pan: JointState
    tilt: JointState
    mode: str                                   # "hold", "track", "jog", "stop" or "planned"
    target: tuple[float, float] | None          # the setpoint (pan_deg, tilt_deg) now, if any
    settled: bool                               # at rest on the setpoint (or at rest after a stop)
    clamped: tuple[str, ...] = ()               # joints whose setpoint was clamped into range this tick
