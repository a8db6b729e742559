"""Make docs/web.png: the web console in headless Chromium, on the emulator, after a move, a jog
and a dry run of the demo sequence.

Run: .venv/bin/python docs/make_web_png.py [OUT.png]    (needs pantilt[web], playwright, chromium)
"""
from __future__ import annotations

import os
import socket
import sys
import threading
import time

import httpx
import uvicorn
from playwright.sync_api import sync_playwright

from pantilt.controller.runtime.sim_factory import start_embedded_bus
from pantilt.controller.settings.model import DEFAULT_HEAD
from pantilt.controller.web.app import create_app
from pantilt.controller.web.console import Console

CHROMIUM = "/usr/bin/chromium"


def main() -> int:
    out = sys.argv[1] if len(sys.argv) > 1 else os.path.join(os.path.dirname(os.path.abspath(__file__)), "web.png")
    emulator = start_embedded_bus(DEFAULT_HEAD)
    console = Console(DEFAULT_HEAD.with_bus(port=str(emulator.port_path))).start()
    sock = socket.socket()
    sock.bind(("127.0.0.1", 0))
    server = uvicorn.Server(uvicorn.Config(create_app(console), log_level="warning", ws="auto", lifespan="off"))
    thread = threading.Thread(target=server.run, kwargs={"sockets": [sock]}, daemon=True)
    thread.start()
    while not server.started:
        time.sleep(0.01)
    url = f"http://127.0.0.1:{sock.getsockname()[1]}/"
    try:
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=CHROMIUM, args=["--no-sandbox"], headless=True)
            page = browser.new_page(viewport={"width": 1280, "height": 1000})
            page.goto(url)
            httpx.post(url + "api/move_to", json={"pan": 40, "tilt": 30, "speed": 60}).raise_for_status()
            page.wait_for_function("() => window.__pantiltLast && window.__pantiltLast.msg.job === null"
                                   " && Math.abs(window.__pantiltLast.msg.pan - 40) < 0.2", timeout=60_000)
            page.get_by_test_id("jog-left").hover()
            page.mouse.down()
            page.wait_for_timeout(1500)      # a picture, not a test: a moment of jogging for the trail
            page.mouse.up()
            page.locator("[data-plan=demo]").click()
            page.wait_for_selector("#plan img")
            page.wait_for_function("() => document.querySelector('#plan img').complete", timeout=60_000)
            page.wait_for_timeout(800)
            page.screenshot(path=out, full_page=True)
            browser.close()
    finally:
        server.should_exit = True
        thread.join(10)
        console.close()
        emulator.close()
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
