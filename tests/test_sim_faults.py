"""Fault injection: lost, corrupted, noisy and late replies, wire timing, scheduled servo faults."""
import time

import pytest
from dynamixel_sdk import COMM_RX_CORRUPT, COMM_RX_TIMEOUT, COMM_SUCCESS, GroupSyncRead, GroupSyncWrite

from pantilt.sim.bus import SimBus
from pantilt.sim.faults import FaultConfig, FaultSpecError, ScheduledFault, parse_fault_spec
from pantilt.sim.servo import ServoSpec
from pantilt.sim.testing import SdkClient

RDT, TORQUE, HW_ERROR = 9, 64, 70


def _fast(sdk, *ids):
    for sid in ids:
        assert sdk.ph.write1ByteTxRx(sdk.port, sid, RDT, 0) == (COMM_SUCCESS, 0)


def _ping_results(sdk, n, sid=1):
    return [sdk.ph.ping(sdk.port, sid)[1] for _ in range(n)]


def test_drop_rate_is_settable_at_run_time():
    with SimBus([ServoSpec(1)]) as bus, SdkClient(bus.port_path) as sdk:
        _fast(sdk, 1)
        bus.faults.drop_rate = 1.0
        assert _ping_results(sdk, 3) == [COMM_RX_TIMEOUT] * 3
        bus.faults.drop_rate = 0.0
        assert _ping_results(sdk, 3) == [COMM_SUCCESS] * 3


@pytest.mark.slow   # about a second or more of emulator time or examples
def test_partial_drop_rate_loses_about_that_fraction():
    n, rate = 100, 0.1
    with SimBus([ServoSpec(1)], faults=FaultConfig(drop_rate=rate, seed=3)) as bus, \
            SdkClient(bus.port_path) as sdk:
        sdk.ph.write1ByteTxOnly(sdk.port, 1, RDT, 0)
        results = _ping_results(sdk, n)
        lost = results.count(COMM_RX_TIMEOUT)
        assert set(results) <= {COMM_SUCCESS, COMM_RX_TIMEOUT}
    # the same seed's draws, one a reply: the replies the emulator dropped (a loaded machine can
    # only add to them, a reply that came too late for the SDK), about 10 % of them
    replay = FaultConfig(drop_rate=rate, seed=3)
    dropped = sum(replay.mangle(b"reply") is None for _ in range(n))
    low, high = _binomial_bounds(n, rate)           # 0..27 of 100
    assert low <= dropped <= high and dropped >= 3
    assert dropped <= lost <= high, f"{lost} of {n} replies lost at drop-rate {rate}, {dropped} dropped"


def _binomial_bounds(n: int, rate: float) -> tuple[float, float]:
    """The counts a seeded binomial(n, rate) draw falls outside with probability 1e-6 (scipy)."""
    from scipy.stats import binom

    return binom.interval(1 - 1e-6, n, rate)


REPLY = bytes.fromhex("FF FF FD 00 01 07 00 55 00 06 04 26 65 5D")    # a 14-byte status packet


