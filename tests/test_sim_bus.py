"""The emulated bus through the unchanged dynamixel-sdk: every instruction, access rules, errors.

Expected values come from the ROBOTIS e-Manual (addresses, model numbers, error numbers), written
out here by hand; the emulator's own tables are never used as the reference.
"""
import time

import pytest
from dynamixel_sdk import COMM_RX_TIMEOUT, COMM_SUCCESS, GroupBulkRead, GroupBulkWrite, GroupSyncRead, GroupSyncWrite

from pantilt.sim.bus import SimBus
from pantilt.sim.servo import ServoSpec
from pantilt.sim.testing import SdkClient, no_leaks

# e-Manual X-series addresses
ID, BAUD, RDT, DRIVE_MODE, OP_MODE, SECONDARY_ID = 7, 8, 9, 10, 11, 12
HOMING_OFFSET, VELOCITY_LIMIT, MAX_POS, MIN_POS, SHUTDOWN = 20, 44, 48, 52, 63
TORQUE, LED, SRL, REGISTERED, HW_ERROR, WATCHDOG = 64, 65, 68, 69, 70, 98
GOAL_VELOCITY, PROFILE_ACC, PROFILE_VEL, GOAL_POS = 104, 108, 112, 116
MOVING, PRESENT_VEL, PRESENT_POS, PRESENT_TEMP = 122, 128, 132, 146
# error numbers
RESULT_FAIL, INSTRUCTION_ERR, CRC_ERR, RANGE_ERR, LENGTH_ERR, LIMIT_ERR, ACCESS_ERR = 1, 2, 3, 4, 5, 6, 7
ALERT = 0x80


@pytest.fixture
def bus():
    with SimBus([ServoSpec(1, "XM430-W350"), ServoSpec(2, "XM430-W350")]) as b:
        yield b


@pytest.fixture
def sdk(bus):
    with SdkClient(bus.port_path) as client:
        for sid in (1, 2):   # fast replies (the driver does the same)
            assert client.ph.write1ByteTxRx(client.port, sid, RDT, 0) == (COMM_SUCCESS, 0)
        yield client


def ok(result):
    """Unwrap an SDK (value, comm, error) / (comm, error) tuple that must have succeeded."""
    assert result[-2] == COMM_SUCCESS and result[-1] == 0, result
    return result[0] if len(result) == 3 else None


def w(sdk, sid, addr, size, value):
    fn = {1: sdk.ph.write1ByteTxRx, 2: sdk.ph.write2ByteTxRx, 4: sdk.ph.write4ByteTxRx}[size]
    return fn(sdk.port, sid, addr, value)


def r(sdk, sid, addr, size):
    fn = {1: sdk.ph.read1ByteTxRx, 2: sdk.ph.read2ByteTxRx, 4: sdk.ph.read4ByteTxRx}[size]
    return fn(sdk.port, sid, addr)


def signed32(value):
    return value - (1 << 32) if value & 0x80000000 else value


def test_ping_reports_emanual_model_numbers():
    specs = [ServoSpec(1, "XM430-W350"), ServoSpec(3, "XL430-W250"), ServoSpec(4, "XM540-W270")]
    with SimBus(specs) as bus, SdkClient(bus.port_path) as sdk:
        assert ok(sdk.ph.ping(sdk.port, 1)) == 1020
        assert ok(sdk.ph.ping(sdk.port, 3)) == 1060
        assert ok(sdk.ph.ping(sdk.port, 4)) == 1120
        _, comm, _ = sdk.ph.ping(sdk.port, 2)
        assert comm == COMM_RX_TIMEOUT
        # model-specific defaults: Velocity Limit per e-Manual (200, 265, 128)
        assert [ok(r(sdk, sid, VELOCITY_LIMIT, 4)) for sid in (1, 3, 4)] == [200, 265, 128]


@pytest.mark.slow   # about a second or more of emulator time or examples
def test_broadcast_ping_finds_every_servo_in_id_order():
    specs = [ServoSpec(5), ServoSpec(1, "XL430-W250"), ServoSpec(3, firmware=41)]
    with SimBus(specs) as bus, SdkClient(bus.port_path) as sdk:
        found, comm = sdk.ph.broadcastPing(sdk.port)
        assert comm == COMM_SUCCESS
        assert found == {1: [1060, 48], 3: [1020, 41], 5: [1020, 48]}


