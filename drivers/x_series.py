"""Register values the X-series e-Manual fixes, shared by the driver and the configuration reader
(which refuses what the servos cannot be set to)."""
from __future__ import annotations

# Baud Rate (8): the bit rates an X-series servo can be set to (values 0..6)
BAUD_RATES = (9600, 57600, 115200, 1_000_000, 2_000_000, 3_000_000, 4_000_000)
# Bus Watchdog (98): its unit, and its largest value (127 units = 2.54 s)
WATCHDOG_UNIT_MS = 20
WATCHDOG_MAX_UNITS = 127