@pytest.mark.slow      # over a second of CPU: `make test` runs it, `make test-fast` does not
@pytest.mark.parametrize("seed", [1, 7])
def test_each_fault_rate_gives_that_fraction_within_binomial_bounds(seed):
    n, rate = 5000, 0.1
    dropped = FaultConfig(drop_rate=rate, seed=seed)
    lost = sum(dropped.mangle(REPLY) is None for _ in range(n))
    low, high = _binomial_bounds(n, rate)                     # 10 %: 399..607 of 5000
    assert low <= lost <= high, f"drop-rate {rate}: {lost} of {n} replies lost"

    corrupt = FaultConfig(corrupt_rate=rate, seed=seed)       # per byte
    changed = 0
    for _ in range(n // len(REPLY) * 10):
        out = corrupt.mangle(REPLY)
        assert out is not None and len(out) == len(REPLY)
        changed += sum(a != b for a, b in zip(out, REPLY))
    low, high = _binomial_bounds(n // len(REPLY) * 10 * len(REPLY), rate)
    assert low <= changed <= high, f"corrupt-rate {rate}: {changed} bytes changed"

    garbage = FaultConfig(garbage_rate=rate, seed=seed)
    extra = [len(out) - len(REPLY) for out in (garbage.mangle(REPLY) for _ in range(n))]
    prefixed = [k for k in extra if k]
    low, high = _binomial_bounds(n, rate)
    assert low <= len(prefixed) <= high, f"garbage-rate {rate}: {len(prefixed)} of {n} replies prefixed"
    assert set(prefixed) == set(range(1, 9))                  # 1..8 bytes each time, all of them seen
    assert all(out.endswith(REPLY) for out in (garbage.mangle(REPLY) for _ in range(200)))


class _RecordingFaults(FaultConfig):
    """FaultConfig that remembers, per reply, whether its mangling changed the bytes."""

    def __init__(self, **kw):
        super().__init__(**kw)
        self.altered: list[bool] = []

    def mangle(self, reply):
        out = super().mangle(reply)
        self.altered.append(out != reply)
        return out


@pytest.mark.slow   # about a second or more of emulator time or examples
def test_corrupted_replies_never_pass_the_sdk_crc_check():
    faults = _RecordingFaults(seed=1)
    with SimBus([ServoSpec(1)], faults=faults) as bus, SdkClient(bus.port_path) as sdk:
        _fast(sdk, 1)
        faults.altered.clear()
        faults.corrupt_rate = 0.03        # ~1 reply in 3 gets a flipped byte: most keep their header
        results = _ping_results(sdk, 60)
        deadline = time.monotonic() + 10.0                      # however late the emulator thread runs
        while len(faults.altered) < len(results) and time.monotonic() < deadline:
            time.sleep(0.01)
        intact = faults.altered[:len(results)].count(False)
        assert set(results) <= {COMM_SUCCESS, COMM_RX_CORRUPT, COMM_RX_TIMEOUT}
        assert results.count(COMM_RX_CORRUPT) >= 3              # corrupted replies did arrive, and were caught
        assert results.count(COMM_SUCCESS) <= intact            # no altered reply passed the CRC check
        assert results.count(COMM_SUCCESS) >= 3                 # the intact ones still pass
        bus.faults.corrupt_rate = 0.0
        assert _ping_results(sdk, 1) == [COMM_SUCCESS]


def test_garbage_before_replies_is_skipped_by_the_sdk():
    with SimBus([ServoSpec(1)], faults=FaultConfig(garbage_rate=1.0, seed=5)) as bus, \
            SdkClient(bus.port_path) as sdk:
        results = _ping_results(sdk, 20)
        assert results.count(COMM_SUCCESS) >= 18   # random noise can, rarely, fake a header
        bus.faults.garbage_rate = 0.0
        sdk.port.ser.reset_input_buffer()
        sdk.port.ser.write(bytes.fromhex("FF FF FD 00 01 03 00 01 19 4E"))
        reply, deadline = b"", time.monotonic() + 5.0    # however late the emulator thread runs
        while len(reply) < 4 and time.monotonic() < deadline:
            reply += sdk.port.ser.read(100)
            time.sleep(0.005)
        assert reply[:4] == b"\xff\xff\xfd\x00"             # clean again: header first


def test_same_seed_same_faults():
    a, b = FaultConfig(drop_rate=0.3, corrupt_rate=0.1, seed=42), FaultConfig(drop_rate=0.3, corrupt_rate=0.1, seed=42)
    reply = bytes(range(20))
    assert [a.mangle(reply) for _ in range(50)] == [b.mangle(reply) for _ in range(50)]


def _answered_ping_s(sdk, tries=10):
    """Seconds a successful PING took. The SDK's own timeout (~34 ms) can run out on a loaded
    machine with a 20 ms latency: such a try is dropped, its late reply flushed, and PING sent again."""
    for _ in range(tries):
        t0 = time.perf_counter()
        if sdk.ph.ping(sdk.port, 1)[1] == COMM_SUCCESS:
            return time.perf_counter() - t0
        time.sleep(0.2)
        sdk.port.clearPort()
    raise AssertionError(f"no PING answered in {tries} tries")


class _PlannedDelays:
    """Records, for every reply the emulator sends, when it was due after its request was read
    (`due - rx_time`): the emulator's own plan, which no load on the machine changes."""

    def __init__(self, monkeypatch, bus):
        import pantilt.sim.bus as sim_bus

        self.delays_s: list[float] = []
        self._rx_s: list[float] = []
        original_send, original_sleep = bus._send, sim_bus._sleep_until

        def send(replies, rx_time, request_end):
            self._rx_s.append(rx_time)
            original_send(replies, rx_time, request_end)

        def sleep_until(due_s):
            self.delays_s.append(due_s - self._rx_s[-1])
            original_sleep(due_s)

        monkeypatch.setattr(bus, "_send", send)
        monkeypatch.setattr(sim_bus, "_sleep_until", sleep_until)


def test_latency_and_wire_timing_delay_replies_by_exactly_that_much(monkeypatch):
    # at least the delay on the client's clock, and planned at exactly that delay (no more)
    with SimBus([ServoSpec(1)], faults=FaultConfig(latency_ms=20)) as bus, SdkClient(bus.port_path) as sdk:
        _fast(sdk, 1)
        planned = _PlannedDelays(monkeypatch, bus)
        assert _answered_ping_s(sdk) >= 0.020
        assert planned.delays_s and planned.delays_s == pytest.approx([0.020] * len(planned.delays_s), abs=1e-9)
    monkeypatch.undo()
    byte_s = 10 / 57600
    with SimBus([ServoSpec(1)], wire_timing=True, baud_rate=57600) as bus, \
            SdkClient(bus.port_path, 57600) as sdk:
        _fast(sdk, 1)
        planned = _PlannedDelays(monkeypatch, bus)
        assert _answered_ping_s(sdk) >= (10 + 14) * byte_s    # request + status bytes
        assert planned.delays_s and planned.delays_s == pytest.approx([24 * byte_s] * len(planned.delays_s),
                                                                       abs=1e-9)


def test_sync_write_holds_the_wire_before_the_next_sync_read():
    # The wire is busy for requests that get no reply too: a SYNC_WRITE sent just before a
    # SYNC_READ delays its replies by its own bytes. Byte counts from the protocol (e-Manual):
    # SYNC_WRITE of 2 x 4 bytes = 14 + 2 x 5 = 24, SYNC_READ of 2 IDs = 16, each 4-byte reply = 15.
    baud = 9600                                   # 1.04 ms a byte: far above scheduling noise
    byte_s = 10 / baud
    with SimBus([ServoSpec(1), ServoSpec(2)], wire_timing=True, baud_rate=baud) as bus, \
            SdkClient(bus.port_path, baud) as sdk:
        _fast(sdk, 1, 2)
        writer = GroupSyncWrite(sdk.port, sdk.ph, 116, 4)            # Goal Position
        reader = GroupSyncRead(sdk.port, sdk.ph, 132, 4)             # Present Position
        for sid in (1, 2):
            writer.addParam(sid, (2048).to_bytes(4, "little"))
            reader.addParam(sid)
        time.sleep(0.2)                            # the setup traffic is off the wire
        t0 = time.perf_counter()
        assert reader.txRxPacket() == COMM_SUCCESS
        alone_s = time.perf_counter() - t0
        time.sleep(0.2)
        t0 = time.perf_counter()
        assert writer.txPacket() == COMM_SUCCESS
        assert reader.txRxPacket() == COMM_SUCCESS
        both_s = time.perf_counter() - t0
    assert alone_s >= (16 + 2 * 15) * byte_s
    assert both_s >= (24 + 16 + 2 * 15) * byte_s   # 73 ms; without the SYNC_WRITE's bytes 48 ms


def test_scheduled_unplug_and_overload_added_at_run_time():
    with SimBus([ServoSpec(1), ServoSpec(2)]) as bus, SdkClient(bus.port_path) as sdk:
        _fast(sdk, 1, 2)
        assert sdk.ph.write1ByteTxRx(sdk.port, 2, TORQUE, 1) == (COMM_SUCCESS, 0)
        assert _ping_results(sdk, 1, 1) == [COMM_SUCCESS]
        at_s = time.monotonic() - bus.start_time + 0.1          # schedule times count from bus start
        bus.faults.scheduled += [ScheduledFault("unplug", 1, at_s), parse_fault_spec(f"overload:2@{at_s}")]
        time.sleep(max(0.0, bus.start_time + at_s + 0.05 - time.monotonic()))
        assert _ping_results(sdk, 1, 1) == [COMM_RX_TIMEOUT]
        value, comm, err = sdk.ph.read1ByteTxRx(sdk.port, 2, HW_ERROR)
        assert (value, comm, err) == (0x20, COMM_SUCCESS, 0x80)
        assert sdk.ph.read1ByteTxRx(sdk.port, 2, TORQUE)[0] == 0
        bus.servo(1).replug()
        assert _ping_results(sdk, 1, 1) == [COMM_SUCCESS]


def test_scheduled_fault_from_construction_fires_relative_to_bus_start():
    faults = FaultConfig(scheduled=[parse_fault_spec("unplug:1@0.2")])
    with SimBus([ServoSpec(1)], faults=faults) as bus, SdkClient(bus.port_path) as sdk:
        time.sleep(max(0.0, bus.start_time + 0.25 - time.monotonic()))
        assert _ping_results(sdk, 1, 1) == [COMM_RX_TIMEOUT]
        assert not bus.servo(1).plugged


@pytest.mark.parametrize("text, expected", [
    ("unplug:1@2.5", ScheduledFault("unplug", 1, 2.5)),
    ("overload:2@1", ScheduledFault("overload", 2, 1.0)),
    (" overheat : 12 @ 0.25 ", ScheduledFault("overheat", 12, 0.25)),
    ("voltage:1@3e-1", ScheduledFault("voltage", 1, 0.3)),
])
def test_parse_fault_spec(text, expected):
    assert parse_fault_spec(text) == expected


@pytest.mark.parametrize("text", ["unplug:1", "melt:1@2", "unplug:x@1", "unplug:300@1", "unplug:1@-1", ""])
def test_parse_fault_spec_rejects_with_the_grammar(text):
    with pytest.raises(FaultSpecError, match="KIND|kind|ID|time"):
        parse_fault_spec(text)


def test_fault_config_rejects_bad_rates():
    with pytest.raises(FaultSpecError, match="drop-rate"):
        FaultConfig(drop_rate=1.5)
    with pytest.raises(FaultSpecError, match="latency"):
        FaultConfig(latency_ms=-1)


def test_a_cut_wire_is_a_silence_the_bus_watchdog_sees():
    # Bus Watchdog 1 unit = 20 ms with torque on; while the wire is cut nothing is heard (no reply,
    # no write applied) and afterwards the watchdog reads 0xFF (expired), as after a silent bus.
    watchdog = 98
    with SimBus([ServoSpec(1)]) as bus, SdkClient(bus.port_path) as sdk:
        _fast(sdk, 1)
        assert sdk.ph.write1ByteTxRx(sdk.port, 1, TORQUE, 1) == (COMM_SUCCESS, 0)
        assert sdk.ph.write1ByteTxRx(sdk.port, 1, watchdog, 1) == (COMM_SUCCESS, 0)
        bus.cut_wire(0.5)
        cut_s = time.monotonic()
        results = []
        while time.monotonic() < cut_s + 0.3:       # pings sent well inside the cut
            results.append(sdk.ph.ping(sdk.port, 1)[1])
        assert results and set(results) == {COMM_RX_TIMEOUT}
        deadline = time.monotonic() + 10
        while sdk.ph.ping(sdk.port, 1)[1] != COMM_SUCCESS:
            assert time.monotonic() < deadline
        assert sdk.ph.read1ByteTxRx(sdk.port, 1, watchdog)[:2] == (0xFF, COMM_SUCCESS)