def test_read_write_sizes_and_signed_values(sdk):
    ok(w(sdk, 1, LED, 1, 1))
    assert ok(r(sdk, 1, LED, 1)) == 1
    assert ok(r(sdk, 2, LED, 1)) == 0
    ok(w(sdk, 1, HOMING_OFFSET, 4, (-1000) & 0xFFFFFFFF))
    assert signed32(ok(r(sdk, 1, HOMING_OFFSET, 4))) == -1000
    assert ok(r(sdk, 1, PRESENT_POS, 4)) == 2048 - 1000      # Present = shaft + Homing Offset
    ok(w(sdk, 1, PROFILE_VEL, 4, 300))
    assert ok(r(sdk, 1, PROFILE_VEL, 4)) == 300
    assert ok(r(sdk, 1, PRESENT_TEMP, 1)) > 0


def test_read_only_registers_refuse_writes(sdk):
    assert w(sdk, 1, PRESENT_POS, 4, 100) == (COMM_SUCCESS, ACCESS_ERR)
    assert w(sdk, 1, 0, 2, 1) == (COMM_SUCCESS, ACCESS_ERR)            # Model Number
    assert w(sdk, 1, HW_ERROR, 1, 0) == (COMM_SUCCESS, ACCESS_ERR)
    assert ok(r(sdk, 1, PRESENT_POS, 4)) == 2048


def test_eeprom_locked_while_torque_on(sdk):
    ok(w(sdk, 1, TORQUE, 1, 1))
    assert w(sdk, 1, OP_MODE, 1, 4) == (COMM_SUCCESS, ACCESS_ERR)
    assert w(sdk, 1, MAX_POS, 4, 3000) == (COMM_SUCCESS, ACCESS_ERR)
    assert ok(r(sdk, 1, OP_MODE, 1)) == 3
    ok(w(sdk, 1, LED, 1, 1))                                           # RAM stays writable
    ok(w(sdk, 1, TORQUE, 1, 0))
    ok(w(sdk, 1, OP_MODE, 1, 4))
    assert ok(r(sdk, 1, OP_MODE, 1)) == 4


def test_range_length_and_address_errors(sdk):
    assert w(sdk, 1, LED, 1, 2) == (COMM_SUCCESS, RANGE_ERR)
    assert w(sdk, 1, OP_MODE, 1, 2) == (COMM_SUCCESS, RANGE_ERR)       # no mode 2
    assert w(sdk, 1, SRL, 1, 3) == (COMM_SUCCESS, RANGE_ERR)
    assert w(sdk, 1, 14, 1, 0) == (COMM_SUCCESS, ACCESS_ERR)           # reserved address
    assert w(sdk, 1, GOAL_POS, 1, 5) == (COMM_SUCCESS, LENGTH_ERR)     # 1 byte of a 4-byte register
    data, comm, err = sdk.ph.readTxRx(sdk.port, 1, 2000, 4)            # past the table
    assert (comm, err) == (COMM_SUCCESS, ACCESS_ERR) and len(data) < 4   # SDK hands back the CRC bytes


def test_goal_outside_position_limits_is_refused_and_servo_stays(bus, sdk):
    ok(w(sdk, 1, MAX_POS, 4, 3000))
    ok(w(sdk, 1, MIN_POS, 4, 1000))
    ok(w(sdk, 1, TORQUE, 1, 1))
    assert w(sdk, 1, GOAL_POS, 4, 3500) == (COMM_SUCCESS, LIMIT_ERR)
    assert w(sdk, 1, GOAL_POS, 4, 500) == (COMM_SUCCESS, LIMIT_ERR)
    time.sleep(0.05)
    assert ok(r(sdk, 1, PRESENT_POS, 4)) == 2048
    assert ok(r(sdk, 1, GOAL_POS, 4)) == 2048
    ok(w(sdk, 1, GOAL_POS, 4, 2100))
    _wait_still(sdk, 1)
    assert ok(r(sdk, 1, PRESENT_POS, 4)) == 2100


def _wait_still(sdk, sid, timeout_s=5.0):
    deadline = time.monotonic() + timeout_s
    while ok(r(sdk, sid, MOVING, 1)):
        assert time.monotonic() < deadline, "servo never stopped"
        time.sleep(0.01)


