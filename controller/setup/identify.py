"""Steps 2-3 of `pantilt setup`: give the two servos their IDs and one baud rate, then tell pan
from tilt and each joint's direction from the user turning the head by hand (torque off).

A bus of factory-new servos has them all at ID 1 (or two set up alike elsewhere share another
ID): they garble each other's replies, so they are set up one at a time (the pan servo alone,
then the tilt servo plugged in too). Servos already at distinct IDs are moved in place, through a
spare ID when one would land on the other's. Both protocols alike (X-series on 2.0; AX and MX on
1.0), one protocol a bus.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

from ..errors import BusError
from . import checks
from .answers import Question
from .ticks import turned_deg
from .wire import FACTORY_ID, Placed, SetupWire, Survey

SPARE_ID = 200                  # parks a servo while the other takes its ID
MIN_TURN_DEG = 5.0              # a hand's turn the wizard takes as meant
STILL_DEG = 2.5                 # ... and what the other axis may move meanwhile


@dataclass(frozen=True)
class Targets:
    pan_id: int
    tilt_id: int
    baud_rate: int


def place_servos(wire: SetupWire, survey: Survey, targets: Targets, ask, say: Callable[[str], None]
                 ) -> tuple[Placed, Placed]:
    """The two servos at (pan_id, tilt_id) and the baud rate, in that order as far as known yet
    (the hand step tells which is which)."""
    if survey.colliding:
        return _one_at_a_time(wire, survey.colliding[0], targets, ask, say)
    servos = survey.found
    if len(servos) != 2:
        raise BusError(_count_problem(servos, wire.where))
    first, second = servos
    if (second.servo_id == targets.pan_id and second.baud_rate in (first.baud_rate, targets.baud_rate)):
        say(f"  servo {second.servo_id} at {second.baud_rate} baud parked at ID {SPARE_ID} meanwhile")
        second = wire.move(second, SPARE_ID, second.baud_rate)
    first = wire.move(first, targets.pan_id, targets.baud_rate)
    second = wire.move(second, targets.tilt_id, targets.baud_rate)
    return first, second


def _count_problem(servos: list[Placed], where: str) -> str:
    if not servos:
        return (f"no servo answers on {where} at any baud rate on either protocol (is the bus powered? "
                "the adapter wired to it?)")
    listed = ", ".join(s.text() for s in servos)
    return (f"{len(servos)} servo{'s' if len(servos) != 1 else ''} answer on {where} ({listed}); a pan-tilt head "
            "has two: connect both (and only those) and run `pantilt setup` again")


def _one_at_a_time(wire: SetupWire, shared: Placed, targets: Targets, ask, say) -> tuple[Placed, Placed]:
    """Factory-new servos: several answer as one ID. The pan servo alone first, then the tilt one."""
    say(f"Several servos answer as ID {shared.servo_id} at {shared.baud_rate} baud (their replies collide): "
        "they are set up one at a time.")

    def alone(text: str) -> None:
        checks.enter(text)
        if not wire.answers(shared):
            raise ValueError(f"not exactly one servo answers as ID {shared.servo_id} at {shared.baud_rate} baud; "
                             "leave only the pan servo connected")

    ask(Question("pan_alone", "Connect only the PAN servo (unplug the tilt one), then press Enter:"), alone)
    parked = (targets.pan_id, targets.baud_rate) == (shared.servo_id, shared.baud_rate)
    pan = wire.move(shared, SPARE_ID if parked else targets.pan_id, targets.baud_rate)
    # parked: its own ID is still the tilt servo's, so it waits at SPARE_ID (said, not left to puzzle over)
    say(f"  pan servo: ID {pan.servo_id} at {pan.baud_rate} baud (read back)"
        + (f", parked there until the tilt servo leaves ID {shared.servo_id}" if parked else ""))
    ask(Question("tilt_connected", "Now connect the TILT servo too, then press Enter:"), alone)
    tilt = wire.move(shared, targets.tilt_id, targets.baud_rate)
    say(f"  tilt servo: ID {tilt.servo_id} at {tilt.baud_rate} baud (read back)")
    if parked:
        pan = wire.move(pan, targets.pan_id, targets.baud_rate)
        say(f"  pan servo: ID {pan.servo_id} at {pan.baud_rate} baud (read back)")
    return pan, tilt


@dataclass(frozen=True)
class Axes:
    """Which servo is which joint, and each joint's direction (+1: a positive angle is more ticks)."""

    pan: Placed
    tilt: Placed
    pan_direction: int
    tilt_direction: int


