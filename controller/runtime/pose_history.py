"""The head's read-back pose over the last few seconds, by the loop's clock (`LiveSession.pose_at`).

A camera frame or a detection is about a moment that has passed: the pose to turn its pixel into
a direction is the pose *then*, not now. The history is a bounded ring of the readings the loop
took (the time each was read, its pan and tilt), interpolated linearly between two readings.

A moment just before the first reading (up to BEFORE_FIRST_S: a picture taken as the session
started, a detector's line read as it began) has the first reading's pose: the session had not
moved the head yet.
"""
from __future__ import annotations

import bisect
import threading
from collections import deque

DEFAULT_SPAN_S = 10.0          # how far back `pose_at` can look
BEFORE_FIRST_S = 0.5           # a moment this little before the first reading has the first reading's pose
MAX_ENTRIES = 8192             # the ring's bound whatever the control rate


class PoseHistory:
    """Time-stamped read-back poses; `add` from the loop thread, `pose_at` from any thread."""

    def __init__(self, rate_hz: float, span_s: float = DEFAULT_SPAN_S):
        size = max(2, min(MAX_ENTRIES, int(span_s * rate_hz) + 2))
        self._times_s: deque[float] = deque(maxlen=size)
        self._poses_deg: deque[tuple[float, float]] = deque(maxlen=size)
        self._first_s: float | None = None
        self._lock = threading.Lock()

    def add(self, t_s: float, pan_deg: float, tilt_deg: float) -> None:
        """A reading taken at `t_s` (the loop's clock); older than the newest is ignored."""
        with self._lock:
            if self._times_s and t_s <= self._times_s[-1]:
                return
            self._times_s.append(t_s)
            self._poses_deg.append((pan_deg, tilt_deg))
            self._first_s = t_s if self._first_s is None else self._first_s

    def span_s(self) -> tuple[float, float] | None:
        """(oldest, newest) reading times, None before the first reading."""
        with self._lock:
            if not self._times_s:
                return None
            return self._times_s[0], self._times_s[-1]

    def pose_at(self, t_s: float) -> tuple[float, float] | None:
        """(pan_deg, tilt_deg) read back at `t_s`, interpolated; the newest reading for a time
        after it (the head is where it was last seen); the first reading for a time up to
        BEFORE_FIRST_S before it; None for a time older than the history."""
        with self._lock:
            times, poses, first_s = list(self._times_s), list(self._poses_deg), self._first_s
        if not times:
            return None
        if t_s < times[0]:
            resting = times[0] == first_s and t_s >= times[0] - BEFORE_FIRST_S
            return poses[0] if resting else None
        i = bisect.bisect_right(times, t_s)
        if i >= len(times):
            return poses[-1]
        t0, t1 = times[i - 1], times[i]
        w = (t_s - t0) / (t1 - t0)
        (p0, q0), (p1, q1) = poses[i - 1], poses[i]
        return p0 + w * (p1 - p0), q0 + w * (q1 - q0)