def test_reg_write_waits_for_action(sdk):
    ok(w(sdk, 1, TORQUE, 1, 1))
    ok(w(sdk, 2, TORQUE, 1, 1))
    for sid in (1, 2):
        ok(sdk.ph.regWriteTxRx(sdk.port, sid, GOAL_POS, 4, list((2148).to_bytes(4, "little"))))
        assert ok(r(sdk, sid, REGISTERED, 1)) == 1
    time.sleep(0.05)
    assert ok(r(sdk, 1, GOAL_POS, 4)) == 2048
    assert sdk.ph.action(sdk.port, 0xFE) == COMM_SUCCESS
    for sid in (1, 2):
        _wait_still(sdk, sid)
        assert ok(r(sdk, sid, PRESENT_POS, 4)) == 2148
        assert ok(r(sdk, sid, REGISTERED, 1)) == 0


def test_factory_reset_options():
    with SimBus([ServoSpec(7)]) as bus, SdkClient(bus.port_path) as sdk:
        ok(w(sdk, 7, RDT, 1, 0))
        ok(w(sdk, 7, LED, 1, 1))
        ok(w(sdk, 7, VELOCITY_LIMIT, 4, 50))
        ok(sdk.ph.factoryReset(sdk.port, 7, 0x02))                       # keeps ID and baud
        assert ok(r(sdk, 7, RDT, 1)) == 250 and ok(r(sdk, 7, VELOCITY_LIMIT, 4)) == 200
        ok(w(sdk, 7, RDT, 1, 0))
        sdk.ph.factoryReset(sdk.port, 0xFE, 0xFF)                       # broadcast "all": refused
        assert ok(r(sdk, 7, RDT, 1)) == 0
        ok(sdk.ph.factoryReset(sdk.port, 7, 0xFF))                       # everything, ID back to 1
        assert sdk.ph.ping(sdk.port, 7)[1] == COMM_RX_TIMEOUT
        assert ok(sdk.ph.ping(sdk.port, 1)) == 1020
        assert ok(r(sdk, 1, BAUD, 1)) == 1                               # 57600, the factory default
        assert bus.servo(1) is bus.servo(7)


def test_hardware_error_shutdown_alert_and_reboot_recovery(bus, sdk):
    ok(w(sdk, 1, TORQUE, 1, 1))
    bus.servo(1).inject_hardware_error("overload")
    _, comm, err = sdk.ph.ping(sdk.port, 1)
    assert comm == COMM_SUCCESS and err == ALERT
    value, comm, err = r(sdk, 1, HW_ERROR, 1)
    assert (value, err) == (0x20, ALERT)                                 # bit 5 overload
    assert r(sdk, 1, TORQUE, 1)[0] == 0                                  # Shutdown turned torque off
    assert w(sdk, 1, TORQUE, 1, 1) == (COMM_SUCCESS, ALERT | RESULT_FAIL)
    assert ok(sdk.ph.ping(sdk.port, 2)) == 1020                          # the other servo is fine
    assert sdk.ph.reboot(sdk.port, 1) == (COMM_SUCCESS, ALERT)
    deadline = time.monotonic() + 2.0
    while sdk.ph.ping(sdk.port, 1)[1] != COMM_SUCCESS:                  # silent while booting
        assert time.monotonic() < deadline
    assert ok(r(sdk, 1, HW_ERROR, 1)) == 0
    ok(w(sdk, 1, TORQUE, 1, 1))


def test_error_outside_shutdown_mask_alerts_but_keeps_torque(bus, sdk):
    ok(w(sdk, 1, TORQUE, 1, 1))
    bus.servo(1).inject_hardware_error("voltage")                        # bit 0, not in 0x34
    value, comm, err = r(sdk, 1, HW_ERROR, 1)
    assert (value, err) == (0x01, ALERT)
    assert r(sdk, 1, TORQUE, 1)[0] == 1


def test_clear_multi_turn(bus, sdk):
    ok(w(sdk, 1, OP_MODE, 1, 4))                                         # extended position
    bus.servo(1).move_horn_ticks(5000)
    assert ok(r(sdk, 1, PRESENT_POS, 4)) == 7048
    ok(sdk.ph.clearMultiTurn(sdk.port, 1))
    assert ok(r(sdk, 1, PRESENT_POS, 4)) == 7048 % 4096


