"""HeadBus against the emulator, through the real dynamixel-sdk: start-up, streaming, limits, exit.

Expected register values are computed here from the e-Manual's figures (4096 ticks per turn,
2048 = centre), not by the driver's own conversion code.
"""
import dataclasses
import math

import pytest
from conftest import virtual_head_bus

from pantilt.controller.errors import (
    ConfigError,
    LimitError,
    ModelMismatchError,
    PortError,
    ServoHardwareError,
    ServoMissingError,
    ServoStatusError,
)
from pantilt.controller.settings.model import DEFAULT_HEAD
from pantilt.drivers.head_bus import HeadBus
from pantilt.sim.bus import SimBus
from pantilt.sim.servo import ServoSpec
from pantilt.sim.testing import SdkClient, no_leaks
from pantilt.sim.virtual import VirtualBus

TICKS_PER_DEG = 4096 / 360


def head_on(path, pan=None, tilt=None, **bus):
    """DEFAULT_HEAD on `path`, with joint / bus fields replaced."""
    return dataclasses.replace(
        DEFAULT_HEAD,
        bus=dataclasses.replace(DEFAULT_HEAD.bus, port=path, **bus),
        pan=dataclasses.replace(DEFAULT_HEAD.pan, **(pan or {})),
        tilt=dataclasses.replace(DEFAULT_HEAD.tilt, **(tilt or {})))


@pytest.fixture
def sim():
    """The emulated servos on virtual time (conftest): `sim.clock` is the bus's time."""
    with VirtualBus(wire_timing=True) as bus:
        yield bus


@pytest.fixture
def pty_sim():
    """The emulator on a pty, for what is about the port itself (an SDK client of its own, fds)."""
    with SimBus() as bus:
        yield bus


@pytest.fixture
def started(sim):
    bus = virtual_head_bus(head_on("sim"), sim)
    bus.start()
    yield sim, bus
    bus.close()


def wait_reading(bus, pan_deg, tilt_deg, timeout_s=3.0, tolerance_deg=0.1):
    """Keep sending the goal until the read-back is there; the last reading."""
    deadline = bus.clock() + timeout_s
    while True:
        bus.write_goal_deg(pan_deg, tilt_deg)
        reading = bus.read_present()
        if not reading.stale and abs(reading.pan_deg - pan_deg) <= tolerance_deg \
                and abs(reading.tilt_deg - tilt_deg) <= tolerance_deg:
            return reading
        assert bus.clock() < deadline, reading
        bus.sleep(0.005)


# ------------------------------------------------------------------------------------ start-up

def test_start_configures_the_servos(started):
    sim, bus = started
    for servo, (lo_deg, hi_deg) in zip((sim.servo(1), sim.servo(2)), ((-180, 180), (-90, 90))):
        assert servo.read_register("Return Delay Time") == 0
        assert servo.read_register("Operating Mode") == 3          # position control
        assert servo.read_register("Drive Mode") == 0              # direction in software
        assert servo.read_register("Drive Mode") & 0x04 == 0      # velocity-based profile, not time-based
        assert servo.read_register("Profile Acceleration") == 0
        assert servo.read_register("Torque Enable") == 1
        assert servo.read_register("Min Position Limit") == max(0, round(2048 + lo_deg * TICKS_PER_DEG))
        assert servo.read_register("Max Position Limit") == min(4095, round(2048 + hi_deg * TICKS_PER_DEG))
        assert servo.read_register("Bus Watchdog") == 0            # armed only when streaming
    assert sim.servo(2).read_register("Min Position Limit") == 1024
    assert sim.servo(2).read_register("Max Position Limit") == 3072
    # the servo's own speed cap: 1.25 x max_velocity_dps in the e-Manual's 0.229 rpm (1.374 deg/s) units
    for servo, joint in ((sim.servo(1), bus.head.pan), (sim.servo(2), bus.head.tilt)):
        assert servo.read_register("Profile Velocity") == math.ceil(1.25 * joint.max_velocity_dps / (0.229 * 6))


def test_start_seen_by_an_independent_sdk_client(pty_sim):
    sim, bus = pty_sim, HeadBus(head_on(pty_sim.port_path))
    bus.start()
    bus.close()   # release the exclusive lock so a plain SDK client can look
    with SdkClient(sim.port_path) as client:
        value, result, error = client.ph.read1ByteTxRx(client.port, 2, 11)
        assert (value, result, error) == (3, 0, 0)
        value, result, error = client.ph.read1ByteTxRx(client.port, 1, 64)
        assert (value, result, error) == (1, 0, 0)


