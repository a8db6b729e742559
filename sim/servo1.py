"""One emulated Protocol 1.0 servo (AX-12A, AX-18A, MX-28/64/106 on 1.0 firmware).

Time is passed in (`now`, seconds of `time.monotonic`) by the bus; motion is evaluated lazily from
a `profile.Trajectory` like the 2.0 servo (`servo.py`), in this model's own ticks.

Rules (e-Manual Protocol 1.0 and the models' pages; where it is silent the choice is marked):
- Motion: a new Goal Position starts a move from the present position and velocity at Moving Speed
  (0.111 / 0.114 rpm per unit; 0 or above the model's no-load speed = that top speed). AX servos
  have no acceleration control (the velocity steps); MX ramps at Goal Acceleration (8.583 deg/s^2
  per unit, 0 = a step). A Moving Speed written during a move applies at once to its remainder.
  Compliance margin/slope and the PID gains are not modelled: a move ends exactly on its goal.
- A Goal Position outside CW..CCW Angle Limit sets the Angle Limit bit and the servo does not move
  (*uncertain*: firmware may clamp). CW = CCW = 0 (wheel mode) is not modelled: goals hold still.
- A value outside a register's range, a write that does not cover whole registers, or one to a
  read-only / undefined address sets the Range bit and changes nothing.
- EEPROM (0..23) is writable with torque on; Lock (47) = 1 makes every address except 24..35
  refuse writes (Range bit) until `power_cycle()`.
- Hardware conditions (overload, overheat, voltage) set their error bit in every status packet;
  when the Shutdown (18) bit of the condition is set, torque goes off and Torque Enable = 1 is
  ignored while it lasts. They last until `power_cycle()` (Protocol 1.0 has no REBOOT).
- Present Speed / Present Load are sign-magnitude: bit 10 set = clockwise (decreasing position).
"""
from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass

from . import profile as prof
from .control_table import ControlTable, Register
from .control_table1 import EEPROM_END, Model1, load_control_table
from .protocol1 import (
    ERRBIT_ANGLE,
    ERRBIT_INSTRUCTION,
    ERRBIT_OVERHEAT,
    ERRBIT_OVERLOAD,
    ERRBIT_RANGE,
    ERRBIT_VOLTAGE,
)

HARDWARE_ERROR_BITS = {"voltage": ERRBIT_VOLTAGE, "overheat": ERRBIT_OVERHEAT, "overload": ERRBIT_OVERLOAD}
GOAL_ACCEL_UNIT_DPS2 = 8.583
SIGN_BIT = 0x400                       # Present Speed / Present Load direction bit (CW)
UNLOCKED_WHILE_LOCKED = range(24, 36)  # Torque Enable .. Torque Limit stay writable with Lock = 1
_LIVE = ("Present Position", "Present Speed", "Moving", "Realtime Tick")


def baud_rate_of(value: int) -> float:
    """Baud Rate register -> bit rate: 2 Mbps / (value + 1) (e-Manual; MX 250..252 not modelled)."""
    return 2_000_000 / (value + 1)


def baud_value_of(rate: int) -> int:
    """The Baud Rate register value nearest to `rate` (1 = 1 Mbps, 34 = 57600, 207 = 9600)."""
    return max(0, min(254, round(2_000_000 / rate) - 1))


@dataclass(frozen=True)
class ServoSpec1:
    """What to put on an emulated Protocol 1.0 bus: an ID, a model, where the horn starts (ticks)."""

    servo_id: int
    model: str = "AX-12A"
    position_ticks: int | None = None     # None: the centre (512 AX, 2048 MX)
    firmware: int | None = None


