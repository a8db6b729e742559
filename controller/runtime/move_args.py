"""What `Head` and the commands share before any bus: the configuration, the target, the motion
settings and the plan builder of one move, each checked and refused with the setting's name
(`UsageError`, `TargetError`) before anything is opened or moved. `runtime/head.py` re-exports them.
"""
from __future__ import annotations

import math
import os
from typing import TYPE_CHECKING, Sequence

import numpy as np

from ..errors import UsageError
from ..geometry import kinematics as kin
from ..geometry import quaternion as quat_math
from ..live.wire_json import describe
from ..motion.planner import Plan, plan_move
from ..motion.targets import (
    GREAT_CIRCLE,
    JOINT,
    PATH_KINDS,
    QUAT_NORM_TOLERANCE,
    JointTarget,
    LookAtTarget,
    QuatTarget,
    Target,
)
from ..motion.through import plan_through
from ..settings.model import (
    MAX_ACCEL_DPS2,
    MAX_DURATION_S,
    MAX_JERK_DPS3,
    MAX_RATE_HZ,
    MIN_ACCEL_DPS2,
    MIN_JERK_DPS3,
    MIN_RATE_HZ,
    MIN_SPEED_DPS,
    HeadConfig,
    accel_and_jerk,
    speed_limit_problem,
)

if TYPE_CHECKING:
    from ..sequence.reader import SequenceFile
    from .session import PlanBuilder

__all__ = ["API_NAMES", "HOME", "as_sequence", "check_reachable", "head_config",
           "home_motion", "make_target", "make_waypoints", "move_motion", "move_planner", "within"]

# How the motion settings are named in messages: the API's keywords (the CLI passes its flags).
API_NAMES = {"speed": "speed_dps", "accel": "accel_dps2", "jerk": "jerk_dps3", "duration": "duration_s",
             "rate": "rate_hz", "path": "path"}


def head_config(config: HeadConfig | str | os.PathLike | None = None, port: str | None = None) -> HeadConfig:
    """The configuration: a `HeadConfig`, a YAML path, or None (the packaged default); `port`
    overrides its port."""
    from ..settings.head_file import load_config, load_default_config

    if config is None:
        head = load_default_config()
    elif isinstance(config, HeadConfig):
        head = config
    elif isinstance(config, (str, os.PathLike)):
        head = load_config(os.fspath(config))
    else:
        raise UsageError(f"config: give a YAML path, a HeadConfig or None, not {type(config).__name__}")
    if port is not None:
        if not str(port).strip():
            raise UsageError(f"port {port!r} is empty; give the serial port or pty path, or 'sim' for the "
                             "embedded simulated bus")
        head = head.with_bus(port=str(port))
    return head


def as_sequence(sequence: SequenceFile | str | os.PathLike) -> SequenceFile:
    from ..sequence.packaged import sequence_path
    from ..sequence.reader import SequenceFile, load_sequence

    if isinstance(sequence, SequenceFile):
        return sequence
    if isinstance(sequence, (str, os.PathLike)):   # a file, else a packaged example's name ("patrol")
        return load_sequence(sequence_path(os.fspath(sequence)))
    raise UsageError(f"sequence: give a YAML path or a SequenceFile, not {type(sequence).__name__}")


