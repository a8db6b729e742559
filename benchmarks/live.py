"""Live-motion benchmark (issue 12, section 4): command latency on the wire, tracking a moving target,
a step mid-track, a client flooding 10,000 commands/s, generator compute per tick and CPU at 100 Hz.
Prints figures (medians, p50/p99) and a table against the issue's goals; asserts nothing.

Run: .venv/bin/python benchmarks/live.py [--samples N] [--flood-seconds S] [--cpu-seconds S]

How each figure is measured:
- Latency, command in -> first changed goal on the wire. The emulator runs in its own process (this
  script re-run with --emulator: the `pantilt sim` bus, whose servos note the receive time of every
  request that changes a Goal Position; time.monotonic is CLOCK_MONOTONIC, one clock for every
  process on Linux). Before each sample the goals have not changed for QUIET_S; the command comes at
  a random phase of the tick: a `live.target()` call in this process (`Head.follow()`), or a line
  written to the stdin of a `pantilt follow --port PTY` process. Targets alternate between pan 0 and
  1 deg. With the configuration's 180 deg/s^2 ramp the first samples of a move from rest are below
  one 0.088-deg servo tick, so the goal on the wire changes only on the 3rd tick of the motion:
  that figure is printed, and the one with `motion.accel_dps2: .inf` (the plan's first sample
  moves 0.45 deg: the tick that takes the command up is the first to change the wire), which is
  the latency of the controller itself. The session's own figure (command in -> its first goal
  written, `LiveSession.latencies`) is printed next to them.
- Tracking, a step mid-track, compute: the pure generator (controller/live/generator.py) at 100 Hz,
  each target resolved as the live session resolves it and stamped with where the target is at the
  tick that takes it up (in a live session a target has also waited for its tick: at 05dbb1b that
  adds rate x wait; later the session takes a moving setpoint up further along by its age).
  The great circle rises to 40 deg elevation at 20 deg/s;
  error = the angle between the commanded boresight and the target's, after the first second.
  The step: 30 deg on pan while tracking (target at rest, or moving at +-20 deg/s); settle = within
  0.1 deg for good; the bound: time-optimal rest-to-rest over 30 deg in the target's moving frame
  (joint accel 720 deg/s^2, a triangle: 2 sqrt(d / a) = 0.408 s).
- 10,000 commands/s: a client thread sends `live.target()` at 10,000/s (bursts paced by the clock) while
  the latency is measured as above (the first command with the new value is the one timed); RSS of
  this process sampled every second.
- CPU: this process's CPU time / wall time while a live session holds, tracks a 25 Hz target stream,
  and takes the flood (the emulator's CPU is its own process's).
"""
from __future__ import annotations

import argparse
import math
import os
import queue
import random
import signal
import subprocess
import sys
import tempfile
import threading
import time

import numpy as np

RATE_HZ = 100.0
PERIOD_S = 1.0 / RATE_HZ
QUIET_S = 0.12                 # no goal change for this long: the head's command is at rest
GOAL_POSITION = 116            # X-series control table: Goal Position, 4 bytes
FLOOD_PER_S = 10_000           # the client's command rate
RAMP_FREE_CONFIG = "motion:\n  accel_dps2: .inf\n"


# ---------------------------------------------------------------------- the emulator process
def serve_emulator() -> int:
    """--emulator: serve the default head's servos on a pty (path on the first stdout line), then one
    line "t_s servo_id goal_ticks" per change of a Goal Position, t_s = the request's receive time."""
    from pantilt.controller.runtime.sim_factory import sim_bus_for
    from pantilt.controller.settings.model import DEFAULT_HEAD

    bus = sim_bus_for(DEFAULT_HEAD)
    changes: queue.SimpleQueue = queue.SimpleQueue()
    for servo in bus.servos:
        _note_goal_changes(servo, changes)
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    bus.start()
    print(bus.port_path, flush=True)
    while not stop.is_set():
        try:
            t_s, servo_id, ticks = changes.get(timeout=0.1)
        except queue.Empty:
            continue
        sys.stdout.write(f"{t_s!r} {servo_id} {ticks}\n")
        sys.stdout.flush()
    bus.close()
    return 0


