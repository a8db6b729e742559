"""The rotctld vocabulary over the azimuth conventions: the `M` move directions (Hamlib's
ROT_MOVE_*). The azimuth/elevation <-> pan/tilt conversions themselves (bearings, the configured
window, the flip past the zenith) are in geometry/azimuth.py, re-exported here. Pure.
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
