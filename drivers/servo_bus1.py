"""Protocol 1.0 instructions (AX / MX on 1.0 firmware), with the SDK's results turned into exceptions.

`ServoBus1` is `ServoBus` (the same counters, retries, draining of late replies, `is_using`
repair and port-failure handling) on the SDK's `Protocol1PacketHandler`, with what differs:

- Packets: `FF FF ID LEN INST PARAMS CHECKSUM`, LEN = params + 2, checksum = ~sum; READ and WRITE
  take a one-byte address (and READ a one-byte length). PING has no reply parameters: the model
  number is READ from address 0 (as the SDK's own `ping` does).
- The status error byte is a set of condition bits, not an error number:
      voltage (0), overheating (2), overload (5)  -> ServoHardwareError (the servo's condition;
                                                     `alert_ok` reads go on and report it)
      checksum (4)                                -> ServoCorruptError (our packet was garbled:
                                                     counted as a CRC error and re-sent)
      angle limit (1), range (3), instruction (6) -> ServoStatusError (error_number = the bits)
- There is no SYNC_READ, no BULK_WRITE, no broadcast PING and no REBOOT (the SDK returns
  COMM_NOT_AVAILABLE for them): `sync_read` is individual READs (AX) or one BULK_READ (MX, whose
  replies come in the order of its list), `ping_each` replaces the broadcast PING, `reboot` is
  refused with the advice to power-cycle.
- Status Return Level (16) below 2 means WRITEs get no status packet: `status_levels[id]` (set by
  whoever read it) makes `write` send without waiting for one.
"""
from __future__ import annotations

from typing import Iterable

from dynamixel_sdk import COMM_SUCCESS, INST_BULK_READ, INST_PING, INST_READ, INST_SYNC_WRITE, INST_WRITE

from .errors import (
    PortError,
    ServoCorruptError,
    ServoError,
    ServoHardwareError,
    ServoStatusError,
    ServoTimeoutError,
    UsageError,
)
from .protocol1_models import CHECKSUM_BIT, HARDWARE_BITS, error_names
from .registers import Block, Register
from .servo_bus import _PORT_FAILURES, HARDWARE_READ_RETRIES, ServoBus

BROADCAST_ID = 0xFE
_GENERIC1 = "AX-12A"     # register layout for IDs of unknown model (the common AX/MX addresses)


def _packet(servo_id: int, instruction: int, params: list[int]) -> list[int]:
    """An instruction packet without its checksum (the SDK's txPacket adds it)."""
    return [0xFF, 0xFF, servo_id, len(params) + 2, instruction, *params, 0]


def instruction_packet(servo_id: int, instruction: int, params: list[int]) -> bytes:
    """An instruction packet with its checksum, ready for the wire."""
    packet = _packet(servo_id, instruction, params)
    packet[-1] = ~sum(packet[2:-1]) & 0xFF
    return bytes(packet)