def test_status_return_level(bus, sdk):
    sdk.ph.write1ByteTxOnly(sdk.port, 1, SRL, 1)
    time.sleep(0.01)
    assert w(sdk, 1, LED, 1, 1)[0] == COMM_RX_TIMEOUT                    # WRITE not answered...
    assert ok(r(sdk, 1, LED, 1)) == 1                                    # ...but done; READ answered
    sdk.ph.write1ByteTxOnly(sdk.port, 1, SRL, 0)
    time.sleep(0.01)
    assert r(sdk, 1, LED, 1)[1] == COMM_RX_TIMEOUT
    assert ok(sdk.ph.ping(sdk.port, 1)) == 1020                          # PING always answered
    assert bus.servo(1).read_register("Status Return Level") == 0


def test_return_delay_time_is_honoured():
    with SimBus([ServoSpec(1)]) as bus, SdkClient(bus.port_path) as sdk:
        rtts = []
        for _ in range(5):
            t0 = time.perf_counter()
            ok(sdk.ph.ping(sdk.port, 1))
            rtts.append(time.perf_counter() - t0)
        assert min(rtts) >= 250 * 2e-6                                   # default 250 x 2 us
        ok(w(sdk, 1, RDT, 1, 254))
        t0 = time.perf_counter()
        ok(sdk.ph.ping(sdk.port, 1))
        assert time.perf_counter() - t0 >= 254 * 2e-6


def test_sync_write_and_sync_read_in_id_list_order(sdk):
    for sid in (1, 2):
        ok(w(sdk, sid, TORQUE, 1, 1))
    gw = GroupSyncWrite(sdk.port, sdk.ph, GOAL_POS, 4)
    gw.addParam(1, list((2100).to_bytes(4, "little")))
    gw.addParam(2, list((1900).to_bytes(4, "little")))
    assert gw.txPacket() == COMM_SUCCESS
    _wait_still(sdk, 1)
    _wait_still(sdk, 2)
    gr = GroupSyncRead(sdk.port, sdk.ph, PRESENT_POS, 4)
    gr.addParam(2)       # the SDK waits for the replies in this order and skips others
    gr.addParam(1)
    assert gr.txRxPacket() == COMM_SUCCESS
    assert (gr.getData(1, PRESENT_POS, 4), gr.getData(2, PRESENT_POS, 4)) == (2100, 1900)
    assert gr.fastSyncRead() == COMM_SUCCESS
    assert (gr.getData(1, PRESENT_POS, 4), gr.getData(2, PRESENT_POS, 4)) == (2100, 1900)


def test_profile_and_goal_in_one_sync_write_at_108(sdk):
    for sid in (1, 2):
        ok(w(sdk, sid, TORQUE, 1, 1))
    gw = GroupSyncWrite(sdk.port, sdk.ph, PROFILE_ACC, 12)
    for sid, goal in ((1, 2300), (2, 1800)):
        gw.addParam(sid, list((40).to_bytes(4, "little") + (250).to_bytes(4, "little")
                              + goal.to_bytes(4, "little")))
    assert gw.txPacket() == COMM_SUCCESS
    assert ok(r(sdk, 1, PROFILE_VEL, 4)) == 250 and ok(r(sdk, 2, PROFILE_ACC, 4)) == 40
    assert ok(r(sdk, 2, GOAL_POS, 4)) == 1800


def test_bulk_read_write_and_fast_bulk_read(sdk):
    gw = GroupBulkWrite(sdk.port, sdk.ph)
    gw.addParam(1, LED, 1, [1])
    gw.addParam(2, PROFILE_VEL, 4, list((77).to_bytes(4, "little")))
    assert gw.txPacket() == COMM_SUCCESS
    assert ok(r(sdk, 1, LED, 1)) == 1 and ok(r(sdk, 2, PROFILE_VEL, 4)) == 77
    gr = GroupBulkRead(sdk.port, sdk.ph)
    gr.addParam(2, PROFILE_VEL, 4)
    gr.addParam(1, PRESENT_POS, 4)
    assert gr.txRxPacket() == COMM_SUCCESS
    assert (gr.getData(2, PROFILE_VEL, 4), gr.getData(1, PRESENT_POS, 4)) == (77, 2048)
    assert gr.fastBulkRead() == COMM_SUCCESS
    assert (gr.getData(2, PROFILE_VEL, 4), gr.getData(1, PRESENT_POS, 4)) == (77, 2048)


