"""The engine's tick schedule: deadlines one period apart on the loop's clock, no drift, no burst.

Tick i is due at anchor + i x period; the loop sleeps until then (through the injected `sleep`:
`time.sleep`, or a virtual clock's under test), so timing errors do not accumulate. A tick more
than a whole period late re-anchors the schedule instead of bursting the missed ticks; the step
clamp (`goal_limiter.py`) keeps the goal of a late tick within the joints' speed limits.
"""
from __future__ import annotations

import math
from typing import Callable

from .tick_stats import ErrorHistogram


class TickSchedule:
    """`start(period_s)`, then `wait_next()` once a tick; `next_deadline_s` is the next tick's start."""

    def __init__(self, clock: Callable[[], float], sleep: Callable[[float], None], errors: ErrorHistogram):
        self._clock, self._sleep, self.errors = clock, sleep, errors
        self.period_s = math.nan
        self._anchor_s = math.nan
        self._tick = 0

    def start(self, period_s: float, this_tick: bool = False) -> None:
        """Tick 0 is now: the first `wait_next()` returns one period from here; `this_tick`: the
        tick under way (after its wait) is tick 1, the next one a period from now."""
        self.period_s = float(period_s)
        self._tick = 1 if this_tick else 0
        self._anchor_s = self._clock() - self._tick * self.period_s

    def wait_next(self) -> tuple[float, bool]:
        """(the clock when the next tick starts, whether it fell a whole period behind)."""
        self._tick += 1
        deadline_s = self._anchor_s + self._tick * self.period_s
        now_s = self._clock()
        if deadline_s > now_s:
            self._sleep(deadline_s - now_s)
            now_s = self._clock()
        lateness_s = now_s - deadline_s
        self.errors.add(abs(lateness_s))
        late = lateness_s > self.period_s
        if late:   # fell behind a whole tick: re-anchor (the clamp keeps the step)
            self._anchor_s = now_s - self._tick * self.period_s
        return now_s, late

    @property
    def next_deadline_s(self) -> float:
        return self._anchor_s + (self._tick + 1) * self.period_s

    @property
    def ticks(self) -> int:
        """Ticks since `start()`."""
        return self._tick
