"""The emulated Protocol 1.0 bus with the unchanged dynamixel-sdk as client (Protocol1PacketHandler,
GroupSyncWrite, GroupBulkRead), as the SDK's own `python/tests/protocol1_0/` examples use it.

Expected values come from the e-Manual (addresses, units, error bits), not from the emulator."""
import math
import time

import pytest
import waiting
from dynamixel_sdk import (
    COMM_NOT_AVAILABLE,
    COMM_RX_TIMEOUT,
    COMM_SUCCESS,
    GroupBulkRead,
    GroupSyncWrite,
    PacketHandler,
)

from pantilt.drivers.units import JointUnits
from pantilt.sim.bus import SimBus
from pantilt.sim.faults import FaultConfig
from pantilt.sim.servo import ServoSpec
from pantilt.sim.servo1 import EmulatedServo1, ServoSpec1
from pantilt.sim.testing import SdkClient

# e-Manual AX-12A / MX-28 (Protocol 1.0) addresses
TORQUE_ENABLE, GOAL_POSITION, MOVING_SPEED, PRESENT_POSITION, PRESENT_SPEED = 24, 30, 32, 36, 38
STATUS_RETURN_LEVEL, CW_LIMIT, CCW_LIMIT, MOVING, LOCK = 16, 6, 8, 46, 47
SIGN_CW = 0x400                                           # Present Speed bit 10: clockwise
ERRBIT_ANGLE, ERRBIT_RANGE, ERRBIT_CHECKSUM, ERRBIT_OVERLOAD, ERRBIT_INSTRUCTION = 2, 8, 16, 32, 64


def wait_until(condition, timeout_s=10.0):
    waiting.wait_for(condition, "the condition", timeout_s)


@pytest.fixture
def bus():
    with SimBus([ServoSpec1(1, "AX-12A"), ServoSpec1(2, "AX-18A"), ServoSpec1(3, "MX-28"),
                 ServoSpec1(4, "MX-64")]) as sim:
        yield sim


@pytest.fixture
def sdk(bus):
    with SdkClient(bus.port_path) as client:
        client.ph = PacketHandler(1.0)
        yield client


def test_ping_reports_the_model_numbers_of_the_manual(sdk):
    # AX-12A 12, AX-18A 18, MX-28 (1.0) 29, MX-64 (1.0) 310; the SDK reads them from address 0
    numbers = [sdk.ph.ping(sdk.port, sid) for sid in (1, 2, 3, 4)]
    assert numbers == [(12, COMM_SUCCESS, 0), (18, COMM_SUCCESS, 0), (29, COMM_SUCCESS, 0), (310, COMM_SUCCESS, 0)]
    assert sdk.ph.ping(sdk.port, 9)[1] == COMM_RX_TIMEOUT


def test_what_protocol_1_lacks_is_not_available_in_the_sdk(sdk):
    assert sdk.ph.broadcastPing(sdk.port)[1] == COMM_NOT_AVAILABLE
    assert sdk.ph.reboot(sdk.port, 1)[0] == COMM_NOT_AVAILABLE
    assert sdk.ph.syncReadTx(sdk.port, PRESENT_POSITION, 2, [1, 2], 2) == COMM_NOT_AVAILABLE


def test_factory_defaults_of_the_manual(sdk):
    read2 = lambda sid, address: sdk.ph.read2ByteTxRx(sdk.port, sid, address)[0]
    assert (read2(1, CW_LIMIT), read2(1, CCW_LIMIT)) == (0, 1023)        # AX: 0..1023
    assert (read2(3, CW_LIMIT), read2(3, CCW_LIMIT)) == (0, 4095)        # MX: 0..4095
    assert read2(1, PRESENT_POSITION) == 512 and read2(3, PRESENT_POSITION) == 2048   # centres
    assert sdk.ph.read1ByteTxRx(sdk.port, 1, STATUS_RETURN_LEVEL)[0] == 2
    assert sdk.ph.read1ByteTxRx(sdk.port, 1, 5)[0] == 250                # Return Delay Time 500 us


