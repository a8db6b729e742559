"""Motion of emulated servos against the e-Manual's profile formulas.

Reference (e-Manual, "Profile Velocity"/"Profile Acceleration"): velocity-based trapezoid with
accel time t1 = 64 * PV / PA ms and, rest to rest, total time t1 + 64 * dPos / PV ms; time-based:
total = PV ms with ramps of PA ms. Real-time tests bracket each reading between the times the
request could have been served, so they hold on a loaded machine.
"""
import math
import time

import pytest
from dynamixel_sdk import COMM_SUCCESS

from pantilt.sim.bus import SimBus
from pantilt.sim.servo import EmulatedServo, ServoSpec
from pantilt.sim.testing import SdkClient

RDT, DRIVE_MODE, OP_MODE, VELOCITY_LIMIT, TORQUE = 9, 10, 11, 44, 64
GOAL_VELOCITY, PROFILE_ACC, PROFILE_VEL, GOAL_POS = 104, 108, 112, 116
MOVING, MOVING_STATUS, PRESENT_VEL, PRESENT_POS = 122, 123, 128, 132


def trapezoid_ref(dpos, pv, pa):
    """x(t) of an e-Manual velocity-based move of dpos ticks from rest (t in s)."""
    t1 = 0.064 * pv / pa                       # accel time, s
    t_total = t1 + 0.064 * abs(dpos) / pv       # trapezoid (t1 < t2)
    v = abs(dpos) / (t_total - t1)             # ticks/s at cruise
    a = v / t1

    def x(t):
        t = min(max(t, 0.0), t_total)
        if t < t1:
            s = 0.5 * a * t * t
        elif t < t_total - t1:
            s = 0.5 * a * t1 * t1 + v * (t - t1)
        else:
            s = abs(dpos) - 0.5 * a * (t_total - t) ** 2
        return math.copysign(s, dpos)

    return x, t_total


def time_based_ref(dpos, total_s, accel_s):
    v = dpos / (total_s - accel_s)
    a = v / accel_s

    def x(t):
        t = min(max(t, 0.0), total_s)
        if t < accel_s:
            return 0.5 * a * t * t
        if t < total_s - accel_s:
            return 0.5 * a * accel_s ** 2 + v * (t - accel_s)
        return dpos - 0.5 * a * (total_s - t) ** 2

    return x, total_s


def _setup(sdk, sid, writes):
    ph, port = sdk.ph, sdk.port
    assert ph.write1ByteTxRx(port, sid, RDT, 0) == (COMM_SUCCESS, 0)
    for addr, size, value in writes:
        fn = {1: ph.write1ByteTxRx, 4: ph.write4ByteTxRx}[size]
        assert fn(port, sid, addr, value) == (COMM_SUCCESS, 0)
    assert ph.write1ByteTxRx(port, sid, TORQUE, 1) == (COMM_SUCCESS, 0)


def _run_move(sdk, sid, start, goal, ref, t_total, tol_ticks=3):
    """Command `goal`, poll until Moving = 0, check every reading against `ref`; returns duration."""
    ph, port = sdk.ph, sdk.port
    t_send = time.monotonic()
    assert ph.write4ByteTxRx(port, sid, GOAL_POS, goal) == (COMM_SUCCESS, 0)
    t_ack = time.monotonic()
    while True:
        t_rb = time.monotonic()
        pos, comm, err = ph.read4ByteTxRx(port, sid, PRESENT_POS)
        moving, moving_comm, moving_err = ph.read1ByteTxRx(port, sid, MOVING)
        t_ra = time.monotonic()
        assert comm == COMM_SUCCESS and err == 0
        if moving_comm != COMM_SUCCESS or moving_err:   # a lost read is not "stopped": ask again
            assert t_rb - t_send < t_total + 2.0, "Moving never read"
            continue
        # the read was served somewhere in [t_rb - t_ack, t_ra - t_send] after the write was
        bounds = sorted((start + ref(t_rb - t_ack), start + ref(t_ra - t_send)))
        assert bounds[0] - tol_ticks <= pos <= bounds[1] + tol_ticks, (pos, bounds, t_rb - t_send)
        if not moving:
            duration_hi = t_ra - t_send
            break
        assert t_rb - t_send < t_total + 2.0, "move never finished"
        time.sleep(0.02)
    assert duration_hi >= t_total - 0.01          # it can never finish early
    assert duration_hi <= t_total + 1.0           # generous: a loaded machine polls late
    assert ph.read4ByteTxRx(port, sid, PRESENT_POS)[0] == goal     # read after Moving went 0
    return duration_hi


