"""Zenoh benchmark: a served head (controller/network/) on loopback, its emulator a `pantilt sim` process.

Run: .venv/bin/python benchmarks/zenoh_heads.py [--trials N] [--seconds S]

Prints
(a) remote command -> first goal on the wire: a client session (its own, over tcp/127.0.0.1) puts a
    jog on the head's `target` key; the time until the head's SYNC_WRITE carries it (the same clock:
    one process), p50/p99, at the packaged 100 Hz and at 500 Hz control rates, with the Zenoh part
    alone (put -> the server's subscriber callback handing the command to the head's service,
    `HeadService.command`) beside it (target: goal p99 <= 5 ms);
(b) state fan-out: the CPU of a `pantilt serve` process publishing its state at 50 Hz to 0 and to
    10 subscriber sessions, and the rate each subscriber got;
(c) the live loop's tick start error p50/p99 (ms) with and without the Zenoh server running (with
    it: state at 50 Hz to 10 subscribers and a client streaming targets at 100 Hz).
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import os
import signal
import socket
import statistics
import subprocess
import sys
import threading
import time

import numpy as np

sys.path.insert(0, os.path.dirname(__file__))
from control_loop import SimProcess  # noqa: E402 - the benchmark next door

from pantilt.controller.network.server import HeadServer  # noqa: E402
from pantilt.controller.network.zenoh_setup import NetworkOptions, open_session  # noqa: E402
from pantilt.controller.runtime.head import Head  # noqa: E402
from pantilt.controller.settings.model import DEFAULT_HEAD  # noqa: E402
from pantilt.drivers.head_bus import HeadBus  # noqa: E402

CLK_TCK = os.sysconf("SC_CLK_TCK")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class GoalRecorder:
    """The time (monotonic) of every SYNC_WRITE of goals in this process."""

    def __init__(self):
        self.writes: list[float] = []
        self._original = HeadBus.write_goal_deg
        recorder = self

        def write_goal_deg(bus, pan_deg, tilt_deg):
            recorder._original(bus, pan_deg, tilt_deg)
            recorder.writes.append(time.monotonic())
        HeadBus.write_goal_deg = write_goal_deg

    def close(self):
        HeadBus.write_goal_deg = self._original


class CommandTimer:
    """When a served head's loop first wrote a goal after taking a command. The service calls
    `on_tick` in the loop thread after each tick's goal was written and read back, so the last
    write recorded then is that tick's; `LiveState.commands_taken` says whether it took the command.
    And when the server's subscriber handed each command to the service (`HeadService.command`)."""

    def __init__(self, server: HeadServer, recorder: GoalRecorder):
        self.recorder = recorder
        self.arrivals: list[float] = []
        self.taken_before: int | None = None     # armed: the count of commands taken before the put
        self.taken_write_s: float | None = None
        service = server.service
        command = service.command

        def timed_command(client, cmd):
            self.arrivals.append(time.monotonic())
            command(client, cmd)
        service.command = timed_command
        service.subscribe(self.on_tick)

    def arm(self, commands_taken: int) -> None:
        self.taken_write_s, self.taken_before = None, commands_taken

    def on_tick(self, state) -> None:
        before = self.taken_before
        if before is not None and state.commands_taken > before and self.recorder.writes:
            self.taken_write_s, self.taken_before = self.recorder.writes[-1], None


def percentiles_ms(values_s) -> tuple[float, float]:
    a = np.asarray(values_s) * 1e3
    return float(np.percentile(a, 50)), float(np.percentile(a, 99))


def command_to_goal(port: str, rate_hz: float, trials: int) -> tuple[list[float], list[float]]:
    """(put -> the first goal written after the loop took the command, put -> subscriber callback), s."""
    head = dataclasses.replace(DEFAULT_HEAD, motion=dataclasses.replace(DEFAULT_HEAD.motion, control_rate_hz=rate_hz))
    head = head.with_bus(port=port)
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    server = HeadServer(head, "bench", NetworkOptions(listen=(endpoint,)))
    recorder = GoalRecorder()
    timer = CommandTimer(server, recorder)
    server.start()
    client = open_session(NetworkOptions(connect=(endpoint,)), serving=False)
    publisher = client.declare_publisher("pantilt/bench/target")
    to_goal, to_callback = [], []
    try:
        time.sleep(1.0)
        direction = 1.0
        rng = np.random.default_rng(15)
        for _ in range(trials):
            state = server.service.state().live
            while state is None or state.mode != "hold":   # at rest between trials
                time.sleep(0.01)
                state = server.service.state().live
            n_arrivals = len(timer.arrivals)
            timer.arm(state.commands_taken)
            sent_s = time.monotonic()
            publisher.put(json.dumps({"jog": {"pan": 20.0 * direction}, "timeout": 0.03}).encode())
            deadline = sent_s + 2.0
            while time.monotonic() < deadline:
                taken_write_s = timer.taken_write_s
                if taken_write_s is not None:
                    to_goal.append(taken_write_s - sent_s)
                    break
                time.sleep(0.0005)
            if len(timer.arrivals) > n_arrivals:
                to_callback.append(timer.arrivals[n_arrivals] - sent_s)
            direction = -direction
            time.sleep(0.05 + rng.uniform(0.0, 1.0 / rate_hz))   # a random phase against the loop's ticks
    finally:
        publisher.undeclare()
        client.close()
        server.close()
        recorder.close()
    return to_goal, to_callback


