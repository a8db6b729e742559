"""`pantilt calibrate`: the zero and range steps of `pantilt setup` again on a head that has a
configuration, the old and new values shown before anything is written; the file edited in
place of its values (comments and other keys kept: config_edit.py), atomically, a backup kept.

Whatever ends it early leaves both servos with torque off and writes nothing.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

from ..settings.model import HeadConfig, JointConfig
from . import checks, config_edit, config_out, measure
from .answers import Question
from .find_limits import StopSearch, measure_ranges
from .wire import Placed, SetupWire

ANSWER_KEYS = {"zero", "pan_left_end", "pan_right_end", "tilt_up_end", "tilt_down_end", "confirm_write"}


@dataclass(frozen=True)
class CalibrateOptions:
    out: str                      # the file to write (the configuration itself, by default)
    zero: bool = True
    limits: bool = True
    margin_deg: float = measure.DEFAULT_MARGIN_DEG
    yes: bool = False             # write without asking
    force: bool = False           # replace an existing `out` other than the configuration
    find_limits: StopSearch | None = None   # the range from the mechanical stops (None: by hand)


@dataclass(frozen=True)
class CalibrateResult:
    written: bool
    path: str
    backup: str | None = None


def run_calibrate(wire: SetupWire, head: HeadConfig, options: CalibrateOptions, ask,
                  say: Callable[[str], None]) -> CalibrateResult:
    """Measure again what `options` asks, show old -> new, write on confirmation (module docstring)."""
    source = head.source
    if not source:
        raise ValueError("calibrate needs a configuration read from a file (head.source)")
    replaces_config = options.out == source
    config_out.check_writable(options.out, options.force or replaces_config)
    finished = False
    try:
        joints = _measured(wire, head, options, ask, say)
        changes = _changes(head, joints, options)
        for line in _change_lines(head, joints, options):
            say(f"  {line}")
        if not options.yes and not ask(Question("confirm_write", f"Write these to {options.out}? [Y/n]", "y"),
                                       checks.yes_no):
            say("  nothing written")
            finished = True
            return CalibrateResult(False, options.out)
        with open(source, encoding="utf-8") as f:
            text = config_edit.edit_joints(f.read(), source, changes)
        _, backup = config_out.write_config(options.out, text, options.force or replaces_config)
        say(f"  wrote {options.out}" + (f" (the old one kept at {backup})" if backup else ""))
        finished = True
        return CalibrateResult(True, options.out, backup)
    finally:
        if not finished:
            for failure in wire.release():
                say(f"warning: could not switch a servo's torque off: {failure}")
        wire.close()


def _placed(joint: JointConfig, head: HeadConfig) -> Placed:
    return Placed(joint.servo_id, head.bus.baud_rate, joint.model, int(head.bus.protocol))


def _measured(wire: SetupWire, head: HeadConfig, options: CalibrateOptions, ask, say) -> tuple[measure.JointSetup, ...]:
    pan, tilt = _placed(head.pan, head), _placed(head.tilt, head)
    say(f"Switching the torque off on {head.pan.name} (ID {pan.servo_id}) and {head.tilt.name} (ID {tilt.servo_id}): "
        "turn the head by hand.")
    for servo in (pan, tilt):
        wire.torque_off(servo)
    zeros = (head.pan.zero_offset_ticks, head.tilt.zero_offset_ticks)
    if options.zero:
        say("The zero:")
        zeros = measure.find_zero(wire, pan, tilt, ask)
    joints = tuple(measure.JointSetup(j.name, placed, j.direction, zero, j.min_deg, j.max_deg)
                   for j, placed, zero in zip(head.joints, (pan, tilt), zeros))
    if options.limits:
        say(f"The range by hand: each end as far as the head goes without forcing it (limits "
            f"{options.margin_deg:g} deg inside)." if options.find_limits is None else
            "The range from the mechanical stops: each joint moves slowly into each of them at limited "
            f"{'current' if pan.protocol == 2 else 'torque'} (keep clear of the head; limits "
            f"{options.margin_deg:g} deg inside).")
        joints = measure_ranges(wire, joints, options.margin_deg, options.find_limits, ask, say)
    return joints


def _changes(head: HeadConfig, joints: tuple[measure.JointSetup, ...], options: CalibrateOptions
             ) -> config_edit.JointValues:
    changes: config_edit.JointValues = {}
    for joint in joints:
        values = changes.setdefault(joint.name, {})
        if options.zero:
            values["zero_offset_ticks"] = str(joint.zero_offset_ticks)
        if options.limits:
            values["min_deg"], values["max_deg"] = f"{joint.min_deg:.1f}", f"{joint.max_deg:.1f}"
    return changes


def _change_lines(head: HeadConfig, joints: tuple[measure.JointSetup, ...], options: CalibrateOptions) -> list[str]:
    lines = []
    for old, new in zip(head.joints, joints):
        parts = []
        if options.zero:
            parts.append(f"zero_offset_ticks {old.zero_offset_ticks} -> {new.zero_offset_ticks}")
        if options.limits:
            parts.append(f"min_deg {old.min_deg:.1f} -> {new.min_deg:.1f}, max_deg {old.max_deg:.1f} -> "
                         f"{new.max_deg:.1f}")
        lines.append(f"{old.name}: " + ", ".join(parts))
    return lines
