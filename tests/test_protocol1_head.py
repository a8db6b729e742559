"""HeadBus1 on an emulated Protocol 1.0 bus: start-up, units, the motion stream, faults.

Expected register values are worked out from the e-Manual's units (AX: 1023 units over 300 deg,
512 = centre, Moving Speed 0.111 rpm; MX: 4096 over 360 deg, 0.114 rpm), not from the driver."""
import dataclasses
import math

import pytest
from conftest import virtual_head_bus

from pantilt.controller.errors import ConfigError, LimitError, ServoHardwareError, ServoTimeoutError, UsageError
from pantilt.controller.settings.head_file import load_config
from pantilt.drivers.buses import head_bus_class
from pantilt.drivers.head_bus1 import HeadBus1
from pantilt.sim.bus import SimBus
from pantilt.sim.faults import FaultConfig
from pantilt.sim.servo1 import ServoSpec1
from pantilt.sim.virtual import VirtualBus

AX_HEAD = "config/ax12_head.yaml"


def ax_head(port, **joint_changes):
    head = load_config(AX_HEAD).with_bus(port=port)
    if joint_changes:
        head = dataclasses.replace(head, pan=dataclasses.replace(head.pan, **joint_changes))
    return head


def mx_head(port):
    head = ax_head(port)
    joint = lambda j: dataclasses.replace(j, model="MX-28", zero_offset_ticks=2048, min_deg=-170.0, max_deg=170.0)
    return dataclasses.replace(head, pan=joint(head.pan), tilt=joint(head.tilt))


def stream_to(bus, pan_deg, tilt_deg, timeout_s=10.0, tolerance_deg=0.6):
    """Stream the same goal until the read-back is there (a deadline, never a fixed sleep)."""
    deadline = bus.clock() + timeout_s
    while True:
        bus.write_goal_deg(pan_deg, tilt_deg)
        reading = bus.read_present()
        if abs(reading.pan_deg - pan_deg) <= tolerance_deg and abs(reading.tilt_deg - tilt_deg) <= tolerance_deg:
            return reading
        assert bus.clock() < deadline, f"did not arrive: {reading}"
        bus.sleep(0.01)


@pytest.fixture
def ax_sim():
    with VirtualBus([ServoSpec1(1, "AX-12A"), ServoSpec1(2, "AX-12A")], wire_timing=True) as sim:
        yield sim


def test_the_protocol_selects_the_bus_class(ax_sim):
    assert head_bus_class(ax_head("sim")) is HeadBus1


def test_start_writes_the_configuration_to_the_servos(ax_sim):
    with virtual_head_bus(ax_head("sim"), ax_sim) as bus:
        bus.start()
        pan, tilt = ax_sim.servo(1), ax_sim.servo(2)
        assert pan.read_register("Return Delay Time") == 0
        # -150..150 deg about 512: the whole AX range; tilt -90..90 deg: 512 -+ 90 x 1023/300
        assert (pan.read_register("CW Angle Limit"), pan.read_register("CCW Angle Limit")) == (0, 1023)
        assert (tilt.read_register("CW Angle Limit"), tilt.read_register("CCW Angle Limit")) == (205, 819)
        # max_velocity_dps 180 = 30 rpm = 270.3 units of 0.111 rpm: the servo's own cap is 271
        assert pan.read_register("Moving Speed") == math.ceil(180 / (0.111 * 6))
        assert pan.read_register("Torque Enable") == 1 and tilt.read_register("Torque Enable") == 1


def test_goals_are_ticks_of_the_ax_scale_and_read_back_in_degrees(ax_sim):
    with virtual_head_bus(ax_head("sim"), ax_sim) as bus:
        bus.start()
        reading = stream_to(bus, 90.0, -45.0, tolerance_deg=300 / 1023)    # within one tick of the goal
        assert ax_sim.servo(1).read_register("Goal Position") == round(512 + 90 * 1023 / 300)      # 819
        assert ax_sim.servo(2).read_register("Goal Position") == round(512 - 45 * 1023 / 300)      # 358
        assert reading.pan_deg == pytest.approx(90.0, abs=300 / 1023)
        assert reading.tilt_deg == pytest.approx(-45.0, abs=300 / 1023)


