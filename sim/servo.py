"""One emulated X-series servo: its control table memory, access rules, motion and hardware errors.

Time is passed in (`now`, seconds of `time.monotonic`) by the bus, and motion is evaluated lazily
from a `Trajectory` started at `_t0`: reading Present Position at any moment gives the exact profile
value there, quantised to whole ticks like the encoder. Every public method takes the servo's lock,
so tests may poke a servo while the bus thread serves it (the identity registers the bus checks on
every request -- ID, Status Return Level, ... -- are mirrored in attributes read without it).

Internally positions are *shaft* ticks (the physical horn). The registers show
``Homing Offset + shaft`` (normal) or ``Homing Offset + 4096 - shaft`` (Drive Mode bit 0, reverse).

Behaviours the e-Manual leaves open, chosen here and configurable in `ServoSpec` where it matters:
- a Goal Position outside Min/Max Position Limit (position mode) is refused with `limit_error`
  (default 6, Data Limit Error; some reports say 4) and the servo does not move;
- a write must cover whole registers: a gap or an undefined address is Access Error (7), a write
  ending inside a register is Data Length Error (5);
- Torque Enable = 1 while a Shutdown error is latched answers Result Fail (1);
- after REBOOT the servo is silent for `boot_time_s`, then comes up with RAM defaults, EEPROM kept,
  Hardware Error Status cleared and (position mode) the position wrapped into one turn;
- Operating Modes 0 (current) and 16 (PWM) hold the horn still (no load model);
- Indirect Data n reads and writes the byte Indirect Address n points to; a write through it is
  applied to the whole target register (its other bytes unchanged) with the usual checks.
"""
from __future__ import annotations

import math
import struct
import threading
import time
from dataclasses import dataclass

from . import profile as prof
from .control_table import ControlTable, Register, load_control_table
from .protocol import ERR_ACCESS, ERR_DATA_LENGTH, ERR_DATA_LIMIT, ERR_DATA_RANGE, ERR_NONE, ERR_RESULT_FAIL

HARDWARE_ERROR_BITS = {"voltage": 0, "overheat": 2, "encoder": 3, "shock": 4, "overload": 5}
POSITION_MODES = (3, 4, 5)          # position, extended position, current-based position
VELOCITY_MODE = 1
GOAL_NAMES = ("Goal Position", "Goal Velocity", "Goal PWM", "Goal Current")
CLEAR_MULTI_TURN = bytes((0x01, 0x44, 0x58, 0x4C, 0x22))
BACKUP_KEY = b"CTRL"
EXTENDED_LIMIT_TICKS = 1_048_575
BAUD_VALUES = {9600: 0, 57600: 1, 115200: 2, 1_000_000: 3, 2_000_000: 4, 3_000_000: 5,
               4_000_000: 6, 4_500_000: 7}

# registers the bus asks about on every request, mirrored in plain attributes (read without the lock)
_MIRRORED = {"ID": "_id", "Secondary(Shadow) ID": "_sec_id", "Status Return Level": "_srl",
             "Return Delay Time": "_rdt", "Hardware Error Status": "_hes", "Protocol Type": "_proto",
             "Drive Mode": "_drive_mode", "Homing Offset": "_homing", "Moving Threshold": "_moving_thr",
             "Goal Position": "_goal", "Baud Rate": "_baud", "Torque Enable": "_torque",
             "Operating Mode": "_mode"}
_LIVE_NAMES = ("Present Position", "Position Trajectory", "Present Velocity", "Velocity Trajectory",
               "Moving", "Moving Status", "Realtime Tick")
_LIVE_START, _LIVE_END = 120, 148     # Realtime Tick .. Position Trajectory: computed on read


def _struct(size: int, signed: bool) -> struct.Struct:
    code = {1: "b", 2: "h", 4: "i"}[size]
    return struct.Struct("<" + (code if signed else code.upper()))


