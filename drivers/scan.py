"""`scan`: which servos answer on a bus (broadcast PING: ID, model number, firmware)."""
from __future__ import annotations

from dataclasses import dataclass

from ..controller.config import DEFAULT_HEAD, HeadConfig
from .control_table import model_name_of_number
from .servo_bus import ServoBus
from .transport import open_port


@dataclass(frozen=True)
class FoundServo:
    servo_id: int
    model_number: int
    model_name: str | None     # None when the SDK's model list does not know the number
    firmware: int


def scan(port: str, baud_rate: int, *, head: HeadConfig | None = None) -> list[FoundServo]:
    """Broadcast-PING `port` at `baud_rate` (takes about 0.8 s: the SDK waits out the whole window).

    `port` "sim" scans a freshly started embedded emulator holding the servos of `head`
    (default: the built-in default head). PortError if the port cannot be opened.
    """
    sim = None
    if port == "sim":
        from ..sim.embedded import start_embedded_bus

        sim = start_embedded_bus(head or DEFAULT_HEAD)
        port = sim.port_path
    try:
        transport = open_port(port, baud_rate)
        try:
            with transport.patience():
                found = ServoBus(transport).broadcast_ping()
        finally:
            transport.close()
    finally:
        if sim is not None:
            sim.close()
    return [FoundServo(servo_id, number, model_name_of_number(number), firmware)
            for servo_id, (number, firmware) in sorted(found.items())]