class EmulatedServo1:
    """A Protocol 1.0 servo on the emulated bus. Thread-safe (one lock per servo)."""

    protocol = 1

    def __init__(self, spec: ServoSpec1, baud_rate: int = 1_000_000, clock=time.monotonic):
        if not 0 <= spec.servo_id <= 253:
            raise ValueError(f"servo ID must be 0..253, got {spec.servo_id}")
        self.spec = spec
        table, model = load_control_table(spec.model)
        self.table: ControlTable = table
        self.model: Model1 = model
        self._clock = clock
        self._lock = threading.RLock()
        self._mem = bytearray(table.size)
        self._plugged = True
        self._conditions = 0                  # hardware error bits that hold now
        self._registered: list | None = None
        self._boot_baud = baud_rate
        self.write_log: list[tuple[str, int]] | None = None
        self._power_on(float(model.max_ticks // 2 + 1 if spec.position_ticks is None else spec.position_ticks))

    def _power_on(self, position_ticks: float) -> None:
        """Defaults in RAM, EEPROM as it was (first power-on: the spec's defaults)."""
        now = self._clock()
        first = not any(self._mem)
        for reg in self.table.registers:
            if first or reg.address >= EEPROM_END:
                self._put(reg.name, reg.default)
        if first:
            self._put("ID", self.spec.servo_id)
            self._put("Baud Rate", baud_value_of(self._boot_baud))
            if self.spec.firmware is not None:
                self._put("Firmware Version", self.spec.firmware)
        self._traj, self._t0 = prof.hold(position_ticks), now
        self._put("Goal Position", round(position_ticks))
        self._put("Torque Limit", self._get("Max Torque"))
        self._conditions = 0
        self._registered = None
        self._refresh(now)

    # ---------------------------------------------------------------- identity and test hooks
    @property
    def servo_id(self) -> int:
        return self._get("ID")

    @property
    def secondary_id(self) -> int:
        return 255                           # Protocol 1.0 has no secondary ID

    @property
    def baud_rate_bps(self) -> float:
        return baud_rate_of(self._get("Baud Rate"))

    @property
    def model_name(self) -> str:
        return self.table.model_name

    @property
    def model_number(self) -> int:
        return self.table.model_number

    def read_register(self, name: str) -> int:
        with self._lock:
            self._refresh(self._clock())
            return self._get(name)

    def write_register(self, name: str, value: int) -> None:
        """Set a register bypassing the access rules (tests); a Present Position moves the horn."""
        with self._lock:
            now = self._clock()
            if name == "Present Position":
                self._traj, self._t0 = prof.hold(float(value)), now
            else:
                self._apply([(self.table[name], int(value))], now)
            self._refresh(now)

    def move_horn_ticks(self, ticks: float) -> None:
        """Turn the horn by hand; the servo must have torque off."""
        with self._lock:
            now = self._clock()
            if self._get("Torque Enable"):
                raise RuntimeError(f"servo {self.servo_id}: torque is on, the horn cannot be turned")
            x, _, _ = self._state(now)
            self._traj, self._t0 = prof.hold(x + ticks), now

    def inject_hardware_error(self, kind: str, at: float | None = None) -> None:
        """A hardware condition (overload, overheat, voltage) from monotonic `at` on."""
        if kind not in HARDWARE_ERROR_BITS:
            raise ValueError(f"unknown hardware error {kind!r} on Protocol 1.0; "
                             f"known: {', '.join(HARDWARE_ERROR_BITS)}")
        with self._lock:
            t = self._clock() if at is None else at
            bit = HARDWARE_ERROR_BITS[kind]
            self._conditions |= bit
            if kind == "overheat":
                self._put("Present Temperature", self._get("Temperature Limit") + 1)
            elif kind == "voltage":
                self._put("Present Voltage", max(self._get("Min Voltage Limit") - 5, 0))
            if self._get("Shutdown") & bit:
                self._torque_off(t)

    def power_cycle(self) -> None:
        """Power off and on: RAM defaults, hardware conditions and Lock cleared, EEPROM kept."""
        with self._lock:
            x, _, _ = self._state(self._clock())
            self._power_on(x)

    def unplug(self) -> None:
        with self._lock:
            self._plugged = False

    def replug(self) -> None:
        with self._lock:
            self._plugged = True

    @property
    def plugged(self) -> bool:
        return self._plugged

    def apply_scheduled(self, kind: str, at: float) -> None:
        if kind == "unplug":
            self.unplug()
        elif kind == "replug":
            self.replug()
        else:
            self.inject_hardware_error(kind, at=at)

    # ---------------------------------------------------------------- used by the bus
    def available(self, now: float) -> bool:
        return self._plugged

    def conditions(self) -> int:
        """Hardware error bits to OR into every status packet's error byte."""
        return self._conditions

    def status_return_level(self) -> int:
        return self._get("Status Return Level")

    def return_delay_s(self) -> float:
        return self._get("Return Delay Time") * 2e-6

    def touch(self, now: float, heard_s: float | None = None) -> None:
        """No Bus Watchdog on Protocol 1.0: nothing to feed."""

    def watchdog_due_s(self) -> float | None:
        return None

    def heard_nothing_until(self, now: float) -> None:
        pass

    def read(self, address: int, length: int, now: float) -> tuple[int, bytes]:
        """(error bits, data) of READ `length` bytes at `address`."""
        with self._lock:
            if length <= 0 or address + length > self.table.size:
                return ERRBIT_RANGE, b""
            self._refresh(now)
            return 0, bytes(self._mem[address: address + length])

    def write(self, address: int, data: bytes, now: float) -> int:
        """WRITE (all or nothing): the error bits."""
        with self._lock:
            error, items = self._check_write(address, data, now)
            if not error & ERRBIT_RANGE and items:
                self._log(items)
                self._apply(items, now)
            return error

    def reg_write(self, address: int, data: bytes, now: float) -> int:
        with self._lock:
            error, items = self._check_write(address, data, now)
            if not error & ERRBIT_RANGE and items:
                self._registered = items
                self._put("Registered", 1)
            return error

    def action(self, now: float) -> int:
        with self._lock:
            if self._registered is None:
                return ERRBIT_INSTRUCTION
            items, self._registered = self._registered, None
            self._put("Registered", 0)
            self._log(items)
            self._apply(items, now)
            return 0

    def factory_reset(self, now: float) -> int:
        """Every register to its factory value, ID 1 included (1.0 RESET has no options)."""
        with self._lock:
            self._torque_off(now)
            for reg in self.table.registers:
                self._put(reg.name, reg.default)
            self._put("ID", 1)
            x, _, _ = self._state(now)
            self._put("Goal Position", round(x))
            return 0

    # ---------------------------------------------------------------- memory
    def _get(self, name: str) -> int:
        reg = self.table[name]
        return int.from_bytes(self._mem[reg.address: reg.end], "little", signed=reg.signed)

    def _put(self, name: str, value: int) -> None:
        reg = self.table.by_name.get(name)
        if reg is not None:
            mask = (1 << (8 * reg.size)) - 1
            self._mem[reg.address: reg.end] = (int(value) & mask).to_bytes(reg.size, "little")

    def _log(self, items: list) -> None:
        if self.write_log is not None:
            self.write_log.extend((reg.name, value) for reg, value in items)

    # ---------------------------------------------------------------- write rules
    def _check_write(self, address: int, data: bytes, now: float) -> tuple[int, list]:
        end = address + len(data)
        if not data or end > self.table.size:
            return ERRBIT_RANGE, []
        locked = self._get("Lock") == 1
        items: list[tuple[Register, int]] = []
        a = address
        while a < end:
            reg = self.table.owner[a]
            if reg is None or reg.address != a or reg.end > end or reg.read_only:
                return ERRBIT_RANGE, []
            if locked and a not in UNLOCKED_WHILE_LOCKED:
                return ERRBIT_RANGE, []
            value = int.from_bytes(data[a - address: reg.end - address], "little", signed=reg.signed)
            bounds = self.table.bounds.get(reg.name)
            if bounds is not None and not bounds[0] <= value <= bounds[1]:
                return ERRBIT_RANGE, []
            items.append((reg, value))
            a = reg.end
        error = 0
        for reg, value in items:
            if reg.name == "Goal Position" and not self._within_angle_limits(value, items):
                error |= ERRBIT_ANGLE
        if error:
            items = [(reg, value) for reg, value in items if reg.name != "Goal Position"]
        return error, items

    def _within_angle_limits(self, goal: int, items: list) -> bool:
        given = {reg.name: value for reg, value in items}
        cw = given.get("CW Angle Limit", self._get("CW Angle Limit"))
        ccw = given.get("CCW Angle Limit", self._get("CCW Angle Limit"))
        return cw <= goal <= ccw

    def _apply(self, items: list, now: float) -> None:
        for reg, value in items:
            name = reg.name
            was_on = self._get("Torque Enable") == 1
            if name == "Torque Enable" and value == 1 and self._shutdown_latched():
                continue                      # a shutdown condition holds: torque stays off
            self._put(name, value)
            if name == "Torque Enable":
                if value == 1 and not was_on:
                    x, _, _ = self._state(now)
                    self._traj, self._t0 = prof.hold(x), now
                    self._put("Goal Position", round(x))
                elif value == 0 and was_on:
                    self._torque_off(now)
            elif name == "Goal Position" and self._get("Torque Enable") == 1:
                self._go_to(float(value), now)
            elif name in ("Moving Speed", "Goal Acceleration") and self._get("Torque Enable") == 1:
                x, _, running = self._state(now)
                if running:
                    self._go_to(float(self._get("Goal Position")), now)

    def _shutdown_latched(self) -> bool:
        return bool(self._conditions & self._get("Shutdown"))

    # ---------------------------------------------------------------- motion
    def _state(self, now: float) -> tuple[float, float, bool]:
        return self._traj.state(now - self._t0)

    def _ticks_per_s_per_rpm(self) -> float:
        return (self.model.max_ticks + (1 if self.model.range_deg == 360.0 else 0)) / self.model.range_deg * 6.0

    def _speed_ticks_s(self) -> float:
        """Moving Speed as ticks/s, capped by the model's top speed (0: the top speed)."""
        top_rpm = self.model.top_speed_rpm
        units = self._get("Moving Speed")
        rpm = top_rpm if units == 0 else min(units * self.model.speed_unit_rpm, top_rpm)
        return rpm * self._ticks_per_s_per_rpm()

    def _accel_ticks_s2(self) -> float:
        if not self.model.is_mx or self._get("Goal Acceleration") == 0:
            return math.inf
        deg_s2 = self._get("Goal Acceleration") * GOAL_ACCEL_UNIT_DPS2
        return deg_s2 * self._ticks_per_s_per_rpm() / 6.0

    def _go_to(self, goal: float, now: float) -> None:
        x, v, _ = self._state(now)
        self._traj = prof.velocity_profile(x, v, goal, self._speed_ticks_s(), self._accel_ticks_s2())
        self._t0 = now

    def _torque_off(self, t: float) -> None:
        x, _, _ = self._state(t)
        self._traj, self._t0 = prof.hold(x), t
        self._put("Torque Enable", 0)

    def _refresh(self, now: float) -> None:
        x, v, running = self._state(now)
        speed_units = round(abs(v) / (self.model.speed_unit_rpm * self._ticks_per_s_per_rpm()))
        speed = min(speed_units, 1023) | (SIGN_BIT if v < 0 and speed_units else 0)
        position = min(max(round(x), 0), self.model.max_ticks)
        for name, value in zip(_LIVE, (position, speed, 1 if running else 0, int(now * 1000) % 32768)):
            self._put(name, value)
