"""`pantilt setup`: from a box of new servos to a checked, commented configuration, one step at a
time, each explained in one line:

  1. find what answers, at every baud rate on both protocols (colliding replies: several servos
     at one ID, at any ID and rate, set up one at a time; 1.0 and 2.0 servos together refused);
  2. the IDs (pan 1, tilt 2) and one baud rate (1 Mbps), written with torque off and read back;
  3. which servo is pan and each joint's direction: the user turns the head left, then up;
  4. the zero: straight ahead and level;
  5. the range by hand: each end, a margin inside, confirmed;
  6. the configuration written (atomically; an existing file only with `force`, a backup kept);
  7. a short move inside the new limits, and the status.

Whatever ends it early (Ctrl-C, bad input, a fault) leaves every servo it touched with torque
off, and no configuration is written before step 6, after the last question. Prints nothing: `say` gets every line.
"""
from __future__ import annotations

import datetime
from dataclasses import dataclass
from typing import Callable

from ..runtime.head_status import Status
from ..settings.model import HeadConfig
from . import checks, config_out, identify, measure
from .answers import Question
from .find_limits import StopSearch, measure_ranges
from .trial_move import trial_move
from .wire import SetupWire, baud_rates

DEFAULT_BAUD_RATE = 1_000_000
DEFAULT_PAN_ID, DEFAULT_TILT_ID = 1, 2
STEPS = 7
# every key an answers file may give (the step that asks it)
ANSWER_KEYS = {"baud_rate", "pan_id", "tilt_id", "pan_alone", "tilt_connected", "turned_left", "turned_up",
               "zero", "pan_left_end", "pan_right_end", "tilt_up_end", "tilt_down_end", "confirm_limits",
               "trial_move", "centred"}


@dataclass(frozen=True)
class SetupOptions:
    port: str                      # as the configuration will say it: a device path, or `sim`
    out: str                       # the configuration file to write
    force: bool = False            # replace an existing `out` (a backup is kept)
    margin_deg: float = measure.DEFAULT_MARGIN_DEG
    today: datetime.date | None = None
    find_limits: StopSearch | None = None   # the range from the mechanical stops (None: by hand)


@dataclass(frozen=True)
class SetupResult:
    config: HeadConfig
    path: str
    backup: str | None
    status: Status | None          # after the trial move (None: the user declined it)


def run_setup(wire: SetupWire, options: SetupOptions, ask, say: Callable[[str], None],
              confirm_again: bool = True) -> SetupResult:
    """The wizard (module docstring) on `wire`; `ask(question, check)` is an answers source's.
    `confirm_again`: a "no" to the limits measures them again (at a terminal) instead of ending."""
    config_out.check_writable(options.out, options.force)
    finished = False
    try:
        result = _steps(wire, options, ask, say, confirm_again)
        finished = True
        return result
    finally:
        if not finished:
            for failure in wire.release():
                say(f"warning: could not switch a servo's torque off: {failure}")
        wire.close()


def _steps(wire: SetupWire, options: SetupOptions, ask, say, confirm_again: bool) -> SetupResult:
    say(f"Step 1/{STEPS}: looking for servos on {wire.where} at every baud rate, Protocol 2.0 and 1.0 ...")
    survey = wire.survey(say)
    protocol = survey.protocol(wire.where)
    say(f"Step 2/{STEPS}: the servos' IDs and baud rate (written with torque off, then read back).")
    targets = _ask_targets(ask, protocol)
    servos = identify.place_servos(wire, survey, targets, ask, say)
    say(f"Step 3/{STEPS}: which servo is pan and which way each turns (torque is off: turn the head by hand).")
    axes = identify.pan_first(wire, identify.find_axes(wire, servos, ask, say), targets, say)
    say(f"Step 4/{STEPS}: the zero.")
    pan_zero, tilt_zero = measure.find_zero(wire, axes.pan, axes.tilt, ask)
    joints: tuple[measure.JointSetup, ...] = (measure.JointSetup("pan", axes.pan, axes.pan_direction, pan_zero),
                                              measure.JointSetup("tilt", axes.tilt, axes.tilt_direction, tilt_zero))
    if options.find_limits is None:
        say(f"Step 5/{STEPS}: the range by hand: each end as far as the head goes without forcing it "
            f"(limits {options.margin_deg:g} deg inside).")
    else:
        say(f"Step 5/{STEPS}: the range from the mechanical stops: each joint moves slowly into each of them "
            f"at limited {'current' if protocol == 2 else 'torque'} (keep clear of the head; limits "
            f"{options.margin_deg:g} deg inside).")
    joints = confirmed_range(wire, joints, options, ask, say, confirm_again)
    # the last questions before anything is written: Ctrl-C at any of them leaves no file
    trial = ask(Question("trial_move", "After writing, move the head a few degrees as a test? [Y/n]", "y"),
                checks.yes_no)
    if trial:
        measure.back_inside(wire, joints, ask)
    say(f"Step 6/{STEPS}: writing {options.out}.")
    models = tuple(j.servo.model or "?" for j in joints)
    text = config_out.render(options.port, targets.baud_rate, joints, models,
                             options.today or datetime.date.today(), protocol)
    head, backup = config_out.write_config(options.out, text, options.force)
    say(f"  wrote {options.out}" + (f" (the old one kept at {backup})" if backup else ""))
    status = None
    if trial:
        say(f"Step 7/{STEPS}: a short test move inside the new limits, then the status.")
        wire.close()
        status = trial_move(head, say)
    return SetupResult(head, options.out, backup, status)


def _ask_targets(ask, protocol: int) -> identify.Targets:
    rates = baud_rates(protocol)
    baud = ask(Question("baud_rate", f"Baud rate for the bus [{DEFAULT_BAUD_RATE}]:", str(DEFAULT_BAUD_RATE)),
               lambda text: checks.baud_rate(text, rates))
    pan_id = ask(Question("pan_id", f"ID of the pan servo [{DEFAULT_PAN_ID}]:", str(DEFAULT_PAN_ID)), checks.servo_id)
    default_tilt = DEFAULT_TILT_ID if pan_id != DEFAULT_TILT_ID else DEFAULT_PAN_ID
    tilt_id = ask(Question("tilt_id", f"ID of the tilt servo [{default_tilt}]:", str(default_tilt)),
                  lambda text: checks.servo_id(text, not_=pan_id))
    return identify.Targets(pan_id, tilt_id, baud)


def confirmed_range(wire: SetupWire, joints: tuple[measure.JointSetup, ...], options: SetupOptions, ask, say,
                    confirm_again: bool) -> tuple[measure.JointSetup, ...]:
    """Each joint's range (by hand, or from its stops), until the user confirms the limits
    (UsageError on a "no" when the answers cannot change: a file)."""
    from ..errors import UsageError

    while True:
        measured = measure_ranges(wire, joints, options.margin_deg, options.find_limits, ask, say)
        say(f"  limits: {measure.limits_text(measured)}")
        if ask(Question("confirm_limits", "Use these limits? [Y/n]", "y"), checks.yes_no):
            return measured
        if not confirm_again:
            raise UsageError("confirm_limits: no: the limits were not accepted; nothing written")
        say("  again, then:")