def _note_goal_changes(servo, changes: queue.SimpleQueue) -> None:
    """Wrap one emulated servo's write(): a Goal Position different from the last one is queued
    with the time its request was received (the serving thread only queues; printing is elsewhere)."""
    write, last = servo.write, [None]

    def noting_write(address: int, data: bytes, now: float) -> int:
        error = write(address, data, now)
        if error == 0 and address <= GOAL_POSITION and GOAL_POSITION + 4 <= address + len(data):
            at = GOAL_POSITION - address
            goal = int.from_bytes(data[at:at + 4], "little", signed=True)
            if goal != last[0]:
                last[0] = goal
                changes.put((now, servo.servo_id, goal))
        return error
    servo.write = noting_write


class Emulator:
    """The emulator process and the goal changes it reports."""

    def __init__(self):
        self.proc = subprocess.Popen([sys.executable, os.path.abspath(__file__), "--emulator"],
                                     stdout=subprocess.PIPE, text=True)
        assert self.proc.stdout is not None
        self.path = self.proc.stdout.readline().strip()
        self._changes: list[float] = []
        self._cond = threading.Condition()
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            t_s = float(line.split()[0])
            with self._cond:
                self._changes.append(t_s)
                self._cond.notify_all()

    def first_change_after(self, t_s: float, timeout_s: float = 2.0) -> float | None:
        deadline_s = time.monotonic() + timeout_s
        with self._cond:
            while True:
                later = [c for c in self._changes[-50:] if c > t_s]
                if later:
                    return later[0]
                remaining_s = deadline_s - time.monotonic()
                if remaining_s <= 0:
                    return None
                self._cond.wait(remaining_s)

    def wait_quiet(self, quiet_s: float = QUIET_S, timeout_s: float = 10.0) -> None:
        deadline_s = time.monotonic() + timeout_s
        while time.monotonic() < deadline_s:
            with self._cond:
                last_s = self._changes[-1] if self._changes else -math.inf
            if time.monotonic() - last_s >= quiet_s:
                return
            time.sleep(0.01)

    def close(self) -> None:
        self.proc.send_signal(signal.SIGTERM)
        self.proc.wait(timeout=10)


# ---------------------------------------------------------------------- latency on the wire
def _timed_steps(emulator: Emulator, samples: int, send) -> list[float]:
    """Latencies (s) of `samples` commands sent by send(pan_deg) from rest, at random tick phases;
    the first one (start-up) is not counted."""
    rng = random.Random(12)
    latencies = []
    for n in range(samples + 1):
        emulator.wait_quiet()
        time.sleep(rng.uniform(0.0, PERIOD_S))
        sent_s = send(1.0 if n % 2 == 0 else 0.0)
        changed_s = emulator.first_change_after(sent_s)
        if changed_s is not None and n > 0:
            latencies.append(changed_s - sent_s)
    return latencies


def api_latency(emulator: Emulator, config, samples: int):
    """(wire latencies, the session's own latency histogram) of live.target() calls."""
    from pantilt.controller import Head

    with Head.open(config, port=emulator.path) as head, head.follow() as live:
        def send(pan_deg: float) -> float:
            sent_s = time.monotonic()
            live.target(pan_deg, 0.0)
            return sent_s
        return _timed_steps(emulator, samples, send), live.latencies


def stdin_latency(emulator: Emulator, config_path: str, samples: int) -> list[float]:
    """Wire latencies of NDJSON lines written to a `pantilt follow` process's stdin."""
    proc = subprocess.Popen([sys.executable, "-m", "pantilt.controller", "follow", "--port", emulator.path,
                             "--config", config_path], stdin=subprocess.PIPE, stdout=subprocess.DEVNULL)
    assert proc.stdin is not None
    stdin = proc.stdin

    def send(pan_deg: float) -> float:
        line = f'{{"pan": {pan_deg}, "tilt": 0}}\n'.encode()
        sent_s = time.monotonic()
        stdin.write(line)
        stdin.flush()
        return sent_s
    try:
        emulator.wait_quiet()
        time.sleep(1.0)          # the process starts its bus (a first command would only wait for it)
        return _timed_steps(emulator, samples, send)
    finally:
        stdin.close()
        proc.wait(timeout=30)


