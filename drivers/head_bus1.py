"""`HeadBus1`: a pan-tilt head of Protocol 1.0 servos (AX-12A, AX-18A, MX-28/64/106 on 1.0 firmware).

The same lifecycle and public interface as `head_bus.HeadBus` (survey, start, streaming, faults,
exit policy, status), which it extends; what differs on Protocol 1.0:

    start-up   EEPROM settings are Return Delay Time 0, Status Return Level 2 and CW/CCW Angle
               Limit = the configured joint limits; 1.0 servos accept EEPROM writes with torque on,
               so a holding joint keeps holding. A servo whose Lock (47) is 1 refuses EEPROM writes
               until power-off: when a setting differs, survey() refuses before anything is written.
               RAM: Moving Speed = the joint's max_velocity_dps (the servo's own cap: the planner's
               velocity limit holds even between ticks), MX Goal Acceleration 0 (no ramp of its own).
    per tick   write_goal_deg(pan, tilt): ONE SYNC_WRITE of Goal Position + Moving Speed (30..33) of
               both servos: each Moving Speed is the speed of this tick's step (|goal - last goal| /
               tick period, a little more, capped at max_velocity_dps), so the servo moves at the
               planned speed between goals instead of jumping at its top speed.
               read_present(): Present Position + Present Speed (36..39): one BULK_READ when both
               servos are MX, else one READ each (AX has no SYNC_READ and no BULK_READ).
    faults     as on 2.0 (retries within the tick, stale readings, a controlled stop after
               max_consecutive_failures); the hardware condition bits of the status error byte
               (overload, overheating, input voltage) raise ServoHardwareError. There is no Bus
               Watchdog: a controller that dies leaves each servo going to its last goal (inside
               the limits) and holding there.
    missing    REBOOT (UsageError: power-cycle), watchdog, operating modes.

Wire time of one tick for 2 servos at 1 Mbps (10 us a byte): SYNC_WRITE 4 bytes each = 8 + 2x5 =
18 bytes; AX: 2 x (READ 8 bytes + status 10 bytes) = 36 bytes, so 54 bytes = 0.54 ms plus two
Return Delay Times (0 after start-up) and, per READ, one adapter round trip; MX: BULK_READ 13 bytes
+ 2 x 10 = 33, so 51 bytes = 0.51 ms and one round trip (benchmarks/protocol1.py measures it).
"""
from __future__ import annotations

import logging
import math
from typing import Any

from .errors import ConfigError, LimitError, PortError, ServoError, ServoTimeoutError
from .head_bus import SETUP_RETRIES, HeadBus, ServoStatus, _Found, _Joint
from .protocol1_models import HARDWARE_BITS, error_names
from .servo_bus import ServoBus
from .servo_bus1 import ServoBus1
from .units import temperature_degc, voltage_v

log = logging.getLogger("pantilt")

STATUS_RETURN_ALL = 2            # Status Return Level: every instruction is answered
SPEED_MARGIN = 1.25              # a tick's Moving Speed is its step's speed times this (servo lag, rounding)
GOAL_AND_SPEED = ("Goal Position", "Moving Speed")   # contiguous: 30..33 on every 1.0 model