def test_each_ticks_moving_speed_is_the_speed_of_its_step(ax_sim):
    with virtual_head_bus(ax_head("sim"), ax_sim) as bus:
        bus.start()
        bus.set_tick_period_s(0.01)
        ax_sim.servo(1).write_log = []
        bus.write_goal_deg(0.0, 0.0)
        bus.write_goal_deg(0.3, 0.0)          # 0.3 deg in 10 ms = 30 deg/s; x 1.25 = 37.5 deg/s
        bus.read_present()
        speeds = [value for name, value in ax_sim.servo(1).write_log if name == "Moving Speed"]
        step_ticks = round(0.3 * 1023 / 300)           # 1 tick = 0.293 deg: the goal moved by one
        step_dps = step_ticks * 300 / 1023 / 0.01
        assert speeds[-1] == math.ceil(1.25 * step_dps / (0.111 * 6))
        assert speeds[-1] < math.ceil(180 / (0.111 * 6))


@pytest.mark.parametrize("model, head_of, packets_per_read, pan_goal_ticks", [
    ("AX-12A", ax_head, 2, round(512 + 100 * 1023 / 300)),      # one READ each: AX has no BULK_READ
    ("MX-28", mx_head, 1, round(2048 + 100 * 4096 / 360)),      # one BULK_READ of both
])
def test_ax_reads_each_servo_and_mx_bulk_reads_both(model, head_of, packets_per_read, pan_goal_ticks):
    with VirtualBus([ServoSpec1(1, model), ServoSpec1(2, model)], wire_timing=True) as sim, \
            virtual_head_bus(head_of("sim"), sim) as bus:
        bus.start()
        before = sim.packets_received
        assert not bus.read_present().stale
        assert sim.packets_received - before == packets_per_read
        reading = stream_to(bus, 100.0, 20.0)
        assert sim.servo(1).read_register("Goal Position") == pan_goal_ticks
        assert reading.pan_deg == pytest.approx(100.0, abs=0.6)


def test_a_goal_outside_the_limits_is_refused_and_not_sent(ax_sim):
    with virtual_head_bus(ax_head("sim"), ax_sim) as bus:
        bus.start()
        before = ax_sim.packets_received
        with pytest.raises(LimitError, match="tilt goal 95.0000 deg is outside the tilt limits -90..90"):
            bus.write_goal_deg(0.0, 95.0)
        assert ax_sim.packets_received == before


def test_reboot_is_refused_with_the_power_cycle_advice(ax_sim):
    with virtual_head_bus(ax_head("sim"), ax_sim) as bus:
        with pytest.raises(UsageError, match="Protocol 1.0, which has no REBOOT.*power-cycle"):
            bus.reboot(1)


def test_a_locked_eeprom_refuses_start_before_anything_is_written(ax_sim):
    ax_sim.servo(2).write_register("Lock", 1)
    for sid in (1, 2):
        ax_sim.servo(sid).write_log = []
    with virtual_head_bus(ax_head("sim"), ax_sim) as bus:
        with pytest.raises(ConfigError, match="servo 2 .tilt.: its EEPROM is locked.*Power-cycle"):
            bus.start()
    assert ax_sim.servo(1).write_log == [] and ax_sim.servo(2).write_log == []


def test_an_overload_while_streaming_names_the_servo_and_the_condition(ax_sim):
    with virtual_head_bus(ax_head("sim"), ax_sim) as bus:
        bus.start()
        stream_to(bus, 10.0, 0.0)
        ax_sim.servo(2).inject_hardware_error("overload")
        with pytest.raises(ServoHardwareError) as info:
            deadline = bus.clock() + 5.0
            while bus.clock() < deadline:
                bus.write_goal_deg(10.0, 0.0)
                bus.read_present()
        assert info.value.servo_id == 2 and "overload" in info.value.bit_names
        assert "servo 2 (tilt): hardware error: overload; the servo disabled its torque" in str(info.value)
        assert "power-cycle" in str(info.value)


