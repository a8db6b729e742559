"""pantilt's controller: the public Python API.

    from pantilt.controller import Head
    with Head.open() as head:            # the packaged configuration: the embedded simulated bus
        head.move_to(pan_deg=30, tilt_deg=10, speed_dps=45)

Names load on first use, so importing this package stays cheap (no numpy, no driver, no
matplotlib) and planning needs no bus: `from pantilt.controller import plan_move, load_config`.
See README.md, "Python API", and examples/.
"""
from __future__ import annotations

import importlib

# public name -> the module (under pantilt.controller) that defines it
_WHERE = {
    "Head": "runtime.head",
    "Status": "runtime.head_status",
    "RunResult": "runtime.control_loop",
    "plan_move": "motion.planner",
    "Plan": "motion.planner",
    "JointTarget": "motion.targets",
    "QuatTarget": "motion.targets",
    "LookAtTarget": "motion.targets",
    "plan_sequence": "sequence.timeline",
    "Timeline": "sequence.timeline",
    "load_sequence": "sequence.reader",
    "SequenceFile": "sequence.reader",
    "load_config": "settings.head_file",
    "load_default_config": "settings.head_file",
    "HeadConfig": "settings.model",
    "StopToken": "runtime.stop_token",       # cancellation as an object (`move_to(..., stop=token)`)
    "StopReason": "runtime.stop_token",      # `RunResult.stop_reason`
    "open_remote_head": "network.remote",   # a head served on Zenoh (the `pantilt[zenoh]` extra)
    "RemoteHead": "network.remote",
    **{name: "errors" for name in (
        "PantiltError", "UsageError", "ConfigError", "SequenceError", "TargetError", "InputValueError",
        "MotionError", "LimitError", "FollowingError", "MotionInterrupted", "OutputError",
        "BusError", "PortError", "ServoError", "ServoTimeoutError", "ServoCorruptError", "ServoStatusError",
        "ServoHardwareError", "ServoWatchdogError", "ModelMismatchError", "ServoMissingError")},
}

__all__ = list(_WHERE)


def __getattr__(name: str):
    module = _WHERE.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{module}", __name__), name)
    globals()[name] = value   # once
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
