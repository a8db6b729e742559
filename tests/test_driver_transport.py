"""Opening ports: exclusive access, clear errors, per-port packet timeouts, the FTDI latency check."""
import logging
import os
import time

import pytest

from pantilt.controller.errors import PortError
from pantilt.drivers.scan import FoundServo, scan
from pantilt.drivers.transport import MAX_LATENCY_MS, PTY_LATENCY_MS, ReplyTimes, open_port, usb_latency_timer_ms
from pantilt.sim.bus import SimBus
from pantilt.sim.servo import ServoSpec


@pytest.fixture
def sim():
    with SimBus() as bus:
        yield bus


def test_second_open_of_the_same_port_is_busy_at_once(sim):
    first = open_port(sim.port_path, 1_000_000)
    try:
        t0 = time.monotonic()
        with pytest.raises(PortError, match=f"port busy: {sim.port_path} is in use"):
            open_port(sim.port_path, 1_000_000)
        assert time.monotonic() - t0 < 2.0     # no retrying (a loaded machine may take a while)
    finally:
        first.close()
    open_port(sim.port_path, 1_000_000).close()   # free again once the first is closed


def test_missing_device(tmp_path):
    with pytest.raises(PortError, match="cannot open port .*: no such device"):
        open_port(str(tmp_path / "ttyUSB9"), 1_000_000)


def test_unsupported_baud(sim):
    with pytest.raises(PortError, match="baud rate 12345 is not supported"):
        open_port(sim.port_path, 12345)


def test_close_is_idempotent(sim):
    transport = open_port(sim.port_path, 1_000_000)
    transport.close()
    transport.close()
    assert not transport.port.is_open


def test_pty_packet_timeout_is_short_and_patience_lengthens_it(sim):
    transport = open_port(sim.port_path, 1_000_000)
    try:
        port = transport.port
        assert port.latency_ms == PTY_LATENCY_MS
        port.setPacketTimeout(25)
        short_ms = port.packet_timeout
        assert short_ms == pytest.approx(25 * 0.01 + 2 * PTY_LATENCY_MS + 2.0)
        assert short_ms < 34   # the SDK's own default: 2 x 16 ms + 2 ms
        with transport.patience(10.0):
            port.setPacketTimeout(25)
            assert port.packet_timeout == pytest.approx(25 * 0.01 + 20.0 + 2.0)
        assert port.latency_ms == PTY_LATENCY_MS
    finally:
        transport.close()


def test_timeout_clock_is_monotonic(sim, monkeypatch):
    transport = open_port(sim.port_path, 1_000_000)
    try:
        transport.port.setPacketTimeout(10)
        monkeypatch.setattr(time, "time", lambda: 0.0)   # a wall clock step must not matter
        assert not transport.port.isPacketTimeout()
    finally:
        transport.close()


def fake_usb_tty(tmp_path, latency_ms):
    """A /dev-like link named ttyUSB0 pointing at a pty, and a sysfs tree giving its latency."""
    sysfs = tmp_path / "sys"
    (sysfs / "ttyUSB0").mkdir(parents=True)
    (sysfs / "ttyUSB0" / "latency_timer").write_text(f"{latency_ms}\n")
    return sysfs


def test_latency_timer_read_through_symlinks(tmp_path):
    sysfs = fake_usb_tty(tmp_path, 16)
    target = tmp_path / "ttyUSB0"
    target.write_text("")
    link = tmp_path / "usb-FTDI_by-id"
    os.symlink(target, link)
    assert usb_latency_timer_ms(str(link), str(sysfs)) == 16
    assert usb_latency_timer_ms("/dev/pts/77", str(sysfs)) is None


def sysfs_for(tmp_path, port_path, latency_ms):
    """A sysfs tree that says the pty behind `port_path` is a USB serial adapter with this timer."""
    tty = os.path.basename(os.path.realpath(port_path))
    (tmp_path / "sys" / tty).mkdir(parents=True)
    (tmp_path / "sys" / tty / "latency_timer").write_text(f"{latency_ms}\n")
    return str(tmp_path / "sys")


def test_high_latency_timer_warns_with_the_fix(sim, tmp_path, caplog):
    sysfs = sysfs_for(tmp_path, sim.port_path, 16)
    with caplog.at_level(logging.WARNING, logger="pantilt"):
        transport = open_port(sim.port_path, 1_000_000, sysfs_root=sysfs)
    try:
        assert "latency timer" in caplog.text and "16 ms" in caplog.text
        assert "echo 1 | sudo tee" in caplog.text
        assert transport.port.latency_ms == 16        # the timeout follows the adapter's timer
    finally:
        transport.close()


def test_low_latency_timer_is_quiet(sim, tmp_path, caplog):
    sysfs = sysfs_for(tmp_path, sim.port_path, 1)
    with caplog.at_level(logging.WARNING, logger="pantilt"):
        transport = open_port(sim.port_path, 1_000_000, sysfs_root=sysfs)
    transport.close()
    assert "latency" not in caplog.text
    assert transport.port.latency_ms == 1


@pytest.mark.slow   # about a second or more of emulator time or examples
def test_scan_lists_every_servo():
    with SimBus([ServoSpec(3, "XL430-W250"), ServoSpec(7, "XM430-W350", firmware=45)]) as sim:
        found = scan(sim.port_path, 1_000_000)
        firmware = [sim.servo(i).read_register("Firmware Version") for i in (3, 7)]   # the servos' own registers
    assert firmware[1] == 45
    assert found == [FoundServo(3, 1060, "XL430-W250", firmware[0]),
                     FoundServo(7, 1020, "XM430-W350", firmware[1])]


