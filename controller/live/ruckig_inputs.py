"""The ruckig inputs of the online generator's modes (live/generator.py), one function each: track
(interception of a moving setpoint, planned in its frame), jog (velocity control, a position goal
at the limit once near it) and stop; each fills the generator's one reused `InputParameter`.
"""
from __future__ import annotations

import math

from ruckig import ControlInterface, InputParameter, Synchronization

from .braking import stopping_distance_deg
from .goals import Jog, JointLimit, JointState

# A jog slower than this is no jog (ruckig takes a rate as a speed limit: 1e-200 deg/s is a profile
# of forever), deg/s; far below what a servo can show (0.229 rpm = 1.37 deg/s on X-series).
JOG_MIN_DPS = 1e-3
# A jog switches to its position goal at the limit this far before it must brake, deg.
JOG_NEAR_DEG = 1.0

Limits = tuple[JointLimit, JointLimit]


def cap_accel(state: JointState, limit: JointLimit, jerk_dps3: float | None) -> JointState:
    """With a jerk limit, a state still accelerating close to the speed limit (a planned path
    handed over mid-ramp) cannot ramp its acceleration down before passing the limit: the
    acceleration is cut to what can (the speed limit outranks the jerk limit)."""
    v, a = state.velocity_dps, state.accel_dps2
    if jerk_dps3 is None or a == 0.0 or (a > 0) != (v > 0):
        return state
    room = limit.max_velocity_dps - abs(v)
    allowed = math.sqrt(2.0 * jerk_dps3 * room) if room > 0 else 0.0
    if abs(a) <= allowed:
        return state
    return JointState(state.position_deg, v, math.copysign(allowed, a))


def base_input(inp: InputParameter, current: list[JointState], limits: Limits) -> InputParameter:
    """`inp` set to start from `current`, with the joints' speed limits (the rest as the caller sets it)."""
    inp.current_position = [s.position_deg for s in current]
    inp.current_velocity = [s.velocity_dps for s in current]
    inp.current_acceleration = [s.accel_dps2 for s in current]
    inp.target_acceleration = [0.0, 0.0]
    inp.per_dof_control_interface = None
    inp.per_dof_synchronization = None
    inp.min_velocity = None
    inp.max_velocity = [limit.max_velocity_dps for limit in limits]
    return inp


def track_input(inp: InputParameter, current: list[JointState], limits: Limits, setpoint: list[float],
                period_s: float) -> InputParameter:
    """Time-optimal interception of the setpoint, planned in its moving frame: there it stands
    still, and the joint's speed limit becomes vmax - rate one way, -vmax - rate the other. (Aimed
    at where the setpoint is now, ruckig would chase it: late one way, overshooting the other.)"""
    sp = setpoint   # [pan_deg, tilt_deg, pan_rate_dps, tilt_rate_dps]
    relative = [JointState(state.position_deg - (sp[axis] - sp[2 + axis] * period_s),
                           state.velocity_dps - sp[2 + axis], state.accel_dps2)
                for axis, state in enumerate(current)]
    base_input(inp, relative, limits)
    inp.control_interface = ControlInterface.Position
    inp.synchronization = Synchronization.Time
    inp.target_position = [0.0, 0.0]
    inp.target_velocity = [0.0, 0.0]
    inp.max_velocity = [limit.max_velocity_dps - sp[2 + axis] for axis, limit in enumerate(limits)]
    inp.min_velocity = [-limit.max_velocity_dps - sp[2 + axis] for axis, limit in enumerate(limits)]
    return inp


def jog_input(inp: InputParameter, current: list[JointState], limits: Limits, jog: Jog, period_s: float,
              jerk_dps3: float | None) -> InputParameter:
    """Each joint at its jog rate (velocity control) until the limit ahead is near enough that
    it must brake for it: then a position goal at the limit, with the jog rate as speed limit,
    so it stops exactly there. (A position goal from far away at a slow rate would be a
    profile longer than ruckig accepts.)"""
    base_input(inp, current, limits)
    interfaces, targets, velocities, speeds = [], [], [], []
    for state, rate, limit in zip(current, (jog.pan_dps, jog.tilt_dps), limits):
        speed = min(abs(rate), limit.max_velocity_dps)
        if speed < JOG_MIN_DPS:
            speed, rate = 0.0, 0.0
        ahead = limit.max_deg if rate > 0 else limit.min_deg
        room = abs(ahead - state.position_deg)
        fastest = max(abs(state.velocity_dps), speed)
        near = room <= (stopping_distance_deg(fastest, limit.max_accel_dps2, jerk_dps3)
                        + 2.0 * fastest * period_s + JOG_NEAR_DEG)
        if speed > 0.0 and near:
            interfaces.append(ControlInterface.Position)
            targets.append(ahead)
            velocities.append(0.0)
            speeds.append(speed)
        else:
            interfaces.append(ControlInterface.Velocity)
            targets.append(state.position_deg)
            velocities.append(math.copysign(speed, rate) if speed else 0.0)
            speeds.append(limit.max_velocity_dps)
    inp.per_dof_control_interface = interfaces
    inp.synchronization = Synchronization.No
    inp.target_position = targets
    inp.target_velocity = velocities
    inp.max_velocity = speeds
    return inp


def stop_input(inp: InputParameter, current: list[JointState], limits: Limits, nudge: bool = False) -> InputParameter:
    """Each joint to rest at its acceleration (and jerk) limit, not synchronised."""
    base_input(inp, current, limits)
    if nudge:   # off the exact parabola ruckig may refuse: a velocity 1e-9 nearer rest
        inp.current_velocity = [s.velocity_dps * (1.0 - 1e-9) for s in current]
    inp.control_interface = ControlInterface.Velocity
    inp.synchronization = Synchronization.No
    inp.target_position = [s.position_deg for s in current]
    inp.target_velocity = [0.0, 0.0]
    return inp