def make_target(pan_deg=None, tilt_deg=None, quat=None, look_at=None):
    """The one target given: JointTarget, QuatTarget or LookAtTarget; UsageError otherwise."""
    forms = [name for name, given in (("pan_deg/tilt_deg", pan_deg is not None or tilt_deg is not None),
                                      ("quat", quat is not None), ("look_at", look_at is not None)) if given]
    if len(forms) != 1:
        raise UsageError("give exactly one target: pan_deg= and tilt_deg=, quat=(w, x, y, z) or look_at=(x, y, z)"
                         + (f" (got {' and '.join(forms)})" if forms else ""))
    if forms[0] == "pan_deg/tilt_deg":
        if pan_deg is None or tilt_deg is None:
            raise UsageError("pan_deg and tilt_deg go together: give both")
        return JointTarget(_number("pan_deg", pan_deg), _number("tilt_deg", tilt_deg))
    if forms[0] == "quat":
        wxyz = _vector("quat", quat, 4)
        norm = math.sqrt(sum(c * c for c in wxyz))
        if norm > 0 and abs(norm - 1.0) > QUAT_NORM_TOLERANCE:   # zero: QuatTarget says so
            raise UsageError(f"quat has norm {norm:.4g}, not 1 (within {QUAT_NORM_TOLERANCE:g}); "
                             "give a unit quaternion (w, x, y, z)")
        return QuatTarget(wxyz)
    return LookAtTarget(_vector("look_at", look_at, 3))


def check_reachable(head: HeadConfig, target) -> None:
    """TargetError (exit 2) for a target that no pose within the joint limits reaches, from any
    start: joint angles outside the limits, a direction no joint branch points at. Called before the
    bus opens, so such a typo never even switches the torque on."""
    if isinstance(target, JointTarget):
        kin.check_joint_pose(head, target.pan_deg, target.tilt_deg)
        return
    if isinstance(target, QuatTarget):
        direction = quat_math.boresight_of(np.array(target.wxyz))
    else:
        direction = np.array(target.direction, dtype=float)
    kin.nearest_solution(head, direction, 0.0, 0.0)   # raises naming the limit when there is none


def move_motion(head: HeadConfig, *, speed_dps=None, accel_dps2=None, jerk_dps3=None, rate_hz=None,
                path: str = GREAT_CIRCLE, duration_s=None, names: dict[str, str] = API_NAMES) -> dict:
    """The keywords of `plan_move` for one move: those given, else the head's motion defaults.
    UsageError naming the setting (as `names` calls it) for a value out of range."""
    n = names
    speed_dps = within(n["speed"], speed_dps, MIN_SPEED_DPS, math.inf, "deg/s")
    accel_dps2 = within(n["accel"], accel_dps2, MIN_ACCEL_DPS2, MAX_ACCEL_DPS2, "deg/s^2", allow_inf=True)
    jerk_dps3 = within(n["jerk"], jerk_dps3, MIN_JERK_DPS3, MAX_JERK_DPS3, "deg/s^3")
    rate_hz = within(n["rate"], rate_hz, MIN_RATE_HZ, MAX_RATE_HZ, "Hz")
    duration_s = within(n["duration"], duration_s, 0.0, MAX_DURATION_S, "s", exclusive_low=True)
    if path not in PATH_KINDS:
        raise UsageError(f"{n['path']} {path!r}: give one of {', '.join(PATH_KINDS)}")
    if jerk_dps3 is not None and accel_dps2 == math.inf:
        raise UsageError(f"{n['jerk']} needs a finite {n['accel']} ({n['accel']} inf asks for a velocity step, "
                         "no ramp to shape)")
    if duration_s is not None and speed_dps is not None:
        raise UsageError(f"give {n['speed']} or {n['duration']}, not both (with {n['duration']} the speed is "
                         "derived)")
    problem = speed_limit_problem(head, n["speed"], speed_dps) if speed_dps is not None else None
    if problem:
        raise UsageError(problem)
    motion = head.motion
    accel_dps2, jerk_dps3 = accel_and_jerk((accel_dps2, motion.accel_dps2), (jerk_dps3, motion.jerk_dps3))
    return dict(speed_dps=speed_dps if speed_dps is not None else motion.speed_dps,
                accel_dps2=accel_dps2, jerk_dps3=jerk_dps3,
                rate_hz=rate_hz if rate_hz is not None else motion.control_rate_hz,
                path_kind=path, duration_s=duration_s)


HOME = JointTarget(0.0, 0.0)