@pytest.mark.slow   # about a second or more of emulator time or examples
def test_velocity_based_trapezoid_follows_emanual_formula():
    with SimBus([ServoSpec(1)]) as bus, SdkClient(bus.port_path) as sdk:
        pv, pa, dpos = 150, 30, 1500
        _setup(sdk, 1, [(PROFILE_ACC, 4, pa), (PROFILE_VEL, 4, pv)])
        ref, t_total = trapezoid_ref(dpos, pv, pa)
        assert t_total == pytest.approx(0.96)
        _run_move(sdk, 1, 2048, 2048 + dpos, ref, t_total)


@pytest.mark.slow   # about a second or more of emulator time or examples
def test_time_based_profile_lasts_profile_velocity_ms():
    with SimBus([ServoSpec(1)]) as bus, SdkClient(bus.port_path) as sdk:
        _setup(sdk, 1, [(DRIVE_MODE, 1, 0x04), (PROFILE_ACC, 4, 200), (PROFILE_VEL, 4, 800)])
        ref, t_total = time_based_ref(-1000, 0.8, 0.2)
        _run_move(sdk, 1, 2048, 1048, ref, t_total)


def test_profile_velocity_zero_is_a_step_at_velocity_limit():
    with SimBus([ServoSpec(1)]) as bus, SdkClient(bus.port_path) as sdk:
        _setup(sdk, 1, [(VELOCITY_LIMIT, 4, 100)])
        v = 100 * 0.229 * 4096 / 60                  # ticks/s at Velocity Limit
        dpos = 800
        _run_move(sdk, 1, 2048, 2048 + dpos, lambda t: min(max(t, 0.0) * v, dpos), dpos / v)
        status, _, _ = sdk.ph.read1ByteTxRx(sdk.port, 1, MOVING_STATUS)
        assert status & 0x30 == 0x00 and status & 0x01     # step profile, in position


# ----------------------------------------------------------------------- deterministic, fake clock
class FakeClock:
    def __init__(self):
        self.t = 1000.0

    def __call__(self):
        return self.t


def _servo(**spec):
    clock = FakeClock()
    servo = EmulatedServo(ServoSpec(1, **spec), clock=clock)
    return servo, clock


def _write(servo, clock, addr, value, size=4):
    assert servo.write(addr, int(value).to_bytes(size, "little", signed=True), clock.t) == 0


def test_positions_are_whole_ticks_of_the_profile_and_velocity_reads_profile_velocity():
    servo, clock = _servo()
    pv, pa, dpos = 200, 50, 2000
    _write(servo, clock, PROFILE_ACC, pa)
    _write(servo, clock, PROFILE_VEL, pv)
    _write(servo, clock, TORQUE, 1, 1)
    t0 = clock.t
    _write(servo, clock, GOAL_POS, 2048 + dpos)
    ref, t_total = trapezoid_ref(dpos, pv, pa)
    for k in range(1, 40):
        clock.t = t0 + t_total * k / 40
        pos = servo.read_register("Present Position")
        # the e-Manual's 64 ms constant is 63.96 exactly: within 0.1 % of the travel
        assert abs(pos - (2048 + ref(clock.t - t0))) <= 0.001 * dpos + 1
        assert isinstance(pos, int)
    clock.t = t0 + t_total / 2                       # mid-cruise
    assert servo.read_register("Present Velocity") == pv
    assert servo.read_register("Moving") == 1
    assert servo.read_register("Moving Status") == 0x30 | 0x02      # trapezoid, profile ongoing
    clock.t = t0 + t_total + 0.01
    assert servo.read_register("Present Position") == 2048 + dpos
    assert servo.read_register("Present Velocity") == 0
    assert servo.read_register("Moving") == 0
    assert servo.read_register("Moving Status") & 0x03 == 0x01      # in position, no profile


