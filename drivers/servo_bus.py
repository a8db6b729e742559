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

Addressed requests (PING, READ, WRITE, REBOOT) go through `_transact`: the SDK's txRxPacket
takes any status packet from the right ID, so a late reply to an earlier request (or noise that
passed its CRC) would be read as this one's answer ("model number 3233"); a reply whose parameter
count does not fit the request is rejected as corrupt instead, and after any failed transaction the
next request first waits for the line to go quiet and drops what came (`_drain`).

Per-servo counters of retries, CRC errors and timeouts are kept here; `retries` re-sends a
timed-out or corrupt transaction.
"""
from __future__ import annotations

import sys
from dataclasses import dataclass
from typing import Callable, Iterable

import serial
from dynamixel_sdk import (
    BROADCAST_ID,
    COMM_NOT_AVAILABLE,
    COMM_PORT_BUSY,
    COMM_RX_CORRUPT,
    COMM_RX_FAIL,
    COMM_RX_TIMEOUT,
    COMM_SUCCESS,
    COMM_TX_ERROR,
    COMM_TX_FAIL,
    INST_PING,
    INST_READ,
    INST_REBOOT,
    INST_SYNC_READ,
    INST_SYNC_WRITE,
    INST_WRITE,
)

from .crc import crc16
from .errors import PortError, ServoCorruptError, ServoError, ServoHardwareError, ServoStatusError, ServoTimeoutError
from .registers import Block, Register, registers_for
from .transport import MARGIN_MS, Transport

if sys.platform != "win32":  # pyserial's flush/reset calls raise termios.error (not OSError) on a dead pty
    from termios import error as _TermiosError
else:  # not POSIX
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
_STATUS_HEADER = b"\xff\xff\xfd\x00"
_STATUS_HEADERS = tuple(_STATUS_HEADER + bytes((servo_id,)) for servo_id in range(256))   # + the ID
_PING_PARAMS = 3          # a PING's status carries model number (2 bytes) and firmware version
HARDWARE_READ_RETRIES = 3  # re-sends of the reads that name a hardware error (a lost reply must not hide it)
DRAIN_MAX_S = 0.2         # longest wait for a noisy line to go quiet before a request, s
RETRY_WINDOW_S = 0.5      # least time a transaction asked to retry keeps retrying (see _retrying), s
_GENERIC = "XM430-W350"   # register layout used for IDs of unknown model (all X-series share it)


def _headers_on_slots(buf: bytes, size: int) -> bool:
    """True when every FF FF FD in `buf` starts at a multiple of `size` (no shifted packet)."""
    at = buf.find(_STATUS_HEADER[:3])
    while at != -1:
        if at % size:
            return False
        at = buf.find(_STATUS_HEADER[:3], at + 1)
    return True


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


@dataclass(frozen=True)
class WriteThenRead:
    """A SYNC_WRITE + SYNC_READ pair ready to send (`ServoBus.write_then_read_request`)."""

    packets: bytes
    register_name: str
    block: Block
    ids: tuple[int, ...]


class ServoBus:
    """Protocol 2.0 instructions on one open transport, raising on any failure."""

    def __init__(self, transport: Transport, names: dict[int, str] | None = None,
                 models: dict[int, str] | None = None):
        self.transport = transport
        self._port, self._ph = transport.port, transport.packet
        self._clock = transport.clock     # seconds (time.monotonic on a device)
        self._names = dict(names or {})
        self._models = dict(models or {})
        self.counters: dict[int, FaultCounters] = {}
        self.last_tx_s = 0.0            # monotonic time of the last instruction sent
        self._outstanding: tuple | None = None   # (block, ids, sent_s) of an unread sync read
        self._read_requests: dict[tuple, bytes] = {}   # (address, length, ids) -> SYNC_READ packet
        # Replies may still be on their way (a transaction failed, or the port was just opened
        # after another session): the next addressed request waits for the line to go quiet.
        self._unsettled = True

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
        if self._outstanding is not None:
            self._settle_outstanding()
        if self._port.is_using:       # a previous call was interrupted between tx and rx
            self._port.is_using = False
        self.last_tx_s = self._clock()
        try:
            return fn(*args)
        except _PORT_FAILURES as err:
            raise self._vanished(err) from err
        finally:
            self._port.is_using = False

    def _vanished(self, err: BaseException) -> PortError:
        args = err.args
        reason = args[1] if len(args) == 2 and isinstance(args[0], int) else str(err)
        return PortError(f"port {self.transport.path} vanished ({reason}): was the adapter unplugged "
                         "or the emulator stopped?")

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
            bits = self.read(servo_id, reg, alert_ok=True, retries=HARDWARE_READ_RETRIES)
        except ServoError:
            bits = 0
        names = hardware_error_names(bits) if bits else ("unknown (Hardware Error Status unreadable)",)
        # Only the errors selected in the servo's Shutdown register cut its torque (by default not
        # an input voltage error): say what the servo did, as read back.
        try:
            torque = self.read(servo_id, self.registers(servo_id)["Torque Enable"], alert_ok=True,
                               retries=HARDWARE_READ_RETRIES)
        except ServoError:
            torque = None
        states: dict[int | None, str] = {0: "the servo disabled its torque; ", 1: "its torque is still on; "}
        state = states.get(torque, "")
        return ServoHardwareError(
            f"{self.who(servo_id)}: hardware error: {', '.join(names)}; {state}"
            f"fix the cause, then run `pantilt reboot {servo_id}`", servo_id, bits, names)

    def _retrying(self, servo_id: int, retries: int, attempt: Callable):
        """`attempt()`, re-sent after a timeout or a corrupt reply: `retries` times, and, if it was
        asked to retry at all, for at least RETRY_WINDOW_S (a descheduled emulator or converter can
        be silent for longer than a few packet timeouts without a servo being gone)."""
        gave_up_s = self._clock() + RETRY_WINDOW_S
        left = retries
        while True:
            try:
                return attempt()
            except (ServoTimeoutError, ServoCorruptError):
                self._unsettled = True
                if left <= 0 and (retries == 0 or self._clock() >= gave_up_s):
                    raise
                left -= 1
                self.counter(servo_id).retries += 1

    def _drain(self) -> None:
        """Wait until no byte has come for one packet timeout (at most DRAIN_MAX_S) and drop what
        came: a late reply to a failed request must not be taken for the next request's."""
        port = self._port
        quiet_s = (2.0 * port.latency_ms + MARGIN_MS) / 1000.0
        port.pushed_back = b""
        last_s = self._clock()
        give_up_s = last_s + DRAIN_MAX_S
        try:
            while True:
                data = port.readPort(4096)
                now = self._clock()
                if data:
                    last_s = now
                elif now - last_s >= quiet_s or now >= give_up_s:
                    break
        except _PORT_FAILURES as err:
            raise self._vanished(err) from err
        self._unsettled = False

    def _transact(self, servo_id: int, instruction: int, params: list[int], reply_params: int,
                  what: str) -> tuple[list[int], int, int]:
        """One addressed request and its status packet: `(reply parameters, result, error)`.

        The SDK's txRxPacket accepts any status packet from the right ID; a packet that cannot be
        the answer to this request (parameter count not `reply_params`; an error-only status
        excepted) is a late reply to an earlier one, or noise that passed its CRC: it is
        COMM_RX_CORRUPT here (retried), never data.
        """
        if self._unsettled:
            self._drain()
        packet = [0] * (10 + len(params))
        packet[4] = servo_id
        packet[5], packet[6] = (len(params) + 3) & 0xFF, (len(params) + 3) >> 8
        packet[7] = instruction
        packet[8:8 + len(params)] = params
        start_s = self._clock()
        rx, result, error = self._call(self._ph.txRxPacket, self._port, packet)
        if result != COMM_SUCCESS:
            self._unsettled = True
            return [], result, 0
        got = (rx[5] | rx[6] << 8) - 4
        if got != reply_params and not (got == 0 and error & ~ALERT_BIT):
            self._unsettled = True
            self.counter(servo_id).crc_errors += 1
            raise ServoCorruptError(f"{self.who(servo_id)}: the reply to {what} was not its answer "
                                    f"({got} parameter bytes, expected {reply_params}): a stray packet",
                                    servo_id)
        self.transport.note_round_trip((self._clock() - start_s) * 1000.0)
        return list(rx[9:9 + got]), result, error

    # ------------------------------------------------------------------ instructions
    def ping(self, servo_id: int, *, retries: int = 0) -> int:
        """PING: the model number. ServoTimeoutError when nothing answers."""
        def attempt():
            data, result, error = self._transact(servo_id, INST_PING, [], _PING_PARAMS, "PING")
            self._raise_for(result, error, servo_id, "PING", alert_ok=True)
            return data[0] | data[1] << 8
        return self._retrying(servo_id, retries, attempt)

    def read_raw(self, servo_id: int, address: int, length: int, what: str, *,
                 retries: int = 0, alert_ok: bool = False) -> tuple[list[int], bool]:
        """READ `length` bytes: (data, alert bit)."""
        def attempt():
            params = [address & 0xFF, address >> 8, length & 0xFF, length >> 8]
            data, result, error = self._transact(servo_id, INST_READ, params, length, what)
            self._raise_for(result, error, servo_id, what, alert_ok=alert_ok)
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
            params = [reg.address & 0xFF, reg.address >> 8, *data]
            _, result, error = self._transact(servo_id, INST_WRITE, params, 0, what)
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

    def sync_read(self, block: Block, servo_ids: Iterable[int], *,
                  deadline_s: float | None = None) -> tuple[dict, dict]:
        """SYNC_READ of one block: `(replies, failures)`.

        `replies[id] = (values by register name, alert bit)` for each servo that answered well;
        `failures[id]` is the ServoTimeoutError / ServoCorruptError of a servo whose reply was
        missing or bad, or None for a servo after it whose reply may have been swallowed with it
        (the SDK's readRx skips other IDs' packets while it waits): unknown, not blamed, not counted.

        The SDK's GroupSyncRead drops each status packet's error byte; its building blocks
        (syncReadTx, then readRx per ID in list order) keep it, at no extra bus cost.
        A status error number in a reply raises ServoStatusError.

        `deadline_s` (the transport's clock): wait for the replies no longer than that (a retry within a
        control tick: a reply not in by the tick's end is of no use to it).
        """
        ids = list(servo_ids)
        start = self._clock()
        result = self._call(self._ph.syncReadTx, self._port, block.address, block.length, ids, len(ids), False)
        if result != COMM_SUCCESS:
            raise PortError(f"could not send {self._sync_read_what(block)} on {self.transport.path}: "
                            f"{self._ph.getTxRxResult(result)}")
        self._expect_replies(start, 14 + len(ids) + (11 + block.length) * len(ids))
        self._port.wait_for_replies_by(deadline_s)
        if deadline_s is not None:
            port = self._port
            port.packet_timeout = min(port.packet_timeout, max(0.0, (deadline_s - start) * 1000.0))
            port.last_timeout_ms = port.packet_timeout
        return self._sync_read_rx(block, ids, start)

    def sync_write_then_read(self, reg: Register, values: dict[int, int], block: Block,
                             servo_ids: Iterable[int]) -> None:
        """SYNC_WRITE `reg` of several servos and a SYNC_READ of `block` in ONE write; collect the
        replies with `collect_sync_read()`.

        Valid on a half-duplex bus: the servos take packets in order, the SYNC_WRITE has no reply,
        and nothing else is sent until the read's replies are in (any other instruction waits for
        them first). It saves a transmit per tick, and the bus never idles between the two.
        """
        self.send_request(self.write_then_read_request(reg, values, block, servo_ids))

    def write_then_read_request(self, reg: Register, values: dict[int, int], block: Block,
                                servo_ids: Iterable[int]) -> "WriteThenRead":
        """The bytes of `sync_write_then_read`, built but not sent (a tick builds the next one's
        while its own replies are on the wire)."""
        ids = tuple(servo_ids)
        params: list[int] = [reg.address & 0xFF, reg.address >> 8, reg.size & 0xFF, reg.size >> 8]
        for servo_id, value in values.items():
            params.append(servo_id)
            params.extend(reg.to_bytes(value))
        key = (block.address, block.length, ids)
        read_packet = self._read_requests.get(key)
        if read_packet is None:     # the same every tick
            read_params = [block.address & 0xFF, block.address >> 8, block.length & 0xFF, block.length >> 8, *ids]
            read_packet = self._read_requests[key] = self._instruction(INST_SYNC_READ, read_params)
        return WriteThenRead(self._instruction(INST_SYNC_WRITE, params) + read_packet, reg.name, block, ids)

    def send_request(self, request: "WriteThenRead") -> None:
        """Transmit a request built by `write_then_read_request`."""
        packets = request.packets
        self._settle_outstanding()
        self.last_tx_s = start = self._clock()
        port = self._port
        try:
            port.clearPort()
            written = port.writePort(packets)
        except _PORT_FAILURES as err:
            raise self._vanished(err) from err
        if written != len(packets):
            raise PortError(f"could not send SYNC_WRITE {request.register_name} + "
                            f"{self._sync_read_what(request.block)} on {self.transport.path}")
        # The SDK's timeout counts the reply bytes only; these requests hold the wire first.
        on_wire = (11 + request.block.length) * len(request.ids) + len(packets)
        port.setPacketTimeout(on_wire)
        self._expect_replies(start, on_wire)
        self._outstanding = (request.block, list(request.ids), start)

    def _expect_replies(self, sent_s: float, bytes_on_wire: int) -> None:
        self._port.expect_reply(sent_s, self._port.tx_time_per_byte * bytes_on_wire / 1000.0)

    def collect_sync_read(self, deadline_s: float | None = None) -> tuple[dict, dict]:
        """The `(replies, failures)` of the SYNC_READ sent by `sync_write_then_read` (see `sync_read`),
        needed by `deadline_s` (the transport's clock; it decides how to wait, see
        `LockingPortHandler.wait_for_replies_by`)."""
        outstanding, self._outstanding = self._outstanding, None
        if outstanding is None:
            raise ServoError("no sync read is outstanding (call sync_write_then_read first)")
        self._port.wait_for_replies_by(deadline_s)
        return self._sync_read_rx(*outstanding)

    @property
    def read_outstanding_since_s(self) -> float | None:
        """The transport's clock when the outstanding sync read was sent (None: none)."""
        return None if self._outstanding is None else self._outstanding[2]

    def _settle_outstanding(self) -> None:
        # Half duplex: never transmit while replies may still be on the wire. Unread replies are
        # waited for (within their timeout) and dropped, not taken for late replies.
        if self._outstanding is not None:
            block, ids, start = self._outstanding
            self._outstanding = None
            try:
                self._sync_read_rx(block, ids, start, count=False)
            except ServoStatusError:
                pass                  # nobody asked for these replies any more

    def _clean_replies(self, block: Block, ids: list[int]) -> tuple[dict, list[int]] | None:
        """The fast path of a sync read: wait for exactly the bytes of every expected status packet
        and decode them here: `(replies, corrupt IDs)`. When exactly the expected number of bytes
        came, each packet has its fixed slot: a slot that is clean (header, ID, length, status
        instruction, no error number, CRC) is its servo's reply, one that fails its CRC or framing
        is that servo's corrupt reply, known at once (the SDK's header search would wait for the
        timeout). Otherwise (bytes missing or extra, a status error number) hand the bytes back
        to the port and return None, so that the SDK's readRx (header search, garbage skipping,
        timeouts) judges them as it always has. One read call per tick instead of the SDK's four
        per packet."""
        size = 11 + block.length
        total = size * len(ids)
        port = self._port
        buf = b""
        try:
            while len(buf) < total:
                data = port.readPort(total - len(buf))
                if data:
                    buf += data
                elif port.isPacketTimeout():
                    break
        except _PORT_FAILURES as err:
            raise self._vanished(err) from err
        if len(buf) == total:
            port.replies_in(self._clock())
            replies = {}
            corrupt = []
            length = block.length + 4
            for i, servo_id in enumerate(ids):
                packet = buf[i * size:(i + 1) * size]
                if packet[:5] != _STATUS_HEADERS[servo_id] or packet[5] | packet[6] << 8 != length \
                        or packet[7] != 0x55 or crc16(packet, size - 2) != packet[-2] | packet[-1] << 8:
                    corrupt.append(servo_id)
                    continue
                if packet[8] & ~ALERT_BIT:
                    break             # a status error number: the SDK path raises it, named
                replies[servo_id] = (block.decode(packet[9:-2]), bool(packet[8] & ALERT_BIT))
            else:
                if not corrupt:
                    return replies, corrupt
                # Corrupt in place, or noise that shifted the packets (then more bytes follow, or
                # a header sits off its slot): only the first is judged here.
                try:
                    extra = port.read_available()
                except _PORT_FAILURES as err:
                    raise self._vanished(err) from err
                buf += extra
                if not extra and _headers_on_slots(buf, size):
                    return replies, corrupt
        port.pushed_back = buf + port.pushed_back
        return None

    def _instruction(self, instruction: int, params: list[int]) -> bytes:
        """A broadcast instruction packet (header, length, byte stuffing and CRC as the SDK does)."""
        packet = [0xFF, 0xFF, 0xFD, 0x00, BROADCAST_ID, 0, 0, instruction, *params, 0, 0]
        length = len(params) + 3
        packet[5], packet[6] = length & 0xFF, length >> 8
        if 0xFF in params:            # only then can FF FF FD occur (rare: goals are < 4096)
            self._ph.addStuffing(packet)
        crc = crc16(packet, len(packet) - 2)
        packet[-2], packet[-1] = crc & 0xFF, crc >> 8
        return bytes(packet)

    @staticmethod
    def _sync_read_what(block: Block) -> str:
        return f"SYNC_READ {block.registers[0].name}..{block.registers[-1].name}"

    def _sync_read_rx(self, block: Block, ids: list[int], start: float, *, count: bool = True) -> tuple[dict, dict]:
        """Receive the replies of a SYNC_READ sent at `start` (`count`: count faults, note timing)."""
        clean = self._clean_replies(block, ids)
        if clean is not None:
            replies, corrupt = clean
            if not corrupt:
                if count:
                    self.transport.note_round_trip((self._clock() - start) * 1000.0)
                return replies, {}
            what = self._sync_read_what(block)
            self._unsettled = True
            failures: dict[int, ServoError | None] = {}
            for servo_id in corrupt:
                if count:
                    self.counter(servo_id).crc_errors += 1
                failures[servo_id] = ServoCorruptError(f"{self.who(servo_id)}: corrupt reply to {what} "
                                                       "(CRC mismatch or bad framing)", servo_id)
            return replies, failures
        what = self._sync_read_what(block)
        replies = {}
        failures = {}
        for servo_id in ids:
            data, result, error = self._call(self._ph.readRx, self._port, servo_id, block.length)
            first = not failures    # after a failure, a missing reply may not be this servo's fault
            blamed = count and first
            try:
                self._raise_for(result, error, servo_id, what, alert_ok=True, count=blamed)
                if len(data) != block.length:
                    if blamed:
                        self.counter(servo_id).crc_errors += 1
                    raise ServoCorruptError(f"{self.who(servo_id)}: reply to {what} carried {len(data)} "
                                            f"bytes, expected {block.length}", servo_id)
            except (ServoTimeoutError, ServoCorruptError) as err:
                failures[servo_id] = err if first else None
                continue
            replies[servo_id] = (block.decode(data), bool(error & ALERT_BIT))
        if failures:
            self._unsettled = True
        elif count:
            self.transport.note_round_trip((self._clock() - start) * 1000.0)
        return replies, failures

    def reboot(self, servo_id: int) -> None:
        _, result, error = self._transact(servo_id, INST_REBOOT, [], 0, "REBOOT")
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
