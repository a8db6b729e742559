"""The fault matrix (issue 6): each fault a bus can produce, injected into the emulator while
`pantilt move-to` streams a move.

Faults that need no separate process (transient faults, a silent servo, a hardware error) run the
command in this process (`cli.app.main(argv)`, `--sim` on virtual time: `sim_factory.virtual_sim`
with the faults `pantilt sim` would inject), so their timing bounds hold on virtual time, however
loaded the machine is. What needs real processes (the port vanishing with the emulator's process,
signals, kill -9, a second controller) runs a `pantilt sim` process and a `pantilt move-to` process,
as a user would run them, and waits on conditions with generous deadlines.

For every case: the exit code, the message (it names the servo ID or the fault), the final state of
the emulated servos (torque, Moving, position, Goal Position, Hardware Error Status, Bus Watchdog:
read through the unchanged dynamixel-sdk on a `pantilt sim` process's pty, from the servos' registers
on virtual time), and the trace's completeness: every streamed tick has a row
(rows >= the summary's ticks_sent), the last commanded row is the Goal Position the servo holds, and
the closing `# stop: ...` line names the reason.

Transient faults (lost or corrupt replies, noise between packets, extra latency) must be ridden out:
exit 0 and the head arrives. A servo that goes silent, a hardware error or the port vanishing ends
the move non-zero within 0.5 s (of virtual time: exact), naming the servo, the bit and the way out,
or the port in one clear line; signals decelerate to a stop; and a controller killed with -9 leaves
servos that stop by themselves (Bus Watchdog expired: 0xFF, goals refused until it is cleared).
No bound here is on wall-clock time; the measured delays are printed (`pytest -s`).
"""
from __future__ import annotations

import contextlib
import re
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest
from dynamixel_sdk import COMM_SUCCESS

from pantilt.controller.cli import app as cli
from pantilt.controller.runtime.sim_factory import VirtualSim, virtual_sim
from pantilt.controller.runtime.trace import read_trace
from pantilt.controller.settings.model import DEFAULT_HEAD
from pantilt.sim.faults import FaultConfig, parse_fault_spec
from pantilt.sim.testing import SdkClient

pytestmark = pytest.mark.slow   # a second or more each (`make test-fast` skips)
contract = pytest.mark.contract  # a `pantilt sim` and a `pantilt move-to` process, as a user runs them
SEED = 6                  # the fault draws' seed (`pantilt sim --seed 6` in the process cases)

CLI = [sys.executable, "-m", "pantilt.controller"]
# X-series control table (e-Manual), independent of the driver's register module
ADDR = {"torque": (64, 1), "hw_error": (70, 1), "watchdog": (98, 1), "goal": (116, 4), "moving": (122, 1),
        "position": (132, 4)}
DEG_PER_TICK = 360.0 / 4096
ZERO_TICKS = 2048
RATE_HZ = DEFAULT_HEAD.motion.control_rate_hz
SILENT_STOP_S = 0.5           # issue 6: a silent servo ends the command within this of the fault


# ------------------------------------------------------------------------------------ helpers
class Sim:
    def __init__(self, proc: subprocess.Popen, port: str, ready_s: float):
        self.proc, self.port, self.ready_s = proc, port, ready_s


