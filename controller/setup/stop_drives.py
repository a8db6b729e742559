"""How a servo is driven slowly into a mechanical stop at a capped effort, and what shows the stall
(`find_limits.py` runs the search; one drive per protocol):

- X-series (2.0), `CurrentDrive`: current-based position mode (Operating Mode 5) with Goal Current,
  and Current Limit (EEPROM) first, at the cap; Profile Velocity at the search's speed. The stall:
  Present Velocity near 0 while Present Current is near the cap. Models without a current sensor
  (XL430) are refused.
- AX and MX on 1.0 firmware, `TorqueDrive`: no current-based mode; Max Torque (EEPROM) and Torque
  Limit (RAM) at the cap, a fraction of the servo's maximum torque (1023 = 100 %), Moving Speed at
  the search's speed, CW/CCW Angle Limit opened to the whole position range. The stall: Present
  Speed near 0, Present Position not changing from one reading to the next, while Present Load
  (the firmware's torque, in 1023ths of the maximum, sign-magnitude) is near the cap.

Each drive saves the servo's own registers it changes (`saved`), put back by the search.
"""
from __future__ import annotations

from dataclasses import dataclass

from pantilt.drivers.units import SPEED_CW_BIT, SPEED_MAGNITUDE_MASK
from pantilt.dynamixel.models import units_of

from ..errors import UsageError
from .ticks import scale_of

CURRENT_BASED_POSITION_MODE = 5
PROFILE_ACCELERATION = 10          # 214.577 rev/min^2 a unit: a gentle start against a stop
FULL_TORQUE_UNITS = 1023           # Torque Limit / Max Torque / Present Load of a 1.0 servo: 100 % (e-Manual)


@dataclass(frozen=True)
class Sample:
    ticks: int
    speed_dps: float
    effort: float                  # of the cap: 1.0 = pushing at the cap


def sign_magnitude(raw: int) -> int:
    """A 1.0 Present Speed / Present Load value, signed (bit 10 = clockwise = negative; the same
    layout on both registers, `drivers.units`)."""
    return -(raw & SPEED_MAGNITUDE_MASK) if raw & SPEED_CW_BIT else raw & SPEED_MAGNITUDE_MASK


class CurrentDrive:
    """X-series: current-based position mode (module docstring)."""

    saved = ("Operating Mode", "Current Limit", "Profile Velocity", "Profile Acceleration")

    def __init__(self, port, servo_id: int, model: str, search) -> None:
        units = units_of(model)
        if units.current_ma_per_unit is None:
            raise UsageError(f"{model} reports no current pantilt can use to feel a stop")
        self.port, self.sid, self.units, self.search = port, servo_id, units, search
        self.ma_per_unit = units.current_ma_per_unit
        self.cap_units = max(1, int(search.current_cap_ma / self.ma_per_unit))   # rounded down: never above
        self.peak_units = 0

    def cap_text(self) -> str:
        return f"at most {self.cap_units * self.ma_per_unit:.0f} mA"

    def peak_text(self) -> str:
        return f"peak current {self.peak_units * self.ma_per_unit:.0f} mA"

    def start(self) -> None:
        port, sid = self.port, self.sid
        port.write(sid, "Current Limit", self.cap_units)
        port.write(sid, "Operating Mode", CURRENT_BASED_POSITION_MODE)
        port.write(sid, "Profile Velocity", max(1, round(self.search.speed_dps / self.units.velocity_dps_per_unit)))
        port.write(sid, "Profile Acceleration", PROFILE_ACCELERATION)
        port.write(sid, "Goal Current", self.cap_units)
        port.write(sid, "Goal Position", port.read(sid, "Present Position"))
        port.write(sid, "Torque Enable", 1)

    def goal_ticks(self, start_ticks: int, towards: int) -> int:
        """A goal `max_travel_deg` away in the ticks' direction `towards` (+1 / -1)."""
        return start_ticks + towards * round(self.search.max_travel_deg * self.units.ticks_per_deg)

    def sample(self, last: Sample | None) -> Sample:
        port, sid = self.port, self.sid
        ticks = port.read(sid, "Present Position")
        speed_dps = port.read(sid, "Present Velocity") * self.units.velocity_dps_per_unit
        current = abs(port.read(sid, "Present Current"))
        self.peak_units = max(self.peak_units, current)
        return Sample(ticks, speed_dps, current / self.cap_units)

    def stalled(self, sample: Sample, last: Sample | None) -> bool:
        return abs(sample.speed_dps) < self.search.stall_velocity_dps and sample.effort >= self.search.stall_fraction


class TorqueDrive:
    """AX / MX on 1.0 firmware: a low Torque Limit (module docstring)."""

    saved = ("Max Torque", "Torque Limit", "Moving Speed", "CW Angle Limit", "CCW Angle Limit")

    def __init__(self, port, servo_id: int, model: str, search) -> None:
        self.port, self.sid, self.units, self.search = port, servo_id, units_of(model), search
        self.scale = scale_of(model)
        self.cap_units = max(1, int(search.torque_cap_percent / 100.0 * FULL_TORQUE_UNITS))   # never above
        self.peak_units = 0

    def cap_text(self) -> str:
        return f"at most {100.0 * self.cap_units / FULL_TORQUE_UNITS:.1f} % of its torque"

    def peak_text(self) -> str:
        return f"peak load {100.0 * self.peak_units / FULL_TORQUE_UNITS:.1f} % of its torque"

    def start(self) -> None:
        port, sid = self.port, self.sid
        port.write(sid, "Max Torque", self.cap_units)          # EEPROM (torque is off): the servo's own cap
        port.write(sid, "Torque Limit", self.cap_units)
        port.write(sid, "CW Angle Limit", self.scale.min_ticks)
        port.write(sid, "CCW Angle Limit", self.scale.max_ticks)
        port.write(sid, "Moving Speed", max(1, round(self.search.speed_dps / self.units.velocity_dps_per_unit)))
        port.write(sid, "Goal Position", port.read(sid, "Present Position"))
        port.write(sid, "Torque Enable", 1)
        # torque on sets Torque Limit back to Max Torque on some firmware: both are the cap anyway

    def goal_ticks(self, start_ticks: int, towards: int) -> int:
        """The end of the position range in the ticks' direction `towards` (no multi-turn on 1.0)."""
        return self.scale.max_ticks if towards > 0 else self.scale.min_ticks

    def sample(self, last: Sample | None) -> Sample:
        port, sid = self.port, self.sid
        ticks = port.read(sid, "Present Position")
        speed_dps = sign_magnitude(port.read(sid, "Present Speed")) * self.units.velocity_dps_per_unit
        load = abs(sign_magnitude(port.read(sid, "Present Load")))
        self.peak_units = max(self.peak_units, load)
        return Sample(ticks, speed_dps, load / self.cap_units)

    def stalled(self, sample: Sample, last: Sample | None) -> bool:
        return (last is not None and abs(sample.ticks - last.ticks) <= 1
                and abs(sample.speed_dps) < self.search.stall_velocity_dps
                and sample.effort >= self.search.stall_fraction)


def drive_for(port, servo_id: int, model: str, protocol: int, search) -> CurrentDrive | TorqueDrive:
    return (CurrentDrive if protocol == 2 else TorqueDrive)(port, servo_id, model, search)
