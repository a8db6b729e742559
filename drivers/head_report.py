"""What one joint's servo says about itself, per protocol: its status for `pantilt status`
(`status_of_2` / `status_of_1`) and why it does not follow its goals (`lag_cause_2` /
`lag_cause_1`, read after a following error). Reads only; nothing is written."""
from __future__ import annotations

from typing import Any, Callable

from .control_table import model_name_of_number
from .errors import PortError, ServoError, ServoTimeoutError
from .head_joint import Joint
from .readings import ServoStatus
from .servo_bus import FaultCounters, ServoBus
from .status_errors import error_names, hardware_error_names
from .units import temperature_degc, voltage_v
from .wire_rules import HARDWARE_BITS_1
from .x_series import WATCHDOG_UNIT_MS

SETUP_RETRIES = 5                  # re-sends of a status transaction (idempotent, no tick budget)
WATCHDOG_EXPIRED = 0xFF            # Bus Watchdog (98) reads -1 once it expired (e-Manual)
OPERATING_MODES = {0: "current", 1: "velocity", 3: "position", 4: "extended position",
                   5: "current-based position", 16: "PWM"}


def watchdog_state(value: int) -> str:
    """Bus Watchdog register -> "off", "expired" or the armed time ("100 ms")."""
    if value == WATCHDOG_EXPIRED:
        return "expired"
    return f"{value * WATCHDOG_UNIT_MS} ms" if value else "off"


def _identify(bus: ServoBus, joint: Joint, counters: FaultCounters) -> tuple[ServoStatus | None, dict[str, Any]]:
    """PING, then its firmware: (the status of a servo that does not answer, else None; what every
    status says: model number, reported model, counters, firmware)."""
    c = joint.config
    try:
        number = bus.ping(joint.id, retries=SETUP_RETRIES)
    except ServoTimeoutError:
        return ServoStatus(c.name, joint.id, c.model, answering=False, counters=counters.as_dict()), {}
    reported = model_name_of_number(number, bus.protocol)
    firmware = _reader(bus, joint)("Firmware Version")["Firmware Version"]
    return None, dict(model_number=number, reported_model=reported, counters=counters.as_dict(), firmware=firmware)


def _reader(bus: ServoBus, joint: Joint) -> Callable[..., dict[str, int]]:
    """`read(*names)`: one block read of those registers of the joint's servo (retried, alerts taken)."""
    return lambda *names: bus.read_block(joint.id, joint.regs.block(*names), retries=SETUP_RETRIES, alert_ok=True)[0]


def _only_shared(joint: Joint, info: dict[str, Any]) -> ServoStatus:
    """The status of a servo that answers as another model: only what every control table shares."""
    c = joint.config
    return ServoStatus(c.name, joint.id, c.model, True, **info)


def _limits_deg(joint: Joint, limits: dict[str, int]) -> tuple[float, float]:
    low, high = sorted(joint.units.ticks_to_deg(ticks) for ticks in limits.values())
    return round(low, 2), round(high, 2)


def status_of_2(bus: ServoBus, joint: Joint, counters: FaultCounters) -> ServoStatus:
    sid, c = joint.id, joint.config
    silent, info = _identify(bus, joint, counters)
    if silent is not None:
        return silent
    read = _reader(bus, joint)
    state = read("Torque Enable", "Hardware Error Status")
    if info["reported_model"] != c.model:
        return _only_shared(joint, info)
    live = read("Present Velocity", "Present Position", "Present Input Voltage", "Present Temperature")
    bits = state["Hardware Error Status"]
    mode = read("Operating Mode")["Operating Mode"]
    watchdog = read("Bus Watchdog")["Bus Watchdog"]
    limits = read("Max Position Limit", "Min Position Limit")
    return ServoStatus(
        c.name, sid, c.model, True,
        torque_on=bool(state["Torque Enable"]),
        angle_deg=joint.units.ticks_to_deg(live["Present Position"]),
        velocity_dps=joint.units.velocity_to_dps(live["Present Velocity"]),
        temperature_c=temperature_degc(live["Present Temperature"]),
        voltage_v=voltage_v(live["Present Input Voltage"]),
        hardware_error_bits=bits, hardware_errors=hardware_error_names(bits),
        operating_mode=OPERATING_MODES.get(mode, str(mode)), watchdog=watchdog_state(watchdog),
        position_limits_deg=_limits_deg(joint, {n: limits[n] for n in ("Min Position Limit", "Max Position Limit")}),
        **info)


