"""Each picture's time on this machine's monotonic clock, and how much earlier it may have been taken.

    times = FrameTimes()
    capture_s, early_s, own_stamp_s = times.take(arrival_s, stamp_s)   # stamp_s: the camera's, or None

A camera that stamps its pictures (an MJPEG part's X-Timestamp, a V4L2 buffer's time) does so on a
clock of its own: another machine's wall clock, an ESP32's time since boot. What is known is that a
picture never arrives before it was stamped, and that at a quiet moment it arrives after the least
delay the link has. So the offset between the clocks is taken as the least `arrival - stamp` seen
(as NTP's clock filter keeps the sample with the least delay), and `stamp + offset` is when the
picture would have arrived had nothing held it up (StampClock). A busy reader, a late thread or a
congested link then no longer make a picture look younger than it is: only the quickest pictures set
the offset. The least is kept over the last WINDOW pictures, so a drifting camera clock is followed; a
stamp that goes backwards, or an `arrival - stamp` more than RESYNC_S above the least (the camera's
clock was stepped back), starts it again.

A camera on this machine may stamp on one of our own clocks: the monotonic one (a V4L2 buffer, the
simulated camera) or the wall clock (mjpg-streamer on the same Raspberry Pi). Then its stamp is the
picture's time, whatever the delays (frames.py's `taken_at_s`): `own_stamp_s` gives it on our monotonic
clock when every stamp since the start lay within SAME_HOST_S before its arrival on one of them (a
camera elsewhere is that close to our clocks only by chance), else None.

`early_s` says how much earlier than `capture_s` a picture stamped on another machine's clock may
really have been taken: how far the least delay seen may still be above the link's true least,
estimated by the gap between the two least delays in the window (order statistics: the next gap
below is about as wide); a few quick pictures make it a millisecond. Why it matters (frames.py's
`taken_at_s` takes the picture's time as `capture_s - latency_s - early_s`): a picture taken as
younger than it is, while the head turns, puts the target where the head has since gone, and the
head chases its own motion (an unstable loop); taken as older, the correction is only late.

A picture without a stamp is timed by its arrival (`early_s` 0): on a machine busy enough to read
it late it looks younger than it is, and nothing here can tell by how much (docs/camera.md).
"""
from __future__ import annotations

import heapq
import time
from collections import deque
from typing import Callable

WINDOW = 600          # pictures the least delay is kept over (20 s at 30 fps)
RESYNC_S = 5.0        # a picture this much later than the least delay is a stepped clock, not a slow link
SAME_HOST_S = 5.0     # a stamp on one of our clocks lies at most this far before its picture's arrival
SAME_HOST_TOLERANCE_S = 0.01    # ... and never after it (the wall clock read a little apart)


class StampClock:
    """A camera's stamps onto our clock by the least delay seen (the module docstring)."""

    def __init__(self, window: int = WINDOW, resync_s: float = RESYNC_S):
        self._resync_s = resync_s
        self._delays: deque[float] = deque(maxlen=window)    # arrival - stamp of the recent pictures
        self._last_stamp_s: float | None = None
        self._least: list[float] = []                         # the two least of them

    @property
    def offset_s(self) -> float | None:
        """Our clock minus the camera's at the least delay seen; None before a picture."""
        return self._least[0] if self._least else None

    @property
    def uncertainty_s(self) -> float:
        """How far the offset may still be above the true least delay (0 before two pictures)."""
        return self._least[1] - self._least[0] if len(self._least) > 1 else 0.0

    def map(self, stamp_s: float, arrival_s: float) -> float:
        """The picture's time on our clock: `stamp_s + offset`, never after `arrival_s`."""
        delay_s = arrival_s - stamp_s
        stepped = self._last_stamp_s is not None and stamp_s < self._last_stamp_s
        if stepped or (self._least and delay_s - self._least[0] > self._resync_s):
            self._delays.clear()
        self._last_stamp_s = stamp_s
        self._delays.append(delay_s)
        self._least = heapq.nsmallest(2, self._delays)      # a few hundred floats: microseconds
        return min(stamp_s + self._least[0], arrival_s)


class OwnClocks:
    """Which of our clocks (monotonic, wall) a camera's stamps are on, if any (the module docstring)."""

    def __init__(self, wall_minus_monotonic: Callable[[], float]):
        self._wall_minus_monotonic = wall_minus_monotonic
        self._candidates = {"monotonic", "wall"}

    def stamp_on_monotonic(self, stamp_s: float, arrival_s: float) -> float | None:
        offsets = {"monotonic": 0.0, "wall": self._wall_minus_monotonic()}
        for name in list(self._candidates):
            delay_s = arrival_s - (stamp_s - offsets[name])
            if not -SAME_HOST_TOLERANCE_S <= delay_s <= SAME_HOST_S:
                self._candidates.discard(name)
        if len(self._candidates) != 1:
            return None
        (name,) = self._candidates
        return min(stamp_s - offsets[name], arrival_s)


class FrameTimes:
    """(capture_s, early_s, own_stamp_s) of each picture in turn; see the module docstring."""

    def __init__(self, wall_minus_monotonic: Callable[[], float] = lambda: time.time() - time.monotonic()):
        self._stamps = StampClock()
        self._own = OwnClocks(wall_minus_monotonic)

    def take(self, arrival_s: float, stamp_s: float | None = None) -> tuple[float, float, float | None]:
        if stamp_s is None:
            return arrival_s, 0.0, None
        own_s = self._own.stamp_on_monotonic(stamp_s, arrival_s)
        early_s = self._stamps.uncertainty_s if own_s is None else 0.0    # our own stamp bounds it
        return self._stamps.map(stamp_s, arrival_s), early_s, own_s
