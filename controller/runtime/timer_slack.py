"""Linux timer slack: how late the kernel may end a sleep to batch wake-ups (default 50 us a thread).

A control loop that sleeps until each tick's deadline, and waits in select() until replies are due,
wants its sleeps to end on time: 50 us of slack on each is a tenth of a 1 Mbps tick's spare time.
`tight_timer_slack()` sets this thread's slack to 1 ns for the duration of a `with` block (the
emulator's serving thread sets its own for its lifetime: `sim/timer_slack.py`, a deliberate copy).
Best effort: Linux only, harmless elsewhere.
"""
from __future__ import annotations

import contextlib
import ctypes
import sys

PR_SET_TIMERSLACK = 29   # <linux/prctl.h>
PR_GET_TIMERSLACK = 30
TIGHT_SLACK_NS = 1


def _prctl():
    if not sys.platform.startswith("linux"):
        return None
    try:
        return ctypes.CDLL(None, use_errno=True).prctl
    except (OSError, AttributeError):
        return None


def set_thread_timer_slack_ns(slack_ns: int) -> int | None:
    """Set the calling thread's timer slack; the previous value, or None where there is none."""
    prctl = _prctl()
    if prctl is None:
        return None
    previous = prctl(PR_GET_TIMERSLACK, 0, 0, 0, 0)
    if previous < 0 or prctl(PR_SET_TIMERSLACK, slack_ns, 0, 0, 0) != 0:
        return None
    return previous


@contextlib.contextmanager
def tight_timer_slack():
    """Sleeps of this thread end within ~1 us of their deadline inside the block."""
    previous = set_thread_timer_slack_ns(TIGHT_SLACK_NS)
    try:
        yield
    finally:
        if previous is not None:
            set_thread_timer_slack_ns(previous)