def test_an_unplugged_servo_stops_the_stream_naming_it():
    with VirtualBus([ServoSpec1(1), ServoSpec1(2)], wire_timing=True) as sim, \
            virtual_head_bus(ax_head("sim"), sim) as bus:
        bus.start()
        sim.servo(2).unplug()
        deadline = bus.clock() + 10.0
        with pytest.raises(ServoTimeoutError) as info:
            while bus.clock() < deadline:
                bus.write_goal_deg(0.0, 0.0)
                bus.read_present()
                bus.sleep(0.01)
        assert info.value.servo_id == 2 and "servo 2 (tilt) stopped answering" in str(info.value)


def test_lost_replies_are_retried_within_the_tick():
    faults = FaultConfig(drop_rate=0.2, seed=7)
    with VirtualBus([ServoSpec1(1), ServoSpec1(2)], faults=FaultConfig(seed=7), wire_timing=True) as sim, \
            virtual_head_bus(ax_head("sim"), sim) as bus:
        bus.start()
        sim.faults = faults
        good = 0
        for _ in range(100):
            bus.write_goal_deg(0.0, 0.0)
            good += not bus.read_present(deadline_s=bus.clock() + 0.05).stale
        assert good >= 80             # 20 % of the replies lost; few ticks lose both tries of a servo
        assert sum(c.retries for c in bus.counters.values()) > 0


def test_a_head_whose_models_do_not_speak_the_bus_class_protocol_is_refused():
    from pantilt.controller.settings.model import DEFAULT_HEAD
    from pantilt.drivers.head_bus import HeadBus

    with pytest.raises(ConfigError, match="joints.pan.model XM430-W350 speaks Dynamixel Protocol 2.0, not 1.0"):
        HeadBus1(DEFAULT_HEAD.with_bus(protocol=1.0))
    with pytest.raises(ConfigError, match="joints.pan.model AX-12A speaks Dynamixel Protocol 1.0, not 2.0"):
        HeadBus(ax_head("/dev/null").with_bus(protocol=2.0))


def test_scan_finds_1_0_servos_only_at_their_baud_rate():
    """Two Protocol 1.0 scans of every ID, on virtual time (a PING to each of 254 IDs, no servo
    configured: on a pty a loaded machine could miss a reply the scan does not ask again for)."""
    from pantilt.drivers.scan import scan

    with VirtualBus([ServoSpec1(3, "MX-28"), ServoSpec1(7, "AX-18A")], baud_rate=57600, match_baud=True,
                    wire_timing=True) as sim:
        assert scan(sim, 1_000_000) == []
        found = scan(sim, 57600)
    assert [(s.servo_id, s.model_name, s.model_number, s.protocol) for s in found] == [
        (3, "MX-28", 29, 1), (7, "AX-18A", 18, 1)]


def test_a_servo_answering_reads_only_is_set_up_without_waiting_for_write_replies(ax_sim):
    ax_sim.servo(1).write_register("Status Return Level", 1)     # PING and READ answered, WRITE not
    with virtual_head_bus(ax_head("sim"), ax_sim) as bus:
        started_s = bus.clock()
        bus.start()
        assert bus.clock() - started_s < 5.0
        assert ax_sim.servo(1).read_register("Status Return Level") == 2
        assert ax_sim.servo(1).read_register("Torque Enable") == 1
        assert bus.counters[1].timeouts == 0


@pytest.mark.slow      # over a second of CPU: `make test` runs it, `make test-fast` does not
@pytest.mark.parametrize("seed", range(4))
def test_a_protocol_1_scan_finds_the_configured_servos_through_lost_replies(seed):
    """Every third reply lost: a one-shot PING per ID may miss a servo; the configured IDs are asked
    again with re-sends, so the servos of the head are found however the drops fall."""
    from pantilt.drivers.scan import scan
    from pantilt.sim.faults import FaultConfig
    from pantilt.sim.servo1 import ServoSpec1

    servos = [ServoSpec1(1, "AX-12A"), ServoSpec1(2, "AX-12A")]
    with SimBus(servos, faults=FaultConfig(drop_rate=0.33, seed=seed)) as sim:   # without the re-ask: 1 of 4 finds both
        found = scan(sim.port_path, 1_000_000, protocols=(1,), expected_ids=(1, 2))
    assert [(s.servo_id, s.model_name, s.protocol) for s in found] == [(1, "AX-12A", 1), (2, "AX-12A", 1)]
