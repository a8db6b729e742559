"""A single updating progress line on the terminal while the head moves (stderr, TTY only)."""
from __future__ import annotations

import math
import sys
import time
from typing import Sequence, TextIO

from ..runtime.control_loop import TickInfo


class ProgressLine:
    """Callable progress sink for `ControlLoop`: angle, boresight speed, step, time left.

    Redraws at most `refresh_hz` times a second with a carriage return; prints nothing when the
    stream is not a terminal (pipes, CI logs, tests), so traces and `--json` output stay clean.
    """

    def __init__(self, total_s: float, step_names: Sequence[str] | None = None,
                 stream: TextIO | None = None, refresh_hz: float = 10.0, force: bool = False,
                 start_s: float = 0.0):
        self.stream = stream or sys.stderr
        self.enabled = force or (hasattr(self.stream, "isatty") and self.stream.isatty())
        self.total_s, self.step_names = total_s, step_names
        self.start_s = start_s          # trace time at which this pass began
        self._min_interval_s = 1.0 / refresh_hz
        self._last_draw_s = -math.inf
        self._last: TickInfo | None = None
        self._width = 0

    def __call__(self, tick: TickInfo) -> None:
        previous, self._last = self._last, tick
        now_s = time.monotonic()
        if not self.enabled or now_s - self._last_draw_s < self._min_interval_s:
            return
        self._last_draw_s = now_s
        self._draw(self.format(tick, previous))

    def format(self, tick: TickInfo, previous: TickInfo | None) -> str:
        speed_dps = 0.0
        if previous is not None and tick.t_s > previous.t_s:
            # boresight angular speed from the joint steps (small-angle, on the unit sphere)
            dpan = math.radians(tick.pan_cmd_deg - previous.pan_cmd_deg)
            dtilt = math.radians(tick.tilt_cmd_deg - previous.tilt_cmd_deg)
            cos_tilt = math.cos(math.radians(tick.tilt_cmd_deg))
            speed_dps = math.degrees(math.hypot(dpan * cos_tilt, dtilt)) / (tick.t_s - previous.t_s)
        parts = []
        if tick.step is not None and tick.step >= 0:
            name = ""
            if self.step_names and tick.step < len(self.step_names):
                name = f" {self.step_names[tick.step]}"
            count = len(self.step_names) if self.step_names else "?"
            parts.append(f"step {tick.step + 1}/{count}{name}")
        parts.append(f"pan {tick.pan_cmd_deg:7.2f}°  tilt {tick.tilt_cmd_deg:6.2f}°")
        parts.append(f"{speed_dps:6.1f}°/s")
        if tick.stopping:
            parts.append("stopping")
        else:
            parts.append(f"ETA {max(0.0, self.total_s - (tick.t_s - self.start_s)):5.1f} s")
        return " | ".join(parts)

    def _draw(self, text: str) -> None:
        pad = max(0, self._width - len(text))
        self._width = len(text)
        self.stream.write("\r" + text + " " * pad)
        self.stream.flush()

    def finish(self) -> None:
        """End the updating line so later output starts on a fresh line."""
        if self.enabled and self._width:
            self.stream.write("\n")
            self.stream.flush()
            self._width = 0


class LiveProgressLine(ProgressLine):
    """The progress line of `pantilt follow`: commanded and read-back angles, target, mode, lines."""

    def __init__(self, stream: TextIO | None = None, force: bool = False):
        super().__init__(0.0, stream=stream, force=force)

    def draw(self, state, good: int, bad: int) -> None:
        if not self.enabled:
            return
        target = "-" if state.target is None else f"{state.target[0]:7.2f}° {state.target[1]:6.2f}°"
        bad_text = f" ({bad} bad)" if bad else ""
        self._draw(f"pan {state.pan_deg:7.2f}°  tilt {state.tilt_deg:6.2f}° | target {target} | "
                   f"{state.mode} | {good} lines{bad_text}")
