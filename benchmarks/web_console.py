"""Web console benchmark: state latency to a real browser, the control loop with the page open vs
closed, and the server's CPU.

Run: .venv/bin/python benchmarks/web_console.py [--seconds S]    (needs pantilt[web], playwright, chromium)

The console is served in this process (uvicorn in a thread) over an emulator started here; the
browser is headless Debian Chromium (its own processes: not counted in the CPU figures).
Prints:
  (a) state latency, servo reading -> the page's WebSocket handler (p50/p99, ms): the server stamps
      each state with the wall-clock time its reading was published (`read_time`, time.time()),
      the page compares it with `performance.timeOrigin + performance.now()` on arrival (same
      machine, same clock); measured while jogging, so every message carries a fresh reading;
  (b) the state message rate the page got while moving (goal >= 20 Hz, capped at 25);
  (c) the control loop's tick start error p50/p99 at 100 Hz (a planned move, run as a planned path
      in the console's live session: each tick's send time against the period after the one before),
      with the page open and streaming vs no page, and with a
      WebSocket client process that renders nothing (the server's share, without Chromium's CPU
      on the same cores); goal: no measurable difference;
  (d) the server process's CPU (% of one core) at idle, no page; idle with the page open; and while
      the page streams a moving head (that one includes the control loop itself).
"""
from __future__ import annotations

import argparse
import dataclasses
import os
import socket
import statistics
import subprocess
import sys
import threading
import time

import httpx
import uvicorn
from playwright.sync_api import sync_playwright

from pantilt.controller.runtime.sim_factory import start_embedded_bus
from pantilt.controller.settings.model import DEFAULT_HEAD
from pantilt.controller.web.app import create_app, server_options
from pantilt.controller.web.console import Console

CHROMIUM = "/usr/bin/chromium"
PLAIN_CLIENT = """
import json, sys
from websockets.sync.client import connect
with connect(sys.argv[1]) as ws:
    while True:
        json.loads(ws.recv())
"""
LATENCY_JS = """() => {
  window.__lat = [];
  window.__arrivals = [];
  window.__pantiltOnState = (msg) => {
    const now = performance.timeOrigin + performance.now();
    window.__arrivals.push(now);
    if (msg.read_time !== null && msg.mode === "live" && msg.live && msg.live.mode === "jog") {
      window.__lat.push(now - msg.read_time * 1000);
    }
  };
}"""


def serve(console: Console):
    sock = socket.socket()
    sock.bind(("127.0.0.1", 0))
    server = uvicorn.Server(uvicorn.Config(create_app(console), **server_options()))
    thread = threading.Thread(target=server.run, kwargs={"sockets": [sock]}, daemon=True)
    thread.start()
    while not server.started:
        time.sleep(0.01)
    return server, thread, f"http://127.0.0.1:{sock.getsockname()[1]}/"


def cpu_percent(seconds: float) -> float:
    t0, c0 = time.monotonic(), time.process_time()
    time.sleep(seconds)
    return 100.0 * (time.process_time() - c0) / (time.monotonic() - t0)


def wait_idle(console: Console, timeout_s: float = 60.0) -> None:
    deadline = time.monotonic() + timeout_s
    while (console.snapshot()["job"] is not None or console.snapshot()["mode"] != "idle") and \
            time.monotonic() < deadline:
        time.sleep(0.05)


def timed_move(url: str, console: Console, pan_deg: float) -> tuple[float, float]:
    """A 100 Hz move through the API (a planned path in the console's live session); the error of
    each tick's send time against the period after the one before (the session's own `monotonic`
    stamps), p50/p99 ms, over the ticks of the planned path."""
    sent_s: list[float] = []

    def on_tick(state) -> None:
        if state.mode == "planned":
            sent_s.append(state.monotonic_s)
    console.service.subscribe(on_tick)
    r = httpx.post(url + "api/move_to", json={"pan": pan_deg, "tilt": 10.0, "speed": 30.0})
    r.raise_for_status()     # the job is registered before the reply: waiting for it to end is enough
    wait_idle_job(console)
    console.service.unsubscribe(on_tick)
    period_s = 1.0 / console.config.motion.control_rate_hz
    errors_ms = sorted(abs(b - a - period_s) * 1000 for a, b in zip(sent_s, sent_s[1:]))
    if not errors_ms:
        return float("nan"), float("nan")
    return statistics.median(errors_ms), errors_ms[min(len(errors_ms) - 1, int(0.99 * len(errors_ms)))]