def flood(emulator: Emulator, config, seconds: float):
    """A client thread sending 10,000 targets/s; the latency of a change of its target value, RSS,
    CPU, commands received and taken up."""
    from pantilt.controller import Head

    value = [0.0]
    first_sent_s: dict[float, float] = {}
    done = threading.Event()
    with Head.open(config, port=emulator.path) as head, head.follow() as live:
        def client() -> None:
            start_s, sent = time.monotonic(), 0
            while not done.is_set():
                due = int((time.monotonic() - start_s) * FLOOD_PER_S)   # paced by the clock: catches up
                for _ in range(due - sent):
                    pan = value[0]
                    if pan not in first_sent_s:
                        first_sent_s[pan] = time.monotonic()
                    live.target(pan, 0.0)
                sent = max(sent, due)
                time.sleep(0.0005)
        thread = threading.Thread(target=client, daemon=True)
        emulator.wait_quiet()
        rss = [_rss_bytes()]
        before = live.state()
        cpu0, wall0 = time.process_time(), time.monotonic()
        thread.start()
        latencies, rng, step = [], random.Random(7), 0
        end_s = time.monotonic() + seconds
        next_rss_s = time.monotonic() + 1.0
        while time.monotonic() < end_s or step < 3:
            emulator.wait_quiet()
            time.sleep(rng.uniform(0.0, PERIOD_S))
            step += 1
            new = 1.0 + (step % 2) * 0.5 + step * 1e-6    # a value never sent before
            value[0] = new
            while new not in first_sent_s:
                time.sleep(0.0002)
            changed_s = emulator.first_change_after(first_sent_s[new])
            if changed_s is not None and step > 1:
                latencies.append(changed_s - first_sent_s[new])
            if time.monotonic() >= next_rss_s:
                rss.append(_rss_bytes())
                next_rss_s += 1.0
        cpu_pct = 100.0 * (time.process_time() - cpu0) / (time.monotonic() - wall0)
        done.set()
        thread.join()
        after = live.state()
        rss.append(_rss_bytes())
    received = after.commands - before.commands
    taken = after.commands_taken - before.commands_taken
    elapsed_s = after.t_s - before.t_s
    return latencies, rss, cpu_pct, received / elapsed_s, taken / elapsed_s


def _rss_bytes() -> int:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")


# ---------------------------------------------------------------------- CPU of a session
def session_cpu(emulator: Emulator, config, seconds: float) -> tuple[float, float]:
    """CPU % of one core of this process: a live session holding, then tracking a target stream at 25 Hz."""
    from pantilt.controller import Head

    direction, omega = great_circle(20.0)
    with Head.open(config, port=emulator.path) as head, head.follow() as live:
        time.sleep(0.5)
        cpu0, wall0 = time.process_time(), time.monotonic()
        time.sleep(seconds)
        hold = 100.0 * (time.process_time() - cpu0) / (time.monotonic() - wall0)
        start_s = time.monotonic()
        cpu0 = time.process_time()
        while time.monotonic() - start_s < seconds:
            live.look_at(*direction(time.monotonic() - start_s), omega_dps=omega)
            time.sleep(0.04)
        track = 100.0 * (time.process_time() - cpu0) / (time.monotonic() - start_s)
    return hold, track


# ---------------------------------------------------------------------- the pure generator
def generator(head):
    from pantilt.controller.live.generator import JointLimit, OnlineGenerator

    def make(start):
        return OnlineGenerator(JointLimit.of(head.pan), JointLimit.of(head.tilt), PERIOD_S, start,
                               jerk_dps3=head.motion.jerk_dps3)
    return make