@pytest.mark.slow      # a 2 s move there and back
def test_sync_write_of_goal_and_moving_speed_moves_at_that_speed(bus, sdk):
    for sid in (1, 3):
        assert sdk.ph.write1ByteTxRx(sdk.port, sid, TORQUE_ENABLE, 1)[:2] == (COMM_SUCCESS, 0)
    group = GroupSyncWrite(sdk.port, sdk.ph, GOAL_POSITION, 4)
    speed_units = 60                       # 60 x 0.111 rpm = 6.66 rpm = 39.96 deg/s (AX): 75 deg take ~1.9 s
    group.addParam(1, [0x00, 0x03, speed_units & 0xFF, speed_units >> 8])     # goal 768: +75 deg
    group.addParam(3, [0x00, 0x0C, speed_units & 0xFF, speed_units >> 8])     # goal 3072: +90 deg
    start = time.monotonic()
    assert group.txPacket() == COMM_SUCCESS
    ax_dps = speed_units * 0.111 * 6.0
    move_deg = 256 * 300 / 1023
    time.sleep(0.3)
    before_s = time.monotonic() - start
    position = sdk.ph.read2ByteTxRx(sdk.port, 1, PRESENT_POSITION)[0]
    speed = sdk.ph.read2ByteTxRx(sdk.port, 1, PRESENT_SPEED)[0]
    after_s = time.monotonic() - start
    # where the commanded speed puts it between sending the read and having its answer (+-1 tick)
    moved_deg = (position - 512) * 300 / 1023
    assert min(move_deg, ax_dps * before_s) - 0.3 <= moved_deg <= min(move_deg, ax_dps * after_s) + 0.3
    if position < 768:                     # still moving: counter-clockwise at that speed (bit 10 clear)
        assert speed == pytest.approx(speed_units, abs=1)
    wait_until(lambda: sdk.ph.read1ByteTxRx(sdk.port, 3, MOVING)[0] == 0)      # the MX move ended ...
    assert sdk.ph.read2ByteTxRx(sdk.port, 3, PRESENT_POSITION)[0] == 3072       # ... on its goal
    # a move back reads as clockwise: bit 10 of Present Speed set
    group.clearParam()
    group.addParam(1, [0x00, 0x02, speed_units & 0xFF, speed_units >> 8])
    wait_until(lambda: sdk.ph.read2ByteTxRx(sdk.port, 1, PRESENT_POSITION)[0] == 768)
    group.txPacket()
    wait_until(lambda: sdk.ph.read2ByteTxRx(sdk.port, 1, PRESENT_SPEED)[0] & 0x400)


def test_moving_speed_0_is_the_models_top_speed(bus, sdk):
    sdk.ph.write1ByteTxRx(sdk.port, 1, TORQUE_ENABLE, 1)
    start = time.monotonic()
    sdk.ph.write4ByteTxRx(sdk.port, 1, GOAL_POSITION, 1023)       # goal 1023, Moving Speed 0
    wait_until(lambda: sdk.ph.read2ByteTxRx(sdk.port, 1, PRESENT_POSITION)[0] == 1023)
    took_s = time.monotonic() - start
    top_dps = 59.0 * 6.0                     # AX-12A: 59 rpm no-load at 12 V (e-Manual)
    assert took_s >= (511 * 300 / 1023) / top_dps - 0.01


def test_bulk_read_answers_mx_servos_in_the_order_asked(bus, sdk):
    # params: 00, then [LEN ID ADDR] per servo (the e-Manual's layout; the SDK's bulkReadTx adds the 00)
    params = [2, 4, PRESENT_POSITION, 4, 3, PRESENT_POSITION]
    assert sdk.ph.bulkReadTx(sdk.port, params, len(params)) == COMM_SUCCESS
    assert sdk.ph.readRx(sdk.port, 4, 2) == ([0x00, 0x08], COMM_SUCCESS, 0)             # 2048
    assert sdk.ph.readRx(sdk.port, 3, 4) == ([0x00, 0x08, 0, 0], COMM_SUCCESS, 0)       # 2048, speed 0


def test_bulk_read_is_not_answered_by_ax_servos(bus, sdk):
    params = [2, 1, PRESENT_POSITION]
    assert sdk.ph.bulkReadTx(sdk.port, params, len(params)) == COMM_SUCCESS
    assert sdk.ph.readRx(sdk.port, 1, 2)[1] == COMM_RX_TIMEOUT


def test_the_sdks_group_bulk_read_cannot_send_on_protocol_1(sdk):
    # dynamixel-sdk 4.1.0: GroupBulkRead passes 4 arguments to Protocol1PacketHandler.bulkReadTx,
    # which takes 3: the driver builds its BULK_READ with the codec (drivers/group_reads.py)
    group = GroupBulkRead(sdk.port, sdk.ph)
    group.addParam(3, PRESENT_POSITION, 2)
    with pytest.raises(TypeError):
        group.txRxPacket()