def home_motion(head: HeadConfig, speed_dps: float | None = None, name: str = "speed_dps") -> dict:
    """`plan_move`'s keywords for `home`: the configuration's motion settings, `speed_dps` if given."""
    speed_dps = within(name, speed_dps, MIN_SPEED_DPS, math.inf, "deg/s")
    problem = speed_limit_problem(head, name, speed_dps) if speed_dps is not None else None
    if problem:    # refused as move-to refuses it, not slowed silently
        raise UsageError(problem)
    return move_motion(head, names=API_NAMES) | ({} if speed_dps is None else {"speed_dps": speed_dps})


def move_planner(head: HeadConfig, target, motion: dict, through: Sequence[Target] = ()) -> PlanBuilder:
    """The session's plan builder for one move (through `through` when given, see motion/through.py):
    plans from the start it is given."""
    if through:
        settings = {key: value for key, value in motion.items() if key != "path_kind"}

        def build_through(from_pan_deg: float, from_tilt_deg: float) -> Plan:
            return plan_through(head, from_pan_deg, from_tilt_deg, [*through, target], **settings)
        return build_through

    def build(from_pan_deg: float, from_tilt_deg: float) -> Plan:
        return plan_move(head, from_pan_deg, from_tilt_deg, target, **motion)
    return build


def make_waypoints(head: HeadConfig, through: Sequence | None, path: str = GREAT_CIRCLE) -> list[Target]:
    """`through=` as targets: (pan_deg, tilt_deg) pairs become JointTargets (checked against the
    limits), targets stay; UsageError naming the waypoint otherwise."""
    if through is None:
        return []
    if isinstance(through, (str, bytes)) or not isinstance(through, Sequence):
        raise UsageError(f"through: expected a list of waypoints, got {type(through).__name__}")
    if through and path == JOINT:
        raise UsageError("through= makes the boresight follow a smooth curve through the waypoints; "
                         "it does not go with path='joint'")
    waypoints: list[Target] = []
    for k, item in enumerate(through):
        name = f"through[{k}]"
        if isinstance(item, (JointTarget, QuatTarget, LookAtTarget)):
            waypoint = item
        else:
            pan_deg, tilt_deg = _vector(name, item, 2)
            waypoint = JointTarget(pan_deg, tilt_deg)
        if isinstance(waypoint, JointTarget):
            kin.check_joint_pose(head, waypoint.pan_deg, waypoint.tilt_deg, what=name)
        else:
            check_reachable(head, waypoint)
        waypoints.append(waypoint)
    return waypoints


def _number(name: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise UsageError(f"{name}: expected a number, got {value!r}")
    value = _as_float(name, value)
    if not math.isfinite(value):
        raise UsageError(f"{name}: expected a finite number, got {value:g}")
    return value


def _as_float(name: str, value) -> float:
    try:
        return float(value)
    except OverflowError:    # an int beyond any float (10**400): refused, named
        raise UsageError(f"{name}: {describe(value)} is beyond the range of a float (give a finite number)") from None


def _vector(name: str, values, size: int) -> tuple[float, ...]:
    try:
        items = list(values)
    except TypeError:
        raise UsageError(f"{name}: expected {size} numbers, got {values!r}") from None
    if len(items) != size:
        raise UsageError(f"{name}: expected {size} numbers, got {len(items)}")
    return tuple(_number(f"{name}[{i}]", v) for i, v in enumerate(items))


def within(name: str, value, low: float, high: float, unit: str, *, allow_inf: bool = False,
            exclusive_low: bool = False) -> float | None:
    """None, or `value` as a float within low..high (`inf` only with `allow_inf`)."""
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise UsageError(f"{name}: expected a number in {unit}, got {value!r}")
    value = _as_float(name, value)
    if allow_inf and value == math.inf:
        return value
    if not math.isfinite(value) or value < low or (exclusive_low and value == low) or value > high:
        bound = f"more than {low:g}" if exclusive_low else f"at least {low:g}"
        if math.isfinite(high):
            bound += f" and at most {high:g}"
        raise UsageError(f"{name} {value:g}: must be {bound} {unit}" + (" (or inf)" if allow_inf else ""))
    return value
