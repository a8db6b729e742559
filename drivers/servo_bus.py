"""Instructions to servos, with the SDK's `(value, comm_result, error)` results turned into exceptions.

This is the ONE place where SDK result codes and status error bytes are looked at. Every failure
becomes an exception of `controller/errors.py` whose message names the servo, the instruction and
register, and the error:

    COMM_RX_TIMEOUT            -> ServoTimeoutError   "servo 2 (tilt): no reply to READ Present Position"
    COMM_RX_CORRUPT, bad length -> ServoCorruptError
    status error number 1..7   -> ServoStatusError    (error_number, named: "Data Range Error")
    alert bit (0x80)           -> ServoHardwareError  (Hardware Error Status read and named)
    serial/OS errors           -> PortError           (the port vanished)

Length checks guard the SDK traps: an error-only status to a READ carries no data (the SDK would
hand back the CRC bytes as data), so the error number is checked before any data is used and
the data length after. A KeyboardInterrupt between transmit and receive would leave the SDK's
`port.is_using` set forever (every later call: COMM_PORT_BUSY): it is reset on the way out.

Per-servo counters of retries, CRC errors and timeouts are kept here; `retries` re-sends a
timed-out or corrupt transaction.
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Callable, Iterable

import serial
from dynamixel_sdk import (COMM_NOT_AVAILABLE, COMM_PORT_BUSY, COMM_RX_CORRUPT, COMM_RX_FAIL,
                           COMM_RX_TIMEOUT, COMM_SUCCESS, COMM_TX_ERROR, COMM_TX_FAIL)

from ..controller.errors import (PortError, ServoCorruptError, ServoError, ServoHardwareError,
                                 ServoStatusError, ServoTimeoutError)
from .registers import Block, Register, registers_for
from .transport import Transport

try:  # pyserial's flush/reset calls raise termios.error (not OSError) on a dead pty
    from termios import error as _TermiosError
except ImportError:  # not POSIX
    class _TermiosError(Exception):
        pass

_PORT_FAILURES = (serial.SerialException, OSError, _TermiosError)

ALERT_BIT = 0x80
ERROR_NAMES = {   # status packet error numbers (e-Manual, Protocol 2.0)
    1: "Result Fail", 2: "Instruction Error", 3: "CRC Error", 4: "Data Range Error",
    5: "Data Length Error", 6: "Data Limit Error", 7: "Access Error",
}
ERROR_HINTS = {
    4: "value out of range, or the Bus Watchdog expired",
    6: "value beyond a limit register",
    7: "read-only or undefined address, or EEPROM written while torque is on",
}
HARDWARE_ERROR_BITS = {   # Hardware Error Status (70) bits, X-series
    0: "input voltage", 2: "overheating", 3: "motor encoder", 4: "electrical shock", 5: "overload",
}
_GENERIC = "XM430-W350"   # register layout used for IDs of unknown model (all X-series share it)


def hardware_error_names(bits: int) -> tuple[str, ...]:
    """Names of the set bits of a Hardware Error Status value."""
    names = tuple(name for bit, name in HARDWARE_ERROR_BITS.items() if bits & (1 << bit))
    unknown = bits & ~sum(1 << b for b in HARDWARE_ERROR_BITS)
    return names + ((f"unknown bits 0x{unknown:02X}",) if unknown else ())


@dataclass
class FaultCounters:
    """Transient faults of one servo since the bus was opened."""

    retries: int = 0        # transactions sent again after a timeout or a corrupt reply
    crc_errors: int = 0     # replies that failed their CRC or were malformed
    timeouts: int = 0       # transactions that got no reply in time

    def as_dict(self) -> dict[str, int]:
        return {"retries": self.retries, "crc_errors": self.crc_errors, "timeouts": self.timeouts}


class ServoBus:
    """Protocol 2.0 instructions on one open transport, raising on any failure."""

    def __init__(self, transport: Transport, names: dict[int, str] | None = None,
                 models: dict[int, str] | None = None):
        self.transport = transport
        self._port, self._ph = transport.port, transport.packet
        self._names = dict(names or {})
        self._models = dict(models or {})
        self.counters: dict[int, FaultCounters] = {}
        self.last_tx_s = 0.0            # monotonic time of the last instruction sent

    # ------------------------------------------------------------------ naming
    def who(self, servo_id: int) -> str:
        name = self._names.get(servo_id)
        return f"servo {servo_id} ({name})" if name else f"servo {servo_id}"

    def counter(self, servo_id: int) -> FaultCounters:
        return self.counters.setdefault(servo_id, FaultCounters())

    def registers(self, servo_id: int):
        return registers_for(self._models.get(servo_id, _GENERIC))

    # ------------------------------------------------------------------ the one SDK boundary
    def _call(self, fn: Callable, *args):
        """Call an SDK function; port failures become PortError; `is_using` never stays stuck."""
        if self._port.is_using:       # a previous call was interrupted between tx and rx
            self._port.is_using = False
        self.last_tx_s = time.monotonic()
        try:
            return fn(*args)
        except _PORT_FAILURES as err:
            args = getattr(err, "args", ())
            reason = args[1] if len(args) == 2 and isinstance(args[0], int) else str(err)
            raise PortError(f"port {self.transport.path} vanished ({reason}): was the adapter unplugged "
                            "or the emulator stopped?") from err
        finally:
            self._port.is_using = False

    def _raise_for(self, result: int, error: int, servo_id: int, what: str, *,
                   alert_ok: bool = False, count: bool = True) -> None:
        """Turn an SDK result and a status error byte into the matching exception (or return).
        `count`: add a timeout / CRC error to the servo's counters."""
        if result == COMM_SUCCESS:
            number = error & ~ALERT_BIT
            # A latched hardware error explains a refusal (e.g. Result Fail on torque on) best.
            if error & ALERT_BIT and not alert_ok:
                raise self.hardware_error(servo_id)
            if number:
                name = ERROR_NAMES.get(number, f"error {number}")
                hint = ERROR_HINTS.get(number)
                raise ServoStatusError(f"{self.who(servo_id)}: {what} failed: {name} ({number})"
                                       + (f": {hint}" if hint else ""), servo_id, number)
            return
        if result == COMM_RX_TIMEOUT:
            if count:
                self.counter(servo_id).timeouts += 1
            raise ServoTimeoutError(f"{self.who(servo_id)}: no reply to {what} "
                                    f"(timeout after {getattr(self._port, 'last_timeout_ms', 0.0):.1f} ms)", servo_id)
        if result in (COMM_RX_CORRUPT, COMM_RX_FAIL):
            if count:
                self.counter(servo_id).crc_errors += 1
            raise ServoCorruptError(f"{self.who(servo_id)}: corrupt reply to {what} "
                                    "(CRC mismatch or truncated packet)", servo_id)
        if result in (COMM_TX_FAIL, COMM_TX_ERROR):
            raise PortError(f"could not send {what} to {self.who(servo_id)} on {self.transport.path}")
        if result == COMM_PORT_BUSY:
            raise PortError(f"port {self.transport.path} was busy sending another packet")
        if result == COMM_NOT_AVAILABLE:
            raise ServoError(f"{self.who(servo_id)}: {what} is not available", servo_id)
        raise ServoError(f"{self.who(servo_id)}: {what} failed: {self._ph.getTxRxResult(result)}", servo_id)

    def hardware_error(self, servo_id: int) -> ServoHardwareError:
        """Read Hardware Error Status and build the exception naming its bits."""
        reg = self.registers(servo_id)["Hardware Error Status"]
        try:
            bits = self.read(servo_id, reg, alert_ok=True)
        except ServoError:
            bits = 0
        names = hardware_error_names(bits) if bits else ("unknown (Hardware Error Status unreadable)",)
        return ServoHardwareError(
            f"{self.who(servo_id)}: hardware error: {', '.join(names)}; the servo disabled its torque; "
            f"fix the cause, then run `pantilt reboot {servo_id}`", servo_id, bits, names)

    def _retrying(self, servo_id: int, retries: int, attempt: Callable):
        for left in range(retries, -1, -1):
            try:
                return attempt()
            except (ServoTimeoutError, ServoCorruptError):
                if left == 0:
                    raise
                self.counter(servo_id).retries += 1

    # ------------------------------------------------------------------ instructions
    def ping(self, servo_id: int, *, retries: int = 0) -> int:
        """PING: the model number. ServoTimeoutError when nothing answers."""
        def attempt():
            start = time.monotonic()
            model, result, error = self._call(self._ph.ping, self._port, servo_id)
            self._raise_for(result, error, servo_id, "PING", alert_ok=True)
            self.transport.note_round_trip((time.monotonic() - start) * 1000.0)
            return model
        return self._retrying(servo_id, retries, attempt)

    def read_raw(self, servo_id: int, address: int, length: int, what: str, *,
                 retries: int = 0, alert_ok: bool = False) -> tuple[list[int], bool]:
        """READ `length` bytes: (data, alert bit)."""
        def attempt():
            start = time.monotonic()
            data, result, error = self._call(self._ph.readTxRx, self._port, servo_id, address, length)
            self._raise_for(result, error, servo_id, what, alert_ok=alert_ok)
            self.transport.note_round_trip((time.monotonic() - start) * 1000.0)
            if len(data) != length:
                self.counter(servo_id).crc_errors += 1
                raise ServoCorruptError(f"{self.who(servo_id)}: reply to {what} carried {len(data)} "
                                        f"bytes, expected {length}", servo_id)
            return data, bool(error & ALERT_BIT)
        return self._retrying(servo_id, retries, attempt)

    def read(self, servo_id: int, reg: Register, *, retries: int = 0, alert_ok: bool = False) -> int:
        data, _ = self.read_raw(servo_id, reg.address, reg.size, f"READ {reg.name}",
                                retries=retries, alert_ok=alert_ok)
        return reg.decode(int.from_bytes(bytes(data), "little"))

    def read_block(self, servo_id: int, block: Block, *, retries: int = 0,
                   alert_ok: bool = False) -> tuple[dict[str, int], bool]:
        names = f"{block.registers[0].name}..{block.registers[-1].name}"
        data, alert = self.read_raw(servo_id, block.address, block.length, f"READ {names}",
                                    retries=retries, alert_ok=alert_ok)
        return block.decode(data), alert

    def write(self, servo_id: int, reg: Register, value: int, *, retries: int = 0,
              alert_ok: bool = False) -> None:
        """WRITE with a status reply; the error number is checked."""
        what = f"WRITE {reg.name} = {value}"
        try:
            data = reg.to_bytes(value)
        except ValueError as err:
            raise ServoError(f"{self.who(servo_id)}: {what}: {err}", servo_id) from None

        def attempt():
            result, error = self._call(self._ph.writeTxRx, self._port, servo_id, reg.address, reg.size, data)
            self._raise_for(result, error, servo_id, what, alert_ok=alert_ok)
        self._retrying(servo_id, retries, attempt)

    def sync_write(self, reg: Register, values: dict[int, int]) -> None:
        """SYNC_WRITE one register of several servos (no reply: nothing to check but the port)."""
        params: list[int] = []
        for servo_id, value in values.items():
            params.append(servo_id)
            params.extend(reg.to_bytes(value))
        result = self._call(self._ph.syncWriteTxOnly, self._port, reg.address, reg.size, params, len(params))
        if result != COMM_SUCCESS:
            raise PortError(f"could not send SYNC_WRITE {reg.name} on {self.transport.path}: "
                            f"{self._ph.getTxRxResult(result)}")

    def sync_read(self, block: Block, servo_ids: Iterable[int]) -> tuple[dict, dict]:
        """SYNC_READ of one block: `(replies, failures)`.

        `replies[id] = (values by register name, alert bit)` for each servo that answered well;
        `failures[id]` is the ServoTimeoutError / ServoCorruptError of a servo whose reply was
        missing or bad, or None for a servo after it whose reply may have been swallowed with it
        (the SDK's readRx skips other IDs' packets while it waits): unknown, not blamed, not counted.

        The SDK's GroupSyncRead drops each status packet's error byte; its building blocks
        (syncReadTx, then readRx per ID in list order) keep it, at no extra bus cost.
        A status error number in a reply raises ServoStatusError.
        """
        ids = list(servo_ids)
        what = f"SYNC_READ {block.registers[0].name}..{block.registers[-1].name}"
        start = time.monotonic()
        result = self._call(self._ph.syncReadTx, self._port, block.address, block.length, ids, len(ids), False)
        if result != COMM_SUCCESS:
            raise PortError(f"could not send {what} on {self.transport.path}: {self._ph.getTxRxResult(result)}")
        replies: dict = {}
        failures: dict = {}
        for servo_id in ids:
            data, result, error = self._call(self._ph.readRx, self._port, servo_id, block.length)
            blamed = not failures   # after a failure, a missing reply may not be this servo's fault
            try:
                self._raise_for(result, error, servo_id, what, alert_ok=True, count=blamed)
                if len(data) != block.length:
                    if blamed:
                        self.counter(servo_id).crc_errors += 1
                    raise ServoCorruptError(f"{self.who(servo_id)}: reply to {what} carried {len(data)} "
                                            f"bytes, expected {block.length}", servo_id)
            except (ServoTimeoutError, ServoCorruptError) as err:
                failures[servo_id] = err if blamed else None
                continue
            replies[servo_id] = (block.decode(data), bool(error & ALERT_BIT))
        if not failures:
            self.transport.note_round_trip((time.monotonic() - start) * 1000.0)
        return replies, failures

    def reboot(self, servo_id: int) -> None:
        result, error = self._call(self._ph.reboot, self._port, servo_id)
        self._raise_for(result, error, servo_id, "REBOOT", alert_ok=True)

    def broadcast_ping(self) -> dict[int, tuple[int, int]]:
        """Every servo that answers a broadcast PING: id -> (model number, firmware version)."""
        found, result = self._call(self._ph.broadcastPing, self._port)
        # A corrupt tail after good replies still leaves those replies usable.
        if result == COMM_RX_TIMEOUT or (result == COMM_RX_CORRUPT and not found):
            return {}
        if result not in (COMM_SUCCESS, COMM_RX_CORRUPT):
            raise PortError(f"broadcast PING on {self.transport.path} failed: {self._ph.getTxRxResult(result)}")
        return {servo_id: (values[0], values[1]) for servo_id, values in found.items()}