@dataclass(frozen=True)
class ServoSpec:
    """What to put on the emulated bus: an ID, a model, where the horn starts (ticks)."""

    servo_id: int
    model: str = "XM430-W350"
    position_ticks: int = 2048
    firmware: int | None = None        # None: the model's default Firmware Version
    boot_time_s: float = 0.05          # silence after REBOOT (uncertain on real servos)
    limit_error: int = ERR_DATA_LIMIT  # error number for a goal outside the position limits


class EmulatedServo:
    """A servo on the emulated bus. Thread-safe; see the module docstring for time handling."""

    # the _MIRRORED registers, kept in step by _sync_mirrors
    _id: int
    _sec_id: int
    _srl: int
    _rdt: int
    _hes: int
    _proto: int
    _drive_mode: int
    _homing: int
    _moving_thr: int
    _goal: int
    _baud: int
    _torque: int
    _mode: int

    def __init__(self, spec: ServoSpec, baud_rate: int = 1_000_000, clock=time.monotonic):
        if not 0 <= spec.servo_id <= 252:
            raise ValueError(f"servo ID must be 0..252, got {spec.servo_id}")
        self.spec = spec
        self.table: ControlTable = load_control_table(spec.model)
        self._clock = clock
        self._lock = threading.RLock()
        self._mem = bytearray(self.table.size)
        # name -> (address, struct to read (signed if the register is), struct to write, mask): the
        # emulator reads a dozen registers per request, so this is its hot path
        self._codec = {reg.name: (reg.address, _struct(reg.size, reg.signed), _struct(reg.size, False),
                                  (1 << (8 * reg.size)) - 1) for reg in self.table.registers}
        self._boot_defaults = {"ID": spec.servo_id, "Baud Rate": BAUD_VALUES.get(baud_rate, 3)}
        if spec.firmware is not None:
            self._boot_defaults["Firmware Version"] = spec.firmware
        # (address, struct, mask) of each of _LIVE_NAMES, None where the model lacks it
        self._live = [(self._codec[n][0], self._codec[n][2], self._codec[n][3]) if n in self._codec
                      else None for n in _LIVE_NAMES]
        self._sync_mirrors()
        for reg in self.table.registers:
            self._put(reg, self._boot_defaults.get(reg.name, reg.default))
        now = clock()
        self._traj = prof.hold(float(spec.position_ticks))
        self._t0 = now
        self._t_last = now
        self._wd_deadline: float | None = None
        self._wd_expired = False
        self._registered: list | None = None
        self._backup: bytes | None = None
        self._plugged = True
        self._boot_until = 0.0
        # Writes taken from the bus, (register name, value) in order, when a test sets it to []
        # (None: not kept; `write_register` bypasses the bus and is never logged).
        self.write_log: list[tuple[str, int]] | None = None
        self._put_name("Goal Position", round(self._reported(float(spec.position_ticks))))
        self._refresh(now)

    # ---------------------------------------------------------------- identity and test hooks
    @property
    def servo_id(self) -> int:
        return self._id

    @property
    def secondary_id(self) -> int:
        return self._sec_id

    @property
    def baud_value(self) -> int:
        """The Baud Rate register (1 = 57600, 3 = 1 Mbps, ...: see BAUD_VALUES)."""
        return self._baud

    @property
    def model_name(self) -> str:
        return self.table.model_name

    @property
    def model_number(self) -> int:
        return self.table.model_number

    def read_register(self, name: str) -> int:
        """Current value of register `name` (signed where the register is), as a READ would see it."""
        with self._lock:
            self._refresh(self._clock())
            return self._get_name(name)

    def write_register(self, name: str, value: int) -> None:
        """Set a register bypassing the access rules (tests); side effects apply as for a WRITE."""
        with self._lock:
            now = self._clock()
            self._advance(now)
            reg = self.table[name]
            if name == "Present Position":
                self._start(prof.hold(self._shaft(value)), now)
            elif name == "Hardware Error Status":
                self._put(reg, value)
            else:
                self._apply([(reg, int(value))], now)
            self._refresh(now)

    def move_horn_ticks(self, ticks: float) -> None:
        """Turn the horn by hand by `ticks` (shaft direction); the servo must have torque off."""
        with self._lock:
            now = self._clock()
            self._advance(now)
            if self._torque_on():
                raise RuntimeError(f"servo {self.servo_id}: torque is on, the horn cannot be turned")
            x, _, _ = self._state(now)
            self._start(prof.hold(x + ticks), now)

    def inject_hardware_error(self, kind: str, at: float | None = None) -> None:
        """Latch a hardware error (overload, overheat, voltage, encoder, shock) at monotonic `at`."""
        if kind not in HARDWARE_ERROR_BITS:
            raise ValueError(f"unknown hardware error {kind!r}; known: {', '.join(HARDWARE_ERROR_BITS)}")
        with self._lock:
            t = max(self._t_last, self._clock() if at is None else at)
            self._advance(t)
            bit = 1 << HARDWARE_ERROR_BITS[kind]
            self._put_name("Hardware Error Status", self._get_name("Hardware Error Status") | bit)
            # make the readings agree with the error (what `pantilt status` would show)
            if kind == "overheat" and "Temperature Limit" in self.table:
                self._put_name("Present Temperature", self._get_name("Temperature Limit") + 1)
            elif kind == "voltage" and "Min Voltage Limit" in self.table:
                self._put_name("Present Input Voltage", max(self._get_name("Min Voltage Limit") - 5, 0))
            if self._get_name("Shutdown") & bit:
                self._torque_off(t)

    def unplug(self) -> None:
        """The servo stops answering (and hearing) anything until `replug()`."""
        with self._lock:
            self._plugged = False

    def replug(self) -> None:
        with self._lock:
            self._plugged = True

    @property
    def plugged(self) -> bool:
        return self._plugged

    # ---------------------------------------------------------------- used by the bus
    def available(self, now: float) -> bool:
        """Plugged, booted and speaking Protocol 2.0."""
        return self._plugged and now >= self._boot_until and self._proto == 2

    def alert(self) -> int:
        """0x80 when a hardware error is latched, else 0 (OR it into every status error byte)."""
        return 0x80 if self._hes else 0

    def status_return_level(self) -> int:
        return self._srl

    def return_delay_s(self) -> float:
        return self._rdt * 2e-6

    def touch(self, now: float, heard_s: float | None = None) -> None:
        """An instruction for this servo arrived (by `heard_s`, if the bus knows it came earlier
        than `now`, the time it is handled): feed the Bus Watchdog."""
        with self._lock:
            self._advance(now if heard_s is None else min(now, heard_s))
            self._arm_watchdog(now)

    def watchdog_due_s(self) -> float | None:
        """Monotonic time the Bus Watchdog expires if nothing arrives (None: not running)."""
        with self._lock:
            return None if self._wd_expired else self._wd_deadline

    def heard_nothing_until(self, now: float) -> None:
        """The bus saw no instruction arrive until `now`: a watchdog due by then expires."""
        with self._lock:
            self._advance(now)

    def ping_params(self) -> bytes:
        with self._lock:
            return (self._get_name("Model Number").to_bytes(2, "little")
                    + bytes((self._get_name("Firmware Version"),)))

    def read(self, address: int, length: int, now: float) -> tuple[int, bytes]:
        """(error number, data) for READ `length` bytes at `address`."""
        with self._lock:
            if length <= 0:
                return ERR_DATA_LENGTH, b""
            if address + length > self.table.size:
                return ERR_ACCESS, b""
            indirect = self._indirect_targets(address, address + length)
            if (address < _LIVE_END and address + length > _LIVE_START) or any(
                    _LIVE_START <= t < _LIVE_END for t in indirect.values()):
                self._refresh(now)
            else:
                self._advance(now)
            data = bytearray(self._mem[address: address + length])
            for at, target in indirect.items():       # Indirect Data n reads the byte it points to
                data[at - address] = self._mem[target] if 0 <= target < self.table.size else 0
            return ERR_NONE, bytes(data)

    def _indirect_targets(self, start: int, end: int) -> dict[int, int]:
        """{address of an Indirect Data byte in [start, end): the address it points to}."""
        out = {}
        for bank_data, bank_addr in self.table.indirect_banks:
            lo, hi = max(start, bank_data), min(end, bank_data + 28)
            for at in range(lo, hi):
                k = at - bank_data
                out[at] = self._mem[bank_addr + 2 * k] | self._mem[bank_addr + 2 * k + 1] << 8
        return out

    def write(self, address: int, data: bytes, now: float) -> int:
        """WRITE `data` at `address` (all or nothing); returns the error number."""
        with self._lock:
            self._advance(now)
            error, items = self._check_write(address, data, now)
            if error == ERR_NONE:
                self._log_writes(items)
                self._apply(items, now)
            return error

    def reg_write(self, address: int, data: bytes, now: float) -> int:
        with self._lock:
            self._advance(now)
            error, items = self._check_write(address, data, now)
            if error == ERR_NONE:
                self._registered = items
                self._put_name("Registered Instruction", 1)
            return error

    def action(self, now: float) -> int:
        with self._lock:
            self._advance(now)
            if self._registered is None:
                return ERR_NONE
            items, self._registered = self._registered, None
            self._put_name("Registered Instruction", 0)
            self._log_writes(items)
            self._apply(items, now)
            return ERR_NONE

    def factory_reset(self, option: int, now: float) -> int:
        """Reset the control table (0xFF all, 0x01 all but ID, 0x02 all but ID and baud)."""
        with self._lock:
            if option not in (0xFF, 0x01, 0x02):
                return ERR_DATA_RANGE
            self._advance(now)
            keep = {"ID"} if option == 0x01 else {"ID", "Baud Rate"} if option == 0x02 else set()
            self._torque_off(now)
            x, _, _ = self._state(now)
            for reg in self.table.registers:
                if reg.name not in keep and not reg.read_only:
                    self._put(reg, reg.default)
            self._put_name("Goal Position", round(self._reported(x)))
            self._clear_volatile()
            return ERR_NONE

    def reboot(self, now: float) -> int:
        """REBOOT: silent for boot_time_s, RAM back to defaults, hardware errors cleared."""
        with self._lock:
            self._advance(now)
            self._torque_off(now)
            x, _, _ = self._state(now)
            if self._get_name("Operating Mode") == 3:
                rep = self._reported(x) % prof.TICKS_PER_REV
                x = self._shaft(rep)
            self._start(prof.hold(x), now)
            for reg in self.table.registers:
                if not reg.eeprom and not reg.read_only:
                    self._put(reg, reg.default)
            self._put_name("Hardware Error Status", 0)
            for name in ("Present Temperature", "Present Input Voltage"):   # the fault went away
                if name in self.table:
                    self._put_name(name, self.table[name].default)
            self._put_name("Goal Position", round(self._reported(x)))
            self._clear_volatile()
            self._boot_until = now + self.spec.boot_time_s
            return ERR_NONE

    def clear(self, params: bytes, now: float) -> int:
        """CLEAR multi-turn: bring Present Position back into one turn (Result Fail while moving)."""
        with self._lock:
            if bytes(params) != CLEAR_MULTI_TURN:
                return ERR_DATA_RANGE
            self._advance(now)
            x, v, running = self._state(now)
            if running or v != 0:
                return ERR_RESULT_FAIL
            rep = self._reported(x) % prof.TICKS_PER_REV
            self._start(prof.hold(self._shaft(rep)), now)
            self._put_name("Goal Position", int(rep))
            return ERR_NONE

    def control_table_backup(self, params: bytes, now: float) -> int:
        """CONTROL_TABLE_BACKUP: 01 'CTRL' stores the writable table, 02 'CTRL' restores it."""
        with self._lock:
            if len(params) != 5 or params[1:] != BACKUP_KEY or params[0] not in (1, 2):
                return ERR_DATA_RANGE
            if self._torque_on():
                return ERR_ACCESS
            if params[0] == 1:
                self._backup = bytes(self._mem)
                return ERR_NONE
            if self._backup is None:
                return ERR_RESULT_FAIL
            for reg in self.table.registers:
                if not reg.read_only:
                    self._mem[reg.address: reg.end] = self._backup[reg.address: reg.end]
            self._sync_mirrors()
            return ERR_NONE

    def apply_scheduled(self, kind: str, at: float) -> None:
        """A scheduled fault from `FaultConfig` (unplug or a hardware error kind) at monotonic `at`."""
        if kind == "unplug":
            self.unplug()
        elif kind == "replug":
            self.replug()
        else:
            self.inject_hardware_error(kind, at=at)

    # ---------------------------------------------------------------- register memory
    def _get(self, reg: Register) -> int:
        return self._get_name(reg.name)

    def _put(self, reg: Register, value: int) -> None:
        self._put_name(reg.name, value)

    def _get_name(self, name: str) -> int:
        address, getter, _, _ = self._codec[name]
        return getter.unpack_from(self._mem, address)[0]

    def _put_name(self, name: str, value: int) -> None:
        codec = self._codec.get(name)
        if codec is not None:
            address, _, putter, mask = codec
            putter.pack_into(self._mem, address, int(value) & mask)
            if name in _MIRRORED:
                setattr(self, _MIRRORED[name], self._get_name(name))

    def _sync_mirrors(self) -> None:
        """Refresh the attribute copies of `_MIRRORED` registers after a bulk memory change."""
        for name, attr in _MIRRORED.items():
            setattr(self, attr, self._get_name(name) if name in self._codec else
                    (255 if attr == "_sec_id" else 0))

    def _torque_on(self) -> bool:
        return self._torque == 1

    def _clear_volatile(self) -> None:
        self._wd_deadline, self._wd_expired = None, False
        self._registered = None
        self._put_name("Registered Instruction", 0)

    # ---------------------------------------------------------------- positions and motion
    def _reverse(self) -> bool:
        return bool(self._get_name("Drive Mode") & 0x01)

    def _reported(self, shaft_ticks: float) -> float:
        offset = self._get_name("Homing Offset")
        return offset + (prof.TICKS_PER_REV - shaft_ticks if self._reverse() else shaft_ticks)

    def _shaft(self, reported_ticks: float) -> float:
        rel = reported_ticks - self._get_name("Homing Offset")
        return prof.TICKS_PER_REV - rel if self._reverse() else float(rel)

    def _state(self, now: float) -> tuple[float, float, bool]:
        return self._traj.state(now - self._t0)

    def _start(self, traj: prof.Trajectory, now: float) -> None:
        self._traj, self._t0, self._t_last = traj, now, max(self._t_last, now)

    def _stop_at(self, t: float) -> None:
        x, _, _ = self._state(t)
        self._start(prof.hold(x), t)

    def _advance(self, now: float) -> None:
        """Apply time-triggered events up to `now` (the Bus Watchdog expiring)."""
        if self._wd_deadline is not None and not self._wd_expired and now >= self._wd_deadline:
            if self._torque_on():
                self._stop_at(self._wd_deadline)
                self._put_name("Goal Position", round(self._reported(self._state(self._wd_deadline)[0])))
            self._wd_expired = True
            self._wd_deadline = None
            self._put_name("Bus Watchdog", 0xFF)

    def _arm_watchdog(self, now: float) -> None:
        units = self._get_name("Bus Watchdog")
        if self._torque_on() and not self._wd_expired and 1 <= units <= 127:
            self._wd_deadline = now + units * 0.020
        elif not self._wd_expired:
            self._wd_deadline = None

    def _torque_off(self, t: float) -> None:
        self._stop_at(t)
        self._put_name("Torque Enable", 0)
        if not self._wd_expired:
            self._wd_deadline = None

    def _profile_limits(self) -> tuple[float, float, bool]:
        """(v_max ticks/s, a_max ticks/s^2, step) of the velocity-based profile."""
        pv, pa = self._get_name("Profile Velocity"), self._get_name("Profile Acceleration")
        vlim = self._get_name("Velocity Limit")
        step = pv == 0
        v_units = vlim if step else min(pv, vlim)
        a = pa * prof.PA_UNIT_TICKS_S2 if pa > 0 else math.inf
        return v_units * prof.PV_UNIT_TICKS_S, a, step

    def _go_to(self, goal_reported: int, now: float) -> None:
        x, v, _ = self._state(now)
        goal = self._shaft(goal_reported)
        time_based = bool(self._get_name("Drive Mode") & 0x04)
        pv, pa = self._get_name("Profile Velocity"), self._get_name("Profile Acceleration")
        if time_based and pv > 0:
            traj = prof.time_profile(x, goal, pv / 1000.0, pa / 1000.0)
        else:
            v_max, a_max, step = self._profile_limits()
            traj = prof.velocity_profile(x, v, goal, v_max, a_max)
            if step:
                traj.profile_type = prof.PROFILE_STEP
        self._start(traj, now)

    def _spin(self, goal_velocity_units: int, now: float) -> None:
        x, v, _ = self._state(now)
        sign = -1.0 if self._reverse() else 1.0
        pa = self._get_name("Profile Acceleration")
        a = pa * prof.PA_UNIT_TICKS_S2 if pa > 0 else math.inf
        self._start(prof.velocity_mode(x, v, sign * goal_velocity_units * prof.PV_UNIT_TICKS_S, a), now)

    def _refresh(self, now: float) -> None:
        """Write the live registers (position, velocity, moving, tick) for time `now`."""
        self._advance(now)
        x, v, running = self._traj.state(now - self._t0)
        reverse = self._drive_mode & 0x01
        pos = round(self._homing + (prof.TICKS_PER_REV - x if reverse else x))
        vel_units = round((-v if reverse else v) / prof.PV_UNIT_TICKS_S)
        moving = running or abs(vel_units) > self._moving_thr
        status = (self._traj.profile_type << 4) | (0x02 if running else 0)
        if not running and abs(self._goal - pos) <= 1:
            status |= 0x01
        mem = self._mem
        values = (pos, pos, vel_units, vel_units, 1 if moving else 0, status, int(now * 1000) % 32768)
        for codec, value in zip(self._live, values):
            if codec is not None:             # live registers are never mirrored: pack directly
                codec[1].pack_into(mem, codec[0], value & codec[2])

    # ---------------------------------------------------------------- write rules
    def _log_writes(self, items: list) -> None:
        if self.write_log is not None:
            self.write_log.extend((reg.name, value) for reg, value in items)

    def _check_write(self, address: int, data: bytes, now: float) -> tuple[int, list]:
        end = address + len(data)
        if not data:
            return ERR_DATA_LENGTH, []
        if address < 0 or end > self.table.size:
            return ERR_ACCESS, []
        items, a, owner, codec = [], address, self.table.owner, self._codec
        while a < end:
            reg = owner[a]
            if reg is None:
                return ERR_ACCESS, []
            if reg.address != a or reg.end > end:
                return ERR_DATA_LENGTH, []
            items.append((reg, codec[reg.name][1].unpack_from(data, a - address)[0]))
            a = reg.end
        resolved = self._resolve_indirect(items, address, data)
        if resolved is None:
            return ERR_ACCESS, []
        items = resolved
        torque_on = self._torque_on()
        for reg, _ in items:
            if reg.read_only or (reg.eeprom and torque_on):
                return ERR_ACCESS, []
        for reg, value in items:
            error = self._check_value(reg, value, items)
            if error:
                return error, []
        return ERR_NONE, items

    def _resolve_indirect(self, items: list, address: int, data: bytes) -> list | None:
        """Replace writes to Indirect Data bytes by writes to the registers they point to.

        The bytes land on their targets and each touched target register is then written (and
        checked) as a whole with its other bytes unchanged. None: a target is undefined or indirect.
        """
        indirect = self._indirect_targets(address, address + len(data))
        if not indirect:
            return items
        overlay = {target: data[at - address] for at, target in indirect.items()}
        direct = [(reg, value) for reg, value in items if reg.address not in indirect]
        touched = {}
        for target in overlay:
            reg = self.table.owner[target] if 0 <= target < self.table.size else None
            if reg is None or reg.name.startswith("Indirect Data"):
                return None
            touched[reg.name] = reg
        for reg in touched.values():
            raw = bytearray(self._mem[reg.address: reg.end])
            for target, byte in overlay.items():
                if reg.address <= target < reg.end:
                    raw[target - reg.address] = byte
            direct.append((reg, int.from_bytes(raw, "little", signed=reg.signed)))
        return sorted(direct, key=lambda item: item[0].address)

    def _check_value(self, reg: Register, value: int, items: list) -> int:
        name = reg.name
        bounds = self.table.bounds[name]
        if bounds is not None and not bounds[0] <= value <= bounds[1]:
            return ERR_DATA_RANGE
        if name in GOAL_NAMES and self._wd_expired:
            return ERR_DATA_RANGE
        if name == "Bus Watchdog" and self._wd_expired and value != 0:
            return ERR_DATA_RANGE
        if name == "Operating Mode" and value not in self.table.operating_modes:
            return ERR_DATA_RANGE
        if name == "Drive Mode" and value & ~0x0D:
            return ERR_DATA_RANGE
        if name == "Torque Enable" and value == 1 and (
                self._get_name("Hardware Error Status") & self._get_name("Shutdown")):
            return ERR_RESULT_FAIL
        mode = self._mode
        if name == "Goal Position":
            if mode == 3:
                lo, hi = self._get_name("Min Position Limit"), self._get_name("Max Position Limit")
                if not lo <= value <= hi:
                    return self.spec.limit_error
            elif not -EXTENDED_LIMIT_TICKS <= value <= EXTENDED_LIMIT_TICKS:
                return ERR_DATA_RANGE
        if name == "Goal Velocity" and abs(value) > self._get_name("Velocity Limit"):
            return self.spec.limit_error
        if name == "Goal PWM" and abs(value) > self._get_name("PWM Limit"):
            return self.spec.limit_error
        if name == "Goal Current" and "Current Limit" in self.table and \
                abs(value) > self._get_name("Current Limit"):
            return self.spec.limit_error
        return ERR_NONE

    def _apply(self, items: list, now: float) -> None:
        """Store validated (register, value) pairs in address order, with their side effects."""
        for reg, value in items:
            name = reg.name
            was_on = self._torque_on()
            self._put(reg, value)
            mode = self._mode
            if name == "Torque Enable":
                if value == 1 and not was_on:
                    self._torque_on_now(now)
                elif value == 0 and was_on:
                    self._torque_off(now)
            elif name == "Goal Position" and mode in POSITION_MODES:
                if not was_on and self._get_name("Drive Mode") & 0x08:
                    self._put_name("Torque Enable", 1)
                    self._arm_watchdog(now)
                if self._torque_on():
                    self._go_to(value, now)
            elif name == "Goal Velocity" and mode == VELOCITY_MODE and self._torque_on():
                self._spin(value, now)
            elif name == "Operating Mode":
                self._put_name("Profile Velocity", 0)
                self._put_name("Profile Acceleration", 0)
            elif name == "Bus Watchdog":
                if value == 0:
                    self._wd_expired, self._wd_deadline = False, None
                else:
                    self._arm_watchdog(now)

    def _torque_on_now(self, now: float) -> None:
        x, _, _ = self._state(now)
        self._start(prof.hold(x), now)
        mode = self._get_name("Operating Mode")
        if mode in POSITION_MODES:
            self._put_name("Goal Position", round(self._reported(x)))
        elif mode == VELOCITY_MODE:
            self._spin(self._get_name("Goal Velocity"), now)
        self._arm_watchdog(now)