@pytest.mark.slow   # about a second or more of emulator time or examples
def test_bus_watchdog_stops_and_locks_goal_until_cleared(bus, sdk):
    ok(w(sdk, 1, TORQUE, 1, 1))
    ok(w(sdk, 1, PROFILE_VEL, 4, 20))                  # slow: still moving when the watchdog bites
    ok(w(sdk, 1, WATCHDOG, 1, 15))                     # 15 x 20 ms
    ok(w(sdk, 1, GOAL_POS, 4, 4000))
    time.sleep(0.8)
    assert ok(r(sdk, 1, WATCHDOG, 1)) == 0xFF          # expired reads -1
    stopped_at = ok(r(sdk, 1, PRESENT_POS, 4))
    assert 2048 < stopped_at < 4000
    assert ok(r(sdk, 1, MOVING, 1)) == 0
    assert w(sdk, 1, GOAL_POS, 4, 3000) == (COMM_SUCCESS, RANGE_ERR)
    ok(w(sdk, 1, WATCHDOG, 1, 0))
    ok(w(sdk, 1, GOAL_POS, 4, stopped_at + 10))
    assert ok(r(sdk, 1, GOAL_POS, 4)) == stopped_at + 10


def test_bus_watchdog_fed_by_traffic_does_not_expire(bus, sdk):
    ok(w(sdk, 1, TORQUE, 1, 1))
    ok(w(sdk, 1, WATCHDOG, 1, 127))                    # 2.54 s
    for _ in range(10):
        ok(sdk.ph.ping(sdk.port, 1))
        time.sleep(0.03)
    assert ok(r(sdk, 1, WATCHDOG, 1)) == 127
    assert ok(r(sdk, 2, WATCHDOG, 1)) == 0


def test_drive_mode_reverse_mirrors_position(bus, sdk):
    ok(w(sdk, 1, DRIVE_MODE, 1, 1))
    bus.servo(1).move_horn_ticks(100)
    bus.servo(2).move_horn_ticks(100)
    assert ok(r(sdk, 1, PRESENT_POS, 4)) == 2048 - 100
    assert ok(r(sdk, 2, PRESENT_POS, 4)) == 2048 + 100
    ok(w(sdk, 1, TORQUE, 1, 1))
    ok(w(sdk, 1, GOAL_POS, 4, 2048))
    _wait_still(sdk, 1)
    assert ok(r(sdk, 1, PRESENT_POS, 4)) == 2048


def test_horn_stays_with_torque_off_and_cannot_be_turned_with_torque_on(bus, sdk):
    ok(w(sdk, 1, GOAL_POS, 4, 3000))                   # torque off: goal stored, no motion
    time.sleep(0.05)
    assert ok(r(sdk, 1, PRESENT_POS, 4)) == 2048
    ok(w(sdk, 1, TORQUE, 1, 1))
    assert ok(r(sdk, 1, GOAL_POS, 4)) == 2048          # torque on takes the present position as goal
    with pytest.raises(RuntimeError):
        bus.servo(1).move_horn_ticks(10)


def test_operating_mode_change_resets_profile(sdk):
    ok(w(sdk, 1, PROFILE_VEL, 4, 100))
    ok(w(sdk, 1, PROFILE_ACC, 4, 10))
    ok(w(sdk, 1, OP_MODE, 1, 4))
    assert (ok(r(sdk, 1, PROFILE_VEL, 4)), ok(r(sdk, 1, PROFILE_ACC, 4))) == (0, 0)


def test_id_change_and_secondary_id(bus, sdk):
    ok(w(sdk, 2, ID, 1, 9))
    assert sdk.ph.ping(sdk.port, 2)[1] == COMM_RX_TIMEOUT
    assert ok(sdk.ph.ping(sdk.port, 9)) == 1020
    for sid in (1, 9):
        ok(w(sdk, sid, SECONDARY_ID, 1, 20))
    sdk.ph.write1ByteTxOnly(sdk.port, 20, LED, 1)     # executed by both, answered by none
    time.sleep(0.02)
    assert ok(r(sdk, 1, LED, 1)) == 1 and ok(r(sdk, 9, LED, 1)) == 1


def test_unknown_instruction_and_control_table_backup(sdk):
    _, comm, err = sdk.ph.txRxPacket(sdk.port, [0, 0, 0, 0, 1, 3, 0, 0x7F, 0, 0])
    assert (comm, err) == (COMM_SUCCESS, INSTRUCTION_ERR)
    backup = [0, 0, 0, 0, 1, 8, 0, 0x20, 1, 0x43, 0x54, 0x52, 0x4C, 0, 0]   # 01 "CTRL": store
    _, comm, err = sdk.ph.txRxPacket(sdk.port, list(backup))
    assert (comm, err) == (COMM_SUCCESS, 0)
    ok(w(sdk, 1, VELOCITY_LIMIT, 4, 33))
    restore = list(backup)
    restore[8] = 2                                                          # 02 "CTRL": restore
    _, comm, err = sdk.ph.txRxPacket(sdk.port, restore)
    assert (comm, err) == (COMM_SUCCESS, 0)
    assert ok(r(sdk, 1, VELOCITY_LIMIT, 4)) == 200


