"""One port at one baud rate on one protocol for setting servos up (`pantilt setup`): PING, READ
and WRITE of a servo's registers by name, whatever its ID, before any head configuration exists.

    with SetupPort(device, 57600) as port:          # a device path, or a ByteLink (the emulator)
        port.torque_off(1)
        port.set_id(1, 2)                           # EEPROM: torque must be off; read back at ID 2
        port.set_baud_rate(2, 1_000_000)            # it answers at the new rate only: reopen there

Protocol 2.0 (X-series, ID 1 at 57600 out of the box) or, with `protocol=1`, Protocol 1.0 (AX-12A:
ID 1 at 1 Mbps; MX on 1.0 firmware: ID 1 at 57600). The registers come from the model registry
(`pantilt.dynamixel`): every X-series model has the setup's registers at the same addresses, and
so has every 1.0 model (their shared EEPROM and RAM tables). A servo that does not answer raises
ServoTimeoutError; several answering as one ID garble each other's replies: ServoCorruptError.
"""
from __future__ import annotations

from pantilt.dynamixel.protocol1_tables import baud_value_of_rate

from .errors import ServoError
from .registers import registers_for
from .servo_bus import ServoBus
from .transport import ByteLink, Transport, open_link, open_port
from .x_series import BAUD_RATES

RETRIES = 2          # re-sends of a transaction that timed out or came back corrupt
GENERIC_MODEL = {2: "XM430-W350",   # every X-series servo shares these registers' addresses
                 1: "AX-12A"}       # ... and every 1.0 model its EEPROM/RAM ones (protocol1_tables)
PROTOCOL1_IDS = range(0, 0xFE)      # 0..253: Protocol 1.0 has no broadcast PING


def baud_value(baud_rate: int, protocol: int = 2) -> int:
    """The Baud Rate register value of `baud_rate`: X-series 0..6 (e-Manual), 1.0 the divisor code
    of 2 Mbps / (value + 1) (1 = 1 Mbps, 34 = 57600)."""
    return BAUD_RATES.index(baud_rate) if protocol == 2 else baud_value_of_rate(baud_rate)


class SetupPort:
    """An open port at `baud_rate` on `protocol`; a context manager, `close()` idempotent."""

    def __init__(self, port: str | ByteLink, baud_rate: int, protocol: int = 2):
        self.baud_rate = baud_rate
        self.protocol = protocol
        self._transport: Transport = (open_port(port, baud_rate, protocol=protocol) if isinstance(port, str)
                                      else open_link(port, baud_rate, protocol=protocol))
        self._bus = ServoBus(self._transport)
        self.registers = registers_for(GENERIC_MODEL[protocol])

    def __enter__(self) -> "SetupPort":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        self._transport.close()

    def sleep(self, seconds: float) -> None:
        """Wait on the port's clock (virtual time on an emulator in virtual time)."""
        self._transport.sleep(seconds)

    def ping(self, servo_id: int, *, retries: int = RETRIES) -> int:
        """The model number of the servo at `servo_id` (ServoTimeoutError, ServoCorruptError)."""
        with self._transport.patience():
            return self._bus.ping(servo_id, retries=retries)

    def who_answers(self, garbled: list) -> dict[int, tuple[int, int]]:
        """Every servo answering here: id -> (model number, firmware). 2.0: one broadcast PING,
        `garbled` getting the bytes that framed no reply; 1.0: a PING each ID (one short timeout a
        silent one), `garbled` getting the IDs whose replies came back corrupt."""
        if self.protocol == 2:
            with self._transport.patience():
                return self._bus.broadcast_ping(garbled)
        ids: set[int] = set()
        found = self._bus.ping_each(PROTOCOL1_IDS, garbled=ids)
        garbled += sorted(ids)
        return found


    def garbled_ids(self, servo_ids: list[int]) -> list[int]:
        """The IDs of `servo_ids` whose PING reply comes back corrupt (one PING each, no re-send)."""
        ids: set[int] = set()
        self._bus.ping_each(servo_ids, garbled=ids)
        return sorted(ids)

    def read(self, servo_id: int, name: str) -> int:
        with self._transport.patience():
            return self._bus.read(servo_id, self.registers[name], retries=RETRIES, alert_ok=True)

    def write(self, servo_id: int, name: str, value: int) -> None:
        with self._transport.patience():
            self._bus.write(servo_id, self.registers[name], value, retries=RETRIES, alert_ok=True)

    def torque_off(self, servo_id: int) -> None:
        self.write(servo_id, "Torque Enable", 0)

    def set_id(self, servo_id: int, new_id: int) -> None:
        """Write ID (EEPROM; torque off) and read it back from the servo at `new_id`."""
        self.write(servo_id, "ID", new_id)
        got = self.read(new_id, "ID")
        if got != new_id:
            raise ServoError(f"servo {new_id}: ID reads back as {got} after writing {new_id}", new_id)

    def set_baud_rate(self, servo_id: int, baud_rate: int) -> None:
        """Write Baud Rate (EEPROM; torque off). The servo answers at `baud_rate` from its reply on:
        read it back on a port opened at that rate (`check_baud_rate`)."""
        self.write(servo_id, "Baud Rate", baud_value(baud_rate, self.protocol))

    def check_baud_rate(self, servo_id: int) -> None:
        """The servo at `servo_id` answers at this port's rate and its Baud Rate register says so."""
        got = self.read(servo_id, "Baud Rate")
        expected = baud_value(self.baud_rate, self.protocol)
        if got != expected:
            raise ServoError(f"servo {servo_id}: Baud Rate reads back as value {got}, expected "
                             f"{expected} ({self.baud_rate} baud)", servo_id)
