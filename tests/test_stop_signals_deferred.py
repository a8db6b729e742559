"""A stop signal that lands where Python swallows exceptions (a `__del__`, a weakref callback of
the import machinery) is raised once that code returns, not printed as "Exception ignored" and
lost."""
from __future__ import annotations

import gc
import os
import signal
import time

import pytest

from pantilt.controller.runtime.stop_signals import StopSignal, StopSignals


def wait_to_be_stopped(deadline_s: float = 30.0) -> None:
    """The command's own code, running on until the StopSignal ends it (a signal is handled in the
    main thread at some later bytecode, on a loaded machine maybe much later)."""
    end_s = time.monotonic() + deadline_s
    while time.monotonic() < end_s:
        pass


class SignalsItselfWhenCollected:
    def __del__(self):
        os.kill(os.getpid(), signal.SIGINT)
        for _ in range(1000):      # bytecode after the kill: the handler runs in here
            pass


def test_a_stop_signal_inside_a_finaliser_is_raised_after_it(capfd):
    signals = StopSignals()
    with pytest.raises(StopSignal):
        with signals.raising():
            thing = SignalsItselfWhenCollected()
            del thing
            gc.collect()
            wait_to_be_stopped()
    assert signals.raised == signal.SIGINT
    assert "Exception ignored" not in capfd.readouterr().err


def test_a_stop_signal_inside_a_gc_callback_is_raised_after_it(capfd):
    def signal_itself(phase, _info):
        if phase == "stop":
            gc.callbacks.remove(signal_itself)
            os.kill(os.getpid(), signal.SIGINT)
            for _ in range(1000):
                pass
    signals = StopSignals()
    with pytest.raises(StopSignal):
        with signals.raising():
            gc.callbacks.append(signal_itself)
            gc.collect()
            wait_to_be_stopped()
    assert signal_itself not in gc.callbacks
    assert "Exception ignored" not in capfd.readouterr().err
