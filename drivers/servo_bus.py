"""Instructions to servos on either Dynamixel protocol, every failure turned into an exception.

One `ServoBus` for Protocol 1.0 and 2.0: what differs is data (`wire_rules.WIRE_RULES`: packets,
status sizes, the instructions each protocol has) and the reading of the status error byte
(`status_errors`). Packets are built and status packets decoded by the codec
(`pantilt.dynamixel`), once each (`replies.collect`); the SDK's PortHandler carries the bytes
(`transport`). Every failure becomes an exception of `errors.py` naming the servo, the
instruction and register, and the error (`status_errors` draws the table); serial/OS errors are
PortError (the port vanished).

Addressed requests (PING, READ, WRITE, REBOOT): a reply whose parameter count does not fit the
request is a late reply to an earlier request (or noise that passed its CRC), rejected as
corrupt ("model number 3233" would be taken otherwise); after any failed transaction the next
request first waits for the line to go quiet and drops what came (`_drain`). Status Return Level
below 2 (Protocol 1.0, `status_levels[id]`, set by whoever read it) makes `write` send without
waiting for a status packet. Reads of many servos at once are `group_reads.GroupReads`.

Per-servo counters of retries, CRC errors and timeouts are kept here; `retries` re-sends a
timed-out or corrupt transaction.
"""
from __future__ import annotations

import sys
from typing import Callable, Iterable

import serial

from pantilt.dynamixel.packets import Corrupt, Status

from .errors import (
    PortError,
    ServoCorruptError,
    ServoError,
    ServoHardwareError,
    ServoStatusError,
    ServoTimeoutError,
    UsageError,
)
from .group_reads import GroupReads, WriteThenRead
from .readings import FaultCounters
from .registers import Block, Register, RegisterMap, registers_for
from .replies import CORRUPT, Replies, collect
from .status_errors import CHECK_STATUS, HARDWARE_ERROR, corrupt_error, hardware_error_names, timeout_error
from .transport import MARGIN_MS, Transport
from .wire_rules import WIRE_RULES

if sys.platform != "win32":  # pyserial's flush/reset calls raise termios.error (not OSError) on a dead pty
    from termios import error as _TermiosError
else:  # not POSIX
    class _TermiosError(Exception):
        pass

PORT_FAILURES = (serial.SerialException, OSError, _TermiosError)
__all__ = ["FaultCounters", "ServoBus", "WriteThenRead", "hardware_error_names"]

DRAIN_MAX_S = 0.2         # longest wait for a noisy line to go quiet before a request, s
RETRY_WINDOW_S = 0.5      # least time a transaction asked to retry keeps retrying (see _retrying), s
BROADCAST_WAIT_IDS = 252  # the SDK's broadcast PING waits for this many replies (its MAX_ID)


