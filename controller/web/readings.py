"""What the web console reads of the head: the servos' status and a fault, JSON-ready, and the
limit checks of an offset (`by`) before it is taken."""
from __future__ import annotations

import math
from typing import Callable

from ..errors import PantiltError, ServoError
from ..motion.targets import JointTarget, RelativeTarget
from ..runtime.head import check_reachable
from ..settings.model import HeadConfig


def servo_rows(status) -> list[dict]:
    """One row per servo of a `Status` (runtime/head_status.py)."""
    return [{"id": s.servo_id, "joint": s.joint, "answering": s.answering, "torque_on": s.torque_on,
             "angle_deg": num(s.angle_deg), "velocity_dps": num(s.velocity_dps),
             "temperature_c": num(s.temperature_c), "voltage_v": num(s.voltage_v),
             "hardware_errors": list(s.hardware_errors), "counters": dict(s.counters)}
            for s in status.servos]


def status_angles(status) -> dict:
    """The angles the page shows of a status read while nothing moves (nothing commanded)."""
    joints = status.joints
    return {"pan": num(joints["pan"].angle_deg), "tilt": num(joints["tilt"].angle_deg), "pan_cmd": None,
            "tilt_cmd": None, "pan_dps": num(joints["pan"].velocity_dps),
            "tilt_dps": num(joints["tilt"].velocity_dps), "live": None}


def fault_of(err: BaseException) -> dict:
    """The state's `fault`: the text as the CLI words it, the kind, the servo, the exit code."""
    text = str(err) if isinstance(err, PantiltError) else f"internal error: {type(err).__name__}: {err}"
    return {"text": text, "kind": type(err).__name__,
            "servo_id": getattr(err, "servo_id", None) if isinstance(err, ServoError) else None,
            "exit_code": getattr(err, "exit_code", 1)}


def num(value) -> float | None:
    return None if value is None or not math.isfinite(value) else round(float(value), 4)


def check_offset_from_rest(config: HeadConfig, read_status: Callable, offset: RelativeTarget) -> None:
    """An offset for an idle head, checked from where it rests before a live session starts (that
    turns torque on): a refusal changes nothing. Unread angles leave it to the session's check."""
    try:
        joints = read_status().joints
    except PantiltError:
        return
    pan_deg, tilt_deg = joints["pan"].angle_deg, joints["tilt"].angle_deg
    if pan_deg is not None and tilt_deg is not None and math.isfinite(pan_deg) and math.isfinite(tilt_deg):
        check_reachable(config, JointTarget(pan_deg + offset.dpan_deg, tilt_deg + offset.dtilt_deg))


def check_offset(config: HeadConfig, state, offset: RelativeTarget) -> None:
    """TargetError when the offset, from the current target (else the commanded pose), leaves the limits."""
    pan_deg, tilt_deg = state.target if state.target is not None else (state.pan_cmd_deg, state.tilt_cmd_deg)
    if math.isfinite(pan_deg) and math.isfinite(tilt_deg):
        check_reachable(config, JointTarget(pan_deg + offset.dpan_deg, tilt_deg + offset.dtilt_deg))