class ServoBus1(ServoBus):
    """Protocol 1.0 instructions on one open transport (opened with `protocol=1`)."""

    protocol = 1

    def __init__(self, transport, names: dict[int, str] | None = None, models: dict[int, str] | None = None):
        super().__init__(transport, names, models)
        self.status_levels: dict[int, int] = {}     # Status Return Level per ID, when known
        self.last_error: dict[int, int] = {}        # the error byte of each servo's last status

    def registers(self, servo_id: int):
        from .registers import registers_for

        return registers_for(self._models.get(servo_id, _GENERIC1))

    # ------------------------------------------------------------------ results -> exceptions
    def _raise_for(self, result: int, error: int, servo_id: int, what: str, *,
                   alert_ok: bool = False, count: bool = True) -> None:
        if result == COMM_SUCCESS:
            self.last_error[servo_id] = error
            if error & CHECKSUM_BIT:
                if count:
                    self.counter(servo_id).crc_errors += 1
                raise ServoCorruptError(f"{self.who(servo_id)}: it received {what} with a bad checksum "
                                        "(noise on the bus)", servo_id)
            if error & HARDWARE_BITS and not alert_ok:
                raise self.hardware_error(servo_id, error)
            refused = error & ~(HARDWARE_BITS | CHECKSUM_BIT)
            if refused:
                raise ServoStatusError(f"{self.who(servo_id)}: {what} failed: {', '.join(error_names(refused))} "
                                       f"error (status bits 0x{refused:02X})", servo_id, refused)
            return
        super()._raise_for(result, 0, servo_id, what, alert_ok=alert_ok, count=count)

    def hardware_error(self, servo_id: int, bits: int | None = None) -> ServoHardwareError:
        """The exception naming the hardware condition bits of the servo's last status packet
        (Protocol 1.0 has no Hardware Error Status register: the error byte is the status)."""
        bits = (self.last_error.get(servo_id, 0) if bits is None else bits) & HARDWARE_BITS
        names = error_names(bits) or ("unknown",)
        states = {0: "the servo disabled its torque (its Shutdown register selects this condition); ",
                  1: "its torque is still on; "}
        try:
            state = states.get(self.read(servo_id, self.registers(servo_id)["Torque Enable"], alert_ok=True,
                                         retries=HARDWARE_READ_RETRIES), "")
        except ServoError:
            state = ""
        return ServoHardwareError(
            f"{self.who(servo_id)}: hardware error: {', '.join(names)}; {state}fix the cause (let it cool, "
            f"lower the load, check the supply), then `pantilt torque on`; Protocol 1.0 has no REBOOT: "
            f"power-cycle the servo if the condition stays", servo_id, bits, names)

    # ------------------------------------------------------------------ addressed requests
    def _transact(self, servo_id: int, instruction: int, params: list[int], reply_params: int,
                  what: str) -> tuple[list[int], int, int]:
        """One addressed request and its status packet: `(reply parameters, result, error)`; a
        reply whose length does not fit the request is a stray packet (ServoCorruptError)."""
        if self._unsettled:
            self._drain()
        start_s = self._clock()
        rx, result, error = self._call(self._ph.txRxPacket, self._port, _packet(servo_id, instruction, params))
        if result != COMM_SUCCESS:
            self._unsettled = True
            return [], result, 0
        got = rx[3] - 2
        if got != reply_params and not (got == 0 and error):
            self._unsettled = True
            self.counter(servo_id).crc_errors += 1
            raise ServoCorruptError(f"{self.who(servo_id)}: the reply to {what} was not its answer "
                                    f"({got} parameter bytes, expected {reply_params}): a stray packet", servo_id)
        self.transport.note_round_trip((self._clock() - start_s) * 1000.0)
        return list(rx[5:5 + got]), result, error

    def ping(self, servo_id: int, *, retries: int = 0) -> int:
        """PING, then READ Model Number (a 1.0 PING reply carries no parameters): the model number."""
        def attempt():
            _, result, error = self._transact(servo_id, INST_PING, [], 0, "PING")
            self._raise_for(result, error, servo_id, "PING", alert_ok=True)
            data, result, error = self._transact(servo_id, INST_READ, [0, 2], 2, "READ Model Number")
            self._raise_for(result, error, servo_id, "READ Model Number", alert_ok=True)
            return data[0] | data[1] << 8
        return self._retrying(servo_id, retries, attempt)

    def read_raw(self, servo_id: int, address: int, length: int, what: str, *,
                 retries: int = 0, alert_ok: bool = False) -> tuple[list[int], bool]:
        """READ `length` bytes: (data, a hardware condition bit is set)."""
        def attempt():
            data, result, error = self._transact(servo_id, INST_READ, [address, length], length, what)
            self._raise_for(result, error, servo_id, what, alert_ok=alert_ok)
            if len(data) != length:
                self.counter(servo_id).crc_errors += 1
                raise ServoCorruptError(f"{self.who(servo_id)}: reply to {what} carried {len(data)} bytes, "
                                        f"expected {length}", servo_id)
            return data, bool(error & HARDWARE_BITS)
        return self._retrying(servo_id, retries, attempt)

    def write(self, servo_id: int, reg: Register, value: int, *, retries: int = 0,
              alert_ok: bool = False) -> None:
        """WRITE; its status is checked unless the servo's Status Return Level is below 2."""
        what = f"WRITE {reg.name} = {value}"
        try:
            data = reg.to_bytes(value)
        except ValueError as err:
            raise ServoError(f"{self.who(servo_id)}: {what}: {err}", servo_id) from None
        if self.status_levels.get(servo_id, 2) < 2:      # no status packet will come
            self._send_only(_packet(servo_id, INST_WRITE, [reg.address, *data]), what)
            return

        def attempt():
            _, result, error = self._transact(servo_id, INST_WRITE, [reg.address, *data], 0, what)
            self._raise_for(result, error, servo_id, what, alert_ok=alert_ok)
        self._retrying(servo_id, retries, attempt)

    def _send_only(self, packet: list[int], what: str) -> None:
        result = self._call(self._ph.txPacket, self._port, packet)
        if result != COMM_SUCCESS:
            raise PortError(f"could not send {what} on {self.transport.path}: {self._ph.getTxRxResult(result)}")

    def sync_write(self, reg: Register, values: dict[int, int]) -> None:
        """SYNC_WRITE one register of several servos (no reply)."""
        self.sync_write_data(reg.address, reg.size, {sid: reg.to_bytes(value) for sid, value in values.items()},
                             reg.name)

    def sync_write_data(self, address: int, length: int, data: dict[int, list[int]], what: str) -> None:
        """SYNC_WRITE `length` bytes at `address` to each servo (`data[id]`, already encoded)."""
        self.send_packet(self.sync_write_packet(address, length, data), f"SYNC_WRITE {what}")

    @staticmethod
    def sync_write_packet(address: int, length: int, data: dict[int, list[int]]) -> bytes:
        params = [address, length]
        for servo_id, values in data.items():
            params.append(servo_id)
            params.extend(values)
        return instruction_packet(BROADCAST_ID, INST_SYNC_WRITE, params)

    def send_packet(self, packet: bytes, what: str) -> None:
        """Write a ready packet (no reply expected), after the replies of an outstanding read."""
        self._settle_outstanding()
        if self._port.is_using:
            self._port.is_using = False
        self.last_tx_s = self._clock()
        port = self._port
        try:
            port.clearPort()
            written = port.writePort(packet)
        except _PORT_FAILURES as err:
            raise self._vanished(err) from err
        if written != len(packet):
            raise PortError(f"could not send {what} on {self.transport.path}")

    # ------------------------------------------------------------------ the per-tick read
    def send_goals_with_read(self, goal_packet: bytes, block: Block, servo_ids: Iterable[int]) -> None:
        """Transmit a SYNC_WRITE (built by `sync_write_packet`) and the tick's first read request in
        ONE write (the BULK_READ of MX servos, else the READ of the first AX servo): half duplex
        allows it, the SYNC_WRITE has no reply. `collect_sync_read` receives the replies."""
        ids = list(servo_ids)
        bulk = self._bulk_capable(ids)
        read = self._bulk_packet(block, ids) if bulk else instruction_packet(ids[0], INST_READ,
                                                                           [block.address, block.length])
        self._settle_outstanding()
        packets = goal_packet + read
        self.send_packet(packets, "SYNC_WRITE + read")
        start = self.last_tx_s
        replies = len(ids) if bulk else 1
        port = self._port
        port.setPacketTimeout((6 + block.length) * replies + len(packets))
        self._expect_replies(start, (6 + block.length) * replies + len(packets))
        self._outstanding = (block, ids, start)

    def collect_sync_read(self, deadline_s: float | None = None) -> tuple[dict, dict]:
        """The `(replies, failures)` of the block read begun by `send_goals_with_read`."""
        outstanding, self._outstanding = self._outstanding, None
        if outstanding is None:
            raise ServoError("no read is outstanding (call send_goals_with_read first)")
        block, ids, start = outstanding
        self._port.wait_for_replies_by(deadline_s)
        if self._bulk_capable(ids):
            return self._bulk_rx(block, ids, start)
        replies: dict = {}
        failures: dict = {}
        first = ids[0]
        try:
            data, result, error = self._call(self._ph.readRx, self._port, first, block.length)
            self._check_read(first, result, error, data, block)
            replies[first] = (block.decode(data), bool(error & HARDWARE_BITS))
            self.transport.note_round_trip((self._clock() - start) * 1000.0)
        except (ServoTimeoutError, ServoCorruptError) as err:
            self._unsettled = True
            failures[first] = err
        more, more_failures = self.sync_read(block, ids[1:], deadline_s=deadline_s)
        replies.update(more)
        failures.update(more_failures)
        return replies, failures

    def _settle_outstanding(self) -> None:
        # Half duplex: the replies of a read sent with the goals are received (and dropped) before
        # anything else is sent.
        if self._outstanding is None:
            return
        block, ids, _ = self._outstanding
        self._outstanding = None
        for sid in ids if self._bulk_capable(ids) else ids[:1]:
            _, result, _ = self._call(self._ph.readRx, self._port, sid, block.length)
            if result != COMM_SUCCESS:
                self._unsettled = True      # the next addressed request drains the line first
                return

    def _check_read(self, servo_id: int, result: int, error: int, data: list, block: Block) -> None:
        what = self._read_what(block)
        self._raise_for(result, error, servo_id, what, alert_ok=True)
        if len(data) != block.length:
            self.counter(servo_id).crc_errors += 1
            raise ServoCorruptError(f"{self.who(servo_id)}: reply to {what} carried {len(data)} bytes, "
                                    f"expected {block.length}", servo_id)

    def sync_read(self, block: Block, servo_ids: Iterable[int], *,
                  deadline_s: float | None = None) -> tuple[dict, dict]:
        """`block` of each servo, as `ServoBus.sync_read` returns it: `(replies, failures)`,
        `replies[id] = (values by register name, hardware condition bit set)`.

        MX models: one BULK_READ (replies in the order of `servo_ids`; after a missing one the
        rest are unknown, None in `failures`). AX: one READ each (AX has no BULK_READ).
        `deadline_s` bounds the waits (the transport's clock)."""
        ids = list(servo_ids)
        if self._bulk_capable(ids):
            return self._bulk_read(block, ids, deadline_s)
        replies: dict = {}
        failures: dict = {}
        what = self._read_what(block)
        for sid in ids:
            try:
                data, alert = self._read_by(sid, block, what, deadline_s)
            except (ServoTimeoutError, ServoCorruptError) as err:
                failures[sid] = err
                continue
            replies[sid] = (block.decode(data), alert)
        return replies, failures

    def _read_by(self, servo_id: int, block: Block, what: str, deadline_s: float | None) -> tuple[list[int], bool]:
        """One READ of `block`, waited for as `LockingPortHandler.wait_for_replies_by` decides."""
        port = self._port
        self._expect_replies(self._clock(), 8 + 6 + block.length)
        port.wait_for_replies_by(deadline_s)
        return self.read_raw(servo_id, block.address, block.length, what, alert_ok=True)

    def _bulk_capable(self, ids: list[int]) -> bool:
        return bool(ids) and all(self.registers(sid).model_name.startswith("MX") for sid in ids)

    @staticmethod
    def _bulk_packet(block: Block, ids: list[int]) -> bytes:
        params = [0x00]
        for sid in ids:
            params += [block.length, sid, block.address]
        return instruction_packet(BROADCAST_ID, INST_BULK_READ, params)

    def _bulk_read(self, block: Block, ids: list[int], deadline_s: float | None) -> tuple[dict, dict]:
        if self._unsettled:
            self._drain()
        packet = self._bulk_packet(block, ids)
        self.send_packet(packet, "BULK_READ")
        start = self.last_tx_s
        port = self._port
        port.setPacketTimeout((6 + block.length) * len(ids))
        if deadline_s is not None:
            port.packet_timeout = min(port.packet_timeout, max(0.0, (deadline_s - start) * 1000.0))
        port.last_timeout_ms = port.packet_timeout
        self._expect_replies(start, (6 + block.length) * len(ids) + len(packet))
        port.wait_for_replies_by(deadline_s)
        return self._bulk_rx(block, ids, start)

    def _bulk_rx(self, block: Block, ids: list[int], start: float) -> tuple[dict, dict]:
        what = f"BULK_READ {self._read_what(block).removeprefix('READ ')}"
        replies: dict = {}
        failures: dict = {}
        for sid in ids:
            if failures:               # the next servo answers after this one: unknown, not blamed
                failures[sid] = None
                continue
            data, result, error = self._call(self._ph.readRx, self._port, sid, block.length)
            try:
                self._raise_for(result, error, sid, what, alert_ok=True)
                if len(data) != block.length:
                    self.counter(sid).crc_errors += 1
                    raise ServoCorruptError(f"{self.who(sid)}: reply to {what} carried {len(data)} bytes, "
                                            f"expected {block.length}", sid)
            except (ServoTimeoutError, ServoCorruptError) as err:
                failures[sid] = err
                continue
            replies[sid] = (block.decode(data), bool(error & HARDWARE_BITS))
        if failures:
            self._unsettled = True
        else:
            self.transport.note_round_trip((self._clock() - start) * 1000.0)
        return replies, failures

    @staticmethod
    def _read_what(block: Block) -> str:
        return f"READ {block.registers[0].name}..{block.registers[-1].name}"

    # ------------------------------------------------------------------ what 1.0 lacks
    def reboot(self, servo_id: int) -> None:
        # an ID the configuration does not name may be any servo: only the bus is known to speak 1.0
        who = (f"{self.who(servo_id)} speaks" if servo_id in self._names
               else f"servo {servo_id} is not in the configuration; this bus speaks")
        raise UsageError(f"{who} Dynamixel Protocol 1.0, which has no REBOOT instruction: "
                         "power-cycle the servo (unplug its power for a second) to clear a hardware error")

    def broadcast_ping(self) -> dict[int, tuple[int, int]]:
        """Protocol 1.0 has no broadcast PING: every ID is pinged (`ping_each`)."""
        return self.ping_each(range(0, 0xFE))

    def ping_each(self, servo_ids: Iterable[int], retries: int = 0) -> dict[int, tuple[int, int]]:
        """PING each ID (one packet timeout per silent ID; with `retries`, re-sent for the retry
        window): id -> (model number, firmware version). A servo that answered its PING is asked
        for its firmware patiently (a lost reply then must not hide it)."""
        found = {}
        for sid in servo_ids:
            try:
                number = self.ping(sid, retries=retries)
                data, _ = self.read_raw(sid, 2, 1, "READ Firmware Version", alert_ok=True, retries=2)
            except ServoTimeoutError:
                # Nothing came: no need to wait for the line to go quiet (a reply this late would
                # carry another ID, which the SDK skips while it waits for the next one's).
                self._unsettled = False
                continue
            except (ServoCorruptError, ServoStatusError):
                continue
            found[sid] = (number, data[0])
        return found