def find_axes(wire: SetupWire, servos: tuple[Placed, Placed], ask, say) -> Axes:
    """Ask the user to turn the head left, then up (torque off); which servo moved, which way."""
    for servo in servos:
        wire.torque_off(servo)
    moved = _turned(wire, servos, ask, Question(
        "turned_left", f"Turn the head to the LEFT by hand (at least {MIN_TURN_DEG:g} deg; pan only), "
                       "then press Enter:"), "pan")
    left_deg = moved[0] if moved[0] is not None else moved[1]
    pan, other = (servos[0], servos[1]) if moved[0] is not None else (servos[1], servos[0])
    pan_direction = 1 if left_deg is not None and left_deg > 0 else -1
    up = _turned(wire, (other, pan), ask, Question(
        "turned_up", f"Now tilt the head UP by hand (at least {MIN_TURN_DEG:g} deg; tilt only), then press Enter:"),
        "tilt")
    tilt_direction = 1 if up[0] is not None and up[0] > 0 else -1   # _turned: the first one turned
    say(f"  pan is the servo at ID {pan.servo_id} ({'reversed' if pan_direction < 0 else 'normal'} direction), "
        f"tilt the one at ID {other.servo_id} ({'reversed' if tilt_direction < 0 else 'normal'})")
    return Axes(pan, other, pan_direction, tilt_direction)


def _turned(wire: SetupWire, servos: tuple[Placed, Placed], ask, question: Question, axis: str
            ) -> tuple[float | None, float | None]:
    """(deg, None) or (None, deg): the one servo the user turned (ValueError, asked again, unless
    exactly one turned by MIN_TURN_DEG while the other stayed within STILL_DEG). For `turned_up`,
    only the first servo may be the one."""
    before = [wire.ticks(s) for s in servos]

    def check(text: str) -> tuple[float | None, float | None]:
        checks.enter(text)
        turns = [turned_deg(b, wire.ticks(s), s.model) for b, s in zip(before, servos)]
        big = [abs(t) >= MIN_TURN_DEG for t in turns]
        seen = ", ".join(f"ID {s.servo_id} {t:+.1f} deg" for s, t in zip(servos, turns))
        if not any(big):
            raise ValueError(f"no servo turned by {MIN_TURN_DEG:g} deg or more ({seen}); turn the {axis} axis further")
        if all(abs(t) > STILL_DEG for t in turns):
            raise ValueError(f"both servos turned ({seen}); turn only the {axis} axis")
        if axis == "tilt" and not big[0]:
            raise ValueError(f"the pan servo turned, not the tilt one ({seen}); tilt the head up, pan held still")
        return (turns[0], None) if big[0] else (None, turns[1])

    return ask(question, check)


def pan_first(wire: SetupWire, axes: Axes, targets: Targets, say) -> Axes:
    """The servo turned left is the pan one: if it got the tilt ID, swap the two IDs."""
    if axes.pan.servo_id == targets.pan_id:
        return axes
    say(f"  the servo you turned left has ID {axes.pan.servo_id}: swapping IDs so that pan is "
        f"{targets.pan_id} and tilt {targets.tilt_id}")
    pan = wire.move(axes.pan, SPARE_ID, targets.baud_rate)
    tilt = wire.move(axes.tilt, targets.tilt_id, targets.baud_rate)
    pan = wire.move(pan, targets.pan_id, targets.baud_rate)
    return Axes(pan, tilt, axes.pan_direction, axes.tilt_direction)


__all__ = ["Axes", "FACTORY_ID", "Targets", "find_axes", "pan_first", "place_servos", "turned_deg"]