def test_close_is_idempotent_and_releases_everything():
    bus = SimBus([ServoSpec(1)]).start()
    path = bus.port_path
    assert bus.running
    bus.close()
    bus.close()
    assert not bus.running and path


def test_match_baud_servo_answers_only_at_its_baud_rate():
    with SimBus([ServoSpec(1)], match_baud=True) as bus:     # Baud Rate register 3 = 1 Mbps
        with SdkClient(bus.port_path, 57600) as sdk:
            assert sdk.ph.ping(sdk.port, 1)[1] == COMM_RX_TIMEOUT
            sdk.port.setBaudRate(1_000_000)
            assert ok(sdk.ph.ping(sdk.port, 1)) == 1020
            sdk.ph.write1ByteTxOnly(sdk.port, 1, BAUD, 1)   # now 57600
            time.sleep(0.02)
            assert sdk.ph.ping(sdk.port, 1)[1] == COMM_RX_TIMEOUT
            sdk.port.setBaudRate(57600)
            assert ok(sdk.ph.ping(sdk.port, 1)) == 1020


def test_embedded_bus_has_the_servos_of_the_config():
    import dataclasses

    from pantilt.controller.runtime.sim_factory import start_embedded_bus
    from pantilt.controller.settings.model import DEFAULT_HEAD

    head = dataclasses.replace(DEFAULT_HEAD, tilt=dataclasses.replace(
        DEFAULT_HEAD.tilt, servo_id=5, model="XL430-W250", zero_offset_ticks=1500))
    bus = start_embedded_bus(head)
    try:
        with SdkClient(bus.port_path) as sdk:
            assert ok(sdk.ph.ping(sdk.port, 1)) == 1020
            assert ok(sdk.ph.ping(sdk.port, 5)) == 1060
            assert ok(r(sdk, 5, PRESENT_POS, 4)) == 1500          # horn starts at the joint's zero
            assert ok(r(sdk, 1, PRESENT_POS, 4)) == 2048
    finally:
        bus.close()
    assert not bus.running


def test_indirect_addresses_map_data_bytes_onto_other_registers(bus, sdk):
    INDIRECT_ADDRESS_1, INDIRECT_DATA_1 = 168, 224               # e-Manual X-series
    for k in range(4):
        ok(w(sdk, 1, INDIRECT_ADDRESS_1 + 2 * k, 2, PRESENT_POS + k))       # data 1..4 -> 132..135
        ok(w(sdk, 1, INDIRECT_ADDRESS_1 + 2 * (4 + k), 2, GOAL_POS + k))    # data 5..8 -> 116..119
    bus.servo(1).move_horn_ticks(300)
    data, comm, err = sdk.ph.readTxRx(sdk.port, 1, INDIRECT_DATA_1, 4)
    assert (comm, err) == (COMM_SUCCESS, 0) and int.from_bytes(bytes(data), "little") == 2348
    ok(w(sdk, 1, TORQUE, 1, 1))
    ok(w(sdk, 1, INDIRECT_DATA_1 + 4, 4, 2500))                   # Goal Position through data 5..8
    assert ok(r(sdk, 1, GOAL_POS, 4)) == 2500
    _wait_still(sdk, 1)
    assert ok(r(sdk, 1, INDIRECT_DATA_1, 4)) == 2500
    assert w(sdk, 1, INDIRECT_DATA_1, 4, 7) == (COMM_SUCCESS, ACCESS_ERR)    # Present Position: read-only
    assert w(sdk, 1, INDIRECT_ADDRESS_1, 2, 10) == (COMM_SUCCESS, RANGE_ERR)  # EEPROM targets refused


def test_leak_check_catches_an_unclosed_bus():
    bus = None
    with pytest.raises(AssertionError, match="leaked after .*thread"):
        with no_leaks(timeout_s=0.2):
            bus = SimBus([ServoSpec(1)]).start()
    bus.close()
