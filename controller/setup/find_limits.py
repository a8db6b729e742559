"""`--find-limits`: each joint's range found by the servo itself, not by hand: a slow move at a
capped effort into each mechanical stop, the stall seen on the servo's readings, then the limit a
safety margin inside it.

How each protocol's servos are driven and what shows a stall is `stop_drives.py`'s: X-series in
current-based position mode at a capped current (Present Current and Present Velocity), AX / MX on
1.0 firmware at a capped Torque Limit (Present Load, Present Speed and Present Position). Pushing
into a stop, the horn stops while the effort rises to the cap: `stall_samples` readings in a row
that the drive calls stalled are the stop. Then the goal is put where the horn stands (it stops
pushing), and it goes back to the zero at the same speed and cap. On the way out, whatever
happened, torque goes off and the servo's own registers come back as they were.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

from ..errors import BusError, PantiltError, UsageError
from .measure import JointSetup, end_problem, find_range, with_limits
from .stop_drives import Sample, drive_for
from .ticks import scale_of, turned_deg
from .wire import SetupWire


@dataclass(frozen=True)
class StopSearch:
    """How the stops are looked for."""

    current_cap_ma: float = 300.0   # X-series: never above this (Goal Current and Current Limit)
    torque_cap_percent: float = 30.0   # 1.0: never above this share of the torque (Torque Limit, Max Torque)
    speed_dps: float = 15.0
    max_travel_deg: float = 350.0   # X-series: no stop within this far: refused
    sample_s: float = 0.02
    stall_samples: int = 5
    stall_velocity_dps: float = 1.0
    stall_fraction: float = 0.8
    return_timeout_s: float = 60.0


@dataclass(frozen=True)
class FoundRange:
    joint: JointSetup               # with its limits set
    stops_deg: tuple[float, float]  # (negative, positive) stall positions, joint degrees
    peak: str                       # the most effort read while searching, as text


def find_range_by_stops(wire: SetupWire, joint: JointSetup, margin_deg: float, search: StopSearch,
                        say: Callable[[str], None]) -> FoundRange:
    """The joint's stops and limits (module docstring). BusError naming the joint when no stop is found."""
    model = joint.servo.model or ""
    port, sid = wire.port_of(joint.servo), joint.servo.servo_id
    try:
        drive = drive_for(port, sid, model, joint.servo.protocol, search)
    except UsageError as err:
        raise UsageError(f"{joint.name}: {err}; find its range by hand (without --find-limits)") from None
    saved = {name: port.read(sid, name) for name in drive.saved}
    wire.torque_off(joint.servo)
    try:
        stops = _search(wire, joint, search, drive, say)
    except BaseException:
        try:
            _restore(wire, joint, saved)
        except PantiltError:
            pass                 # the first failure is the one to report
        raise
    _restore(wire, joint, saved)
    for sign, stop_deg in stops.items():
        problem = end_problem(joint, sign, stop_deg, margin_deg)
        if problem:
            raise UsageError(f"{joint.name}: the {'positive' if sign > 0 else 'negative'} stop: {problem}")
    say(f"  {joint.name}: stops at {stops[-1]:+.2f} and {stops[1]:+.2f} deg ({drive.peak_text()})")
    return FoundRange(with_limits(joint, stops[1], stops[-1], margin_deg), (stops[-1], stops[1]), drive.peak_text())


def _search(wire: SetupWire, joint: JointSetup, search: StopSearch, drive, say: Callable[[str], None]
            ) -> dict[int, float]:
    """Both stops, sign -> angle (deg), the servo set up for it first (module docstring)."""
    drive.start()
    stops = {}
    for sign in (1, -1):
        say(f"  {joint.name}: towards its {'positive' if sign > 0 else 'negative'} stop at "
            f"{search.speed_dps:g} deg/s, {drive.cap_text()} ...")
        stops[sign] = _push(wire, joint, sign, search, drive)
        _go_back(wire, joint, search)
    return stops


def _angle_deg(joint: JointSetup, ticks: int) -> float:
    return joint.direction * turned_deg(joint.zero_offset_ticks, ticks, joint.servo.model)


def _push(wire: SetupWire, joint: JointSetup, sign: int, search: StopSearch, drive) -> float:
    """Drive towards the `sign` end until it stalls; the stall's angle, deg (the goal then held there)."""
    port, sid = wire.port_of(joint.servo), joint.servo.servo_id
    start_ticks = port.read(sid, "Present Position")
    goal = drive.goal_ticks(start_ticks, sign * joint.direction)
    port.write(sid, "Goal Position", goal)
    still, last = 0, None
    while True:
        port.sleep(search.sample_s)
        sample: Sample = drive.sample(last)
        still = still + 1 if drive.stalled(sample, last) else 0
        last = sample
        if still >= search.stall_samples:
            port.write(sid, "Goal Position", sample.ticks)        # stop pushing
            # the stop lies within half a tick of the reading: take the side towards the zero
            return _angle_deg(joint, sample.ticks) - sign * 0.5 / scale_of(joint.servo.model).ticks_per_deg
        if abs(sample.ticks - goal) <= 1:
            side = "positive" if sign > 0 else "negative"
            raise BusError(f"{joint.name} (servo {sid}): no mechanical stop {side} of where it started "
                           f"(it reached tick {sample.ticks}"
                           + (", the end of its position range" if joint.servo.protocol == 1 else
                              f", {search.max_travel_deg:g} deg on") + "); find its range by hand")


def _go_back(wire: SetupWire, joint: JointSetup, search: StopSearch) -> None:
    """Back to the zero (the nearest tick of that turn), at the search's speed and cap."""
    port, sid = wire.port_of(joint.servo), joint.servo.servo_id
    ticks_per_deg = scale_of(joint.servo.model).ticks_per_deg
    ticks = port.read(sid, "Present Position")
    goal = ticks - round(_angle_deg(joint, ticks) * ticks_per_deg) * joint.direction
    port.write(sid, "Goal Position", goal)
    waited = 0.0
    while abs(port.read(sid, "Present Position") - goal) > ticks_per_deg:
        port.sleep(search.sample_s)
        waited += search.sample_s
        if waited > search.return_timeout_s:
            raise BusError(f"{joint.name} (servo {sid}): did not come back to its zero within "
                           f"{search.return_timeout_s:g} s")


def _restore(wire: SetupWire, joint: JointSetup, saved: dict[str, int]) -> None:
    """Torque off, then the servo's own settings back (EEPROM ones need torque off)."""
    port, sid = wire.port_of(joint.servo), joint.servo.servo_id
    port.torque_off(sid)
    for name, value in saved.items():
        port.write(sid, name, value)


def measure_ranges(wire: SetupWire, joints: tuple[JointSetup, ...], margin_deg: float,
                   search: StopSearch | None, ask, say: Callable[[str], None]) -> tuple[JointSetup, ...]:
    """Each joint's limits: by hand (`search` None: measure.find_range), or from its stops."""
    if search is None:
        return tuple(find_range(wire, joint, margin_deg, ask) for joint in joints)
    return tuple(find_range_by_stops(wire, joint, margin_deg, search, say).joint for joint in joints)