def status_of_1(bus: ServoBus, joint: Joint, counters: FaultCounters) -> ServoStatus:
    sid, c = joint.id, joint.config
    silent, info = _identify(bus, joint, counters)
    if silent is not None:
        return silent
    read = _reader(bus, joint)
    if info["reported_model"] != c.model:
        return _only_shared(joint, info)
    limits = read("CW Angle Limit", "CCW Angle Limit")
    torque = read("Torque Enable")["Torque Enable"]
    live = read("Present Position", "Present Speed", "Present Load", "Present Voltage", "Present Temperature")
    bits = bus.last_error.get(sid, 0) & HARDWARE_BITS_1
    wheel = limits["CW Angle Limit"] == 0 and limits["CCW Angle Limit"] == 0
    return ServoStatus(
        c.name, sid, c.model, True, torque_on=bool(torque),
        angle_deg=joint.units.ticks_to_deg(live["Present Position"]),
        velocity_dps=joint.units.speed_to_dps(live["Present Speed"]),
        temperature_c=temperature_degc(live["Present Temperature"]),
        voltage_v=voltage_v(live["Present Voltage"]),
        hardware_error_bits=bits, hardware_errors=error_names(bits),
        operating_mode="wheel" if wheel else "joint", watchdog="none",
        position_limits_deg=_limits_deg(joint, {n: limits[n] for n in ("CW Angle Limit", "CCW Angle Limit")}),
        **info)


def lag_cause_2(bus: ServoBus, joint: Joint, watchdog_ms: int) -> str:
    """Its Bus Watchdog expired, a hardware error, torque off, or else an obstruction or overload."""
    sid = joint.id
    try:
        read = lambda name: bus.read(sid, joint.regs[name], retries=SETUP_RETRIES, alert_ok=True)
        watchdog, bits, torque = read("Bus Watchdog"), read("Hardware Error Status"), read("Torque Enable")
    except (ServoError, PortError) as err:
        return f"unknown (it did not answer the check: {err})"
    if watchdog == WATCHDOG_EXPIRED:
        return (f"its Bus Watchdog expired (it heard nothing for {watchdog_ms} ms: a stalled bus or "
                f"controller) and it refuses goals until the watchdog is cleared")
    if bits:
        return f"a hardware error ({', '.join(hardware_error_names(bits))}); run `pantilt reboot {sid}`"
    if torque != 1:
        return "its torque is off (switched off by something other than this controller)"
    return ("an obstruction or overload (the joint is blocked or its load too heavy), or its Velocity "
            "Limit is below the planned speed")


def lag_cause_1(bus: ServoBus, joint: Joint, watchdog_ms: int) -> str:
    """A hardware condition, torque off, or else an obstruction, overload or low supply."""
    sid = joint.id
    try:
        torque = bus.read(sid, joint.regs["Torque Enable"], retries=SETUP_RETRIES, alert_ok=True)
    except ServoError as err:
        return f"unknown (it did not answer the check: {err})"
    bits = bus.last_error.get(sid, 0) & HARDWARE_BITS_1
    if bits:
        return f"a hardware error ({', '.join(error_names(bits))}); fix it, then power-cycle the servo"
    if torque != 1:
        return "its torque is off (switched off by something other than this controller)"
    return ("an obstruction or overload (the joint is blocked or its load too heavy), or its Torque Limit "
            "or supply voltage is too low for the planned speed")
