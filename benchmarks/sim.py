"""Benchmark the emulated bus through the unchanged dynamixel-sdk (no wire timing, Return Delay 0).

    .venv/bin/python benchmarks/sim.py [--n 2000] [--mode thread|process|both]

Prints, for the emulator in a thread of this process and in a separate `pantilt sim` process:
PING round trips per second, 2-servo SYNC_WRITE (profile + goal, 12 bytes at 108) + SYNC_READ
(present position) cycles per second, median/p99 latency of each, and the emulator's own time per
request (from reading the request to having written its reply, wall clock and the serving
thread's CPU time, which the machine's load does not inflate). Target: < 50 us median, so the
emulator is never what limits a 1 kHz control loop. The SDK busy-polls while waiting, so in thread
mode client and emulator share one GIL; the process figures show the emulator on its own.
"""
from __future__ import annotations

import argparse
import re
import signal
import statistics
import subprocess
import sys
import time

from dynamixel_sdk import COMM_SUCCESS, GroupSyncRead, GroupSyncWrite

from pantilt.sim.bus import SimBus
from pantilt.sim.servo import ServoSpec
from pantilt.sim.testing import SdkClient

RDT, TORQUE, PROFILE_ACC, PRESENT_POS = 9, 64, 108, 132


def _pct(values, q):
    values = sorted(values)
    return values[min(len(values) - 1, int(len(values) * q))]


def _fmt(name, latencies_s):
    total = sum(latencies_s)
    return (f"  {name:<28} {len(latencies_s) / total:8.0f} /s   median {statistics.median(latencies_s) * 1e6:7.1f} us"
            f"   p99 {_pct(latencies_s, 0.99) * 1e6:7.1f} us")


def _client_runs(path: str, n: int, bus: SimBus | None = None) -> list[str]:
    """Run the measurements; with `bus` (thread mode) also the emulator's own time per phase."""
    lines = []

    def mark():
        return len(bus.service_times_s) if bus is not None else 0

    def emulator(since):
        if bus is not None:
            lines.append(_emulator_line(list(bus.service_times_s)[since:]))
            lines.append(_emulator_line(list(bus.service_cpu_s)[since:], "  emulator CPU per request"))

    with SdkClient(path) as sdk:
        ph, port = sdk.ph, sdk.port
        for sid in (1, 2):
            assert ph.write1ByteTxRx(port, sid, RDT, 0) == (COMM_SUCCESS, 0)
            assert ph.write1ByteTxRx(port, sid, TORQUE, 1) == (COMM_SUCCESS, 0)
        for _ in range(100):                          # warm up
            ph.ping(port, 1)
        pings, since = [], mark()
        for _ in range(n):
            t0 = time.perf_counter()
            _, comm, _ = ph.ping(port, 1)
            pings.append(time.perf_counter() - t0)
            assert comm == COMM_SUCCESS
        lines.append(_fmt("PING round trip", pings))
        emulator(since)

        gw = GroupSyncWrite(port, ph, PROFILE_ACC, 12)
        gr = GroupSyncRead(port, ph, PRESENT_POS, 4)
        for sid in (1, 2):
            gw.addParam(sid, [0] * 12)
            gr.addParam(sid)
        cycles, failures, since = [], 0, mark()
        for k in range(n):
            goal = 2048 + (k % 200)
            for sid in (1, 2):
                gw.changeParam(sid, list((0).to_bytes(4, "little") + (0).to_bytes(4, "little")
                                         + goal.to_bytes(4, "little")))
            t0 = time.perf_counter()
            gw.txPacket()
            result = gr.txRxPacket()
            cycles.append(time.perf_counter() - t0)
            failures += result != COMM_SUCCESS
        lines.append(_fmt("SYNC_WRITE + SYNC_READ cycle", cycles) + f"   failures {failures}")
        emulator(since)
        for sid in (1, 2):
            ph.write1ByteTxRx(port, sid, TORQUE, 0)
    return lines


def _emulator_line(times_s, label="  emulator time per request") -> str:
    times_us = [t * 1e6 for t in times_s] or [0.0]
    return (f"  {label:<28} {'':>8}     median {statistics.median(times_us):7.1f} us"
            f"   p99 {_pct(times_us, 0.99):7.1f} us   ({len(times_us)} requests)")


def bench_thread(n: int) -> None:
    print("emulator in a thread of this process:")
    with SimBus([ServoSpec(1), ServoSpec(2)]) as bus:
        lines = _client_runs(bus.port_path, n, bus)
    for line in lines:
        print(line)


def bench_process(n: int) -> None:
    print("emulator in a separate `pantilt sim` process:")
    proc = subprocess.Popen([sys.executable, "-m", "pantilt.controller", "sim", "--stats"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        path = proc.stdout.readline().strip()
        lines = _client_runs(path, n)
    finally:
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=30)
    for line in lines:
        print(line)
    match = re.search(r"median ([\d.]+) us, p99 ([\d.]+) us; cpu median ([\d.]+) us, p99 ([\d.]+) us", err)
    if match:
        wall_med, wall_p99, cpu_med, cpu_p99 = (float(g) for g in match.groups())
        print(f"  {'emulator time (all requests)':<28} {'':>8}     median {wall_med:7.1f} us   p99 {wall_p99:7.1f} us")
        print(f"  {'emulator CPU (all requests)':<28} {'':>8}     median {cpu_med:7.1f} us   p99 {cpu_p99:7.1f} us")
    else:
        print("  (no emulator stats: " + err.strip().splitlines()[-1] + ")")


def bench_compute(n: int) -> None:
    """Decode + dispatch + encode with no I/O: the emulator's own work per request."""
    import timeit

    from pantilt.sim import protocol as p
    from pantilt.sim.dispatch import Dispatcher
    from pantilt.sim.servo import EmulatedServo

    servos = [EmulatedServo(ServoSpec(1)), EmulatedServo(ServoSpec(2))]
    for servo in servos:
        servo.write_register("Return Delay Time", 0)
        servo.write_register("Torque Enable", 1)
    dispatcher = Dispatcher(servos)
    goal = bytes(8) + (2100).to_bytes(4, "little")
    requests = {
        "PING": p.encode_instruction(1, p.PING),
        "SYNC_READ 2 x 4 bytes": p.encode_instruction(0xFE, p.SYNC_READ, bytes((132, 0, 4, 0, 1, 2))),
        "SYNC_WRITE 2 x 12 bytes": p.encode_instruction(
            0xFE, p.SYNC_WRITE, bytes((108, 0, 12, 0, 1)) + goal + bytes((2,)) + goal),
    }
    print("emulator compute alone (decode + dispatch + encode, best of 5):")
    for name, wire in requests.items():
        def once(wire=wire):
            dispatcher.handle(p.decode(wire)[1], time.monotonic())
        best = min(timeit.repeat(once, number=n, repeat=5)) / n
        print(f"  {name:<28} {best * 1e6:7.1f} us")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=2000, help="round trips per measurement")
    parser.add_argument("--mode", choices=("thread", "process", "both"), default="both")
    args = parser.parse_args()
    bench_compute(args.n)
    if args.mode in ("thread", "both"):
        bench_thread(args.n)
    if args.mode in ("process", "both"):
        bench_process(args.n)


if __name__ == "__main__":
    main()
