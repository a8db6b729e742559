"""`LiveState`: a live session's head as of its last tick (what `LiveSession.state()` returns,
the web console's and Zenoh's state message)."""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class LiveState:
    """The head as of the last tick (degrees, deg/s, seconds since the session started)."""

    t_s: float
    pan_deg: float               # read back (NaN before the first reading)
    tilt_deg: float
    pan_cmd_deg: float           # commanded this tick
    tilt_cmd_deg: float
    pan_dps: float               # commanded velocity
    tilt_dps: float
    target: tuple[float, float] | None   # the joint setpoint (pan_deg, tilt_deg) run to, if any
    mode: str                    # "hold", "track", "planned", "jog" or "stop"
    settled: bool                # at rest on the target (or at rest), read back within the settle tolerance
    stale: bool                  # this tick's read-back failed (values are the last good ones)
    ticks: int
    ticks_late: int
    commands: int                # commands received ...
    commands_taken: int          # ... and taken up by a tick (the rest were coalesced)
    last_command: int            # the number (1, 2, ...) of the last command taken up
    running: bool                # False once the session ended (closed, or a fault)
    monotonic_s: float = math.nan   # the loop's clock (time.monotonic() on a device) when this tick's goal was sent

    def as_dict(self) -> dict:
        """JSON-ready (the web console's and Zenoh's state message)."""
        def num(v):
            return None if v is None or not math.isfinite(v) else round(v, 6)
        return {"t": num(self.t_s), "pan": num(self.pan_deg), "tilt": num(self.tilt_deg),
                "pan_cmd": num(self.pan_cmd_deg), "tilt_cmd": num(self.tilt_cmd_deg),
                "pan_dps": num(self.pan_dps), "tilt_dps": num(self.tilt_dps),
                "target": None if self.target is None else [num(self.target[0]), num(self.target[1])],
                "mode": self.mode, "settled": self.settled, "stale": self.stale, "ticks": self.ticks,
                "ticks_late": self.ticks_late, "commands": self.commands, "commands_taken": self.commands_taken,
                "last_command": self.last_command,
                "running": self.running, "monotonic": num(self.monotonic_s)}


class LiveTick:
    """What a sent tick's row and state need."""

    __slots__ = ("t_s", "tick", "goal", "sent_s", "arrived_s")

    def __init__(self, t_s: float, tick: Any, goal: tuple[float, float], sent_s: float, arrived_s: float | None):
        self.t_s, self.tick, self.goal, self.sent_s, self.arrived_s = t_s, tick, goal, sent_s, arrived_s
