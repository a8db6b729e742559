"""Control-loop benchmark: the raw SDK loop a user would write vs the pantilt loop, same emulator.

Run: .venv/bin/python benchmarks/control_loop.py [--seconds S]

The emulator runs as its own `pantilt sim` process, so the CPU figures are the controller's alone.
Prints (a) cycles/s of a bare GroupSyncWrite + GroupSyncRead loop of 2 servos, (b) cycles/s of the
pantilt loop (plan sample -> kinematics done in planning -> sync write -> sync read -> trace row),
their ratio (target >= 0.9, >= 1000 cycles/s); then the pantilt loop paced at 100 Hz and 500 Hz:
p50/p99 of the tick start error and CPU use (target at 100 Hz: p99 <= 0.5 ms, CPU <= 15 %); then,
with the emulator's wire timing at 1 Mbps, the fastest pantilt loop against what the bytes allow.
"""
from __future__ import annotations

import argparse
import os
import signal
import statistics
import subprocess
import sys
import tempfile
import time

from dynamixel_sdk import COMM_SUCCESS, GroupSyncRead, GroupSyncWrite, PacketHandler, PortHandler

from pantilt.controller.motion.plan import hold_plan
from pantilt.controller.motion.planner import plan_move
from pantilt.controller.motion.targets import JointTarget
from pantilt.controller.runtime.control_loop import ControlLoop, period_error_percentiles_ms
from pantilt.controller.runtime.session import open_head_bus
from pantilt.controller.runtime.trace import TraceWriter, trace_columns
from pantilt.controller.settings.model import DEFAULT_HEAD, HeadConfig

ADDR_TORQUE, ADDR_GOAL, ADDR_PRESENT = 64, 116, 132
BAUD = 1_000_000
RAW_BYTES_PER_CYCLE = 24 + 16 + 2 * 15   # the raw loop reads Present Position only: 15-byte replies


class SimProcess:
    """`pantilt sim EXTRA...` as its own process (`path`: its pty), ended by SIGTERM; the other
    benchmarks that need one import it from here."""

    def __init__(self, *extra: str):
        self.proc = subprocess.Popen([sys.executable, "-m", "pantilt.controller", "sim", *extra],
                                     stdout=subprocess.PIPE, text=True)
        self.path = self.proc.stdout.readline().strip()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.proc.send_signal(signal.SIGTERM)
        self.proc.wait(timeout=10)


def raw_sdk_cycles_per_s(path: str, seconds: float) -> float:
    port, packet = PortHandler(path), PacketHandler(2.0)
    port.openPort()
    port.setBaudRate(BAUD)
    for servo_id in (1, 2):
        packet.write1ByteTxRx(port, servo_id, ADDR_TORQUE, 1)
    writer = GroupSyncWrite(port, packet, ADDR_GOAL, 4)
    reader = GroupSyncRead(port, packet, ADDR_PRESENT, 4)
    for servo_id in (1, 2):
        reader.addParam(servo_id)
    goal = (2048).to_bytes(4, "little")
    cycles, end_s = 0, time.monotonic() + seconds
    while time.monotonic() < end_s:
        writer.clearParam()
        writer.addParam(1, goal)
        writer.addParam(2, goal)
        writer.txPacket()
        if reader.txRxPacket() == COMM_SUCCESS:
            reader.getData(1, ADDR_PRESENT, 4)
            reader.getData(2, ADDR_PRESENT, 4)
        cycles += 1
    for servo_id in (1, 2):
        packet.write1ByteTxRx(port, servo_id, ADDR_TORQUE, 0)
    port.closePort()
    return cycles / seconds


def pantilt_unpaced_cycles_per_s(head: HeadConfig, seconds: float) -> float:
    """The pantilt loop on `head` (its bus: the emulator) with its sleep removed: every tick as soon
    as the previous one ends. benchmarks/protocol1.py runs it on its Protocol 1.0 heads."""
    plan = hold_plan(head, 0.0, 0.0, seconds * 20, 20_000.0)   # far more samples than will be sent
    bus = open_head_bus(head)
    with tempfile.TemporaryDirectory() as tmp, \
            TraceWriter(os.path.join(tmp, "t.csv"), trace_columns(with_measured=True)) as trace:
        loop = ControlLoop(head, bus, trace=trace, sleep=lambda s: None)
        start_s = time.monotonic()
        deadline_s = start_s + seconds

        def stop_when_time_is_up(tick):
            if time.monotonic() > deadline_s:
                raise _Done

        loop.progress = stop_when_time_is_up
        try:
            loop.run(plan)
        except _Done:
            pass
        elapsed_s = time.monotonic() - start_s
    bus.apply_exit_policy()
    bus.close()
    return loop.result.ticks_sent / elapsed_s


class _Done(Exception):
    pass