def test_torque_on_does_not_jump(sim):
    sim.servo(1).move_horn_ticks(512)   # turned by hand: 45 deg
    bus = virtual_head_bus(head_on("sim"), sim)
    bus.start()
    try:
        reading = bus.read_present()
        assert reading.pan_deg == pytest.approx(512 / TICKS_PER_DEG, abs=0.1)
        assert sim.servo(1).read_register("Goal Position") == sim.servo(1).read_register("Present Position")
    finally:
        bus.close()


def test_start_refuses_a_joint_outside_its_limits(sim):
    sim.servo(2).move_horn_ticks(round(100 * TICKS_PER_DEG))   # tilt at 100 deg > 90
    with virtual_head_bus(head_on("sim"), sim) as bus:
        with pytest.raises(ConfigError, match=r"tilt \(servo 2\) is at 100\.\d deg, above joints.tilt.max_deg 90 "
                                              r"\(limits -90..90 deg\)"):
            bus.start()
    assert sim.servo(2).read_register("Torque Enable") == 0
    assert sim.servo(1).read_register("Torque Enable") == 0    # nor was pan's switched on


def test_start_writes_eeprom_only_when_it_differs(sim):
    head = head_on("sim")
    with virtual_head_bus(head, sim) as bus:
        bus.start()
    sim.servo(1).write_register("Torque Enable", 0)
    sim.servo(1).write_register("Return Delay Time", 77)
    with virtual_head_bus(head, sim) as bus:
        bus.start()
    assert sim.servo(1).read_register("Return Delay Time") == 0


def _restart_logging_writes(sim, head):
    """A second controller starting on a head that is already holding: (write logs, log records)."""
    for servo in sim.servos:
        servo.write_log = []
    with virtual_head_bus(head, sim) as bus:
        bus.start()
    return {servo.servo_id: servo.write_log for servo in sim.servos}


def test_restart_on_a_holding_head_never_cuts_torque_and_keeps_each_goal(sim, caplog):
    head = head_on("sim")
    with virtual_head_bus(head, sim) as bus:
        bus.start()
        wait_reading(bus, 20.0, 35.0)
        bus.apply_exit_policy()        # hold: torque stays on
    # A loaded axis holds a little short of its goal (its following error): emulate that by
    # moving the tilt horn 3 ticks below the goal it holds at.
    tilt = sim.servo(2)
    goal_ticks = tilt.read_register("Goal Position")
    tilt.write_register("Present Position", goal_ticks - 3)
    before = {s.servo_id: (s.read_register("Goal Position"), s.read_register("Present Position"))
              for s in sim.servos}
    with caplog.at_level("INFO", logger="pantilt"):
        logs = _restart_logging_writes(sim, head)
    for servo_id, writes in logs.items():
        assert ("Torque Enable", 0) not in writes, (servo_id, writes)
        assert not [w for w in writes if w[0] == "Goal Position"], (servo_id, writes)
        assert not [w for w in writes if w[0] in ("Return Delay Time", "Operating Mode", "Drive Mode",
                                                  "Min Position Limit", "Max Position Limit")]
    after = {s.servo_id: (s.read_register("Goal Position"), s.read_register("Present Position"))
             for s in sim.servos}
    assert after == before
    assert after[2] == (round(2048 + 35 * TICKS_PER_DEG), round(2048 + 35 * TICKS_PER_DEG) - 3)
    assert [s.read_register("Torque Enable") for s in sim.servos] == [1, 1]
    assert "EEPROM" not in caplog.text


def test_restart_with_a_differing_eeprom_setting_reconfigures_that_servo_only_and_says_so(sim, caplog):
    head = head_on("sim")
    with virtual_head_bus(head, sim) as bus:
        bus.start()
        wait_reading(bus, -10.0, 15.0)
    sim.servo(2).write_register("Return Delay Time", 77)   # behind the driver's back, torque on
    with caplog.at_level("WARNING", logger="pantilt"):
        logs = _restart_logging_writes(sim, head)
    assert ("Torque Enable", 0) not in logs[1]
    writes = logs[2]
    off, delay, on = (writes.index(w) for w in (("Torque Enable", 0), ("Return Delay Time", 0),
                                                 ("Torque Enable", 1)))
    assert off < delay < on
    goal = [value for name, value in writes[delay:on] if name == "Goal Position"]
    assert goal == [round(2048 + 15 * TICKS_PER_DEG)]          # goal = present, before torque on
    tilt = sim.servo(2)
    assert (tilt.read_register("Return Delay Time"), tilt.read_register("Torque Enable")) == (0, 1)
    assert tilt.read_register("Present Position") == round(2048 + 15 * TICKS_PER_DEG)
    assert "servo 2 (tilt): EEPROM settings differ" in caplog.text
    assert "Return Delay Time 77 -> 0" in caplog.text and "torque is off while writing" in caplog.text
    assert "servo 1" not in caplog.text