class HeadBus1(HeadBus):
    """The head's two Protocol 1.0 servos on one bus (see the module docstring)."""

    protocol = 1
    READ_REGISTERS = ("Present Position", "Present Speed")
    _servo_bus_class: type[ServoBus] = ServoBus1

    def __init__(self, head, *, embedded=None):
        super().__init__(head, embedded=embedded)
        self._goal_block = self._joints[0].regs.block(*GOAL_AND_SPEED)
        self._tick_period_s = 1.0 / head.motion.control_rate_hz
        self._prepared1: tuple[tuple[float, float], bytes] | None = None
        self._sent_goal_ticks: dict[int, int] = {}

    @property
    def servo_bus1(self) -> ServoBus1:
        bus = self.servo_bus
        assert isinstance(bus, ServoBus1)
        return bus

    # ------------------------------------------------------------------ start-up
    def _eeprom_settings(self, joint: _Joint) -> tuple[tuple[str, int], ...]:
        return (("Return Delay Time", 0),
                ("Status Return Level", STATUS_RETURN_ALL),
                ("CW Angle Limit", joint.units.min_limit_ticks),
                ("CCW Angle Limit", joint.units.max_limit_ticks))

    def _survey(self) -> dict[int, _Found]:
        found = super()._survey()
        bus = self.servo_bus1
        with self._opened().patience():
            for joint in self._joints:
                # Known before any write: a servo below level 2 answers no WRITE.
                bus.status_levels[joint.id] = found[joint.id].eeprom["Status Return Level"]
                changes = [name for name, value in self._eeprom_settings(joint)
                           if found[joint.id].eeprom[name] != value]
                if changes and bus.read(joint.id, joint.regs["Lock"], retries=SETUP_RETRIES) == 1:
                    raise ConfigError(
                        f"{bus.who(joint.id)}: its EEPROM is locked (Lock = 1) and {', '.join(changes)} differ from "
                        f"the configuration; nothing was changed on the head. Power-cycle the servo to unlock it",
                        self.head.source)
        return found

    def _configure(self, bus: ServoBus, joint: _Joint, found: _Found) -> None:
        regs, sid = joint.regs, joint.id
        write = lambda name, value: bus.write(sid, regs[name], value, retries=SETUP_RETRIES)
        changes = [(name, found.eeprom[name], value) for name, value in self._eeprom_settings(joint)
                   if found.eeprom[name] != value]
        if changes:   # no torque-off needed: 1.0 EEPROM is writable with torque on
            log.info("pantilt: %s: EEPROM settings differ from the configuration%s; writing %s", bus.who(sid),
                     self._source(), ", ".join(f"{name} {was} -> {value}" for name, was, value in changes))
            for name, _, value in changes:
                write(name, value)
                if name == "Status Return Level":
                    self.servo_bus1.status_levels[sid] = value
        write("Moving Speed", joint.units.moving_speed(joint.config.max_velocity_dps))
        if "Goal Acceleration" in regs:
            write("Goal Acceleration", 0)
        top_dps = math.degrees(regs_top_speed_rad_s(joint.config.model))
        if top_dps < joint.config.max_velocity_dps:
            log.warning("pantilt: warning: %s: a %s turns at most %.0f deg/s (no load, 12 V), below "
                        "max_velocity_dps %.0f%s: the joint will lag fast moves", bus.who(sid),
                        joint.config.model, top_dps, joint.config.max_velocity_dps, self._source())

    # ------------------------------------------------------------------ streaming
    def set_tick_period_s(self, period_s: float) -> None:
        """Goals come every `period_s`: the Moving Speed of each step is its distance over this."""
        self._tick_period_s = max(period_s, 1e-4)

    def write_goal_deg(self, pan_deg: float, tilt_deg: float) -> None:
        """One SYNC_WRITE of Goal Position + Moving Speed of both servos (LimitError outside the limits)."""
        prepared, self._prepared1 = self._prepared1, None
        self._last_goal_deg = (pan_deg, tilt_deg)
        packet = prepared[1] if prepared is not None and prepared[0] == (pan_deg, tilt_deg) else \
            self._goal_packet(pan_deg, tilt_deg)
        # The tick's read request goes out with the goals (one write): read_present() collects it.
        self.servo_bus1.send_goals_with_read(packet, self._block, self._ids)
        for joint, angle in zip(self._joints, (pan_deg, tilt_deg)):
            self._sent_goal_ticks[joint.id] = joint.units.goal_ticks(angle)

    def prepare_goal_deg(self, pan_deg: float, tilt_deg: float) -> None:
        try:
            self._prepared1 = ((pan_deg, tilt_deg), self._goal_packet(pan_deg, tilt_deg))
        except LimitError:
            self._prepared1 = None

    def _goal_packet(self, pan_deg: float, tilt_deg: float) -> bytes:
        goals = self._goal_ticks(pan_deg, tilt_deg)
        position, speed = self._goal_block.registers[0], self._goal_block.registers[1]
        data = {joint.id: position.to_bytes(goals[joint.id])
                + speed.to_bytes(self._step_speed(joint, goals[joint.id])) for joint in self._joints}
        return ServoBus1.sync_write_packet(self._goal_block.address, self._goal_block.length, data)

    def _step_speed(self, joint: _Joint, goal_ticks: int) -> int:
        """Moving Speed for this tick's step: its speed (with a margin), capped at max_velocity_dps;
        the cap itself for the first goal and while holding."""
        cap_dps = joint.config.max_velocity_dps
        last = self._sent_goal_ticks.get(joint.id)
        if last is None or last == goal_ticks:
            return joint.units.moving_speed(cap_dps)
        step_dps = abs(goal_ticks - last) / joint.units.model.ticks_per_deg / self._tick_period_s
        return joint.units.moving_speed(min(cap_dps, SPEED_MARGIN * step_dps))

    def _velocity_dps(self, joint: _Joint, data: dict) -> float:
        """Protocol 1.0 has Present Speed (sign-magnitude) where 2.0 has Present Velocity."""
        return joint.units.speed_to_dps(data["Present Speed"])

    def _arm_watchdog(self) -> None:
        """No Bus Watchdog on Protocol 1.0."""

    # ------------------------------------------------------------------ torque, exit, status
    def set_torque(self, on: bool) -> None:
        if on:
            self._survey()
        else:
            self.verify_servos()
        bus = self.servo_bus
        self._wrote = True
        with self._opened().patience():
            for joint in self._joints:
                if on:
                    self._hold_here(bus, joint)
                else:
                    bus.write(joint.id, joint.regs["Torque Enable"], 0, retries=SETUP_RETRIES, alert_ok=True)

    def apply_exit_policy(self) -> None:
        """Per joint `on_exit`: hold (torque stays on at the last goal) or torque_off."""
        if not self._wrote:
            return
        bus = self.servo_bus
        first: BaseException | None = None
        with self._opened().patience():
            for joint in self._joints:
                if joint.config.on_exit != "torque_off":
                    continue
                retries = 0 if joint.failed_ticks >= self.head.bus.max_consecutive_failures else SETUP_RETRIES
                try:
                    bus.write(joint.id, joint.regs["Torque Enable"], 0, retries=retries, alert_ok=True)
                except (ServoError, PortError) as err:
                    first = first or err
        if first is not None:
            raise first

    def lag_cause(self, servo_id: int) -> str:
        joint, bus = self._by_id[servo_id], self.servo_bus1
        try:
            torque = bus.read(servo_id, joint.regs["Torque Enable"], retries=SETUP_RETRIES, alert_ok=True)
        except ServoError as err:
            return f"unknown (it did not answer the check: {err})"
        bits = bus.last_error.get(servo_id, 0) & HARDWARE_BITS
        if bits:
            return f"a hardware error ({', '.join(error_names(bits))}); fix it, then power-cycle the servo"
        if torque != 1:
            return "its torque is off (switched off by something other than this controller)"
        return ("an obstruction or overload (the joint is blocked or its load too heavy), or its Torque Limit "
                "or supply voltage is too low for the planned speed")

    def _status_of(self, bus: ServoBus, joint: _Joint) -> ServoStatus:
        from .control_table import model_name_of_number

        regs, sid, c = joint.regs, joint.id, joint.config
        try:
            number = bus.ping(sid, retries=SETUP_RETRIES)
        except ServoTimeoutError:
            return ServoStatus(c.name, sid, c.model, answering=False, counters=self.counters[sid].as_dict())
        reported = model_name_of_number(number, self.protocol)
        info: dict[str, Any] = dict(model_number=number, reported_model=reported, counters=self.counters[sid].as_dict())
        read = lambda *names: bus.read_block(sid, regs.block(*names), retries=SETUP_RETRIES, alert_ok=True)[0]
        firmware = read("Firmware Version")["Firmware Version"]
        if reported != c.model:
            return ServoStatus(c.name, sid, c.model, True, firmware=firmware, **info)
        limits = read("CW Angle Limit", "CCW Angle Limit")
        torque = read("Torque Enable")["Torque Enable"]
        live = read("Present Position", "Present Speed", "Present Load", "Present Voltage", "Present Temperature")
        bits = self.servo_bus1.last_error.get(sid, 0) & HARDWARE_BITS
        wheel = limits["CW Angle Limit"] == 0 and limits["CCW Angle Limit"] == 0
        limits_deg = sorted(joint.units.ticks_to_deg(limits[name]) for name in ("CW Angle Limit", "CCW Angle Limit"))
        return ServoStatus(
            c.name, sid, c.model, True, firmware=firmware, torque_on=bool(torque),
            angle_deg=joint.units.ticks_to_deg(live["Present Position"]),
            velocity_dps=joint.units.speed_to_dps(live["Present Speed"]),
            temperature_c=temperature_degc(live["Present Temperature"]),
            voltage_v=voltage_v(live["Present Voltage"]),
            hardware_error_bits=bits, hardware_errors=error_names(bits),
            operating_mode="wheel" if wheel else "joint", watchdog="none",
            position_limits_deg=(round(limits_deg[0], 2), round(limits_deg[1], 2)), **info)

    def reboot(self, servo_id: int) -> None:
        """Refused: Protocol 1.0 has no REBOOT (UsageError with the power-cycle advice)."""
        self.servo_bus.reboot(servo_id)


def regs_top_speed_rad_s(model_name: str) -> float:
    """The no-load top speed of a Protocol 1.0 model at 12 V, rad/s (`protocol1_models`)."""
    from .control_table import load_model

    return load_model(model_name).unit_info["Top Speed"][0]

