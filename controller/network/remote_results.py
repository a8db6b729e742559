"""The local API's result types from a served head's replies: a move's, home's or run's reply as a
`RunResult`, status's as a `Status`, so a script reads a `RemoteHead`'s results as a `Head`'s.

What a reply does not carry stays at the dataclass's default: `RunResult.plan` is None (the plan's
samples stay on the head; `duration_s` is the measured arrival), `period_errors` is empty, and the
final reading's `t_s` is NaN (it was read on the head's clock, not this machine's).
"""
from __future__ import annotations

import dataclasses
import math

from pantilt.drivers.readings import Reading, ServoStatus

from ..errors import MotionError
from ..runtime.control_loop import RunResult
from ..runtime.head_status import Status
from ..runtime.stop_token import StopReason

_SERVO_FIELDS = {f.name for f in dataclasses.fields(ServoStatus)}
_TUPLE_FIELDS = ("hardware_errors", "position_limits_deg")


def run_result(result: dict) -> RunResult:
    """A move's "done" result (the head replies only once it arrived and settled)."""
    try:
        pan_dps, tilt_dps = _number(result.get("pan_dps", 0.0)), _number(result.get("tilt_dps", 0.0))
        reading = Reading(pan_deg=float(result["pan_deg"]), tilt_deg=float(result["tilt_deg"]),
                          pan_velocity_dps=pan_dps, tilt_velocity_dps=tilt_dps,
                          moving=pan_dps != 0.0 or tilt_dps != 0.0, stale=bool(result.get("stale", False)),
                          t_s=math.nan)
        arrived_after_s = result.get("arrived_after_s")
        return RunResult(ticks_sent=int(result.get("ticks", 0)), ticks_late=int(result.get("ticks_late", 0)),
                         stop_reason=StopReason.DONE, settled=True, final_reading=reading,
                         arrived_after_s=None if arrived_after_s is None else float(arrived_after_s))
    except (KeyError, TypeError, ValueError) as err:
        raise MotionError(f"unreadable reply from the head: {type(err).__name__}: {err}") from None


def status(document: dict) -> Status:
    """A status reply (the document `pantilt status --json` prints, plus problems and notes)."""
    try:
        servos = tuple(ServoStatus(**{key: _tuple_or(value) if key in _TUPLE_FIELDS else value
                                      for key, value in servo.items() if key in _SERVO_FIELDS})
                       for servo in document["servos"])
        return Status(port=str(document["port"]), device=document.get("device"),
                      baud_rate=int(document["baud_rate"]), servos=servos,
                      problems=tuple(str(p) for p in document.get("problems", ())),
                      notes=tuple(str(n) for n in document.get("notes", ())))
    except (KeyError, TypeError, ValueError) as err:
        raise MotionError(f"unreadable status reply from the head: {type(err).__name__}: {err}") from None


def _number(value) -> float:
    return 0.0 if value is None else float(value)   # None: NaN on the head, sent as null


def _tuple_or(value):
    return tuple(value) if isinstance(value, list) else value
