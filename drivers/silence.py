"""How long a silent servo is tolerated before it counts as gone: the driver gives up on it
(`head_bus.py`) and the control loop stops for it (`controller/runtime/stale_reads.py`) by the same
figures. A leaf module, so the controller reads them without importing the SDK-backed driver."""
from __future__ import annotations

# A servo is given up on after `max_consecutive_failures` failed ticks in a row AND this long
# without a reply: at 100 Hz five ticks are 50 ms, which a descheduled emulator or a USB hiccup can
# last with every servo fine (issue 6 bounds the stop on a silent servo at 0.5 s).
SILENCE_MIN_S = 0.2
# ... and when no servo answers at all: that is the bus or the emulator stalled far more often than
# every servo gone at once, and the servos' Bus Watchdog stops them meanwhile by itself.
BUS_SILENCE_MIN_S = 0.4
