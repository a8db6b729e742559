"""The serving thread's Linux timer slack (how late the kernel may end a sleep; 50 us by default).

Replies are due at exact wire times, so the thread asks for 1 ns. The emulator's own copy of what
`pantilt.controller.runtime.timer_slack` does for the control loop (the package imports nothing of
the controller; see `sim/__init__`). Best effort: Linux only, harmless elsewhere.
"""
from __future__ import annotations

import ctypes
import sys

PR_SET_TIMERSLACK = 29   # <linux/prctl.h>
TIGHT_SLACK_NS = 1


def tighten_thread_timer_slack() -> bool:
    """Set the calling thread's timer slack to TIGHT_SLACK_NS; False where that is not possible."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        prctl = ctypes.CDLL(None, use_errno=True).prctl
    except (OSError, AttributeError):
        return False
    return prctl(PR_SET_TIMERSLACK, TIGHT_SLACK_NS, 0, 0, 0) == 0