@pytest.mark.slow   # about a second or more of emulator time or examples
def test_scan_of_an_empty_bus():
    with SimBus([]) as sim:
        assert scan(sim.port_path, 1_000_000) == []


def test_reply_times_set_the_latency_from_the_95th_percentile():
    times = ReplyTimes(base_latency_ms=1.0)
    for _ in range(ReplyTimes.WINDOW):
        times.add(0.3)
    assert times.latency_ms == 1.0                       # fast replies: the base latency
    for _ in range(ReplyTimes.WINDOW):
        times.add(5.5)
    # timeout = 2 x latency + 2 ms margin = 1.5 x p95  ->  latency = (1.5 x 5.5 - 2) / 2
    assert times.latency_ms == pytest.approx((1.5 * 5.5 - 2.0) / 2.0)
    for _ in range(ReplyTimes.WINDOW):
        times.add(500.0)
    assert times.latency_ms == MAX_LATENCY_MS


def test_a_few_slow_replies_do_not_move_the_latency():
    times = ReplyTimes(base_latency_ms=1.0)
    for i in range(ReplyTimes.WINDOW):
        times.add(9.0 if i % 50 == 0 else 0.4)          # 2 % slow: below the 95th percentile
    assert times.latency_ms == 1.0


def test_a_slow_bus_lengthens_the_timeouts_by_itself():
    """6 ms of extra reply latency: longer than the short pty timeout. Late replies are noticed
    and the timeout grows until reads succeed again."""
    from pantilt.controller.settings.model import DEFAULT_HEAD
    from pantilt.drivers.head_bus import HeadBus
    from pantilt.sim.faults import FaultConfig

    with SimBus(faults=FaultConfig(latency_ms=6.0)) as sim:
        head = DEFAULT_HEAD.with_bus(port=sim.port_path)
        with HeadBus(head) as bus:
            bus.start()
            readings = [bus.read_present(deadline_s=time.monotonic() + 0.05) for _ in range(60)]
            transport = bus.servo_bus.transport
            assert transport.streaming_latency_ms > 2.0
            transport.port.setPacketTimeout(50)
            assert transport.port.packet_timeout > 6.0
    # without the adaptation nearly every read is stale; a loaded machine may delay the odd reply
    assert sum(r.stale for r in readings[-30:]) <= 3, [r.stale for r in readings]


@pytest.mark.parametrize("slack_s", [1.0, 0.0])
def test_waiting_for_a_reply_that_never_comes_does_not_burn_a_core(sim, slack_s):
    # With time to spare the wait sleeps in select(); without (a loop running flat out) it polls
    # like the SDK, but only until shortly after the replies were due: a silent bus costs CPU
    # for that window, not for the whole wait.
    transport = open_port(sim.port_path, 1_000_000)
    try:
        port = transport.port
        assert port.spin_wait
        wall0, cpu0 = time.monotonic(), time.process_time()
        port.expect_reply(wall0, 0.001)
        port.wait_for_replies_by(wall0 + 0.001 + slack_s)
        while time.monotonic() - wall0 < 0.25:
            assert port.readPort(16) == b""
        cpu_share = (time.process_time() - cpu0) / (time.monotonic() - wall0)
        assert cpu_share < 0.3, f"{cpu_share:.0%} of a core spent waiting for a reply"
    finally:
        transport.close()


def test_an_emulator_in_this_process_is_waited_for_in_select_only():
    from pantilt.controller.runtime.session import open_head_bus
    from pantilt.controller.settings.model import DEFAULT_HEAD
    from pantilt.drivers.head_bus import HeadBus
    with open_head_bus(DEFAULT_HEAD.with_bus(port="sim"), start=False) as bus:   # the embedded emulator: a thread here
        assert not bus.servo_bus.transport.port.spin_wait
    with SimBus() as other, HeadBus(DEFAULT_HEAD.with_bus(port=other.port_path)) as bus:
        assert bus.servo_bus.transport.port.spin_wait       # a pty path: another process, as a rule


def test_reply_lateness_learns_the_least_and_is_not_raised_by_a_late_wake_up():
    from pantilt.drivers.transport import ReplyLateness
    lateness = ReplyLateness()
    for value_s in (3e-4, 1e-4, 2e-4):              # the first few are taken at once
        lateness.add(value_s)
    assert lateness.least_s == pytest.approx(1e-4)
    for _ in range(ReplyLateness.EVERY):            # a reader that woke late sees replies late
        lateness.add(5e-3)
    assert lateness.least_s == pytest.approx(1e-4)  # still expects them when they really come
    for _ in range(ReplyLateness.WINDOW):           # ... until the bus itself got slower
        lateness.add(2e-3)
    assert lateness.least_s == pytest.approx(2e-3)
    lateness.add(-6e-4)                             # an emulator faster than the wire it times
    for _ in range(ReplyLateness.EVERY):
        lateness.add(-6e-4)
    assert lateness.least_s == pytest.approx(-6e-4)


def test_a_read_of_no_bytes_or_fewer_is_empty_not_a_vanished_port(sim):
    # The SDK's rxPacket asks for `wait_length - rx_length` bytes, negative once a corrupt LEN
    # field shrank what it waits for; os.read(fd, -n) would fail with EINVAL ("port vanished").
    transport = open_port(sim.port_path, 1_000_000)
    try:
        assert transport.port.readPort(0) == b""
        assert transport.port.readPort(-5) == b""
    finally:
        transport.close()
