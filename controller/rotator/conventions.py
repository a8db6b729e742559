"""Azimuth and elevation as rotators speak them <-> the head's pan and tilt. Pure.

- Azimuth is a compass bearing: 0 = north, clockwise seen from above. Pan is counter-clockwise,
  so the bearing of a pan angle is `north_pan_deg - pan` (config `rotator.north_pan_deg`).
  A bearing given by a client is a direction: any whole turn of it is the same bearing (a client
  set to 0..360 and one set to -180..180 mean the same by 350 and -10); the head takes the pan
  angle within its limits nearest where it is going, so a pass across the pan range's seam never
  unwinds while one pan angle can do it.
- Azimuths are reported (`get_pos`, `dump_state`) in the configured window, -180..180 or 0..360.
- Elevation is the tilt angle. Above 90 deg (a "flip" pass: the antenna goes over the top) it is
  the flipped solution, tilt past the zenith, which the head can take only when its tilt range
  reaches that far: otherwise refused, never unwound mid-pass.
"""
from __future__ import annotations

# The conversions live in geometry/azimuth.py (the sky targets use them too); re-exported here.
from ..geometry.azimuth import (  # noqa: F401 - re-exported
    MAX_BEARING_DEG,
    MIN_BEARING_DEG,
    Limits,
    OutOfRange,
    RotatorFrame,
)

# `M` directions (Hamlib ROT_MOVE_*): (pan sign, tilt sign). Left is counter-clockwise seen from
# above (the bearing decreases), which is pan's positive sense.
MOVE_DIRECTIONS = {2: (0, 1), 4: (0, -1), 8: (1, 0), 16: (-1, 0), 32: (1, 1), 64: (-1, 1), 128: (1, -1), 256: (-1, -1)}
MOVE_NAMES = {"UP": 2, "DOWN": 4, "LEFT": 8, "CCW": 8, "RIGHT": 16, "CW": 16, "UP_LEFT": 32, "UP_CCW": 32,
              "UP_RIGHT": 64, "UP_CW": 64, "DOWN_LEFT": 128, "DOWN_CCW": 128, "DOWN_RIGHT": 256, "DOWN_CW": 256}
