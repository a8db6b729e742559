"""What `Head.status()` and `pantilt status` report: each joint's servo as read (reads only), the
problems that make the status not ok, and the notes that the next move or `torque on` clears."""
from __future__ import annotations

from dataclasses import dataclass

from pantilt.drivers.units import model_units

from ..settings.model import HeadConfig


@dataclass(frozen=True)
class Status:
    """The head's servos as read now. `servos` are `pantilt.drivers.head_bus.ServoStatus`
    (angle_deg, velocity_dps, temperature_c, voltage_v, torque_on, hardware_errors, watchdog,
    position_limits_deg, counters, ...), in joint order; `joints` has them by joint name."""

    port: str                        # as configured: "sim" or a path
    device: str | None               # the device opened (the embedded emulator's pty on `sim`)
    baud_rate: int
    servos: tuple                    # ServoStatus, pan then tilt
    problems: tuple[str, ...] = ()   # why it is not ok: a servo silent, a wrong model, a hardware error
    notes: tuple[str, ...] = ()      # an expired watchdog, position limits that differ from the configuration

    @property
    def joints(self) -> dict:
        return {servo.joint: servo for servo in self.servos}

    @property
    def ok(self) -> bool:
        """Both servos answer as configured and report no hardware error."""
        return not self.problems


def read_status(head: HeadConfig, bus) -> Status:
    """The `Status` of an opened `HeadBus` (reads only; changes nothing)."""
    servos = tuple(bus.status())
    return Status(port=head.bus.port, device=bus.port_path, baud_rate=head.bus.baud_rate, servos=servos,
                  problems=tuple(p for p in map(problem_of, servos) if p),
                  notes=tuple(n for n in (note_of(s, head) for s in servos) if n))


def problem_of(s) -> str | None:
    if not s.answering:
        return f"servo {s.servo_id} ({s.joint}) does not answer"
    if not s.model_ok:
        return (f"servo {s.servo_id} ({s.joint}) is {s.reported_model or f'model number {s.model_number}'}, "
                f"configured as {s.model}")
    if s.hardware_error_bits:
        return (f"servo {s.servo_id} ({s.joint}) hardware error: {', '.join(s.hardware_errors)}; "
                f"run `pantilt reboot {s.servo_id}`")
    return None


def note_of(s, head: HeadConfig) -> str | None:
    if not s.answering or not s.model_ok:
        return None
    if s.watchdog == "expired":
        return (f"servo {s.servo_id} ({s.joint}): its Bus Watchdog expired (a controller stopped streaming "
                f"to it); it refuses goals until cleared, which the next move or `pantilt torque on` does")
    joint = head.pan if s.joint == "pan" else head.tilt
    low, high = s.position_limits_deg
    tick_deg = 1.0 / model_units(joint.model).ticks_per_deg     # an AX tick is 0.29 deg
    if abs(low - joint.min_deg) > max(0.1, tick_deg) or abs(high - joint.max_deg) > max(0.1, tick_deg):
        return (f"servo {s.servo_id} ({s.joint}): its position limits {low:g}..{high:g} deg differ from the "
                f"configured {joint.min_deg:g}..{joint.max_deg:g} deg; the next move writes them")
    return None
