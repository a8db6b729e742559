"""The emulated bus a `HeadConfig` with port "sim" runs on, inside the controller's own process."""
from __future__ import annotations

from pantilt.controller.settings.model import HeadConfig

from .bus import SimBus
from .faults import FaultConfig
from .servo import ServoSpec


def head_servo_specs(head: HeadConfig) -> list[ServoSpec]:
    """One ServoSpec per joint of `head`, the horn starting at the joint's zero (0 deg)."""
    return [ServoSpec(j.servo_id, j.model, position_ticks=j.zero_offset_ticks) for j in head.joints]


def start_embedded_bus(head: HeadConfig, faults: FaultConfig | None = None, *,
                       wire_timing: bool = False) -> SimBus:
    """A started SimBus with the servos of `head` at its baud rate; the caller must close() it."""
    return SimBus(head_servo_specs(head), faults=faults, wire_timing=wire_timing,
                  baud_rate=head.bus.baud_rate).start()
