"""Timing a chosen path: the boresight's profile along a great circle (retimed where a joint limit
needs it, retime.py), or one profile of the faster joint along a joint-space line."""
from __future__ import annotations

import math

import numpy as np

from ..errors import TargetError
from .limits import JointLimits, limit_problem
from .paths import Path
from .plan import Plan
from .retime import retimed
from .time_scaling import profile_samples


def time_path(head: JointLimits, path: Path, dropped_roll: float, *, speed_dps, accel_dps2, rate_hz,
              jerk_dps3, duration_s) -> Plan:
    """The path sampled at `rate_hz` under the move's limits and every joint limit."""
    if path.s_deg.shape[0] == 1:
        q = path.quats_at(path.s_deg, path.pan_deg, path.tilt_deg)
        return Plan(rate_hz, np.zeros(1), q, path.pan_deg.copy(), path.tilt_deg.copy(), 0.0,
                    dropped_roll, np.zeros(1, bool), route=path.route)
    if not path.great_circle:
        return time_joint_line(head, path, dropped_roll, speed_dps=speed_dps, accel_dps2=accel_dps2,
                               rate_hz=rate_hz, jerk_dps3=jerk_dps3, duration_s=duration_s)
    if not path.in_place:
        s = profile_samples(path.angle_deg, speed=speed_dps, accel=accel_dps2, rate_hz=rate_hz,
                            jerk=jerk_dps3, duration_s=duration_s)
        pan, tilt = path.joints_at(s)
        problem = limit_problem(head, pan, tilt, rate_hz, check_accel=math.isfinite(accel_dps2))
        if problem is None:
            q = path.quats_at(s, pan, tilt)
            return Plan(rate_hz, np.arange(s.shape[0]) / rate_hz, q, pan, tilt, path.angle_deg,
                        dropped_roll, np.zeros(s.shape[0], bool), route=path.route)
        if duration_s is not None:
            raise TargetError(f"a {duration_s:g} s move would exceed a joint limit: {problem}")
        nominal_s, nominal_v = s, np.gradient(s) * rate_hz
    else:
        if duration_s is not None:
            raise TargetError("a move that turns pan in place at the pole cannot take a fixed duration")
        nominal_s = profile_samples(max(path.angle_deg, 1e-9), speed=speed_dps, accel=accel_dps2,
                                    rate_hz=rate_hz)
        nominal_v = np.gradient(nominal_s) * rate_hz if nominal_s.shape[0] > 1 else np.zeros(1)
    return retimed(head, path, dropped_roll, speed_dps, accel_dps2, rate_hz, nominal_s, nominal_v)


def time_joint_line(head: JointLimits, path: Path, dropped_roll: float, *, speed_dps, accel_dps2, rate_hz,
                    jerk_dps3, duration_s) -> Plan:
    """A straight joint-space line timed by one profile of sigma = u * (larger joint travel), u in 0..1.

    Joint velocity and acceleration are sigma's times a constant per joint, so capping sigma's profile
    caps the joints exactly, at any control rate. The boresight's speed is sigma's times at most
    `bore` (where |tilt| is least), so speed and accel are scaled by it: the boresight never exceeds
    `speed_dps`, and reaches it where the line is nearest the horizon. A requested joint-space move
    (`path.joint_speed`) limits sigma itself, the faster joint, by `speed_dps` and `accel_dps2`.
    """
    p0, p1 = float(path.pan_deg[0]), float(path.pan_deg[-1])
    t0, t1 = float(path.tilt_deg[0]), float(path.tilt_deg[-1])
    travels = (abs(p1 - p0), abs(t1 - t0))
    travel = max(travels)
    bore = math.hypot(_max_cos_deg(t0, t1) * travels[0], travels[1]) / travel
    scale = 1.0 if path.joint_speed else bore      # the limited speed per unit of sigma's
    in_place = scale <= 1e-9
    if in_place:
        scale = 1.0     # pan turning in place at the pole: at the move's speed, as in retime.py
    v_asked = speed_dps / scale if duration_s is None else math.inf
    a_asked = accel_dps2 / scale
    v_joint = min(j.max_velocity_dps * travel / d for j, d in zip(head.joints, travels) if d > 0)
    a_joint = (min(j.max_accel_dps2 * travel / d for j, d in zip(head.joints, travels) if d > 0)
               if math.isfinite(accel_dps2) else math.inf)
    speed, accel = min(v_asked, v_joint), min(a_asked, a_joint)
    jerk = jerk_dps3 / scale if jerk_dps3 is not None else jerk_dps3
    sigma = profile_samples(travel, speed=speed, accel=accel, rate_hz=rate_hz, jerk=jerk, duration_s=duration_s)
    u = sigma / travel
    pan, tilt = p0 + u * (p1 - p0), t0 + u * (t1 - t0)
    pan[-1], tilt[-1] = p1, t1
    if duration_s is not None:
        problem = limit_problem(head, pan, tilt, rate_hz, check_accel=math.isfinite(accel_dps2))
        if problem is not None:
            raise TargetError(f"a {duration_s:g} s move would exceed a joint limit: {problem}")
    slowed = np.zeros(sigma.shape[0], bool)
    if in_place:
        slowed[:] = True                       # pan turns in place at the pole
    elif duration_s is None and (speed < v_asked * (1 - 1e-9) or accel < a_asked * (1 - 1e-9)):
        nominal = profile_samples(travel, speed=v_asked, accel=a_asked, rate_hz=rate_hz, jerk=jerk)
        nominal_v = np.interp(sigma, nominal, np.gradient(nominal) * rate_hz)
        slowed = np.gradient(sigma) * rate_hz < 0.95 * nominal_v - 1e-3
    s = np.interp(u, np.linspace(0.0, 1.0, path.s_deg.shape[0]), path.s_deg)
    return Plan(rate_hz, np.arange(sigma.shape[0]) / rate_hz, path.quats_at(s, pan, tilt), pan, tilt,
                path.angle_deg, dropped_roll, slowed, route=path.route)


def _max_cos_deg(a_deg: float, b_deg: float) -> float:
    """max |cos t| for t between a_deg and b_deg."""
    lo, hi = sorted((a_deg, b_deg))
    if math.floor(hi / 180.0) * 180.0 >= lo:      # a multiple of 180 deg in between
        return 1.0
    return max(abs(math.cos(math.radians(lo))), abs(math.cos(math.radians(hi))))
