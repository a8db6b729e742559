"""An emulated head as it comes out of the box: every servo at the factory ID and baud rate, so
several of them collide on one bus (`collide.py`). X-series: ID 1 at 57600 baud; AX-12A/18A: ID 1
at 1 Mbps (Baud Rate 1); MX on 1.0 firmware: ID 1 at 57600 (Baud Rate 34) (e-Manual; each model's
table default, `control_table1`).

    bus = SimBus(specs, baud_rate=FACTORY_BAUD_RATE)   # or a VirtualBus
    factory_new(bus)                                    # before it serves
    collide(bus, 3)                                     # or: all at ID 3, their baud rates kept

The servos keep their place on the bus (the order they were given in), which is how the "hand"
(`hand.py`) names them: the first is the pan servo of the configuration, the second the tilt one.
"""
from __future__ import annotations

from typing import Any

from .collide import CollidingDispatcher
from .servo import BAUD_VALUES

FACTORY_ID = 1
FACTORY_BAUD_RATE = 57600      # X-series (and MX on 1.0); AX-12A/18A ship at 1 Mbps


def factory_baud_value(servo: Any) -> int:
    """The Baud Rate register value `servo`'s model ships with."""
    if servo.rules.protocol == 2:
        return BAUD_VALUES[FACTORY_BAUD_RATE]
    return servo.table["Baud Rate"].default       # the 1.0 model's own (AX 1, MX 34)


def factory_new(bus: Any) -> Any:
    """Set every servo of `bus` (a SimBus or VirtualBus) to the factory ID and baud rate (its EEPROM,
    as shipped) and let their replies collide; `bus` itself."""
    for servo in bus.servos:
        servo.write_register("ID", FACTORY_ID)
        servo.write_register("Baud Rate", factory_baud_value(servo))
    install_colliding_dispatcher(bus)
    return bus


def collide(bus: Any, servo_id: int) -> Any:
    """Every servo of `bus` answers as `servo_id` (two servos set up alike elsewhere), each at the
    baud rate it has; their replies collide. `bus` itself."""
    for servo in bus.servos:
        servo.write_register("ID", servo_id)
    install_colliding_dispatcher(bus)
    return bus


def install_colliding_dispatcher(bus: Any) -> None:
    """The hook into the buses (`wire.ServoLine.dispatcher`; SimBus keeps its own reference)."""
    dispatcher = CollidingDispatcher(bus.servos, bus.protocol)
    bus._line.dispatcher = dispatcher
    if hasattr(bus, "_dispatcher"):
        bus._dispatcher = dispatcher