@contextlib.contextmanager
def serve(*flags: str):
    """A `pantilt sim` process (default head: pan ID 1, tilt ID 2) with `flags`; yields a Sim."""
    proc = subprocess.Popen([*CLI, "sim", "--seed", "6", *flags], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        port = proc.stdout.readline().strip()
        ready_s = time.monotonic()   # the bus (and its fault schedule) started just before this
        assert port.startswith("/dev/"), proc.stderr.read()
        yield Sim(proc, port, ready_s)
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
        proc.stdout.close()      # now: a failed test's traceback keeps `proc`, and would keep its pipes
        proc.stderr.close()


def move(port: str, trace, pan: float, tilt: float, speed: float, accel: float = 360.0) -> subprocess.Popen:
    return subprocess.Popen([*CLI, "move-to", "--port", port, "--pan", str(pan), "--tilt", str(tilt),
                             "--speed", str(speed), "--accel", str(accel), "--trace", str(trace)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def finish(proc: subprocess.Popen, timeout_s: float = 60.0) -> tuple[int, str, str, float]:
    """(exit code, stdout, stderr, monotonic time the user was told): when the `error:` line reached
    stderr, or when the process ended if it printed none."""
    told_s: list[float] = []
    chunks: dict[str, list[str]] = {"out": [], "err": []}

    def pump(stream, key):
        for text in stream:
            if key == "err" and not told_s and ": error: " in text:
                told_s.append(time.monotonic())
            chunks[key].append(text)

    threads = [threading.Thread(target=pump, args=(proc.stdout, "out"), daemon=True),
               threading.Thread(target=pump, args=(proc.stderr, "err"), daemon=True)]
    for thread in threads:
        thread.start()
    proc.wait(timeout=timeout_s)
    ended_s = time.monotonic()
    for thread in threads:
        thread.join(timeout=10)
    proc.stdout.close()
    proc.stderr.close()
    return proc.returncode, "".join(chunks["out"]), "".join(chunks["err"]), (told_s or [ended_s])[0]


def wait_rows(path, rows: int, proc: subprocess.Popen, timeout_s: float = 30.0) -> None:
    """Until the trace holds more than `rows` rows (the move is under way)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if path.exists() and sum(1 for line in open(path) if not line.startswith("#")) > rows + 1:
            return
        if proc.poll() is not None:
            raise AssertionError(f"command ended before {rows} ticks: {proc.stderr.read()}")
        time.sleep(0.01)
    raise AssertionError(f"trace {path} did not reach {rows} rows")


def sdk_read(port: str, servo_id: int, what: str, attempts: int = 30) -> int:
    """One register through the unchanged SDK, re-read while the emulator drops/corrupts replies."""
    address, size = ADDR[what]
    with SdkClient(port) as sdk:
        read = sdk.ph.read1ByteTxRx if size == 1 else sdk.ph.read4ByteTxRx
        for _ in range(attempts):
            value, comm, _ = read(sdk.port, servo_id, address)
            if comm == COMM_SUCCESS:
                return value - (1 << 32) if size == 4 and value >= 1 << 31 else value
    raise AssertionError(f"servo {servo_id} did not answer a READ of {what} in {attempts} attempts")


def sdk_silent(port: str, servo_id: int, attempts: int = 5) -> bool:
    with SdkClient(port) as sdk:
        return all(sdk.ph.ping(sdk.port, servo_id)[1] != COMM_SUCCESS for _ in range(attempts))


def angle_deg(ticks: int) -> float:
    return (ticks - ZERO_TICKS) * DEG_PER_TICK


def state(port: str, servo_id: int) -> dict:
    s = {name: sdk_read(port, servo_id, name) for name in ADDR}
    s["position_deg"], s["goal_deg"] = angle_deg(s["position"]), angle_deg(s["goal"])
    return s


def at_rest(port: str, servo_id: int, settle_s: float = 0.3) -> dict:
    """State after `settle_s`; asserts Moving is 0 and the horn did not move over another 0.2 s."""
    time.sleep(settle_s)
    first = state(port, servo_id)
    time.sleep(0.2)
    second = state(port, servo_id)
    assert first["moving"] == 0 and second["moving"] == 0, (first, second)
    assert abs(second["position"] - first["position"]) <= 1, (first, second)
    return second


def check_trace(path, reason: str, *, summary: bool = True, complete: bool = True):
    """Rows in time order within the joint limits; the `# stop:` line matches `reason` and every
    streamed tick it counts has a row. Returns (columns, summary text)."""
    data, comments = read_trace(str(path))
    assert len(data["t"]) > 0
    assert np.all(np.diff(data["t"]) >= 1.0 / RATE_HZ - 1e-6), "two rows closer than one tick"
    for joint, column in ((DEFAULT_HEAD.pan, "pan_cmd"), (DEFAULT_HEAD.tilt, "tilt_cmd")):
        assert np.all(data[column] >= joint.min_deg) and np.all(data[column] <= joint.max_deg)
    if not summary:
        return data, None
    assert comments and comments[-1].startswith("stop: "), comments
    text = comments[-1]
    assert re.search(reason, text, re.IGNORECASE), text
    sent = re.search(r"ticks_sent=(\d+)", text)
    assert sent, text
    assert int(sent.group(1)) > 0, text
    if complete:
        assert len(data["t"]) >= int(sent.group(1)), ("a sent tick has no row", len(data["t"]), text)
    return data, text


def counters(summary: str) -> dict[int, dict[str, int]]:
    out = {}
    for sid, retries, crc, timeouts in re.findall(r"servo(\d+):retries=(\d+),crc=(\d+),timeouts=(\d+)", summary):
        out[int(sid)] = {"retries": int(retries), "crc": int(crc), "timeouts": int(timeouts)}
    return out


def assert_clean(err: str, out: str = "") -> None:
    assert "Traceback" not in err + out, err


def error_line(err: str) -> str:
    """The command's `pantilt CMD: error: ...` line (warnings may come before it)."""
    lines = [line for line in err.splitlines() if re.match(r"pantilt [\w-]+: error: ", line)]
    assert len(lines) == 1, err
    return lines[0]


# ------------------------------------------------------------------ in this process, on virtual time
class Ran:
    """A `pantilt move-to --sim` run in this process: exit code, output, and the emulator it ran on
    (`virtual.bus`, `virtual.clock`); `ended_s` is the virtual time the command returned."""

    def __init__(self, code: int, out: str, err: str, virtual: VirtualSim, ended_s: float):
        self.code, self.out, self.err, self.virtual, self.ended_s = code, out, err, virtual, ended_s


def move_in_process(capsys, trace, pan: float, tilt: float, speed: float, accel: float = 360.0, *,
                    faults: FaultConfig) -> Ran:
    """`pantilt move-to --sim ...` on an emulator with `faults`, on virtual time."""
    virtual = VirtualSim(faults=faults, shared=True)
    capsys.readouterr()
    with virtual_sim(virtual):
        code = cli.main(["move-to", "--sim", "--pan", str(pan), "--tilt", str(tilt), "--speed", str(speed),
                         "--accel", str(accel), "--trace", str(trace)])
    ended_s = virtual.clock.now()
    out, err = capsys.readouterr()
    return Ran(code, out, err, virtual, ended_s)


REGISTERS = {"torque": "Torque Enable", "hw_error": "Hardware Error Status", "watchdog": "Bus Watchdog",
             "goal": "Goal Position", "moving": "Moving", "position": "Present Position"}


def virtual_state(virtual: VirtualSim, servo_id: int) -> dict:
    servo = virtual.bus.servo(servo_id)
    s = {name: servo.read_register(register) for name, register in REGISTERS.items()}
    s["position_deg"], s["goal_deg"] = angle_deg(s["position"]), angle_deg(s["goal"])
    return s


def virtual_at_rest(virtual: VirtualSim, servo_id: int, settle_s: float = 0.3) -> dict:
    """`at_rest` on virtual time: the state after `settle_s`, at rest over another 0.2 s."""
    virtual.clock.sleep(settle_s)
    first = virtual_state(virtual, servo_id)
    virtual.clock.sleep(0.2)
    second = virtual_state(virtual, servo_id)
    assert first["moving"] == 0 and second["moving"] == 0, (first, second)
    assert abs(second["position"] - first["position"]) <= 1, (first, second)
    return second


# ------------------------------------------------------------------ transient faults: ridden out
TARGET = (60.0, 20.0)   # ~1 s at 90 deg/s


@pytest.mark.parametrize("faults, seen", [
    ({"drop_rate": 0.01}, None),
    ({"drop_rate": 0.10}, "timeouts"),
    ({"corrupt_rate": 0.01}, "crc"),
    ({"garbage_rate": 0.2}, None),
    ({"latency_ms": 5.0}, None),
], ids=["drop-1pct", "drop-10pct", "corrupt-1pct", "garbage", "latency-5ms"])
def test_transient_fault_is_ridden_out(faults, seen, tmp_path, capsys):
    trace = tmp_path / "t.csv"
    ran = move_in_process(capsys, trace, *TARGET, speed=90, faults=FaultConfig(seed=SEED, **faults))
    assert_clean(ran.err, ran.out)
    assert ran.code == 0, ran.err
    assert "arrived" in ran.out
    data, summary = check_trace(trace, r"^stop: done\b")
    assert "settled=1" in summary
    for servo_id, target in zip((1, 2), TARGET):
        s = virtual_at_rest(ran.virtual, servo_id)
        assert s["torque"] == 1 and s["hw_error"] == 0
        assert abs(s["position_deg"] - target) <= DEFAULT_HEAD.motion.settle_tolerance_deg
        assert abs(s["goal_deg"] - target) <= DEG_PER_TICK
        assert s["watchdog"] == 0          # the exit policy switched it off: the head holds
    assert data["pan_cmd"][-1] == pytest.approx(TARGET[0]) and data["tilt_cmd"][-1] == pytest.approx(TARGET[1])
    if seen:  # the faults were seen (counted per servo in the summary) and ridden out
        assert sum(c[seen] for c in counters(summary).values()) > 0, summary
        stale = np.flatnonzero(data["stale"] == 1)
        assert stale.size > 0 and f"stale_ticks={stale.size}" in summary, summary


def test_stale_rows_keep_the_latest_value_of_the_silent_servo(tmp_path, capsys):
    # per joint, a stale row's value is either fresh, or the same as in the row before: never older
    # (a servo's value must not revert to the last tick in which both servos answered)
    trace = tmp_path / "t.csv"
    ran = move_in_process(capsys, trace, 120.0, 40.0, speed=40.0, faults=FaultConfig(corrupt_rate=0.02, seed=SEED))
    assert ran.code == 0, ran.err
    data, _ = read_trace(str(trace))
    stale = np.flatnonzero(data["stale"] == 1)
    assert stale.size > 0
    for i in stale[stale > 0]:
        kept = [data[c][i] == data[c][i - 1] for c in ("pan_meas", "tilt_meas")]
        assert any(kept), (i, data["pan_meas"][i - 1:i + 1], data["tilt_meas"][i - 1:i + 1])



def test_bus_start_up_rides_out_1pct_corruption():
    # Start-up (PING, EEPROM reads and writes, torque on) and the session's first read (read_fresh)
    # ride out the same transient faults as streaming: every start of 15 succeeds (with 3 tries per
    # transaction, ~1 start in 10 failed: "corrupt reply to PING", "... READ Velocity Limit").
    # in this process on virtual time: the emulator `pantilt sim --seed 6 --corrupt-rate 0.01` serves
    from conftest import virtual_head_bus

    from pantilt.controller.runtime.sim_factory import head_servo_specs
    from pantilt.sim.faults import FaultConfig
    from pantilt.sim.virtual import VirtualBus

    sim = VirtualBus(head_servo_specs(DEFAULT_HEAD), faults=FaultConfig(corrupt_rate=0.01, seed=6), wire_timing=True)
    failures = []
    for _ in range(15):
        with virtual_head_bus(DEFAULT_HEAD, sim) as bus:
            try:
                bus.start()
                assert not bus.read_fresh().stale
                bus.apply_exit_policy()
            except Exception as err:  # noqa: BLE001 - collecting every kind of failure
                failures.append(f"{type(err).__name__}: {err}")
    assert not failures, failures


# ------------------------------------------------------------------ a servo goes silent mid-move
# The fault fires FAULT_AT_S after the emulator started (virtual time); the controller streams from
# a few ticks after that, and the move would last ~5.5 s, so the fault lands mid-move.
FAULT_AT_S = 4.0
LONG_MOVE = (170.0, 45.0, 25.0)  # pan, tilt, speed: a 134 deg boresight path, ~5.5 s


def scheduled(spec: str) -> FaultConfig:
    """The faults of `pantilt sim --seed 6 --fault SPEC`."""
    return FaultConfig(scheduled=[parse_fault_spec(spec)], seed=SEED)


def since_fault_s(ran: Ran) -> float:
    """Virtual seconds from the scheduled fault to the command's return (its error line is its last act)."""
    return ran.ended_s - (ran.virtual.bus.start_time + FAULT_AT_S)


@pytest.mark.parametrize("servo_id", [1, 2], ids=["unplug-pan", "unplug-tilt"])
def test_unplugged_servo_stops_the_move_within_half_a_second(servo_id, tmp_path, capsys):
    other = 3 - servo_id
    trace = tmp_path / "t.csv"
    ran = move_in_process(capsys, trace, *LONG_MOVE[:2], speed=LONG_MOVE[2],
                          faults=scheduled(f"unplug:{servo_id}@{FAULT_AT_S}"))
    delay_s = since_fault_s(ran)
    print(f"unplug servo {servo_id}: the command ended {delay_s:.3f} s (virtual) after the fault")
    assert_clean(ran.err, ran.out)
    assert ran.code == 1, ran.err
    first = error_line(ran.err)
    assert re.search(rf"\bservo {servo_id}\b", first), ran.err
    assert re.search(r"last heard", first), ran.err          # what was last heard from it
    assert 0 < delay_s <= SILENT_STOP_S, delay_s
    data, summary = check_trace(trace, rf"^stop: fault\b.*\bservo {servo_id}\b")
    assert data["pan_cmd"][-1] < LONG_MOVE[0] - 5, "the fault came after the move, not during it"
    assert data["t"][-1] > 0.3, "the fault came before the move was under way"
    assert not ran.virtual.bus.servo(servo_id).available(ran.virtual.clock.now())   # still silent
    s = virtual_at_rest(ran.virtual, other)          # the other joint decelerated to a stop and holds
    assert s["torque"] == 1 and s["hw_error"] == 0
    column = "tilt_cmd" if other == 2 else "pan_cmd"
    assert abs(s["goal_deg"] - data[column][-1]) <= DEG_PER_TICK
    step_dps = np.abs(np.diff(data[column][-3:])) * RATE_HZ   # came to rest, not cut off at speed
    assert np.all(step_dps <= DEFAULT_HEAD.tilt.max_accel_dps2 / RATE_HZ * 2 + DEG_PER_TICK * RATE_HZ)


# kind, servo, Hardware Error Status bit (e-Manual, X-series), the name the user must read. The servo
# itself switches torque off for the bits of its Shutdown register (default 0x34: overheating, electrical
# shock, overload); an input-voltage error only raises the alert bit, and the joint keeps holding.
SHUTDOWN_DEFAULT = 0x34
HARDWARE_FAULTS = [("overload", 1, 5, "overload"), ("overheat", 2, 2, "overheat"),
                   ("voltage", 1, 0, "voltage")]


@pytest.mark.parametrize("kind, servo_id, bit, name", HARDWARE_FAULTS, ids=[f[0] for f in HARDWARE_FAULTS])
def test_hardware_error_mid_move_names_the_bit_and_the_way_out(kind, servo_id, bit, name, tmp_path, capsys):
    other = 3 - servo_id
    trace = tmp_path / "t.csv"
    ran = move_in_process(capsys, trace, *LONG_MOVE[:2], speed=LONG_MOVE[2],
                          faults=scheduled(f"{kind}:{servo_id}@{FAULT_AT_S}"))
    print(f"{kind} servo {servo_id}: the command ended {since_fault_s(ran):.3f} s (virtual) after the fault")
    assert_clean(ran.err, ran.out)
    assert ran.code == 1, ran.err
    first = error_line(ran.err).lower()
    assert re.search(rf"\bservo {servo_id}\b", first) and name in first, ran.err
    assert f"pantilt reboot {servo_id}" in first, ran.err
    assert 0 < since_fault_s(ran) <= SILENT_STOP_S
    data, _ = check_trace(trace, rf"^stop: fault\b.*{name}")
    assert data["pan_cmd"][-1] < LONG_MOVE[0] - 5
    hit = virtual_at_rest(ran.virtual, servo_id)
    assert hit["hw_error"] & (1 << bit)         # latched until `pantilt reboot ID`
    assert hit["torque"] == (0 if SHUTDOWN_DEFAULT & (1 << bit) else 1)
    held = virtual_at_rest(ran.virtual, other)
    assert held["hw_error"] == 0 and held["torque"] == 1
    column = "tilt_cmd" if other == 2 else "pan_cmd"
    assert abs(held["goal_deg"] - data[column][-1]) <= DEG_PER_TICK


# ------------------------------------------------------------------ the port vanishes mid-move
@contract
def test_port_closed_mid_move_is_one_clear_line(tmp_path):
    # the pty vanishing with the emulator's process, as a user's adapter does (how soon: below)
    trace = tmp_path / "t.csv"
    with serve() as sim:
        proc = move(sim.port, trace, *LONG_MOVE[:2], speed=LONG_MOVE[2])
        wait_rows(trace, 40, proc)
        sim.proc.kill()                     # the pty master goes away with the process
        code, out, err, _ = finish(proc)
    assert_clean(err, out)
    assert code == 1, err
    first = error_line(err)
    assert sim.port in first, err
    assert re.search(r"(?i)vanished|closed|disappeared|unplugged|gone|lost", first), err
    check_trace(trace, r"^stop: fault\b.*\bport\b", complete=True)   # every sent tick has its row


def test_port_closed_mid_move_ends_the_command_within_half_a_second(tmp_path, capsys):
    # the emulated bus stops serving mid-move (reads and writes fail with EIO, as on a pty whose
    # emulator left), on virtual time: how soon the command says so is exact
    closed_s: list[float] = []

    def vanish_mid_move(bus) -> None:
        write = bus.write

        def write_until_gone(data: bytes) -> int:
            if not closed_s and bus.clock.now() >= bus.start_time + 2.0:   # ~2 s into a ~5.5 s move
                closed_s.append(bus.clock.now())
                bus.close()
            return write(data)

        bus.write = write_until_gone

    trace = tmp_path / "t.csv"
    virtual = VirtualSim(prepare=vanish_mid_move, shared=True)
    with virtual_sim(virtual):
        code = cli.main(["move-to", "--sim", "--pan", str(LONG_MOVE[0]), "--tilt", str(LONG_MOVE[1]),
                         "--speed", str(LONG_MOVE[2]), "--trace", str(trace)])
    delay_s = virtual.clock.now() - closed_s[0]
    out, err = capsys.readouterr()
    print(f"port closed: the command ended {delay_s:.3f} s (virtual) after the bus went")
    assert_clean(err, out)
    assert code == 1, err
    assert re.search(r"(?i)vanished|closed|disappeared|unplugged|gone|lost", error_line(err)), err
    assert 0 <= delay_s <= SILENT_STOP_S, delay_s
    data, _ = check_trace(trace, r"^stop: fault\b.*\bport\b", complete=True)
    assert data["pan_cmd"][-1] < LONG_MOVE[0] - 5, "the port went after the move, not during it"


# ------------------------------------------------------------------ signals mid-move
# ~11 s to pan 150, tilt 60: the test acts once 50 rows are in the trace, and however late a loaded
# machine lets it see them, the move is still under way (at 90 deg/s it could be over by then)
SLOW_DPS = 15.0


@contract
@pytest.mark.parametrize("signum, exit_code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)],
                         ids=["sigint", "sigterm"])
def test_signal_mid_move_decelerates_and_holds(signum, exit_code, tmp_path):
    trace = tmp_path / "t.csv"
    name = signal.Signals(signum).name
    with serve() as sim:
        proc = move(sim.port, trace, 150.0, 60.0, speed=SLOW_DPS)   # still moving when the test acts
        wait_rows(trace, 50, proc)
        proc.send_signal(signum)
        code, out, err, _ = finish(proc)
        assert_clean(err, out)
        assert code == exit_code, err
        assert name in err
        data, _ = check_trace(trace, rf"^stop: .*{name}")
        for servo_id, column, target in ((1, "pan_cmd", 150.0), (2, "tilt_cmd", 60.0)):
            s = at_rest(sim.port, servo_id)
            assert s["torque"] == 1 and s["hw_error"] == 0 and s["watchdog"] == 0
            assert abs(s["goal_deg"] - data[column][-1]) <= DEG_PER_TICK   # the last row is the last goal
            assert abs(s["position_deg"] - data[column][-1]) <= 0.5
            assert s["position_deg"] < target - 1.0                        # stopped short of the target
        pan_step_dps = abs(data["pan_cmd"][-1] - data["pan_cmd"][-2]) * RATE_HZ
        assert pan_step_dps <= DEFAULT_HEAD.pan.max_accel_dps2 / RATE_HZ + DEG_PER_TICK * RATE_HZ


# ------------------------------------------------------------------ kill -9: the watchdog stops them
@contract
def test_kill_9_of_the_controller_leaves_servos_stopped_by_the_bus_watchdog(tmp_path):
    trace = tmp_path / "t.csv"
    with serve() as sim:
        proc = move(sim.port, trace, 150.0, 60.0, speed=SLOW_DPS)   # still moving when the test acts
        wait_rows(trace, 50, proc)
        proc.kill()
        proc.wait(timeout=10)
        assert proc.returncode == -signal.SIGKILL
        data, _ = check_trace(trace, "", summary=False)        # flushed rows up to the kill
        watchdog_s = DEFAULT_HEAD.bus.watchdog_ms / 1000.0
        for servo_id, column, target in ((1, "pan_cmd", 150.0), (2, "tilt_cmd", 60.0)):
            s = at_rest(sim.port, servo_id, settle_s=watchdog_s + 0.3)
            assert s["watchdog"] == 0xFF, s            # expired (e-Manual: Bus Watchdog reads -1)
            assert s["torque"] == 1
            assert s["position_deg"] < target - 1.0
            # the last goal it got is the last row, or the one the kill came before writing
            step_deg = DEFAULT_HEAD.pan.max_velocity_dps / RATE_HZ
            assert abs(s["goal_deg"] - data[column][-1]) <= step_deg + DEG_PER_TICK
        with SdkClient(sim.port) as sdk:     # an expired watchdog refuses goals until it is cleared
            comm, error = sdk.ph.write4ByteTxRx(sdk.port, 1, ADDR["goal"][0], ZERO_TICKS)
            assert comm == COMM_SUCCESS and error & 0x7F == 4, error   # Data Range Error
        time.sleep(0.2)
        assert sdk_read(sim.port, 1, "moving") == 0
        # and the next controller clears it and moves the head again
        result = subprocess.run([*CLI, "home", "--port", sim.port], capture_output=True, text=True, timeout=60)
        assert result.returncode == 0, result.stderr
        for servo_id in (1, 2):
            s = at_rest(sim.port, servo_id)
            assert abs(s["position_deg"]) <= DEFAULT_HEAD.motion.settle_tolerance_deg
            assert s["watchdog"] == 0


# ------------------------------------------------------------------ two controllers, one port
@contract
def test_second_controller_on_a_busy_port_is_refused_at_once(tmp_path):
    # "at once": refused while the first is still streaming a move that lasts a minute, so the
    # second neither retried until the first was done nor waited for it (however slowly it started)
    trace = tmp_path / "t.csv"
    with serve() as sim:
        proc = move(sim.port, trace, *LONG_MOVE[:2], speed=2.0)   # ~67 s: stopped with SIGINT below
        try:
            wait_rows(trace, 20, proc)
            second = subprocess.run([*CLI, "status", "--port", sim.port], capture_output=True, text=True,
                                    timeout=60)
            assert proc.poll() is None, "the first controller ended before the second tried the port"
            assert_clean(second.stderr, second.stdout)
            assert second.returncode == 1, second.stderr
            assert re.search(r"(?i)busy|in use", second.stderr), second.stderr
            assert sim.port in second.stderr
            assert proc.poll() is None, "the first controller must not be disturbed"
            rows = sum(1 for line in open(trace) if not line.startswith("#"))
            assert wait_rows(trace, rows + 20, proc) is None     # and it is still streaming
        finally:
            proc.send_signal(signal.SIGINT)
            code, _, err, _ = finish(proc)
        assert code == 130, err
