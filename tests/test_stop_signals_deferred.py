"""A stop signal that lands where Python drops exceptions (a `__del__`, a gc or weakref callback:
"Exception ignored in ...") is raised again once that code returned, not printed and lost.

Each case runs in a fresh Python process (`contract` tier): the signal goes to that process alone,
whatever handlers, threads and hooks the test process holds."""
from __future__ import annotations

import subprocess
import sys

import pytest

pytestmark = pytest.mark.contract

PRELUDE = """
import gc, os, signal, sys, time
from pantilt.controller.runtime.stop_signals import StopSignal, StopSignals

def run_on(deadline_s=60.0):
    end_s = time.monotonic() + deadline_s      # the command's own code, until the StopSignal ends it
    while time.monotonic() < end_s:
        pass

signals = StopSignals()
try:
    with signals.raising():
        trigger()
        run_on()
    print("not raised")
except StopSignal:
    print("raised", signals.raised)
"""

IN_A_FINALISER = """
class SignalsItselfWhenCollected:
    def __del__(self):
        os.kill(os.getpid(), signal.SIGINT)
        for _ in range(1000):      # bytecode after the kill: the handler runs in here
            pass

def trigger():
    thing = SignalsItselfWhenCollected()
    del thing
"""

IN_A_GC_CALLBACK = """
def signal_itself(phase, _info):
    if phase == "stop":
        gc.callbacks.remove(signal_itself)
        os.kill(os.getpid(), signal.SIGINT)
        for _ in range(1000):
            pass

def trigger():
    gc.callbacks.append(signal_itself)
    gc.collect()
"""


@pytest.mark.parametrize("where", [IN_A_FINALISER, IN_A_GC_CALLBACK], ids=["finaliser", "gc-callback"])
def test_a_stop_signal_python_would_drop_is_raised_after_it(where):
    done = subprocess.run([sys.executable, "-c", where + PRELUDE], capture_output=True, text=True, timeout=120)
    assert done.stdout.strip() == "raised 2", (done.stdout, done.stderr)
    assert "Exception ignored" not in done.stderr and "Traceback" not in done.stderr, done.stderr
