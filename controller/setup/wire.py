"""The wizard's hold on the bus: one port open at a time at one baud rate on one protocol (the
device is opened exclusively), what answers where, and every servo it touched, so that whatever
ends the wizard (Ctrl-C, a fault, bad input) leaves their torque off.

Both protocols are set up: X-series (2.0: ID 1 at 57600 out of the box) and AX / MX on 1.0
firmware (AX-12A: ID 1 at 1 Mbps, MX: ID 1 at 57600). Several servos answering as one ID, at any
ID and baud rate, garble each other's replies: on 2.0 the factory ID is pinged on its own at every
rate, and when the broadcast PING brings back bytes that frame no reply, every other ID too, to
find the one they share; on 1.0 every ID is pinged anyway, and the garbled one is the shared one.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable

from pantilt.drivers import protocol1_models
from pantilt.drivers.control_table import model_name_of_number
from pantilt.drivers.scan import FACTORY_BAUD_RATE
from pantilt.drivers.servo_setup import SetupPort
from pantilt.drivers.x_series import BAUD_RATES

from ..errors import BusError, PantiltError, ServoCorruptError, ServoError, ServoTimeoutError

FACTORY_ID = 1                 # the ID every servo ships with (X-series, AX, MX: e-Manual)
PROTOCOL2_IDS = range(0, 253)  # 253 (0xFD) is the 2.0 header's byte, never a servo's ID


@dataclass(frozen=True)
class Placed:
    """Where one servo answers: its ID at a baud rate, on a protocol."""

    servo_id: int
    baud_rate: int
    model: str | None = None
    protocol: int = 2

    def text(self) -> str:
        return (f"ID {self.servo_id} {self.model or '(several)'} at {self.baud_rate} baud "
                f"on Protocol {self.protocol}.0")


@dataclass
class Survey:
    """What answers on the bus; and where several servos answer as one ID."""

    found: list[Placed] = field(default_factory=list)
    colliding: list[Placed] = field(default_factory=list)     # an ID whose replies garble

    def on(self, protocol: int) -> list[Placed]:
        return [s for s in self.found if s.protocol == protocol]

    def protocol(self, where: str) -> int:
        """The one protocol the servos found speak (2 when none answer); BusError naming both
        kinds when 1.0 and 2.0 servos share the bus (one bus, one protocol)."""
        kinds = {s.protocol for s in self.found + self.colliding}
        if len(kinds) > 1:
            one, two = ([s.text() for s in self.found + self.colliding if s.protocol == p] for p in (1, 2))
            raise BusError(f"Protocol 1.0 and 2.0 servos share {where} ({'; '.join(one)}; {'; '.join(two)}): "
                           "pantilt drives one protocol a bus; connect two servos of one kind only, then run "
                           "`pantilt setup` again")
        return kinds.pop() if kinds else 2


def baud_rates(protocol: int) -> tuple[int, ...]:
    """The bit rates a bus of `protocol` may run at."""
    return BAUD_RATES if protocol == 2 else protocol1_models.BAUD_RATES


class SetupWire:
    """The bus the wizard works on: `device` is a path or an in-process link (the emulator)."""

    def __init__(self, device: str | Any, where: str):
        self.device = device
        self.where = where                  # for messages: the port as the user named it
        self._port: SetupPort | None = None
        self.touched: set[tuple[int, int, int]] = set()   # (protocol, baud rate, ID) of every servo written to

    def at(self, baud_rate: int, protocol: int = 2) -> SetupPort:
        """The port open at `baud_rate` on `protocol` (one open otherwise is closed first)."""
        if self._port is not None and (self._port.baud_rate, self._port.protocol) != (baud_rate, protocol):
            self.close()
        if self._port is None:
            self._port = SetupPort(self.device, baud_rate, protocol)
        return self._port

    def port_of(self, servo: Placed) -> SetupPort:
        return self.at(servo.baud_rate, servo.protocol)

    def close(self) -> None:
        if self._port is not None:
            self._port.close()
            self._port = None

    def survey(self, note: Callable[[str], None]) -> Survey:
        """Every baud rate on both protocols (module docstring). Every servo found gets its torque
        off at once (the user turns the head by hand next; a Ctrl-C during the scans leaves those
        found so far limp)."""
        result = Survey()
        for baud in BAUD_RATES:
            note(f"  {baud} baud ...")
            for protocol in (2, 1):
                if baud in baud_rates(protocol):
                    self._survey_at(baud, protocol, result)
        self.close()
        return result

    def _survey_at(self, baud: int, protocol: int, result: Survey) -> None:
        garbled: list = []
        answers = self.at(baud, protocol).who_answers(garbled)
        here = [Placed(sid, baud, model_name_of_number(number, protocol), protocol)
                for sid, (number, _) in sorted(answers.items())]
        result.found += here
        shared = self._shared_id(baud, protocol, set(answers), garbled)
        if shared is not None:
            result.colliding.append(shared)
            here.append(shared)
        self._let_go(here)

    def _shared_id(self, baud: int, protocol: int, clean: set[int], garbled: list) -> Placed | None:
        """The ID several servos answer as at `baud` (module docstring). On 2.0 the factory ID is
        asked on its own at every rate (a collision there may garble the broadcast's bytes beyond
        recognition), the others only when the broadcast brought back bytes that framed nothing."""
        if protocol == 2:
            port, noisy = self.at(baud, protocol), bool(garbled)
            garbled = port.garbled_ids([FACTORY_ID] if FACTORY_ID not in clean else [])
            if not garbled and noisy:
                garbled = port.garbled_ids([i for i in PROTOCOL2_IDS if i not in clean and i != FACTORY_ID])
        return next((Placed(sid, baud, None, protocol) for sid in garbled
                     if self.collides(Placed(sid, baud, None, protocol))), None)

    def _let_go(self, servos: list[Placed]) -> None:
        for servo in servos:
            self.touched.add((servo.protocol, servo.baud_rate, servo.servo_id))
            try:
                self.torque_off(servo)
            except ServoCorruptError:
                pass             # several servos at one ID: each heard it, their replies collided

    def collides(self, servo: Placed) -> bool:
        """Whether the replies to a PING of `servo`'s ID come back garbled, every time."""
        try:
            self.port_of(servo).ping(servo.servo_id)
        except ServoCorruptError:
            return True
        except ServoTimeoutError:
            return False
        return False

    def answers(self, servo: Placed) -> bool:
        """Whether exactly one servo answers as `servo`'s ID there (a clean PING reply)."""
        try:
            self.port_of(servo).ping(servo.servo_id)
        except (ServoCorruptError, ServoTimeoutError):
            return False
        return True

    def torque_off(self, servo: Placed) -> None:
        self.touched.add((servo.protocol, servo.baud_rate, servo.servo_id))
        self.port_of(servo).torque_off(servo.servo_id)

    def ticks(self, servo: Placed) -> int:
        """Present Position of `servo`, ticks."""
        return self.port_of(servo).read(servo.servo_id, "Present Position")

    def move(self, servo: Placed, servo_id: int, baud_rate: int) -> Placed:
        """Give `servo` the ID and baud rate (EEPROM, torque off first), each read back; where it is now."""
        self.torque_off(servo)
        protocol = servo.protocol
        if servo.servo_id != servo_id:
            self.port_of(servo).set_id(servo.servo_id, servo_id)
            self.touched.add((protocol, servo.baud_rate, servo_id))
        if servo.baud_rate != baud_rate:
            self.port_of(servo).set_baud_rate(servo_id, baud_rate)
            self.touched.add((protocol, baud_rate, servo_id))
            self.at(baud_rate, protocol).check_baud_rate(servo_id)
        moved = Placed(servo_id, baud_rate, servo.model, protocol)
        return moved if moved.model else Placed(servo_id, baud_rate, self.model_of(moved), protocol)

    def model_of(self, servo: Placed) -> str:
        """The model name the servo reports (ServoError when pantilt does not know its number)."""
        number = self.port_of(servo).ping(servo.servo_id)
        name = model_name_of_number(number, servo.protocol)
        if name is None:
            raise ServoError(f"servo {servo.servo_id} reports model number {number}, which pantilt does not know "
                             f"(a Protocol {servo.protocol}.0 servo of a newer kind?)", servo.servo_id)
        return name

    def release(self) -> list[str]:
        """Torque off on every servo touched, wherever it may answer now; the failures, as text
        (a servo that went silent cannot be helped here)."""
        failures = []
        for protocol, baud, servo_id in sorted(self.touched):
            try:
                self.at(baud, protocol).torque_off(servo_id)
            except (ServoTimeoutError, ServoCorruptError):
                continue   # moved on to another ID or rate (its own entry does it), or several heard it
            except PantiltError as err:
                failures.append(str(err))
        self.close()
        return failures


__all__ = ["FACTORY_BAUD_RATE", "FACTORY_ID", "Placed", "SetupWire", "Survey", "baud_rates"]