def wait_idle_job(console: Console) -> None:
    while console.snapshot()["job"] is not None:
        time.sleep(0.05)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=5.0, help="length of each measuring window (default 5)")
    parser.add_argument("--rounds", type=int, default=3, help="pairs of moves with and without the page (default 3)")
    parser.add_argument("--switch-interval-ms", type=float, default=None,
                        help="the interpreter's thread switch interval (default: Python's, 5 ms)")
    args = parser.parse_args()
    if args.switch_interval_ms is not None:
        sys.setswitchinterval(args.switch_interval_ms / 1000)
    print(f"thread switch interval {sys.getswitchinterval() * 1000:g} ms")
    if not os.path.exists(CHROMIUM):
        print(f"needs {CHROMIUM} (apt-get install chromium)", file=sys.stderr)
        return 2
    head = dataclasses.replace(DEFAULT_HEAD, motion=dataclasses.replace(DEFAULT_HEAD.motion, control_rate_hz=100.0))
    emulator = start_embedded_bus(head)
    console = Console(head.with_bus(port=str(emulator.port_path))).start()
    server, thread, url = serve(console)
    closed: list[tuple[float, float]] = []
    opened: list[tuple[float, float]] = []
    plain: list[tuple[float, float]] = []     # a WebSocket client process that renders nothing
    try:
        time.sleep(1.5)
        idle_cpu = cpu_percent(args.seconds)
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=CHROMIUM, args=["--no-sandbox"], headless=True)
            for _ in range(args.rounds):     # interleaved: the machine's other load hits both alike
                closed.append(timed_move(url, console, 60.0))
                closed.append(timed_move(url, console, -60.0))
                page = browser.new_page()
                page.goto(url)
                page.wait_for_function("() => window.__pantiltLast !== undefined", timeout=30_000)
                opened.append(timed_move(url, console, 60.0))
                opened.append(timed_move(url, console, -60.0))
                page.close()
                client = subprocess.Popen([sys.executable, "-c", PLAIN_CLIENT, url.replace("http", "ws") + "api/live"])
                time.sleep(1.0)
                plain.append(timed_move(url, console, 60.0))
                plain.append(timed_move(url, console, -60.0))
                client.terminate()
                client.wait(10)
            page = browser.new_page()
            page.goto(url)
            page.wait_for_function("() => window.__pantiltLast !== undefined", timeout=30_000)
            page.evaluate(LATENCY_JS)
            idle_page_cpu = cpu_percent(args.seconds)
            # latency and rate while jogging (renewed as the page does), then the CPU of it
            page.get_by_test_id("jog-right").hover()
            page.mouse.down()
            time.sleep(0.5)
            page.evaluate("() => { window.__lat = []; window.__arrivals = []; }")
            streaming_cpu = cpu_percent(args.seconds)
            page.mouse.up()
            lat_ms = page.evaluate("() => window.__lat")
            arrivals = page.evaluate("() => window.__arrivals")
            browser.close()
    finally:
        server.should_exit = True
        thread.join(10)
        console.close()
        emulator.close()
    lat_ms.sort()
    p50 = statistics.median(lat_ms) if lat_ms else float("nan")
    p99 = lat_ms[min(len(lat_ms) - 1, int(0.99 * len(lat_ms)))] if lat_ms else float("nan")
    span_s = (arrivals[-1] - arrivals[0]) / 1000 if len(arrivals) > 1 else float("nan")
    print(f"state latency, reading -> browser: p50 {p50:.1f} ms, p99 {p99:.1f} ms ({len(lat_ms)} messages)")
    print(f"state messages while moving: {(len(arrivals) - 1) / span_s:.1f} Hz (goal >= 20, capped at 25)")
    for label, runs in (("no page", closed), ("page open, streaming", opened),
                        ("a WebSocket client process instead of the page (no rendering)", plain)):
        p99s = sorted(p99_ for _, p99_ in runs)
        print(f"tick start error at 100 Hz, {label}: p50 {statistics.median(p50_ for p50_, _ in runs):.3f} ms, "
              f"p99 median {statistics.median(p99s):.3f} ms of {len(runs)} moves (each: "
              + ", ".join(f"{v:.2f}" for v in p99s) + " ms)")
    print(f"server CPU: idle, no page {idle_cpu:.1f} %; idle, page open {idle_page_cpu:.1f} %; "
          f"page streaming a jog {streaming_cpu:.1f} % (one core = 100 %, control loop included)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
