"""`scan`: which servos answer on a bus (broadcast PING: ID, model number, firmware)."""
from __future__ import annotations

from dataclasses import dataclass

from .control_table import model_name_of_number
from .servo_bus import ServoBus
from .transport import open_port
from .x_series import BAUD_RATES

FACTORY_BAUD_RATE = 57600     # X-series Baud Rate (8) default value 1


@dataclass(frozen=True)
class FoundServo:
    servo_id: int
    model_number: int
    model_name: str | None     # None when the SDK's model list does not know the number
    firmware: int


def scan(port: str, baud_rate: int) -> list[FoundServo]:
    """Broadcast-PING the device `port` at `baud_rate` (takes about 0.8 s: the SDK waits out the
    whole window). PortError if the port cannot be opened. (The port `sim` is the controller's to
    resolve: `pantilt.controller.runtime.sim_factory.device_for`.)
    """
    transport = open_port(port, baud_rate)
    try:
        with transport.patience():
            found = ServoBus(transport).broadcast_ping()
    finally:
        transport.close()
    return [FoundServo(servo_id, number, model_name_of_number(number), firmware)
            for servo_id, (number, firmware) in sorted(found.items())]


def untried_baud_rates(tried: int) -> list[int]:
    """The bit rates a servo could be set to, other than `tried`: the factory default first, then
    the fastest first (a bus set up for a control loop runs at 1 Mbps or more)."""
    rest = sorted((b for b in BAUD_RATES if b not in (tried, FACTORY_BAUD_RATE)), reverse=True)
    return ([FACTORY_BAUD_RATE] if tried != FACTORY_BAUD_RATE else []) + rest


def untried_baud_hint(tried: int) -> str:
    """'try --baud ...' naming the other rates, for a scan at `tried` that found nothing."""
    rates = [f"{b} (the factory default)" if b == FACTORY_BAUD_RATE else str(b) for b in untried_baud_rates(tried)]
    return f"try --baud {rates[0]}, or {', '.join(rates[1:])}"
