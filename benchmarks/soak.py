"""Soak: continuous random moves at 100 Hz on the emulator with 1 % dropped replies and 1 % corrupted
reply bytes, for `--minutes M` (default 1). Prints ticks sent, ticks late, faults seen (retries, CRC
errors, timeouts, stale ticks) and whether each was ridden out, safety violations (a commanded angle
outside its joint limits, or a step faster than the joint's velocity limit or changing faster than its
acceleration limit, with one servo tick of quantisation allowed: must be 0), and the position error
after each move settled, and this process's resident memory (RSS) at the start and at the end:
every figure is kept in bounded memory, so a long soak must not grow.

The emulator runs as its own `pantilt sim` process (as a real bus would be another device); the
controller is this process: `HeadBus` + `ControlLoop`, each move planned from the last commanded goal.
Every goal handed to the bus is recorded and checked independently of the planner.

    .venv/bin/python benchmarks/soak.py --minutes 10
"""
from __future__ import annotations

import argparse
import dataclasses
import math
import os
import random
import signal
import subprocess
import sys
import time
import tracemalloc

import numpy as np

from pantilt.controller.errors import BusError, LimitError, MotionError, MotionInterrupted, UsageError
from pantilt.controller.motion.planner import plan_move
from pantilt.controller.motion.targets import JointTarget, LookAtTarget
from pantilt.controller.runtime.control_loop import ControlLoop
from pantilt.controller.runtime.session import open_head_bus
from pantilt.controller.runtime.tick_stats import ErrorHistogram
from pantilt.controller.settings.model import DEFAULT_HEAD, HeadConfig
from pantilt.drivers.head_bus import HeadBus

TICK_DEG = 360.0 / 4096      # one servo position tick
MAX_KEPT_FAILURES = 10       # the report lists this many fault messages; the rest are counted
WARM_UP_MOVES = 20           # RSS is also taken after these: what grows later would grow forever


def rss_mb() -> float:
    """This process's resident set size now, MB (Linux /proc)."""
    with open("/proc/self/statm") as handle:
        resident_pages = int(handle.read().split()[1])
    return resident_pages * os.sysconf("SC_PAGE_SIZE") / 1e6


class RecordingBus:
    """Passes everything to a HeadBus and records each goal handed to it (monotonic s, pan, tilt)."""

    def __init__(self, bus: HeadBus):
        self.bus = bus
        self.goals: list[tuple[float, float, float]] = []

    def write_goal_deg(self, pan_deg: float, tilt_deg: float) -> None:
        self.goals.append((time.monotonic(), pan_deg, tilt_deg))
        self.bus.write_goal_deg(pan_deg, tilt_deg)

    def prepare_goal_deg(self, pan_deg: float, tilt_deg: float) -> None:
        self.bus.prepare_goal_deg(pan_deg, tilt_deg)

    def set_tick_period_s(self, period_s: float) -> None:
        self.bus.set_tick_period_s(period_s)

    def read_present(self, deadline_s=None):
        return self.bus.read_present(deadline_s)

    def lag_cause(self, servo_id: int) -> str:
        return self.bus.lag_cause(servo_id)

    @property
    def counters(self):
        return self.bus.counters


@dataclasses.dataclass
class Totals:
    moves: int = 0
    moves_failed: int = 0
    startups_failed: int = 0
    ticks_sent: int = 0
    ticks_late: int = 0
    stale_ticks: int = 0
    retries: int = 0
    crc_errors: int = 0
    timeouts: int = 0
    violations: int = 0
    violations_by_kind: list[int] = dataclasses.field(default_factory=lambda: [0] * len(VIOLATION_KINDS))
    goals_checked: int = 0
    failures: list[str] = dataclasses.field(default_factory=list)   # the first MAX_KEPT_FAILURES
    failures_seen: int = 0
    settle_errors_deg: ErrorHistogram = dataclasses.field(default_factory=ErrorHistogram)  # unit-agnostic
    period_errors: ErrorHistogram = dataclasses.field(default_factory=ErrorHistogram)
    rss_start_mb: float = math.nan
    rss_warm_mb: float = math.nan      # after WARM_UP_MOVES: imports and caches filled
    rss_end_mb: float = math.nan

    def fail(self, text: str) -> None:
        self.failures_seen += 1
        if len(self.failures) < MAX_KEPT_FAILURES:
            self.failures.append(text)


def random_target(rng: random.Random, head: HeadConfig):
    kind = rng.random()
    if kind < 0.15:   # up near the zenith, or over it
        return JointTarget(rng.uniform(head.pan.min_deg, head.pan.max_deg), rng.uniform(70.0, head.tilt.max_deg))
    if kind < 0.3:    # near pan = +-180
        side = rng.choice((-1.0, 1.0))
        return JointTarget(side * rng.uniform(150.0, min(180.0, head.pan.max_deg)), rng.uniform(-30.0, 45.0))
    if kind < 0.45:
        az, el = math.radians(rng.uniform(-180, 180)), math.radians(rng.uniform(-60, 89))
        return LookAtTarget((math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)))
    return JointTarget(rng.uniform(head.pan.min_deg, head.pan.max_deg),
                       rng.uniform(head.tilt.min_deg, head.tilt.max_deg))