def test_error_bits_of_the_status_packet(bus, sdk):
    sdk.ph.write1ByteTxRx(sdk.port, 1, TORQUE_ENABLE, 1)
    sdk.ph.write2ByteTxRx(sdk.port, 1, CCW_LIMIT, 600)
    # a goal beyond CCW Angle Limit: the angle limit bit, and the servo does not move there
    assert sdk.ph.write2ByteTxRx(sdk.port, 1, GOAL_POSITION, 700) == (COMM_SUCCESS, ERRBIT_ANGLE)
    assert sdk.ph.read2ByteTxRx(sdk.port, 1, GOAL_POSITION)[0] == 512
    # a value out of its range: the range bit, nothing written
    assert sdk.ph.write1ByteTxRx(sdk.port, 1, STATUS_RETURN_LEVEL, 3) == (COMM_SUCCESS, ERRBIT_RANGE)
    assert sdk.ph.read1ByteTxRx(sdk.port, 1, STATUS_RETURN_LEVEL)[0] == 2
    # ACTION without REG_WRITE, and an instruction 1.0 lacks (REBOOT 0x08): the instruction bit
    assert sdk.ph.action(sdk.port, 1) == COMM_SUCCESS
    packet = [0xFF, 0xFF, 1, 2, 0x08, 0]
    rx, result, error = sdk.ph.txRxPacket(sdk.port, packet)
    assert (result, error) == (COMM_SUCCESS, ERRBIT_INSTRUCTION)


def test_a_bad_checksum_is_answered_with_the_checksum_bit(bus, sdk):
    wire = bytes.fromhex("FF FF 01 04 02 2B 01 00")     # the e-Manual's READ with a wrong checksum
    sdk.port.setPacketTimeout(6)
    sdk.port.writePort(wire)
    rx, result = sdk.ph.rxPacket(sdk.port)
    assert result == COMM_SUCCESS and rx[4] == ERRBIT_CHECKSUM


def test_overload_sets_its_bit_in_every_status_and_cuts_torque(bus, sdk):
    sdk.ph.write1ByteTxRx(sdk.port, 1, TORQUE_ENABLE, 1)
    bus.servo(1).inject_hardware_error("overload")       # Shutdown (18) default 36 selects overload
    value, result, error = sdk.ph.read1ByteTxRx(sdk.port, 1, TORQUE_ENABLE)
    assert (value, result, error) == (0, COMM_SUCCESS, ERRBIT_OVERLOAD)
    assert sdk.ph.write1ByteTxRx(sdk.port, 1, TORQUE_ENABLE, 1)[1] == ERRBIT_OVERLOAD
    assert sdk.ph.read1ByteTxRx(sdk.port, 1, TORQUE_ENABLE)[0] == 0       # stays off while it lasts
    bus.servo(1).power_cycle()
    assert sdk.ph.read1ByteTxRx(sdk.port, 1, TORQUE_ENABLE)[1:] == (COMM_SUCCESS, 0)


@pytest.mark.parametrize("level, pinged, read, written", [(0, True, False, False), (1, True, True, False),
                                                          (2, True, True, True)])
def test_status_return_level(bus, sdk, level, pinged, read, written):
    sdk.ph.write1ByteTxRx(sdk.port, 1, STATUS_RETURN_LEVEL, level)
    # PING is answered at every level (the SDK's ping then READs the model number)
    assert (sdk.ph.txRxPacket(sdk.port, [0xFF, 0xFF, 1, 2, 1, 0])[1] == COMM_SUCCESS) is pinged
    assert (sdk.ph.read1ByteTxRx(sdk.port, 1, 43)[1] == COMM_SUCCESS) is read
    assert (sdk.ph.write1ByteTxRx(sdk.port, 1, 25, 1)[0] == COMM_SUCCESS) is written
    assert bus.servo(1).read_register("LED") == 1                   # executed either way


def test_eeprom_is_writable_with_torque_on_until_locked(bus, sdk):
    sdk.ph.write1ByteTxRx(sdk.port, 1, TORQUE_ENABLE, 1)
    assert sdk.ph.write2ByteTxRx(sdk.port, 1, CW_LIMIT, 100) == (COMM_SUCCESS, 0)
    assert sdk.ph.write1ByteTxRx(sdk.port, 1, LOCK, 1) == (COMM_SUCCESS, 0)
    assert sdk.ph.write2ByteTxRx(sdk.port, 1, CW_LIMIT, 0)[1] == ERRBIT_RANGE
    assert sdk.ph.write2ByteTxRx(sdk.port, 1, GOAL_POSITION, 520) == (COMM_SUCCESS, 0)   # RAM 24..35 stays open
    bus.servo(1).power_cycle()
    assert sdk.ph.write2ByteTxRx(sdk.port, 1, CW_LIMIT, 0) == (COMM_SUCCESS, 0)
    assert sdk.ph.read2ByteTxRx(sdk.port, 1, CW_LIMIT)[0] == 0


