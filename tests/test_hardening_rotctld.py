"""rotctld against floods and trickles (issue 22 item 11), with Hamlib's real `rotctl -m 2` as the
good client: garbage flooders get fair turns and cannot hold up its `p`; clients trickling bytes
without a newline count as idle (dropped by --idle-timeout, and evicted for a new client when every
slot is taken)."""
from __future__ import annotations

import contextlib
import shutil
import socket
import subprocess
import threading
import time

import pytest
from rotctld_helpers import Served

from pantilt.controller.rotator import server as rotctld_server

ROTCTL = shutil.which("rotctl")
pytestmark = [pytest.mark.slow, pytest.mark.skipif(
    ROTCTL is None, reason="Hamlib's rotctl is not installed (apt install libhamlib-utils)")]


def rotctl(port: int, *commands: str) -> subprocess.CompletedProcess:
    return subprocess.run([ROTCTL, "-m", "2", "-r", f"127.0.0.1:{port}", *commands],
                          capture_output=True, text=True, timeout=120)


def flood(port: int, stop: threading.Event, counts: dict, key: str) -> None:
    """Garbage lines as fast as the socket takes them, reading no reply: bounded by `stop` and 60 s."""
    end_s = time.monotonic() + 60
    garbage = b"\x01garbage line that is no command\n" * 256
    with contextlib.suppress(OSError):
        with socket.create_connection(("127.0.0.1", port), timeout=5) as sock:
            while not stop.is_set() and time.monotonic() < end_s:
                with contextlib.suppress(socket.timeout):
                    sock.sendall(garbage)
                    counts[key] = counts.get(key, 0) + 1


def test_four_garbage_flooders_get_turns_and_rotctl_is_answered():
    served = Served(max_clients=8)
    stop, counts = threading.Event(), {}
    flooders = [threading.Thread(target=flood, args=(served.port, stop, counts, f"f{i}"), daemon=True)
                for i in range(4)]
    try:
        for thread in flooders:
            thread.start()
        deadline_s = time.monotonic() + 60
        while len(counts) < 4 and time.monotonic() < deadline_s:
            time.sleep(0.01)
        assert len(counts) == 4, counts
        answer = rotctl(served.port, "p")
        assert answer.returncode == 0, answer.stderr
        az, el = (float(v) for v in answer.stdout.split()[:2])
        assert -180.0 <= az <= 360.0 and -90.0 <= el <= 90.0
        bad_notes = [n for n in served.notes if "garbage" in n]
        assert bad_notes and all("more refused" in n for n in bad_notes[4:])   # summarised, not one a line
    finally:
        stop.set()
        for thread in flooders:
            thread.join(60)
        served.close()


def trickle(port: int, stop: threading.Event, dropped: list) -> None:
    """One byte every 0.1 s, never a newline, until the server drops it (or `stop`, or 60 s)."""
    end_s = time.monotonic() + 60
    with socket.create_connection(("127.0.0.1", port), timeout=5) as sock:
        while not stop.is_set() and time.monotonic() < end_s:
            try:
                sock.sendall(b"p")
                sock.settimeout(0.1)
                if sock.recv(1) == b"":
                    dropped.append(time.monotonic())
                    return
            except socket.timeout:
                continue
            except OSError:
                dropped.append(time.monotonic())
                return


def test_tricklers_holding_every_slot_make_room_for_rotctl():
    served = Served(max_clients=8)
    stop, dropped = threading.Event(), []
    tricklers = [threading.Thread(target=trickle, args=(served.port, stop, dropped), daemon=True) for _ in range(8)]
    try:
        for thread in tricklers:
            thread.start()
        deadline_s = time.monotonic() + 60
        while served.server.clients < 8 and time.monotonic() < deadline_s:
            time.sleep(0.01)
        assert served.server.clients == 8
        # every slot taken by a client that never completes a line: once one has been so for
        # EVICT_IDLE_S, a new client takes its slot
        while time.monotonic() < deadline_s and served.server.longest_idle_s() <= rotctld_server.EVICT_IDLE_S:
            time.sleep(0.05)
        answer = rotctl(served.port, "p")
        assert answer.returncode == 0 and len(answer.stdout.split()) >= 2, answer.stderr
        assert any("dropped for" in n and "no complete line" in n for n in served.notes), served.notes
    finally:
        stop.set()
        for thread in tricklers:
            thread.join(60)
        served.close()


def test_a_trickle_without_a_newline_is_idle_for_the_idle_timeout():
    served = Served(idle_timeout_s=0.5)
    stop, dropped = threading.Event(), []
    thread = threading.Thread(target=trickle, args=(served.port, stop, dropped), daemon=True)
    try:
        thread.start()
        thread.join(60)          # it ends when the server drops it (bytes every 0.1 s, no line)
        assert dropped, "the trickler was never dropped"
        served.wait_for(lambda _: any("silent for 0.5 s" in n for n in served.notes), "the note")
        answer = rotctl(served.port, "p")
        assert answer.returncode == 0, answer.stderr
    finally:
        stop.set()
        served.close()