VIOLATION_KINDS = ("outside the joint limits", "faster than the velocity limit",
                   "speed changing faster than the acceleration limit")


def count_violations(head: HeadConfig, start: tuple[float, float], goals: list[tuple[float, float, float]],
                     rate_hz: float) -> tuple[int, int, int]:
    """Goals of one move against the joint limits, by VIOLATION_KINDS; the head was at rest at
    `start` before them and is held at the last goal after them. Steps are taken a tick apart."""
    bad = [0, 0, 0]
    if not goals:
        return (0, 0, 0)
    arr = np.array(goals)
    for column, joint in ((1, head.pan), (2, head.tilt)):
        angle = arr[:, column]
        bad[0] += int(np.sum((angle < joint.min_deg - 1e-9) | (angle > joint.max_deg + 1e-9)))
        before = start[column - 1]
        stream = np.concatenate([[before, before], angle, [angle[-1]]])
        bad[1] += int(np.sum(np.abs(np.diff(stream)) > joint.max_velocity_dps / rate_hz + TICK_DEG))
        bad[2] += int(np.sum(np.abs(np.diff(stream, 2)) > joint.max_accel_dps2 / rate_hz ** 2 + TICK_DEG))
    return (bad[0], bad[1], bad[2])


def start_sim(drop: float, corrupt: float, seed: int) -> tuple[subprocess.Popen, str]:
    proc = subprocess.Popen([sys.executable, "-m", "pantilt.controller", "sim", "--drop-rate", str(drop),
                             "--corrupt-rate", str(corrupt), "--seed", str(seed)],
                            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    port = proc.stdout.readline().strip()
    if not port.startswith("/dev/"):
        raise SystemExit("pantilt sim did not start")
    return proc, port


def add_counters(totals: Totals, bus: HeadBus) -> None:
    for c in bus.counters.values():
        totals.retries += c.retries
        totals.crc_errors += c.crc_errors
        totals.timeouts += c.timeouts


def soak(minutes: float, drop: float, corrupt: float, seed: int, rate_hz: float,
         memory_growth: bool = False) -> Totals:
    rng = random.Random(seed)
    sim, port = start_sim(drop, corrupt, seed)
    head = dataclasses.replace(DEFAULT_HEAD.with_bus(port=port),
                               motion=dataclasses.replace(DEFAULT_HEAD.motion, control_rate_hz=rate_hz))
    totals = Totals(rss_start_mb=rss_mb())
    deadline_s = time.monotonic() + minutes * 60.0
    bus = None
    last_report_s = time.monotonic()
    try:
        while time.monotonic() < deadline_s:
            if bus is None:
                try:
                    bus = open_head_bus(head)
                    start = bus.read_present()
                except BusError as err:   # start-up has its own retries; count what gets through them
                    totals.startups_failed += 1
                    totals.fail(f"start-up: {type(err).__name__}: {err}")
                    bus = None
                    continue
                if start.stale:
                    totals.startups_failed += 1
                    totals.fail("start-up: no reading of the head's position")
                    bus.close()
                    bus = None
                    continue
                cmd = (start.pan_deg, start.tilt_deg)
            target = random_target(rng, head)
            speed = rng.uniform(20.0, 150.0)
            accel = rng.uniform(100.0, 720.0)
            try:
                plan = plan_move(head, cmd[0], cmd[1], target, speed_dps=speed, accel_dps2=accel, rate_hz=rate_hz)
            except UsageError:
                continue   # an unreachable look-at direction: refused, as it should be
            recorder = RecordingBus(bus)
            move_start = cmd
            loop = ControlLoop(head, recorder)
            totals.moves += 1
            try:
                result = loop.run(plan)
                final = result.final_reading
                totals.settle_errors_deg.add(max(abs(final.pan_deg - plan.pan_deg[-1]),
                                                    abs(final.tilt_deg - plan.tilt_deg[-1])))
                cmd = (float(plan.pan_deg[-1]), float(plan.tilt_deg[-1]))
            except LimitError as err:
                totals.violations += 1
                totals.violations_by_kind[0] += 1
                totals.fail(f"LIMIT: {err}")
            except (BusError, MotionError) as err:
                if isinstance(err, MotionInterrupted):
                    raise
                totals.moves_failed += 1
                totals.fail(f"{type(err).__name__}: {err}")
                add_counters(totals, bus)
                bus.close()
                bus = None
            finally:
                r = loop.result
                totals.ticks_sent += r.ticks_sent
                totals.ticks_late += r.ticks_late
                totals.stale_ticks += r.stale_ticks
                totals.period_errors.merge(r.period_errors)
                found = count_violations(head, move_start, recorder.goals[:r.ticks_sent], rate_hz)
                totals.violations += sum(found)
                totals.violations_by_kind = [a + b for a, b in zip(totals.violations_by_kind, found)]
                totals.goals_checked += len(recorder.goals)
            if totals.moves == WARM_UP_MOVES:
                totals.rss_warm_mb = rss_mb()
                if memory_growth:
                    tracemalloc.start()
                    warm_snapshot = tracemalloc.take_snapshot()
            if time.monotonic() - last_report_s > 60.0:
                last_report_s = time.monotonic()
                print(f"... {totals.moves} moves, {totals.ticks_sent} ticks, {totals.moves_failed} failed, "
                      f"{totals.violations} violations", flush=True)
    except MotionInterrupted:
        print("interrupted: figures so far", flush=True)
    finally:
        if bus is not None:
            add_counters(totals, bus)
            try:
                bus.apply_exit_policy()
            except BusError:
                pass
            bus.close()
        sim.send_signal(signal.SIGTERM)
        sim.wait(timeout=10)
    totals.rss_end_mb = rss_mb()
    if memory_growth and tracemalloc.is_tracing():
        for stat in tracemalloc.take_snapshot().compare_to(warm_snapshot, "lineno")[:8]:
            print(f"  grew: {stat}")
        tracemalloc.stop()
    return totals


def report(totals: Totals, minutes: float, drop: float, corrupt: float, rate_hz: float) -> None:
    p50, p99 = totals.period_errors.percentiles_ms((50, 99))
    settle = totals.settle_errors_deg
    late_pct = 100.0 * totals.ticks_late / max(totals.ticks_sent, 1)
    print(f"soak: {minutes:g} min at {rate_hz:g} Hz, emulator drop {drop:.0%} of replies, "
          f"corrupt {corrupt:.0%} of bytes")
    print(f"  moves                 {totals.moves} ({totals.moves - totals.moves_failed} arrived, "
          f"{totals.moves_failed} stopped by a fault)")
    print(f"  ticks sent            {totals.ticks_sent}")
    print(f"  ticks late            {totals.ticks_late} ({late_pct:.2f} %); tick start error p50 {p50:.3f} ms, "
          f"p99 {p99:.3f} ms")
    print(f"  faults seen           retries {totals.retries}, CRC errors {totals.crc_errors}, "
          f"timeouts {totals.timeouts}; stale ticks {totals.stale_ticks}")
    print(f"  faults ridden out     {totals.stale_ticks} stale ticks kept their last reading; "
          f"{totals.moves_failed} moves ended by a fault; {totals.startups_failed} bus start-ups failed")
    kinds = ", ".join(f"{n} {kind}" for n, kind in zip(totals.violations_by_kind, VIOLATION_KINDS) if n)
    print(f"  safety violations     {totals.violations} (of {totals.goals_checked} goals checked)"
          + (f": {kinds}" if kinds else ""))
    print(f"  final position error  after settling: median {settle.percentile_s(50):.3f} deg, "
          f"max {settle.max_s if settle.count else math.nan:.3f} deg "
          f"(tolerance {DEFAULT_HEAD.motion.settle_tolerance_deg:g} deg)")
    growth = f"{totals.rss_end_mb - totals.rss_start_mb:+.2f} MB"
    if math.isnan(totals.rss_warm_mb):    # a run too short to warm up: no growth since then to say
        warm = f"the {WARM_UP_MOVES} moves of the warm-up not reached"
    else:
        warm = f"{totals.rss_warm_mb:.1f} MB after {WARM_UP_MOVES} moves"
        growth += f"; {totals.rss_end_mb - totals.rss_warm_mb:+.2f} MB since the warm-up"
    print(f"  memory (RSS)          {totals.rss_start_mb:.1f} MB at the start, {warm}, "
          f"{totals.rss_end_mb:.1f} MB at the end ({growth})")
    for line in totals.failures:
        print(f"  fault: {line}")
    if totals.failures_seen > len(totals.failures):
        print(f"  ... {totals.failures_seen - len(totals.failures)} more faults")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--minutes", type=float, default=1.0)
    parser.add_argument("--drop-rate", type=float, default=0.01)
    parser.add_argument("--corrupt-rate", type=float, default=0.01)
    parser.add_argument("--rate", type=float, default=100.0, help="control rate, Hz")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--memory-growth", action="store_true",
                        help="also list what Python allocated between the warm-up and the end (tracemalloc)")
    args = parser.parse_args(argv)
    totals = soak(args.minutes, args.drop_rate, args.corrupt_rate, args.seed, args.rate, args.memory_growth)
    report(totals, args.minutes, args.drop_rate, args.corrupt_rate, args.rate)
    return 0 if totals.violations == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