def test_first_start_of_a_limp_servo_writes_eeprom_without_a_warning(sim, caplog):
    for servo in sim.servos:
        servo.write_log = []
    with caplog.at_level("WARNING", logger="pantilt"):
        with virtual_head_bus(head_on("sim"), sim) as bus:
            bus.start()
    assert caplog.text == ""
    writes = sim.servo(2).write_log
    assert ("Torque Enable", 0) not in writes                    # it was off already
    assert writes.index(("Min Position Limit", 1024)) < writes.index(("Torque Enable", 1))


def test_model_mismatch_names_servo_and_models():
    with VirtualBus([ServoSpec(1, "XM430-W350"), ServoSpec(2, "XL430-W250")]) as sim:
        with virtual_head_bus(head_on("sim"), sim) as bus:
            with pytest.raises(ModelMismatchError) as info:
                bus.start()
        assert info.value.servo_id == 2
        message = str(info.value)
        assert "servo 2 (tilt) is XL430-W250 (model number 1060)" in message
        assert "says XM430-W350 (model number 1020)" in message
        assert sim.servo(1).read_register("Torque Enable") == 0   # nothing configured


def test_missing_servo_at_start():
    with VirtualBus([ServoSpec(1)]) as sim:
        with virtual_head_bus(head_on("sim"), sim) as bus:
            with pytest.raises(ServoMissingError) as info:
                bus.start()
        assert info.value.servo_id == 2
        assert "no servo answers at ID 2 (tilt)" in str(info.value)
        assert "pantilt scan" in str(info.value)


# ------------------------------------------------------------------------------------ streaming

def test_goal_round_trip(started):
    sim, bus = started
    reading = wait_reading(bus, 30.0, -20.0)
    assert sim.servo(1).read_register("Goal Position") == round(2048 + 30 * TICKS_PER_DEG)
    assert sim.servo(2).read_register("Goal Position") == round(2048 - 20 * TICKS_PER_DEG)
    assert reading.pan_deg == pytest.approx(30, abs=0.5 / TICKS_PER_DEG)
    assert reading.tilt_deg == pytest.approx(-20, abs=0.5 / TICKS_PER_DEG)
    assert not reading.stale


def test_velocity_and_moving_while_moving(started):
    sim, bus = started
    bus.write_goal_deg(170.0, 0.0)
    sim.clock.sleep(0.05)
    reading = bus.read_present()
    assert reading.moving
    assert reading.pan_velocity_dps > 10
    # the hardware net: a goal far away is chased at Profile Velocity, 1.25 x max_velocity_dps (not
    # at the servo's Velocity Limit, as with Profile Velocity 0)
    assert sim.servo(1).read_register("Velocity Limit") * 0.229 * 6 > 1.25 * bus.head.pan.max_velocity_dps
    assert reading.pan_velocity_dps == pytest.approx(1.25 * bus.head.pan.max_velocity_dps, abs=0.229 * 6)


def test_reversed_joint_with_offset(sim):
    head = head_on("sim", tilt={"zero_offset_ticks": 1500, "direction": -1,
                                        "min_deg": -40.0, "max_deg": 40.0})
    sim.servo(2).move_horn_ticks(1500 - 2048)   # horn at the configured zero
    with virtual_head_bus(head, sim) as bus:
        bus.start()
        assert sim.servo(2).read_register("Min Position Limit") == round(1500 - 40 * TICKS_PER_DEG)
        assert sim.servo(2).read_register("Max Position Limit") == round(1500 + 40 * TICKS_PER_DEG)
        reading = wait_reading(bus, 0.0, 25.0)
        assert sim.servo(2).read_register("Goal Position") == round(1500 - 25 * TICKS_PER_DEG)
        assert reading.tilt_deg == pytest.approx(25, abs=0.1)


def test_full_turn_end_is_accepted(started):
    sim, bus = started
    bus.write_goal_deg(180.0, 90.0)   # 180 deg = 4096 ticks: the last register value 4095
    bus.read_present()
    assert sim.servo(1).read_register("Goal Position") == 4095
    assert sim.servo(2).read_register("Goal Position") == 3072