class ServoBus:
    """Instructions on one open transport (its protocol: `transport.protocol`), raising on any failure."""

    def __init__(self, transport: Transport, names: dict[int, str] | None = None,
                 models: dict[int, str] | None = None):
        self.transport = transport
        self.rules = WIRE_RULES[transport.protocol]
        self._check = CHECK_STATUS[transport.protocol]
        self._hardware_error = HARDWARE_ERROR[transport.protocol]
        self._port = transport.port
        self._clock = transport.clock     # seconds (time.monotonic on a device)
        self._names = dict(names or {})
        self._models = dict(models or {})
        self.counters: dict[int, FaultCounters] = {}
        self.status_levels: dict[int, int] = {}     # Status Return Level per ID, when known (1.0)
        self.last_error: dict[int, int] = {}        # the error byte of each servo's last status (1.0)
        self.last_tx_s = 0.0            # the transport's clock when the last packet was sent
        self.group = GroupReads(self)
        # Replies may still be on their way (a transaction failed, or the port was just opened
        # after another session): the next addressed request waits for the line to go quiet.
        self._unsettled = True

    @property
    def protocol(self) -> int:
        return self.rules.protocol

    # ------------------------------------------------------------------ naming
    def who(self, servo_id: int) -> str:
        name = self._names.get(servo_id)
        return f"servo {servo_id} ({name})" if name else f"servo {servo_id}"

    def counter(self, servo_id: int) -> FaultCounters:
        return self.counters.setdefault(servo_id, FaultCounters())

    def registers(self, servo_id: int) -> RegisterMap:
        return registers_for(self._models.get(servo_id, self.rules.generic_model))

    # ------------------------------------------------------------------ bytes out and in
    def send_packet(self, packet: bytes, what: str) -> None:
        """Write ready packets (after the replies of an outstanding read are in): no reply awaited here."""
        self.group.settle()
        self.last_tx_s = self._clock()
        port = self._port
        try:
            port.clearPort()
            written = port.writePort(packet)
        except PORT_FAILURES as err:
            raise self.vanished(err) from err
        if written != len(packet):
            raise PortError(f"could not send {what} on {self.transport.path}")

    def receive(self, servo_ids: list[int], reply_bytes: int) -> Replies:
        """The status packets of `servo_ids`, in that order, within the port's packet timeout."""
        try:
            return collect(self._port, self.rules.decode, servo_ids, reply_bytes)
        except PORT_FAILURES as err:
            raise self.vanished(err) from err

    def vanished(self, err: BaseException) -> PortError:
        args = err.args
        reason = args[1] if len(args) == 2 and isinstance(args[0], int) else str(err)
        return PortError(f"port {self.transport.path} vanished ({reason}): was the adapter unplugged "
                         "or the emulator stopped?")

    def expect_replies(self, sent_s: float, bytes_on_wire: int) -> None:
        self._port.expect_reply(sent_s, self._port.tx_time_per_byte * bytes_on_wire / 1000.0)

    def unsettle(self) -> None:
        """Replies may still be on their way: the next addressed request drains the line first."""
        self._unsettled = True

    # ------------------------------------------------------------------ status -> exceptions
    def check_status(self, servo_id: int, error: int, what: str, *, alert_ok: bool = False,
                     count: bool = True) -> None:
        """Raise what a status packet's error byte says (`status_errors`); `count` its faults."""
        if error:
            self._check(self, servo_id, error, what, alert_ok=alert_ok, count=count)

    def miss_error(self, servo_id: int, miss: str, what: str, *, count: bool = True) -> ServoError:
        if miss == CORRUPT:
            return corrupt_error(self, servo_id, what, count=count)
        return timeout_error(self, servo_id, what, count=count)

    def hardware_error(self, servo_id: int, bits: int | None = None) -> ServoHardwareError:
        """The exception naming the servo's hardware error (2.0: its Hardware Error Status, read;
        1.0: the condition bits of its last status packet)."""
        return self._hardware_error(self, servo_id, bits)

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
        port.drop_unread()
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
        except PORT_FAILURES as err:
            raise self.vanished(err) from err
        self._unsettled = False

    def _transact(self, servo_id: int, instruction: int, params: bytes, reply_params: int, what: str, *,
                  alert_ok: bool) -> Status:
        """One addressed request and its checked status packet. The timeout is the SDK's: the
        status packet's bytes (plus the data of a READ), 2 latencies and the margin."""
        if self._unsettled:
            self._drain()
        rules = self.rules
        start_s = self._clock()
        self.send_packet(rules.packet(servo_id, instruction, params), f"{what} to {self.who(servo_id)}")
        self._port.setPacketTimeout(rules.status_bytes + (reply_params if instruction == rules.READ else 0))
        replies = self.receive([servo_id], rules.status_bytes + reply_params)
        status = replies.statuses.get(servo_id)
        if status is None:
            self._unsettled = True
            raise self.miss_error(servo_id, replies.missed[servo_id] or CORRUPT, what)
        got = len(status.params)
        if got != reply_params and not (got == 0 and status.error & ~rules.alert_bits):
            self._unsettled = True
            self.counter(servo_id).crc_errors += 1
            raise ServoCorruptError(f"{self.who(servo_id)}: the reply to {what} was not its answer "
                                    f"({got} parameter bytes, expected {reply_params}): a stray packet",
                                    servo_id)
        self.transport.note_round_trip((self._clock() - start_s) * 1000.0)
        self.check_status(servo_id, status.error, what, alert_ok=alert_ok)
        return status

    # ------------------------------------------------------------------ instructions
    def ping(self, servo_id: int, *, retries: int = 0) -> int:
        """PING: the model number (a 1.0 PING reply has none: it is READ from address 0).
        ServoTimeoutError when nothing answers."""
        rules = self.rules

        def attempt():
            status = self._transact(servo_id, rules.PING, b"", rules.ping_params, "PING", alert_ok=True)
            if rules.ping_reads_model:
                status = self._transact(servo_id, rules.READ, rules.read_params(0, 2), 2, "READ Model Number",
                                        alert_ok=True)
            return status.params[0] | status.params[1] << 8
        return self._retrying(servo_id, retries, attempt)

    def read_raw(self, servo_id: int, address: int, length: int, what: str, *,
                 retries: int = 0, alert_ok: bool = False) -> tuple[list[int], bool]:
        """READ `length` bytes: (data, the servo reports a hardware condition)."""
        rules = self.rules

        def attempt():
            status = self._transact(servo_id, rules.READ, rules.read_params(address, length), length, what,
                                    alert_ok=alert_ok)
            if len(status.params) != length:
                self.counter(servo_id).crc_errors += 1
                raise ServoCorruptError(f"{self.who(servo_id)}: reply to {what} carried {len(status.params)} "
                                        f"bytes, expected {length}", servo_id)
            return list(status.params), bool(status.error & rules.alert_bits)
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
        """WRITE; its status is checked unless the servo's Status Return Level is below 2."""
        what = f"WRITE {reg.name} = {value}"
        try:
            data = reg.pack(value)
        except ValueError as err:
            raise ServoError(f"{self.who(servo_id)}: {what}: {err}", servo_id) from None
        rules = self.rules
        params = rules.write_params(reg.address, data)
        if self.status_levels.get(servo_id, 2) < 2:      # no status packet will come
            self.send_packet(rules.packet(servo_id, rules.WRITE, params), what)
            return
        self._retrying(servo_id, retries,
                       lambda: self._transact(servo_id, rules.WRITE, params, 0, what, alert_ok=alert_ok))

    def sync_write(self, reg: Register, values: dict[int, int]) -> None:
        """SYNC_WRITE one register of several servos (no reply: nothing to check but the port)."""
        data = {servo_id: reg.pack(value) for servo_id, value in values.items()}
        self.send_packet(self.rules.sync_write_packet(reg.address, reg.size, data), f"SYNC_WRITE {reg.name}")

    def reboot(self, servo_id: int) -> None:
        """REBOOT (2.0); UsageError on Protocol 1.0, which has none."""
        if not self.rules.reboot:
            # an ID the configuration does not name may be any servo: only the bus is known to speak 1.0
            who = (f"{self.who(servo_id)} speaks" if servo_id in self._names
                   else f"servo {servo_id} is not in the configuration; this bus speaks")
            raise UsageError(f"{who} Dynamixel Protocol 1.0, which has no REBOOT instruction: "
                             "power-cycle the servo (unplug its power for a second) to clear a hardware error")
        self._transact(servo_id, self.rules.REBOOT, b"", 0, "REBOOT", alert_ok=True)

    # ------------------------------------------------------------------ reads of many servos
    def sync_read(self, block: Block, servo_ids: Iterable[int], *,
                  deadline_s: float | None = None) -> tuple[dict, dict]:
        """`block` of each servo: `(replies, failures)` (`GroupReads.read`)."""
        return self.group.read(block, list(servo_ids), deadline_s)

    def sync_write_then_read(self, reg: Register, values: dict[int, int], block: Block,
                             servo_ids: Iterable[int]) -> None:
        """SYNC_WRITE `reg` of several servos and the read of `block` in ONE write; collect the
        replies with `collect_sync_read()` (`GroupReads`)."""
        self.send_request(self.write_then_read_request(reg, values, block, servo_ids))

    def write_then_read_request(self, reg: Register, values: dict[int, int], block: Block,
                                servo_ids: Iterable[int]) -> WriteThenRead:
        """The bytes of `sync_write_then_read`, built but not sent."""
        data = {servo_id: reg.pack(value) for servo_id, value in values.items()}
        return self.group.request(reg.address, reg.size, data, reg.name, block, tuple(servo_ids))

    def send_request(self, request: WriteThenRead) -> None:
        """Transmit a request built by `write_then_read_request` (or `group.request`)."""
        self.group.send(request)

    def collect_sync_read(self, deadline_s: float | None = None) -> tuple[dict, dict]:
        """The `(replies, failures)` of the read sent by `send_request`, needed by `deadline_s`."""
        return self.group.collect(deadline_s)

    @property
    def read_outstanding_since_s(self) -> float | None:
        """The transport's clock when the outstanding read was sent (None: none)."""
        return self.group.outstanding_since_s

    # ------------------------------------------------------------------ who is there
    def broadcast_ping(self, garbled: list[bytes] | None = None) -> dict[int, tuple[int, int]]:
        """Every servo that answers a broadcast PING: id -> (model number, firmware version).
        Protocol 1.0 has none: every ID is pinged (`ping_each`). `garbled` collects the bytes that
        came back but framed no reply (noise, or several servos answering as one ID)."""
        rules = self.rules
        if not rules.broadcast_ping:
            return self.ping_each(range(0, 0xFE))
        self.send_packet(rules.packet(rules.broadcast_id, rules.PING), "broadcast PING")
        port = self._port
        wait_ms = BROADCAST_WAIT_IDS * ((rules.status_bytes + rules.ping_params) * port.tx_time_per_byte + 3.0) + 16.0
        port.setPacketTimeoutMillis(wait_ms)     # the SDK's wait for every ID's reply
        buf = b""
        try:
            while not port.isPacketTimeout():
                buf += port.readPort(4096)
        except PORT_FAILURES as err:
            raise self.vanished(err) from err
        found = {}
        while buf:       # a corrupt reply among good ones leaves those usable
            used, item = rules.decode(buf)
            if not used:
                break
            buf = buf[used:]
            if isinstance(item, Status) and len(item.params) == rules.ping_params:
                found[item.servo_id] = (item.params[0] | item.params[1] << 8, item.params[2])
            elif isinstance(item, Corrupt) and garbled is not None:
                garbled.append(item.data)
        return found

    def ping_each(self, servo_ids: Iterable[int], retries: int = 0,
                  garbled: set[int] | None = None) -> dict[int, tuple[int, int]]:
        """PING each ID (one packet timeout per silent ID; with `retries`, re-sent for the retry
        window): id -> (model number, firmware version). A servo that answered its PING is asked
        for its firmware patiently (a lost reply then must not hide it). `garbled` collects the
        IDs whose reply came back corrupt (several servos answering as one, or noise)."""
        found = {}
        for sid in servo_ids:
            try:
                number = self.ping(sid, retries=retries)
                address = self.registers(sid)["Firmware Version"].address
                data, _ = self.read_raw(sid, address, 1, "READ Firmware Version", alert_ok=True, retries=2)
            except ServoTimeoutError:
                # Nothing came: no need to wait for the line to go quiet (a reply this late would
                # carry another ID, which is skipped while the next one's is awaited).
                self._unsettled = False
                continue
            except ServoCorruptError:
                if garbled is not None:
                    garbled.add(sid)
                continue
            except ServoStatusError:
                continue
            found[sid] = (number, data[0])
        return found