def test_short_move_is_triangular():
    servo, clock = _servo()
    _write(servo, clock, PROFILE_ACC, 10)
    _write(servo, clock, PROFILE_VEL, 300)
    _write(servo, clock, TORQUE, 1, 1)
    _write(servo, clock, GOAL_POS, 2148)
    clock.t += 0.05
    assert servo.read_register("Moving Status") & 0x30 == 0x20
    # triangle: the peak stays below Profile Velocity, total time 2 * sqrt(d / a)
    a = 10 * 214.577 * 4096 / 3600
    clock.t += 2 * math.sqrt(100 / a) - 0.05 + 1e-3
    assert servo.read_register("Present Position") == 2148


def test_new_goal_mid_move_keeps_velocity_continuous():
    servo, clock = _servo()
    _write(servo, clock, PROFILE_ACC, 20)
    _write(servo, clock, PROFILE_VEL, 100)
    _write(servo, clock, TORQUE, 1, 1)
    _write(servo, clock, GOAL_POS, 4000)
    clock.t += 0.5
    v_before = servo.read_register("Present Velocity")
    x_before = servo.read_register("Present Position")
    _write(servo, clock, GOAL_POS, 1000)               # reverse while moving forward
    assert servo.read_register("Present Velocity") == v_before
    assert servo.read_register("Present Position") == x_before
    clock.t += 0.05
    assert 0 < servo.read_register("Present Velocity") < v_before     # decelerating, not reversed yet
    peak = 0
    for _ in range(400):
        clock.t += 0.01
        peak = max(peak, servo.read_register("Present Position"))
    assert peak > x_before                                # overshoots by the stopping distance
    assert servo.read_register("Present Position") == 1000


def test_velocity_mode_turns_at_goal_velocity():
    servo, clock = _servo()
    _write(servo, clock, OP_MODE, 1, 1)
    _write(servo, clock, TORQUE, 1, 1)
    _write(servo, clock, GOAL_VELOCITY, -50)
    clock.t += 2.0
    expected = 2048 - 50 * 0.229 * 4096 / 60 * 2.0
    assert servo.read_register("Present Position") == pytest.approx(expected, abs=1)
    assert servo.read_register("Present Velocity") == -50
    assert servo.write(GOAL_VELOCITY, (300).to_bytes(4, "little"), clock.t) == 6   # > Velocity Limit


def test_reboot_wraps_position_mode_into_one_turn():
    servo, clock = _servo(boot_time_s=0.0)
    servo.move_horn_ticks(4096 + 100)
    assert servo.read_register("Present Position") == 2048 + 4096 + 100
    servo.reboot(clock.t)
    assert servo.read_register("Present Position") == 2048 + 100


def test_watchdog_stop_happens_at_the_deadline_not_when_noticed():
    servo, clock = _servo()
    _write(servo, clock, PROFILE_VEL, 100)
    _write(servo, clock, TORQUE, 1, 1)
    _write(servo, clock, 98, 10, 1)                        # 200 ms
    _write(servo, clock, GOAL_POS, 4000)
    v = 100 * 0.229 * 4096 / 60
    clock.t += 5.0                                        # nobody looked for 5 s
    assert servo.read_register("Present Position") == round(2048 + 0.2 * v)
    assert servo.read_register("Bus Watchdog") == 0xFF