@pytest.mark.parametrize("pan, tilt, joint", [(0.0, 90.5, "tilt"), (-181.0, 0.0, "pan"),
                                              (math.nan, 0.0, "pan"), (0.0, math.inf, "tilt")])
def test_goal_outside_limits_raises_and_sends_nothing(started, pan, tilt, joint):
    sim, bus = started
    before = (sim.servo(1).read_register("Goal Position"), sim.servo(2).read_register("Goal Position"))
    received = sim.packets_received
    with pytest.raises(LimitError, match=rf"{joint} goal .* is outside the {joint} limits"):
        bus.write_goal_deg(pan, tilt)
    assert sim.packets_received == received
    assert (sim.servo(1).read_register("Goal Position"), sim.servo(2).read_register("Goal Position")) == before


def test_watchdog_armed_while_streaming_and_stops_a_dead_controller(started):
    sim, bus = started
    bus.write_goal_deg(10.0, 0.0)
    bus.read_present()    # a round trip: the emulator has handled the (unanswered) SYNC_WRITEs
    assert sim.servo(1).read_register("Bus Watchdog") == DEFAULT_HEAD.bus.watchdog_ms // 20
    bus.write_goal_deg(170.0, 0.0)                    # a long move, then the controller goes silent
    sim.clock.sleep(0.3)
    for servo in (sim.servo(1), sim.servo(2)):
        assert servo.read_register("Bus Watchdog") == 0xFF      # expired
        assert servo.read_register("Moving") == 0
    assert sim.servo(1).read_register("Present Position") < round(2048 + 170 * TICKS_PER_DEG)
    # streaming again re-arms it and the goals are obeyed
    reading = wait_reading(bus, 20.0, 5.0)
    assert sim.servo(1).read_register("Bus Watchdog") == DEFAULT_HEAD.bus.watchdog_ms // 20
    assert reading.pan_deg == pytest.approx(20.0, abs=0.1)


@pytest.mark.slow   # about a second or more of emulator time or examples
def test_a_slow_control_rate_arms_a_watchdog_that_outlasts_its_ticks(started):
    # at 4 Hz ticks come every 250 ms: a 100 ms watchdog would expire between them and stop the
    # servos mid-step; armed for three ticks it never expires while streaming
    sim, bus = started
    bus.set_tick_period_s(0.25)
    for step in range(4):
        bus.write_goal_deg(2.0 * step, 0.0)
        bus.read_present()
        assert sim.servo(1).read_register("Bus Watchdog") == 38     # ceil(750 ms / 20 ms)
        sim.clock.sleep(0.25)
        assert sim.servo(1).read_register("Bus Watchdog") != 0xFF   # not expired between ticks
    bus.set_tick_period_s(0.01)                 # back to 100 Hz: the configured 100 ms again
    bus.write_goal_deg(6.0, 0.0)
    bus.read_present()
    assert sim.servo(1).read_register("Bus Watchdog") == DEFAULT_HEAD.bus.watchdog_ms // 20


def test_watchdog_disabled_by_config(sim):
    with virtual_head_bus(head_on("sim", watchdog_ms=0), sim) as bus:
        bus.start()
        bus.write_goal_deg(1.0, 1.0)
        bus.read_present()
        assert sim.servo(1).read_register("Bus Watchdog") == 0


# ------------------------------------------------------------------------------------ exit, torque

def test_exit_policies(sim):
    head = head_on("sim", pan={"on_exit": "hold"}, tilt={"on_exit": "torque_off"})
    with virtual_head_bus(head, sim) as bus:
        bus.start()
        wait_reading(bus, 5.0, 5.0)
        bus.apply_exit_policy()
    assert sim.servo(1).read_register("Torque Enable") == 1
    assert sim.servo(2).read_register("Torque Enable") == 0
    for servo in (sim.servo(1), sim.servo(2)):
        assert servo.read_register("Bus Watchdog") == 0
    sim.clock.sleep(0.15)   # the watchdog is off: holding does not expire
    assert sim.servo(1).read_register("Bus Watchdog") == 0
    assert sim.servo(1).read_register("Torque Enable") == 1


def test_set_torque(sim):
    sim.servo(1).move_horn_ticks(100)
    with virtual_head_bus(head_on("sim"), sim) as bus:
        bus.set_torque(True)
        assert [sim.servo(i).read_register("Torque Enable") for i in (1, 2)] == [1, 1]
        assert sim.servo(1).read_register("Goal Position") == 2148      # holds where it was
        bus.set_torque(False)
        assert [sim.servo(i).read_register("Torque Enable") for i in (1, 2)] == [0, 0]