def cpu_s(pid: int) -> float:
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / CLK_TCK


def fan_out(port: str, seconds: float, subscribers: int) -> tuple[float, float]:
    """(CPU % of the serving process, mean state messages/s per subscriber)."""
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    serve = subprocess.Popen([sys.executable, "-m", "pantilt.controller", "serve", "--zenoh", "--port", port,
                              "--name", "fan", "--listen", endpoint], stdout=subprocess.PIPE,
                             stderr=subprocess.DEVNULL, text=True)
    try:
        for line in serve.stdout:
            if line.startswith("serving "):
                break
        sessions, counts = [], [0] * subscribers
        for i in range(subscribers):
            s = open_session(NetworkOptions(connect=(endpoint,)), serving=False)

            def count(sample, i=i):
                counts[i] += 1
            s.declare_subscriber("pantilt/fan/state", count)
            sessions.append(s)
        time.sleep(1.0)
        start_counts, start_cpu, start_s = list(counts), cpu_s(serve.pid), time.monotonic()
        time.sleep(seconds)
        elapsed = time.monotonic() - start_s
        cpu = (cpu_s(serve.pid) - start_cpu) / elapsed * 100
        rates = [(c - c0) / elapsed for c, c0 in zip(counts, start_counts)]
        for s in sessions:
            s.close()
        return cpu, statistics.mean(rates) if rates else 0.0
    finally:
        serve.send_signal(signal.SIGTERM)
        serve.wait(30)


def tick_errors(port: str, seconds: float, with_server: bool) -> tuple[float, float]:
    """Tick start error p50/p99 (ms) of the live loop, with or without the Zenoh server."""
    head = DEFAULT_HEAD.with_bus(port=port)
    recorder = GoalRecorder()
    period_s = 1.0 / head.motion.control_rate_hz
    try:
        if not with_server:
            with Head.open(head) as api:
                live = api.follow()
                live.start()
                time.sleep(seconds)
                live.close()
        else:
            endpoint = f"tcp/127.0.0.1:{free_port()}"
            with HeadServer(head, "tick", NetworkOptions(listen=(endpoint,))):
                sessions = [open_session(NetworkOptions(connect=(endpoint,)), serving=False) for _ in range(10)]
                for s in sessions:
                    s.declare_subscriber("pantilt/tick/state", lambda sample: None)
                stop = threading.Event()

                def stream():
                    publisher = sessions[0].declare_publisher("pantilt/tick/target")
                    t0 = time.monotonic()
                    while not stop.is_set():
                        t = time.monotonic() - t0
                        publisher.put(json.dumps({"pan": 20 * np.sin(t), "tilt": 5.0,
                                                  "pan_rate": 20 * np.cos(t)}))
                        stop.wait(0.01)
                streamer = threading.Thread(target=stream)
                streamer.start()
                time.sleep(seconds)
                stop.set()
                streamer.join()
                for s in sessions:
                    s.close()
    finally:
        recorder.close()
    times = np.array(recorder.writes)
    intervals = np.diff(times)
    errors = np.abs(intervals - period_s)
    return percentiles_ms(errors)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=200)
    parser.add_argument("--seconds", type=float, default=10.0)
    args = parser.parse_args()
    with SimProcess() as sim:
        print("(a) remote command -> first goal on the wire (loopback, tcp)")
        for rate_hz in (100.0, 500.0):
            to_goal, to_callback = command_to_goal(sim.path, rate_hz, args.trials)
            g50, g99 = percentiles_ms(to_goal)
            c50, c99 = percentiles_ms(to_callback)
            print(f"    control rate {rate_hz:g} Hz: goal p50 {g50:.2f} ms, p99 {g99:.2f} ms "
                  f"({len(to_goal)} trials; Zenoh put -> callback p50 {c50:.3f} ms, p99 {c99:.3f} ms)")
        print("(b) state fan-out at 50 Hz: CPU of the serving process")
        for n in (0, 10):
            cpu, rate = fan_out(sim.path, args.seconds, n)
            print(f"    {n:2d} subscribers: CPU {cpu:.1f} %" + (f", {rate:.1f} states/s each" if n else ""))
        print("(c) live loop tick start error at 100 Hz (|interval - period|)")
        for with_server in (False, True):
            p50, p99 = tick_errors(sim.path, args.seconds, with_server)
            what = "with the Zenoh server (10 subscribers, targets at 100 Hz)" if with_server else "without Zenoh"
            print(f"    {what}: p50 {p50:.3f} ms, p99 {p99:.3f} ms")
    return 0


if __name__ == "__main__":
    sys.exit(main())
