"""The live session's command methods, each building one command (`live/commands.py`) and
sending it through `LiveSession.command` (a mixin: runtime/live_session.py is the session)."""
from __future__ import annotations

import math
import threading
from typing import Any, Sequence

from ..camera.tracker import PixelTracker
from ..live.commands import StopCommand, parse_command
from ..live.generator import PlannedPath
from ..settings.model import HeadConfig
from .live_intake import TargetProvider, sky_provider


class LiveCommands:
    """`target`, `look_at`, `point`, `by`, `jog`, `stop`, `follow_path`, `look_at_pixel` (any thread)."""

    head: HeadConfig             # the session's
    _lock: threading.Condition
    _state: Any
    _pixel_tracker: PixelTracker | None

    def command(self, command) -> None:   # the session's
        raise NotImplementedError

    def pixel_tracker(self) -> PixelTracker:
        """The session's pixel tracker (made on first use from the head's `camera:` section)."""
        with self._lock:
            if self._pixel_tracker is None:
                self._pixel_tracker = PixelTracker(self)   # type: ignore[arg-type]  # the session is its LiveTarget
            return self._pixel_tracker

    def _sky_provider(self, target) -> TargetProvider:
        """A sky target (controller/sky/targets.py) or a SkyCommand aimed from this head's `site:`."""
        state = self._state
        pan_deg = state.pan_deg if state is not None and math.isfinite(state.pan_deg) else 0.0
        return sky_provider(self.head, target, pan_deg)


    def target(self, pan_deg: float, tilt_deg: float, pan_rate_dps: float = 0.0, tilt_rate_dps: float = 0.0) -> None:
        """Go to the joint pose, moving on with it at the given rates (the target's own motion)."""
        self.command(parse_command({"pan": pan_deg, "tilt": tilt_deg, "pan_rate": pan_rate_dps,
                                    "tilt_rate": tilt_rate_dps}))

    def look_at(self, x: float, y: float, z: float, omega_dps: Sequence[float] | None = None) -> None:
        """Point at (x, y, z) metres in the base frame; `omega_dps`: the direction's angular velocity."""
        self.command(parse_command({"look_at": [x, y, z]} | ({} if omega_dps is None else {"omega": list(omega_dps)})))

    def point(self, quat: Sequence[float], omega_dps: Sequence[float] | None = None) -> None:
        """Point the boresight of the orientation `quat` (w, x, y, z)."""
        self.command(parse_command({"quat": list(quat)} | ({} if omega_dps is None else {"omega": list(omega_dps)})))

    def by(self, pan_deg: float = 0.0, tilt_deg: float = 0.0) -> None:
        """Offset the current target (or, without one, the commanded pose)."""
        self.command(parse_command({"by": {"pan": pan_deg, "tilt": tilt_deg}}))

    def jog(self, pan_dps: float = 0.0, tilt_dps: float = 0.0, timeout_s: float = 0.5) -> None:
        """Move at signed joint rates for `timeout_s` unless renewed (the dead-man), then stop;
        a jog brakes to stop exactly at a joint limit."""
        self.command(parse_command({"jog": {"pan": pan_dps, "tilt": tilt_dps}, "timeout": timeout_s}))

    def stop(self) -> None:
        """Decelerate to rest within the limits (and hold there)."""
        self.command(StopCommand())

    def follow_path(self, path: PlannedPath) -> None:
        """Run a planned joint path (samples one tick of this session apart, the first where the
        head is at rest now: a `Plan`'s columns), as `move-to` would run it."""
        self.command(path)

    def look_at_pixel(self, u_px: float, v_px: float, age_s: float | None = None,
                      distance_m: float | None = None, t_capture_s: float | None = None) -> None:
        """Centre what the camera saw at pixel (u, v) of a picture `age_s` old (default: the camera's
        latency_s) and follow it as it moves (camera/tracker.py; the head's `camera:` model)."""
        self.pixel_tracker().look_at_pixel(u_px, v_px, age_s, distance_m, t_capture_s)