def great_circle(omega_dps: float, max_elevation_deg: float = 40.0):
    """direction(t) on the great circle rising to `max_elevation_deg`, at pan 0 and the horizon at
    t = 0, turning at omega_dps; and its angular velocity vector (deg/s)."""
    e = math.radians(max_elevation_deg)
    axis = np.array([0.0, -math.sin(e), math.cos(e)])
    start = np.array([1.0, 0.0, 0.0])
    other = np.cross(axis, start)

    def direction(t_s: float) -> tuple[float, float, float]:
        a = math.radians(omega_dps * t_s)
        return tuple(math.cos(a) * start + math.sin(a) * other)
    return direction, tuple(axis * omega_dps)


def tracking_errors_deg(head, *, with_rate: bool, every_ticks: int, seconds: float = 6.0) -> np.ndarray:
    from pantilt.controller.geometry import kinematics as kin
    from pantilt.controller.live.commands import TargetCommand
    from pantilt.controller.live.resolve import resolve
    from pantilt.controller.motion.targets import LookAtTarget

    direction, omega = great_circle(20.0)
    t0_s = -3.0
    gen = generator(head)(kin.nearest_solution(head, direction(t0_s), 0.0, 0.0))
    errors = []
    for k in range(1, round(seconds * RATE_HZ) + 1):
        t_s = t0_s + k * PERIOD_S
        if (k - 1) % every_ticks == 0:
            reference = gen.target or (gen.state[0].position_deg, gen.state[1].position_deg)
            command = TargetCommand(LookAtTarget(direction(t_s)), omega_dps=omega if with_rate else None)
            gen.set_goal(resolve(head, command, reference).setpoint)
        tick = gen.step()
        d = kin.boresight(tick.pan.position_deg, tick.tilt.position_deg)
        want = np.asarray(direction(t_s))
        errors.append(math.degrees(math.atan2(np.linalg.norm(np.cross(d, want)), float(np.dot(d, want)))))
    return np.asarray(errors[round(RATE_HZ):])


def step_mid_track(head, rate_dps: float) -> tuple[float, float, float]:
    """(settle s, time-optimal bound s, overshoot deg) of a 30-deg pan step while tracking."""
    from pantilt.controller.live.generator import Setpoint

    gen = generator(head)((-40.0, 10.0))
    target = -40.0
    for _ in range(200):
        target += rate_dps * PERIOD_S
        gen.set_goal(Setpoint(target, 10.0, rate_dps, 0.0))
        gen.step()
    errors = []
    for k in range(200):
        target += rate_dps * PERIOD_S + (30.0 if k == 0 else 0.0)
        gen.set_goal(Setpoint(target, 10.0, rate_dps, 0.0))
        errors.append(gen.step().pan.position_deg - target)
    e = np.asarray(errors)
    outside = np.flatnonzero(np.abs(e) > 0.1)
    settle_s = (int(outside[-1]) + 2) * PERIOD_S if outside.size else PERIOD_S
    a, v = head.pan.max_accel_dps2, head.pan.max_velocity_dps - abs(rate_dps)
    bound_s = 2.0 * math.sqrt(30.0 / a) if 30.0 * a <= v * v else 30.0 / v + v / a
    return settle_s, bound_s, max(0.0, float(e.max()))


def compute_per_tick_us(head, ticks: int = 20_000) -> tuple[list[float], list[float], list[float]]:
    """Microseconds per tick: step() alone (wall clock, and this thread's CPU time, which the
    machine's load does not inflate), and resolve + set_goal + step (wall), tracking the great
    circle with a new target every tick (each retargets ruckig: the generator's costliest steady case)."""
    from pantilt.controller.geometry import kinematics as kin
    from pantilt.controller.live.commands import TargetCommand
    from pantilt.controller.live.resolve import resolve
    from pantilt.controller.motion.targets import LookAtTarget

    direction, omega = great_circle(20.0)
    gen = generator(head)(kin.nearest_solution(head, direction(0.0), 0.0, 0.0))
    step_us, step_cpu_us, tick_us = [], [], []
    clock, cpu = time.perf_counter, time.thread_time
    for k in range(ticks):
        t_s = (k % 1500) * PERIOD_S        # back and forth over 15 s of the circle
        begin = clock()
        reference = gen.target or (gen.state[0].position_deg, gen.state[1].position_deg)
        gen.set_goal(resolve(head, TargetCommand(LookAtTarget(direction(t_s)), omega_dps=omega),
                             reference).setpoint)
        stepped, stepped_cpu = clock(), cpu()
        gen.step()
        end_cpu, end = cpu(), clock()
        step_us.append((end - stepped) * 1e6)
        step_cpu_us.append((end_cpu - stepped_cpu) * 1e6)
        tick_us.append((end - begin) * 1e6)
    return step_us, step_cpu_us, tick_us