def test_the_same_fault_injection_as_on_2_0():
    faults = FaultConfig(drop_rate=1.0, seed=1)
    # patient replies (the default SdkClient): a corrupt reply late on a loaded machine must not be
    # read as the answer to the next request; whatever is left of it is flushed before that one
    with SimBus([ServoSpec1(1)], faults=faults) as bus, SdkClient(bus.port_path) as client:
        client.ph = PacketHandler(1.0)
        assert client.ph.ping(client.port, 1)[1] == COMM_RX_TIMEOUT
        faults.drop_rate, faults.corrupt_rate = 0.0, 1.0
        assert client.ph.read1ByteTxRx(client.port, 1, 43)[1] != COMM_SUCCESS
        faults.corrupt_rate = 0.0
        wait_until_quiet(client.port)
        bus.servo(1).unplug()
        assert client.ph.ping(client.port, 1)[1] == COMM_RX_TIMEOUT
        bus.servo(1).replug()
        assert client.ph.ping(client.port, 1)[:2] == (12, COMM_SUCCESS)


def wait_until_quiet(port, quiet_s: float = 0.3, deadline_s: float = 30.0) -> None:
    """Read and drop bytes until none came for `quiet_s` (a condition, with a generous deadline)."""
    end = time.monotonic() + deadline_s
    last_s = time.monotonic()
    while time.monotonic() - last_s < quiet_s:
        assert time.monotonic() < end, "the emulator kept sending"
        if port.readPort(64):
            last_s = time.monotonic()
        time.sleep(0.01)


def test_one_bus_speaks_one_protocol():
    with pytest.raises(ValueError, match="one protocol"):
        SimBus([ServoSpec(1), ServoSpec1(2)])


# e-Manual (AX-12A, AX-18A, MX-28/64 Protocol 1.0 pages): Moving Speed / Present Speed "about 0.111 rpm"
# (AX) and "about 0.114 rpm" (MX) per unit; positions 1023 units over 300 deg (AX), 4096 over 360 (MX)
MANUAL_UNITS = [("AX-12A", 0.111, 1023 / 300.0, 512), ("AX-18A", 0.111, 1023 / 300.0, 512),
                ("MX-28", 0.114, 4096 / 360.0, 2048), ("MX-64", 0.114, 4096 / 360.0, 2048)]


@pytest.mark.parametrize("model, rpm_per_unit, ticks_per_deg, centre_ticks", MANUAL_UNITS)
def test_the_emulated_servo_moves_at_the_manuals_moving_speed_unit(model, rpm_per_unit, ticks_per_deg,
                                                                   centre_ticks):
    # on the servo's own clock (virtual time): 100 units for 0.5 s, far from the goal and the top speed
    servo = EmulatedServo1(ServoSpec1(1, model), clock=lambda: 0.0)
    assert servo.read(PRESENT_POSITION, 2, 0.0) == (0, centre_ticks.to_bytes(2, "little"))
    units, goal = 100, centre_ticks + 450
    assert servo.write(TORQUE_ENABLE, bytes([1]), 0.0) == 0
    assert servo.write(GOAL_POSITION, goal.to_bytes(2, "little") + units.to_bytes(2, "little"), 0.0) == 0
    error, data = servo.read(PRESENT_POSITION, 4, 0.5)
    position, speed = int.from_bytes(data[:2], "little"), int.from_bytes(data[2:], "little")
    dps = units * rpm_per_unit * 360.0 / 60.0              # AX 66.6 deg/s, MX 68.4 deg/s
    assert error == 0 and position - centre_ticks == pytest.approx(dps * 0.5 * ticks_per_deg, abs=1.0)
    assert speed == units                                  # counter-clockwise: bit 10 clear
    servo.write(GOAL_POSITION, centre_ticks.to_bytes(2, "little"), 0.5)
    back = int.from_bytes(servo.read(PRESENT_SPEED, 2, 0.75)[1], "little")
    assert back == SIGN_CW | units                         # clockwise: bit 10 set, same magnitude


@pytest.mark.parametrize("model, rpm_per_unit, ticks_per_deg, centre_ticks", MANUAL_UNITS)
def test_the_drivers_speed_and_position_units_are_the_manuals(model, rpm_per_unit, ticks_per_deg, centre_ticks):
    joint = JointUnits(model, centre_ticks, 1, -90.0, 90.0)
    dps_per_unit = rpm_per_unit * 360.0 / 60.0
    assert joint.model.ticks_per_deg == pytest.approx(ticks_per_deg, rel=1e-9)
    assert joint.ticks_to_deg(centre_ticks + 1023) == pytest.approx(1023 / ticks_per_deg)
    assert joint.speed_to_dps(100) == pytest.approx(100 * dps_per_unit, rel=1e-9)
    assert joint.speed_to_dps(SIGN_CW | 100) == pytest.approx(-100 * dps_per_unit, rel=1e-9)
    assert joint.moving_speed(100 * dps_per_unit) == 100
    assert joint.moving_speed(30.0) == math.ceil(30.0 / dps_per_unit)   # never slower than asked
    assert joint.moving_speed(0.0) == 1                    # 0 would mean no speed control at all