def pantilt_paced(path: str, rate_hz: float, seconds: float) -> tuple[float, float, float]:
    """(p50 ms, p99 ms, CPU % of one core) of a real move at `rate_hz`."""
    head = DEFAULT_HEAD.with_bus(port=path)
    bus = open_head_bus(head)
    start = bus.read_present()
    speed = 150.0 / seconds
    plan = plan_move(head, start.pan_deg, start.tilt_deg, JointTarget(75.0 if start.pan_deg < 0 else -75.0, 0.0),
                     speed_dps=speed, accel_dps2=float("inf"), rate_hz=rate_hz)
    with tempfile.TemporaryDirectory() as tmp, \
            TraceWriter(os.path.join(tmp, "t.csv"), trace_columns(with_measured=True)) as trace:
        loop = ControlLoop(head, bus, trace=trace)
        cpu0, wall0 = time.process_time(), time.monotonic()
        loop.run(plan)
        cpu_pct = 100.0 * (time.process_time() - cpu0) / (time.monotonic() - wall0)
    bus.apply_exit_policy()
    bus.close()
    p50, p99 = period_error_percentiles_ms(loop.result)
    return p50, p99, cpu_pct


def bytes_per_cycle(path: str) -> int:
    """Bytes on the wire per pantilt tick: SYNC_WRITE of 2 goals + SYNC_READ request + 2 replies."""
    head = DEFAULT_HEAD.with_bus(port=path)
    bus = open_head_bus(head)
    read_len = bus._block.length
    bus.apply_exit_policy()
    bus.close()
    n = 2
    sync_write = 14 + n * (1 + 4)     # header(4) id len(2) inst addr(2) len(2) crc(2) + [id goal(4)]*n
    sync_read = 14 + n                # same envelope + one id byte per servo
    replies = n * (11 + read_len)     # header(4) id len(2) 0x55 err data crc(2)
    return sync_write + sync_read + replies


def wire_limited_rate_hz(baud: int, bytes_per_cycle: int) -> float:
    return baud / 10 / bytes_per_cycle


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=3.0)
    parser.add_argument("--pairs", type=int, default=7, help="interleaved raw/pantilt runs (default 7)")
    args = parser.parse_args()
    with SimProcess() as sim:
        raw_sdk_cycles_per_s(sim.path, 1.0)          # warm-up, discarded: the first run is always slow
        pantilt_unpaced_cycles_per_s(DEFAULT_HEAD.with_bus(port=sim.path), 1.0)
        raw, ours, ratios = [], [], []
        for _ in range(args.pairs):  # interleaved pairs; the ratio of each pair, then medians
            raw.append(raw_sdk_cycles_per_s(sim.path, args.seconds / 2))
            ours.append(pantilt_unpaced_cycles_per_s(DEFAULT_HEAD.with_bus(port=sim.path), args.seconds / 2))
            ratios.append(ours[-1] / raw[-1])
        print(f"raw SDK loop        : {statistics.median(raw):8.0f} cycles/s (median of {len(raw)}: "
              f"{', '.join(f'{r:.0f}' for r in raw)})")
        print(f"pantilt loop        : {statistics.median(ours):8.0f} cycles/s (median of {len(ours)}: "
              f"{', '.join(f'{r:.0f}' for r in ours)})")
        print(f"ratio pantilt/raw   : {statistics.median(ratios):8.2f}   median of the pairs' ratios "
              f"({', '.join(f'{r:.2f}' for r in ratios)}; target >= 0.9; >= 1000 cycles/s)")
        for rate in (100.0, 500.0):
            p50, p99, cpu = pantilt_paced(sim.path, rate, args.seconds)
            print(f"paced {rate:5.0f} Hz      : period error p50 {p50:.3f} ms, p99 {p99:.3f} ms, "
                  f"CPU {cpu:.1f} % of one core")
    with SimProcess("--wire-timing") as sim:
        wire_bytes = bytes_per_cycle(sim.path)
        allowed = wire_limited_rate_hz(BAUD, wire_bytes)
        raw_allowed = wire_limited_rate_hz(BAUD, RAW_BYTES_PER_CYCLE)
        raw_wire, ours_wire = [], []
        for _ in range(3):  # interleaved, medians
            raw_wire.append(raw_sdk_cycles_per_s(sim.path, args.seconds))
            ours_wire.append(pantilt_unpaced_cycles_per_s(DEFAULT_HEAD.with_bus(port=sim.path), args.seconds))
        raw_med, ours_med = sorted(raw_wire)[1], sorted(ours_wire)[1]
        print(f"wire timing 1 Mbps  : {wire_bytes} bytes/cycle allow {allowed:.0f} cycles/s; pantilt {ours_med:.0f} "
              f"(median of 3: {', '.join(f'{r:.0f}' for r in ours_wire)}; {100 * ours_med / allowed:.0f} %, "
              f"target >= 80 %), raw SDK {raw_med:.0f} ({100 * raw_med / raw_allowed:.0f} % of its "
              f"{RAW_BYTES_PER_CYCLE} bytes)")

if __name__ == "__main__":
    main()