# ---------------------------------------------------------------------- report
def pct(values, q: float) -> float:
    values = sorted(values)
    return values[min(len(values) - 1, int(len(values) * q))] if values else math.nan


def ticks_line(name: str, latencies_s) -> str:
    if not latencies_s:
        return f"  {name:<46} no samples"
    t = [v / PERIOD_S for v in latencies_s]
    return (f"  {name:<46} p50 {pct(t, 0.5):4.2f}  p99 {pct(t, 0.99):4.2f}  max {max(t):4.2f} ticks "
            f"({len(t)} samples; p50 {pct(latencies_s, 0.5) * 1e3:.1f} ms)")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=40, help="latency samples per path (default 40)")
    parser.add_argument("--flood-seconds", type=float, default=6.0)
    parser.add_argument("--cpu-seconds", type=float, default=4.0)
    parser.add_argument("--emulator", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.emulator:
        return serve_emulator()

    from pantilt.controller.settings.head_file import load_config
    from pantilt.controller.settings.model import DEFAULT_HEAD

    rows = []
    load = ", ".join(f"{x:.1f}" for x in os.getloadavg())
    print(f"live motion at {RATE_HZ:g} Hz (1 tick = {PERIOD_S * 1e3:g} ms); load average {load} on "
          f"{os.cpu_count()} cores")
    # ---- the pure generator
    head = DEFAULT_HEAD
    print("tracking a great circle at 20 deg/s (pure generator; boresight error after the first second):")
    for with_rate in (True, False):
        for every, what in ((1, "a target every tick"), (4, "a target every 4th tick (25 Hz)")):
            e = tracking_errors_deg(head, with_rate=with_rate, every_ticks=every)
            rate_text = "with its rate" if with_rate else "without rate "
            print(f"  {rate_text}, {what:<33} median {np.median(e):.4f} deg, max {e.max():.4f} deg")
            if every == 1:
                rows.append((f"tracking error, {rate_text.strip()} (max)", f"{e.max():.4f} deg",
                             "<= 0.05 deg" if with_rate else "(report)", e.max() <= 0.05 if with_rate else None))
    print("step of 30 deg on pan mid-track (pure generator):")
    for rate in (0.0, 20.0, -20.0):
        settle_s, bound_s, overshoot = step_mid_track(head, rate)
        print(f"  target moving at {rate:+5.1f} deg/s: settled (0.1 deg) in {settle_s:.3f} s, time-optimal bound "
              f"{bound_s:.3f} s ({100 * (settle_s / bound_s - 1):+.0f} %), overshoot {overshoot:.3f} deg")
        rows.append((f"30-deg step, target at {rate:+.0f} deg/s", f"{settle_s / bound_s:.2f} x bound, "
                     f"overshoot {overshoot:.2f} deg", "<= 1.10 x, 0", settle_s <= 1.1 * bound_s and overshoot <= 1e-6))
    compute_per_tick_us(head, 500)     # warm-up
    step_us, step_cpu_us, tick_us = compute_per_tick_us(head)
    print(f"generator compute per tick, new target every tick ({len(step_us)} ticks): step() p50 "
          f"{pct(step_us, 0.5):.1f} us, p99 {pct(step_us, 0.99):.1f} us (CPU time: p50 {pct(step_cpu_us, 0.5):.1f} us, "
          f"p99 {pct(step_cpu_us, 0.99):.1f} us); resolve + step p50 {pct(tick_us, 0.5):.1f} us, "
          f"p99 {pct(tick_us, 0.99):.1f} us")
    rows.append(("generator step() p99, wall / CPU time", f"{pct(step_us, 0.99):.1f} / {pct(step_cpu_us, 0.99):.1f} us",
                 "<= 100 us", pct(step_cpu_us, 0.99) <= 100))

    # ---- on the emulator, in its own process
    emulator = Emulator()
    try:
        with tempfile.TemporaryDirectory() as tmp:
            ramp_free_path = os.path.join(tmp, "ramp_free.yaml")
            with open(ramp_free_path, "w") as f:
                f.write(RAMP_FREE_CONFIG)
            ramp_free = load_config(ramp_free_path)
            print(f"latency, command in -> first changed goal on the wire (emulator process, {emulator.path}):")
            wire, own = api_latency(emulator, DEFAULT_HEAD, args.samples)
            print(ticks_line("API live.target(), default 180 deg/s^2 ramp", wire))
            wire, own = api_latency(emulator, ramp_free, args.samples)
            print(ticks_line("API live.target(), accel .inf (no ramp)", wire))
            own_p50, own_p99 = (own.percentile_s(p) / PERIOD_S for p in (50, 99))
            print(f"  {'  the session: command in -> its goal written':<46} p50 {own_p50:4.2f}  p99 {own_p99:4.2f} "
                  f"ticks ({len(own)} commands)")
            rows.append(("latency API -> wire, p50 / p99", f"{pct(wire, 0.5) / PERIOD_S:.2f} / "
                         f"{pct(wire, 0.99) / PERIOD_S:.2f} ticks", "<= 1 / <= 2",
                         pct(wire, 0.5) <= PERIOD_S and pct(wire, 0.99) <= 2 * PERIOD_S))
            wire = stdin_latency(emulator, ramp_free_path, args.samples)
            print(ticks_line("stdin line -> `pantilt follow`, accel .inf", wire))
            rows.append(("latency stdin -> wire, p50 / p99", f"{pct(wire, 0.5) / PERIOD_S:.2f} / "
                         f"{pct(wire, 0.99) / PERIOD_S:.2f} ticks", "<= 1 / <= 2",
                         pct(wire, 0.5) <= PERIOD_S and pct(wire, 0.99) <= 2 * PERIOD_S))
            latencies, rss, cpu_pct, received, taken = flood(emulator, ramp_free, args.flood_seconds)
            print(f"10,000 commands/s from a client thread ({received:,.0f}/s received, {taken:.1f}/s taken up):")
            print(ticks_line("latency of a new value -> wire", latencies))
            print(f"  RSS each second: {', '.join(f'{r / 2**20:.1f}' for r in rss)} MiB; CPU {cpu_pct:.0f} % of a core "
                  "(client included)")
            rows.append(("flood: latency p50 / p99", f"{pct(latencies, 0.5) / PERIOD_S:.2f} / "
                         f"{pct(latencies, 0.99) / PERIOD_S:.2f} ticks", "<= 1 tick added",
                         pct(latencies, 0.99) <= 2 * PERIOD_S))
            growth = (rss[-1] - rss[1]) / 2**20 if len(rss) > 2 else math.nan
            rows.append(("flood: RSS growth after the first second", f"{growth:+.2f} MiB", "flat", abs(growth) < 1.0))
            hold_pct, track_pct = session_cpu(emulator, ramp_free, args.cpu_seconds)
            print(f"CPU of this process at 100 Hz: holding {hold_pct:.1f} %, tracking a 25 Hz look_at stream "
                  f"{track_pct:.1f} % of a core")
            rows.append(("CPU at 100 Hz, tracking", f"{track_pct:.1f} %", "<= 10 %", track_pct <= 10.0))
    finally:
        emulator.close()
    print()
    print(f"  {'figure':<44} {'value':<34} {'goal':<16} met")
    for name, value, goal, met in rows:
        print(f"  {name:<44} {value:<34} {goal:<16} {'-' if met is None else 'yes' if met else 'NO'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