def test_status_reports_each_servo(started):
    sim, bus = started
    wait_reading(bus, 12.0, -3.0)
    sim.servo(2).inject_hardware_error("overheat")
    pan, tilt = bus.status()
    assert (pan.servo_id, pan.joint, pan.model, pan.reported_model) == (1, "pan", "XM430-W350", "XM430-W350")
    assert pan.answering and pan.torque_on and pan.model_ok
    assert pan.angle_deg == pytest.approx(12.0, abs=0.1)
    assert pan.temperature_c == sim.servo(1).read_register("Present Temperature")
    assert pan.voltage_v == pytest.approx(sim.servo(1).read_register("Present Input Voltage") / 10)
    assert pan.firmware == sim.servo(1).read_register("Firmware Version")
    assert pan.hardware_errors == ()
    assert tilt.hardware_errors == ("overheating",) and tilt.hardware_error_bits == 1 << 2
    assert set(pan.counters) == {"retries", "crc_errors", "timeouts"}


def test_status_of_missing_servo():
    with VirtualBus([ServoSpec(2)]) as sim:
        with virtual_head_bus(head_on("sim"), sim) as bus:
            pan, tilt = bus.status()
    assert not pan.answering and tilt.answering


def test_status_error_number_names_servo_and_register(started):
    sim, bus = started
    regs = bus.servo_bus.registers(1)
    with pytest.raises(ServoStatusError) as info:
        bus.servo_bus.write(1, regs["Operating Mode"], 3)   # EEPROM while torque is on
    assert info.value.error_number == 7
    assert "servo 1 (pan): WRITE Operating Mode = 3 failed: Access Error (7)" in str(info.value)
    assert "EEPROM written while torque is on" in str(info.value)


def test_close_is_idempotent_and_leaks_nothing(pty_sim):
    with no_leaks():
        bus = HeadBus(head_on(pty_sim.port_path))
        bus.start()
        bus.close()
        bus.close()


def test_an_embedded_server_handed_over_is_talked_to_and_closed_with_the_bus():
    with no_leaks():
        server = SimBus().start()
        with HeadBus(DEFAULT_HEAD, embedded=server) as bus:
            bus.start()
            assert bus.embedded is server and bus.port_path == server.port_path
            wait_reading(bus, 1.0, 1.0)
            assert server.servo(1).read_register("Torque Enable") == 1
        assert bus.embedded is None and not server.running


def test_port_sim_is_not_the_drivers_to_resolve():
    # The controller starts the emulator (runtime.sim_factory) and hands it over; the driver alone
    # refuses the name instead of starting anything or trying to open a device called "sim".
    with no_leaks():
        with pytest.raises(PortError, match="port `sim` is an emulator the controller starts"):
            HeadBus(DEFAULT_HEAD).open()


def test_error_only_read_status_is_an_error_not_data(started):
    """A READ the servo refuses comes back with no data; the SDK would hand back its CRC bytes."""
    sim, bus = started
    with pytest.raises(ServoStatusError) as info:
        bus.servo_bus.read_raw(1, 1000, 4, "READ address 1000")   # beyond the control table
    assert info.value.error_number == 7
    assert str(info.value).startswith("servo 1 (pan): READ address 1000 failed: Access Error (7)")


def test_hardware_error_at_start_refuses_and_says_how_to_recover(sim):
    sim.servo(1).inject_hardware_error("encoder")
    with virtual_head_bus(head_on("sim"), sim) as bus:
        with pytest.raises(ServoHardwareError, match=r"servo 1 \(pan\): hardware error: motor encoder.*"
                                                     r"pantilt reboot 1"):
            bus.start()
        with pytest.raises(ServoHardwareError, match="motor encoder"):
            bus.set_torque(True)


def test_slow_servo_velocity_limit_warns(sim, caplog):
    sim.servo(2).write_register("Velocity Limit", 100)    # 100 x 0.229 rpm = 137 deg/s < 180
    with virtual_head_bus(head_on("sim"), sim) as bus:
        with caplog.at_level("WARNING", logger="pantilt"):
            bus.start()
    assert "servo 2 (tilt): the servo's Velocity Limit is 137 deg/s, below max_velocity_dps 180" in caplog.text
    assert "servo 1" not in caplog.text
